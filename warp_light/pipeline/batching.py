"""Jobs, feature keys and batches: how a frame's meshes become engine calls (docs/specialization.md).

* A *job* is one side of one mesh (two-sided meshes have a front and a back job) with its
  lights culled exactly (``culling.cull_lights``: light linking, black, outside the spot cone,
  behind every face) when specializing; its feature key is that of the lights kept.
* Each job has the engine's call plan (``warp_light.plan.plan_call``: the feature key, the lights
  kept, the materials, the baked exponents). Jobs whose plans share a ``batch_key`` run as one
  :class:`EngineCall` of their merged plan (``merge_plans``: materials merged into one list
  selected per vertex, exponents decided for the whole call). Not in fp16
  (``ShadeOptions.batching``), and only meshes under ``BATCH_JOB_LIMIT`` vertices, in batches of
  at most ``BATCH_VERTEX_LIMIT`` (a large mesh gains nothing from a batch but its copy).
* :func:`run_calls` is the one place that calls the engine (``engine.run_plan``); it records
  every call (its ``kernel_name``) in a :class:`ShadeStatistics` when given one.
"""

from __future__ import annotations

import concurrent.futures
import os
import sys
import threading
import time as _clock
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..culling import CullResult, MeshBounds, cull_lights, precision_epsilons
from ..features import FeatureKey
from ..model import Light, LightModel, Material
from ..plan import CallPlan, merge_plans, plan_call
from ..usd.materials import MeshMaterials
from ..usd.mesh_inputs import MeshInputs
from ..usd.stage import MeshGeometry
from .options import ShadeOptions

__all__ = ["Job", "MeshPlan", "EngineCall", "EngineCallRecord", "ShadeStatistics", "JobFailed", "plan_jobs",
           "scene_position_error", "own_calls", "streamable", "engine_calls", "run_calls", "EngineStream", "submit_calls", "split_rgba", "rgba_summary",
           "STREAM_VERTICES"]


@dataclass
class Job:
    """One side of one mesh as one engine call would shade it."""

    mesh: int  # index of the mesh in the frame's list
    path: str  # the mesh prim's path (engine errors name it)
    rows: np.ndarray | None  # (N,) bool: the mesh's output rows; None: all of them
    positions: np.ndarray
    normals: np.ndarray
    materials: tuple[Material, ...]
    material_index: np.ndarray | None
    vertex_color: np.ndarray | None
    back: bool
    model: LightModel
    lights: tuple[Light, ...]
    plan: CallPlan | None = None

    @property
    def key(self) -> FeatureKey:
        """The feature key of the job's own plan."""
        return self.plan.key


@dataclass
class MeshPlan:
    """A mesh's inputs, its culled lights and its jobs at one time."""

    geometry: MeshGeometry
    mesh_materials: MeshMaterials
    inputs: MeshInputs
    light_paths: tuple[str, ...]  # the lights light linking lets reach it
    candidates: list  # (path, Light, reaches) of every light of the scene
    bounds: MeshBounds | None  # None when not specializing (no culling)
    cull: CullResult | None = None
    jobs: list[Job] = field(default_factory=list)
    reuse_signature: object = None  # what its colours depend on over frames (frames.FrameReuse), made once

    @property
    def kept_paths(self) -> tuple[str, ...]:
        if self.cull is None:
            return self.light_paths
        return tuple(self.candidates[i][0] for i in self.cull.kept_indices)

    def release(self) -> None:
        """Drop the mesh's arrays (geometry, engine inputs, the jobs' rows) once its colours are
        made and nothing will read them again (one time, no reuse): a 10M-vertex scene's
        inputs then go mesh by mesh as it is shaded, not all at the end. Afterwards only the
        jobs' plans, the lights and the culling remain."""
        self.geometry = self.inputs = self.bounds = None  # type: ignore[assignment]
        for job in self.jobs:
            job.rows = job.positions = job.normals = job.material_index = job.vertex_color = None  # type: ignore[assignment]


