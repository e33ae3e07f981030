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
    mesh.GetSubdivisionSchemeAttr().Set("none")  # authored normals are read only then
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
        (lambda m: (m.GetSubdivisionSchemeAttr().Set("none"), m.GetNormalsAttr().Set([(0, 0, float("inf"))] * 3)),
         r"/T\.normals: element 0 is not finite"),
        (lambda m: (m.GetSubdivisionSchemeAttr().Set("none"), m.GetNormalsAttr().Set([(0, 0, 1)] * 2)),
         r"/T\.normals: 2 normals for interpolation 'vertex', which needs 3"),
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


# --------------------------------------------------------------------------------------
# Subdivision schemes and holes (issue 13, item 4 and holeIndices), as usdview draws them:
# usdImaging/meshAdapter.cpp reads authored normals only for subdivisionScheme "none";
# hdSt/mesh.cpp's _UseSmoothNormals is false for "none" and "bilinear" (flat normals), and
# the other schemes get Hd_SmoothNormals of the cage: per point, the sum over its corners of
# (next - p) x (prev - p).

# Two triangles folded along the x axis: A in z = 0 (area 1, normal +Z), B in y = 0 (area 0.5,
# normal +Y). Storm's corner crosses are twice each triangle's area vector: (0, 0, 2) at A's
# corners and (0, 1, 0) at B's; points 0 and 1 are on both: (0, 1, 2) / sqrt(5).
FOLD_POINTS = [(0, 0, 0), (2, 0, 0), (0, 1, 0), (0, 0, 0.5)]
FOLD_INDICES = [0, 1, 2, 0, 3, 1]
FOLD_SMOOTH = np.array([(0, 1, 2), (0, 1, 2), (0, 0, 1), (0, 1, 0)]) / np.array([[np.sqrt(5)], [np.sqrt(5)], [1], [1]])
FOLD_FACETED = np.array([(0, 0, 1)] * 3 + [(0, 1, 0)] * 3, dtype=float)


def fold(stage, path, scheme=None, holes=None, normals=None):
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.GetPointsAttr().Set(FOLD_POINTS)
    mesh.GetFaceVertexCountsAttr().Set([3, 3])
    mesh.GetFaceVertexIndicesAttr().Set(FOLD_INDICES)
    if scheme is not None:
        mesh.GetSubdivisionSchemeAttr().Set(scheme)
    if holes is not None:
        mesh.GetHoleIndicesAttr().Set(holes)
    if normals is not None:
        mesh.GetNormalsAttr().Set(normals)
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex if len(normals) == 4 else UsdGeom.Tokens.faceVarying)
    return mesh


WRONG_NORMALS = [(1, 0, 0)] * 4  # authored, pointing sideways: used only for "none"


@pytest.mark.parametrize("scheme, source, interpolation, expected", [
    ("none", "normals", "vertex", np.tile([1.0, 0.0, 0.0], (4, 1))),
    (None, "smooth", "vertex", FOLD_SMOOTH),  # unauthored: the schema's fallback catmullClark
    ("catmullClark", "smooth", "vertex", FOLD_SMOOTH),
    ("loop", "smooth", "vertex", FOLD_SMOOTH),
    ("bilinear", "faceted", "faceVarying", FOLD_FACETED),
])
def test_authored_normals_are_used_only_without_subdivision(scheme, source, interpolation, expected):
    stage = Usd.Stage.CreateInMemory()
    fold(stage, "/M", scheme, normals=WRONG_NORMALS)
    geometry = read(stage, "/M")
    assert (geometry.normals_source, geometry.normals_interpolation) == (source, interpolation)
    np.testing.assert_allclose(geometry.normals, expected, rtol=0, atol=1e-7)


