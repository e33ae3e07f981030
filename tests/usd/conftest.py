"""Helpers that build small USD stages in memory for the USD-layer tests."""

from __future__ import annotations

import pytest
from pxr import Usd, UsdGeom, UsdLux, UsdShade

from warp_light.usd.author import define_preview_material

DEFAULT = Usd.TimeCode.Default()


@pytest.fixture
def stage() -> Usd.Stage:
    return Usd.Stage.CreateInMemory()


class WarningLog(list):
    """A ``warn`` callable that keeps the messages."""

    def __call__(self, message: str) -> None:
        self.append(message)


@pytest.fixture
def warnings_seen() -> WarningLog:
    return WarningLog()


def xform_cache(time=DEFAULT) -> UsdGeom.XformCache:
    return UsdGeom.XformCache(time)


def define_light(stage: Usd.Stage, kind: str, path: str, **inputs) -> Usd.Prim:
    """A UsdLux light of type ``kind`` with schema inputs set through their getters.

    Keyword names are the getter stems: ``intensity=2`` calls ``GetIntensityAttr().Set(2)``.
    """
    light = getattr(UsdLux, kind).Define(stage, path)
    for stem, value in inputs.items():
        getter = getattr(light, f"Get{stem[0].upper()}{stem[1:]}Attr", None) or getattr(
            UsdLux.LightAPI(light.GetPrim()), f"Get{stem[0].upper()}{stem[1:]}Attr"
        )
        getter().Set(value)
    return light.GetPrim()


def set_custom(prim: Usd.Prim, name: str, type_name, value) -> Usd.Attribute:
    attr = prim.CreateAttribute(name, type_name, custom=True)
    attr.Set(value)
    return attr


def apply_shaping(prim: Usd.Prim, *, cone_angle=None, focus=None) -> None:
    shaping = UsdLux.ShapingAPI.Apply(prim)
    if cone_angle is not None:
        shaping.CreateShapingConeAngleAttr().Set(cone_angle)
    if focus is not None:
        shaping.CreateShapingFocusAttr().Set(focus)


def two_quads(stage: Usd.Stage, path: str = "/World/Mesh") -> Usd.Prim:
    """A mesh of two unit quads sharing an edge: 6 points, 2 faces, 8 face-vertices."""
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (2, 0, 0), (0, 1, 0), (1, 1, 0), (2, 1, 0)])
    mesh.GetFaceVertexCountsAttr().Set([4, 4])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 4, 3, 1, 2, 5, 4])
    return mesh.GetPrim()


def preview_material(stage: Usd.Stage, path: str, **inputs) -> Usd.Prim:
    """A Material whose universal surface is a UsdPreviewSurface with the given inputs (typed by the specification)."""
    return define_preview_material(stage, path, inputs).GetPrim()


def surface_shader(material_prim: Usd.Prim) -> UsdShade.Shader:
    return UsdShade.Shader(material_prim.GetStage().GetPrimAtPath(material_prim.GetPath().AppendChild("Surface")))


def bind(prim: Usd.Prim, material_prim: Usd.Prim, purpose=UsdShade.Tokens.allPurpose) -> None:
    binding = UsdShade.MaterialBindingAPI.Apply(prim)
    binding.Bind(UsdShade.Material(material_prim), materialPurpose=purpose)


class _Builders:
    """The helpers above, as one fixture (conftest modules are not meant to be imported)."""

    default = DEFAULT
    xform_cache = staticmethod(xform_cache)
    define_light = staticmethod(define_light)
    set_custom = staticmethod(set_custom)
    apply_shaping = staticmethod(apply_shaping)
    two_quads = staticmethod(two_quads)
    preview_material = staticmethod(preview_material)
    surface_shader = staticmethod(surface_shader)
    bind = staticmethod(bind)


@pytest.fixture
def build() -> type[_Builders]:
    return _Builders