def plan_jobs(plan: MeshPlan, mesh: int, model: LightModel, options: ShadeOptions, position_error: float | None) -> None:
    """Cull the mesh's lights (when specializing) and split it into jobs, one per side."""
    inputs = plan.inputs
    materials = inputs.materials
    lights = [light for _, light, _ in plan.candidates]
    reaches = [reaches for _, _, reaches in plan.candidates]
    precision = options.engine_precision
    if options.specialize:
        plan.cull = cull_lights(
            plan.bounds, lights, materials, has_vertex_color=inputs.vertex_color is not None, reaches=reaches,
            precision=precision, position_error=position_error, length_error=options.length_error,
        )
        kept = plan.cull.kept
    else:  # everything enabled: light linking still decides (it is semantics, not culling)
        kept = tuple(light for light, reach in zip(lights, reaches) if reach)
    sides = [(False, None)] if inputs.back_facing is None else [(False, ~inputs.back_facing), (True, inputs.back_facing)]
    for back, rows in sides:
        if rows is not None and not rows.any():
            continue
        job = Job(
            mesh=mesh, path=plan.geometry.path, rows=rows,
            positions=_take(inputs.positions, rows), normals=_take(inputs.normals, rows), materials=materials,
            material_index=_take(inputs.material_index, rows), vertex_color=_take(inputs.vertex_color, rows),
            back=back, model=model, lights=kept,  # two-sided lighting is the back flag per call
        )
        try:
            job.plan = plan_call(
                kept, list(materials) if len(materials) > 1 else materials[0], model, vertex_count=job.positions.shape[0],
                back=back, has_material_index=job.material_index is not None, has_vertex_color=job.vertex_color is not None,
                precision=precision, specialize=options.specialize, approx=options.approximation,
            )
        except (ValueError, TypeError) as error:
            raise JobFailed(job, error) from None
        plan.jobs.append(job)


def _take(array: np.ndarray | None, rows: np.ndarray | None) -> np.ndarray | None:
    return array if array is None or rows is None else array[rows]


def _side_rows(plan: MeshPlan) -> list[int]:
    """The rows of the mesh's jobs, one per side that has any (``plan_jobs``' sides)."""
    back_facing = plan.inputs.back_facing
    if back_facing is None:
        return [plan.inputs.positions.shape[0]]
    back = int(np.count_nonzero(back_facing))
    return [rows for rows in (back_facing.shape[0] - back, back) if rows]


def own_calls(plan: MeshPlan, options: ShadeOptions) -> bool:
    """Every side of the mesh runs as an engine call of its own (not batching, or each side has
    ``BATCH_JOB_LIMIT`` rows or more): its calls rebase on its own bounds, so culling allows
    for its own rounding (position error None), whatever the other meshes (and the mesh can be
    shaded as soon as it is read: ``pipeline.shader``'s overlap)."""
    return not options.batching or all(rows >= BATCH_JOB_LIMIT for rows in _side_rows(plan))


def streamable(plan: MeshPlan, options: ShadeOptions) -> bool:
    """The mesh is shaded while the next meshes are read (``ShadeOptions.overlap``): its calls are
    its own (``own_calls``) and each has ``STREAM_VERTICES`` rows or more (a smaller call costs
    less than handing it to another thread)."""
    sides = _side_rows(plan)
    return bool(sides) and own_calls(plan, options) and all(rows >= STREAM_VERTICES for rows in sides)


def scene_position_error(plans: list[MeshPlan], options: ShadeOptions) -> float | None:
    """The rounding of positions culling must allow for in the meshes that may share an engine
    call (not ``own_calls``): the diagonal of all of them when batching (None: each mesh's own,
    culling's default, as for the meshes whose calls are their own)."""
    if not options.batching:
        return None
    plans = [plan for plan in plans if not own_calls(plan, options)]
    if not plans or plans[0].bounds is None:
        return None
    low = np.min([plan.bounds.low for plan in plans], axis=0)
    high = np.max([plan.bounds.high for plan in plans], axis=0)
    scalar_epsilon, wide_epsilon = precision_epsilons(options.engine_precision)
    with np.errstate(over="ignore", invalid="ignore"):
        diagonal = high - low
        length = float(np.sqrt(np.dot(diagonal, diagonal)))
    if not np.isfinite(length):  # beyond float64: the length of the quartered diagonal, scaled back (may be Inf)
        quarter = np.ldexp(high, -2) - np.ldexp(low, -2)
        largest = float(np.abs(quarter).max())
        length = 4.0 * largest * float(np.sqrt(np.dot(quarter / largest, quarter / largest)))
    return length * 2.0 * (scalar_epsilon + wide_epsilon)


