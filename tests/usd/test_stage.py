"""usd/stage.py: meshes in world space, normals, the viewer, and bad input, against hand-derived numbers."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom

from warp_light.usd.stage import (
    UsdInputError,
    find_viewer,
    iter_mesh_prims,
    normal_matrix,
    open_stage,
    read_mesh,
)

DEFAULT = Usd.TimeCode.Default()


def read(stage, path, warn=None):
    log = [] if warn is None else warn
    return read_mesh(stage, stage.GetPrimAtPath(path), DEFAULT, UsdGeom.XformCache(DEFAULT), warn=log.append)


def triangle(stage, path="/T", points=((0, 0, 0), (1, 0, 0), (0, 1, 0))):
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.GetPointsAttr().Set(list(points))
    mesh.GetFaceVertexCountsAttr().Set([3])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2])
    return mesh


def test_points_go_to_world_space_in_float64_far_from_the_origin():
    stage = Usd.Stage.CreateInMemory()
    parent = UsdGeom.Xform.Define(stage, "/Far")
    parent.AddTranslateOp().Set(Gf.Vec3d(1e7, 0, 0))
    triangle(stage, "/Far/T", points=((0.125, 0, 0), (1, 0, 0), (0, 1, 0)))
    geometry = read(stage, "/Far/T")
    assert geometry.points.dtype == np.float64
    np.testing.assert_array_equal(geometry.points[0], (1e7 + 0.125, 0, 0))  # exact in float64, not in float32


def test_normal_matrix_is_the_inverse_transpose_up_to_a_positive_factor():
    rng = np.random.default_rng(3)
    for _ in range(20):
        matrix = np.eye(4)
        matrix[:3, :3] = rng.normal(size=(3, 3))
        expected = np.linalg.inv(matrix[:3, :3]).T
        got = normal_matrix(matrix)
        ratio = got / expected
        assert np.allclose(ratio, ratio[0, 0]) and ratio[0, 0] > 0


def test_normals_survive_any_scale_the_transform_range_accepts():
    """The normal transform is scaled by a power of two first: a mesh scaled by 1e-30 or 1e90
    keeps its unit normals (unscaled cofactors, 1e-60 and 1e180, made the first zero and would
    overflow the products of the second)."""
    stage = Usd.Stage.CreateInMemory()
    for name, scale in (("Tiny", 1e-30), ("Huge", 1e90)):
        mesh = triangle(stage, f"/{name}")
        mesh.GetSubdivisionSchemeAttr().Set("none")
        mesh.AddScaleOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(scale, scale, -scale))  # mirrors: -Z
        with np.errstate(all="raise"):
            geometry = read(stage, f"/{name}")
        np.testing.assert_allclose(geometry.normals, np.tile([0.0, 0.0, -1.0], (3, 1)), rtol=0, atol=1e-15)
        assert geometry.handedness_flipped


def test_a_transform_beyond_the_range_names_the_op_that_sets_it():
    stage = Usd.Stage.CreateInMemory()
    parent = UsdGeom.Xform.Define(stage, "/Big")
    parent.AddScaleOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(1e200, 1e200, 1e200))  # det 1e600
    triangle(stage, "/Big/T")
    with np.errstate(all="raise"), pytest.raises(UsdInputError, match=r"/Big\.xformOp:scale: the world transform overflows .* an ancestor of /Big/T"):
        read(stage, "/Big/T")


def test_singular_transform_gives_the_limit_normal_or_zero_never_nan():
    stage = Usd.Stage.CreateInMemory()
    flattened = triangle(stage, "/Flat")
    flattened.AddScaleOp().Set(Gf.Vec3f(1, 1, 0))  # squashes z: the triangle in z = 0 keeps its +Z normal
    collapsed = triangle(stage, "/Line")
    collapsed.AddScaleOp().Set(Gf.Vec3f(1, 0, 1))  # squashes y: the triangle becomes a segment, no normal
    for mesh in (flattened, collapsed):
        mesh.GetSubdivisionSchemeAttr().Set("none")
    np.testing.assert_array_equal(read(stage, "/Flat").normals, np.tile([0.0, 0.0, 1.0], (3, 1)))
    np.testing.assert_array_equal(read(stage, "/Line").normals, np.zeros((3, 3)))


def test_indexed_normals_with_an_index_out_of_range_name_the_indices_attribute():
    stage = Usd.Stage.CreateInMemory()
    mesh = triangle(stage)
    primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray, UsdGeom.Tokens.vertex)
    primvar.Set([(0, 0, 1)])
    primvar.SetIndices([0, 0, 3])
    with pytest.raises(UsdInputError, match=r"/T\.primvars:normals:indices: index 3 out of range"):
        read(stage, "/T")


@pytest.mark.parametrize(
    "edit, pattern",
    [
        (lambda m: m.GetFaceVertexCountsAttr().Set([4]), r"/T\.faceVertexCounts: the counts add up to 4 but faceVertexIndices has 3"),
        (lambda m: m.GetFaceVertexIndicesAttr().Set([0, 1, 7]), r"/T\.faceVertexIndices: entry 2 is 7, out of range \[0, 3\)"),
        (lambda m: m.GetFaceVertexIndicesAttr().Set([0, -1, 2]), r"/T\.faceVertexIndices: entry 1 is -1"),
        (lambda m: m.GetPointsAttr().Set([(0, 0, 0), (float("nan"), 0, 0), (0, 1, 0)]), r"/T\.points: element 1 is not finite"),
        (lambda m: m.GetNormalsAttr().Set([(0, 0, float("inf"))] * 3), r"/T\.normals: element 0 is not finite"),
        (lambda m: m.GetNormalsAttr().Set([(0, 0, 1)] * 2), r"/T\.normals: 2 normals for interpolation 'vertex', which needs 3"),
    ],
)
def test_bad_topology_and_values_name_file_prim_and_attribute(edit, pattern):
    stage = Usd.Stage.CreateInMemory("bad.usda")
    edit(triangle(stage))
    with pytest.raises(UsdInputError, match=pattern) as raised:
        read(stage, "/T")
    assert "bad.usda" in str(raised.value) and "\n" not in str(raised.value)


def test_mesh_without_points_or_faces_is_skipped_with_a_warning():
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.Mesh.Define(stage, "/NoPoints")
    no_faces = UsdGeom.Mesh.Define(stage, "/NoFaces")
    no_faces.GetPointsAttr().Set([(0, 0, 0)])
    warnings = []
    assert read(stage, "/NoPoints", warnings) is None and read(stage, "/NoFaces", warnings) is None
    assert "no points" in warnings[0] and "no faces" in warnings[1]


def test_traversal_includes_instances_references_payloads_and_variants_skips_inactive_and_invisible(tmp_path):
    asset = Usd.Stage.CreateNew(str(tmp_path / "asset.usda"))
    triangle(asset, "/Asset/T")
    asset.SetDefaultPrim(asset.GetPrimAtPath("/Asset"))
    asset.GetRootLayer().Save()
    stage = Usd.Stage.CreateInMemory()
    for name in ("A", "B"):
        prim = stage.DefinePrim(f"/World/{name}")
        prim.GetReferences().AddReference(str(tmp_path / "asset.usda"))
        prim.SetInstanceable(True)
    parent = UsdGeom.Xform.Define(stage, "/World/Hidden")
    parent.MakeInvisible()
    triangle(stage, "/World/Hidden/T")
    triangle(stage, "/World/Off").GetPrim().SetActive(False)
    triangle(stage, "/World/Plain")
    stage.DefinePrim("/World/Payload").GetPayloads().AddPayload(str(tmp_path / "asset.usda"))
    variants = stage.DefinePrim("/World/Variants").GetVariantSets().AddVariantSet("look")
    for name in ("empty", "mesh"):
        variants.AddVariant(name)
        variants.SetVariantSelection(name)
        if name == "mesh":
            with variants.GetVariantEditContext():
                triangle(stage, "/World/Variants/T")
    paths = [str(p.GetPath()) for p in iter_mesh_prims(stage, DEFAULT)]
    assert paths == ["/World/A/T", "/World/B/T", "/World/Plain", "/World/Payload/T", "/World/Variants/T"]
    variants.SetVariantSelection("empty")
    assert "/World/Variants/T" not in [str(p.GetPath()) for p in iter_mesh_prims(stage, DEFAULT)]
    assert stage.GetPrimAtPath("/World/A/T").IsInstanceProxy()


def test_viewer_camera_transform_position_and_plus_z_direction():
    stage = Usd.Stage.CreateInMemory()
    camera = UsdGeom.Camera.Define(stage, "/Rig/Cam")
    UsdGeom.Xform.Define(stage, "/Rig").AddTranslateOp().Set(Gf.Vec3d(0, 0, 10))
    camera.AddTranslateOp().Set(Gf.Vec3d(1, 2, 3))
    camera.AddRotateYOp().Set(90.0)  # +Z -> +X
    camera.AddScaleOp().Set(Gf.Vec3f(3, 3, 3))  # scale must not change the unit direction
    viewer = find_viewer(stage, DEFAULT, UsdGeom.XformCache(DEFAULT))
    assert viewer.camera == "/Rig/Cam" and viewer.projection == "perspective"
    np.testing.assert_allclose(viewer.position, (1, 2, 13), atol=1e-12)
    np.testing.assert_allclose(viewer.direction, (1, 0, 0), atol=1e-12)


def test_viewer_defaults_to_gl_eye_and_rejects_a_camera_path_that_is_not_a_camera():
    stage = Usd.Stage.CreateInMemory("views.usda")
    triangle(stage)
    viewer = find_viewer(stage, DEFAULT, UsdGeom.XformCache(DEFAULT))
    assert viewer.position == (0, 0, 0) and viewer.direction == (0, 0, 1) and viewer.camera is None
    with pytest.raises(UsdInputError, match=r"views\.usda: /T: no UsdGeom.Camera"):
        find_viewer(stage, DEFAULT, UsdGeom.XformCache(DEFAULT), "/T")


def test_open_stage_missing_file_and_not_usd(tmp_path):
    with pytest.raises(UsdInputError, match="missing.usda: no such file"):
        open_stage(tmp_path / "missing.usda")
    garbage = tmp_path / "garbage.usda"
    garbage.write_text("this is not USD\n")
    with pytest.raises(UsdInputError, match="garbage.usda: not a readable USD file"):
        open_stage(garbage)
    text = tmp_path / "notes.txt"
    text.write_text("#usda 1.0\n")
    with pytest.raises(UsdInputError, match="notes.txt: not a USD file"):
        open_stage(text)
