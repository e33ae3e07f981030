"""The stage shader: a stage at one or more times -> one ``MeshShading`` per mesh.

Reads the scene and every mesh (``scene``), culls and splits meshes into jobs with their call
plans and batches them into engine calls (``batching``), and over frames reuses what did not
change (``frames``).

Both cores (``ShadeOptions.overlap``, on by default): the engine's chunks already run on its
two-thread pool, but reading, planning and assembling are Python in one thread. So the engine
calls run in a feeder thread (``batching.EngineStream``, ``submit_calls``) while this thread goes
on: for one time, each large mesh (``batching.streamable``: its calls its own, 16,384 rows or
more) is planned and shaded as soon as it is read, while the next meshes are read; over frames
(with ``OVERLAP_FRAMES``, off by default: measured, no gain), the next time is read and planned
while the engine shades this one (``shade_times``; frames of ``FRAME_OVERLAP_VERTICES`` or
more). Small meshes and small files never start the thread. Warnings, statistics and errors are given back
in the serial path's order (held, then replayed); an error in the feeder is raised in the
caller; the feeder is idle again before an error leaves ``shade``. Measured (tools/bench_pipeline's
1M-vertex 16-mesh scene, in one process, serial and overlapped interleaved, load 2-5): 110-160 ms
serial against 102-110 ms, the engine's 30 ms hidden but the reading slowed by sharing the
cores; the 10M scene's peak fell from 2.00x to 1.83x its inputs and outputs (streamed meshes'
arrays go before the rest is read). Batching the 16 meshes into one call instead (what
``merge_plans`` could do) is slower: 41 ms of concatenation for the same engine time.

``specialize=False`` turns off culling, specialized kernels, batching and reuse: the same
colours bit for bit, except that a batch's own rebasing origin rounds float32 positions
differently, within the engine's fp32 tolerance of 1e-5 (docs/specialization.md).
"""

from __future__ import annotations

import time as _clock
from dataclasses import dataclass
from typing import Callable

import numpy as np
from pxr import Usd, UsdGeom

from ..usd import lights as usd_lights
from ..usd import materials as usd_materials
from ..usd import stage as usd_stage
from ..usd.mesh_inputs import ENGINE_ARGUMENT_ATTRIBUTES
from ..usd.stage import UsdInputError
from .batching import (
    EngineCall,
    EngineStream,
    Job,
    JobFailed,
    MeshPlan,
    ShadeStatistics,
    _call_of,
    engine_calls,
    own_calls,
    plan_jobs,
    run_calls,
    scene_position_error,
    rgba_summary,
    split_rgba,
    streamable,
    submit_calls,
)
from .frames import FrameReuse
from .options import ShadeOptions
from .scene import Scene, light_candidates, read_mesh, read_scene

__all__ = ["MeshShading", "StageShader", "OVERLAP_FRAMES", "FRAME_OVERLAP_VERTICES"]

#: Over frames, read the next frame while the engine shades this one (``shade_times``). Off: on
#: the 100-frame scenes of docs/pipeline.md (64,856 vertices a frame) it gained nothing (light
#: moves 668 ms serial against 694 ms overlapped, points animated 1,002 against 1,033, medians of
#: 10 interleaved rounds, load 3-5): a frame's call is short and its host side (Python, numpy)
#: needs the GIL the next frame's planning holds, so the two take turns instead of overlapping.
OVERLAP_FRAMES = False

#: Over frames, a frame whose engine calls shade fewer vertices runs them in this thread before
#: reading the next frame (no overlap): the engine's own ``parallel_threshold``, below which a
#: call is one launch of about half a millisecond, as long as a few handoffs of the GIL between
#: this thread's Python and the feeder's (each can wait up to the interpreter's switch interval).
FRAME_OVERLAP_VERTICES = 20_000

#: The share of a mesh's lit colours above which it is warned about as saturating (``usd.lights.clamp_warning``).
CLAMP_WARNING_FRACTION = 0.5


