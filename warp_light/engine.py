"""shade() / shade_split(): the GL lighting equation on arrays, in Warp kernels on the CPU.

A call is planned once from the model objects (plan.plan_call: the feature key, the lights
kept, the baked exponents) and run (:func:`run_plan`): the arrays are validated, the
per-call constants packed on the host (kernels.pack_constants), and the plan's kernel launched;
positions are rebased on a local origin (the centre of their bounding box) in float64 before
they are narrowed to the kernel's precision, by the kernel itself for fp32 and fp64
(kernels.inputs; the host side of a call, per-thread scratch included: warp_light.host_call).

Both cores: one Warp CPU launch runs on one thread but releases the GIL, so large calls are
split into contiguous chunks launched from a persistent thread pool (``os.cpu_count()``
workers by default). Every vertex is computed by the same compiled code from the same
inputs, so results are bit-identical whatever the chunking. Small calls (fewer than
``parallel_threshold`` vertices) run in one launch in the calling thread.

Semantics are those of warp_light.reference (its docstring lists the choices for the
spec's undefined cases); precision notes are in warp_light.kernels.
"""

from __future__ import annotations

import concurrent.futures
import functools
import math
import os
import sys
import tempfile
import threading
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from . import arrays, header_cache, host_call, kernels
from .kernels import extent
from . import precision as precision_tables
from .model import Light, LightModel, Material
from .plan import CallPlan, plan_call
from .reference import Shaded

__all__ = ["shade", "shade_split", "run_plan", "configure", "Parallelism"]


@dataclass(frozen=True)
class Parallelism:
    """How calls are split across threads.

    Attributes:
        workers: threads of the launch pool (default: os.cpu_count()).
        parallel_threshold: calls with fewer vertices run in one launch in the calling thread.
        chunk_size: vertices per launch; None splits a call evenly over the workers.
    """

    workers: int = max(1, os.cpu_count() or 1)
    parallel_threshold: int = 20_000
    chunk_size: int | None = None


_settings = Parallelism()
_pool: concurrent.futures.ThreadPoolExecutor | None = None
_pool_pid: int | None = None  # the process that made _pool: a forked child has none of its threads
_pool_lock = threading.Lock()
_warp_ready = False
_loaded_kernels: set = set()


def configure(**changes) -> Parallelism:
    """Change how calls are split across threads; returns the previous settings.

    Args:
        **changes: fields of :class:`Parallelism` (workers, parallel_threshold, chunk_size).
    """
    global _settings, _pool
    previous = _settings
    updated = replace(_settings, **changes)
    if updated.workers < 1:
        raise ValueError(f"workers must be >= 1, got {updated.workers!r}")
    if updated.chunk_size is not None and updated.chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1 or None, got {updated.chunk_size!r}")
    with _pool_lock:
        if _pool is not None and updated.workers != previous.workers:
            _pool.shutdown(wait=True)
            _pool = None
        _settings = updated
    return previous


def _executor() -> concurrent.futures.ThreadPoolExecutor:
    """The chunks' thread pool, made again in a forked child (the parent's threads are not
    there: work queued to the inherited pool would wait forever)."""
    global _pool, _pool_pid
    with _pool_lock:
        if _pool is None or _pool_pid != os.getpid():
            _pool = concurrent.futures.ThreadPoolExecutor(max_workers=_settings.workers, thread_name_prefix="warp-light")
            _pool_pid = os.getpid()
        return _pool


