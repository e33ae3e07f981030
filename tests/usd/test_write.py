"""usd/write.py: overs in a new layer that sublayers the input, time samples, atomic save."""

from __future__ import annotations

import os

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom

from warp_light.usd import write
from warp_light.usd.write import MeshColors, opacity_primvar_name, sublayer_path, write_output


def make_input(path):
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.SetTimeCodesPerSecond(30)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    mesh = UsdGeom.Mesh.Define(stage, "/World/Mesh")
    mesh.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    mesh.GetFaceVertexCountsAttr().Set([3])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2])
    stage.GetRootLayer().Save()
    return stage


def colors(value, count=3):
    return (np.full((count, 3), value, dtype=np.float32), np.full(count, 0.5, dtype=np.float32))


def test_new_layer_sublayers_the_input_relatively_holds_only_overs_and_copies_stage_metadata(tmp_path):
    stage = make_input(tmp_path / "in.usda")
    before = (tmp_path / "in.usda").read_bytes()
    (tmp_path / "out").mkdir()
    output = tmp_path / "out" / "lit.usda"
    write_output(stage, [MeshColors("/World/Mesh", "vertex", {None: colors(0.25)})], str(output))
    assert (tmp_path / "in.usda").read_bytes() == before
    layer = Sdf.Layer.FindOrOpen(str(output))
    assert list(layer.subLayerPaths) == ["../in.usda"]
    assert layer.defaultPrim == "World" and layer.pseudoRoot.GetInfo("upAxis") == "Z"
    assert layer.pseudoRoot.GetInfo("metersPerUnit") == 0.01 and layer.timeCodesPerSecond == 30
    specs = []
    layer.Traverse(layer.pseudoRoot.path, lambda path: specs.append(path) if path.IsPrimPath() else None)
    assert specs and all(layer.GetPrimAtPath(path).specifier == Sdf.SpecifierOver for path in specs)
    color = layer.GetAttributeAtPath("/World/Mesh.primvars:displayColor")
    assert color.typeName == Sdf.ValueTypeNames.Color3fArray and color.GetInfo("interpolation") == "vertex"
    assert color.GetInfo("colorSpace") == "lin_rec709_scene" and "lin_rec709_scene" in layer.documentation
    composed = Usd.Stage.Open(str(output))
    gprim = UsdGeom.Gprim(composed.GetPrimAtPath("/World/Mesh"))
    np.testing.assert_array_equal(np.array(gprim.GetDisplayColorPrimvar().Get()), np.full((3, 3), 0.25))
    np.testing.assert_array_equal(np.array(gprim.GetDisplayOpacityPrimvar().Get()), np.full(3, 0.5))
    assert composed.GetPrimAtPath("/World/Mesh").GetAttribute("primvars:displayColor").GetColorSpace() == "lin_rec709_scene"


def test_sublayer_path_is_relative_and_explicitly_anchored():
    assert sublayer_path("/a/b/in.usda", "/a/b/out.usda") == "./in.usda"
    assert sublayer_path("/a/in.usda", "/a/b/out.usda") == "../in.usda"


def test_values_that_vary_are_time_samples_constant_ones_a_default_value(tmp_path):
    stage = make_input(tmp_path / "in.usda")
    moving = MeshColors("/World/Mesh", "vertex", {1.0: colors(0.1), 2.0: colors(0.2)})
    UsdGeom.Mesh.Define(stage, "/World/Still").GetPointsAttr().Set([(0, 0, 0)] * 3)
    still = MeshColors("/World/Still", "faceVarying", {1.0: colors(0.3), 2.0: colors(0.3)})
    output = tmp_path / "out.usda"
    write_output(stage, [moving, still], str(output), frames=(1.0, 2.0))
    layer = Sdf.Layer.FindOrOpen(str(output))
    moving_path = Sdf.Path("/World/Mesh.primvars:displayColor")
    still_path = Sdf.Path("/World/Still.primvars:displayColor")
    assert sorted(layer.ListTimeSamplesForPath(moving_path)) == [1.0, 2.0]
    assert layer.GetAttributeAtPath(moving_path).default is None
    assert layer.GetNumTimeSamplesForPath(still_path) == 0
    np.testing.assert_allclose(np.array(layer.GetAttributeAtPath(still_path).default), np.full((3, 3), 0.3), rtol=1e-7)
    np.testing.assert_allclose(np.array(layer.QueryTimeSample(moving_path, 2.0)), np.full((3, 3), 0.2), rtol=1e-7)
    assert layer.startTimeCode == 1.0 and layer.endTimeCode == 2.0
    # the moving mesh's opacity does not change: one default value for it
    opacity_path = Sdf.Path("/World/Mesh.primvars:displayOpacity")
    assert layer.GetNumTimeSamplesForPath(opacity_path) == 0
    np.testing.assert_array_equal(np.array(layer.GetAttributeAtPath(opacity_path).default), np.full(3, 0.5))


