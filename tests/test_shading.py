"""shade_stage / shade_file: one test per clause of the Viewer / Meshes / Output mapping.

Every expected colour is the float64 reference (warp_light.reference.shade_reference) given
world-space positions, normals, lights and viewer derived by hand in the test, not by the
code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, UsdValidation

import warp_light as wl
from warp_light import Light, LightModel, Material
from warp_light.reference import shade_reference
from warp_light.usd.author import define_preview_material, set_gl_material
from warp_light.usd.stage import UsdInputError

TOLERANCE = 2e-6  # float32 results against the float64 reference


class WarningLog(list):
    def __call__(self, message: str) -> None:
        self.append(message)


def quad(stage, path, points, *, scheme="none", double_sided=False):
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.GetPointsAttr().Set(points)
    mesh.GetFaceVertexCountsAttr().Set([4])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3])
    mesh.GetSubdivisionSchemeAttr().Set(scheme)
    if double_sided:
        mesh.GetDoubleSidedAttr().Set(True)
    return mesh


UNIT_QUAD = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]  # counter-clockwise seen from +Z: normal +Z


def mark_gl_light(light):
    """A GL-authored light (any gl:* attribute, here GL's default black gl:ambient): its
    intensity is a GL colour (usd/lights.py light_falloff)."""
    light.GetPrim().CreateAttribute("gl:ambient", Sdf.ValueTypeNames.Color3f, custom=True).Set(Gf.Vec3f(0, 0, 0))
    return light


def distant_light(stage, path, rotate_xyz=(0, 0, 0), intensity=1.0, gl=True):
    light = UsdLux.DistantLight.Define(stage, path)
    light.GetIntensityAttr().Set(intensity)
    UsdGeom.Xformable(light).AddRotateXYZOp().Set(Gf.Vec3f(*rotate_xyz))
    return mark_gl_light(light) if gl else light


def sphere_light(stage, path, position, attenuation=None, gl=True):
    light = UsdLux.SphereLight.Define(stage, path)
    UsdGeom.Xformable(light).AddTranslateOp().Set(Gf.Vec3d(*position))
    if attenuation is not None:
        light.GetPrim().CreateAttribute("gl:attenuation", Sdf.ValueTypeNames.Float3, custom=True).Set(Gf.Vec3f(*attenuation))
    return mark_gl_light(light) if gl else light


def specular_material(stage, path, diffuse=(0.5, 0.25, 0.75), specular=(0.5, 0.5, 0.5), shininess=16.0):
    """A UsdPreviewSurface material with the GL values set exactly through gl:* overrides."""
    material = define_preview_material(stage, path, {"diffuseColor": diffuse})
    set_gl_material(material, specular=specular, shininess=shininess)
    return material


def bind(prim, material):
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)


def expected_material(diffuse=(0.5, 0.25, 0.75), specular=(0.5, 0.5, 0.5), shininess=16.0):
    # UsdPreviewSurface: ambient = diffuse = diffuseColor; gl:* overrides specular and shininess.
    return Material(ambient=diffuse, diffuse=diffuse, specular=specular, shininess=shininess)


def only(results):
    assert len(results) == 1
    return results[0]


def rgba(result):
    return np.concatenate([result.colors, result.opacity[:, None]], axis=1)


def gl_light_towards(direction, intensity=1.0):
    unit = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    c = (intensity,) * 3
    return Light(position=(*unit, 0.0), ambient=(0, 0, 0), diffuse=c, specular=c)


# ---------------------------------------------------------------------------------------------
# Viewer


def test_viewer_default_is_gl_eye_at_origin_looking_down_minus_z():
    stage = Usd.Stage.CreateInMemory()
    quad(stage, "/Q", UNIT_QUAD)
    distant_light(stage, "/L", rotate_xyz=(-45, 0, 0))  # +Z rotated about X by -45: towards (0, 0.7071, 0.7071)
    bind(stage.GetPrimAtPath("/Q"), specular_material(stage, "/M"))
    result = only(wl.shade_stage(stage))
    points = np.array(UNIT_QUAD, dtype=float)
    light = gl_light_towards((0, math.sqrt(0.5), math.sqrt(0.5)))
    expected = shade_reference(points[[0, 1, 2, 3]], np.tile([0, 0, 1.0], (4, 1)), [light], expected_material(), LightModel()).color
    np.testing.assert_allclose(rgba(result), expected, atol=TOLERANCE)


def test_viewer_is_the_first_camera_its_plus_z_axis_is_the_infinite_viewer():
    stage = Usd.Stage.CreateInMemory()
    quad(stage, "/Q", UNIT_QUAD)
    distant_light(stage, "/L")  # towards +Z
    bind(stage.GetPrimAtPath("/Q"), specular_material(stage, "/M"))
    camera = UsdGeom.Camera.Define(stage, "/Cam")
    camera.AddTranslateOp().Set(Gf.Vec3d(0, 0, 5))
    camera.AddRotateXOp().Set(60.0)  # camera +Z -> (0, -sin 60, cos 60)
    other = UsdGeom.Camera.Define(stage, "/Later")  # the first camera wins
    other.AddRotateXOp().Set(-30.0)
    result = only(wl.shade_stage(stage))
    view = (0.0, -math.sin(math.radians(60)), math.cos(math.radians(60)))
    points = np.array(UNIT_QUAD, dtype=float)
    expected = shade_reference(points, np.tile([0, 0, 1.0], (4, 1)), [gl_light_towards((0, 0, 1))], expected_material(),
                               LightModel(viewer_direction=view)).color
    np.testing.assert_allclose(rgba(result), expected, atol=TOLERANCE)
    # and it differs from GL's default viewer: the test can fail
    default = shade_reference(points, np.tile([0, 0, 1.0], (4, 1)), [gl_light_towards((0, 0, 1))], expected_material()).color
    assert np.abs(default - expected).max() > 0.05


def test_viewer_camera_option_and_local_viewer_sits_at_the_camera():
    stage = Usd.Stage.CreateInMemory()
    quad(stage, "/Q", UNIT_QUAD)
    distant_light(stage, "/L")
    bind(stage.GetPrimAtPath("/Q"), specular_material(stage, "/M"))
    UsdGeom.Camera.Define(stage, "/First").AddTranslateOp().Set(Gf.Vec3d(0, 0, 9))
    UsdGeom.Camera.Define(stage, "/Chosen").AddTranslateOp().Set(Gf.Vec3d(3, 1, 2))
    result = only(wl.shade_stage(stage, camera="/Chosen", local_viewer=True))
    points = np.array(UNIT_QUAD, dtype=float)
    expected = shade_reference(points, np.tile([0, 0, 1.0], (4, 1)), [gl_light_towards((0, 0, 1))], expected_material(),
                               LightModel(local_viewer=True, viewer_position=(3, 1, 2))).color
    np.testing.assert_allclose(rgba(result), expected, atol=TOLERANCE)


def test_light_model_settings_from_custom_layer_data_and_options_override():
    stage = Usd.Stage.CreateInMemory()
    stage.GetRootLayer().customLayerData = {"warpLight": {"ambient": Gf.Vec3f(0.5, 0.0, 0.25), "localViewer": True}}
    quad(stage, "/Q", UNIT_QUAD)
    distant_light(stage, "/L")
    bind(stage.GetPrimAtPath("/Q"), specular_material(stage, "/M"))
    UsdGeom.Camera.Define(stage, "/Cam").AddTranslateOp().Set(Gf.Vec3d(2, 2, 1))
    points = np.array(UNIT_QUAD, dtype=float)
    normals = np.tile([0, 0, 1.0], (4, 1))
    lights = [gl_light_towards((0, 0, 1))]
    from_file = LightModel(ambient=(0.5, 0.0, 0.25), local_viewer=True, viewer_position=(2, 2, 1))
    np.testing.assert_allclose(rgba(only(wl.shade_stage(stage))),
                               shade_reference(points, normals, lights, expected_material(), from_file).color, atol=TOLERANCE)
    overridden = from_file.replace(local_viewer=False)
    np.testing.assert_allclose(rgba(only(wl.shade_stage(stage, local_viewer=False))),
                               shade_reference(points, normals, lights, expected_material(), overridden).color, atol=TOLERANCE)


# ---------------------------------------------------------------------------------------------
# Meshes


def test_world_transform_and_inverse_transpose_normals():
    stage = Usd.Stage.CreateInMemory()
    parent = UsdGeom.Xform.Define(stage, "/P")
    parent.AddTranslateOp().Set(Gf.Vec3d(1, 2, -3))
    mesh = UsdGeom.Mesh.Define(stage, "/P/Tri")
    mesh.AddScaleOp().Set(Gf.Vec3f(2, 1, 1))
    mesh.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    mesh.GetFaceVertexCountsAttr().Set([3])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2])
    mesh.GetSubdivisionSchemeAttr().Set("none")  # authored normals are used only then (as usdview)
    mesh.GetNormalsAttr().Set([(1, 1, 1)] * 3)
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    sphere_light(stage, "/Light", (0, 0, 4))
    result = only(wl.shade_stage(stage))
    # world points: scale x by 2, then translate; normals: inverse transpose of diag(2,1,1) = diag(1/2, 1, 1)
    points = np.array([(1, 2, -3), (3, 2, -3), (1, 3, -3)], dtype=float)
    normals = np.tile([0.5, 1, 1], (3, 1))
    light = Light(position=(0, 0, 4, 1), ambient=(0, 0, 0))
    assert result.interpolation == "vertex"
    np.testing.assert_allclose(rgba(result), shade_reference(points, normals, [light]).color, atol=TOLERANCE)


def test_negative_determinant_and_left_handed_orientation_keep_the_front_face():
    # A faceted quad, counter-clockwise from +Z (front +Z). Mirrored in X, the winding seen
    # from +Z is clockwise, but the front is still the transformed +Z. leftHanded flips it.
    stage = Usd.Stage.CreateInMemory()
    mirrored = quad(stage, "/Mirrored", UNIT_QUAD)
    mirrored.AddScaleOp().Set(Gf.Vec3f(-1, 1, 1))
    left = quad(stage, "/Left", UNIT_QUAD)
    left.GetOrientationAttr().Set(UsdGeom.Tokens.leftHanded)
    both = quad(stage, "/Both", UNIT_QUAD)
    both.AddScaleOp().Set(Gf.Vec3f(-1, 1, 1))
    both.GetOrientationAttr().Set(UsdGeom.Tokens.leftHanded)
    distant_light(stage, "/L", rotate_xyz=(-45, 0, 0))  # towards (0, .707, .707)
    results = {r.path: r for r in wl.shade_stage(stage)}
    light = gl_light_towards((0, math.sqrt(0.5), math.sqrt(0.5)))
    points = np.array(UNIT_QUAD, dtype=float)
    for path, normal, point_sign in (("/Mirrored", (0, 0, 1), -1), ("/Left", (0, 0, -1), 1), ("/Both", (0, 0, -1), -1)):
        world = points * (point_sign, 1, 1)
        expected = shade_reference(world, np.tile(normal, (4, 1)), [light]).color
        assert results[path].interpolation == "faceVarying"
        np.testing.assert_allclose(rgba(results[path]), expected, atol=TOLERANCE, err_msg=path)
    assert results["/Mirrored"].colors[0, 0] > results["/Left"].colors[0, 0] + 0.1  # lit vs ambient only


def test_primvars_normals_win_over_normals_and_indexed_primvars_are_flattened():
    stage = Usd.Stage.CreateInMemory()
    mesh = quad(stage, "/Q", UNIT_QUAD, scheme="none")  # authored normals are used only for none (as usdview)
    mesh.GetNormalsAttr().Set([(0, 0, 1)] * 4)  # loses
    primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray, UsdGeom.Tokens.faceVarying)
    primvar.Set([(1, 0, 0), (0, 1, 0)])
    primvar.SetIndices([0, 1, 1, 0])
    distant_light(stage, "/L", rotate_xyz=(0, 90, 0))  # +Z rotated about Y by 90: towards +X
    result = only(wl.shade_stage(stage))
    assert result.interpolation == "faceVarying"
    normals = np.array([(1, 0, 0), (0, 1, 0), (0, 1, 0), (1, 0, 0)], dtype=float)
    expected = shade_reference(np.array(UNIT_QUAD, float), normals, [gl_light_towards((1, 0, 0))]).color
    np.testing.assert_allclose(rgba(result), expected, atol=TOLERANCE)
    assert result.colors[0, 0] > result.colors[1, 0] + 0.5


@pytest.mark.parametrize(
    "interpolation, values, corner_normals",
    [
        ("uniform", [(0, 0.6, 0.8), (1, 0, 0)], [(0, 0.6, 0.8)] * 3 + [(1, 0, 0)] * 3),
        ("constant", [(0, 0.6, 0.8)], [(0, 0.6, 0.8)] * 6),
        ("varying", [(0, 0, 1), (1, 0, 0), (0, 1, 0), (0, 0.6, 0.8)], None),
    ],
)
def test_normals_interpolations(interpolation, values, corner_normals):
    stage = Usd.Stage.CreateInMemory()
    mesh = UsdGeom.Mesh.Define(stage, "/M")
    points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    mesh.GetPointsAttr().Set(points)
    mesh.GetFaceVertexCountsAttr().Set([3, 3])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 0, 2, 3])
    mesh.GetSubdivisionSchemeAttr().Set("none")  # authored normals are used only then (as usdview)
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray, interpolation).Set(values)
    distant_light(stage, "/L", rotate_xyz=(-30, 0, 0))
    result = only(wl.shade_stage(stage))
    light = gl_light_towards((0, math.sin(math.radians(30)), math.cos(math.radians(30))))
    points = np.array(points, dtype=float)
    if corner_normals is None:  # per point: vertex output
        assert result.interpolation == "vertex"
        expected = shade_reference(points, np.array(values, float), [light]).color
    else:
        assert result.interpolation == ("faceVarying" if interpolation == "uniform" else "vertex")
        if result.interpolation == "vertex":
            expected = shade_reference(points, np.tile(values[0], (4, 1)), [light]).color
        else:
            expected = shade_reference(points[[0, 1, 2, 0, 2, 3]], np.array(corner_normals, float), [light]).color
    np.testing.assert_allclose(rgba(result), expected, atol=TOLERANCE)


def test_unauthored_normals_faceted_without_subdivision_and_smooth_area_weighted_with_it():
    # Two triangles folded along the x axis: one in the z=0 plane (area 1), one in the y=0 plane (area 0.5).
    points = [(0, 0, 0), (2, 0, 0), (0, 1, 0), (0, 0, 0.5)]
    stage = Usd.Stage.CreateInMemory()
    for path, scheme in (("/Faceted", "none"), ("/Smooth", "catmullClark")):
        mesh = UsdGeom.Mesh.Define(stage, path)
        mesh.GetPointsAttr().Set(points)
        mesh.GetFaceVertexCountsAttr().Set([3, 3])
        mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 0, 3, 1])  # normals +Z and +Y (right-handed winding)
        mesh.GetSubdivisionSchemeAttr().Set(scheme)
    distant_light(stage, "/L", rotate_xyz=(-20, 0, 0))
    results = {r.path: r for r in wl.shade_stage(stage)}
    light = gl_light_towards((0, math.sin(math.radians(20)), math.cos(math.radians(20))))
    p = np.array(points, dtype=float)
    faceted = shade_reference(p[[0, 1, 2, 0, 3, 1]], np.array([(0, 0, 1)] * 3 + [(0, 1, 0)] * 3, float), [light]).color
    assert results["/Faceted"].interpolation == "faceVarying"
    np.testing.assert_allclose(rgba(results["/Faceted"]), faceted, atol=TOLERANCE)
    # area weighted: points 0 and 1 touch both faces: 1 * (0,0,1) + 0.5 * (0,1,0)
    smooth_normals = np.array([(0, 0.5, 1), (0, 0.5, 1), (0, 0, 1), (0, 1, 0)], dtype=float)
    assert results["/Smooth"].interpolation == "vertex"
    np.testing.assert_allclose(rgba(results["/Smooth"]), shade_reference(p, smooth_normals, [light]).color, atol=TOLERANCE)


def test_zero_area_face_gives_emission_and_ambient_only_not_nan():
    stage = Usd.Stage.CreateInMemory()
    mesh = UsdGeom.Mesh.Define(stage, "/Degenerate")
    mesh.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (2, 0, 0)])  # collinear
    mesh.GetFaceVertexCountsAttr().Set([3])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2])
    mesh.GetSubdivisionSchemeAttr().Set("none")
    distant_light(stage, "/L")
    result = only(wl.shade_stage(stage))
    assert np.isfinite(result.colors).all()
    np.testing.assert_allclose(result.colors, np.full((3, 3), 0.2 * 0.2), atol=TOLERANCE)  # a_cm * a_cs


def test_inactive_and_invisible_meshes_are_skipped_instances_are_shaded_in_place():
    stage = Usd.Stage.CreateInMemory()
    quad(stage, "/Proto/Q", UNIT_QUAD)
    stage.GetPrimAtPath("/Proto").SetSpecifier(Sdf.SpecifierClass)
    for name, x in (("A", 0.0), ("B", 10.0)):
        instance = UsdGeom.Xform.Define(stage, f"/World/{name}")
        instance.AddTranslateOp().Set(Gf.Vec3d(x, 0, 0))
        instance.GetPrim().GetInherits().AddInherit("/Proto")
        instance.GetPrim().SetInstanceable(True)
    quad(stage, "/World/Hidden", UNIT_QUAD).MakeInvisible()
    quad(stage, "/World/Off", UNIT_QUAD).GetPrim().SetActive(False)
    sphere_light(stage, "/Light", (0.5, 0.5, 1.0), attenuation=(0, 0, 1))
    results = {r.path: r for r in wl.shade_stage(stage)}
    assert sorted(results) == ["/World/A/Q", "/World/B/Q"]
    light = Light(position=(0.5, 0.5, 1.0, 1.0), attenuation=(0, 0, 1))
    normals = np.tile([0, 0, 1.0], (4, 1))
    for path, x in (("/World/A/Q", 0.0), ("/World/B/Q", 10.0)):
        expected = shade_reference(np.array(UNIT_QUAD, float) + (x, 0, 0), normals, [light]).color
        np.testing.assert_allclose(rgba(results[path]), expected, atol=TOLERANCE, err_msg=path)


def test_double_sided_faces_take_front_or_back_colour_by_facing_the_perspective_camera():
    # Two faces of one mesh: face 0 faces +Z (towards the camera at z = 5), face 1 faces -Z.
    stage = Usd.Stage.CreateInMemory()
    mesh = UsdGeom.Mesh.Define(stage, "/Sheet")
    mesh.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0)])
    mesh.GetFaceVertexCountsAttr().Set([4, 4])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3, 1, 4, 5, 2][:4] + [1, 2, 5, 4])  # face 1 clockwise from +Z
    mesh.GetSubdivisionSchemeAttr().Set("none")
    mesh.GetDoubleSidedAttr().Set(True)
    bind(mesh.GetPrim(), specular_material(stage, "/M"))
    distant_light(stage, "/L", rotate_xyz=(-30, 0, 0))
    distant_light(stage, "/Under", rotate_xyz=(150, 0, 0))  # from below: lights -Z sides
    UsdGeom.Camera.Define(stage, "/Cam").AddTranslateOp().Set(Gf.Vec3d(1, 0.5, 5))
    result = only(wl.shade_stage(stage))
    assert result.interpolation == "faceVarying" and result.two_sided
    lights = [gl_light_towards((0, math.sin(math.radians(30)), math.cos(math.radians(30)))),
              gl_light_towards((0, math.sin(math.radians(30)), -math.cos(math.radians(30))))]
    p = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0)], dtype=float)
    corners = p[[0, 1, 2, 3, 1, 2, 5, 4]]
    normals = np.array([(0, 0, 1)] * 4 + [(0, 0, -1)] * 4, dtype=float)
    model = LightModel(two_side=True, viewer_direction=(0, 0, 1), viewer_position=(1, 0.5, 5))
    front = shade_reference(corners, normals, lights, expected_material(), model).color
    back = shade_reference(corners, normals, lights, expected_material(), model, back=True).color
    np.testing.assert_allclose(rgba(result)[:4], front[:4], atol=TOLERANCE)
    np.testing.assert_allclose(rgba(result)[4:], back[4:], atol=TOLERANCE)  # face 1 turns its back: -n
    assert np.abs(front[4:] - back[4:]).max() > 0.05


def test_double_sided_facing_follows_the_view_direction_without_a_perspective_camera():
    # No camera: GL's default eye is orthographic along -Z; a face whose normal is -Z is a back face.
    stage = Usd.Stage.CreateInMemory()
    quad(stage, "/Q", list(reversed(UNIT_QUAD)), double_sided=True)  # clockwise from +Z: normal -Z
    distant_light(stage, "/L", rotate_xyz=(-30, 0, 0))
    result = only(wl.shade_stage(stage))
    light = gl_light_towards((0, math.sin(math.radians(30)), math.cos(math.radians(30))))
    corners = np.array(list(reversed(UNIT_QUAD)), dtype=float)
    expected = shade_reference(corners, np.tile([0, 0, -1.0], (4, 1)), [light], back=True).color
    np.testing.assert_allclose(rgba(result), expected, atol=TOLERANCE)
    assert result.colors[0, 0] > 0.5  # the back side is lit (single-sided it would be 0.04)


def test_geom_subset_materials_give_per_corner_material_index():
    stage = Usd.Stage.CreateInMemory()
    mesh = UsdGeom.Mesh.Define(stage, "/M")
    mesh.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0)])
    mesh.GetFaceVertexCountsAttr().Set([4, 4])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3, 1, 4, 5, 2])
    red = specular_material(stage, "/Red", diffuse=(1, 0, 0), shininess=8)
    blue = specular_material(stage, "/Blue", diffuse=(0, 0, 1), shininess=64)
    binding = UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim())
    for name, faces, material in (("left", [0], red), ("right", [1], blue)):
        subset = binding.CreateMaterialBindSubset(name, faces)
        UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(material)
    mesh.GetSubdivisionSchemeAttr().Set("catmullClark")  # smooth normals, yet the output is per corner
    distant_light(stage, "/L", rotate_xyz=(-30, 0, 0))
    result = only(wl.shade_stage(stage))
    assert result.interpolation == "faceVarying"
    p = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0)], dtype=float)
    corners = p[[0, 1, 2, 3, 1, 4, 5, 2]]
    light = gl_light_towards((0, math.sin(math.radians(30)), math.cos(math.radians(30))))
    materials = [expected_material(diffuse=(1, 0, 0), shininess=8), expected_material(diffuse=(0, 0, 1), shininess=64)]
    expected = shade_reference(corners, np.tile([0, 0, 1.0], (8, 1)), [light], materials,
                               material_index=np.array([0] * 4 + [1] * 4)).color
    np.testing.assert_allclose(rgba(result), expected, atol=TOLERANCE)


def test_uniform_display_color_on_an_unbound_mesh_is_colour_material_per_face():
    stage = Usd.Stage.CreateInMemory()
    mesh = UsdGeom.Mesh.Define(stage, "/M")
    mesh.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
    mesh.GetFaceVertexCountsAttr().Set([3, 3])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 0, 2, 3])
    mesh.GetNormalsAttr().Set([(0, 0, 1)] * 4)
    mesh.CreateDisplayColorPrimvar(UsdGeom.Tokens.uniform).Set([(1, 0, 0), (0, 1, 0)])
    distant_light(stage, "/L", rotate_xyz=(-30, 0, 0))
    result = only(wl.shade_stage(stage))
    assert result.interpolation == "faceVarying"
    p = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], dtype=float)
    colors = np.array([(1, 0, 0)] * 3 + [(0, 1, 0)] * 3, dtype=float)
    light = gl_light_towards((0, math.sin(math.radians(30)), math.cos(math.radians(30))))
    expected = shade_reference(p[[0, 1, 2, 0, 2, 3]], np.tile([0, 0, 1.0], (6, 1)), [light], vertex_color=colors).color
    np.testing.assert_allclose(rgba(result), expected, atol=TOLERANCE)


def test_empty_mesh_is_skipped_with_a_warning_and_strict_makes_it_an_error():
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.Mesh.Define(stage, "/Empty")
    quad(stage, "/Q", UNIT_QUAD)
    distant_light(stage, "/L")
    log = WarningLog()
    assert [r.path for r in wl.shade_stage(stage, warn=log)] == ["/Q"]
    assert any("/Empty" in message and "skipped" in message for message in log)
    with pytest.raises(UsdInputError, match="/Empty"):
        wl.shade_stage(stage, strict=True)


# ---------------------------------------------------------------------------------------------
# Lights


def test_light_linking_and_default_headlight():
    stage = Usd.Stage.CreateInMemory()
    quad(stage, "/Lit", UNIT_QUAD)
    quad(stage, "/Excluded", [(x, y, z - 1) for x, y, z in UNIT_QUAD])
    light = distant_light(stage, "/L")
    UsdLux.LightAPI(light).GetLightLinkCollectionAPI().GetExcludesRel().AddTarget("/Excluded")
    results = {r.path: r for r in wl.shade_stage(stage)}
    assert results["/Lit"].lights == ("/L",) and results["/Excluded"].lights == ()
    np.testing.assert_allclose(results["/Excluded"].colors, np.full((4, 3), 0.04), atol=TOLERANCE)
    np.testing.assert_allclose(results["/Lit"].colors, np.full((4, 3), 0.84), atol=TOLERANCE)  # 0.04 + 0.8


def test_no_lights_gets_a_headlight_from_the_viewer_with_a_warning_unless_disabled():
    stage = Usd.Stage.CreateInMemory()
    quad(stage, "/Q", UNIT_QUAD)
    camera = UsdGeom.Camera.Define(stage, "/Cam")
    camera.AddRotateXOp().Set(60.0)  # viewer direction (0, -sin 60, cos 60)
    log = WarningLog()
    result = only(wl.shade_stage(stage, warn=log))
    assert any("no lights" in message for message in log)
    view = (0.0, -math.sin(math.radians(60)), math.cos(math.radians(60)))
    headlight = Light(position=(*view, 0.0), ambient=(0, 0, 0), diffuse=(1, 1, 1), specular=(1, 1, 1))
    expected = shade_reference(np.array(UNIT_QUAD, float), np.tile([0, 0, 1.0], (4, 1)), [headlight],
                               model=LightModel(viewer_direction=view)).color
    np.testing.assert_allclose(rgba(result), expected, atol=TOLERANCE)  # 0.04 + 0.8 cos 60 = 0.44
    dark = only(wl.shade_stage(stage, default_light=False, warn=WarningLog()))
    np.testing.assert_allclose(dark.colors, np.full((4, 3), 0.04), atol=TOLERANCE)
    with pytest.raises(UsdInputError, match="no lights"):
        wl.shade_stage(stage, strict=True)


def test_invalid_light_value_is_an_input_error_naming_the_prim_and_attribute():
    stage = Usd.Stage.CreateInMemory()
    quad(stage, "/Q", UNIT_QUAD)
    distant_light(stage, "/L").GetIntensityAttr().Set(float("nan"))
    with pytest.raises(UsdInputError, match=r"/L.*intensity"):
        wl.shade_stage(stage)


# ---------------------------------------------------------------------------------------------
# Output (through shade_file)


def write_scene(path, *, animate_light=False):
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    quad(stage, "/World/Still", UNIT_QUAD)
    quad(stage, "/World/Far", [(x, y, -10.0) for x, y, _ in UNIT_QUAD])
    light = sphere_light(stage, "/World/Light", (0.5, 0.5, 1.0), attenuation=(0, 0, 1))
    if animate_light:
        translate = UsdGeom.Xformable(light).GetOrderedXformOps()[0]
        translate.Set(Gf.Vec3d(0.5, 0.5, 1.0), 1.0)
        translate.Set(Gf.Vec3d(0.5, 0.5, 2.0), 3.0)
        # the far quad gets so little light that its float32 colours do not change: still a default value
        link = UsdLux.LightAPI(light).GetLightLinkCollectionAPI()
        link.GetExcludesRel().AddTarget("/World/Far")
    stage.GetRootLayer().Save()
    return path


def test_round_trip_reads_the_primvar_back(tmp_path):
    source = write_scene(tmp_path / "scene.usda")
    before = source.read_bytes()
    summary = wl.shade_file(source)
    output = tmp_path / "scene.lit.usda"
    assert summary.output == str(output) and summary.meshes == 2 and summary.frames == 1
    assert source.read_bytes() == before  # the input is never modified
    stage = Usd.Stage.Open(str(output))
    primvar = UsdGeom.Gprim(stage.GetPrimAtPath("/World/Still")).GetDisplayColorPrimvar()
    values = np.array(primvar.Get())
    light = Light(position=(0.5, 0.5, 1.0, 1.0), attenuation=(0, 0, 1))
    expected = shade_reference(np.array(UNIT_QUAD, float), np.tile([0, 0, 1.0], (4, 1)), [light]).color
    assert primvar.GetInterpolation() == "faceVarying"  # faceted: no normals, subdivisionScheme none
    np.testing.assert_allclose(values, expected[:, :3], atol=TOLERANCE)
    assert not UsdGeom.Gprim(stage.GetPrimAtPath("/World/Still")).GetDisplayOpacityPrimvar().HasAuthoredValue()  # opaque: none written


def test_frames_write_time_samples_and_static_meshes_a_default_value(tmp_path):
    source = write_scene(tmp_path / "anim.usda", animate_light=True)
    output = tmp_path / "out.usda"
    summary = wl.shade_file(source, output, frames="1:3")
    assert summary.frames == 3
    layer = Sdf.Layer.FindOrOpen(str(output))
    moving = layer.GetAttributeAtPath("/World/Still.primvars:displayColor")
    still = layer.GetAttributeAtPath("/World/Far.primvars:displayColor")
    assert sorted(layer.ListTimeSamplesForPath(moving.path)) == [1.0, 2.0, 3.0]
    assert layer.GetNumTimeSamplesForPath(still.path) == 0 and still.default is not None
    stage = Usd.Stage.Open(layer)
    attribute = stage.GetPrimAtPath("/World/Still").GetAttribute("primvars:displayColor")
    normals = np.tile([0, 0, 1.0], (4, 1))
    for frame, height in ((1.0, 1.0), (2.0, 1.5), (3.0, 2.0)):
        light = Light(position=(0.5, 0.5, height, 1.0), attenuation=(0, 0, 1))
        expected = shade_reference(np.array(UNIT_QUAD, float), normals, [light]).color
        np.testing.assert_allclose(np.array(attribute.Get(frame)), expected[:, :3], atol=TOLERANCE)


def _validation_errors(path) -> set:
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(str(path)))
    return {(error.GetName(), str(error.GetType())) for error in errors if error.GetType() == UsdValidation.ValidationErrorType.Error}


def test_output_passes_usd_validation_with_no_new_error(tmp_path):
    source = write_scene(tmp_path / "valid.usda")
    # add an instance and a GeomSubset binding: the de-instancing and overs must stay valid
    stage = Usd.Stage.Open(str(source))
    quad(stage, "/Proto/Q", UNIT_QUAD)
    stage.GetPrimAtPath("/Proto").SetSpecifier(Sdf.SpecifierClass)
    instance = UsdGeom.Xform.Define(stage, "/World/Instance")
    instance.GetPrim().GetInherits().AddInherit("/Proto")
    instance.GetPrim().SetInstanceable(True)
    stage.GetRootLayer().Save()
    output = tmp_path / "valid.lit.usda"
    wl.shade_file(source, output)
    lit = Usd.Stage.Open(str(output))
    assert lit.GetPrimAtPath("/World/Instance/Q").GetAttribute("primvars:displayColor").HasValue()
    assert _validation_errors(output) <= _validation_errors(source)
    flat = tmp_path / "flat.usda"
    wl.shade_file(source, flat, flatten=True)
    assert _validation_errors(flat) <= _validation_errors(source)
    assert not Sdf.Layer.FindOrOpen(str(flat)).subLayerPaths  # self-contained


def test_bunny_output_passes_usd_validation(tmp_path, warp_asset):
    source = warp_asset("bunny.usd", tmp_path)
    output = tmp_path / "bunny.lit.usda"
    wl.shade_file(source, output, warn=WarningLog())
    assert _validation_errors(output) <= _validation_errors(source)


@pytest.fixture
def warp_asset():
    import os
    import shutil

    import warp

    def copy(name, directory):
        source = os.path.join(os.path.dirname(warp.__file__), "examples", "assets", name)
        if not os.path.exists(source):
            pytest.skip(f"Warp's bundled asset {name} is not installed")
        return shutil.copy(source, directory)

    return copy


def test_nested_instances_are_each_shaded_and_written_in_place(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "nested.usda"))
    quad(stage, "/Leaf/Q", UNIT_QUAD)
    stage.GetPrimAtPath("/Leaf").SetSpecifier(Sdf.SpecifierClass)
    UsdGeom.Xform.Define(stage, "/Mid").GetPrim().SetSpecifier(Sdf.SpecifierClass)
    for name, z in (("near", 1.0), ("far", -5.0)):
        inner = UsdGeom.Xform.Define(stage, f"/Mid/{name}")
        inner.AddTranslateOp().Set(Gf.Vec3d(0, 0, z))
        inner.GetPrim().GetInherits().AddInherit("/Leaf")
        inner.GetPrim().SetInstanceable(True)
    for name, x in (("left", 0.0), ("right", 10.0)):
        outer = UsdGeom.Xform.Define(stage, f"/World/{name}")
        outer.AddTranslateOp().Set(Gf.Vec3d(x, 0, 0))
        outer.GetPrim().GetInherits().AddInherit("/Mid")
        outer.GetPrim().SetInstanceable(True)
    sphere_light(stage, "/Light", (0.5, 0.5, 3.0), attenuation=(0, 0, 1))
    stage.GetRootLayer().Save()
    output = tmp_path / "nested.lit.usda"
    assert wl.shade_file(tmp_path / "nested.usda", output).meshes == 4
    lit = Usd.Stage.Open(str(output))
    light = Light(position=(0.5, 0.5, 3.0, 1.0), attenuation=(0, 0, 1))
    for outer, x in (("left", 0.0), ("right", 10.0)):
        for inner, z in (("near", 1.0), ("far", -5.0)):
            path = f"/World/{outer}/{inner}/Q"
            got = np.array(lit.GetPrimAtPath(path).GetAttribute("primvars:displayColor").Get())
            expected = shade_reference(np.array(UNIT_QUAD, float) + (x, 0, z), np.tile([0, 0, 1.0], (4, 1)), [light]).color
            np.testing.assert_allclose(got, expected[:, :3], atol=TOLERANCE, err_msg=path)
    assert _validation_errors(output) <= _validation_errors(tmp_path / "nested.usda")


@pytest.mark.parametrize("precision, tolerance", [("fp16", 1.2e-2), ("fp64", 1e-7)])  # results are float32
def test_precision_reaches_the_engine(precision, tolerance):
    stage = Usd.Stage.CreateInMemory()
    mesh = quad(stage, "/Q", [(x + 0.1, y + 0.2, -3.0) for x, y, _ in UNIT_QUAD])
    bind(mesh.GetPrim(), specular_material(stage, "/M"))
    sphere_light(stage, "/Light", (0.3, 0.4, 1.0), attenuation=(1, 0.1, 0.05))
    result = only(wl.shade_stage(stage, precision=precision))
    light = Light(position=(0.3, 0.4, 1.0, 1.0), attenuation=(1, 0.1, 0.05))
    points = np.array([(x + 0.1, y + 0.2, -3.0) for x, y, _ in UNIT_QUAD])
    expected = shade_reference(points, np.tile([0, 0, 1.0], (4, 1)), [light], expected_material()).color
    difference = np.abs(rgba(result) - expected).max()
    assert difference <= tolerance
    if precision == "fp16":
        assert difference > 1e-6  # really computed in half precision


def test_physical_falloff_option_reaches_the_lights():
    stage = Usd.Stage.CreateInMemory()
    quad(stage, "/Q", UNIT_QUAD)
    light = sphere_light(stage, "/Light", (0.5, 0.5, 2.0))
    light.GetRadiusAttr().Set(0.5)
    result = only(wl.shade_stage(stage, falloff="physical"))
    area = math.pi * 0.25  # Storm: pi r^2 scales the colour, attenuation 1 / d^2, Lambert's 1 / pi on the diffuse
    expected = shade_reference(np.array(UNIT_QUAD, float), np.tile([0, 0, 1.0], (4, 1)),
                               [Light(position=(0.5, 0.5, 2.0, 1.0), diffuse=(area / math.pi,) * 3, specular=(area,) * 3,
                                      attenuation=(0, 0, 1))]).color
    np.testing.assert_allclose(rgba(result), expected, atol=TOLERANCE)


def test_invalid_material_value_is_an_input_error_naming_the_shader_input():
    stage = Usd.Stage.CreateInMemory()
    mesh = quad(stage, "/Q", UNIT_QUAD)
    material = specular_material(stage, "/M")
    UsdShade.Shader(stage.GetPrimAtPath("/M/Surface")).CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(2.0)
    bind(mesh.GetPrim(), material)
    distant_light(stage, "/L")
    with pytest.raises(UsdInputError, match=r"/M/Surface.*roughness"):
        wl.shade_stage(stage)


def test_parse_frames_and_default_output_path():
    from warp_light.pipeline import default_output_path, parse_frames

    assert parse_frames("1:3") == [1.0, 2.0, 3.0]
    assert parse_frames("1:2:0.5") == [1.0, 1.5, 2.0]
    assert parse_frames("0:1:0.3") == pytest.approx([0.0, 0.3, 0.6, 0.9])
    assert parse_frames("4:4") == [4.0]
    for bad in ("3:1", "1:2:0", "1", "a:b", "1:2:3:4", "1:inf"):
        with pytest.raises(ValueError, match="--frames"):
            parse_frames(bad)
    assert default_output_path("/data/scene.usdz") == "/data/scene.lit.usdc"  # binary in, binary out
    assert default_output_path("shot.v2.usd") == "shot.v2.lit.usda"
