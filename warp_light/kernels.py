"""FeatureKey -> a Warp kernel of the GL lighting equation, generated with ``wp.static``.

One kernel source (:func:`kernel_for`), specialised at code generation by the key: every
``if wp.static(...)`` below is decided when the kernel is built, so a term the key switches
off is not in the compiled code. Kernels are cached per key (``functools.cache``) and each
lives in its own Warp module (``module="unique"``), so that Warp's kernel cache on disk
serves later processes.

Lanes: each thread shades W consecutive vertices (``lane_width``: 16 for fp32 and fp16, 8
for fp64; a code-generation parameter), held in fixed-length Warp vectors
(``wp.types.vector(W, ...)``) on structure-of-arrays inputs, so that clang vectorizes across
vertices. Per-lane operations that Warp has no vector form for (sqrt, division, selects) are
small functions unrolled over the lanes. Built with ``-march=native`` at ``-O3``
(MODULE_OPTIONS; Warp 1.19's default CPU flags limit the SLP vectorizer's depth and it
compiles at -O2, which kept the lanes scalar). Measured levers: docs/performance-levers.md.

Lights: consecutive lights with equal bits (and equal baked exponents) form a run, and each
run is a *dynamic* loop over the light array: clang vectorizes a short loop body well, and
eight unrolled copies of it not (1M vertices x 8 lights without specular, one thread:
about 2x faster). Above ``MAX_UNROLLED_LIGHTS`` lights the key holds the union of the bits
and one loop runs them all.

Exponents: integer shininess and spot exponents in [0, BAKED_EXPONENT_LIMIT] (GL's range) are
baked into the kernel as squaring chains (exact up to rounding, at most
approx.SQUARING_RELATIVE_ULPS ulps; 0^0 = 1): decided, because a uniform exponent read at run
time costs a squaring loop that clang does not vectorize (62 ms against 34 ms, 1M x 8, one
thread). The price is one kernel per distinct exponent set (``plan.baked_exponents``, part of
the CallPlan beside the key); plan_call bakes them only for calls of at least
plan.BAKE_THRESHOLD vertices, the results being bit-identical either way. Other exponents
(fractions, above 128, per-lane shininess of indexed materials) use run-time squaring for
integers up to 2^20, else pow.
warp_light.approx's power modes other than squaring are applied lane by lane.

Precision: the key's "fp64" / "fp32" / "fp16" picks the *scalar* type, in which the
vertex data (positions, normals, vertex colours) are stored and to which the lit colours
are rounded once, before GL's clamp. Everything in between (directions, normalization, dot
products, distances, attenuation, both powers, each light's contribution and the colour
sums) runs in the *wide* type:

* fp64: float64 throughout.
* fp32: float32 throughout, except the half vector where it is ill-conditioned.
  h = VP_pli + VP_e loses digits where the light is nearly behind the vertex as seen from
  the eye (|h| -> 0): in float32 alone it reached 7.2e-4 against the reference on float32-
  rounded inputs in an adversarial scene (vertices between the eye and a light on one line,
  shininess 128). fp32 kernels compute h in float32 and redo n . h in float64, from the
  (exact) float32 position and float64 copies of the light points and viewer
  (pack_points64), for the lanes where |h|^2 < HALF_VECTOR_REDO_SQUARED (1/16; when any lane
  of the group needs it): 1.25e-5 there (the former everywhere-float64 kernel: 1.8e-5), and
  2.4e-6 on 1M random vertices x 8 spotlights as before. Cost there: about 20% of the
  kernel's time, for 0.05% of the vertex-lights redone (the test and branch cost most).
* fp16: half vertex data, float32 arithmetic. Half overflows at 65504 and cannot hold the
  2^-126 zero-length threshold, so distances, squared distances, attenuation and powers
  could not be half anyway; summed in half, many small contributions drift (1000 lights of
  ~5e-4 were off by 1.5e-2; tests/hard_cases), in float32 they do not. The engine
  normalizes normals on the host (float64) before storing them in half, and scales rebased
  positions by a power of two to an extent of about 1 (position_scale), so that any scene
  gets half's 2^-11 relative to its size.

Per-call constants are packed on the host by :func:`pack_constants` into one flat array of
the wide type, in the layout described by the ``*_SIZE`` constants below (per-light
products, cos of the cutoff, unit spot axes and the base colour are computed there once per
call); the kernel reads it with offsets passed as launch arguments. This module is the one
place that knows the layout.
"""

import functools
import hashlib
import math

import numpy as np
import warp as wp

from . import approx as _approx
from . import precision as precision_tables
from .approx import TABLE_SIZE
from .features import FeatureKey, LightBits
from .model import ZERO_LENGTH_SQUARED, Light, LightModel, Material
from .plan import CallPlan
from .precision import HALF_MAX as _HALF_MAX
from .precision import colour_limit, lane_width, precise_half_vector

__all__ = [
    "GLOBAL_SIZE",
    "MATERIAL_SIZE",
    "LIGHT_SIZE",
    "PRODUCT_SIZE",
    "ConstantLayout",
    "kernel_for",
    "pack_constants",
    "pack_points64",
    "scalar_types",
    "output_type",
]

# Layout of the constant array (wide floats):
#   globals  [0, GLOBAL_SIZE):      viewer (3): the local viewer's position or the infinite
#                                   viewer's direction; scene ambient a_cs (3)
#   materials, MATERIAL_SIZE each:  base (3): e_cm + a_cm*a_cs (e_cm alone with vertex
#                                   colours); diffuse alpha; shininess
#   lights, LIGHT_SIZE each:        point (positional, rebased) or unit direction towards
#                                   the light (directional) (3); unit spot axis (3);
#                                   cos(cutoff); spot exponent; k0, k1, k2; the unit half
#                                   vector for a directional light and infinite viewer (3);
#                                   1 if directional else 0
#   products, PRODUCT_SIZE per (material, light): a_cm*a_cli (3), d_cm*d_cli (3),
#                                   s_cm*s_cli (3); with vertex colours a_cli and d_cli alone
GLOBAL_SIZE = 6
MATERIAL_SIZE = 5
LIGHT_SIZE = 15
PRODUCT_SIZE = 9

# Offsets inside a light's block.
_POINT, _SPOT_AXIS, _COS_CUTOFF, _SPOT_EXPONENT, _ATTENUATION, _HALF, _IS_DIRECTIONAL = 0, 3, 6, 7, 8, 11, 14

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


