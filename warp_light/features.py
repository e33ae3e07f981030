"""FeatureKey: which terms of the lighting equation a call needs.

Modelled on Mesa's fixed-function "state key" (src/mesa/main/ffvertex_prog.c): a small,
hashable description of the GL state that decides which code the vertex program holds.
Here it decides which Warp kernel runs (warp_light.kernels generates one per key), so it
is derived from the model objects only, never from array contents:

* global bits: emission, scene ambient, local viewer, separate specular, back side,
  material mode (constant, indexed by ``material_index``, vertex colour), output mode;
* one ``LightBits`` per contributing light (directional/positional, spot, attenuation, and
  which of the ambient, diffuse and specular terms can be non-zero);
* the precision.

A term whose colour product (material x light) is exactly zero for every material of the
call is switched off, so it is not compiled; a light with no term left is dropped. Bits that
cannot change the result are canonicalized (local viewer and separate specular are off when
no light has specular), so that such calls share one kernel.

Above ``MAX_UNROLLED_LIGHTS`` lights the kernel loops over a light array instead of
unrolling one code block per light; the key then holds a single ``LightBits``, the union of
every light's bits, and says so with ``light_loop=True``. Any number of lights works.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, fields, replace
from typing import Sequence

from .approx import EXACT, Approx, as_approx, effective
from .model import Light, LightModel, Material
from .precision import PRECISIONS, check_precision

__all__ = [
    "FeatureKey",
    "LightBits",
    "MAX_UNROLLED_LIGHTS",
    "PRECISIONS",
    "as_material_list",
    "check_lights",
    "check_materials",
    "check_model",
    "derive_key",
    "feature_key",
    "light_bits",
]

#: Up to this many lights the kernel unrolls one specialised block per light; above it the
#: kernel loops over the light array with the union of the lights' bits.
MAX_UNROLLED_LIGHTS = 16


@dataclass(frozen=True)
class LightBits:
    """What one light contributes (or, in a light loop, the union over all lights).

    Attributes:
        directional: the light is directional (w = 0); in a union, some light is.
        positional: the light is positional (w != 0); in a union, some light is.
        spot: the spot cutoff is not 180 degrees.
        attenuation: a positional light with attenuation other than (1, 0, 0).
        ambient: a_cm * a_cli can be non-zero.
        diffuse: d_cm * d_cli can be non-zero.
        specular: s_cm * s_cli can be non-zero.
    """

    directional: bool
    positional: bool
    spot: bool
    attenuation: bool
    ambient: bool
    diffuse: bool
    specular: bool

    def union(self, other: "LightBits") -> "LightBits":
        """The bits of a loop body that must handle both lights."""
        return LightBits(*(getattr(self, f.name) or getattr(other, f.name) for f in fields(self)))

    @property
    def tag(self) -> str:
        """A short identifier, e.g. ``P-spot-att-ADS``; usable in generated function names."""
        kind = ("D" if self.directional else "") + ("P" if self.positional else "")
        parts = [kind]
        if self.spot:
            parts.append("spot")
        if self.attenuation:
            parts.append("att")
        parts.append("".join(letter for letter, on in zip("ADS", (self.ambient, self.diffuse, self.specular)) if on))
        return "-".join(parts)

    def __str__(self) -> str:
        return self.tag


@dataclass(frozen=True)
class FeatureKey:
    """Everything the kernel factory needs to know; equal keys share one compiled kernel.

    Attributes:
        precision: "fp16", "fp32" or "fp64".
        emission: some material's emission e_cm is non-zero.
        global_ambient: a_cm * a_cs can be non-zero.
        local_viewer: half vectors use the vertex-to-eye direction (only set when some
            light has specular).
        separate_specular: specular goes to the secondary colour (only set when some light
            has specular).
        back: the back side of two-sided lighting (normals negated).
        indexed_material: materials are selected per vertex by ``material_index``.
        vertex_color: GL_COLOR_MATERIAL: per-vertex colours replace ambient and diffuse.
        split: the kernel writes primary and secondary colours (``shade_split``) instead of
            their colour sum (``shade``).
        light_loop: lights run in a loop over the light array, with ``lights`` holding one
            entry, the union of every light's bits; else one unrolled block per light.
        lights: the contributing lights' bits, in the order of the call's light list.
        approx: the approximations the kernel compiles (warp_light.approx; default exact).
    """

    precision: str
    emission: bool
    global_ambient: bool
    local_viewer: bool
    separate_specular: bool
    back: bool
    indexed_material: bool
    vertex_color: bool
    split: bool
    light_loop: bool
    lights: tuple[LightBits, ...]
    approx: Approx = EXACT

    @property
    def any_specular(self) -> bool:
        return any(bits.specular for bits in self.lights)

    @property
    def tag(self) -> str:
        """A compact identifier of the key, e.g. for kernel names and logs."""
        flags = [
            name
            for name in (
                "emission",
                "global_ambient",
                "local_viewer",
                "separate_specular",
                "back",
                "indexed_material",
                "vertex_color",
                "split",
                "light_loop",
            )
            if getattr(self, name)
        ]
        tag = f"{self.precision}[{','.join(flags)}]({';'.join(bits.tag for bits in self.lights)})"
        return tag if self.approx.is_exact else f"{tag}~{self.approx.tag}"

    def __str__(self) -> str:
        return self.tag


def _rgb_nonzero(product: Sequence[float]) -> bool:
    return any(component != 0.0 for component in product[:3])


def _product(a: Sequence[float], b: Sequence[float]) -> tuple[float, ...]:
    return tuple(x * y for x, y in zip(a[:3], b[:3]))


def as_material_list(material: Material | Sequence[Material], parameter: str = "material") -> tuple[Material, ...]:
    """A material or a non-empty sequence of them, as a tuple; TypeError/ValueError otherwise."""
    if isinstance(material, Material):
        return (material,)
    try:
        materials = tuple(material)
    except TypeError:
        raise TypeError(f"{parameter} must be a Material or a sequence of Materials, got {material!r}") from None
    if not materials:
        raise ValueError(f"{parameter} must hold at least one Material, got an empty sequence")
    for position, item in enumerate(materials):
        if not isinstance(item, Material):
            raise TypeError(f"{parameter}[{position}] must be a Material, got {item!r}")
    return materials


def light_bits(light: Light, materials: Sequence[Material], has_vertex_color: bool) -> LightBits | None:
    """The bits of one light, or None when it contributes exactly zero for every material.

    With vertex colours the ambient and diffuse reflectances are per-vertex unknowns, so
    those terms are on when the light's own colour is non-zero.
    """
    if has_vertex_color:
        ambient = _rgb_nonzero(light.ambient)
        diffuse = _rgb_nonzero(light.diffuse)
    else:
        ambient = any(_rgb_nonzero(_product(m.ambient, light.ambient)) for m in materials)
        diffuse = any(_rgb_nonzero(_product(m.diffuse, light.diffuse)) for m in materials)
    specular = any(_rgb_nonzero(_product(m.specular, light.specular)) for m in materials)
    if not (ambient or diffuse or specular):
        return None
    return LightBits(
        directional=light.is_directional,
        positional=not light.is_directional,
        spot=light.is_spot,
        attenuation=light.has_attenuation,
        ambient=ambient,
        diffuse=diffuse,
        specular=specular,
    )


def check_lights(lights) -> tuple[Light, ...]:
    """``lights`` as a tuple of Light; TypeError naming the argument (or the bad entry) otherwise.

    The one validation of a call's lights (plan_call, feature_key and the engine use it).
    """
    if isinstance(lights, Light):
        raise TypeError("lights must be a sequence of Light, got a single Light (wrap it in a list)")
    try:
        light_tuple = tuple(lights)
    except TypeError:
        raise TypeError(f"lights must be a sequence of Light, got {lights!r}") from None
    for position, light in enumerate(light_tuple):
        if not isinstance(light, Light):
            raise TypeError(f"lights[{position}] must be a Light, got {light!r}")
    return light_tuple


def check_model(model) -> LightModel:
    """``model`` if it is a LightModel; TypeError otherwise."""
    if not isinstance(model, LightModel):
        raise TypeError(f"model must be a LightModel, got {model!r}")
    return model


def check_materials(material, back_material) -> tuple[tuple[Material, ...], tuple[Material, ...] | None]:
    """(front materials, back materials or None) of a call, validated (as_material_list)."""
    return as_material_list(material, "material"), None if back_material is None else as_material_list(back_material, "back_material")


@functools.lru_cache(maxsize=1024)
def derive_key(
    lights: tuple[Light, ...],
    materials: tuple[Material, ...],
    model: LightModel,
    *,
    back: bool,
    back_materials: tuple[Material, ...] | None,
    has_material_index: bool,
    has_vertex_color: bool,
    precision: str,
    split: bool,
    specialize: bool,
    approx: Approx,
) -> tuple[FeatureKey, tuple[Light, ...], tuple[Material, ...], LightModel]:
    """The one derivation of a call's key (cached: it depends on the model objects only).

    Takes validated arguments (``check_lights``, ``check_materials``, ``as_approx``).

    Returns:
        (key, the lights that contribute in the key's order, the materials in effect, the
        light model in effect: one-sided (the side is ``back``: LightModel.one_sided), and
        infinite viewer and half storage act on model and precision).
    """
    model, precision = effective(check_model(model).one_sided(), precision, approx)
    check_precision(precision)
    if back and back_materials is not None:
        materials = back_materials
    if len(materials) > 1 and not has_material_index:
        raise ValueError(
            f"{'back_material' if back and back_materials is not None else 'material'} is a list of "
            f"{len(materials)} materials: material_index (N,) is required to select them"
        )
    indexed = has_material_index and len(materials) > 1

    if not specialize:
        key, packed, materials = _everything_enabled(lights, materials, model, back, indexed, has_vertex_color, precision, split)
        return replace(key, approx=approx.kernel_part), packed, materials, model

    active: list[tuple[Light, LightBits]] = []
    for light in lights:
        bits = light_bits(light, materials, has_vertex_color)
        if bits is not None:
            active.append((light, bits))
    any_specular = any(bits.specular for _, bits in active)
    if len(active) > MAX_UNROLLED_LIGHTS:
        union = active[0][1]
        for _, bits in active[1:]:
            union = union.union(bits)
        light_key: tuple[LightBits, ...] = (union,)
    else:
        light_key = tuple(bits for _, bits in active)

    if has_vertex_color:
        global_ambient = _rgb_nonzero(model.ambient)
    else:
        global_ambient = any(_rgb_nonzero(_product(m.ambient, model.ambient)) for m in materials)
    key = FeatureKey(
        precision=precision,
        emission=any(_rgb_nonzero(m.emission) for m in materials),
        global_ambient=global_ambient,
        local_viewer=model.local_viewer and any_specular,
        separate_specular=model.separate_specular and any_specular,
        back=bool(back),
        indexed_material=indexed,
        vertex_color=bool(has_vertex_color),
        split=bool(split),
        light_loop=len(active) > MAX_UNROLLED_LIGHTS,
        lights=light_key,
        approx=approx.kernel_part,
    )
    return key, tuple(light for light, _ in active), materials, model


#: Every term of a light on: the "everything enabled" comparison path (``specialize=False``).
_ALL_LIGHT_BITS = LightBits(directional=True, positional=True, spot=True, attenuation=True, ambient=True, diffuse=True, specular=True)


def _everything_enabled(lights, materials, model, back, indexed, has_vertex_color, precision, split):
    """The key with every term compiled in and every light evaluated (nothing specialized away).

    The colours equal the specialized kernel's: a term switched on for nothing adds an exact
    zero, attenuation (1, 0, 0) divides by exactly 1, and a light without a spot gets spot
    exponent 0, so that its always-passing cone test (cos 180 = -1) gives 0^0 = x^0 = 1.
    The light model's own choices (local viewer, separate specular) change the result and
    are kept as they are; so is the material mode, which selects the kernel's inputs.
    """
    packed = tuple(light if light.is_spot else light.replace(spot_exponent=0.0) for light in lights)
    loop = len(packed) > MAX_UNROLLED_LIGHTS
    key = FeatureKey(
        precision=precision,
        emission=True,
        global_ambient=True,
        local_viewer=model.local_viewer,
        separate_specular=model.separate_specular,
        back=bool(back),
        indexed_material=indexed,
        vertex_color=bool(has_vertex_color),
        split=bool(split),
        light_loop=loop,
        lights=(_ALL_LIGHT_BITS,) if loop else (_ALL_LIGHT_BITS,) * len(packed),
    )
    return key, packed, materials


def feature_key(
    lights: Sequence[Light],
    material: Material | Sequence[Material] = Material(),
    model: LightModel = LightModel(),
    *,
    back: bool = False,
    back_material: Material | Sequence[Material] | None = None,
    has_material_index: bool = False,
    has_vertex_color: bool = False,
    precision: str = "fp32",
    split: bool = False,
    specialize: bool = True,
    approx: Approx | str | None = None,
) -> FeatureKey:
    """The FeatureKey of a ``shade`` call with these parameters: ``plan_call(...).key``, from
    the same derivation (:func:`derive_key`), without a vertex count.

    Args:
        lights: the enabled lights.
        material: the front material, or a list selected per vertex by a material index.
        model: the light model.
        back: the back side is shaded (normals negated, ``back_material`` if given).
        back_material: the back material(s), used when ``back`` is True.
        has_material_index: the call passes ``material_index`` (only meaningful with a list
            of more than one material).
        has_vertex_color: the call passes ``vertex_color``.
        precision: "fp16", "fp32" or "fp64".
        split: the call is ``shade_split`` (primary and secondary colours separately).
        specialize: False gives the "everything enabled" key: every term compiled in and
            every light evaluated (for comparisons; the colours are the same).
        approx: approximations (warp_light.approx: an Approx or "NAME[,NAME]"); None is exact.

    Returns:
        The key; print it or use ``key.tag`` to see which terms are compiled.
    """
    materials, back_materials = check_materials(material, back_material)
    key, _, _, _ = derive_key(
        check_lights(lights), materials, model, back=bool(back), back_materials=back_materials,
        has_material_index=bool(has_material_index), has_vertex_color=bool(has_vertex_color), precision=precision,
        split=bool(split), specialize=bool(specialize), approx=as_approx(approx),
    )
    return key