# --------------------------------------------------------------------------------------
# Engine calls


@dataclass(frozen=True, eq=False)
class EngineCall:
    """One engine call of a frame: a call plan and its arrays, for one batch of jobs.

    ``call.run()`` (``engine.run_plan``) computes its (N, 4) colours. ``lights``, ``material``,
    ``model``, ``back``, ``precision``, ``specialize`` and ``approx`` are the arguments the plan
    was made from: ``warp_light.shade(*call.args, **call.kwargs)`` gives the same colours, and
    other precisions or approximations of the same call are ``kwargs`` replaced.
    """

    plan: CallPlan
    positions: np.ndarray
    normals: np.ndarray
    material_index: np.ndarray | None
    vertex_color: np.ndarray | None
    lights: tuple[Light, ...]
    material: Material | list
    model: LightModel
    back: bool
    precision: str
    specialize: bool
    approx: object
    jobs: tuple[Job, ...] = ()

    @property
    def key(self) -> FeatureKey:
        return self.plan.key

    @property
    def vertex_count(self) -> int:
        return int(self.positions.shape[0])

    @property
    def args(self) -> tuple:
        return (self.positions, self.normals, list(self.lights), self.material, self.model)

    @property
    def kwargs(self) -> dict:
        return dict(back=self.back, precision=self.precision, material_index=self.material_index,
                    vertex_color=self.vertex_color, specialize=self.specialize, approx=self.approx)

    def run(self) -> np.ndarray:
        from .. import engine  # imports Warp: only when a kernel runs

        return engine.run_plan(self.plan, self.positions, self.normals, material_index=self.material_index,
                               vertex_color=self.vertex_color)


@dataclass(frozen=True)
class EngineCallRecord:
    """What one engine call did: the Warp kernel launched (``CallPlan.kernel_name``), the plan
    (its key's tag, with the baked exponents), vertices and wall time (s)."""

    kernel: str
    plan: str
    vertices: int
    seconds: float


@dataclass
class ShadeStatistics:
    """What a run did, filled in by ``shade_stage(statistics=...)`` / ``shade_file``.

    Attributes:
        calls: one record per engine call, in order.
        mesh_shadings: meshes whose colours were computed (not reused).
        meshes_reused: meshes whose colours were reused from an earlier frame.
        mesh_reads: meshes read from the stage (static meshes are read once over frames).
    """

    calls: list[EngineCallRecord] = field(default_factory=list)
    mesh_shadings: int = 0
    meshes_reused: int = 0
    mesh_reads: int = 0

    @property
    def engine_calls(self) -> int:
        return len(self.calls)

    @property
    def engine_seconds(self) -> float:
        return sum(call.seconds for call in self.calls)

    @property
    def engine_vertices(self) -> int:
        return sum(call.vertices for call in self.calls)


class JobFailed(Exception):
    """The engine refused one job's arrays (a ValueError/TypeError naming its argument)."""

    def __init__(self, job: Job, error: Exception):
        super().__init__(str(error))
        self.job, self.error = job, error


def _concatenated(jobs: list[Job], name: str, kept: dict | None, fresh: dict | None) -> np.ndarray:
    """The jobs' ``name`` arrays (positions, normals) one after the other; taken from ``kept``
    (the previous frame's batches) when they are the very same arrays (a static mesh's)."""
    arrays = [getattr(job, name) for job in jobs]
    if kept is None:
        return np.concatenate(arrays)
    key = (name, tuple(id(array) for array in arrays))
    entry = kept.get(key)
    if entry is None or not all(a is b for a, b in zip(entry[0], arrays)):
        entry = (arrays, np.concatenate(arrays))  # the arrays are held: their ids stay theirs
    fresh[key] = entry
    return entry[1]


