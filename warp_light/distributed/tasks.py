"""What a worker runs: shade one chunk into its chunk file, or reuse the file a run left.

A chunk file is a USD layer (.usdc) of ``over`` specs holding, per mesh shaded in the chunk,
the colour and opacity primvars as time samples at the chunk's time codes (a default value for
a default-time chunk), and never a default value for a time range: whether a primvar is
written once, as a default value, is decided at the join over the whole range
(``join.py``), the same test ``usd.write`` makes in one process. A static mesh reused from
before the chunk (``StageShader.prime``) has no samples in it; its chunk entry lists those
time codes as *inherited* (their values are the time code before's).

``customLayerData["warpLight"]`` holds ``provenance`` and its ``digest`` (``chunks.py``) and
``chunk``: the JSON of what the join needs (meshes in order, interpolations, time codes
present and inherited, digests of each primvar's first and last value and whether it is
constant within the chunk, vertices, lights, warnings, the sidecar).

Beside it, the chunk's **sidecar** (``chunk_NNNNN.colors.npy``, ``sidecar_path``) holds the
same values as one raw float32 array, each sample's colours then its opacity, in the order its
``chunk["sidecar"]["blocks"]`` lists (mesh, time codes, rows per time code). The stitched join
memory-maps it (``read_chunk_values``): no value is copied or decoded to read a chunk back
(reading the .usdc's samples made 6,000 frames of a 4,902-vertex mesh cost seconds, most of
it in allocating fresh memory for two copies of every array, which a virtual machine's
first touch of a page makes slow). The value clips use the .usdc (and remove the sidecars).
The sidecar's size and sha256 are in the chunk record, under the .usdc's provenance digest: a
reused chunk's sidecar that does not match is removed, and its values are read from the .usdc.

Both files are written atomically (``usd.write.save_atomically``, the sidecar first): a task
killed mid-write leaves no chunk file, and a rerun shades that chunk again.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
import time as _clock
from collections import OrderedDict

import numpy as np
from pxr import Sdf, Usd, UsdGeom, Vt

from ..pipeline.batching import ShadeStatistics
from ..pipeline.options import once_each
from ..pipeline.shader import StageShader
from ..usd import stage as usd_stage
from ..usd import write as usd_write
from ..usd.stage import UsdInputError
from .chunks import ChunkSpec, input_signature, provenance, provenance_digest

__all__ = ["ChunkFailed", "run_chunk", "chunk_metadata", "read_chunk_values", "primvar_names", "open_cached", "as_vt_array",
           "sidecar_path", "sidecar_intact", "write_sidecar", "SIDECAR_SUFFIX",
           "write_chunk_layer"]

#: Stages kept open per worker process (a worker running several chunks of a file opens it once).
_STAGE_CACHE: OrderedDict = OrderedDict()
_STAGE_SIGNATURES: dict[str, list] = {}
_STAGE_OPEN_SECONDS: dict[str, float] = {}  # how long the first open took (estimates use it)
_STAGE_CACHE_SIZE = 2


class ChunkFailed(Exception):
    """A chunk's bad input: the one-line message names the file, the prim and the time code."""


def open_cached(path: str) -> Usd.Stage:
    """The stage of ``path``, opened once per process while its layers are unchanged."""
    stage = _STAGE_CACHE.get(path)
    if stage is not None:
        if input_signature(stage) == _STAGE_SIGNATURES.get(path):
            _STAGE_CACHE.move_to_end(path)
            return stage
        for layer in stage.GetUsedLayers():  # edited since: the registry would hand out the old content
            layer.Reload()
    started = _clock.perf_counter()
    stage = usd_stage.open_stage(path)
    _STAGE_OPEN_SECONDS[path] = _clock.perf_counter() - started
    _STAGE_CACHE[path] = stage
    _STAGE_SIGNATURES[path] = input_signature(stage)
    while len(_STAGE_CACHE) > _STAGE_CACHE_SIZE:
        evicted, _ = _STAGE_CACHE.popitem(last=False)
        _STAGE_SIGNATURES.pop(evicted, None)
    return stage


def primvar_names(primvar: str) -> tuple[str, str]:
    """The colour and opacity attributes ``usd.write`` writes for ``primvar``."""
    return f"primvars:{primvar}", f"primvars:{usd_write.opacity_primvar_name(primvar)}"


