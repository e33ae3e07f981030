"""CallPlan: everything one engine call runs, decided once from the model objects.

``plan_call`` validates a call's parameters and derives, once, what the engine needs
besides the arrays: the feature key (features.derive_key), the lights that contribute, the
materials in effect, the light model in effect, the lane width and, for calls of at least
``BAKE_THRESHOLD`` vertices, the exponents baked into the kernel. ``engine.run_plan`` runs a
plan, ``kernel_cache.kernel_status`` looks up its kernel and ``inspect`` reports it, so that
all three see the same kernel: ``CallPlan.kernel_name`` names the Warp kernel the engine
launches. ``merge_plans`` joins plans that may run as one call (batching meshes).

Numpy and the model objects only: no Warp, no USD.
"""

from __future__ import annotations

import functools
import hashlib
import operator
from collections.abc import Hashable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from . import features
from .approx import Approx, as_approx
from .features import FeatureKey, check_lights, check_materials, derive_key
from .model import Light, LightModel, Material
from .precision import lane_width

__all__ = [
    "BAKED_EXPONENT_LIMIT",
    "BAKE_THRESHOLD",
    "CallPlan",
    "bakeable_exponent",
    "baked_exponents",
    "merge_plans",
    "name_digest",
    "plan_call",
]

#: Calls with at least this many vertices run kernels with their integer exponents baked in
#: (kernels: a squaring chain per exponent); smaller ones share the key's kernel, so that
#: fewer kernels compile. The run-time squaring does the same multiplications in the same
#: order: the colours are bit-identical either way.
BAKE_THRESHOLD = 65_536

#: Integer exponents up to this are baked into the kernel as squaring chains (GL's largest
#: shininess and spot exponent is 128).
BAKED_EXPONENT_LIMIT = 128


@dataclass(frozen=True)
class CallPlan:
    """One engine call, minus its arrays.

    Attributes:
        key: the feature key (``str(key)`` is its tag).
        lights: the lights kept, in the order the kernel evaluates them.
        materials: the materials in effect (front or back); more than one: indexed.
        model: the light model in effect (after the approximations' changes).
        exponents: the baked exponents, (shininess or None, per light spot exponent or
            None), or None when they are read at run time (small calls, or nothing bakes).
        lane_width: vertices per kernel thread.
        vertex_count: the number of vertices the call shades.
    """

    key: FeatureKey
    lights: tuple[Light, ...]
    materials: tuple[Material, ...]
    model: LightModel
    exponents: tuple | None
    lane_width: int
    vertex_count: int

    @property
    def kernel_name(self) -> str:
        """The name of the Warp kernel the engine launches for this plan (stable across processes)."""
        return _kernel_name(self.key, self.lane_width, self.exponents)

    @functools.cached_property
    def batch_key(self) -> Hashable:
        """Equal for plans that may run as one call (``merge_plans``): the same kernel but for
        the material mode (merged materials are selected per vertex) and the baked exponents
        (decided for the merged call), the same lights and the same light model. Made once
        per plan (batching reads it per mesh and frame; ``replace`` builds a new key)."""
        return (replace(self.key, indexed_material=False), self.lights, self.model)

    def __str__(self) -> str:
        return self.key.tag if self.exponents is None else f"{self.key.tag} exponents={self.exponents}"


@functools.lru_cache(maxsize=1024)
def _kernel_name(key: FeatureKey, width: int, exponents) -> str:
    return "shade_lanes_" + name_digest((key, width, exponents))


def bakeable_exponent(exponent: float) -> int | None:
    """``exponent`` as an int when a kernel bakes it (an integer in [0, BAKED_EXPONENT_LIMIT]), else None."""
    if 0.0 <= exponent <= BAKED_EXPONENT_LIMIT and float(exponent).is_integer():
        return int(exponent)
    return None