# --------------------------------------------------------------------------------------
# Host-side packing


class ConstantLayout:
    """Offsets of the blocks of a packed constant array."""

    __slots__ = ("material_count", "light_count", "light_base", "product_base", "size")

    def __init__(self, material_count: int, light_count: int):
        self.material_count = material_count
        self.light_count = light_count
        self.light_base = GLOBAL_SIZE + MATERIAL_SIZE * material_count
        self.product_base = self.light_base + LIGHT_SIZE * light_count
        self.size = self.product_base + PRODUCT_SIZE * material_count * light_count


def _unit(vector, limit_squared: float = ZERO_LENGTH_SQUARED) -> tuple[float, float, float]:
    """A unit vector in float64, or zero below the zero-length threshold (as reference.py).

    The length is math.hypot's (no overflow: a direction of 1e300 stays a direction; squared,
    it was Inf and the unit vector 0).
    """
    length = math.hypot(*vector)
    if length * length < limit_squared:
        return (0.0, 0.0, 0.0)
    return tuple(c / length for c in vector)  # type: ignore[return-value]


def _stored_like_positions(point, precision: str) -> tuple[float, float, float]:
    """fp16: a (rebased, scaled) point rounded to half as the positions are, within half's range.

    A vertex exactly at a positional light (or at the local viewer) must stay exactly there:
    rounded to half while the light stays float32, it sat ~2^-11 of the scene's size away in
    half of the cases, with a made-up direction (diffuse, spot) instead of the defined value.
    """
    if precision != "fp16":
        return tuple(point)  # type: ignore[return-value]
    return tuple(float(np.float16(c)) if abs(c) <= _HALF_MAX else c for c in point)  # type: ignore[return-value]


def _ldexp(value: float, exponent: int) -> float:
    """value * 2^exponent, Inf instead of an OverflowError (underflow gives 0 as ldexp does)."""
    try:
        return math.ldexp(value, exponent)
    except OverflowError:
        return math.copysign(math.inf, value)


def _rebased_point(point, origin, scale: float, limit: float) -> tuple[tuple[float, float, float], float]:
    """(point - origin) * scale, pulled in along its ray to ``limit``, without overflow.

    Any finite point and origin are taken: the offset is carried as a mantissa vector and a
    power of two (a light at 1.7e308 seen from an origin at -1e308 must neither become Inf nor
    land at the origin), and the scale (a power of two, position_scale) is applied to the
    exponent alone.

    Returns:
        (rebased point, pulled_by): pulled_by is how far the point was pulled in, in the
        *unscaled* units of ``point`` (0 if it was not; Inf if that distance overflows).
    """
    quarter = [p * 0.25 - o * 0.25 for p, o in zip(point, origin)]  # finite for finite inputs
    largest = max(abs(c) for c in quarter)
    if largest == 0.0:
        return (0.0, 0.0, 0.0), 0.0
    exponent = math.frexp(largest)[1]
    mantissa = [math.ldexp(c, -exponent) for c in quarter]  # exact, |components| < 1
    mantissa_length = math.hypot(*mantissa)  # in [0.5, 1.74)
    scale_exponent = math.frexp(scale)[1] - 1  # scale = 2^scale_exponent
    shift = exponent + 2 + scale_exponent  # scaled offset = mantissa * 2^shift
    if _ldexp(mantissa_length, shift) <= limit:
        return tuple(_ldexp(c, shift) for c in mantissa), 0.0  # type: ignore[return-value]
    pulled_in = tuple(c * (limit / mantissa_length) for c in mantissa)
    pulled_by = _ldexp(mantissa_length, exponent + 2) - _ldexp(limit, -scale_exponent)
    return pulled_in, (pulled_by if math.isfinite(pulled_by) else math.inf)  # type: ignore[return-value]


def _clip_colour(values, limit: float) -> list[float]:
    return [min(max(v, -limit), limit) for v in values]


def _packed_attenuation(attenuation, pulled_by: float, scale: float, largest: float) -> list[float]:
    """(k0, k1, k2) as the kernel needs them for a light pulled in by ``pulled_by`` along its ray,
    in positions scaled by ``scale``.

    The kernel's d' is then (d - pulled_by) * scale for the scene's vertices, so the
    coefficients are re-expanded in d' (k0 + k1 d + k2 d^2 = k0' + k1' d' + k2' d'^2): far
    lights keep their attenuation (tiny coefficients included) instead of the pulled-in
    distance's, and att is unchanged by the scaling. The expansion is done in unscaled units,
    then divided by the power of two (no overflow on the way). Each is clipped to the wide
    type's largest finite value: an infinite coefficient times d = 0 would make NaN, and a
    finite huge one still gives att = 0 wherever d > 0.
    """
    k0, k1, k2 = attenuation
    if pulled_by > 0.0:  # (a zero coefficient stays out: 0 * inf would be NaN)
        k0, k1 = (
            k0 + (k1 * pulled_by if k1 else 0.0) + (k2 * pulled_by * pulled_by if k2 else 0.0),
            k1 + (2.0 * k2 * pulled_by if k2 else 0.0),
        )
    scale_exponent = math.frexp(scale)[1] - 1  # scale = 2^scale_exponent
    k1, k2 = _ldexp(k1, -scale_exponent), _ldexp(k2, -2 * scale_exponent)
    return [min(k, largest) for k in (k0, k1, k2)]


