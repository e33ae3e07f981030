"""FeatureKey -> a Warp kernel of the GL lighting equation, generated with ``wp.static``.

One kernel source, specialised at code generation by the key: every ``if wp.static(...)``
below is decided when the kernel is built, so a term the key switches off is not in the
compiled code. Up to ``MAX_UNROLLED_LIGHTS`` lights the light loop is unrolled with one
light function per light, each generated for that light's bits; above it one light
function, generated for the union of the bits, runs in a loop over the light array.
Kernels are cached per key (``functools.cache``) and each lives in its own Warp module
(``module="unique"``), so that Warp's kernel cache on disk serves later processes.

Precision: the key's "fp64" / "fp32" / "fp16" picks the *scalar* type, in which the
vertex data (positions, normals, vertex colours) are stored and to which the lit colours
are rounded once, before GL's clamp. Everything in between (directions, normalization, dot
products, distances, attenuation, both powers, each light's contribution and the colour
sums) runs in the *wide* type:

* fp64: float64 throughout.
* fp32: float32 throughout, except the half vector. h = VP_pli + VP_e is ill-conditioned
  where the light is nearly behind the vertex as seen from the eye (|h| -> 0): in float32
  it reached 1.05e-5 error on 20,000 random vertices (tools/bench_peers.py's scene
  workload), over the 1e-5 bound. fp32 kernels therefore compute h in float64, from the
  (exact) float32 position and float64 copies of the light points and viewer
  (pack_points64). Cost, in CPU time per core on 1M vertices x 8 spotlights (2026-12-13):
  2.3e7 vertex-lights/s, against 2.7e7 for float32 only and 2.0e7 for float64 throughout.
  (Taking the float64 path only where |h| is small would recover most of the difference.)
* fp16: half vertex data, float32 arithmetic. Half overflows at 65504 and cannot hold the
  2^-126 zero-length threshold, so distances, squared distances, attenuation and powers
  could not be half anyway; summed in half, many small contributions drift (1000 lights of
  ~5e-4 were off by 1.5e-2; tests/hard_cases), in float32 they do not. The engine
  normalizes normals on the host (float64) before storing them in half, and scales rebased
  positions by a power of two to an extent of about 1 (position_scale), so that any scene
  gets half's 2^-11 relative to its size.

Per-call constants are packed on the host by :func:`pack_constants` into one flat array of
the wide type, in the layout described by the ``*_SIZE`` constants below; the kernel reads
it with offsets passed as launch arguments. This module is the one place that knows the
layout, so that later specialisations (baked constants, several vertices per thread) stay
in one place.
"""

import functools
import hashlib
import math

import numpy as np
import warp as wp

from . import approx as _approx
from .features import FeatureKey, LightBits
from .model import ZERO_LENGTH_SQUARED, Light, LightModel, Material