def _call_of(jobs: list[Job], options: ShadeOptions, kept: dict | None = None, fresh: dict | None = None) -> EngineCall:
    """The engine call of one batch: one job's plan as is, or several merged (``merge_plans``)."""
    first = jobs[0]
    common = dict(lights=first.lights, model=first.model, back=first.back, precision=options.engine_precision,
                  specialize=options.specialize, approx=options.approximation, jobs=tuple(jobs))
    if len(jobs) == 1:
        material = list(first.materials) if first.material_index is not None else first.materials[0]
        return EngineCall(first.plan, first.positions, first.normals, first.material_index, first.vertex_color,
                          material=material, **common)
    merged, maps = merge_plans([job.plan for job in jobs])
    indexed = len(merged.materials) > 1
    material_index = None
    if indexed:
        material_index = np.concatenate([
            remap[job.material_index] if job.material_index is not None else np.full(job.positions.shape[0], remap[0])
            for job, remap in zip(jobs, maps)
        ])
    vertex_color = None
    if first.vertex_color is not None:
        vertex_color = np.concatenate([_as_rgba_rows(job.vertex_color) for job in jobs])
    return EngineCall(
        merged, _concatenated(jobs, "positions", kept, fresh), _concatenated(jobs, "normals", kept, fresh),
        material_index, vertex_color, material=list(merged.materials) if indexed else merged.materials[0], **common,
    )


def _as_rgba_rows(colors: np.ndarray) -> np.ndarray:
    if colors.shape[1] == 4:
        return colors
    return np.concatenate([colors, np.ones((colors.shape[0], 1), dtype=colors.dtype)], axis=1)


#: A job of at least this many vertices is an engine call of its own: batching saves the per-call
#: overhead of small meshes, and for a large one would only copy its arrays into the batch's
#: (1M vertices in 16 meshes of 62,500: 38 ms and 48 MB of concatenation for the same engine time).
BATCH_JOB_LIMIT = 16_384

#: A mesh whose every job has at least this many vertices is shaded in the engine's feeder thread
#: while the caller reads the next meshes (``EngineStream``): a call of 16,384 vertices x 4
#: lights takes about 0.5 ms, ten times the cost of handing it to the thread.
STREAM_VERTICES = BATCH_JOB_LIMIT

#: A batch stops growing at this many vertices (the engine's own chunk, engine.MAX_AUTOMATIC_CHUNK):
#: many small meshes never make one concatenated copy of the whole scene.
BATCH_VERTEX_LIMIT = 1 << 20


def engine_calls(jobs: list[Job], options: ShadeOptions, batch_arrays: dict | None = None) -> list[EngineCall]:
    """The engine calls of a frame's jobs: when batching, jobs of under ``BATCH_JOB_LIMIT``
    vertices sharing a batch key are batched (up to ``BATCH_VERTEX_LIMIT`` vertices a batch),
    every other job is a call of its own; without batching, one call per job.

    Args:
        batch_arrays: over frames, a dict kept from call to call: the batches' concatenated
            positions and normals of the last frame, reused where a batch joins the same arrays
            again (static meshes); it then holds this frame's.
    """
    groups: dict = {}
    filling: dict = {}  # batch key -> (its group's key, vertices so far)
    for position, job in enumerate(jobs):
        vertices = job.positions.shape[0]
        if not options.batching or vertices >= BATCH_JOB_LIMIT:
            groups[position] = [job]
            continue
        batch_key = job.plan.batch_key  # once: it is made anew at each access
        group, total = filling.get(batch_key, (None, 0))
        if group is None or total + vertices > BATCH_VERTEX_LIMIT:
            group, total = ("batch", position), 0
            groups[group] = []
        groups[group].append(job)
        filling[batch_key] = (group, total + vertices)
    fresh = None if batch_arrays is None else {}
    calls = [_call_of(members, options, batch_arrays, fresh) for members in groups.values()]
    if batch_arrays is not None:
        batch_arrays.clear()
        batch_arrays.update(fresh)
    return calls


def _run(call: EngineCall, statistics: ShadeStatistics | None) -> np.ndarray:
    started = _clock.perf_counter()
    colors = call.run()
    if statistics is not None:
        statistics.calls.append(EngineCallRecord(call.plan.kernel_name, str(call.plan), call.vertex_count, _clock.perf_counter() - started))
    return colors