@dataclass
class MeshShading:
    """The lit colours of one mesh.

    Attributes:
        path: the mesh prim's path.
        colors: (N, 3) float32 RGB in [0, 1] (GL's colour sum; with opacity, views of one (N, 4) array).
        opacity: (N,) float32 alpha (the diffuse alpha).
        interpolation: "vertex" (N = points) or "faceVarying" (N = face corners).
        point_count: the mesh's number of points.
        lights: paths of the lights that light it.
        two_sided: the mesh is doubleSided (GL two-sided lighting).
        material_paths: the bound materials' paths ("" for GL's default material).
        normals_source: "primvars:normals", "normals", "faceted" or "smooth".
        opaque: every opacity is 1, when known (None: not known; the writer then looks).
    """

    path: str
    colors: np.ndarray
    opacity: np.ndarray
    interpolation: str
    point_count: int
    lights: tuple[str, ...] = ()
    two_sided: bool = False
    material_paths: tuple[str, ...] = ()
    normals_source: str = ""
    opaque: bool | None = None


def _engine_input_error(failure: JobFailed, file: str) -> UsdInputError:
    """An engine error as bad input naming the file, the mesh and (where one maps) the attribute."""
    message = " ".join(str(failure.error).split())
    argument = message.split("[", 1)[0].split(" ", 1)[0]
    return UsdInputError(message, file=file, prim=failure.job.path, attribute=ENGINE_ARGUMENT_ATTRIBUTES.get(argument))