def pack_constants(
    key: FeatureKey,
    lights: tuple[Light, ...],
    materials: tuple[Material, ...],
    model: LightModel,
    origin: tuple[float, float, float],
    scale: float = 1.0,
) -> tuple[np.ndarray, ConstantLayout]:
    """Pack the per-call constants of a kernel in float64, then narrow them once.

    Args:
        key: the call's key (from features.plan).
        lights: the contributing lights, in the key's order.
        materials: the materials in effect (one unless the key is indexed).
        model: the light model.
        origin: the local origin (x, y, z) subtracted from every point, in eye units.
        scale: the factor rebased points are multiplied by (position_scale); attenuation's
            k1 and k2 are divided by it and its square, so that att is unchanged.

    Returns:
        (constants, layout): a 1-D array of the key's wide type and its offsets.
    """
    _, _, _, np_wide = scalar_types(key.precision)
    point_limit = precision_tables.point_limit(np_wide)
    colour_limit_ = colour_limit(np_wide)
    wide_max = float(np.finfo(np_wide).max)
    layout = ConstantLayout(len(materials), len(lights))
    values: list[float] = []

    scene_ambient = model.ambient[:3]
    if model.local_viewer:
        viewer, _ = _rebased_point(model.viewer_position, origin, scale, point_limit)
        viewer = _stored_like_positions(viewer, key.precision)
    else:
        viewer = model.viewer_direction
    values += viewer
    values += scene_ambient

    for material in materials:
        if key.vertex_color:
            base = material.emission[:3]
        else:
            base = [e + a * s for e, a, s in zip(material.emission, material.ambient, scene_ambient)]
        values += _clip_colour(base, colour_limit_)
        values += _clip_colour([material.diffuse[3]], colour_limit_)
        values.append(min(material.shininess, wide_max))  # x^(huge) is 0 or 1 alike

    for light in lights:
        if light.is_directional:
            vector = _unit(light.point)
            half = _unit([v + e for v, e in zip(vector, model.viewer_direction)])
        else:
            rebased, pulled_by = _rebased_point(light.point, origin, scale, point_limit)
            vector = _stored_like_positions(rebased, key.precision)
            half = (0.0, 0.0, 0.0)
        values += vector
        values += _unit(light.spot_direction)
        values.append(light.spot_cos_cutoff)
        values.append(min(light.spot_exponent, wide_max))
        if light.is_directional:
            values += light.attenuation  # unused: att = 1 for directional lights
        else:
            values += _packed_attenuation(light.attenuation, pulled_by, scale, wide_max)
        values += half
        values.append(1.0 if light.is_directional else 0.0)

    for material in materials:
        for light in lights:
            if key.vertex_color:
                ambient, diffuse = light.ambient[:3], light.diffuse[:3]
            else:
                ambient = [m * l for m, l in zip(material.ambient, light.ambient[:3])]
                diffuse = [m * l for m, l in zip(material.diffuse, light.diffuse[:3])]
            specular = [m * l for m, l in zip(material.specular, light.specular[:3])]
            values += _clip_colour(ambient, colour_limit_)
            values += _clip_colour(diffuse, colour_limit_)
            values += _clip_colour(specular, colour_limit_)

    constants = np.array(values, dtype=np_wide)
    assert constants.shape[0] == layout.size
    if key.approx.power == "table":  # power tables appended; exponents become their offsets
        shininess_slots = [GLOBAL_SIZE + m * MATERIAL_SIZE + 4 for m in range(len(materials))]
        spot_slots = [layout.light_base + i * LIGHT_SIZE + _SPOT_EXPONENT for i in range(len(lights))]
        constants = _approx.attach_power_tables(constants, shininess_slots + spot_slots)
    return constants, layout


def pack_points64(
    key: FeatureKey, lights: tuple[Light, ...], model: LightModel, origin: tuple[float, float, float], scale: float = 1.0
) -> np.ndarray | None:
    """float64 copies of the viewer and the light points for the float64 half vector.

    Layout: the local viewer's rebased position or the infinite viewer's direction (3),
    then per light its rebased (pulled-in) point or unit direction (3), as pack_constants
    packs them. None when the key's precision does not use them.
    """
    if not (precise_half_vector(key.precision) and key.any_specular):
        return None
    point_limit = precision_tables.point_limit(np.float32)
    values: list[float] = []
    if model.local_viewer:
        values += _rebased_point(model.viewer_position, origin, scale, point_limit)[0]
    else:
        values += model.viewer_direction
    for light in lights:
        if light.is_directional:
            values += _unit(light.point)
        else:
            values += _rebased_point(light.point, origin, scale, point_limit)[0]
    return np.array(values, dtype=np.float64)


# --------------------------------------------------------------------------------------
# Approximations (warp_light.approx): their device functions


def _named(function, name: str):
    function.__name__ = function.__qualname__ = name  # Warp keys functions by name
    return wp.func(function)


@functools.cache
def power_function(power: str, precision: str):
    """The wp.func ``power(constants, x, exponent) -> wide`` of a power mode, x in [0, 1].

    For "table" the exponent argument is the offset of the exponent's table in
    ``constants`` (attach_power_tables); the other modes ignore ``constants``.
    """
    wide = scalar_types(precision)[1]
    limit = wide(_approx.SQUARING_LIMIT)
    last = TABLE_SIZE - 2

    if power == "exact":

        def power_exact(constants: wp.array(dtype=wide), x: wide, exponent: wide) -> wide:
            return wp.pow(x, exponent)

        return _named(power_exact, f"approx_power_exact_{precision}")

    if power == "squaring":

        def power_squaring(constants: wp.array(dtype=wide), x: wide, exponent: wide) -> wide:
            if exponent == wp.floor(exponent) and exponent <= wp.static(limit):
                remaining = int(exponent)
                base = x
                result = wide(1.0)
                while remaining > 0:
                    if remaining % 2 == 1:
                        result = result * base
                    base = base * base
                    remaining = remaining // 2
                return result
            return wp.pow(x, exponent)

        return _named(power_squaring, f"approx_power_squaring_{precision}")

    if power == "table":

        def power_table_lookup(constants: wp.array(dtype=wide), x: wide, table: wide) -> wide:
            offset = int(table)
            position = x * wide(255.0)
            k = int(position)
            if k > wp.static(last):
                return wp.pow(x, constants[offset + wp.static(TABLE_SIZE)])
            low = constants[offset + k]
            return low + (position - wide(k)) * (constants[offset + k + 1] - low)

        return _named(power_table_lookup, f"approx_power_table_{precision}")

    if power == "schlick":

        def power_schlick(constants: wp.array(dtype=wide), x: wide, exponent: wide) -> wide:
            if exponent == wide(0.0):
                return wide(1.0)  # 0^0 = 1, and x / x elsewhere
            return x / (exponent - exponent * x + x)

        return _named(power_schlick, f"approx_power_schlick_{precision}")

    raise ValueError(f"unknown power mode {power!r}")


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
    # (Warp reads a native function's return type only under the decorator syntax)
    if scalar_types(precision)[1] is wp.float32:

        @wp.func_native(_RSQRT_SNIPPETS["float32"])
        def approx_rsqrt_float32(x: wp.float32) -> wp.float32: ...

        return approx_rsqrt_float32

    @wp.func_native(_RSQRT_SNIPPETS["float64"])
    def approx_rsqrt_float64(x: wp.float64) -> wp.float64: ...

    return approx_rsqrt_float64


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

    return _named(normalize_or_zero_rsqrt, f"approx_normalize_rsqrt_{precision}")


