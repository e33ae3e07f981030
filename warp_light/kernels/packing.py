"""Host-side packing of a call's constants, in the layout of kernels.layout. Pure numpy (no Warp).

Everything the kernel reads besides the vertex data is computed here once per call, in
float64, and narrowed once to the wide type: the products of material and light colours,
cos of the cutoffs, unit spot axes, the base colour, light points rebased on the call's
local origin (and pulled in when too far for the wide type), and the attenuation re-expanded
for a pulled-in light.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .. import approx as _approx
from ..features import FeatureKey
from ..model import Light, LightModel, Material, unit_vector
from ..precision import HALF_MAX, colour_limit, point_limit, precise_half_vector, wide_dtype
from . import layout as L
from .layout import ConstantLayout

__all__ = ["ConstantLayout", "pack_constants", "pack_points64"]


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
        key: the call's key (CallPlan.key).
        lights: the contributing lights, in the key's order (CallPlan.lights).
        materials: the materials in effect (one unless the key is indexed).
        model: the light model in effect.
        origin: the local origin (x, y, z) subtracted from every point, in eye units.
        scale: the factor rebased points are multiplied by (precision.position_scale);
            attenuation's k1 and k2 are divided by it and its square, so that att is unchanged.

    Returns:
        (constants, layout): a 1-D array of the key's wide type and its offsets.
    """
    np_wide = wide_dtype(key.precision)
    limit = point_limit(np_wide)
    wide_max = float(np.finfo(np_wide).max)
    template, layout, positional, points = _origin_free_constants(key, tuple(lights), tuple(materials), model)
    values = template.copy()
    if model.local_viewer:
        viewer, _ = _rebased_point(model.viewer_position, origin, scale, limit)
        values[L.VIEWER : L.VIEWER + 3] = _stored_like_positions(viewer, key.precision)
    # what depends on the origin and the scale: the positional lights' points, and their
    # attenuation unless it is the template's (unit scale, not pulled in)
    for index, (rebased, pulled_by) in zip(positional, _rebased_points(points, origin, scale, limit)):
        block = layout.light(index)
        values[block + L.POINT : block + L.POINT + 3] = _stored_like_positions(rebased, key.precision)
        if pulled_by or scale != 1.0:
            values[block + L.ATTENUATION : block + L.ATTENUATION + 3] = _packed_attenuation(
                lights[index].attenuation, pulled_by, scale, wide_max)

    with np.errstate(over="ignore"):  # (only the unused attenuation of a directional light can overflow)
        constants = values.astype(np_wide)
    if key.approx.power == "table":  # power tables appended; exponents become their offsets
        shininess_slots = [layout.material(m) + L.SHININESS for m in range(len(materials))]
        spot_slots = [layout.light(i) + L.SPOT_EXPONENT for i in range(len(lights))]
        constants = _approx.attach_power_tables(constants, shininess_slots + spot_slots)
    return constants, layout


@functools.lru_cache(maxsize=256)
def _origin_free_constants(
    key: FeatureKey, lights: tuple[Light, ...], materials: tuple[Material, ...], model: LightModel
) -> tuple[np.ndarray, ConstantLayout, tuple[int, ...], tuple]:
    """(float64 values, layout, indices of the positional lights, their points): every constant of a call
    but those that depend on its origin and scale (the local viewer, the positional lights'
    points and attenuation), which pack_constants writes into a copy. Cached: a scene's
    meshes each have an origin of their own but share their lights and materials."""
    np_wide = wide_dtype(key.precision)
    colours = colour_limit(np_wide)
    wide_max = float(np.finfo(np_wide).max)
    layout = ConstantLayout(len(materials), len(lights))
    values = np.zeros(layout.size, dtype=np.float64)

    scene_ambient = model.ambient[:3]
    if not model.local_viewer:
        values[L.VIEWER : L.VIEWER + 3] = model.viewer_direction
    values[L.SCENE_AMBIENT : L.SCENE_AMBIENT + 3] = scene_ambient

    for index, material in enumerate(materials):
        block = layout.material(index)
        if key.vertex_color:
            base = material.emission[:3]
        else:
            base = [e + a * s for e, a, s in zip(material.emission, material.ambient, scene_ambient)]
        values[block + L.BASE : block + L.BASE + 3] = _clip_colour(base, colours)
        values[block + L.ALPHA] = _clip_colour([material.diffuse[3]], colours)[0]
        values[block + L.SHININESS] = min(material.shininess, wide_max)  # x^(huge) is 0 or 1 alike

    positional = []
    for index, light in enumerate(lights):
        block = layout.light(index)
        if light.is_directional:
            vector = unit_vector(light.point)
            values[block + L.POINT : block + L.POINT + 3] = vector
            values[block + L.HALF : block + L.HALF + 3] = unit_vector([v + e for v, e in zip(vector, model.viewer_direction)])
            values[block + L.ATTENUATION : block + L.ATTENUATION + 3] = light.attenuation  # unused: att = 1
        else:  # the point: pack_constants (the half vector stays 0); attenuation as at unit scale
            positional.append(index)
            values[block + L.ATTENUATION : block + L.ATTENUATION + 3] = _packed_attenuation(light.attenuation, 0.0, 1.0, wide_max)
        values[block + L.SPOT_AXIS : block + L.SPOT_AXIS + 3] = unit_vector(light.spot_direction)
        values[block + L.COS_CUTOFF] = light.spot_cos_cutoff
        values[block + L.SPOT_EXPONENT] = min(light.spot_exponent, wide_max)
        values[block + L.IS_DIRECTIONAL] = 1.0 if light.is_directional else 0.0

    for m, material in enumerate(materials):
        for i, light in enumerate(lights):
            block = layout.product(m, i)
            if key.vertex_color:
                ambient, diffuse = light.ambient[:3], light.diffuse[:3]
            else:
                ambient = [a * b for a, b in zip(material.ambient, light.ambient[:3])]
                diffuse = [a * b for a, b in zip(material.diffuse, light.diffuse[:3])]
            specular = [a * b for a, b in zip(material.specular, light.specular[:3])]
            values[block + L.AMBIENT_PRODUCT : block + L.AMBIENT_PRODUCT + 3] = _clip_colour(ambient, colours)
            values[block + L.DIFFUSE_PRODUCT : block + L.DIFFUSE_PRODUCT + 3] = _clip_colour(diffuse, colours)
            values[block + L.SPECULAR_PRODUCT : block + L.SPECULAR_PRODUCT + 3] = _clip_colour(specular, colours)
    values.setflags(write=False)  # shared by every call of the key: pack_constants copies it
    return values, layout, tuple(positional), tuple(lights[index].point for index in positional)