class StageShader:
    """Shades a stage at one or more times, reusing what does not change between them.

    Args:
        stage: the composed stage.
        options: the run's options.
        frames: the number of times that will be shaded (reuse only pays for several).
        statistics: filled in with every engine call and mesh shaded, when given.
    """

    def __init__(self, stage: Usd.Stage, options: ShadeOptions, frames: int = 1, statistics: ShadeStatistics | None = None):
        self.stage = stage
        self.frames = frames
        # over frames, the next time's reading holds its warnings and notes back while the engine
        # shades this one (shade_times): they are routed here, given in the serial order
        self._route = _Route(options.warn) if OVERLAP_FRAMES and options.overlap and frames > 1 and options.warn is not None else None
        if self._route is not None:
            options = options.replace(warn=self._route)
        self.options = options
        self.statistics = statistics if statistics is not None else ShadeStatistics()
        self.warn = options.warning_sink()
        self.material_cache: dict = {}
        self.reuse = FrameReuse(stage, options.specialize and frames > 1)
        self._scene: Scene | None = None
        self._previous_reads: dict = {}  # a varying mesh's read at the last frame: its next read reuses what does not vary
        self.note = options.note_sink()
        self._eye_noted = False
        for message in usd_materials.materialx_warnings(stage):  # once per stage
            self.warn(f"{usd_stage.stage_file(stage)}: {message}")
        self._batch_arrays: dict = {}  # the last frame's batches' arrays (batching.engine_calls)
        self._drawn_prims: list | None = None  # the meshes drawn, when they cannot change over the frames
        self._reaches: dict = {}  # (id(SceneLight), mesh path) -> (the light, whether it reaches the mesh)
        #: wall seconds per stage over every time shaded: "scene" (viewer, lights), "read" (meshes:
        #: geometry, materials, engine inputs), "plan" (culling, jobs), "batch" (engine calls
        #: made), "shade" (the engine), "assemble" (colours per mesh); "textures" is the part of
        #: "read" that decoding texture files and averaging their images take
        self.timings: dict[str, float] = {}

    def _timed(self, stage: str, started: float) -> float:
        now = _clock.perf_counter()
        self.timings[stage] = self.timings.get(stage, 0.0) + (now - started)
        return now

    @property
    def viewer(self):
        """The viewer of the last scene read (None before any)."""
        return None if self._scene is None else self._scene.viewer

    def scene(self, time: Usd.TimeCode) -> Scene:
        """The scene inputs at ``time``; the lights and the viewer that may vary are read again, the others kept."""
        if self._scene is None or self.reuse.scene_varies:
            previous = self._scene if self.reuse.enabled else None  # over frames: what cannot vary is kept
            self._scene = read_scene(
                self.stage, time, self.options, self.warn, self.material_cache, previous=previous,
                static=None if previous is None else self.reuse.prim_static,
                viewer=previous.viewer if previous is not None and not self.reuse.cameras_vary else None,
            )
        else:
            self._scene.xform_cache = UsdGeom.XformCache(time)
        return self._scene

    def _needs_normals(self, candidates: list) -> bool:
        """False when no light reaches the mesh (its colours are emission and ambient only), unless
        its read is kept over frames while the lights may change (a light may appear later)."""
        if self.reuse.enabled and self.reuse.lights_vary:
            return True
        return any(reaches for _, _, reaches in candidates)

    def _mesh_prims(self, time: Usd.TimeCode) -> list[Usd.Prim]:
        """The meshes drawn at ``time``; over frames, found once when no visibility may vary."""
        if self._drawn_prims is not None:
            return self._drawn_prims
        prims = list(usd_stage.iter_mesh_prims(self.stage, time, purposes=self.options.purposes, warn=self.warn))
        if self.reuse.enabled and not self.reuse.visibility_varies:
            self._drawn_prims = prims
        return prims

    def _light_candidates(self, scene: Scene, path: str) -> list:
        """``light_candidates`` of a mesh; whether a light reaches it (light linking) is decided
        once per light object and mesh: over frames, again only for a light read again."""
        if scene.default_light is not None:
            return light_candidates(scene, path)
        if len(self._reaches) > 1 << 16:  # the lights of many frames ago
            self._reaches.clear()
        candidates = []
        for light in scene.scene_lights:
            entry = self._reaches.get((id(light), path))
            if entry is None or entry[0] is not light:  # the entry holds the light: its id is not reused meanwhile
                entry = self._reaches[(id(light), path)] = (light, usd_lights.light_reaches(light, path))
            candidates.append((light.path, light.light, entry[1]))
        return candidates

    def plans(self, time: Usd.TimeCode, on_mesh: Callable[[], None] | None = None,
              streaming: _Streaming | None = None) -> tuple[Scene, list[MeshPlan]]:
        """Every mesh's plan at ``time`` (inputs read, lights culled, jobs made); with ``streaming``,
        a large mesh is planned and its engine calls started as soon as it is read."""
        started = _clock.perf_counter()
        scene = self.scene(time)
        started = self._timed("scene", started)
        plans = []
        if streaming is not None:
            streaming.begin(scene, plans)
        prims = self._mesh_prims(time)
        for position, prim in enumerate(prims):
            path = str(prim.GetPath())
            candidates = self._light_candidates(scene, path)
            entry = self.reuse.read(path)
            if entry is not None:
                entry.follow_viewer(scene, self.options.specialize)
            else:
                self.statistics.mesh_reads += 1
                previous = self._previous_reads.get(path)
                materials = None
                if previous is not None and self.reuse.materials_static(prim, previous.mesh_materials.material_paths):
                    materials = previous.mesh_materials  # only its geometry varies (points animated)
                entry = read_mesh(self.stage, prim, time, scene, self.warn, self.options.specialize, self._needs_normals(candidates),
                                  previous=None if previous is None else previous.geometry, use_textures=self.options.textures,
                                  materials=materials)
                if self.reuse.enabled and entry is not None:
                    self._previous_reads[path] = entry
                if entry is not None:
                    self.reuse.keep_read(prim, entry)
            if entry is not None:
                light_paths = tuple(path for path, _, reaches in candidates if reaches)
                plans.append(MeshPlan(entry.geometry, entry.mesh_materials, entry.inputs, light_paths, candidates, entry.bounds))
                if streaming is not None:
                    streaming.read(len(plans) - 1, more=position + 1 < len(prims))
            if on_mesh is not None:
                on_mesh()
        started = self._timed("read", started)
        if streaming is not None:  # the streamed meshes' planning and assembling are not reading
            self.timings["read"] -= streaming.planning + streaming.assembling
            self.timings["plan"] = self.timings.get("plan", 0.0) + streaming.planning
        # the part of read that decoding texture files and averaging their images took (the run's so far)
        self.timings["textures"] = usd_materials.texture_seconds(self.material_cache)
        streamed = set() if streaming is None else streaming.meshes
        # the meshes whose calls are their own allow for their own rounding (None), whatever the others
        position_error = scene_position_error([plan for index, plan in enumerate(plans) if index not in streamed], self.options)
        try:
            for index, plan in enumerate(plans):
                if index in streamed:  # planned already; its error is raised in mesh order, as without streaming
                    if index in streaming.failures:
                        raise streaming.failures[index]
                    continue
                plan_jobs(plan, index, scene.model, self.options, None if own_calls(plan, self.options) else position_error)
        except JobFailed as failure:
            raise _engine_input_error(failure, scene.file) from None
        self._note_default_eye(scene, plans, set() if streaming is None else streaming.two_sided)
        self._timed("plan", started)
        return scene, plans

    def _note_default_eye(self, scene: Scene, plans: list[MeshPlan], two_sided_released: set) -> None:
        """Once: a stage without a camera whose colours depend on the viewer (local viewer,
        specular highlights, two-sided facing) is seen from GL's default eye."""
        if self._eye_noted or scene.viewer.camera is not None:
            return
        uses = []
        if scene.model.local_viewer:
            uses.append("the local viewer sits at the world origin")
        if any(job.key is not None and job.key.any_specular for plan in plans for job in plan.jobs):
            uses.append("specular highlights face +Z")
        if two_sided_released or any(plan.inputs is not None and plan.inputs.back_facing is not None for plan in plans):
            uses.append("two-sided meshes face +Z")
        if uses:
            self._eye_noted = True
            self.note(f"{scene.file}: the stage has no camera: the viewer is GL's default eye (the origin, looking down "
                      f"-Z): {'; '.join(uses)} (--camera PRIM chooses a camera)")

    def prime(self, time: Usd.TimeCode) -> None:
        """Plan ``time`` without shading it, as if it had just been shaded (a chunk of a longer range).

        The next ``shade`` then reuses the static meshes and batches the rest exactly as a run
        that shaded ``time`` would (a batch's rebasing origin depends on its meshes). A reused
        mesh whose colours come from before ``time`` is returned with ``colors`` and
        ``opacity`` None: its colours are those of the frame before (``warp_light.distributed``).
        """
        scene, plans = self.plans(time)
        for plan in plans:
            self.reuse.keep_result(plan, scene, _mesh_shading(plan, None))

    def engine_calls(self, time: Usd.TimeCode) -> list[EngineCall]:
        """The engine calls ``shade(time)`` would make (nothing reused, nothing run)."""
        _, plans = self.plans(time)
        return engine_calls([job for plan in plans for job in plan.jobs], self.options)

    def shade(self, time: Usd.TimeCode, on_mesh: Callable[[], None] | None = None) -> list[MeshShading]:
        """Every mesh's colours at ``time``; static meshes whose inputs did not change are reused.

        With ``ShadeOptions.overlap``, one time and no reuse, a large mesh (``batching.streamable``)
        is shaded in the engine's feeder thread while the next meshes are read (``_Streaming``):
        the same colours, statistics, warnings and errors, in the same order."""
        streaming = _Streaming(self) if self.options.overlap and self.frames == 1 and not self.reuse.enabled else None
        try:
            return self._shade(time, on_mesh, streaming)
        finally:
            if streaming is not None:
                streaming.stream.close()

    def shade_times(self, times: list[Usd.TimeCode], on_mesh: Callable[[], None] | None = None):
        """``(time, shade(time))`` for each time, in order (a generator).

        With ``OVERLAP_FRAMES`` and ``ShadeOptions.overlap`` over several times, the next time is read and planned in
        this thread while the engine shades this one in the feeder thread (the Warp launches
        release the GIL); the next time's warnings and errors are given after this time's
        results were taken, where the serial path gives them."""
        pipelined = self._route is not None and len(times) > 1
        upcoming = None  # the next time's (scene, plans), made while the engine ran
        for index, time in enumerate(times):
            state: dict = {}
            between = None
            if pipelined and index + 1 < len(times):
                def between(following=times[index + 1], state=state):
                    self._route.held = []
                    try:
                        state["plans"] = self.plans(following, on_mesh)
                    except Exception as error:  # raised where the serial path raises it: after this time
                        state["error"] = error  # (an interrupt is not held: it leaves at once, the feeder awaited)
                    finally:
                        state["held"], self._route.held = self._route.held, None
            if not pipelined:
                yield time, self.shade(time, on_mesh)
                continue
            results = self._shade(time, on_mesh, None, planned=upcoming, between=between)
            yield time, results
            upcoming = state.get("plans")
            for message in state.get("held", ()):
                self._route.give(message)
            if "error" in state:
                raise state["error"]

    def _finish(self, plan: MeshPlan, colors: np.ndarray, scene: Scene, warn, release: bool) -> MeshShading:
        """A mesh's colours, once all its jobs have run: emission added, clamping warned about."""
        self.statistics.mesh_shadings += 1
        colors = _with_emission(colors, plan.inputs.emission)
        summary = rgba_summary(colors)
        # clamp_warning's own pass only when it may warn: more than half the rows may be clamped
        if summary is None or summary[0] > CLAMP_WARNING_FRACTION * colors.shape[0]:
            saturated = usd_lights.clamp_warning(colors, plan.geometry.path, fraction=CLAMP_WARNING_FRACTION)
            if saturated is not None:
                warn(f"{scene.file}: {saturated}")
        # kept over frames (compared there): copies; else views of the engine's rows, which the
        # writer converts as fast as copies (usd.write.float_vt_array), without copying them first
        result = _mesh_shading(plan, colors, views=not self.reuse.enabled, opaque=None if summary is None else summary[1])
        self.reuse.keep_result(plan, scene, result)
        if release:
            plan.release()
        return result

    def _shade(self, time: Usd.TimeCode, on_mesh, streaming: _Streaming | None, planned: tuple | None = None,
               between: Callable[[], None] | None = None) -> list[MeshShading]:
        """shade(time); ``planned``: its plans, made already; ``between``: run while the engine
        runs this time's calls in the feeder thread (or, with no call, before assembling)."""
        scene, plans = planned if planned is not None else self.plans(time, on_mesh, streaming)
        results: list[MeshShading | None] = [None] * len(plans)
        jobs = []
        for index, plan in enumerate(plans):
            previous = self.reuse.previous_result(plan, scene) if self.reuse.enabled else None
            if previous is not None:
                results[index] = previous
                self.statistics.meshes_reused += 1
            else:
                jobs.extend(plan.jobs)
        started = _clock.perf_counter()
        streamed = streaming is not None and bool(streaming.meshes)
        calls = engine_calls([job for job in jobs if not streaming.stream.streamed(job)] if streamed else jobs, self.options,
                             self._batch_arrays if self.reuse.enabled else None)
        order = _serial_order(jobs, calls, streaming.stream) if streamed else None
        del jobs
        started = self._timed("batch", started)
        # each mesh's colours are assembled as soon as its last job has run; with nothing kept for
        # another time, its arrays are then released (MeshPlan.release): the inputs go mesh by mesh
        release = not self.reuse.enabled
        pending: dict[int, int] = {}
        for index, plan in enumerate(plans):
            if results[index] is None:
                pending[index] = len(plan.jobs)
        colors_per_mesh: dict[int, np.ndarray] = {}
        assembling = [0.0]

        def assemble(job, colors: np.ndarray | None) -> None:
            begun = _clock.perf_counter()
            pending[job.mesh] -= 1
            if colors is None:  # a streamed job: its mesh was assembled already, its warnings are given now
                if pending[job.mesh] == 0:
                    results[job.mesh], warnings = streaming.early.pop(job.mesh)
                    for message in warnings:
                        self.warn(message)
            else:
                if job.rows is None:
                    colors_per_mesh[job.mesh] = colors
                else:
                    rows = plans[job.mesh].inputs.positions.shape[0]
                    colors_per_mesh.setdefault(job.mesh, np.zeros((rows, 4), dtype=np.float32))[job.rows] = colors
                if pending[job.mesh] == 0:
                    results[job.mesh] = self._finish(plans[job.mesh], colors_per_mesh.pop(job.mesh), scene, self.warn, release)
            assembling[0] += _clock.perf_counter() - begun

        meanwhile = 0.0  # the seconds ``between`` took (not the engine's)
        try:
            if between is not None and sum(call.vertex_count for call in calls) < FRAME_OVERLAP_VERTICES:
                run_calls(calls, self.options, self.statistics, on_job=assemble)  # a small frame: no thread
                begun = _clock.perf_counter()
                between()
                meanwhile = _clock.perf_counter() - begun
            elif between is not None:
                meanwhile = _run_between(calls, self.options, self.statistics, assemble, between)
            elif order is None:
                run_calls(calls, self.options, self.statistics, on_job=assemble)
            else:  # the serial path's calls in its order: the streamed ones' outcomes, the others run now
                del calls
                drained = False
                for position, item in enumerate(order):
                    order[position] = None  # a batch's arrays go once it has run
                    if isinstance(item, Job):
                        self.statistics.calls.append(streaming.stream.ran(item))
                        assemble(item, None)
                        continue
                    if not drained:  # the engine is never called from two threads at once
                        streaming.stream.collect(everything=True)
                        drained = True
                    run_calls([item], self.options, self.statistics, on_job=assemble)
                    del item
        except JobFailed as failure:
            raise _engine_input_error(failure, scene.file) from None
        now = _clock.perf_counter()
        if streaming is not None:
            assembling[0] += streaming.assembling
        self.timings["shade"] = (self.timings.get("shade", 0.0) + (now - started) - assembling[0] - meanwhile
                                 + (0.0 if streaming is None else streaming.assembling))
        self.timings["assemble"] = self.timings.get("assemble", 0.0) + assembling[0]
        started = now
        for index, plan in enumerate(plans):
            if results[index] is None:  # a mesh with no rows to shade
                results[index] = _mesh_shading(plan, np.zeros((0, 4), np.float32))
        self._timed("assemble", started)
        return results  # type: ignore[return-value]