def test_smooth_normals_are_storms_corner_crosses_not_face_areas():
    """A trapezoid (0,0) (3,0) (2,1) (1,1) in z = 0 and a triangle folded down from its long
    edge: Storm weighs each face at a point by that corner's cross product, not by the face's
    area. At point 0 the trapezoid's corner cross is (3,0,0) x (1,1,0) = (0,0,3) (its area is 2)
    and the triangle (0,0,0) (0,0,-1) (3,0,0)'s is (0,0,-1) x (3,0,0) = (0,-3,0): (0,-3,3)."""
    stage = Usd.Stage.CreateInMemory()
    mesh = UsdGeom.Mesh.Define(stage, "/M")
    mesh.GetPointsAttr().Set([(0, 0, 0), (3, 0, 0), (2, 1, 0), (1, 1, 0), (0, 0, -1)])
    mesh.GetFaceVertexCountsAttr().Set([4, 3])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3, 0, 4, 1])
    geometry = read(stage, "/M")
    np.testing.assert_allclose(geometry.normals[0], np.array([0, -3, 3]) / np.sqrt(18), atol=1e-7)
    # point 1: trapezoid (2,1,0)-(3,0,0) x (0,0,0)-(3,0,0) = (-1,1,0) x (-3,0,0) = (0,0,3);
    # triangle: (0,0,0)-(3,0,0) x (0,0,-1)-(3,0,0) = (-3,0,0) x (-3,0,-1) = (0,-3,0)
    np.testing.assert_allclose(geometry.normals[1], np.array([0, -3, 3]) / np.sqrt(18), atol=1e-7)
    np.testing.assert_allclose(geometry.normals[4], [0, -1, 0], atol=1e-7)


def test_hole_faces_count_in_no_smooth_normal():
    stage = Usd.Stage.CreateInMemory()
    fold(stage, "/M", holes=[1])
    geometry = read(stage, "/M")
    np.testing.assert_allclose(geometry.normals, [(0, 0, 1), (0, 0, 1), (0, 0, 1), (0, 0, 0)], atol=1e-7)
    np.testing.assert_array_equal(geometry.hole_faces, [False, True])


@pytest.mark.parametrize("normals", [None, [(0, 0.6, 0.8)] * 6])
def test_hole_faces_corners_get_zero_faceted_or_face_varying_normals(normals):
    stage = Usd.Stage.CreateInMemory()
    fold(stage, "/M", "none", holes=[0], normals=normals)
    geometry = read(stage, "/M")
    assert geometry.normals_interpolation == "faceVarying"
    kept = FOLD_FACETED[3:] if normals is None else np.array(normals[3:], dtype=float)
    np.testing.assert_allclose(geometry.normals, np.vstack([np.zeros((3, 3)), kept]), atol=1e-7)


def test_a_hole_index_out_of_range_names_the_attribute():
    stage = Usd.Stage.CreateInMemory("holes.usda")
    fold(stage, "/M", holes=[0, 2])
    with pytest.raises(UsdInputError, match=r"holes\.usda: /M\.holeIndices: entry 1 is 2, out of range \[0, 2\) of faces"):
        read(stage, "/M")


def test_face_normals_only_where_needed_and_normals_not_read_when_no_light_reaches():
    stage = Usd.Stage.CreateInMemory()
    fold(stage, "/Single", "none", normals=WRONG_NORMALS)
    fold(stage, "/Double", "none", normals=WRONG_NORMALS).GetDoubleSidedAttr().Set(True)
    assert read(stage, "/Single").face_normals is None
    np.testing.assert_allclose(read(stage, "/Double").face_normals, [(0, 0, 1), (0, 1, 0)], atol=1e-7)
    prim = stage.GetPrimAtPath("/Double")
    unlit = read_mesh(stage, prim, DEFAULT, UsdGeom.XformCache(DEFAULT), warn=print, normals=False)
    assert (unlit.normals_source, unlit.normals_interpolation) == ("unused", "vertex")
    np.testing.assert_array_equal(unlit.normals, np.zeros((4, 3)))
    np.testing.assert_array_equal(unlit.face_normals, np.zeros((2, 3)))
    np.testing.assert_allclose(unlit.points, FOLD_POINTS)


# --------------------------------------------------------------------------------------
# Reading again at another time: only what varies


