"""The public API: ``shade_stage`` (a composed stage at one time) and ``shade_file`` (a file, one
time or a frame range, written with ``usd.write``), and the engine calls they make."""

from __future__ import annotations

import math
import os
import time as _clock
from dataclasses import dataclass, field
from typing import Sequence

from pxr import Usd

from ..usd import stage as usd_stage
from ..usd import write as usd_write
from ..usd.skinning import skinned_pose
from ..usd.time import opening_time
from ..usd.traversal import instances_above
from ..usd.stage import UsdInputError
from .batching import EngineCall, ShadeStatistics
from .options import ShadeOptions, once_each
from .shader import MeshShading, StageShader

__all__ = ["ShadeSummary", "shade_stage", "shade_file", "stage_engine_calls", "parse_frames", "default_output_path", "run_provenance", "MAX_FRAMES"]

#: The most time codes a frame range may hold.
MAX_FRAMES = 1_000_000

#: A single-frame job's progress bar (per mesh) appears only after this many seconds.
_PROGRESS_DELAY = 0.5


@dataclass
class ShadeSummary:
    """What ``shade_file`` did: the numbers of the one-line summary, and its statistics."""

    output: str
    meshes: int
    vertices: int
    lights: int
    frames: int
    seconds: float
    statistics: ShadeStatistics = field(default_factory=ShadeStatistics)
    #: wall seconds per stage: "open", then ``StageShader.timings``' stages, then "write"
    timings: dict = field(default_factory=dict)
    opening_time: float | None = None  # set when neither time nor frames was given and the stage is time-sampled

    @property
    def engine_calls(self) -> int:
        return self.statistics.engine_calls

    @property
    def mesh_shadings(self) -> int:
        return self.statistics.mesh_shadings

    def line(self) -> str:
        opened = "" if self.opening_time is None else (
            f", at time {self.opening_time:g} (the stage is time-sampled: its start time code, where usdview opens; "
            "--time or --frames chooses)"
        )
        return (
            f"{self.output}: {self.meshes} meshes, {self.vertices} vertices, {self.lights} lights, "
            f"{self.frames} frame{'s' if self.frames != 1 else ''}{opened}, {self.seconds:.2f} s"
        )


def as_time_code(time) -> Usd.TimeCode:
    return time if isinstance(time, Usd.TimeCode) else Usd.TimeCode(float(time))


def shade_stage(
    stage: Usd.Stage, time=None, options: ShadeOptions | None = None, *, statistics: ShadeStatistics | None = None, **keywords
) -> list[MeshShading]:
    """Light every visible mesh of a composed stage at one time.

    Args:
        stage: the composed stage (``Usd.Stage``).
        time: a ``Usd.TimeCode`` or a time code number (None: where usdview opens the stage,
            ``usd.time.opening_time``: its start time code when anything is time-sampled,
            else the Default time code).
        options: a ``ShadeOptions``; keyword options (its field names: ``camera``,
            ``precision``, ``local_viewer``, ``separate_specular``, ``ambient``, ``falloff``,
            ``default_light``, ``strict``, ``warn``, ``specialize``, ``approx``) replace its values.
        statistics: filled in with every engine call (kernel, vertices, seconds) when given.

    Returns:
        One ``MeshShading`` per shaded mesh, in stage traversal order.

    Raises:
        UsdInputError: bad input; the message names the file, the prim and the attribute.
        TypeError, ValueError: unknown or bad options.
    """
    options = ShadeOptions.from_keywords(options, **keywords)
    time_code = opening_time(stage) if time is None else as_time_code(time)
    with skinned_pose(stage, warn=options.warning_sink()):  # the stage is restored on return
        return StageShader(stage, options, statistics=statistics).shade(time_code)


def stage_engine_calls(stage: Usd.Stage, time=None, options: ShadeOptions | None = None, **keywords) -> list[EngineCall]:
    """The engine calls ``shade_stage`` makes for the stage at one time (culled, batched), not run.

    Each ``call.run()`` (or ``warp_light.shade(*call.args, **call.kwargs)``) shades one; for
    benchmarks and accuracy measurements of the USD path's own calls.
    """
    options = ShadeOptions.from_keywords(options, **keywords)
    time_code = opening_time(stage) if time is None else as_time_code(time)
    with skinned_pose(stage, warn=options.warning_sink()):
        return StageShader(stage, options).engine_calls(time_code)