def normalize_function(approx: _approx.Approx, precision: str, exact):
    """The normalization a key's kernel uses: ``exact`` unless ``approx.rsqrt``."""
    return _normalize_rsqrt(precision) if approx.rsqrt else exact


# --------------------------------------------------------------------------------------
# Kernel generation


def _unique_name(prefix: str, text: str) -> str:
    return f"{prefix}_{hashlib.sha1(text.encode()).hexdigest()[:16]}"


def _warp_func(function, suffix: str):
    """wp.func under a name unique to its specialisation (Warp keys functions by name)."""
    function.__name__ = function.__qualname__ = f"{function.__name__}_{suffix}"
    return wp.func(function)


@functools.cache
def _helpers(precision: str):
    """Small Warp functions of one precision: loads, normalization, clamping, narrowing."""
    scalar, wide, _, _ = scalar_types(precision)
    vec3s = wp.types.vector(3, scalar)
    vec3w = wp.types.vector(3, wide)
    tiny = wide(ZERO_LENGTH_SQUARED)
    is_half = precision == "fp16"

    @functools.partial(_warp_func, suffix=precision)
    def load3(constants: wp.array(dtype=wide), offset: int) -> vec3w:
        return vec3w(constants[offset], constants[offset + 1], constants[offset + 2])

    @functools.partial(_warp_func, suffix=precision)
    def normalize_or_zero(vector: vec3w) -> vec3w:
        # reference.py's rule: shorter than 2^-126 (squared) has no direction.
        length_squared = wp.dot(vector, vector)
        if length_squared >= wp.static(tiny):
            return vector * (wide(1.0) / wp.sqrt(length_squared))
        return vec3w(wide(0.0))

    @functools.partial(_warp_func, suffix=precision)
    def narrow(vector: vec3w) -> vec3s:
        # fp16: saturate instead of overflowing to inf (inf*0 would make NaN later).
        if wp.static(is_half):
            limit = wide(_HALF_MAX)
            return vec3s(
                scalar(wp.clamp(vector[0], -limit, limit)),
                scalar(wp.clamp(vector[1], -limit, limit)),
                scalar(wp.clamp(vector[2], -limit, limit)),
            )
        else:
            return vec3s(vector)

    @functools.partial(_warp_func, suffix=precision)
    def clamp01(value: scalar) -> scalar:
        # GL's clamp to [0, 1]; written so that a NaN (only from inf - inf with negative
        # colours) comes out as 0: no NaN leaves the engine.
        if value > scalar(0.0):
            return wp.min(value, scalar(1.0))
        return scalar(0.0)

    @functools.partial(_warp_func, suffix=precision)
    def clamp3(vector: vec3s) -> vec3s:
        return vec3s(clamp01(vector[0]), clamp01(vector[1]), clamp01(vector[2]))

    return {
        "load3": load3,
        "normalize_or_zero": normalize_or_zero,
        "narrow": narrow,
        "clamp01": clamp01,
        "clamp3": clamp3,
    }


# --------------------------------------------------------------------------------------
# Lanes: W vertices per thread


#: fp32's half vector is redone in float64 for the lanes where |h|^2 (before normalization,
#: |VP_pli + VP_e|^2, in [0, 4]) is below this: there the float32 sum loses digits (see the
#: module docstring); elsewhere float32 is as accurate as the fp64 reference needs.
HALF_VECTOR_REDO_SQUARED = 1.0 / 16.0

#: Module options of every kernel: -march=native and -O3 let clang vectorize the lanes; Warp
#: 1.19's default CPU flags (-mllvm=-slp-recursion-max-depth=4, -O2) keep them scalar.
MODULE_OPTIONS = {
    "cpu_compiler_flags": "-march=native -mllvm=-inline-threshold=9000 -mllvm=-inline-cold-callsite-threshold=3000",
    "optimization_level": 3,
}


@functools.cache
def lane_types(precision: str, width: int):
    """(stored lanes, wide lanes, int32 lanes) Warp vector types of a precision and width."""
    scalar, wide, _, _ = scalar_types(precision)
    return wp.types.vector(width, scalar), wp.types.vector(width, wide), wp.types.vector(width, wp.int32)


