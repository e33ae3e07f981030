"""The lanes kernel's building blocks: types, names, and Warp functions on lanes.

A lane holds one value per vertex of a kernel thread (W = precision.lane_width vertices),
in a fixed-length Warp vector, so that clang vectorizes across vertices. Per-lane operations
that Warp has no vector form for (sqrt, division, selects) are small functions looping over
the lanes (kernel.MODULE_OPTIONS: clang unrolls them). Every Warp function here is named
after its factory's cache key (``warp_function``, the same digest as CallPlan.kernel_name):
Warp keys functions by name, and two specialisations must never share one.
"""


import functools

import warp as wp

from .. import precision as precision_tables
from ..model import ZERO_LENGTH_SQUARED
from ..plan import name_digest
from ..precision import HALF_MAX as _HALF_MAX
from .layout import VIEWER64

__all__ = [
    "HALF_VECTOR_REDO_SQUARED",
    "constant_loader",
    "lane_helpers",
    "lane_types",
    "output_type",
    "scalar_helpers",
    "scalar_types",
    "warp_function",
]

#: fp32's half vector is redone in float64 for the lanes where |h|^2 (before normalization,
#: |VP_pli + VP_e|^2, in [0, 4]) is below this: there the float32 sum loses digits (see
#: kernels/__init__.py); elsewhere float32 is as accurate as the fp64 reference needs.
HALF_VECTOR_REDO_SQUARED = 1.0 / 16.0


def warp_function(function, cache_key: tuple):
    """``wp.func(function)`` named ``<its name>_<digest of cache_key>``.

    ``cache_key`` is what the factory generating ``function`` is cached by (its arguments):
    equal keys give equal code, and distinct keys distinct names (Warp keys functions by name).
    """
    function.__name__ = function.__qualname__ = f"{function.__name__}_{name_digest(cache_key)}"
    return wp.func(function)


def scalar_types(precision: str):
    """(scalar, wide, numpy scalar, numpy wide) types of a precision (warp_light.precision's tables)."""
    return _scalar_types(precision)


@functools.cache
def _scalar_types(precision: str):
    return (
        getattr(wp, precision_tables.scalar_type_name(precision)),
        getattr(wp, precision_tables.wide_type_name(precision)),
        precision_tables.scalar_dtype(precision),
        precision_tables.wide_dtype(precision),
    )


def output_type(precision: str):
    """The Warp type of the returned colours (precision.output_dtype)."""
    return getattr(wp, precision_tables.output_type_name(precision))


@functools.cache
def lane_types(precision: str, width: int):
    """(stored lanes, wide lanes, int32 lanes) Warp vector types of a precision and width."""
    scalar, wide, _, _ = scalar_types(precision)
    return wp.types.vector(width, scalar), wp.types.vector(width, wide), wp.types.vector(width, wp.int32)


@functools.cache
def scalar_helpers(precision: str):
    """Warp functions on single values of one precision's wide type: a 3-vector load, the
    zero-length-aware normalization."""
    _, wide, _, _ = scalar_types(precision)
    vec3w = wp.types.vector(3, wide)
    tiny = wide(ZERO_LENGTH_SQUARED)
    name = functools.partial(warp_function, cache_key=("scalar", precision))

    @name
    def load3(constants: wp.array(dtype=wide), offset: int) -> vec3w:
        return vec3w(constants[offset], constants[offset + 1], constants[offset + 2])

    @name
    def normalize_or_zero(vector: vec3w) -> vec3w:
        # reference.py's rule: shorter than 2^-126 (squared) has no direction.
        length_squared = wp.dot(vector, vector)
        if length_squared >= wp.static(tiny):
            return vector * (wide(1.0) / wp.sqrt(length_squared))
        return vec3w(wide(0.0))

    return {"load3": load3, "normalize_or_zero": normalize_or_zero}


# --------------------------------------------------------------------------------------
# The rsqrt approximation (warp_light.approx): the bit-trick reciprocal square root