def _run_between(calls: list[EngineCall], options: ShadeOptions, statistics: ShadeStatistics, assemble, between) -> float:
    """Run the calls in the feeder thread while ``between()`` runs here, then assemble their
    colours here, in call order (the records, and the engine's error after the colours of the
    calls before it, as ``run_calls`` gives them); the seconds ``between`` took."""
    future = submit_calls(calls, options) if calls else None
    del calls
    begun = _clock.perf_counter()
    try:
        between()
    finally:
        meanwhile = _clock.perf_counter() - begun
        outcome = None if future is None else future.result()  # never raises: the engine's error is in it
    if outcome is not None:
        delivered, records, error = outcome
        statistics.calls.extend(records)
        for position, (job, colors) in enumerate(delivered):
            delivered[position] = None  # type: ignore[call-overload]
            assemble(job, colors)
        if error is not None:
            raise error
    return meanwhile


def _serial_order(jobs: list[Job], calls: list[EngineCall], stream: EngineStream) -> list:
    """The streamed jobs (``Job``) and the other calls, in the order ``engine_calls(jobs)`` would
    have made them all (a call where its first job is: a streamed job is a call of its own)."""
    position = {id(job): index for index, job in enumerate(jobs)}
    items = [(position[id(job)], job) for job in jobs if stream.streamed(job)]
    items += [(position[id(call.jobs[0])], call) for call in calls]
    items.sort(key=lambda item: item[0])
    return [item for _, item in items]