@functools.cache
def _lane_helpers(precision: str, width: int, approx=_approx.EXACT):
    """Warp functions on lanes (one value per vertex of a thread) of one precision and width."""
    scalar, wide, _, _ = scalar_types(precision)
    stored, lanes, int_lanes = lane_types(precision, width)
    vec3w = wp.types.vector(3, wide)
    tiny = wide(ZERO_LENGTH_SQUARED)
    redo = wide(HALF_VECTOR_REDO_SQUARED)
    is_half = precision == "fp16"
    half_max = wide(_HALF_MAX)
    rsqrt = approx.rsqrt
    approx_normalize = normalize_function(approx, precision, _helpers(precision)["normalize_or_zero"])
    suffix = f"{precision}_w{width}"
    if rsqrt:
        suffix += "_rsqrt"

    @functools.partial(_warp_func, suffix=suffix)
    def widen(values: stored) -> lanes:
        if wp.static(is_half):
            result = lanes()
            for j in range(wp.static(width)):
                result[j] = wide(values[j])
            return result
        else:
            return values

    @functools.partial(_warp_func, suffix=suffix)
    def inverse_length(length_squared: lanes) -> lanes:
        # reference.py's rule: shorter than 2^-126 (squared) has no direction.
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wp.where(length_squared[j] >= wp.static(tiny), wide(1.0) / wp.sqrt(length_squared[j]), wide(0.0))
        return result

    @functools.partial(_warp_func, suffix=suffix)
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

    @functools.partial(_warp_func, suffix=suffix)
    def dot3(ax: lanes, ay: lanes, az: lanes, bx: lanes, by: lanes, bz: lanes) -> lanes:
        return wp.cw_mul(ax, bx) + wp.cw_mul(ay, by) + wp.cw_mul(az, bz)

    @functools.partial(_warp_func, suffix=suffix)
    def lane_sqrt(values: lanes) -> lanes:
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wp.sqrt(values[j])
        return result

    @functools.partial(_warp_func, suffix=suffix)
    def reciprocal_floored(values: lanes) -> lanes:
        # attenuation's 1 / max(denominator, 2^-126)
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wide(1.0) / wp.max(values[j], wp.static(tiny))
        return result

    @functools.partial(_warp_func, suffix=suffix)
    def select_at_least(values: lanes, threshold: wide, chosen: lanes) -> lanes:
        # chosen where values >= threshold, else 0
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wp.where(values[j] >= threshold, chosen[j], wide(0.0))
        return result

    @functools.partial(_warp_func, suffix=suffix)
    def select_below(values: lanes, threshold: wide, chosen: lanes, otherwise: lanes) -> lanes:
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wp.where(values[j] < threshold, chosen[j], otherwise[j])
        return result

    @functools.partial(_warp_func, suffix=suffix)
    def specular_gate(n_dot_l: lanes, half_length: lanes, values: lanes) -> lanes:
        # f_i: no specular where n . VP_pli is 0; a zero half vector (length 0) has no direction.
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wp.where(n_dot_l[j] != wide(0.0), wp.where(half_length[j] > wide(0.0), values[j], wide(0.0)), wide(0.0))
        return result

    @functools.partial(_warp_func, suffix=suffix)
    def gather(constants: wp.array(dtype=wide), rows: int_lanes, offset: int) -> lanes:
        # per-lane constants (indexed materials)
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = constants[rows[j] + offset]
        return result

    @functools.partial(_warp_func, suffix=suffix)
    def all_equal(values: lanes) -> bool:
        same = int(0)
        for j in range(wp.static(width)):
            same = same + wp.where(values[j] == values[0], 1, 0)
        return same == wp.static(width)

    @functools.partial(_warp_func, suffix=suffix)
    def any_below(values: lanes, threshold: wide) -> bool:
        count = int(0)
        for j in range(wp.static(width)):
            count = count + wp.where(values[j] < threshold, 1, 0)
        return count > 0

    @functools.partial(_warp_func, suffix=suffix)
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

    @functools.partial(_warp_func, suffix=suffix)
    def clamp_sum(a: lanes, b: lanes) -> lanes:
        # GL's colour sum of the clamped primary and secondary colours, clamped again
        total = a + b
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wp.min(total[j], wide(1.0))
        return result

    load3_64 = _helpers("fp64")["load3"]
    normalize_or_zero_64 = _helpers("fp64")["normalize_or_zero"]

    def half_vector64(points64: wp.array(dtype=wp.float64), point64: int, positional: bool, position: wp.vec3d, local_viewer: bool) -> wp.vec3d:
        # fp32's half vector of one lane, in float64 from the exact float32 position
        to_light = load3_64(points64, point64)
        if positional:
            to_light = normalize_or_zero_64(to_light - position)
        to_eye = load3_64(points64, 0)
        if local_viewer:
            to_eye = normalize_or_zero_64(to_eye - position)
        return normalize_or_zero_64(to_light + to_eye)

    half_vector64 = _warp_func(half_vector64, suffix)

    @functools.partial(_warp_func, suffix=suffix)
    def redo_half_vector(
        squared: lanes, n_dot_h: lanes, half_length: lanes, px: lanes, py: lanes, pz: lanes, nx: lanes, ny: lanes, nz: lanes,
        points64: wp.array(dtype=wp.float64), point64: int, positional: bool, local_viewer: bool,
    ):
        # lanes where |h|^2 < HALF_VECTOR_REDO_SQUARED get n . h in float64 (then narrowed)
        dots = lanes(n_dot_h)
        lengths = lanes(half_length)
        for j in range(wp.static(width)):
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
        "finish": finish,
        "clamp_sum": clamp_sum,
        "redo_half_vector": redo_half_vector,
    }


@functools.cache
def _lane_power(precision: str, width: int, power: str, role: str):
    """(uniform, per-lane) Warp functions x^e on lanes for one use ("spot" or "specular").

    uniform(constants, x, e) takes one exponent for every lane, per_lane(constants, x, e)
    one per lane (indexed materials' shininess). "exact" and "squaring": integer exponents
    up to 2^20 by repeated squaring (exact up to rounding: SQUARING_RELATIVE_ULPS), others
    by pow; 0^0 = 1 either way. "table" and "schlick": warp_light.approx's function, lane by
    lane. One pair per use, so that a switched-off power is not compiled.
    """
    _, wide, _, _ = scalar_types(precision)
    _, lanes, _ = lane_types(precision, width)
    squaring_limit = wide(2.0**20)
    by_squaring = power in ("exact", "squaring")
    scalar_power = power_function("squaring" if by_squaring else power, precision)
    suffix = f"{role}_{power}_{precision}_w{width}"

    def power_uniform(constants: wp.array(dtype=wide), x: lanes, exponent: wide) -> lanes:
        if wp.static(by_squaring):
            if exponent == wp.floor(exponent) and exponent <= wp.static(squaring_limit):
                remaining = int(exponent)
                base = x
                result = lanes(wide(1.0))
                while remaining > 0:
                    if remaining % 2 == 1:
                        result = wp.cw_mul(result, base)
                    base = wp.cw_mul(base, base)
                    remaining = remaining // 2
                return result
            powered = lanes()
            for j in range(wp.static(width)):
                powered[j] = wp.pow(x[j], exponent)
            return powered
        else:
            approximated = lanes()
            for j in range(wp.static(width)):
                approximated[j] = wp.static(scalar_power)(constants, x[j], exponent)
            return approximated

    def power_per_lane(constants: wp.array(dtype=wide), x: lanes, exponent: lanes) -> lanes:
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wp.static(scalar_power)(constants, x[j], exponent[j])
        return result

    return _warp_func(power_uniform, suffix), _warp_func(power_per_lane, suffix)


