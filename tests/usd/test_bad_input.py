"""Bad input through the CLI: one-attribute mutations of a valid stage (issue 11).

Each mutation of the small valid stage below ends in exactly one of two ways:

* exit 0: the output holds finite colours in [0, 1]; stderr holds only ``warp-light:
  warning:`` lines (the expected one where a value was repaired or ignored);
* exit 2: stderr is exactly one ``warp-light: error:`` line naming the file, the prim and the
  attribute, and no output (nor any temporary file) is left behind.

In both cases there is no traceback and no Python/numpy warning, and the input is
byte-identical afterwards. The runs are in-process (``cli.main``) with every Python warning
recorded and asserted absent; two subprocess runs show that nothing else reaches stderr.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, Vt

from warp_light.cli import EXIT_BAD_INPUT, EXIT_OK, main
from warp_light.usd.author import bind_material, define_preview_material, set_gl_material

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
NAN, INF = float("nan"), float("inf")

QUAD, PAINTED, LIGHT, MATERIAL = "/World/Quad", "/World/Painted", "/World/Light", "/World/Looks/Plastic"


def write_valid_stage(path: str, mutate: Callable[[Usd.Stage], None] | None = None) -> None:
    """A quad bound to a UsdPreviewSurface material, a displayColor triangle and a spotlight.

    Every attribute a mutation touches is authored here with a valid value.
    """
    stage = Usd.Stage.CreateNew(path)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    stage.GetRootLayer().customLayerData = {"warpLight": {"ambient": Gf.Vec3f(0.1, 0.1, 0.1), "localViewer": True}}

    quad = UsdGeom.Mesh.Define(stage, QUAD)
    quad.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
    quad.GetFaceVertexCountsAttr().Set([4])
    quad.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3])
    quad.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)  # its authored normals are read (usdview: only for none)
    quad.GetNormalsAttr().Set([(0, 0, 1)] * 4)
    quad.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    quad.AddTransformOp().Set(Gf.Matrix4d(1.0))
    # a camera in front (+Z, looking down -Z): the local viewer has a place (no default-eye note)
    UsdGeom.Camera.Define(stage, "/World/Camera").AddTranslateOp().Set(Gf.Vec3d(0.5, 0.5, 5.0))

    painted = UsdGeom.Mesh.Define(stage, PAINTED)
    painted.GetPointsAttr().Set([(2, 0, 0), (3, 0, 0), (2, 1, 0)])
    painted.GetFaceVertexCountsAttr().Set([3])
    painted.GetFaceVertexIndicesAttr().Set([0, 1, 2])
    painted.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)
    painted.GetDisplayColorPrimvar().Set([(1, 0, 0), (0, 1, 0), (0, 0, 1)])
    painted.GetDisplayColorPrimvar().SetInterpolation(UsdGeom.Tokens.vertex)

    material = define_preview_material(stage, MATERIAL, {"diffuseColor": (0.6, 0.4, 0.2), "roughness": 0.4, "opacity": 1.0})
    set_gl_material(material, shininess=20.0)
    bind_material(quad, material)

    light = UsdLux.SphereLight.Define(stage, LIGHT)
    light.AddTranslateOp().Set(Gf.Vec3d(1.0, 0.5, 2.0))
    light.GetIntensityAttr().Set(1.0)
    light.GetColorAttr().Set(Gf.Vec3f(1.0, 1.0, 1.0))
    light.GetExposureAttr().Set(0.0)
    light.GetEnableColorTemperatureAttr().Set(True)
    light.GetColorTemperatureAttr().Set(6500.0)
    shaping = UsdLux.ShapingAPI.Apply(light.GetPrim())
    shaping.CreateShapingConeAngleAttr().Set(80.0)
    shaping.CreateShapingFocusAttr().Set(1.0)
    light.GetPrim().CreateAttribute("gl:attenuation", Sdf.ValueTypeNames.Float3, custom=True).Set(Gf.Vec3f(1.0, 0.0, 0.1))
    if mutate is not None:
        mutate(stage)
    stage.GetRootLayer().Save()


# --------------------------------------------------------------------------------------
# The mutations


def _set(path: str, name: str, value) -> Callable[[Usd.Stage], None]:
    """Set the existing attribute ``name`` of ``path`` to ``value``."""

    def mutate(stage: Usd.Stage) -> None:
        attribute = stage.GetPrimAtPath(path).GetAttribute(name)
        assert attribute, f"{path}.{name} is not authored by write_valid_stage"
        attribute.Set(value)

    return mutate


def _retype(path: str, name: str, type_name, value) -> Callable[[Usd.Stage], None]:
    """Replace the attribute ``name`` of ``path`` by one of another type."""

    def mutate(stage: Usd.Stage) -> None:
        prim = stage.GetPrimAtPath(path)
        prim.RemoveProperty(name)
        prim.CreateAttribute(name, type_name, custom=True).Set(value)

    return mutate


def _transform(path: str, matrix: Gf.Matrix4d) -> Callable[[Usd.Stage], None]:
    return _set(path, "xformOp:transform", matrix)


def _layer_data(value) -> Callable[[Usd.Stage], None]:
    def mutate(stage: Usd.Stage) -> None:
        stage.GetRootLayer().customLayerData = {"warpLight": value}

    return mutate


def _bind_missing(stage: Usd.Stage) -> None:
    UsdShade.MaterialBindingAPI(stage.GetPrimAtPath(QUAD)).GetDirectBindingRel().SetTargets([Sdf.Path("/World/Looks/Missing")])


def _light_transform(matrix: Gf.Matrix4d) -> Callable[[Usd.Stage], None]:
    def mutate(stage: Usd.Stage) -> None:
        UsdGeom.Xformable(stage.GetPrimAtPath(LIGHT)).ClearXformOpOrder()
        UsdGeom.Xformable(stage.GetPrimAtPath(LIGHT)).AddTransformOp().Set(matrix)

    return mutate


SHAPING_ANGLE = "inputs:shaping:cone:angle"
V3 = Vt.Vec3fArray


@dataclass(frozen=True)
class Case:
    """A mutation and its expected outcome.

    Attributes:
        mutate: changes one attribute of the valid stage.
        status: the expected exit status.
        named: for exit 2, substrings of the one error line (the prim.attribute); for exit 0,
            substrings of a warning line (empty: no warning expected).
    """

    mutate: Callable[[Usd.Stage], None]
    status: int
    named: tuple[str, ...] = ()


CASES: dict[str, Case] = {
    # truncated arrays
    "points truncated": Case(_set(QUAD, "points", V3([(0, 0, 0), (1, 0, 0), (1, 1, 0)])), 2, (f"{QUAD}.faceVertexIndices", "out of range")),
    "normals truncated": Case(_set(QUAD, "normals", V3([(0, 0, 1)] * 3)), 2, (f"{QUAD}.normals", "3 normals")),
    "faceVertexIndices truncated": Case(_set(QUAD, "faceVertexIndices", Vt.IntArray([0, 1, 2])), 2, (f"{QUAD}.faceVertexCounts", "add up to 4")),
    "displayColor truncated": Case(_set(PAINTED, "primvars:displayColor", V3([(1, 0, 0), (0, 1, 0)])), 2, (PAINTED, "primvars:displayColor", "needs 3")),
    # non-finite values
    "points NaN": Case(_set(QUAD, "points", V3([(0, 0, 0), (1, NAN, 0), (1, 1, 0), (0, 1, 0)])), 2, (f"{QUAD}.points", "not finite")),
    "points Inf": Case(_set(QUAD, "points", V3([(0, 0, 0), (1, 0, 0), (1, 1, -INF), (0, 1, 0)])), 2, (f"{QUAD}.points", "not finite")),
    "normals NaN": Case(_set(QUAD, "normals", V3([(0, 0, NAN)] + [(0, 0, 1)] * 3)), 2, (f"{QUAD}.normals", "not finite")),
    "normals Inf": Case(_set(QUAD, "normals", V3([(0, 0, 1)] * 3 + [(INF, 0, 1)])), 2, (f"{QUAD}.normals", "not finite")),
    "displayColor NaN": Case(_set(PAINTED, "primvars:displayColor", V3([(1, 0, 0), (NAN, 1, 0), (0, 0, 1)])), 2, (PAINTED, "primvars:displayColor", "non-finite")),
    "displayColor Inf": Case(_set(PAINTED, "primvars:displayColor", V3([(1, 0, 0), (0, 1, 0), (0, 0, INF)])), 2, (PAINTED, "primvars:displayColor", "non-finite")),
    # indices and counts
    "index out of range": Case(_set(QUAD, "faceVertexIndices", Vt.IntArray([0, 1, 2, 4])), 2, (f"{QUAD}.faceVertexIndices", "out of range")),
    "index negative": Case(_set(QUAD, "faceVertexIndices", Vt.IntArray([0, -1, 2, 3])), 2, (f"{QUAD}.faceVertexIndices", "-1")),
    "face count zero": Case(_set(QUAD, "faceVertexCounts", Vt.IntArray([0])), 2, (f"{QUAD}.faceVertexCounts", "add up to 0")),
    "extra empty face": Case(_set(QUAD, "faceVertexCounts", Vt.IntArray([4, 0])), 0),
    "face count negative": Case(_set(QUAD, "faceVertexCounts", Vt.IntArray([-4])), 2, (f"{QUAD}.faceVertexCounts", "negative")),
    # transforms
    "singular transform": Case(_transform(QUAD, Gf.Matrix4d(1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1)), 0),
    "NaN transform": Case(_transform(QUAD, Gf.Matrix4d(*([1.0] * 15 + [NAN]))), 2, (QUAD, "xformOp", "not finite")),
    "1e300 transform": Case(_transform(QUAD, Gf.Matrix4d(*([1e300] * 16))), 2, (QUAD, "xformOp", "overflows")),
    "1e100 scale (beyond fp32)": Case(_transform(QUAD, Gf.Matrix4d(1e100, 0, 0, 0, 0, 1e100, 0, 0, 0, 0, 1e100, 0, 0, 0, 0, 1)), 2,
                                      (f"{QUAD}.points (in world space)", "fp64")),
    "1e300 light transform": Case(_light_transform(Gf.Matrix4d(*([1e300] * 16))), 2, (LIGHT, "xformOp")),
    # light values
    "intensity NaN": Case(_set(LIGHT, "inputs:intensity", NAN), 2, (LIGHT, "inputs:intensity", "finite")),
    "intensity Inf": Case(_set(LIGHT, "inputs:intensity", INF), 2, (LIGHT, "inputs:intensity", "finite")),
    "intensity negative": Case(_set(LIGHT, "inputs:intensity", -1.0), 2, (LIGHT, "inputs:intensity", ">= 0")),
    "color NaN": Case(_set(LIGHT, "inputs:color", Gf.Vec3f(1, NAN, 1)), 2, (LIGHT, "inputs:color", "finite")),
    "color Inf": Case(_set(LIGHT, "inputs:color", Gf.Vec3f(INF, 1, 1)), 2, (LIGHT, "inputs:color", "finite")),
    "color negative": Case(_set(LIGHT, "inputs:color", Gf.Vec3f(1, -0.5, 1)), 2, (LIGHT, "inputs:color", ">= 0")),
    "exposure NaN": Case(_set(LIGHT, "inputs:exposure", NAN), 2, (LIGHT, "inputs:exposure", "finite")),
    "exposure Inf": Case(_set(LIGHT, "inputs:exposure", INF), 2, (LIGHT, "inputs:exposure", "finite")),
    "exposure negative": Case(_set(LIGHT, "inputs:exposure", -3.0), 0),
    "exposure 2000": Case(_set(LIGHT, "inputs:exposure", 2000.0), 2, (LIGHT, "inputs:exposure", "overflows")),
    # 0 K: UsdLux's blackbody colour is far above 1 in red, so the lit quad saturates (warned)
    "colour temperature 0": Case(_set(LIGHT, "inputs:colorTemperature", 0.0), 0, ("/World/Quad", "saturate")),
    "cone angle -10": Case(_set(LIGHT, SHAPING_ANGLE, -10.0), 2, (LIGHT, SHAPING_ANGLE, ">= 0")),
    "cone angle 720": Case(_set(LIGHT, SHAPING_ANGLE, 720.0), 0),
    "attenuation negative": Case(_set(LIGHT, "gl:attenuation", Gf.Vec3f(1, -1, 0)), 2, (LIGHT, "gl:attenuation", ">= 0")),
    "attenuation zero": Case(_set(LIGHT, "gl:attenuation", Gf.Vec3f(0, 0, 0)), 2, (LIGHT, "gl:attenuation", "all zero")),
    "attenuation mistyped": Case(_retype(LIGHT, "gl:attenuation", Sdf.ValueTypeNames.String, "1 0 0"), 2, (LIGHT, "gl:attenuation", "3 numbers")),
    # materials
    "roughness NaN": Case(_set(MATERIAL + "/Surface", "inputs:roughness", NAN), 2, (MATERIAL + "/Surface", "inputs:roughness", "finite")),
    "roughness 0": Case(_set(MATERIAL + "/Surface", "inputs:roughness", 0.0), 0),
    "opacity 5": Case(_set(MATERIAL + "/Surface", "inputs:opacity", 5.0), 2, (MATERIAL + "/Surface", "inputs:opacity", "<= 1")),
    "gl:shininess 500": Case(_set(MATERIAL, "gl:shininess", 500.0), 0),
    "gl:shininess negative": Case(_set(MATERIAL, "gl:shininess", -1.0), 2, (MATERIAL, "gl:shininess", ">= 0")),
    "binding to a missing prim": Case(_bind_missing, 0, (QUAD, "material:binding", "/World/Looks/Missing")),
    # the light model in customLayerData
    "warpLight not a dictionary": Case(_layer_data("bright"), 2, ("customLayerData['warpLight']", "dictionary")),
    "warpLight unknown key": Case(_layer_data({"shadows": True}), 0, ("customLayerData['warpLight']", "shadows")),
    "warpLight ambient mistyped": Case(_layer_data({"ambient": "grey"}), 2, ("customLayerData['warpLight']", "ambient")),
    "warpLight ambient NaN": Case(_layer_data({"ambient": Gf.Vec3f(0.1, NAN, 0.1)}), 2, ("customLayerData['warpLight']", "ambient", "finite")),
    "warpLight localViewer mistyped": Case(_layer_data({"localViewer": 1}), 2, ("customLayerData['warpLight']", "localViewer", "bool")),
}


def _digest(path: str) -> str:
    with open(path, "rb") as file:
        return hashlib.sha256(file.read()).hexdigest()


def _lit_colours(output: str) -> list[np.ndarray]:
    stage = Usd.Stage.Open(output)
    found = []
    for prim in stage.Traverse():
        for name in ("primvars:displayColor", "primvars:displayOpacity"):
            attribute = prim.GetAttribute(name)
            if attribute and attribute.HasAuthoredValue() and prim.IsA(UsdGeom.Mesh):
                found.append(np.asarray(attribute.Get(), dtype=np.float64))
    return found


def test_the_valid_stage_is_shaded_without_any_warning(tmp_path, capsys):
    source, output = str(tmp_path / "scene.usda"), str(tmp_path / "out.usda")
    write_valid_stage(source)
    with warnings.catch_warnings(record=True) as recorded:
        warnings.simplefilter("always")
        assert main(["shade", source, "-o", output]) == EXIT_OK
    assert not recorded and capsys.readouterr().err == ""
    colours = _lit_colours(output)
    assert len(colours) == 2  # two meshes' colours (both are opaque: no opacity is written)
    # the quad is lit (the spot reaches it): not every colour is the ambient-only one
    assert any(float(np.ptp(c)) > 0.0 for c in colours)


@pytest.mark.parametrize("name", list(CASES))
def test_a_one_attribute_mutation_ends_cleanly(tmp_path, capsys, name):
    case = CASES[name]
    source, output = str(tmp_path / "scene.usda"), str(tmp_path / "out.usda")
    write_valid_stage(source, case.mutate)
    before = _digest(source)
    with warnings.catch_warnings(record=True) as recorded:
        warnings.simplefilter("always")
        status = main(["shade", source, "-o", output])
    captured = capsys.readouterr()
    assert [str(w.message) for w in recorded] == []  # no numpy or Python warning
    assert "Traceback" not in captured.err
    assert _digest(source) == before
    lines = captured.err.splitlines()
    assert status == case.status, captured.err
    if status == EXIT_OK:
        assert all(line.startswith("warp-light: warning: ") for line in lines), lines
        if case.named:
            assert any(all(part in line for part in case.named) for line in lines), lines
        else:
            assert lines == []
        colours = _lit_colours(output)
        assert colours and all(np.isfinite(c).all() and c.min() >= 0.0 and c.max() <= 1.0 for c in colours)
    else:
        assert status == EXIT_BAD_INPUT
        assert len(lines) == 1 and lines[0].startswith(f"warp-light: error: {source}: "), lines
        for part in case.named:
            assert part in lines[0], (part, lines[0])
        assert sorted(os.listdir(tmp_path)) == ["scene.usda"]  # no output, no temporary file


def test_the_1e300_transform_is_one_line_naming_file_prim_and_transform(tmp_path):
    """Regression (issue 11): it printed eight numpy RuntimeWarnings, then an error naming
    neither the file nor the prim ("normals[0] is not finite: [nan, nan, nan]")."""
    source = str(tmp_path / "huge.usda")
    write_valid_stage(source, CASES["1e300 transform"].mutate)
    before = _digest(source)
    environment = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""), PYTHONWARNINGS="always")
    done = subprocess.run([sys.executable, "-m", "warp_light", "shade", source, "-o", str(tmp_path / "out.usda")],
                          capture_output=True, text=True, env=environment, timeout=300)
    assert done.returncode == EXIT_BAD_INPUT
    assert done.stderr == (
        f"warp-light: error: {source}: {QUAD}.xformOp:transform: the world transform overflows float64 "
        "(its normal transform's cofactors or determinant are not finite)\n"
    )
    assert done.stdout == ""
    assert _digest(source) == before and sorted(os.listdir(tmp_path)) == ["huge.usda"]


def test_a_repaired_value_is_a_warning_line_and_nothing_else(tmp_path):
    """With every Python warning shown, stderr holds exactly warp-light's own warning line."""
    source, output = str(tmp_path / "scene.usda"), str(tmp_path / "out.usda")
    write_valid_stage(source, CASES["binding to a missing prim"].mutate)
    environment = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""), PYTHONWARNINGS="always")
    done = subprocess.run([sys.executable, "-m", "warp_light", "shade", source, "-o", output],
                          capture_output=True, text=True, env=environment, timeout=300)
    assert done.returncode == EXIT_OK, done.stderr
    (line,) = done.stderr.splitlines()
    assert line.startswith("warp-light: warning: ") and QUAD in line and "/World/Looks/Missing" in line
    assert all(np.isfinite(c).all() and 0.0 <= c.min() and c.max() <= 1.0 for c in _lit_colours(output))


def test_the_catalogue_covers_every_category_of_the_issue():
    """The categories issue 11 lists, each with at least one case (guards against pruning)."""
    wanted = [
        "truncated", "NaN", "Inf", "out of range", "index negative", "count zero", "count negative", "singular",
        "NaN transform", "1e300 transform", "intensity", "color", "exposure 2000", "colour temperature 0",
        "cone angle -10", "cone angle 720", "attenuation negative", "attenuation zero", "attenuation mistyped",
        "roughness NaN", "roughness 0", "opacity 5", "gl:shininess 500", "missing prim", "warpLight",
    ]
    assert all(any(part in name for name in CASES) for part in wanted)
    assert len(CASES) >= 44