def parse_frames(text: str) -> list[float]:
    """``"START:END[:STEP]"`` -> the time codes START, START+STEP, ... up to END inclusive.

    Raises:
        ValueError: not of that form, END < START, STEP <= 0 or more than MAX_FRAMES times.
    """
    parts = text.split(":")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        start, end = float(parts[0]), float(parts[1])
        step = float(parts[2]) if len(parts) == 3 else 1.0
    except ValueError:
        raise ValueError(f"--frames: expected START:END[:STEP] (numbers), got {text!r}") from None
    if not all(math.isfinite(v) for v in (start, end, step)) or step <= 0.0 or end < start:
        raise ValueError(f"--frames: need finite START <= END and STEP > 0, got {text!r}")
    span = (end - start) / step  # Inf when END - START overflows
    if not span < MAX_FRAMES:
        raise ValueError(f"--frames: more than {MAX_FRAMES} time codes in {text!r}")
    count = math.floor(span + 1e-9) + 1
    return [start + index * step for index in range(count)]


def default_output_path(input_path: str | os.PathLike) -> str:
    """Beside the input, its stem + ".lit" + ``usd.write.default_output_extension`` (a small
    text input stays text: scene.usda -> scene.lit.usda; scene.usdc or .usdz -> scene.lit.usdc)."""
    input_path = os.fspath(input_path)
    stem = os.path.splitext(os.path.basename(input_path))[0]
    return os.path.join(os.path.dirname(input_path), stem + ".lit" + usd_write.default_output_extension(input_path))


def run_provenance(input_path: str, options: ShadeOptions, time, frames, viewer) -> tuple[dict, dict]:
    """(layer settings, provenance) for the output's customLayerData["warpLight"]
    (``usd.write.write_settings``): the explicit light-model options, and what made it."""
    from .. import __version__

    layer_settings = {
        "ambient": None if options.ambient is None else tuple(float(c) for c in options.ambient)[:3],
        "localViewer": options.local_viewer,
        "separateSpecular": options.separate_specular,
        "falloff": options.falloff,
    }
    if layer_settings["ambient"] is not None:
        from pxr import Gf

        layer_settings["ambient"] = Gf.Vec3f(*layer_settings["ambient"])
    settings = {
        "camera": options.camera,
        "viewer": None if viewer is None else (viewer.camera or "GL's default eye"),
        "falloff": options.falloff,
        "time": None if time is None else float(time),
        "frames": None if frames is None else (frames if isinstance(frames, str) else f"{len(frames)} time codes"),
        "precision": options.precision,
        "approx": None if options.approx is None else str(options.approx),
        "specialize": options.specialize,
        "textures": options.textures,
        "purposes": ",".join(options.purposes),
    }
    return layer_settings, {"tool": "warp-light", "version": __version__, "input": os.path.abspath(input_path), "settings": settings}


def _both(first: bool | None, second: bool | None) -> bool | None:
    """``first and second`` of two checks that may be unknown (None): False when either is False."""
    if first is False or second is False:
        return False
    return None if first is None or second is None else True


def _progress_bar(total: int, unit: str, enabled: bool, delay: float = 0.0):
    from tqdm import tqdm

    # disable=None: tqdm shows nothing when stderr is not a terminal.
    return tqdm(total=total, unit=unit, disable=None if enabled else True, leave=False, delay=delay)


def _time_codes(time: float | None, frames: Sequence[float] | str | None) -> list[Usd.TimeCode]:
    if time is not None and frames is not None:
        raise ValueError("time and frames are exclusive")
    if isinstance(frames, str):
        frames = parse_frames(frames)
    times = [Usd.TimeCode.Default()] if frames is None and time is None else [Usd.TimeCode(float(t)) for t in (frames or [time])]
    if not times:
        raise ValueError("frames: no time to shade")
    return times