def run_calls(calls: list[EngineCall], options: ShadeOptions, statistics: ShadeStatistics | None = None,
              on_job: Callable[[Job, np.ndarray], None] | None = None) -> dict[int, np.ndarray]:
    """(N_j, 4) colours per job (keyed by ``id(job)``) of running the calls.

    When the engine refuses a batch (e.g. its extent is beyond the precision's range), each of
    its jobs runs alone.

    Args:
        on_job: when given, called with each job and its colours as soon as its call has run,
            instead of collecting them (the dict returned is then empty), and ``calls`` is
            consumed: each call leaves the list once it has run, so that a batch's arrays
            (and, once ``on_job`` released them, its jobs') are freed before the next call.

    Raises:
        JobFailed: the engine refused a single job.
    """
    colors: dict[int, np.ndarray] = {}
    deliver = on_job if on_job is not None else (lambda job, part: colors.__setitem__(id(job), part))
    position = 0
    while position < len(calls):
        call = calls[position]
        if on_job is not None:
            calls[position] = None  # type: ignore[call-overload]  # the caller's list no longer holds it
        position += 1
        try:
            result = _run(call, statistics)
        except (ValueError, TypeError) as error:
            if len(call.jobs) == 1:
                raise JobFailed(call.jobs[0], error) from None
            alone = [_call_of([job], options) for job in call.jobs]
            del call
            colors.update(run_calls(alone, options, statistics, on_job))
            continue
        jobs = call.jobs
        del call  # a batch's concatenated arrays go now, not at the next call
        ends = np.cumsum([job.positions.shape[0] for job in jobs])
        for job, part in zip(jobs, np.split(result, ends[:-1])):
            deliver(job, part)
        del jobs, result
    if on_job is not None:
        calls.clear()
    return colors


_feeder: "concurrent.futures.ThreadPoolExecutor | None" = None
_feeder_pid: int | None = None
_feeder_lock = threading.Lock()


def _feeder_thread():
    """The one thread that runs streamed engine calls (each still splits into chunks on the
    engine's own pool): made at the first large mesh streamed, then kept (idle, it costs nothing);
    made again in a forked child (the parent's thread is not there: its queue would never run)."""
    global _feeder, _feeder_pid
    with _feeder_lock:
        if _feeder is None or _feeder_pid != os.getpid():
            _feeder = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="warp-light-feeder")
            _feeder_pid = os.getpid()
        return _feeder


def _timed_run(call: EngineCall) -> tuple[np.ndarray, float]:
    started = _clock.perf_counter()
    colors = call.run()
    return colors, _clock.perf_counter() - started


def _delivered(calls: list[EngineCall], options: ShadeOptions) -> tuple[list, list, BaseException | None]:
    statistics = ShadeStatistics()
    delivered: list = []
    try:
        run_calls(calls, options, statistics, on_job=lambda job, colors: delivered.append((job, colors)))
    except BaseException as error:  # given back with the colours before it
        return delivered, statistics.calls, error
    return delivered, statistics.calls, None


def submit_calls(calls: list[EngineCall], options: ShadeOptions) -> concurrent.futures.Future:
    """``run_calls`` of the calls in the feeder thread: a future of ((job, colours) delivered in
    order, their records, the error that stopped them or None); it never raises itself."""
    from .. import engine  # Warp is initialized in the caller's thread (it redirects stderr meanwhile)

    engine._init_warp()
    return _feeder_thread().submit(_delivered, calls, options)