class _Route:
    """The run's warning sink over frames: passes each message on, or holds it (``held``, a
    list) while the next time is read ahead of the serial path's order."""

    def __init__(self, sink):
        self.sink = sink
        self.held: list[str] | None = None

    def __call__(self, message: str) -> None:
        if self.held is not None:
            self.held.append(message)
        else:
            self.sink(message)

    def give(self, message: str) -> None:
        self.sink(message)


class _Streaming:
    """One frame's streamed meshes (``StageShader.shade`` with ``overlap``): each large mesh is
    planned as soon as it is read and its calls run in the feeder thread (``EngineStream``)
    while the next meshes are read; finished calls are assembled in the caller's thread between
    reads (their arrays then go), their warnings kept for the serial path's place.

    Its planning errors are kept for their place in mesh order too (after every read), and once
    one failed no call more is started."""

    def __init__(self, shader: StageShader):
        self.shader = shader
        self.stream = EngineStream(self._colors)
        self.meshes: set[int] = set()  # the streamed meshes' indices
        self.failures: dict[int, JobFailed] = {}
        self.two_sided: set[int] = set()  # streamed meshes with a back side (their inputs go early)
        self.early: dict[int, tuple[MeshShading, list[str]]] = {}  # assembled meshes: colours, warnings to give
        self.planning = self.assembling = 0.0
        self._parts: dict[int, np.ndarray] = {}
        self._left: dict[int, int] = {}

    def begin(self, scene: Scene, plans: list[MeshPlan]) -> None:
        self.scene, self.plans = scene, plans

    def read(self, index: int, more: bool) -> None:
        """Mesh ``index`` was read: plan it and start its calls if it is large and more meshes are
        to be read (the last one has nothing to overlap with), then assemble what finished."""
        begun = _clock.perf_counter()
        options = self.shader.options
        plan = self.plans[index]
        if more and not self.failures and streamable(plan, options):
            self.meshes.add(index)
            if plan.inputs.back_facing is not None:
                self.two_sided.add(index)
            try:
                plan_jobs(plan, index, self.scene.model, options, None)  # own calls: its own rounding
            except JobFailed as failure:
                self.failures[index] = failure
            else:
                self._left[index] = len(plan.jobs)
                for job in plan.jobs:
                    self.stream.submit(_call_of([job], options))
        self.planning += _clock.perf_counter() - begun
        self.stream.collect()

    def _colors(self, job: Job, colors: np.ndarray) -> None:
        begun = _clock.perf_counter()
        plan = self.plans[job.mesh]
        if job.rows is not None:
            part = self._parts.get(job.mesh)
            if part is None:
                part = self._parts[job.mesh] = np.zeros((plan.inputs.positions.shape[0], 4), dtype=np.float32)
            part[job.rows] = colors
            colors = part
        self._left[job.mesh] -= 1
        if self._left[job.mesh] == 0:
            self._parts.pop(job.mesh, None)
            warnings: list[str] = []
            self.early[job.mesh] = (self.shader._finish(plan, colors, self.scene, warnings.append, release=True), warnings)
        self.assembling += _clock.perf_counter() - begun