@functools.cache
def _lane_power_baked(precision: str, width: int, exponent: int):
    """x^exponent on lanes by a squaring chain unrolled at code generation (x^0 = 1, 0^0 included).

    Exact up to rounding (at most SQUARING_RELATIVE_ULPS(exponent) ulps). A uniform exponent
    read at run time costs a loop that clang does not vectorize (1M x 8 spotlights, one
    thread: 62 ms against 34 ms baked).
    """
    _, wide, _, _ = scalar_types(precision)
    _, lanes, _ = lane_types(precision, width)
    bit_count = max(exponent.bit_length(), 1)

    def power_baked(x: lanes) -> lanes:
        result = lanes(wide(1.0))
        base = x
        for bit in range(wp.static(bit_count)):
            if wp.static((exponent >> bit) & 1 == 1):
                result = wp.cw_mul(result, base)
            base = wp.cw_mul(base, base)
        return result

    return _warp_func(power_baked, f"e{exponent}_{precision}_w{width}")


@functools.cache
def _lane_light_function(bits: LightBits, key_part: tuple, width: int, spot_exponent=None, shininess_exponent=None):
    """The Warp function of one light's contribution on lanes, generated for ``bits``.

    ``key_part`` is (precision, local_viewer, vertex_color, indexed_material, approx);
    ``spot_exponent`` and ``shininess_exponent`` are baked exponents (ints) or None (read
    from the constants at run time).
    Returns six lanes: ambient + diffuse (r, g, b) and specular (r, g, b), both already
    multiplied by att_i * spot_i, in the wide type.
    """
    precision, local_viewer, vertex_color, indexed, approx = key_part
    _, wide, _, _ = scalar_types(precision)
    _, lanes, int_lanes = lane_types(precision, width)
    h = _lane_helpers(precision, width, approx)
    normalize3, dot3, gather = h["normalize3"], h["dot3"], h["gather"]
    spot_power, _ = _lane_power(precision, width, approx.power, "spot")
    specular_power, specular_power_per_lane = _lane_power(precision, width, approx.power, "specular")
    cutoff = approx.cutoff is not None  # skip a light where att * spot < the threshold
    cutoff_threshold = wide(approx.cutoff or 0.0)
    precise_half = precise_half_vector(precision)
    tiny = wide(ZERO_LENGTH_SQUARED)
    only_directional = bits.directional and not bits.positional
    mixed = bits.directional and bits.positional
    shininess_type = lanes if indexed else wide
    baked_spot = spot_exponent is not None and bits.spot and approx.power in ("exact", "squaring")
    baked_shininess = shininess_exponent is not None and bits.specular and not indexed and approx.power in ("exact", "squaring")
    spot_baked = _lane_power_baked(precision, width, spot_exponent) if baked_spot else None
    shininess_baked = _lane_power_baked(precision, width, shininess_exponent) if baked_shininess else None
    rows_type = int_lanes if indexed else int

    def light_term(
        constants: wp.array(dtype=wide),
        geometry: int,
        rows: rows_type,
        products: int,
        px: lanes, py: lanes, pz: lanes,
        nx: lanes, ny: lanes, nz: lanes,
        ex: lanes, ey: lanes, ez: lanes,
        shininess: shininess_type,
        uniform_shininess: bool,
        rr: lanes, rg: lanes, rb: lanes,
        points64: wp.array(dtype=wp.float64),
        point64: int,
    ):
        zero = lanes(wide(0.0))
        # VP_pli, att_i and "the vertex is at the light" (which makes spot_i = 1).
        lx = lanes(constants[geometry + wp.static(_POINT)])
        ly = lanes(constants[geometry + wp.static(_POINT) + 1])
        lz = lanes(constants[geometry + wp.static(_POINT) + 2])
        attenuation = lanes(wide(1.0))
        distance_squared = lanes(wide(1.0))
        is_positional = wp.static(not only_directional)
        if wp.static(mixed):
            is_positional = constants[geometry + wp.static(_IS_DIRECTIONAL)] == wide(0.0)
        if wp.static(bits.positional):
            if is_positional:
                dx = lx - px
                dy = ly - py
                dz = lz - pz
                distance_squared = dot3(dx, dy, dz, dx, dy, dz)
                lx, ly, lz = normalize3(dx, dy, dz)
                if wp.static(bits.attenuation):
                    distance = wp.static(h["sqrt"])(distance_squared)
                    k0 = constants[geometry + wp.static(_ATTENUATION)]
                    k1 = constants[geometry + wp.static(_ATTENUATION) + 1]
                    k2 = constants[geometry + wp.static(_ATTENUATION) + 2]
                    attenuation = wp.static(h["reciprocal_floored"])(lanes(k0) + k1 * distance + k2 * distance_squared)

        spot = lanes(wide(1.0))
        if wp.static(bits.spot):
            ax = constants[geometry + wp.static(_SPOT_AXIS)]
            ay = constants[geometry + wp.static(_SPOT_AXIS) + 1]
            az = constants[geometry + wp.static(_SPOT_AXIS) + 2]
            spot_dot = wp.max(-(lx * ax + ly * ay + lz * az), zero)
            if wp.static(baked_spot):
                powered = wp.static(spot_baked)(spot_dot)
            else:
                powered = wp.static(spot_power)(constants, spot_dot, constants[geometry + wp.static(_SPOT_EXPONENT)])
            spot = wp.static(h["select_at_least"])(spot_dot, constants[geometry + wp.static(_COS_CUTOFF)], powered)
            if is_positional:  # at the light: spot_i = 1
                spot = wp.static(h["select_below"])(distance_squared, wp.static(tiny), lanes(wide(1.0)), spot)
        scale = wp.cw_mul(attenuation, spot)

        n_dot_l = wp.max(dot3(nx, ny, nz, lx, ly, lz), zero)
        ar = zero
        ag = zero
        ab = zero
        if wp.static(bits.ambient):
            if wp.static(indexed):
                ar = gather(constants, rows, products)
                ag = gather(constants, rows, products + 1)
                ab = gather(constants, rows, products + 2)
            else:
                ar = lanes(constants[rows + products])
                ag = lanes(constants[rows + products + 1])
                ab = lanes(constants[rows + products + 2])
            if wp.static(vertex_color):
                ar = wp.cw_mul(rr, ar)
                ag = wp.cw_mul(rg, ag)
                ab = wp.cw_mul(rb, ab)
        if wp.static(bits.diffuse):
            if wp.static(indexed):
                dr = gather(constants, rows, products + 3)
                dg = gather(constants, rows, products + 4)
                db = gather(constants, rows, products + 5)
            else:
                dr = lanes(constants[rows + products + 3])
                dg = lanes(constants[rows + products + 4])
                db = lanes(constants[rows + products + 5])
            if wp.static(vertex_color):
                dr = wp.cw_mul(rr, dr)
                dg = wp.cw_mul(rg, dg)
                db = wp.cw_mul(rb, db)
            ar = ar + wp.cw_mul(n_dot_l, dr)
            ag = ag + wp.cw_mul(n_dot_l, dg)
            ab = ab + wp.cw_mul(n_dot_l, db)

        sr = zero
        sg = zero
        sb = zero
        if wp.static(bits.specular):
            # A directional light with the infinite viewer has a constant (unit) half vector.
            hx = constants[geometry + wp.static(_HALF)]
            hy = constants[geometry + wp.static(_HALF) + 1]
            hz = constants[geometry + wp.static(_HALF) + 2]
            n_dot_h = wp.max(nx * hx + ny * hy + nz * hz, zero)
            half_length = lanes(hx * hx + hy * hy + hz * hz)  # > 0: the half vector has a direction
            if wp.static(local_viewer) or is_positional:
                sx = lx + ex
                sy = ly + ey
                sz = lz + ez
                squared = dot3(sx, sy, sz, sx, sy, sz)
                if wp.static(approx.rsqrt):
                    ux, uy, uz = normalize3(sx, sy, sz)
                    n_dot_h = wp.max(dot3(nx, ny, nz, ux, uy, uz), zero)
                    half_length = dot3(ux, uy, uz, ux, uy, uz)
                else:
                    # n . (s / |s|) as (n . s) / |s|: three multiplications fewer
                    half_length = wp.static(h["inverse_length"])(squared)
                    n_dot_h = wp.cw_mul(wp.max(dot3(nx, ny, nz, sx, sy, sz), zero), half_length)
                if wp.static(precise_half):
                    # fp32: h is ill-conditioned where VP_pli ~ -VP_e; those lanes are redone
                    # in float64 from the exact float32 position and float64 points.
                    if wp.static(h["any_below"])(squared, wp.static(wide(HALF_VECTOR_REDO_SQUARED))):
                        n_dot_h, half_length = wp.static(h["redo_half_vector"])(
                            squared, n_dot_h, half_length, px, py, pz, nx, ny, nz, points64, point64, is_positional, wp.static(local_viewer)
                        )
            if wp.static(indexed):
                if uniform_shininess:
                    powered = wp.static(specular_power)(constants, n_dot_h, shininess[0])
                else:
                    powered = wp.static(specular_power_per_lane)(constants, n_dot_h, shininess)
            else:
                if wp.static(baked_shininess):
                    powered = wp.static(shininess_baked)(n_dot_h)
                else:
                    powered = wp.static(specular_power)(constants, n_dot_h, shininess)
            weight = wp.static(h["specular_gate"])(n_dot_l, half_length, wp.cw_mul(scale, powered))
            if wp.static(indexed):
                sr = wp.cw_mul(weight, gather(constants, rows, products + 6))
                sg = wp.cw_mul(weight, gather(constants, rows, products + 7))
                sb = wp.cw_mul(weight, gather(constants, rows, products + 8))
            else:
                sr = weight * constants[rows + products + 6]
                sg = weight * constants[rows + products + 7]
                sb = weight * constants[rows + products + 8]
        ar = wp.cw_mul(scale, ar)
        ag = wp.cw_mul(scale, ag)
        ab = wp.cw_mul(scale, ab)
        if wp.static(cutoff):
            cut = wp.static(h["select_below"])
            threshold = wp.static(cutoff_threshold)
            ar = cut(scale, threshold, zero, ar)
            ag = cut(scale, threshold, zero, ag)
            ab = cut(scale, threshold, zero, ab)
            sr = cut(scale, threshold, zero, sr)
            sg = cut(scale, threshold, zero, sg)
            sb = cut(scale, threshold, zero, sb)
        return ar, ag, ab, sr, sg, sb

    text = f"{precision}/{local_viewer}/{vertex_color}/{indexed}/{approx.tag}/w{width}/{spot_exponent}/{shininess_exponent}"
    return _warp_func(light_term, _unique_name("lanes_" + bits.tag.replace("-", "_"), text))