class EngineStream:
    """Engine calls of single jobs run one after the other in a feeder thread, while the caller
    goes on (reads the next meshes): the Warp launches release the GIL, so the engine's chunks
    and the caller's reading share the two cores.

    The caller collects the colours (``collect``, ``ran``) in its own thread: nothing of the
    pipeline but the engine call runs in the feeder. What a call did (its record, or the
    engine's error) is given back by ``ran`` where the serial path would have run it, so that
    statistics and errors come in the serial order.

    Args:
        on_colors: ``on_colors(job, colors)``, called in the caller's thread (from ``collect``
            or ``ran``) with each streamed job's (N, 4) colours, in submission order.
    """

    def __init__(self, on_colors: Callable[[Job, np.ndarray], None]):
        self._on_colors = on_colors
        self._pending: list[tuple[EngineCall, concurrent.futures.Future]] = []  # in submission order
        self._outcomes: dict[int, tuple[Job, object]] = {}  # id(job) -> (job, record or the engine's error)
        self._streamed: set[int] = set()

    def submit(self, call: EngineCall) -> None:
        """Run a single job's call in the feeder thread."""
        if not self._pending and not self._streamed:
            from .. import engine  # Warp is initialized in the caller's thread (it redirects stderr meanwhile)

            engine._init_warp()
        self._streamed.add(id(call.jobs[0]))
        self._pending.append((call, _feeder_thread().submit(_timed_run, call)))

    def streamed(self, job: Job) -> bool:
        return id(job) in self._streamed

    def collect(self, until: Job | None = None, everything: bool = False) -> None:
        """Deliver the finished calls' colours, in submission order: those done already, or every
        one up to ``until``'s call (waiting), or all (``everything``)."""
        while self._pending:
            call, future = self._pending[0]
            if until is None and not everything and not future.done():
                return
            del self._pending[0]
            job = call.jobs[0]
            try:
                colors, seconds = future.result()
            except BaseException as error:  # given back by ran(), where the serial path would raise it
                self._outcomes[id(job)] = (job, error)
            else:
                self._outcomes[id(job)] = (job, EngineCallRecord(call.plan.kernel_name, str(call.plan), call.vertex_count, seconds))
                del call
                self._on_colors(job, colors)
                del colors
            if until is not None and job is until:
                return

    def ran(self, job: Job) -> EngineCallRecord:
        """What a streamed job's call did (waiting for it); the engine's error is raised here,
        as a ``JobFailed`` for its ValueError or TypeError, as ``run_calls`` raises it."""
        if id(job) not in self._outcomes:
            self.collect(until=job)
        _, outcome = self._outcomes.pop(id(job))
        if isinstance(outcome, (ValueError, TypeError)):
            raise JobFailed(job, outcome) from None
        if isinstance(outcome, BaseException):
            raise outcome
        return outcome

    def close(self) -> None:
        """Cancel the calls not started, and wait for the one running (on errors: no engine call
        outlives the frame)."""
        for _, future in self._pending:
            future.cancel()
        for _, future in self._pending:
            if not future.cancelled():
                concurrent.futures.wait([future])
        self._pending.clear()
        self._outcomes.clear()


def split_rgba(colors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) RGB and (N,) alpha of (N, 4) colours, both contiguous float32 copies.

    Column by column: numpy copies an (N, 3) view of (N, 4) rows row by row, about 5x slower
    than three long strided columns (65,000 rows: 0.36 ms against 0.08 ms)."""
    rgb = np.empty((colors.shape[0], 3), dtype=np.float32)
    for column in range(3):
        rgb[:, column] = colors[:, column]
    return rgb, np.ascontiguousarray(colors[:, 3], dtype=np.float32)


#: float32 1.0's bits: a float32 x that is not NaN is >= 1.0 exactly when its bits as an int32 are >= these
_ONE_BITS = np.float32(1.0).view(np.int32)


def rgba_summary(colors: np.ndarray) -> tuple[int, bool] | None:
    """What two checks of a mesh's (N, 4) float32 lit colours need, in one pass over them: an
    upper bound of the rows with an RGB channel >= 1 (exact but for NaN rows, counted; the
    engine gives none) and whether every alpha is >= 1 (so exactly 1: the engine's colours are
    clamped to [0, 1]); None for other arrays.

    The compares give an (N, 4) bool array, each row's four bytes read as one uint32: its RGB
    bytes and its alpha byte are then tested by masks, where column passes over the float rows
    (usd.lights.clamp_warning, a min and max of the alpha column) take about twice as long."""
    if colors.ndim != 2 or colors.shape[1] != 4 or colors.dtype != np.float32 or not colors.flags.c_contiguous:
        return None
    if colors.shape[0] == 0:
        return 0, True
    rows = (colors.view(np.int32) >= _ONE_BITS).view(np.uint32)[:, 0]  # a row's 4 bools, one byte each
    rgb_mask, alpha_mask = (0x00FFFFFF, 0xFF000000) if sys.byteorder == "little" else (0xFFFFFF00, 0x000000FF)
    return int(np.count_nonzero(rows & rgb_mask)), bool(np.count_nonzero(rows & alpha_mask) == rows.shape[0])