def _with_emission(colors: np.ndarray, emission: np.ndarray | None) -> np.ndarray:
    """The shaded colours plus the per-vertex emission of textures (both sides), clamped to 1:
    GL's sum e + a + d + s clamped, as the materials' emission was zero (usd.vertex_material)."""
    if emission is None:
        return colors
    lit = colors.copy()
    lit[:, :3] = np.minimum(lit[:, :3] + emission.astype(np.float32), 1.0)
    return lit


def _mesh_shading(plan: MeshPlan, colors: np.ndarray | None, views: bool = False, opaque: bool | None = None) -> MeshShading:
    """A mesh's MeshShading of its (N, 4) colours: ``views`` of them, else copies (an (N, 3) view
    of (N, 4) rows is compared row by row, several times slower: over frames, where results are
    compared, copies)."""
    if colors is None:
        rgb, alpha = None, None
    elif views:
        rgb, alpha = colors[:, :3], colors[:, 3]
    else:
        rgb, alpha = split_rgba(colors)
    return MeshShading(
        path=plan.geometry.path,
        colors=rgb,
        opacity=alpha,
        opaque=opaque,
        interpolation=plan.inputs.interpolation,
        point_count=plan.geometry.point_count,
        lights=plan.light_paths,
        two_sided=plan.geometry.double_sided,
        material_paths=tuple(plan.mesh_materials.material_paths),
        normals_source=plan.geometry.normals_source,
    )