def shade_file(
    input: str | os.PathLike,
    output: str | os.PathLike | None = None,
    *,
    time: float | None = None,
    frames: Sequence[float] | str | None = None,
    primvar: str = "displayColor",
    flatten: bool = False,
    progress: bool = False,
    preview_material: bool = False,
    options: ShadeOptions | None = None,
    workers: int | None = None,
    client=None,
    chunk: int | None = None,
    join: str = "auto",
    force_workers: bool = False,
    **keywords,
) -> ShadeSummary:
    """Shade a USD file and write the colours to a new file (the input is never modified).

    Args:
        input: the USD file.
        output: where to write (default: ``default_output_path(input)``).
        time: one time code (default: the stage's start time code when anything is
            time-sampled, as usdview opens it, reported in the summary; else the default time), or
        frames: a list of time codes or "START:END[:STEP]"; the values become time samples
            (a mesh whose colours do not change is written once, as a default value).
        primvar: the colour primvar written (primvars:NAME; its alpha goes to the matching
            opacity primvar, see ``usd.write.opacity_primvar_name``).
        flatten: write a self-contained stage instead of a layer over the input.
        progress: show a progress bar on stderr (per frame, or per mesh for one frame that
            takes more than half a second).
        preview_material: also bind, in the output only, an unlit material showing the colour
            primvar as its emissive colour (``usd.preview_material``), for usdview.
        options, **keywords: as for ``shade_stage``.
        workers, client, chunk, join, force_workers: run the frames in chunks on a local
            Dask cluster of ``workers`` processes or on a ``dask.distributed.Client`` (the
            ``distributed`` extra); the same output (``warp_light.distributed.shade_distributed``).

    Returns:
        A ``ShadeSummary`` (with the run's ``ShadeStatistics``).

    Raises:
        UsdInputError: bad input (nothing is written).
        ValueError: bad arguments (nothing is written).
    """
    if workers is not None or client is not None:
        import functools

        from ..distributed.job import shade_distributed  # imports dask: only when asked for

        options = ShadeOptions.from_keywords(options, **keywords)
        return shade_distributed(
            input, output if output is not None else default_output_path(input), time=time,
            frames=parse_frames(frames) if isinstance(frames, str) else frames, primvar=primvar, flatten=flatten, progress=progress,
            preview_material=preview_material, options=options, workers=workers, client=client, chunk=chunk, join=join,
            force_workers=force_workers,
            output_provenance=functools.partial(run_provenance, options=options.replace(warn=None), time=time, frames=frames),
        )
    started = _clock.perf_counter()
    input_path = os.fspath(input)
    output_path = os.fspath(output) if output is not None else default_output_path(input_path)
    times = _time_codes(time, frames)
    options = ShadeOptions.from_keywords(options, **keywords)
    usd_write.check_output_path(input_path, output_path)
    stage = usd_stage.open_stage(input_path)
    opened = _clock.perf_counter()
    options = options.replace(warn=once_each(options.warn))  # a frame range repeats the same warnings
    opened_at = None
    if time is None and frames is None:
        times = [opening_time(stage)]
        opened_at = None if times[0].IsDefault() else times[0].GetValue()

    by_path: dict[str, usd_write.MeshColors] = {}
    light_paths: set[str] = set()
    vertices = 0
    statistics = ShadeStatistics()
    # skinned meshes in their skinned pose while shading (a temporary layer, gone before writing)
    with skinned_pose(stage, warn=options.warning_sink()):
        # one shader over the frames: its material cache maps each material once per time (warned
        # about once), and what does not vary over the frames is read and shaded once
        shader = StageShader(stage, options, frames=len(times), statistics=statistics)
        per_mesh = len(times) == 1
        # one frame: a bar over meshes (its total counts them; nothing is read), shown after a delay
        total = sum(1 for _ in usd_stage.iter_mesh_prims(stage, times[0], purposes=options.purposes)) if per_mesh and progress else len(times)
        bar = _progress_bar(total, "mesh" if per_mesh else "frame", progress, delay=_PROGRESS_DELAY if per_mesh else 0.0)
        with bar:
            for time_code, results in shader.shade_times(times, bar.update if per_mesh else None):
                if not per_mesh:
                    bar.update()
                for result in results:
                    entry = by_path.setdefault(result.path, usd_write.MeshColors(result.path, result.interpolation))
                    if entry.interpolation != result.interpolation:
                        raise UsdInputError(
                            f"the lit values change interpolation over the frames ({entry.interpolation} -> {result.interpolation})",
                            file=input_path, prim=result.path,
                        )
                    key = None if time_code.IsDefault() else time_code.GetValue()
                    # the shader's opacity check of every sample (None once one is unknown): the writer's pass is skipped
                    entry.opaque = (result.opaque if not entry.samples else None if key in entry.samples
                                    else _both(entry.opaque, result.opaque))
                    entry.samples[key] = (result.colors, result.opacity)
                    light_paths.update(result.lights)
                    vertices += result.point_count
    written = _clock.perf_counter()
    frame_range = None if frames is None else (times[0].GetValue(), times[-1].GetValue())
    shaded_time = time if time is not None else opened_at  # the start time code a time-sampled stage was shaded at
    layer_settings, provenance = run_provenance(input_path, options, shaded_time, frames, shader.viewer)
    deinstanced = instances_above(stage, by_path)
    if deinstanced:  # what the output changes besides colours (not an input problem: never an error with strict)
        options.warn(
            f"{input_path}: {len(deinstanced)} instance(s) made non-instanceable in the output (instanceable = false) so "
            f"that each of their meshes carries its own lit colours, e.g. {deinstanced[0]}: usdview then draws "
            "them as separate prims (more memory, no shared prototype)"
        )
    usd_write.write_output(stage, list(by_path.values()), output_path, primvar=primvar, flatten=flatten, frames=frame_range,
                           preview_material=preview_material, warn=options.warn, layer_settings=layer_settings,
                           provenance=provenance)
    timings = {"open": opened - started, **shader.timings, "write": _clock.perf_counter() - written}
    return ShadeSummary(
        output=output_path,
        meshes=len(by_path),
        vertices=vertices // len(times),
        lights=len(light_paths),
        frames=len(times),
        seconds=_clock.perf_counter() - started,
        statistics=statistics,
        timings=timings,
        opening_time=opened_at,
    )