def _init_warp():
    """Initialize Warp once, quietly (its banner and the CPU-only CUDA notice are dropped)."""
    global _warp_ready
    if _warp_ready:
        return
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    # Warp's native code prints a "no CUDA driver" warning to the stderr file descriptor;
    # capture it during init and pass on anything else.
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as captured:
        os.dup2(captured.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        captured.seek(0)
        for line in captured.read().decode(errors="replace").splitlines():
            if "CUDA driver" not in line:
                print(line, file=sys.stderr)
    header_cache.install()  # a new process's first compile reuses the precompiled Warp headers kept on disk
    _warp_ready = True


# --------------------------------------------------------------------------------------
# Host-side constants and kernels (cached: they depend on the plan's model objects only)


@functools.lru_cache(maxsize=256)
def _constants(key, lights, materials, model, origin, scale=1.0):
    """(constants, layout, points64) of a call, each array with its ctypes descriptor for the
    recorded launches (built once here instead of once per launch)."""
    import warp as wp

    constants, layout = kernels.pack_constants(key, lights, materials, model, origin, scale)
    _, wide, _, _ = kernels.scalar_types(key.precision)
    points64 = kernels.pack_points64(key, lights, model, origin, scale)
    if points64 is not None:
        points64 = wp.array(points64, dtype=wp.float64, device="cpu")
    constants = wp.array(constants, dtype=wide, device="cpu")
    return _Packed(constants, layout, points64, constants.__ctype__(), None if points64 is None else points64.__ctype__())


@dataclass(frozen=True)
class _Packed:
    constants: object  # wp.array of the wide type
    layout: object  # kernels.ConstantLayout
    points64: object  # wp.array of float64, or None
    constants_ctype: object
    points64_ctype: object


_identity_constants: dict = {}


def _plan_constants(plan: CallPlan, origin: tuple, scale: float) -> _Packed:
    """_constants of a plan, found by the plan object's identity first (hashing its lights
    and materials costs more than a small call's kernel); the entry holds the plan, so that
    its id is not reused while the entry lives."""
    entry = _identity_constants.get(id(plan))
    if entry is not None and entry[0] is plan and entry[1] == origin and entry[2] == scale:
        return entry[3]
    packed = _constants(plan.key, plan.lights, plan.materials, plan.model, origin, scale)
    if len(_identity_constants) >= 256:
        _identity_constants.clear()
    _identity_constants[id(plan)] = (plan, origin, scale, packed)
    return packed


def _kernel(plan: CallPlan):
    entry = _plan_kernels.get(id(plan))  # by identity first: kernel_name hashes the key
    if entry is not None and entry[0] is plan:
        return entry[1]
    import warp as wp

    kernel = kernels.kernel_for(plan)
    if plan.kernel_name not in _loaded_kernels:
        # Load (compile or fetch from the cache) in this thread, before any pool thread launches.
        wp.load_module(kernel.module, device="cpu")
        if plan.vertex_count >= host_call.BOUNDS_KERNEL_ROWS:  # and the bounds' kernels (warmup compiles them too)
            extent.load("float32")
            extent.load("float64")
        header_cache.save_new_headers()
        _loaded_kernels.add(plan.kernel_name)
    if len(_plan_kernels) >= 256:
        _plan_kernels.clear()
    _plan_kernels[id(plan)] = (plan, kernel)  # holds the plan: its id is not reused meanwhile
    return kernel


_plan_kernels: dict = {}


# --------------------------------------------------------------------------------------
# Launching


#: Largest chunk of an evenly split call (vertices): bounds the lanes the host prepares at
#: once (24 bytes a vertex in fp32), so that a 10M-vertex call stays within twice the size
#: of its inputs and outputs.
MAX_AUTOMATIC_CHUNK = 1 << 20


def _chunk_bounds(count: int, settings: Parallelism, width: int = 1) -> list[tuple[int, int]]:
    """Contiguous (start, stop) chunks of a call; every start is a multiple of ``width``
    (the kernel's lanes), so that chunks tile the lane groups of one launch exactly."""
    if count < settings.parallel_threshold or (settings.workers == 1 and settings.chunk_size is None):
        return [(0, count)]
    size = settings.chunk_size or min(-(-count // settings.workers), MAX_AUTOMATIC_CHUNK)
    size = -(-size // width) * width
    return [(start, min(start + size, count)) for start in range(0, count, size)]


def run_plan(
    plan: CallPlan,
    positions: np.ndarray,
    normals: np.ndarray,
    *,
    material_index: np.ndarray | None = None,
    vertex_color: np.ndarray | None = None,
    out_dtype=np.float32,
) -> np.ndarray | Shaded:
    """Shade the vertices of a call plan (warp_light.plan.plan_call or merge_plans).

    Args:
        plan: the call's plan; ``plan.vertex_count`` rows are shaded.
        positions, normals: (N, 3) arrays, as for :func:`shade`.
        material_index: (N,) integers selecting one of ``plan.materials`` per vertex
            (required when the plan is indexed).
        vertex_color: (N, 3|4) colours, exactly when the plan was made with has_vertex_color.
        out_dtype: numpy.float32 (default) or numpy.float64.

    Returns:
        (N, 4) colours, or Shaded(primary, secondary) when the plan is split (``plan.key.split``).
    """
    if not isinstance(plan, CallPlan):
        raise TypeError(f"plan must be a CallPlan (warp_light.plan.plan_call), got {plan!r}")
    key = plan.key
    positions = arrays.vertex_array("positions", positions, (3,), None)
    count = positions.shape[0]
    if count != plan.vertex_count:
        raise ValueError(f"positions has {count} rows, but the plan is for vertex_count={plan.vertex_count}")
    normals = arrays.vertex_array("normals", normals, (3,), count)
    if vertex_color is not None:
        if not key.vertex_color:
            raise ValueError("vertex_color was given, but the plan was made without has_vertex_color")
        vertex_color = arrays.vertex_array("vertex_color", vertex_color, (3, 4), count)
    elif key.vertex_color:
        raise ValueError("vertex_color (N, 3|4) is required: the plan was made with has_vertex_color")
    if material_index is not None:
        material_index = arrays.material_index_array(material_index, count, len(plan.materials))
    elif key.indexed_material:
        raise ValueError(f"material_index (N,) is required to select the plan's {len(plan.materials)} materials")

    return _run_checked(plan, positions, normals, material_index, vertex_color, out_dtype)


def _out_dtype(out_dtype) -> np.dtype:
    if out_dtype is np.float32:
        return _FLOAT32
    try:
        out_dtype = np.dtype(out_dtype)
    except TypeError:
        raise TypeError(f"out_dtype must be numpy.float32 or numpy.float64, got {out_dtype!r}") from None
    if out_dtype not in (np.float32, np.float64):
        raise ValueError(f"out_dtype must be numpy.float32 or numpy.float64, got {out_dtype}")
    return out_dtype


_FLOAT32 = np.dtype(np.float32)


def _limits(precision: str) -> tuple:
    """(kernel output dtype, largest normal component, largest rebased coordinate) of a precision."""
    limits = _LIMITS.get(precision)
    if limits is None:
        limits = _LIMITS[precision] = (precision_tables.output_dtype(precision), precision_tables.squared_length_limit(precision),
                                       precision_tables.coordinate_limit(precision))
    return limits


_LIMITS: dict = {}


def _run_checked(plan: CallPlan, positions, normals, material_index, vertex_color, out_dtype):
    """run_plan on arrays whose shapes and dtypes are checked (finiteness is checked here)."""
    key = plan.key
    precision = key.precision
    split = key.split
    count = positions.shape[0]
    out_dtype = _out_dtype(out_dtype)
    kernel_dtype, normal_limit, coordinate_limit = _limits(precision)
    # whole lane groups are written: the rows past N are padding, returned as views of N rows
    padded = -(-count // plan.lane_width) * plan.lane_width
    primary = np.empty((padded, 4), dtype=kernel_dtype)
    secondary = np.empty((padded, 4), dtype=kernel_dtype) if split else None
    if count == 0:
        return _result(primary, secondary, split, out_dtype, count)

    host_lanes = precision == "fp16"  # else the kernel reads the arrays (kernels.inputs)
    staged = host_call.stage(positions, normals if host_lanes else None)  # a small call's float64 copy, or None
    # Python numbers: a call's few scalars cost less so
    if count >= host_call.BOUNDS_KERNEL_ROWS:
        _init_warp()  # (the bounds' kernel)
    (low_x, low_y, low_z), (high_x, high_y, high_z) = host_call.position_bounds(positions, staged)
    if not math.isfinite(low_x + low_y + low_z + high_x + high_y + high_z):  # NaN and Inf reach the bounds (or overflow it)
        arrays.check_finite_rows("positions", positions)
    if host_lanes:
        huge = host_call.has_huge_normal(normals, staged, normal_limit)  # checks finiteness too
        kernel_positions, kernel_normals = positions, normals
    else:
        _, _, stored, _ = kernels.scalar_types(precision)
        kernel_positions = host_call.kernel_input(positions, np.float64)  # (the host's rebase was in float64)
        kernel_normals = host_call.kernel_input(normals, stored)
        # float32 and float64 normals are bounded by the kernel (a flag checked after the launch);
        # others were converted above, and are checked on what the caller gave, as before
        huge = False if kernel_normals.dtype == normals.dtype else arrays.has_huge_component(normals, normal_limit)
    normalize_on_host = huge or host_lanes
    deferred = not host_lanes and kernel_normals.dtype == normals.dtype  # the normals' check waits for the flag
    if vertex_color is not None:
        try:
            arrays.check_finite_rows("vertex_color", vertex_color)
        except ValueError:
            if deferred:  # a normals error comes first, as it did
                arrays.has_huge_component(normals, normal_limit)
            raise
    # halves first: low + high overflows for coordinates beyond 9e307
    origin = (low_x * 0.5 + high_x * 0.5, low_y * 0.5 + high_y * 0.5, low_z * 0.5 + high_z * 0.5)
    extent = max(high_x - origin[0], high_y - origin[1], high_z - origin[2])
    if extent > coordinate_limit:
        if deferred:  # the errors in their order: normals (vertex colours were checked), then the extent
            arrays.has_huge_component(normals, normal_limit)
        arrays.check_extent(extent, precision)  # raises, naming the limit
    scale = precision_tables.position_scale(precision, extent) if precision == "fp16" else 1.0

    _init_warp()
    kernel = _kernel(plan)
    packed = _plan_constants(plan, origin, scale)
    outputs = ((8, primary), (9, secondary)) if split else ((7, primary),)  # kernel argument indices
    if count < _settings.parallel_threshold:  # _chunk_bounds' single chunk, without building it
        bounds = None
    else:
        bounds = _chunk_bounds(count, _settings, plan.lane_width)
    call = host_call.Call(key, kernel, packed, kernel_positions, staged, normals if normalize_on_host else kernel_normals,
                          normalize_on_host, origin, material_index, vertex_color, outputs, scale=scale,
                          chunks=1 if bounds is None else len(bounds))
    _run_chunks(call, count, bounds)
    if deferred:
        if call.flags.raised():  # a normal beyond the kernel's limit, or not finite (its group was not shaded)
            arrays.has_huge_component(normals, normal_limit)  # raises naming the row when not finite
            # else a component is beyond the limit (has_huge_component's sum-of-squares shortcut may
            # round it within when it is within an ulp or so): normalized on the host
            huge = True
        if huge:  # again, normalized on the host (the colours of the first launch are overwritten)
            call = host_call.Call(key, kernel, packed, kernel_positions, None, normals, True, origin, material_index,
                                  vertex_color, outputs, chunks=1 if bounds is None else len(bounds))
            _run_chunks(call, count, bounds)
    return _result(primary, secondary, split, out_dtype, count)


def _run_chunks(call: host_call.Call, count: int, bounds: list | None) -> None:
    """Run a call's chunks: in this thread when there is one (bounds None: the whole call)."""
    if bounds is None or len(bounds) == 1:
        call.run(0, count)
    else:
        futures = [_executor().submit(call.run, start, stop, slot) for slot, (start, stop) in enumerate(bounds)]
        for future in futures:
            future.result()


def _shade(positions, normals, lights, material, model, split, back, back_material, precision, material_index, vertex_color,
           out_dtype, specialize, approx):
    """shade / shade_split: plan_call, then run_plan (the arrays are checked first)."""
    positions = arrays.vertex_array("positions", positions, (3,), None)
    count = positions.shape[0]
    normals = arrays.vertex_array("normals", normals, (3,), count)
    if vertex_color is not None:
        vertex_color = arrays.vertex_array("vertex_color", vertex_color, (3, 4), count)
    plan = plan_call(
        lights, material, model, vertex_count=count, back=back, back_material=back_material,
        has_material_index=material_index is not None, has_vertex_color=vertex_color is not None, precision=precision,
        split=split, specialize=specialize, approx=approx,
    )
    if material_index is not None:
        material_index = arrays.material_index_array(material_index, count, len(plan.materials))
    return _run_checked(plan, positions, normals, material_index, vertex_color, out_dtype)


def _result(primary, secondary, split: bool, out_dtype, count: int):
    # fp64 kernels write float64; the API returns float32 unless float64 is asked for.
    primary = primary[:count].astype(out_dtype, copy=False)
    if split:
        return Shaded(primary, secondary[:count].astype(out_dtype, copy=False))
    return primary


def shade(
    positions: np.ndarray,
    normals: np.ndarray,
    lights: Sequence[Light],
    material: Material | Sequence[Material] = Material(),
    model: LightModel = LightModel(),
    *,
    back: bool = False,
    back_material: Material | Sequence[Material] | None = None,
    precision: str = "fp32",
    material_index: np.ndarray | None = None,
    vertex_color: np.ndarray | None = None,
    out_dtype=np.float32,
    specialize: bool = True,
    approx=None,
) -> np.ndarray:
    """Light every vertex by OpenGL 2.1's fixed-function equation (section 2.14.1).

    Args:
        positions: (N, 3) vertex positions in eye (or world) coordinates, any real dtype;
            float64 keeps precision far from the origin (the engine rebases on the centre
            of their bounding box in float64 before narrowing).
        normals: (N, 3) normals, any length (normalized here, GL_NORMALIZE).
        lights: the enabled lights, any number.
        material: the front material, or a list selected per vertex by ``material_index``.
        model: the light model (scene ambient, viewer, separate specular).
        back: shade the back side of two-sided lighting (normals negated, ``back_material``
            if given).
        back_material: the back material(s).
        precision: "fp32" (default), "fp64" or "fp16" (see warp_light.kernels).
        material_index: (N,) integers selecting a material of the list per vertex.
        vertex_color: (N, 3|4) colours replacing ambient and diffuse (GL_COLOR_MATERIAL
            with AMBIENT_AND_DIFFUSE; alpha 1 when 3 components).
        specialize: True (default) compiles only the terms this call needs; False runs the
            "everything enabled" kernel (every term, every light; plan.plan_call), for comparisons.
        approx: approximations trading accuracy for speed, "NAME[,NAME]" or a
            warp_light.approx.Approx (names and error bounds there); None (default) is exact.

        out_dtype: numpy.float32 (default, the API contract) or numpy.float64 (keeps the
            accuracy of "fp64", whose kernels compute and write float64).

    Returns:
        (N, 4) of ``out_dtype``: the colour GL shows, the colour sum of the clamped primary
        and secondary colours, alpha = the diffuse alpha.

    Raises:
        TypeError: an argument of the wrong type or dtype.
        ValueError: a wrong shape, a non-finite value (naming the first bad row), a
            material index out of range, or an unknown precision.
    """
    return _shade(positions, normals, lights, material, model, False, back, back_material, precision, material_index,
                  vertex_color, out_dtype, specialize, approx)


def shade_split(
    positions: np.ndarray,
    normals: np.ndarray,
    lights: Sequence[Light],
    material: Material | Sequence[Material] = Material(),
    model: LightModel = LightModel(),
    *,
    back: bool = False,
    back_material: Material | Sequence[Material] | None = None,
    precision: str = "fp32",
    material_index: np.ndarray | None = None,
    vertex_color: np.ndarray | None = None,
    out_dtype=np.float32,
    specialize: bool = True,
    approx=None,
) -> Shaded:
    """As :func:`shade`, but returns the primary and secondary colours separately.

    Returns:
        Shaded(primary, secondary), each (N, 4) of ``out_dtype``, clamped to [0, 1]; secondary is
        the specular part when ``model.separate_specular`` is on, else (0, 0, 0, 1).
    """
    return _shade(positions, normals, lights, material, model, True, back, back_material, precision, material_index,
                  vertex_color, out_dtype, specialize, approx)