@functools.lru_cache(maxsize=1024)
def baked_exponents(key: FeatureKey, lights: tuple[Light, ...], materials: tuple[Material, ...]):
    """The exponents a large call's kernel bakes: (shininess or None, per light spot exponent or None).

    An exponent is baked when it is an integer in [0, BAKED_EXPONENT_LIMIT] (bakeable_exponent),
    the power mode is exact or squaring, and (shininess) one value holds for every material.
    Returns None when nothing is baked, so that such calls share the key's plain kernel.
    """
    if key.approx.power not in ("exact", "squaring"):
        return None
    shininess = None
    if key.any_specular and len({m.shininess for m in materials}) == 1:
        shininess = bakeable_exponent(materials[0].shininess)
    spots = [bakeable_exponent(light.spot_exponent) if light.is_spot else None for light in lights]
    if key.light_loop:  # one loop body: baked only when every light shares the exponent
        spots = [spots[0]] if len(set(spots)) == 1 else [None]
    if shininess is None and all(spot is None for spot in spots):
        return None
    return (shininess, tuple(spots))


def _vertex_count(value) -> int:
    try:
        count = operator.index(value)
    except TypeError:
        raise TypeError(f"vertex_count must be an integer, got {value!r}") from None
    if count < 0:
        raise ValueError(f"vertex_count must be >= 0, got {count}")
    return count