_RSQRT_SNIPPETS = {
    "float32": """
    float half_x = 0.5f * x;
    int32_t bits;
    memcpy(&bits, &x, sizeof(bits));
    bits = 0x5f3759df - (bits >> 1);
    float y;
    memcpy(&y, &bits, sizeof(y));
    y = y * (1.5f - half_x * y * y);
    return y * (1.5f - half_x * y * y);
""",
    "float64": """
    double half_x = 0.5 * x;
    int64_t bits;
    memcpy(&bits, &x, sizeof(bits));
    bits = 0x5fe6eb50c7b537a9LL - (bits >> 1);
    double y;
    memcpy(&y, &bits, sizeof(y));
    y = y * (1.5 - half_x * y * y);
    return y * (1.5 - half_x * y * y);
""",
}


@functools.cache
def _rsqrt_function(precision: str):
    # Warp reads a native function's return type only under the decorator syntax, so these
    # two are named by hand: one per wide type, the whole of their cache key.
    if scalar_types(precision)[1] is wp.float32:

        @wp.func_native(_RSQRT_SNIPPETS["float32"])
        def approx_rsqrt_float32(x: wp.float32) -> wp.float32: ...

        return approx_rsqrt_float32

    @wp.func_native(_RSQRT_SNIPPETS["float64"])
    def approx_rsqrt_float64(x: wp.float64) -> wp.float64: ...

    return approx_rsqrt_float64


# --------------------------------------------------------------------------------------
# Unchecked loads of the packed constants


@functools.cache
def constant_loader(precision: str):
    """The wp.func ``load(constants, offset) -> wide``: ``constants[offset]`` without Warp's indexing.

    Warp's ``array[i]`` wraps negative indices and multiplies by the array's run-time stride:
    about five integer instructions per load, which clang's SLP vectorizer partly packs into
    vector shuffles; a light reads about 20 constants per lane group. Unchecked, the fp32 light
    loop (1M x 8 spotlights) has 408 instructions instead of 455, and llvm-mca puts it at 185
    cycles per iteration instead of 221 (docs/performance-levers.md). The packed constants are
    one contiguous 1-D array the engine builds from pack_constants, and every offset the
    kernels compute is inside it, so the element is ``data[offset]``.
    """
    # Warp reads a native function's return type only under the decorator syntax, so these
    # two are named by hand: one per wide type, the whole of their cache key.
    if scalar_types(precision)[1] is wp.float32:

        @wp.func_native("return constants.data[offset];")
        def load_constant_float32(constants: wp.array(dtype=wp.float32), offset: int) -> wp.float32: ...

        return load_constant_float32

    @wp.func_native("return constants.data[offset];")
    def load_constant_float64(constants: wp.array(dtype=wp.float64), offset: int) -> wp.float64: ...

    return load_constant_float64


@functools.cache
def _normalize_rsqrt(precision: str):
    wide = scalar_types(precision)[1]
    vec3w = wp.types.vector(3, wide)
    tiny = wide(ZERO_LENGTH_SQUARED)
    rsqrt = _rsqrt_function(precision)

    def normalize_or_zero_rsqrt(vector: vec3w) -> vec3w:
        # the exact helper's zero-length rule, with the approximate reciprocal square root
        length_squared = wp.dot(vector, vector)
        if length_squared >= wp.static(tiny):
            return vector * wp.static(rsqrt)(length_squared)
        return vec3w(wide(0.0))

    return warp_function(normalize_or_zero_rsqrt, cache_key=("rsqrt", precision))




# --------------------------------------------------------------------------------------
# Lanes