#: The kernels generated in this process, by CallPlan.kernel_name.
_kernels: dict[str, wp.Kernel] = {}


def kernel_for(plan: CallPlan) -> wp.Kernel:
    """The Warp kernel a plan runs (generated once per kernel name, then reused).

    Its Warp name is ``plan.kernel_name``; plans of equal keys and baked exponents share it.
    """
    kernel = _kernels.get(plan.kernel_name)
    if kernel is None:
        kernel = _kernels[plan.kernel_name] = _generate(plan.key, plan.exponents, plan.kernel_name)
    return kernel


def _generate(key: FeatureKey, exponents, name: str) -> wp.Kernel:
    """The Warp kernel of a feature key and baked exponents, named ``name``.

    ``exponents``: from plan.baked_exponents, or None (every exponent read at run time).

    Each thread shades ``lane_width(key.precision)`` consecutive vertices. Launch
    arguments, in order: ``lanes_in``, a (rows, N / W) 2-D array of stored-type lanes with
    rows x, y, z of the rebased positions, x, y, z of the normals, then r, g, b, a of the
    vertex colours when the key has them; material_index, (N / W) int32 lanes or None;
    constants (wide, from pack_constants); light_count, light_base, product_base (ints,
    from the ConstantLayout); points64 (float64, from pack_points64, or None); then either
    color, None, None or None, primary, secondary, depending on ``key.split``: (N) vec4 of
    the output type (float64 for fp64, else float32). N must be a multiple of W (the
    engine pads).
    """
    width = lane_width(key.precision)
    _, wide, _, _ = scalar_types(key.precision)
    output = output_type(key.precision)
    vec4o = wp.types.vector(4, output)
    stored, lanes, int_lanes = lane_types(key.precision, width)
    h = _lane_helpers(key.precision, width, key.approx)
    widen, normalize3, gather, finish = h["widen"], h["normalize3"], h["gather"], h["finish"]
    indexed = key.indexed_material
    key_part = (key.precision, key.local_viewer, key.vertex_color, indexed, key.approx)
    shininess_exponent, spot_exponents = exponents if exponents is not None else (None, (None,) * len(key.lights))
    light_terms = [
        _lane_light_function(bits, key_part, width, spot, shininess_exponent) for bits, spot in zip(key.lights, spot_exponents)
    ]
    # runs of consecutive lights with equal bits: (first light, count, light function, specular)
    runs: list[list] = []
    for index, (bits, term) in enumerate(zip(key.lights, light_terms)):
        if runs and runs[-1][2] is term:
            runs[-1][1] += 1
        else:
            runs.append([index, 1, term, bits.specular])
    any_specular = key.any_specular
    base_colour = key.emission or key.global_ambient

    def shade(
        lanes_in: wp.array2d(dtype=stored),
        material_index: wp.array(dtype=int_lanes),
        constants: wp.array(dtype=wide),
        light_count: int,
        light_base: int,
        product_base: int,
        points64: wp.array(dtype=wp.float64),
        color_out: wp.array(dtype=vec4o),
        primary_out: wp.array(dtype=vec4o),
        secondary_out: wp.array(dtype=vec4o),
    ):
        group = wp.tid()
        px = widen(lanes_in[0, group])
        py = widen(lanes_in[1, group])
        pz = widen(lanes_in[2, group])
        nx, ny, nz = normalize3(widen(lanes_in[3, group]), widen(lanes_in[4, group]), widen(lanes_in[5, group]))
        if wp.static(key.back):
            nx = -nx
            ny = -ny
            nz = -nz

        # materials: one for the call, or one per lane (indexed)
        material_offset = int(wp.static(GLOBAL_SIZE))
        material_rows = int_lanes()
        product_rows = int_lanes()
        if wp.static(indexed):
            indices = material_index[group]
            for j in range(wp.static(width)):
                material_rows[j] = wp.static(GLOBAL_SIZE) + indices[j] * wp.static(MATERIAL_SIZE)
                product_rows[j] = product_base + indices[j] * light_count * wp.static(PRODUCT_SIZE)
            shininess = gather(constants, material_rows, 4)
            uniform_shininess = wp.static(h["all_equal"])(shininess)
            rows = product_rows
        else:
            shininess = constants[material_offset + 4]
            uniform_shininess = True
            rows = product_base

        rr = lanes()  # the vertex colour's RGB (ambient and diffuse)
        rg = lanes()
        rb = lanes()
        if wp.static(key.vertex_color):
            rr = widen(lanes_in[6, group])
            rg = widen(lanes_in[7, group])
            rb = widen(lanes_in[8, group])
            alpha = widen(lanes_in[9, group])
        else:
            if wp.static(indexed):
                alpha = gather(constants, material_rows, 3)
            else:
                alpha = lanes(constants[material_offset + 3])

        # e_cm + a_cm * a_cs; colour sums are accumulated in the wide type (see the module docstring)
        red = lanes()
        green = lanes()
        blue = lanes()
        if wp.static(base_colour):
            # The packed base is e_cm + a_cm*a_cs, or e_cm alone with vertex colours (whose
            # a_cm*a_cs is added per vertex below).
            if wp.static(not key.vertex_color or key.emission):
                if wp.static(indexed):
                    red = gather(constants, material_rows, 0)
                    green = gather(constants, material_rows, 1)
                    blue = gather(constants, material_rows, 2)
                else:
                    red = lanes(constants[material_offset])
                    green = lanes(constants[material_offset + 1])
                    blue = lanes(constants[material_offset + 2])
            if wp.static(key.vertex_color and key.global_ambient):
                red = red + rr * constants[3]
                green = green + rg * constants[4]
                blue = blue + rb * constants[5]

        ex = lanes(constants[0])  # the infinite viewer's direction
        ey = lanes(constants[1])
        ez = lanes(constants[2])
        if wp.static(key.local_viewer):
            ex, ey, ez = normalize3(ex - px, ey - py, ez - pz)

        specular_red = lanes()
        specular_green = lanes()
        specular_blue = lanes()
        for run in range(wp.static(len(runs))):
            # a dynamic loop over each run of lights with equal bits (bounds that are not
            # compile-time constants, else Warp unrolls it): clang vectorizes the short body
            # of a loop, not eight unrolled copies of it
            run_start = light_count * 0 + wp.static(runs[run][0])
            run_stop = run_start + wp.static(runs[run][1])
            if wp.static(key.light_loop):
                run_stop = light_count
            for i in range(run_start, run_stop):
                ar, ag, ab, sr, sg, sb = wp.static(runs[run][2])(
                    constants, light_base + i * wp.static(LIGHT_SIZE), rows, i * wp.static(PRODUCT_SIZE),
                    px, py, pz, nx, ny, nz, ex, ey, ez, shininess, uniform_shininess, rr, rg, rb, points64, 3 + 3 * i,
                )
                red = red + ar
                green = green + ag
                blue = blue + ab
                if wp.static(runs[run][3]):
                    if wp.static(key.separate_specular):
                        specular_red = specular_red + sr
                        specular_green = specular_green + sg
                        specular_blue = specular_blue + sb
                    else:  # one colour sum: three accumulators fewer in the loop
                        red = red + sr
                        green = green + sg
                        blue = blue + sb

        second_red = lanes()
        second_green = lanes()
        second_blue = lanes()
        if wp.static(any_specular and key.separate_specular):
            second_red = finish(specular_red)
            second_green = finish(specular_green)
            second_blue = finish(specular_blue)
        red = finish(red)
        green = finish(green)
        blue = finish(blue)
        alpha = finish(alpha)

        first = group * wp.static(width)
        if wp.static(key.split):
            for j in range(wp.static(width)):
                primary_out[first + j] = vec4o(output(red[j]), output(green[j]), output(blue[j]), output(alpha[j]))
                secondary_out[first + j] = vec4o(output(second_red[j]), output(second_green[j]), output(second_blue[j]), output(1.0))
        else:
            if wp.static(key.separate_specular):
                red = wp.static(h["clamp_sum"])(red, second_red)  # GL's colour sum
                green = wp.static(h["clamp_sum"])(green, second_green)
                blue = wp.static(h["clamp_sum"])(blue, second_blue)
            for j in range(wp.static(width)):
                color_out[first + j] = vec4o(output(red[j]), output(green[j]), output(blue[j]), output(alpha[j]))

    shade.__name__ = shade.__qualname__ = name
    return wp.kernel(shade, module="unique", enable_backward=False, module_options=MODULE_OPTIONS)