def _animated(stage, path="/M", topology_varies=False, normals_vary=False):
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.GetSubdivisionSchemeAttr().Set("none")
    for time, z in ((1.0, 0.0), (2.0, 5.0)):
        mesh.GetPointsAttr().Set([(0, 0, z), (1, 0, z), (1, 1, z), (0, 1, z)], time)
    counts, indices = mesh.GetFaceVertexCountsAttr(), mesh.GetFaceVertexIndicesAttr()
    if topology_varies:
        counts.Set([4], 1.0), counts.Set([3, 3], 2.0)
        indices.Set([0, 1, 2, 3], 1.0), indices.Set([0, 1, 2, 0, 2, 3], 2.0)
    else:
        counts.Set([4]), indices.Set([0, 1, 2, 3])
    if normals_vary:
        mesh.GetNormalsAttr().Set([(0, 0, 1)] * 4, 1.0), mesh.GetNormalsAttr().Set([(0, 1, 0)] * 4, 2.0)
    else:
        mesh.GetNormalsAttr().Set([(0, 0.6, 0.8)] * 4)
    return mesh


def _at(stage, path, time, previous=None):
    code = Usd.TimeCode(time)
    return read_mesh(stage, stage.GetPrimAtPath(path), code, UsdGeom.XformCache(code), warn=print, previous=previous)


@pytest.mark.parametrize("topology_varies, normals_vary", [(False, False), (True, False), (False, True)])
def test_a_read_at_another_time_equals_a_fresh_read(topology_varies, normals_vary):
    stage = Usd.Stage.CreateInMemory()
    _animated(stage, topology_varies=topology_varies, normals_vary=normals_vary)
    first = _at(stage, "/M", 1.0)
    again, fresh = _at(stage, "/M", 2.0, previous=first), _at(stage, "/M", 2.0)
    np.testing.assert_array_equal(again.points[:, 2], [5.0] * 4)
    for name in ("points", "face_vertex_counts", "face_vertex_indices", "normals"):
        np.testing.assert_array_equal(getattr(again, name), getattr(fresh, name))
    # the topology is taken (not read again) whenever it cannot vary, also when the normals are read again
    assert (again.face_vertex_indices is first.face_vertex_indices) == (not topology_varies)
    assert (again.normals is first.normals) == (not (topology_varies or normals_vary))


@pytest.mark.parametrize("scheme", ["catmullClark", "bilinear"])
def test_computed_normals_of_animated_points_are_those_of_a_fresh_read_on_the_kept_topology(scheme):
    stage = Usd.Stage.CreateInMemory()
    mesh = UsdGeom.Mesh.Define(stage, "/M")
    mesh.GetSubdivisionSchemeAttr().Set(scheme)
    mesh.GetDoubleSidedAttr().Set(True)
    mesh.GetFaceVertexCountsAttr().Set([3, 3]), mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 0, 2, 3])
    mesh.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], 1.0)
    mesh.GetPointsAttr().Set([(0, 0, 0), (1, 0, 1), (1, 1, 0), (0, 1, -1)], 2.0)  # folded: new normals
    first = _at(stage, "/M", 1.0)
    again, fresh = _at(stage, "/M", 2.0, previous=first), _at(stage, "/M", 2.0)
    assert again.face_vertex_indices is first.face_vertex_indices  # not read again
    for name in ("points", "normals", "face_normals"):
        np.testing.assert_array_equal(getattr(again, name), getattr(fresh, name))
    assert not np.array_equal(again.normals, first.normals)


def test_a_moved_transform_carries_reused_normals_again():
    stage = Usd.Stage.CreateInMemory()
    parent = UsdGeom.Xform.Define(stage, "/P")
    rotate = parent.AddRotateXOp()
    rotate.Set(0.0, 1.0), rotate.Set(90.0, 2.0)
    _animated(stage, "/P/M")
    first = _at(stage, "/P/M", 1.0)
    again = _at(stage, "/P/M", 2.0, previous=first)
    np.testing.assert_allclose(again.normals, np.tile([0.0, -0.8, 0.6], (4, 1)), atol=1e-7)  # (0, .6, .8) about X by 90