@functools.cache
def lane_helpers(precision: str, width: int, rsqrt: bool = False):
    """Warp functions on lanes (one value per vertex of a thread) of one precision and width."""
    scalar, wide, _, _ = scalar_types(precision)
    stored, lanes, int_lanes = lane_types(precision, width)
    vec3w = wp.types.vector(3, wide)
    tiny = wide(ZERO_LENGTH_SQUARED)
    redo = wide(HALF_VECTOR_REDO_SQUARED)
    is_half = precision == "fp16"
    half_max = wide(_HALF_MAX)
    approx_normalize = _normalize_rsqrt(precision) if rsqrt else scalar_helpers(precision)["normalize_or_zero"]
    name = functools.partial(warp_function, cache_key=("lanes", precision, width, rsqrt))
    load = constant_loader(precision)

    @name
    def widen(values: stored) -> lanes:
        if wp.static(is_half):
            result = lanes()
            for j in range(wp.static(width)):
                result[j] = wide(values[j])
            return result
        else:
            return values

    @name
    def inverse_length(length_squared: lanes) -> lanes:
        # reference.py's rule: shorter than 2^-126 (squared) has no direction.
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wp.where(length_squared[j] >= wp.static(tiny), wide(1.0) / wp.sqrt(length_squared[j]), wide(0.0))
        return result

    @name
    def normalize3(x: lanes, y: lanes, z: lanes):
        if wp.static(rsqrt):  # warp_light.approx's normalization, lane by lane
            rx = lanes()
            ry = lanes()
            rz = lanes()
            for j in range(wp.static(width)):
                unit = wp.static(approx_normalize)(vec3w(x[j], y[j], z[j]))
                rx[j] = unit[0]
                ry[j] = unit[1]
                rz[j] = unit[2]
            return rx, ry, rz
        else:
            inverse = inverse_length(wp.cw_mul(x, x) + wp.cw_mul(y, y) + wp.cw_mul(z, z))
            return wp.cw_mul(x, inverse), wp.cw_mul(y, inverse), wp.cw_mul(z, inverse)

    @name
    def dot3(ax: lanes, ay: lanes, az: lanes, bx: lanes, by: lanes, bz: lanes) -> lanes:
        return wp.cw_mul(ax, bx) + wp.cw_mul(ay, by) + wp.cw_mul(az, bz)

    @name
    def lane_sqrt(values: lanes) -> lanes:
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wp.sqrt(values[j])
        return result

    @name
    def reciprocal_floored(values: lanes) -> lanes:
        # attenuation's 1 / max(denominator, 2^-126)
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wide(1.0) / wp.max(values[j], wp.static(tiny))
        return result

    @name
    def select_at_least(values: lanes, threshold: wide, chosen: lanes) -> lanes:
        # chosen where values >= threshold, else 0
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wp.where(values[j] >= threshold, chosen[j], wide(0.0))
        return result

    @name
    def select_below(values: lanes, threshold: wide, chosen: lanes, otherwise: lanes) -> lanes:
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wp.where(values[j] < threshold, chosen[j], otherwise[j])
        return result

    @name
    def specular_gate(n_dot_l: lanes, half_length: lanes, values: lanes) -> lanes:
        # f_i: no specular where n . VP_pli is 0; a zero half vector (length 0) has no direction.
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wp.where(n_dot_l[j] != wide(0.0), wp.where(half_length[j] > wide(0.0), values[j], wide(0.0)), wide(0.0))
        return result

    @name
    def gather(constants: wp.array(dtype=wide), rows: int_lanes, offset: int) -> lanes:
        # per-lane constants (indexed materials)
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = load(constants, rows[j] + offset)
        return result

    @name
    def all_equal(values: lanes) -> bool:
        same = int(0)
        for j in range(wp.static(width)):
            same = same + wp.where(values[j] == values[0], 1, 0)
        return same == wp.static(width)

    @name
    def any_below(values: lanes, threshold: wide) -> bool:
        count = int(0)
        for j in range(wp.static(width)):
            count = count + wp.where(values[j] < threshold, 1, 0)
        return count > 0

    @name
    def flag_below(flags: int_lanes, values: lanes, threshold: wide, bit: int) -> int_lanes:
        # flags | bit in the lanes where values < threshold
        result = int_lanes()
        for j in range(wp.static(width)):
            result[j] = flags[j] | wp.where(values[j] < threshold, bit, 0)
        return result

    @name
    def any_flag(flags: int_lanes, bits: int) -> bool:
        count = int(0)
        for j in range(wp.static(width)):
            count = count + wp.where((flags[j] & bits) != 0, 1, 0)
        return count > 0

    @name
    def select_flagged_below(flags: int_lanes, bit: int, values: lanes, threshold: wide, chosen: lanes) -> lanes:
        # chosen where the lane has the bit and values < threshold, else 0
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wp.where((flags[j] & bit) != 0 and values[j] < threshold, chosen[j], wide(0.0))
        return result

    @name
    def finish(values: lanes) -> lanes:
        # narrow to the scalar type once (fp16: saturating), then GL's clamp to [0, 1],
        # written so that a NaN (only from inf - inf with negative colours) comes out as 0.
        result = lanes()
        for j in range(wp.static(width)):
            value = values[j]
            if wp.static(is_half):
                value = wide(scalar(wp.clamp(value, -wp.static(half_max), wp.static(half_max))))
            result[j] = wp.where(value > wide(0.0), wp.min(value, wide(1.0)), wide(0.0))
        return result

    @name
    def clamp_sum(a: lanes, b: lanes) -> lanes:
        # GL's colour sum of the clamped primary and secondary colours, clamped again
        total = a + b
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wp.min(total[j], wide(1.0))
        return result

    load3_64 = scalar_helpers("fp64")["load3"]
    normalize_or_zero_64 = scalar_helpers("fp64")["normalize_or_zero"]

    def half_vector64(points64: wp.array(dtype=wp.float64), point64: int, positional: bool, position: wp.vec3d, local_viewer: bool) -> wp.vec3d:
        # fp32's half vector of one lane, in float64 from the exact float32 position
        to_light = load3_64(points64, point64)
        if positional:
            to_light = normalize_or_zero_64(to_light - position)
        to_eye = load3_64(points64, wp.static(VIEWER64))
        if local_viewer:
            to_eye = normalize_or_zero_64(to_eye - position)
        return normalize_or_zero_64(to_light + to_eye)

    half_vector64 = name(half_vector64)

    @name
    def redo_half_vector(
        squared: lanes, n_dot_h: lanes, half_length: lanes, px: lanes, py: lanes, pz: lanes, nx: lanes, ny: lanes, nz: lanes,
        points64: wp.array(dtype=wp.float64), point64: int, positional: bool, local_viewer: bool,
    ):
        # lanes where |h|^2 < HALF_VECTOR_REDO_SQUARED get n . h in float64 (then narrowed)
        dots = lanes(n_dot_h)
        lengths = lanes(half_length)
        # a loop over the lanes, not W unrolled copies of the float64 half vector (bounds
        # that are not compile-time constants, else Warp unrolls it): the rare path stays small
        for j in range(point64 * 0, point64 * 0 + wp.static(width)):
            if squared[j] < wp.static(redo):
                half = half_vector64(points64, point64, positional, wp.vec3d(wp.float64(px[j]), wp.float64(py[j]), wp.float64(pz[j])), local_viewer)
                normal = wp.vec3d(wp.float64(nx[j]), wp.float64(ny[j]), wp.float64(nz[j]))
                dots[j] = wide(wp.max(wp.dot(normal, half), wp.float64(0.0)))
                lengths[j] = wide(wp.dot(half, half))
        return dots, lengths

    return {
        "widen": widen,
        "inverse_length": inverse_length,
        "normalize3": normalize3,
        "dot3": dot3,
        "sqrt": lane_sqrt,
        "reciprocal_floored": reciprocal_floored,
        "select_at_least": select_at_least,
        "select_below": select_below,
        "specular_gate": specular_gate,
        "gather": gather,
        "all_equal": all_equal,
        "any_below": any_below,
        "flag_below": flag_below,
        "any_flag": any_flag,
        "select_flagged_below": select_flagged_below,
        "finish": finish,
        "clamp_sum": clamp_sum,
        "redo_half_vector": redo_half_vector,
    }