def _digest(values: np.ndarray) -> str:
    return hashlib.blake2b(repr(values.shape).encode() + np.ascontiguousarray(values).tobytes(), digest_size=16).hexdigest()


#: The sidecar of a chunk file: its stem + this.
SIDECAR_SUFFIX = ".colors.npy"


def sidecar_path(chunk_path: str) -> str:
    """The sidecar beside a chunk file (chunk_00001.usdc -> chunk_00001.colors.npy)."""
    return os.path.splitext(chunk_path)[0] + SIDECAR_SUFFIX


def _file_sha256(path: str) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 22), b""):
            digest.update(block)
    return digest.hexdigest()


def sidecar_intact(chunk_path: str, chunk: dict) -> bool:
    """The chunk's sidecar exists and has the size and sha256 its record names."""
    record = chunk.get("sidecar")
    path = sidecar_path(chunk_path)
    if not record or not os.path.isfile(path) or os.path.getsize(path) != record["bytes"]:
        return False
    return _file_sha256(path) == record["sha256"]


def write_sidecar(spec: ChunkSpec, meshes: dict, values: dict) -> dict:
    """The chunk's values as one raw float32 .npy (atomically); returns its record: bytes,
    sha256 and blocks ([mesh, [time codes], [[colour rows, opacity rows] per time code]])."""
    blocks, arrays = [], []
    for path in meshes:
        samples = values.get(path)
        if not samples:
            continue
        blocks.append([path, list(samples), [[int(c.shape[0]), int(o.shape[0])] for c, o in samples.values()]])
        for colors, opacity in samples.values():
            arrays += [np.ascontiguousarray(colors, dtype=np.float32), np.ascontiguousarray(opacity, dtype=np.float32)]
    target = sidecar_path(spec.path)
    os.makedirs(os.path.dirname(target), exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(prefix=f".{os.path.basename(target)}.", suffix=".npy", dir=os.path.dirname(target))
    digest = hashlib.sha256()
    try:
        with os.fdopen(descriptor, "wb") as handle:
            size = sum(a.size for a in arrays)
            header = io.BytesIO()
            np.lib.format.write_array_header_1_0(header, {"descr": "<f4", "fortran_order": False, "shape": (size,)})
            for block in (header.getvalue(), *(memoryview(a).cast("B") for a in arrays)):
                handle.write(block)
                digest.update(block)
        os.replace(temporary, target)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise
    return {"bytes": os.path.getsize(target), "sha256": digest.hexdigest(), "blocks": blocks}


def _sidecar_values(chunk_path: str, record: dict) -> dict[str, dict]:
    """mesh -> {time -> (colors (N, 3), opacity (N,))}: views of the memory-mapped sidecar."""
    flat = np.load(sidecar_path(chunk_path), mmap_mode="r")
    result: dict[str, dict] = {}
    offset = 0
    for path, times, rows in record["blocks"]:
        samples = result.setdefault(path, {})
        for time, (color_rows, opacity_rows) in zip(times, rows):
            colors = flat[offset:offset + 3 * color_rows].reshape(color_rows, 3)
            offset += 3 * color_rows
            samples[time] = (colors, flat[offset:offset + opacity_rows])
            offset += opacity_rows
    if offset != flat.size:
        raise OSError(f"chunk {chunk_path}: its sidecar holds {flat.size} values, its record {offset}")
    return result


def chunk_metadata(path: str) -> dict | None:
    """The ``customLayerData["warpLight"]`` of a chunk file, or None when there is none readable."""
    if not os.path.isfile(path):
        return None
    try:
        layer = Sdf.Layer.OpenAsAnonymous(path)
    except Exception:  # a truncated or foreign file: shade the chunk again
        return None
    if layer is None:
        return None
    record = dict(layer.customLayerData).get("warpLight")
    if not record or "chunk" not in record or "digest" not in record:
        return None
    return {"digest": record["digest"], "chunk": json.loads(record["chunk"])}


def _check_interpolation(entry: dict, interpolation: str, spec: ChunkSpec, path: str) -> None:
    if entry["interpolation"] != interpolation:
        raise UsdInputError(
            f"the lit values change interpolation over the frames ({entry['interpolation']} -> {interpolation})",
            file=spec.input, prim=path,
        )


def run_chunk(spec: ChunkSpec, on_frame=None) -> dict:
    """Shade a chunk and write its file, or reuse the file if its provenance matches.

    Args:
        spec: the chunk.
        on_frame: called after each shaded frame with the frames' seconds so far and the
            stage's first open's seconds (the driver's probe decides there whether to start
            the workers).

    Returns:
        The chunk's record (``chunk`` of its customLayerData) plus ``seconds`` (this call's
        wall time), ``cpu_seconds`` (this process's CPU time meanwhile: on shared cores it says
        what the wall time would be alone), ``reused`` (the file was already there) and
        ``pid``/``host``.

    Raises:
        ChunkFailed: bad input; the message names the file and the time code.
    """
    started = _clock.perf_counter()
    cpu_started = _clock.process_time()
    try:
        stage = open_cached(spec.input)
    except UsdInputError as error:
        raise ChunkFailed(str(error)) from None
    record = provenance(spec, input_signature(stage))
    digest = provenance_digest(record)
    existing = chunk_metadata(spec.path)
    if existing is not None and existing["digest"] == digest:
        sidecar = sidecar_path(spec.path)
        if sidecar_intact(spec.path, existing["chunk"]):
            return _returned(existing["chunk"], started, cpu_started, reused=True)
        if os.path.exists(sidecar):
            os.unlink(sidecar)
        if spec.layer_samples:  # the join reads the chunk file's samples instead
            return _returned(existing["chunk"], started, cpu_started, reused=True)
        # else the values are nowhere but in the lost sidecar: the chunk is shaded again

    warnings: list[str] = []
    options = spec.options.replace(warn=once_each(warnings.append))
    statistics = ShadeStatistics()
    shader = StageShader(stage, options, frames=spec.range_frames, statistics=statistics)
    times = [None] if spec.times is None else list(spec.times)
    meshes: dict[str, dict] = {}
    values: dict[str, dict] = {}
    light_paths: set[str] = set()
    vertices = 0
    frame_seconds = []
    current = None
    try:
        if spec.prime is not None:
            current = spec.prime
            shader.prime(Usd.TimeCode(spec.prime))
        for time in times:
            current = time
            frame_started = _clock.perf_counter()
            time_code = Usd.TimeCode.Default() if time is None else Usd.TimeCode(time)
            for result in shader.shade(time_code):
                entry = meshes.setdefault(result.path, {"path": result.path, "interpolation": result.interpolation,
                                                         "times": [], "inherited": []})
                _check_interpolation(entry, result.interpolation, spec, result.path)
                if result.colors is None:
                    entry["inherited"].append(time)
                else:
                    entry["times"].append(time)
                    values.setdefault(result.path, {})[time] = (result.colors, result.opacity)
                light_paths.update(result.lights)
                vertices += result.point_count
            frame_seconds.append(_clock.perf_counter() - frame_started)
            if on_frame is not None:
                on_frame(frame_seconds, _STAGE_OPEN_SECONDS.get(spec.input, 0.0))
    except UsdInputError as error:
        where = "the default time" if current is None else f"time {current:g}"
        raise ChunkFailed(f"{error} (at {where})") from None

    for path, entry in meshes.items():
        samples = values.get(path, {})
        parts = []
        for part in (0, 1):
            arrays = [sample[part] for sample in samples.values()]
            if not arrays:
                parts.append(None)
                continue
            first = arrays[0]
            constant = all(a.shape == first.shape and np.array_equal(a, first) for a in arrays[1:])
            parts.append({"first": _digest(first), "last": _digest(arrays[-1]), "constant": constant,
                          "rows": int(first.shape[0])})
        entry["parts"] = parts
    chunk = {
        "index": spec.index,
        "times": spec.times if spec.times is None else list(spec.times),
        "meshes": list(meshes.values()),
        "vertices": vertices,
        "lights": sorted(light_paths),
        "warnings": warnings,
        # the viewer of the last scene read (as ``StageShader.viewer``): the output's provenance names it
        "viewer": None if shader.viewer is None else {"camera": shader.viewer.camera},
        "layer_samples": spec.layer_samples,
        "frame_seconds": frame_seconds,
        "open_seconds": _STAGE_OPEN_SECONDS.get(spec.input, 0.0),
        "shade_seconds": _clock.perf_counter() - started,
        "statistics": {"engine_calls": statistics.engine_calls, "mesh_shadings": statistics.mesh_shadings,
                       "meshes_reused": statistics.meshes_reused, "mesh_reads": statistics.mesh_reads},
    }
    chunk["sidecar"] = write_sidecar(spec, meshes, values)  # first: a chunk file means its sidecar is whole
    write_chunk_layer(spec, meshes, values, chunk, record, digest)
    return _returned(chunk, started, cpu_started, reused=False)


def _returned(chunk: dict, started: float, cpu_started: float, reused: bool) -> dict:
    import socket

    result = dict(chunk)
    result.update(seconds=_clock.perf_counter() - started, cpu_seconds=_clock.process_time() - cpu_started, reused=reused,
                  pid=os.getpid(), host=socket.gethostname())
    return result


def write_chunk_layer(spec: ChunkSpec, meshes: dict, values: dict, chunk: dict, record: dict, digest: str) -> None:
    """The chunk's samples and metadata, saved atomically to ``spec.path``."""
    color_name, opacity_name = primvar_names(spec.primvar)
    layer = Sdf.Layer.CreateAnonymous(".usdc")
    layer.customLayerData = {"warpLight": {"provenance": json.dumps(record, sort_keys=True), "digest": digest,
                                           "chunk": json.dumps(chunk)}}
    for path, entry in meshes.items():
        samples = values.get(path) if spec.layer_samples else None  # else in the sidecar only
        if not samples:
            continue
        prim_spec = Sdf.CreatePrimInLayer(layer, Sdf.Path(path))
        for part, (name, value_type) in enumerate(
            ((color_name, Sdf.ValueTypeNames.Color3fArray), (opacity_name, Sdf.ValueTypeNames.FloatArray))
        ):
            attribute = Sdf.AttributeSpec(prim_spec, name, value_type, Sdf.VariabilityVarying)
            attribute.SetInfo(UsdGeom.Tokens.interpolation, entry["interpolation"])
            for time, sample in samples.items():
                value = as_vt_array(sample[part], part)
                if time is None:
                    attribute.default = value
                else:
                    layer.SetTimeSample(attribute.path, float(time), value)
    os.makedirs(os.path.dirname(spec.path), exist_ok=True)
    usd_write.save_atomically(layer, spec.path)


def as_vt_array(array: np.ndarray, part: int):
    """Colours (part 0, (N, 3)) or opacity (part 1, (N,)) as the Vt array ``usd.write`` writes."""
    array = np.ascontiguousarray(array, dtype=np.float32)
    return Vt.Vec3fArray.FromNumpy(array) if part == 0 else Vt.FloatArray.FromNumpy(array)


def read_chunk_values(path: str, chunk: dict, primvar: str) -> dict[str, dict]:
    """A chunk file's values: mesh path -> {time (None: default) -> (colors (N, 3), opacity (N,))}:
    read-only views of its memory-mapped sidecar when it has one (``chunk["sidecar"]``), else
    read from the chunk file's samples (for the meshes ``chunk["meshes"]`` lists)."""
    if chunk.get("sidecar") and os.path.isfile(sidecar_path(path)):
        wanted = {entry["path"] for entry in chunk["meshes"] if entry["times"]}
        return {mesh: samples for mesh, samples in _sidecar_values(path, chunk["sidecar"]).items() if mesh in wanted}
    if not chunk.get("layer_samples", True):
        raise OSError(f"chunk {path}: its sidecar is missing and the chunk file holds no samples (run the job again)")
    color_name, opacity_name = primvar_names(primvar)
    layer = Sdf.Layer.OpenAsAnonymous(path)
    if layer is None:
        raise OSError(f"chunk {path}: cannot be read")
    result: dict[str, dict] = {}
    for entry in chunk["meshes"]:
        if not entry["times"]:
            continue
        prim_path = Sdf.Path(entry["path"])
        color_path = prim_path.AppendProperty(color_name)
        opacity_path = prim_path.AppendProperty(opacity_name)
        samples = {}
        for time in entry["times"]:
            if time is None:
                colors = layer.GetAttributeAtPath(color_path).default
                opacity = layer.GetAttributeAtPath(opacity_path).default
            else:
                colors = layer.QueryTimeSample(color_path, float(time))
                opacity = layer.QueryTimeSample(opacity_path, float(time))
            samples[time] = (np.array(colors, dtype=np.float32).reshape(-1, 3), np.array(opacity, dtype=np.float32).reshape(-1))
        result[entry["path"]] = samples
    return result