def _flag(name: str, value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be a bool, got {value!r}")
    return bool(value)


def _plan(key, lights, materials, model, vertex_count: int) -> CallPlan:
    exponents = baked_exponents(key, lights, materials) if vertex_count >= BAKE_THRESHOLD else None
    return CallPlan(key, lights, materials, model, exponents, lane_width(key.precision), vertex_count)


def plan_call(
    lights: Sequence[Light],
    material: Material | Sequence[Material],
    model: LightModel,
    *,
    vertex_count: int,
    back: bool = False,
    back_material: Material | Sequence[Material] | None = None,
    has_material_index: bool = False,
    has_vertex_color: bool = False,
    precision: str = "fp32",
    split: bool = False,
    specialize: bool = True,
    approx: Approx | str | None = None,
) -> CallPlan:
    """The plan of a ``shade`` (``split=False``) or ``shade_split`` call with these parameters.

    Culls nothing (culling is the caller's: warp_light.culling) but drops the lights that
    contribute exactly nothing; bakes the exponents when ``vertex_count >= BAKE_THRESHOLD``.

    Args:
        lights: the enabled lights.
        material: the front material, or a list selected per vertex by a material index.
        model: the light model.
        vertex_count: the number of vertices the call shades.
        back: the back side is shaded (normals negated, ``back_material`` if given).
        back_material: the back material(s), used when ``back`` is True.
        has_material_index: the call passes ``material_index``.
        has_vertex_color: the call passes ``vertex_color``.
        precision: "fp16", "fp32" or "fp64".
        split: primary and secondary colours separately (``shade_split``).
        specialize: False gives the "everything enabled" plan (every term compiled in,
            every light evaluated; the same colours).
        approx: approximations (warp_light.approx: an Approx or "NAME[,NAME]"); None is exact.

    Raises:
        TypeError, ValueError: naming the bad argument.
    """
    identity = _identity(lights, material, model, back_material, (vertex_count, back, has_material_index, has_vertex_color,
                                                                   precision, split, specialize, approx))
    if identity is not None:
        try:
            cached = _recent_plans.get(identity)
        except TypeError:  # e.g. an unhashable approx
            cached = identity = None
        if cached is not None:
            return cached[1]
    plan = _plan_call(lights, material, model, vertex_count, back, back_material, has_material_index, has_vertex_color,
                      precision, split, specialize, approx)
    if identity is not None:
        if len(_recent_plans) >= _RECENT_PLANS:
            _recent_plans.clear()
        # the entry holds the model objects (lists copied: they may change), so that their ids
        # are not reused while it lives
        held = tuple(tuple(value) if type(value) is list else value for value in (lights, material, back_material))
        _recent_plans[identity] = (held + (model,), plan)
    return plan


#: plan_call's results by the identity of their (immutable) model objects: repeated calls
#: with the same Light, Material and LightModel objects skip validation and key derivation
#: (hashing a tuple of frozen dataclasses hashes every field, every time).
_recent_plans: dict = {}
_RECENT_PLANS = 512


def _sequence_ids(values) -> tuple:
    return tuple(map(id, values))


#: How each argument type is identified (by type exactly: subclasses are planned uncached).
_IDENTIFY = {Light: id, Material: id, LightModel: id, type(None): id, list: _sequence_ids, tuple: _sequence_ids}


def _identity(lights, material, model, back_material, flags):
    """The identity key of a plan_call, or None when its arguments are not of plain types.

    ``flags``: (vertex_count, back, has_material_index, has_vertex_color, precision, split,
    specialize, approx). Equal flags give equal plans (plan_call takes the truth of the
    others) but for the types of these two: back=1 must not find back=True's plan (it is an
    error), nor vertex_count=np.int64(5) vertex_count=5's.
    """
    identify = _IDENTIFY.get
    try:
        parts = (identify(type(lights))(lights), identify(type(material))(material), identify(type(model))(model),
                 identify(type(back_material))(back_material))
    except TypeError:  # an argument of another type (None is not callable)
        return None
    if type(flags[0]) is not int:
        return None
    # the thresholds are read for tests that change them
    return parts + flags + (type(flags[1]), BAKE_THRESHOLD, features.MAX_UNROLLED_LIGHTS)


def _plan_call(lights, material, model, vertex_count, back, back_material, has_material_index, has_vertex_color, precision, split,
               specialize, approx) -> CallPlan:
    count = _vertex_count(vertex_count)
    back = _flag("back", back)
    light_tuple = check_lights(lights)
    materials, back_materials = check_materials(material, back_material)
    key, kept, in_effect, effective_model = derive_key(
        light_tuple, materials, model, back=back, back_materials=back_materials,
        has_material_index=bool(has_material_index), has_vertex_color=bool(has_vertex_color), precision=precision,
        split=bool(split), specialize=bool(specialize), approx=as_approx(approx),
    )
    return _plan(key, kept, in_effect, effective_model, count)


def merge_plans(plans: Sequence[CallPlan]) -> tuple[CallPlan, tuple[np.ndarray, ...]]:
    """One plan over the concatenated vertices of plans of one batch key.

    Materials are merged in order of first use (equal materials share a slot); the merged
    plan is indexed when more than one remains, and its exponents are decided for the total
    vertex count. It equals the ``plan_call`` of the merged call.

    Returns:
        (merged plan, per input plan an int64 array mapping its material indices, 0 for a
        plan with one material, to the merged plan's).

    Raises:
        ValueError: no plans, or plans of different batch keys.
    """
    plans = tuple(plans)
    if not plans:
        raise ValueError("merge_plans needs at least one plan")
    for position, plan in enumerate(plans):
        if not isinstance(plan, CallPlan):
            raise TypeError(f"plans[{position}] must be a CallPlan, got {plan!r}")
    first = plans[0]
    for position, plan in enumerate(plans[1:], start=1):
        if plan.batch_key != first.batch_key:
            raise ValueError(f"plans[{position}] ({plan}) cannot run in one call with plans[0] ({first}): their batch keys differ")
    slots: dict[Material, int] = {}
    maps = tuple(np.array([slots.setdefault(m, len(slots)) for m in plan.materials], dtype=np.int64) for plan in plans)
    materials = tuple(slots)
    key = replace(first.key, indexed_material=len(materials) > 1)
    return _plan(key, first.lights, materials, first.model, sum(plan.vertex_count for plan in plans)), maps


def name_digest(cache_key) -> str:
    """16 hex digits naming what ``cache_key`` (a tuple of plain values, keys and bits)
    generates: Warp kernels (CallPlan.kernel_name) and their functions take their names
    from it, stable across processes (the repr of plain values is)."""
    return hashlib.sha1(repr(cache_key).encode()).hexdigest()[:16]
