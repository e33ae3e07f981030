"""shade_file's output: provenance and settings that survive re-shading, the default format."""

from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

import warp_light as wl
from warp_light.usd import write


def _scene(path, binary=False):
    stage = Usd.Stage.CreateNew(str(path))
    mesh = UsdGeom.Mesh.Define(stage, "/World/Quad")
    mesh.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
    mesh.GetFaceVertexCountsAttr().Set([4])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3])
    mesh.GetSubdivisionSchemeAttr().Set("none")
    light = UsdLux.SphereLight.Define(stage, "/World/Light")
    light.CreateIntensityAttr(0.8)
    UsdGeom.Xformable(light).AddTranslateOp().Set(Gf.Vec3d(0.5, 0.2, 2))
    camera = UsdGeom.Camera.Define(stage, "/World/Camera")
    UsdGeom.Xformable(camera).AddTranslateOp().Set(Gf.Vec3d(2, 2, 3))
    stage.GetRootLayer().customLayerData = {"warpLight": {"localViewer": True}}
    stage.GetRootLayer().Save()
    return str(path)


def _colors(path):
    stage = Usd.Stage.Open(path)
    return np.array(stage.GetPrimAtPath("/World/Quad").GetAttribute("primvars:litColor").Get())


def test_reshading_an_output_keeps_its_settings_and_the_output_says_what_made_it(tmp_path):
    source = _scene(tmp_path / "in.usda")
    first = str(tmp_path / "first.usda")
    # the colours go to primvars:litColor: displayColor, the mesh's colour material, stays the input's
    wl.shade_file(source, first, primvar="litColor", ambient=(0.5, 0.25, 0.125), precision="fp64", time=3.0)
    data = Sdf.Layer.FindOrOpen(first).customLayerData["warpLight"]
    assert data["localViewer"] is True and tuple(data["ambient"]) == (0.5, 0.25, 0.125)  # the input's and the run's
    provenance = data["provenance"]
    assert provenance["tool"] == "warp-light" and provenance["version"] == wl.__version__
    assert provenance["input"] == str(tmp_path / "in.usda")
    assert provenance["settings"]["precision"] == "fp64" and provenance["settings"]["time"] == 3.0
    assert provenance["settings"]["viewer"] == "/World/Camera"
    # shading the output again, with no options, gives the same colours (same settings)
    again = str(tmp_path / "again.usda")
    wl.shade_file(first, again, primvar="litColor", precision="fp64", time=3.0, warn=lambda message: (_ for _ in ()).throw(AssertionError(message)))
    np.testing.assert_allclose(_colors(again), _colors(first), rtol=0, atol=1e-7)
    # ... and differ from a run without the ambient setting (the check can fail)
    plain = str(tmp_path / "plain.usda")
    wl.shade_file(source, plain, primvar="litColor", precision="fp64", time=3.0)
    assert np.abs(_colors(plain) - _colors(first)).max() > 1e-3
    assert Sdf.Layer.FindOrOpen(again).customLayerData["warpLight"]["provenance"]["input"] == first


def test_default_output_keeps_a_small_text_input_text_and_a_binary_one_binary(tmp_path):
    text = _scene(tmp_path / "text.usda")
    binary = _scene(tmp_path / "binary.usdc")
    assert wl.shade_file(text).output.endswith("text.lit.usda")
    summary = wl.shade_file(binary)
    assert summary.output.endswith("binary.lit.usdc")
    assert open(summary.output, "rb").read(8) == b"PXR-USDC"
    assert write.default_output_extension(binary) == ".usdc"


def test_a_mesh_no_light_reaches_reads_no_normals_and_gets_the_same_colours(tmp_path):
    """Only a DomeLight (ambient): the colours are emission + ambient, whatever the normals; the
    mesh's normals are not read (normals source "unused"), and the colours equal GL's ambient term."""
    stage = Usd.Stage.CreateInMemory()
    mesh = UsdGeom.Mesh.Define(stage, "/Quad")
    mesh.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
    mesh.GetFaceVertexCountsAttr().Set([4])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3])
    UsdLux.DomeLight.Define(stage, "/Dome").CreateIntensityAttr(0.5)
    (result,) = wl.shade_stage(stage, warn=lambda message: None)
    assert result.normals_source == "unused"
    # GL with no light: emission (0) + scene ambient x the default material's ambient (0.2)
    from warp_light.usd.lights import read_scene_ambient

    scene_ambient = np.array(read_scene_ambient(stage, Usd.TimeCode.Default(), warn=lambda message: None)[:3])
    assert scene_ambient.max() > 0.0
    np.testing.assert_allclose(result.colors, np.tile(0.2 * scene_ambient, (4, 1)), rtol=0, atol=1e-6)