def pack_points64(
    key: FeatureKey, lights: tuple[Light, ...], model: LightModel, origin: tuple[float, float, float], scale: float = 1.0
) -> np.ndarray | None:
    """float64 copies of the viewer and the light points for fp32's float64 half vector.

    Layout (layout.VIEWER64, layout.point64_offset): the local viewer's rebased position or
    the infinite viewer's direction, then per light its rebased (pulled-in) point or unit
    direction, as pack_constants packs them. None when the key's precision does not use them.
    """
    if not (precise_half_vector(key.precision) and key.any_specular):
        return None
    limit = point_limit(np.float32)
    values = np.zeros(L.point64_offset(len(lights)), dtype=np.float64)
    if model.local_viewer:
        values[L.VIEWER64 : L.VIEWER64 + 3] = _rebased_point(model.viewer_position, origin, scale, limit)[0]
    else:
        values[L.VIEWER64 : L.VIEWER64 + 3] = model.viewer_direction
    rebased_lights = _rebased_points([light.point for light in lights if not light.is_directional], origin, scale, limit)
    for index, light in enumerate(lights):
        offset = L.point64_offset(index)
        if light.is_directional:
            values[offset : offset + 3] = unit_vector(light.point)
        else:
            values[offset : offset + 3] = next(rebased_lights)[0]
    return values


def _stored_like_positions(point, precision: str) -> tuple[float, float, float]:
    """fp16: a (rebased, scaled) point rounded to half as the positions are, within half's range.

    A vertex exactly at a positional light (or at the local viewer) must stay exactly there:
    rounded to half while the light stays float32, it sat ~2^-11 of the scene's size away in
    half of the cases, with a made-up direction (diffuse, spot) instead of the defined value.
    """
    if precision != "fp16":
        return tuple(point)  # type: ignore[return-value]
    return tuple(float(np.float16(c)) if abs(c) <= HALF_MAX else c for c in point)  # type: ignore[return-value]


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


#: Inputs and offsets whose quarters are normal floats (or zero), also once divided by their
#: row's largest, and whose differences cannot overflow: there _rebased_point's mantissa and
#: exponent steps are exact, and it returns
#: (point - origin) * scale rounded once, as one float64 subtraction does.
_NORMAL_LOW = 2.0**-1020
_NORMAL_HIGH = 2.0**1020
#: |rebased| <= sqrt(3) x its largest component; with this margin hypot's rounding cannot
#: take a point the bound keeps past the limit.
_LENGTH_BOUND = 1.75


def _rebased_points(points, origin, scale: float, limit: float):
    """``_rebased_point`` of each point (an iterator of its results, in order), in one numpy
    pass when every point is in the range where that pass gives the same bits (no pull-in,
    no overflow, no subnormal step, no point at the origin); else point by point. A call
    shading many meshes under the same lights packs them once per mesh (bench_peers' 1000
    meshes: 8 lights each call)."""
    if not points:
        return iter(())
    given = np.array([point[:3] for point in points], dtype=np.float64)
    at = np.array(origin[:3], dtype=np.float64)
    with np.errstate(all="ignore"):
        offsets = given - at
        rebased = offsets * scale
    inputs = np.abs(np.concatenate([given.ravel(), at]))
    magnitudes, scaled = np.abs(offsets), np.abs(rebased)
    exact = (
        bool(((inputs == 0.0) | ((inputs >= _NORMAL_LOW) & (inputs < _NORMAL_HIGH))).all())
        and bool(((magnitudes == 0.0) | (magnitudes >= 4.0 * _NORMAL_LOW)).all())
        # _rebased_point scales a row by its largest component: no component may become subnormal
        and bool(((magnitudes == 0.0) | (magnitudes >= magnitudes.max(axis=1, keepdims=True) * _NORMAL_LOW)).all())
        and bool(((scaled == 0.0) | (scaled >= _NORMAL_LOW)).all())
        and bool((scaled.max(axis=1) > 0.0).all())
        and float(scaled.max()) * _LENGTH_BOUND <= limit
    )
    if exact:
        return ((row, 0.0) for row in map(tuple, rebased.tolist()))
    return (_rebased_point(point, origin, scale, limit) for point in points)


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