__all__ = [
    "GLOBAL_SIZE",
    "MATERIAL_SIZE",
    "LIGHT_SIZE",
    "PRODUCT_SIZE",
    "COLOR_LIMIT",
    "ConstantLayout",
    "kernel_for",
    "pack_constants",
    "pack_points64",
    "precise_half_vector",
    "scalar_types",
    "output_type",
    "output_dtype",
    "coordinate_limit",
    "squared_length_limit",
    "colour_limit",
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

#: Packed colours are clipped to +-COLOR_LIMIT: anything this large saturates to 1 or 0
#: after GL's clamping anyway, and it keeps products finite in float32.
COLOR_LIMIT = 2.0**64

#: Positional light and viewer points farther than this from the local origin are pulled in
#: along their ray to this distance (per wide type), so that squared distances stay finite.
#: Directions change by less than (scene size / limit); attenuated light is ~0 either way.
_POINT_LIMIT = {np.float32: 1.0e18, np.float64: 1.0e150}

_HALF_MAX = 65504.0


def coordinate_limit(precision: str) -> float:
    """The largest |coordinate| (after rebasing) a precision's kernels take.

    fp32 and fp64 keep squared distances finite in their wide type. fp16 takes any: its
    positions are scaled to about 1 before they are stored in half (see position_scale).
    """
    return math.inf if precision == "fp16" else squared_length_limit(precision)


def squared_length_limit(precision: str) -> float:
    """The largest vector component whose square the precision's arithmetic holds (with margin)."""
    return _POINT_LIMIT[scalar_types(precision)[3]]


def position_scale(precision: str, extent: float) -> float:
    """The power of two rebased positions are multiplied by before narrowing (1 but for fp16).

    fp16 stores positions in half, whose largest value is 65504 and whose normal range ends
    at 6.1e-5: a scene larger overflows it, a smaller one falls into subnormals. Scaled to an
    extent in [0.5, 1), every scene gets half's 2^-11 relative to its size. The equation is
    invariant under the scaling once light points, the local viewer and the attenuation
    scale with it (pack_constants), and a power of two makes the scaling exact.

    Args:
        precision: the kernel's precision.
        extent: the largest |rebased coordinate| of the call's positions.
    """
    if precision != "fp16" or not 0.0 < extent < math.inf:
        return 1.0
    return math.ldexp(1.0, -math.frexp(extent)[1])


def colour_limit(precision: str) -> float:
    """Vertex colours are clipped to +- this before narrowing (they saturate anyway)."""
    return _HALF_MAX if precision == "fp16" else COLOR_LIMIT


@functools.cache
def scalar_types(precision: str):
    """(scalar, wide, numpy scalar, numpy wide) types of a precision."""
    return {
        "fp16": (wp.float16, wp.float32, np.float16, np.float32),
        "fp32": (wp.float32, wp.float32, np.float32, np.float32),
        "fp64": (wp.float64, wp.float64, np.float64, np.float64),
    }[precision]


def output_type(precision: str):
    """The Warp type of the returned colours: float64 for fp64 (keeping its accuracy), else float32."""
    return wp.float64 if precision == "fp64" else wp.float32


def output_dtype(precision: str):
    """The numpy dtype of the returned colours (see output_type)."""
    return np.float64 if precision == "fp64" else np.float32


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


def _pull_in(point, limit: float) -> tuple[float, float, float]:
    length = math.hypot(*point)  # no overflow: a light at 1e200 must not land at the origin
    if length <= limit:
        return tuple(point)  # type: ignore[return-value]
    return tuple(c * (limit / length) for c in point)  # type: ignore[return-value]


def _clip_colour(values) -> list[float]:
    return [min(max(v, -COLOR_LIMIT), COLOR_LIMIT) for v in values]


def _packed_attenuation(attenuation, pulled_by: float, largest: float) -> list[float]:
    """(k0, k1, k2) as the kernel needs them for a light pulled in by ``pulled_by`` along its ray.

    The kernel's d' is then d - pulled_by for the scene's vertices, so the coefficients are
    re-expanded in d' (k0 + k1 d + k2 d^2 = k0' + k1' d' + k2 d'^2): far lights keep their
    attenuation (tiny coefficients included) instead of the pulled-in distance's. Each is
    clipped to the wide type's largest finite value: an infinite coefficient times d = 0
    would make NaN, and a finite huge one still gives att = 0 wherever d > 0.
    """
    k0, k1, k2 = attenuation
    if pulled_by > 0.0:  # (a zero coefficient stays out: 0 * inf would be NaN)
        k0, k1 = (
            k0 + (k1 * pulled_by if k1 else 0.0) + (k2 * pulled_by * pulled_by if k2 else 0.0),
            k1 + (2.0 * k2 * pulled_by if k2 else 0.0),
        )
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
    point_limit = _POINT_LIMIT[np_wide]
    wide_max = float(np.finfo(np_wide).max)
    layout = ConstantLayout(len(materials), len(lights))
    values: list[float] = []

    scene_ambient = model.ambient[:3]
    if model.local_viewer:
        viewer = _pull_in([(p - o) * scale for p, o in zip(model.viewer_position, origin)], point_limit)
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
        values += _clip_colour(base)
        values += _clip_colour([material.diffuse[3]])
        values.append(min(material.shininess, wide_max))  # x^(huge) is 0 or 1 alike

    for light in lights:
        if light.is_directional:
            vector = _unit(light.point)
            half = _unit([v + e for v, e in zip(vector, model.viewer_direction)])
        else:
            rebased = [(p - o) * scale for p, o in zip(light.point, origin)]
            vector = _stored_like_positions(_pull_in(rebased, point_limit), key.precision)
            pulled_by = max(math.hypot(*rebased) - point_limit, 0.0)
            half = (0.0, 0.0, 0.0)
        values += vector
        values += _unit(light.spot_direction)
        values.append(light.spot_cos_cutoff)
        values.append(min(light.spot_exponent, wide_max))
        if light.is_directional:
            values += light.attenuation  # unused: att = 1 for directional lights
        else:
            k0, k1, k2 = light.attenuation
            scaled = (k0, k1 / scale, k2 / scale / scale)  # d' = scale d
            values += _packed_attenuation(scaled, pulled_by, float(np.finfo(np_wide).max))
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
            values += _clip_colour(ambient)
            values += _clip_colour(diffuse)
            values += _clip_colour(specular)

    constants = np.array(values, dtype=np_wide)
    assert constants.shape[0] == layout.size
    if key.approx.power == "table":  # power tables appended; exponents become their offsets
        shininess_slots = [GLOBAL_SIZE + m * MATERIAL_SIZE + 4 for m in range(len(materials))]
        spot_slots = [layout.light_base + i * LIGHT_SIZE + _SPOT_EXPONENT for i in range(len(lights))]
        constants = _approx.attach_power_tables(constants, shininess_slots + spot_slots)
    return constants, layout


def precise_half_vector(precision: str) -> bool:
    """Whether the precision's kernels compute the half vector in float64 (fp32; see above)."""
    return precision == "fp32"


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
    point_limit = _POINT_LIMIT[np.float32]
    values: list[float] = []
    if model.local_viewer:
        values += _pull_in([(p - o) * scale for p, o in zip(model.viewer_position, origin)], point_limit)
    else:
        values += model.viewer_direction
    for light in lights:
        if light.is_directional:
            values += _unit(light.point)
        else:
            values += _pull_in([(p - o) * scale for p, o in zip(light.point, origin)], point_limit)
    return np.array(values, dtype=np.float64)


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


@functools.cache
def _light_function(bits: LightBits, precision: str, local_viewer: bool, vertex_color: bool, approx=_approx.EXACT):
    """The Warp function computing one light's contribution, generated for ``bits``.

    Returns (ambient + diffuse, specular), both already multiplied by att_i * spot_i, in
    the wide type.
    """
    _, wide, _, _ = scalar_types(precision)
    vec3w = wp.types.vector(3, wide)
    helpers = _helpers(precision)
    load3 = helpers["load3"]
    normalize_or_zero = _approx.normalize_function(approx, precision, helpers["normalize_or_zero"])  # rsqrt
    exact_power = approx.power == "exact"
    cutoff = approx.cutoff is not None  # skip a light where att * spot < the threshold
    cutoff_threshold = wide(approx.cutoff or 0.0)
    power_of = _approx.power_function(approx.power, precision)  # x^e approximated (warp_light.approx)
    load3_64 = _helpers("fp64")["load3"]
    normalize_or_zero_64 = _helpers("fp64")["normalize_or_zero"]
    precise_half = precise_half_vector(precision)
    tiny = wide(ZERO_LENGTH_SQUARED)
    only_directional = bits.directional and not bits.positional
    mixed = bits.directional and bits.positional

    def light_term(
        constants: wp.array(dtype=wide),
        geometry: int,
        products: int,
        position: vec3w,
        normal: vec3w,
        vertex_to_eye: vec3w,
        shininess: wide,
        reflectance: vec3w,
        points64: wp.array(dtype=wp.float64),
        point64: int,
        vertex_to_eye64: wp.vec3d,
    ):
        # VP_pli, att_i and "the vertex is at the light" (which makes spot_i = 1).
        vertex_to_light = wp.static(load3)(constants, geometry + wp.static(_POINT))
        attenuation = wide(1.0)
        at_light = False
        is_positional = wp.static(not only_directional)
        if wp.static(mixed):
            is_positional = constants[geometry + wp.static(_IS_DIRECTIONAL)] == wide(0.0)
        if wp.static(bits.positional):
            if is_positional:
                offset = vertex_to_light - position
                distance_squared = wp.dot(offset, offset)
                vertex_to_light = wp.static(normalize_or_zero)(offset)
                if wp.static(bits.attenuation):
                    distance = wp.sqrt(distance_squared)
                    k = wp.static(load3)(constants, geometry + wp.static(_ATTENUATION))
                    denominator = k[0] + k[1] * distance + k[2] * distance_squared
                    attenuation = wide(1.0) / wp.max(denominator, wp.static(tiny))
                if wp.static(bits.spot):
                    at_light = distance_squared < wp.static(tiny)

        spot = wide(1.0)
        if wp.static(bits.spot):
            axis = wp.static(load3)(constants, geometry + wp.static(_SPOT_AXIS))
            spot_dot = wp.max(-wp.dot(vertex_to_light, axis), wide(0.0))
            if spot_dot >= constants[geometry + wp.static(_COS_CUTOFF)]:
                if wp.static(exact_power):
                    spot = wp.pow(spot_dot, constants[geometry + wp.static(_SPOT_EXPONENT)])
                else:
                    spot = wp.static(power_of)(constants, spot_dot, constants[geometry + wp.static(_SPOT_EXPONENT)])
            else:
                spot = wide(0.0)
            if at_light:
                spot = wide(1.0)
        scale = attenuation * spot
        if wp.static(cutoff):
            if scale < wp.static(cutoff_threshold):
                return vec3w(wide(0.0)), vec3w(wide(0.0))

        n_dot_l = wp.max(wp.dot(normal, vertex_to_light), wide(0.0))
        ambient_diffuse = vec3w(wide(0.0))
        if wp.static(bits.ambient):
            ambient = wp.static(load3)(constants, products)
            if wp.static(vertex_color):
                ambient = wp.cw_mul(reflectance, ambient)
            ambient_diffuse = ambient
        if wp.static(bits.diffuse):
            diffuse = wp.static(load3)(constants, products + 3)
            if wp.static(vertex_color):
                diffuse = wp.cw_mul(reflectance, diffuse)
            ambient_diffuse = ambient_diffuse + n_dot_l * diffuse

        specular = vec3w(wide(0.0))
        if wp.static(bits.specular):
            # A directional light with the infinite viewer has a constant half vector.
            half = wp.static(load3)(constants, geometry + wp.static(_HALF))
            if wp.static(precise_half):
                # fp32: h is ill-conditioned where VP_pli ~ -VP_e, so it is computed in
                # float64 from the exact float32 position and float64 points.
                if wp.static(local_viewer) or is_positional:
                    to_light64 = wp.static(load3_64)(points64, point64)
                    if is_positional:
                        to_light64 = wp.static(normalize_or_zero_64)(to_light64 - wp.vec3d(position))
                    half = vec3w(wp.static(normalize_or_zero_64)(to_light64 + vertex_to_eye64))
            else:
                if wp.static(local_viewer) or is_positional:
                    half = wp.static(normalize_or_zero)(vertex_to_light + vertex_to_eye)
            # f_i: no specular where n . VP_pli is 0; a zero half vector has no direction.
            if n_dot_l != wide(0.0) and wp.dot(half, half) > wide(0.0):
                n_dot_h = wp.max(wp.dot(normal, half), wide(0.0))
                if wp.static(exact_power):
                    power = wp.pow(n_dot_h, shininess)
                else:
                    power = wp.static(power_of)(constants, n_dot_h, shininess)
                specular = (scale * power) * wp.static(load3)(constants, products + 6)
        return scale * ambient_diffuse, specular

    return _warp_func(light_term, _unique_name(bits.tag.replace("-", "_"), f"{precision}/{local_viewer}/{vertex_color}/{approx.tag}"))


@functools.cache
def kernel_for(key: FeatureKey) -> wp.Kernel:
    """The Warp kernel of a feature key (generated once per key, then cached).

    Launch arguments, in order: positions, normals (N) vec3 of the scalar type, already
    rebased; material_index (N) int32 or None; vertex_color (N) vec4 or None; constants
    (wide, from pack_constants); light_count, light_base, product_base (ints, from the
    ConstantLayout); points64 (float64, from pack_points64, or None); then either color, None, None or None, primary, secondary, depending
    on ``key.split``: (N) vec4 of the output type (float64 for fp64, else float32).
    """
    scalar, wide, _, _ = scalar_types(key.precision)
    output = output_type(key.precision)
    vec3s = wp.types.vector(3, scalar)
    vec4s = wp.types.vector(4, scalar)
    vec4o = wp.types.vector(4, output)
    vec3w = wp.types.vector(3, wide)
    helpers = _helpers(key.precision)
    load3, normalize_or_zero, narrow = helpers["load3"], helpers["normalize_or_zero"], helpers["narrow"]
    normalize_or_zero = _approx.normalize_function(key.approx, key.precision, normalize_or_zero)  # rsqrt
    clamp01, clamp3 = helpers["clamp01"], helpers["clamp3"]
    load3_64 = _helpers("fp64")["load3"]
    normalize_or_zero_64 = _helpers("fp64")["normalize_or_zero"]
    precise_half = precise_half_vector(key.precision)
    light_terms = [
        _light_function(bits, key.precision, key.local_viewer, key.vertex_color, key.approx) for bits in key.lights
    ]
    unrolled_count = 0 if key.light_loop else len(key.lights)
    loop_term = light_terms[0] if key.light_loop else None
    loop_specular = key.light_loop and key.lights[0].specular
    specular_flags = [bits.specular for bits in key.lights]
    any_specular = key.any_specular
    base_colour = key.emission or key.global_ambient

    def shade(
        positions: wp.array(dtype=vec3s),
        normals: wp.array(dtype=vec3s),
        material_index: wp.array(dtype=wp.int32),
        vertex_color: wp.array(dtype=vec4s),
        constants: wp.array(dtype=wide),
        light_count: int,
        light_base: int,
        product_base: int,
        points64: wp.array(dtype=wp.float64),
        color_out: wp.array(dtype=vec4o),
        primary_out: wp.array(dtype=vec4o),
        secondary_out: wp.array(dtype=vec4o),
    ):
        v = wp.tid()
        position = vec3w(positions[v])
        normal = wp.static(normalize_or_zero)(vec3w(normals[v]))
        if wp.static(key.back):
            normal = -normal

        material = int(0)
        if wp.static(key.indexed_material):
            material = int(material_index[v])
        material_offset = wp.static(GLOBAL_SIZE) + material * wp.static(MATERIAL_SIZE)
        shininess = constants[material_offset + 4]

        reflectance = vec3w(wide(0.0))  # the vertex colour's RGB (ambient and diffuse)
        if wp.static(key.vertex_color):
            colour = vertex_color[v]
            reflectance = vec3w(wide(colour[0]), wide(colour[1]), wide(colour[2]))
            alpha = scalar(colour[3])
        else:
            alpha = scalar(constants[material_offset + 3])

        # e_cm + a_cm * a_cs; colour sums are accumulated in the wide type (see the module docstring)
        primary = vec3w(wide(0.0))
        if wp.static(base_colour):
            if wp.static(key.vertex_color):
                base = vec3w(wide(0.0))
                if wp.static(key.emission):
                    base = wp.static(load3)(constants, material_offset)
                if wp.static(key.global_ambient):
                    base = base + wp.cw_mul(reflectance, wp.static(load3)(constants, 3))
                primary = base
            else:
                primary = wp.static(load3)(constants, material_offset)

        vertex_to_eye = wp.static(load3)(constants, 0)  # the infinite viewer's direction
        if wp.static(key.local_viewer):
            vertex_to_eye = wp.static(normalize_or_zero)(vertex_to_eye - position)
        vertex_to_eye64 = wp.vec3d()  # the same in float64, for the float64 half vector
        if wp.static(precise_half and key.any_specular):
            vertex_to_eye64 = wp.static(load3_64)(points64, 0)
            if wp.static(key.local_viewer):
                vertex_to_eye64 = wp.static(normalize_or_zero_64)(vertex_to_eye64 - wp.vec3d(position))

        specular_sum = vec3w(wide(0.0))
        product_row = product_base + material * light_count * wp.static(PRODUCT_SIZE)
        for i in range(wp.static(unrolled_count)):
            ambient_diffuse, specular = wp.static(light_terms[i])(
                constants,
                light_base + i * wp.static(LIGHT_SIZE),
                product_row + i * wp.static(PRODUCT_SIZE),
                position,
                normal,
                vertex_to_eye,
                shininess,
                reflectance,
                points64,
                3 + 3 * i,
                vertex_to_eye64,
            )
            primary = primary + ambient_diffuse
            if wp.static(specular_flags[i]):
                specular_sum = specular_sum + specular
        if wp.static(key.light_loop):
            for i in range(light_count):
                ambient_diffuse, specular = wp.static(loop_term)(
                    constants,
                    light_base + i * wp.static(LIGHT_SIZE),
                    product_row + i * wp.static(PRODUCT_SIZE),
                    position,
                    normal,
                    vertex_to_eye,
                    shininess,
                    reflectance,
                    points64,
                    3 + 3 * i,
                    vertex_to_eye64,
                )
                primary = primary + ambient_diffuse
                if wp.static(loop_specular):
                    specular_sum = specular_sum + specular

        secondary = vec3s(scalar(0.0))
        if wp.static(any_specular):
            if wp.static(key.separate_specular):
                secondary = wp.static(clamp3)(wp.static(narrow)(specular_sum))
            else:
                primary = primary + specular_sum
        primary_colour = wp.static(clamp3)(wp.static(narrow)(primary))
        alpha = wp.static(clamp01)(alpha)

        if wp.static(key.split):
            primary_out[v] = vec4o(output(primary_colour[0]), output(primary_colour[1]), output(primary_colour[2]), output(alpha))
            secondary_out[v] = vec4o(output(secondary[0]), output(secondary[1]), output(secondary[2]), output(1.0))
        else:
            color = primary_colour
            if wp.static(key.separate_specular):
                color = wp.static(clamp3)(primary_colour + secondary)  # GL's colour sum
            color_out[v] = vec4o(output(color[0]), output(color[1]), output(color[2]), output(alpha))

    shade.__name__ = shade.__qualname__ = _unique_name("shade", key.tag)
    return wp.kernel(shade, module="unique", enable_backward=False)