def test_custom_primvar_name_and_its_opacity(tmp_path):
    assert opacity_primvar_name("displayColor") == "displayOpacity"
    assert opacity_primvar_name("litColor") == "litOpacity"
    assert opacity_primvar_name("gl") == "glOpacity"
    stage = make_input(tmp_path / "in.usda")
    output = tmp_path / "out.usda"
    write_output(stage, [MeshColors("/World/Mesh", "vertex", {None: colors(0.5)})], str(output), primvar="litColor")
    layer = Sdf.Layer.FindOrOpen(str(output))
    assert layer.GetAttributeAtPath("/World/Mesh.primvars:litColor") and layer.GetAttributeAtPath("/World/Mesh.primvars:litOpacity")
    assert not layer.GetAttributeAtPath("/World/Mesh.primvars:displayColor")
    with pytest.raises(ValueError, match="not a valid USD attribute name"):
        write_output(stage, [], str(tmp_path / "x.usda"), primvar="bad name")
    assert not (tmp_path / "x.usda").exists()


def test_meshes_under_an_instance_are_written_by_de_instancing_it(tmp_path):
    stage = make_input(tmp_path / "in.usda")
    for name in ("A", "B"):
        prim = stage.DefinePrim(f"/Instances/{name}")
        prim.GetReferences().AddInternalReference("/World")
        prim.SetInstanceable(True)
    stage.GetRootLayer().Save()
    output = tmp_path / "out.usda"
    meshes = [MeshColors(f"/Instances/{n}/Mesh", "vertex", {None: colors(v)}) for n, v in (("A", 0.25), ("B", 0.75))]
    write_output(stage, meshes, str(output))
    composed = Usd.Stage.Open(str(output))
    for name, value in (("A", 0.25), ("B", 0.75)):
        assert not composed.GetPrimAtPath(f"/Instances/{name}").IsInstance()
        got = composed.GetPrimAtPath(f"/Instances/{name}/Mesh").GetAttribute("primvars:displayColor").Get()
        np.testing.assert_array_equal(np.array(got), np.full((3, 3), value))


def test_flatten_writes_a_self_contained_stage(tmp_path):
    stage = make_input(tmp_path / "in.usda")
    output = tmp_path / "flat.usda"
    write_output(stage, [MeshColors("/World/Mesh", "vertex", {None: colors(0.5)})], str(output), flatten=True)
    layer = Sdf.Layer.FindOrOpen(str(output))
    assert not layer.subLayerPaths
    mesh = layer.GetPrimAtPath("/World/Mesh")
    assert mesh.specifier == Sdf.SpecifierDef and "points" in mesh.attributes and "primvars:displayColor" in mesh.attributes


def test_failed_save_leaves_nothing_behind(tmp_path, monkeypatch):
    stage = make_input(tmp_path / "in.usda")
    output = tmp_path / "out.usda"

    def failing_replace(source, target):
        raise OSError("disk full")

    monkeypatch.setattr(write.os, "replace", failing_replace)
    with pytest.raises(OSError, match="disk full"):
        write_output(stage, [MeshColors("/World/Mesh", "vertex", {None: colors(0.5)})], str(output))
    assert sorted(os.listdir(tmp_path)) == ["in.usda"]


def test_refuses_to_overwrite_the_input_and_unwritable_extensions(tmp_path):
    stage = make_input(tmp_path / "in.usda")
    before = (tmp_path / "in.usda").read_bytes()
    with pytest.raises(ValueError, match="is the input file"):
        write_output(stage, [], str(tmp_path / "in.usda"))
    with pytest.raises(ValueError, match="extension must be one of"):
        write_output(stage, [], str(tmp_path / "out.usdz"))
    with pytest.raises(ValueError, match="does not exist"):
        write_output(stage, [], str(tmp_path / "missing" / "out.usda"))
    assert (tmp_path / "in.usda").read_bytes() == before and sorted(os.listdir(tmp_path)) == ["in.usda"]


def test_binary_output_by_extension(tmp_path):
    stage = make_input(tmp_path / "in.usda")
    output = tmp_path / "out.usdc"
    write_output(stage, [MeshColors("/World/Mesh", "vertex", {None: colors(0.5)})], str(output))
    assert output.read_bytes().startswith(b"PXR-USDC")
    lit = Usd.Stage.Open(str(output))
    assert lit.GetPrimAtPath("/World/Mesh").GetAttribute("primvars:displayColor").HasValue()


# --------------------------------------------------------------------------------------
# Issue 13's write items: stale primvar indices (1), opaque meshes (11), provenance (12);
# the default output format.


