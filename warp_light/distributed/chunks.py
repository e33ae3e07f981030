"""Chunk planning and provenance: which frames each task shades, and when a chunk file is reusable.

A *chunk* is a run of consecutive time codes of one input file. Its task shades them with one
``StageShader`` primed at the time code before its first (``StageShader.prime``), so that it
reuses static meshes and batches the others exactly as one run over the whole range does, and
writes them to one chunk file (a USD layer of time samples, ``tasks.write_chunk_layer``).

The chunk file's ``customLayerData["warpLight"]`` records its *provenance*: the input (every
layer the stage uses, by path, size and modification time), the settings (``ShadeOptions``
but its warning sink, the primvar, the chunk's time codes, the priming time and whether the
whole range has several frames) and the tool versions (warp-light, Warp, usd-core). A rerun
reuses a chunk file whose provenance digest is the one it would write.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, field, fields
from importlib import metadata
from typing import Sequence

from .. import __version__
from ..pipeline.options import ShadeOptions

__all__ = ["ChunkSpec", "FileJob", "plan_chunks", "chunk_directory", "settings_of", "tool_versions", "input_signature",
           "provenance", "provenance_digest", "DEFAULT_MAX_CHUNK"]

#: The most time codes one chunk holds by default (a lost worker reruns at most this many).
DEFAULT_MAX_CHUNK = 500


@dataclass(frozen=True)
class ChunkSpec:
    """What one task shades: some time codes of one file.

    Attributes:
        input: the input file (absolute path).
        path: the chunk file to write (absolute path, .usdc).
        index: the chunk's position in its file's range (0 = the first time codes).
        times: the time codes (None: one chunk at the default time).
        prime: the time code before ``times[0]`` in the range (None for the first chunk).
        range_frames: the number of time codes of the whole range (reuse needs several).
        options: the run's options (without a warning sink: warnings are returned).
        primvar: the colour primvar's name.
        layer_samples: the chunk file holds the chunk's samples as well as its sidecar (value
            clips are the chunk files, so they need them); False when the job is known to be
            stitched, which reads the sidecar only (writing the samples was about 0.37 s of a
            480-frame chunk of 6,583 vertices).
    """

    input: str
    path: str
    index: int
    times: tuple[float, ...] | None
    prime: float | None
    range_frames: int
    options: ShadeOptions
    primvar: str = "displayColor"
    layer_samples: bool = True

    @property
    def frame_count(self) -> int:
        return 1 if self.times is None else len(self.times)


@dataclass
class FileJob:
    """One input file's part of a job: its output, its chunks and how they are joined."""

    input: str
    output: str
    times: list[float] | None  # None: the default time
    time_is_default: bool
    single_time: bool  # shade_file(time=...): written as a default value, no frame range
    chunks: list[ChunkSpec] = field(default_factory=list)
    #: "stitch" when that join was known before the chunks after the probe ran (they then
    #: write their samples to their sidecars only: ``ChunkSpec.layer_samples``); None: chosen
    #: at the join (``join.choose_join``)
    join: str | None = None

    @property
    def frames(self) -> int:
        return 1 if self.times is None else len(self.times)

    @property
    def frame_range(self) -> tuple[float, float] | None:
        """(first, last) time written, as ``shade_file(frames=...)`` passes it to the writer."""
        if self.times is None or self.single_time:
            return None
        return (self.times[0], self.times[-1])


def chunk_directory(output_path: str) -> str:
    """Where a job keeps its output's chunk files: beside it, its stem + ".chunks"."""
    return os.path.splitext(os.path.abspath(output_path))[0] + ".chunks"


def plan_chunks(times: Sequence[float] | None, chunk: int | None, workers: int, first: int | None = None) -> list[tuple[int, int]]:
    """Split ``len(times)`` time codes into [start, stop) runs.

    Args:
        times: the range (None: the default time, one chunk).
        chunk: time codes per chunk (None: an equal share per worker, so that each worker
            opens the stage once and reuses its static reads over its frames; when that is
            more than ``DEFAULT_MAX_CHUNK``, the fewest equal chunks of at most that many whose
            count is a multiple of ``workers``, so that no worker waits alone for a last one).
        workers: the number of workers sharing the range.
        first: the size of the first chunk (the probe that measures the job), if different.
    """
    count = 1 if times is None else len(times)
    if chunk is not None and chunk < 1:
        raise ValueError(f"chunk: need at least 1 frame per chunk, got {chunk}")
    runs = []
    start = 0
    if first is not None and first < count:
        runs.append((0, first))
        start = first
    remaining = count - start
    if chunk is not None:
        while start < count:
            runs.append((start, min(count, start + chunk)))
            start += chunk
        return runs
    workers = max(1, workers)
    rounds = max(1, math.ceil(remaining / (workers * DEFAULT_MAX_CHUNK)))  # chunks per worker
    parts = min(remaining, workers * rounds)  # sizes differ by at most one frame
    bounds = [start - (-remaining * part // parts) for part in range(parts + 1)] if parts else [start]  # the larger first
    runs.extend(zip(bounds[:-1], bounds[1:]))
    return runs


def settings_of(options: ShadeOptions, primvar: str) -> dict:
    """The settings that change a chunk's values, as strings (the warning sink does not)."""
    settings = {f.name: repr(getattr(options, f.name)) for f in fields(options) if f.name != "warn"}
    settings["primvar"] = primvar
    return settings


def _version(distribution: str) -> str:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return "unknown"


def tool_versions() -> dict:
    """warp-light's, Warp's and usd-core's versions (a chunk from another build is not reused)."""
    from pxr import Usd

    return {"warp-light": __version__, "warp-lang": _version("warp-lang"), "usd-core": ".".join(str(v) for v in Usd.GetVersion())}


def input_signature(stage) -> list[list]:
    """Every file layer the stage uses: [path, size in bytes, modification time in ns]."""
    entries = []
    for layer in stage.GetUsedLayers():
        path = layer.realPath
        if not path:
            continue
        try:
            status = os.stat(path)
            entries.append([path, status.st_size, status.st_mtime_ns])
        except OSError:
            entries.append([path, -1, -1])
    return sorted(entries)


def provenance(spec: ChunkSpec, signature: list[list]) -> dict:
    """The chunk's provenance: input, settings, tool versions (JSON-compatible)."""
    return {
        "input": spec.input,
        "layers": signature,
        "settings": settings_of(spec.options, spec.primvar),
        "times": None if spec.times is None else list(spec.times),
        "prime": spec.prime,
        "range_frames": spec.range_frames,
        "layer_samples": spec.layer_samples,
        "versions": tool_versions(),
    }


def provenance_digest(record: dict) -> str:
    """sha256 of the provenance's canonical JSON."""
    return hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()