def test_the_inputs_primvar_indices_are_blocked_under_the_written_values(tmp_path):
    """An indexed displayColor/displayOpacity in the input: its :indices would index our values
    (every vertex showing the first lit colour); the output blocks them."""
    stage = make_input(tmp_path / "in.usda")
    gprim = UsdGeom.Gprim(stage.GetPrimAtPath("/World/Mesh"))
    color = gprim.CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex)
    color.Set([(1, 0, 0), (0, 1, 0)])
    color.SetIndices([0, 0, 0])
    opacity = gprim.CreateDisplayOpacityPrimvar(UsdGeom.Tokens.vertex)
    opacity.Set([0.25])
    opacity.SetIndices([0, 0, 0])
    stage.GetRootLayer().Save()
    lit = (np.array([(0.1, 0.2, 0.3), (0.4, 0.5, 0.6), (0.7, 0.8, 0.9)], dtype=np.float32), np.array([0.5, 0.6, 0.7], dtype=np.float32))
    write_output(stage, [MeshColors("/World/Mesh", "vertex", {None: lit})], str(tmp_path / "out.usda"))
    output = Usd.Stage.Open(str(tmp_path / "out.usda"))  # kept: a prim does not keep its stage alive
    composed = UsdGeom.Gprim(output.GetPrimAtPath("/World/Mesh"))
    for primvar, expected in ((composed.GetDisplayColorPrimvar(), lit[0]), (composed.GetDisplayOpacityPrimvar(), lit[1])):
        assert not primvar.IsIndexed()
        np.testing.assert_array_equal(np.array(primvar.ComputeFlattened()), expected)


def test_an_opaque_mesh_gets_no_opacity_or_one_constant_over_an_authored_one(tmp_path):
    stage = make_input(tmp_path / "in.usda")
    UsdGeom.Mesh.Define(stage, "/World/Painted").GetPointsAttr().Set([(0, 0, 0)] * 3)
    painted = UsdGeom.Gprim(stage.GetPrimAtPath("/World/Painted"))
    painted.CreateDisplayOpacityPrimvar(UsdGeom.Tokens.vertex).Set([0.5, 0.5, 0.5])
    stage.GetRootLayer().Save()
    opaque = (np.full((3, 3), 0.5, dtype=np.float32), np.ones(3, dtype=np.float32))
    meshes = [MeshColors("/World/Mesh", "vertex", {0.0: opaque, 1.0: opaque}), MeshColors("/World/Painted", "vertex", {None: opaque})]
    write_output(stage, meshes, str(tmp_path / "out.usda"))
    layer = Sdf.Layer.FindOrOpen(str(tmp_path / "out.usda"))
    assert layer.GetAttributeAtPath("/World/Mesh.primvars:displayOpacity") is None
    constant = layer.GetAttributeAtPath("/World/Painted.primvars:displayOpacity")
    assert constant.GetInfo("interpolation") == "constant" and list(constant.default) == [1.0]
    output = Usd.Stage.Open(str(tmp_path / "out.usda"))
    composed = UsdGeom.Gprim(output.GetPrimAtPath("/World/Painted"))
    assert list(composed.GetDisplayOpacityPrimvar().ComputeFlattened()) == [1.0]


def test_provenance_and_the_inputs_settings_in_custom_layer_data(tmp_path):
    stage = make_input(tmp_path / "in.usda")
    stage.GetRootLayer().customLayerData = {"warpLight": {"localViewer": True, "falloff": "physical"}}
    stage.GetRootLayer().Save()
    provenance = {"tool": "warp-light", "version": "0.1.0", "input": "in.usda",
                  "settings": {"camera": None, "precision": "fp32", "time": 2.0, "viewer": "GL's default eye"}}
    write_output(stage, [MeshColors("/World/Mesh", "vertex", {None: colors(0.25)})], str(tmp_path / "out.usdc"),
                 layer_settings={"separateSpecular": True, "falloff": None}, provenance=provenance)
    data = Sdf.Layer.FindOrOpen(str(tmp_path / "out.usdc")).customLayerData["warpLight"]
    assert data["localViewer"] is True and data["falloff"] == "physical" and data["separateSpecular"] is True
    assert data["provenance"] == {"tool": "warp-light", "version": "0.1.0", "input": "in.usda",
                                  "settings": {"precision": "fp32", "time": 2.0, "viewer": "GL's default eye"}}


@pytest.mark.parametrize("name, content, expected", [
    ("small.usda", "#usda 1.0\n", ".usda"),
    ("large.usda", "#usda 1.0\n" + "#" * write.TEXT_OUTPUT_LIMIT, ".usdc"),
    ("text.usd", "#usda 1.0\n", ".usda"),
    ("crate.usd", None, ".usdc"),
    ("crate.usdc", None, ".usdc"),
    ("package.usdz", None, ".usdc"),
])
def test_default_output_format_text_only_for_small_text_inputs(tmp_path, name, content, expected):
    path = tmp_path / name
    if content is not None:
        path.write_text(content)
    elif name.endswith(".usdz"):
        path.write_bytes(b"PK\x03\x04")
    else:
        Sdf.Layer.CreateNew(str(path), args={"format": "usdc"} if name.endswith(".usd") else {}).Save()
    assert write.default_output_extension(str(path)) == expected
