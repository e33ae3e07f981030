"""UsdShade / UsdPreviewSurface -> GL materials: one test per clause of the mapping.

Expected numbers are derived by hand from the authored values (docs/usd-to-gl.md,
"Materials" and "Light-model settings"), never by running the mapping.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade

from warp_light.model import Material
from warp_light.usd.materials import (
    MeshMaterials,
    material_from_usd,
    read_light_model_settings,
    read_mesh_materials,
    shininess_from_roughness,
)

approx = pytest.approx
DEFAULT = Usd.TimeCode.Default()
# The USD-WG assets live in shared/ beside the clone (in CI too); /work/shared in this workplace.
_REPO = Path(__file__).resolve().parents[2]
ASSETS = next(
    (candidate for candidate in (_REPO.parent / "shared" / "assets" / "usd-wg", Path("/work/shared/assets/usd-wg"))
     if candidate.is_dir()),
    _REPO.parent / "shared" / "assets" / "usd-wg",
)


def mapped(stage, build, warn=None, **inputs) -> Material:
    prim = build.preview_material(stage, "/Materials/M", **inputs)
    return material_from_usd(prim, DEFAULT, warn or (lambda message: None))


# --- UsdPreviewSurface -----------------------------------------------------------------------


def test_diffuse_is_diffuse_color_with_opacity_and_ambient_is_diffuse_color(stage, build):
    material = mapped(stage, build, diffuseColor=(0.5, 0.25, 1.0), opacity=0.75)
    assert material.diffuse == approx((0.5, 0.25, 1.0, 0.75))
    assert material.ambient == approx((0.5, 0.25, 1.0, 1.0))


def test_emission_is_emissive_color(stage, build):
    assert mapped(stage, build, emissiveColor=(0.125, 0.5, 2.0)).emission == approx((0.125, 0.5, 2.0, 1.0))


def test_specular_workflow_uses_specular_color(stage, build):
    material = mapped(stage, build, useSpecularWorkflow=1, specularColor=(0.25, 0.5, 0.75), metallic=1.0)
    assert material.specular == approx((0.25, 0.5, 0.75, 1.0))


def test_metallic_workflow_blends_f0_towards_diffuse_by_metallic(stage, build):
    # Storm (previewSurface.glslfx): c = mix(1, diffuse, 0.5) = (1, 0.75, 0.5); ior 1.5: R^2 = 0.04;
    # F0 = mix(0.04 c, c, 0.5) = 0.52 c
    material = mapped(stage, build, diffuseColor=(1.0, 0.5, 0.0), metallic=0.5, ior=1.5, specularColor=(9, 9, 9))
    assert material.specular == approx((0.52, 0.39, 0.26, 1.0))


def test_metallic_workflow_f0_follows_ior(stage, build):
    # ior 3: F0 = (-2 / 4)^2 = 0.25; metallic 0: pure F0 grey
    assert mapped(stage, build, ior=3.0, diffuseColor=(1, 0, 0)).specular == approx((0.25, 0.25, 0.25, 1.0))
    # metallic 1: the diffuse colour itself
    assert mapped(stage, build, metallic=1.0, diffuseColor=(0.9, 0.6, 0.3)).specular == approx((0.9, 0.6, 0.3, 1.0))


@pytest.mark.parametrize(
    "roughness, shininess",
    [
        (0.0, 128.0),  # r = 0 gives 128
        (0.25, 128.0),  # 2 / 0.00390625 - 2 = 510: clamped
        (0.5, 30.0),  # 2 / 0.0625 - 2
        (0.8, 2.8828125),  # 2 / 0.4096 - 2
        (1.0, 0.0),
    ],
)
def test_shininess_is_two_over_r_to_the_fourth_minus_two_clamped(stage, build, roughness, shininess):
    assert mapped(stage, build, roughness=roughness).shininess == approx(shininess)
    assert shininess_from_roughness(roughness) == approx(shininess)


def test_shininess_clamp_edge_is_continuous():
    edge = (2.0 / 130.0) ** 0.25  # where 2 / r^4 - 2 = 128
    assert shininess_from_roughness(edge * 1.000001) == approx(128.0, rel=1e-4)
    assert shininess_from_roughness(1e-300) == 128.0  # r^4 underflows: no division by zero


def test_unauthored_inputs_take_the_spec_fallbacks(stage, build):
    material = mapped(stage, build)
    assert material.ambient == approx((0.18, 0.18, 0.18, 1.0))
    assert material.diffuse == approx((0.18, 0.18, 0.18, 1.0))
    assert material.specular == approx((0.04, 0.04, 0.04, 1.0))  # ior 1.5, metallic 0
    assert material.emission == (0.0, 0.0, 0.0, 1.0)
    assert material.shininess == 30.0  # roughness 0.5


# --- inputs driven by textures or other shaders ------------------------------------------------


def _texture(stage, path="/Materials/M/Texture") -> UsdShade.Shader:
    texture = UsdShade.Shader.Define(stage, path)
    texture.CreateIdAttr("UsdUVTexture")
    texture.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
    texture.CreateOutput("r", Sdf.ValueTypeNames.Float)
    return texture


def test_texture_that_cannot_be_read_gives_its_fallback_and_no_textures_the_authored_or_spec_value(stage, build, warnings_seen):
    prim = build.preview_material(stage, "/Materials/M", roughness=1.0)
    surface = build.surface_shader(prim)
    texture = _texture(stage)  # no file: UsdUVTexture's fallback (0, 0, 0, 1)
    surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(texture.ConnectableAPI(), "rgb")
    material = material_from_usd(prim, DEFAULT, warnings_seen)
    assert material.diffuse == approx((0.0, 0.0, 0.0, 1.0))
    assert len(warnings_seen) == 1 and warnings_seen[0].startswith("/Materials/M/Texture: texture '' cannot be resolved")
    # --no-textures: the input's own value, else the spec's fallback 0.18, with a warning
    off = material_from_usd(prim, DEFAULT, warnings_seen, use_textures=False)
    assert off.diffuse == approx((0.18, 0.18, 0.18, 1.0))
    assert len(warnings_seen) == 2 and warnings_seen[1] == "/Materials/M: inputs:diffuseColor: textures are off: its authored or fallback value"


def test_texture_driven_input_that_cannot_vary_per_vertex_warns(stage, build, warnings_seen):
    prim = build.preview_material(stage, "/Materials/M", roughness=1.0)
    surface = build.surface_shader(prim)
    texture = _texture(stage)
    surface.GetInput("roughness").ConnectToSource(texture.ConnectableAPI(), "r")
    assert material_from_usd(prim, DEFAULT, warnings_seen).shininess == 128.0  # the fallback's r = 0
    # one line per material: the unreadable file, then the input GL cannot vary per vertex
    assert len(warnings_seen) == 1 and warnings_seen[0].startswith("/Materials/M/Texture: texture '' cannot be resolved")
    assert "; /Materials/M: inputs:roughness from /Materials/M/Texture cannot vary per vertex" in warnings_seen[0]
    assert material_from_usd(prim, DEFAULT, warnings_seen, use_textures=False).shininess == 0.0  # authored r = 1 kept


def test_input_connected_to_a_material_interface_input_takes_its_value(stage, build, warnings_seen):
    prim = build.preview_material(stage, "/Materials/M")
    interface = UsdShade.Material(prim).CreateInput("tint", Sdf.ValueTypeNames.Color3f)
    interface.Set(Gf.Vec3f(0.5, 0.25, 0.125))
    build.surface_shader(prim).CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(interface)
    assert material_from_usd(prim, DEFAULT, warnings_seen).diffuse == approx((0.5, 0.25, 0.125, 1.0))
    assert warnings_seen == []


def test_warnings_come_once_per_material_with_a_shared_cache(stage, build, warnings_seen):
    prim = build.preview_material(stage, "/Materials/M")
    build.surface_shader(prim).CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
        _texture(stage).ConnectableAPI(), "rgb"
    )
    cache: dict = {}
    for name in ("A", "B"):
        mesh = build.two_quads(stage, f"/World/{name}")
        build.bind(mesh, prim)
        for time in (DEFAULT, Usd.TimeCode(1.0)):
            read_mesh_materials(mesh, time, warn=warnings_seen, cache=cache)
    assert len(warnings_seen) == 1


def test_non_preview_surface_shaders_give_gl_default_with_a_warning(stage, warnings_seen):
    material = UsdShade.Material.Define(stage, "/Materials/Mdl")
    shader = UsdShade.Shader.Define(stage, "/Materials/Mdl/Surface")
    shader.CreateIdAttr("SomeStudioSurface")
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    assert material_from_usd(material.GetPrim(), DEFAULT, warnings_seen) == Material()
    assert len(warnings_seen) == 1 and "SomeStudioSurface" in warnings_seen[0]


def test_material_without_a_surface_gives_gl_default_with_a_warning(stage, warnings_seen):
    material = UsdShade.Material.Define(stage, "/Materials/Empty")
    assert material_from_usd(material.GetPrim(), DEFAULT, warnings_seen) == Material()
    assert len(warnings_seen) == 1 and warnings_seen[0].startswith("/Materials/Empty: no universal surface")


# --- gl:* overrides ------------------------------------------------------------------------------


def test_gl_attributes_on_the_material_prim_override_each_value(stage, build):
    prim = build.preview_material(stage, "/Materials/M", diffuseColor=(0.5, 0.5, 0.5), opacity=0.25, roughness=1.0)
    build.set_custom(prim, "gl:ambient", Sdf.ValueTypeNames.Color3f, Gf.Vec3f(0.1, 0.2, 0.3))
    build.set_custom(prim, "gl:diffuse", Sdf.ValueTypeNames.Color3f, Gf.Vec3f(0.4, 0.5, 0.6))
    build.set_custom(prim, "gl:specular", Sdf.ValueTypeNames.Color3f, Gf.Vec3f(0.7, 0.8, 0.9))
    build.set_custom(prim, "gl:emission", Sdf.ValueTypeNames.Color3f, Gf.Vec3f(0.05, 0.0, 0.0))
    build.set_custom(prim, "gl:shininess", Sdf.ValueTypeNames.Float, 64.0)
    material = material_from_usd(prim, DEFAULT, lambda message: None)
    assert material.ambient == approx((0.1, 0.2, 0.3, 1.0))
    assert material.diffuse == approx((0.4, 0.5, 0.6, 0.25))  # alpha stays the opacity
    assert material.specular == approx((0.7, 0.8, 0.9, 1.0))
    assert material.emission == approx((0.05, 0.0, 0.0, 1.0))
    assert material.shininess == 64.0


def test_gl_attributes_override_only_what_they_name(stage, build):
    prim = build.preview_material(stage, "/Materials/M", diffuseColor=(0.5, 0.5, 0.5), roughness=1.0)
    build.set_custom(prim, "gl:shininess", Sdf.ValueTypeNames.Float, 10.0)
    material = material_from_usd(prim, DEFAULT, lambda message: None)
    assert (material.shininess, material.diffuse) == (10.0, approx((0.5, 0.5, 0.5, 1.0)))


# --- binding ---------------------------------------------------------------------------------------


def test_no_bound_material_is_gls_default(stage, build):
    result = read_mesh_materials(build.two_quads(stage), DEFAULT)
    assert result.materials == [Material()] and result.material_paths == [""]
    assert result.face_material is None and result.vertex_color is None


def test_bound_material_is_resolved(stage, build):
    mesh = build.two_quads(stage)
    build.bind(mesh, build.preview_material(stage, "/Materials/Red", diffuseColor=(1, 0, 0)))
    result = read_mesh_materials(mesh, DEFAULT)
    assert result.material_paths == ["/Materials/Red"]
    assert result.materials[0].diffuse == approx((1.0, 0.0, 0.0, 1.0))


def test_binding_inherited_from_an_ancestor(stage, build):
    UsdGeom.Xform.Define(stage, "/World")
    build.bind(stage.GetPrimAtPath("/World"), build.preview_material(stage, "/Materials/Red", diffuseColor=(1, 0, 0)))
    assert read_mesh_materials(build.two_quads(stage), DEFAULT).material_paths == ["/Materials/Red"]


def test_preview_purpose_wins_over_all_purpose(stage, build):
    mesh = build.two_quads(stage)
    build.bind(mesh, build.preview_material(stage, "/Materials/All"))
    build.bind(mesh, build.preview_material(stage, "/Materials/Preview"), UsdShade.Tokens.preview)
    build.bind(mesh, build.preview_material(stage, "/Materials/Full"), UsdShade.Tokens.full)
    assert read_mesh_materials(mesh, DEFAULT).material_paths == ["/Materials/Preview"]


def test_all_purpose_wins_over_full(stage, build):
    mesh = build.two_quads(stage)
    build.bind(mesh, build.preview_material(stage, "/Materials/All"))
    build.bind(mesh, build.preview_material(stage, "/Materials/Full"), UsdShade.Tokens.full)
    assert read_mesh_materials(mesh, DEFAULT).material_paths == ["/Materials/All"]


def test_full_purpose_is_the_last_resort(stage, build):
    mesh = build.two_quads(stage)
    build.bind(mesh, build.preview_material(stage, "/Materials/Full"), UsdShade.Tokens.full)
    assert read_mesh_materials(mesh, DEFAULT).material_paths == ["/Materials/Full"]


def test_material_resolved_once_per_time_with_a_cache(stage, build):
    material = build.preview_material(stage, "/Materials/M", roughness=1.0)
    roughness = build.surface_shader(material).GetInput("roughness")
    roughness.Set(1.0, 0.0)
    roughness.Set(0.5, 10.0)
    cache: dict = {}
    meshes = [build.two_quads(stage, f"/World/{name}") for name in ("A", "B")]
    for mesh in meshes:
        build.bind(mesh, material)
    at_0 = [read_mesh_materials(mesh, Usd.TimeCode(0.0), cache=cache).materials[0] for mesh in meshes]
    at_10 = read_mesh_materials(meshes[0], Usd.TimeCode(10.0), cache=cache).materials[0]
    assert at_0[0] is at_0[1]  # the same object: resolved once
    assert (at_0[0].shininess, at_10.shininess) == (0.0, 30.0)


# --- GeomSubsets ---------------------------------------------------------------------------------


def _subset(mesh, name, faces) -> Usd.Prim:
    subset = UsdShade.MaterialBindingAPI(mesh).CreateMaterialBindSubset(name, faces)
    return subset.GetPrim()


def test_geom_subsets_bind_materials_per_face(stage, build):
    mesh = build.two_quads(stage)
    build.bind(mesh, build.preview_material(stage, "/Materials/Grey"))
    build.bind(_subset(mesh, "right", [1]), build.preview_material(stage, "/Materials/Red", diffuseColor=(1, 0, 0)))
    result = read_mesh_materials(mesh, DEFAULT)
    assert result.material_paths == ["/Materials/Grey", "/Materials/Red"]
    assert result.face_material.tolist() == [0, 1]
    assert result.materials[1].diffuse == approx((1.0, 0.0, 0.0, 1.0))


def test_faces_outside_subsets_of_an_unbound_mesh_get_gl_default(stage, build):
    mesh = build.two_quads(stage)
    build.bind(_subset(mesh, "left", [0]), build.preview_material(stage, "/Materials/Red", diffuseColor=(1, 0, 0)))
    result = read_mesh_materials(mesh, DEFAULT)
    assert result.material_paths == ["", "/Materials/Red"]
    assert result.materials[0] == Material()
    assert result.face_material.tolist() == [1, 0]


def test_subsets_covering_every_face_drop_the_unused_mesh_material(stage, build):
    mesh = build.two_quads(stage)
    build.bind(mesh, build.preview_material(stage, "/Materials/Unused"))
    build.bind(_subset(mesh, "left", [0]), build.preview_material(stage, "/Materials/A"))
    build.bind(_subset(mesh, "right", [1]), build.preview_material(stage, "/Materials/B"))
    result = read_mesh_materials(mesh, DEFAULT)
    assert result.material_paths == ["/Materials/A", "/Materials/B"]
    assert result.face_material.tolist() == [0, 1]


def test_subsets_binding_the_mesh_material_collapse_to_one(stage, build):
    mesh = build.two_quads(stage)
    grey = build.preview_material(stage, "/Materials/Grey")
    build.bind(mesh, grey)
    build.bind(_subset(mesh, "right", [1]), grey)
    result = read_mesh_materials(mesh, DEFAULT)
    assert result.material_paths == ["/Materials/Grey"] and result.face_material is None


def test_subsets_on_a_mesh_without_faces_leave_the_mesh_material(stage, build):
    mesh = UsdGeom.Mesh.Define(stage, "/World/Empty").GetPrim()
    build.bind(mesh, build.preview_material(stage, "/Materials/A"))
    build.bind(_subset(mesh, "none", []), build.preview_material(stage, "/Materials/B"))
    result = read_mesh_materials(mesh, DEFAULT)
    assert result.material_paths == ["/Materials/A"] and result.face_material is None


def test_subset_index_out_of_range_names_the_subset(stage, build):
    mesh = build.two_quads(stage)
    build.bind(_subset(mesh, "bad", [0, 2]), build.preview_material(stage, "/Materials/A"))
    with pytest.raises(ValueError, match=r"^/World/Mesh/bad: indices .* face 2"):
        read_mesh_materials(mesh, DEFAULT)


# --- displayColor / displayOpacity (GL_COLOR_MATERIAL) --------------------------------------------


def test_display_color_per_vertex_on_an_unbound_mesh(stage, build):
    mesh = build.two_quads(stage)
    colors = [(i / 10.0, 0.5, 1.0 - i / 10.0) for i in range(6)]
    UsdGeom.Gprim(mesh).CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex).Set(colors)
    result = read_mesh_materials(mesh, DEFAULT)
    assert result.vertex_color_interpolation == "vertex"
    assert result.vertex_color == approx(np.array([(*c, 1.0) for c in colors]))
    assert result.materials == [Material()]


def test_indexed_display_color_is_flattened_and_opacity_joins_it(stage, build):
    mesh = build.two_quads(stage)
    color = UsdGeom.Gprim(mesh).CreateDisplayColorPrimvar(UsdGeom.Tokens.uniform)
    color.Set([(1, 0, 0), (0, 0, 1)])
    color.SetIndices([1, 0])
    UsdGeom.Gprim(mesh).CreateDisplayOpacityPrimvar(UsdGeom.Tokens.constant).Set([0.5])
    result = read_mesh_materials(mesh, DEFAULT)
    assert result.vertex_color_interpolation == "uniform"
    assert result.vertex_color.tolist() == [[0, 0, 1, 0.5], [1, 0, 0, 0.5]]


def test_constant_display_color_stays_constant(stage, build):
    mesh = build.two_quads(stage)
    UsdGeom.Gprim(mesh).CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set([(0.25, 0.5, 0.75)])
    result = read_mesh_materials(mesh, DEFAULT)
    assert result.vertex_color_interpolation == "constant"
    assert result.vertex_color.tolist() == [[0.25, 0.5, 0.75, 1.0]]


def test_uniform_color_with_vertex_opacity_goes_face_varying(stage, build):
    mesh = build.two_quads(stage)
    UsdGeom.Gprim(mesh).CreateDisplayColorPrimvar(UsdGeom.Tokens.uniform).Set([(1, 0, 0), (0, 1, 0)])
    UsdGeom.Gprim(mesh).CreateDisplayOpacityPrimvar(UsdGeom.Tokens.vertex).Set([0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    result = read_mesh_materials(mesh, DEFAULT)
    assert result.vertex_color_interpolation == "faceVarying"
    # face 0 corners: points 0 1 4 3; face 1 corners: points 1 2 5 4
    expected = [[1, 0, 0, a] for a in (0.0, 0.1, 0.4, 0.3)] + [[0, 1, 0, a] for a in (0.1, 0.2, 0.5, 0.4)]
    assert result.vertex_color == approx(np.array(expected))


def test_display_opacity_alone_uses_gl_default_diffuse_rgb(stage, build):
    mesh = build.two_quads(stage)
    UsdGeom.Gprim(mesh).CreateDisplayOpacityPrimvar(UsdGeom.Tokens.uniform).Set([0.25, 0.75])
    result = read_mesh_materials(mesh, DEFAULT)
    assert result.vertex_color == approx(np.array([[0.8, 0.8, 0.8, 0.25], [0.8, 0.8, 0.8, 0.75]]))


def test_display_color_is_ignored_when_a_material_is_bound(stage, build):
    mesh = build.two_quads(stage)
    UsdGeom.Gprim(mesh).CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set([(1, 0, 0)])
    build.bind(mesh, build.preview_material(stage, "/Materials/M"))
    result = read_mesh_materials(mesh, DEFAULT)
    assert result.vertex_color is None and result.vertex_color_interpolation is None


def test_display_color_count_mismatch_names_the_primvar(stage, build):
    mesh = build.two_quads(stage)
    UsdGeom.Gprim(mesh).CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex).Set([(1, 0, 0)] * 5)
    with pytest.raises(ValueError, match=r"^/World/Mesh: primvars:displayColor has 5 values; vertex interpolation needs 6"):
        read_mesh_materials(mesh, DEFAULT)


def test_non_finite_display_color_is_an_error(stage, build):
    mesh = build.two_quads(stage)
    UsdGeom.Gprim(mesh).CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set([(float("nan"), 0, 0)])
    with pytest.raises(ValueError, match=r"^/World/Mesh: primvars:displayColor .*non-finite"):
        read_mesh_materials(mesh, DEFAULT)


# --- bad material values -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "inputs, attribute",
    [
        ({"roughness": 1.5}, "inputs:roughness"),
        ({"metallic": -0.1}, "inputs:metallic"),
        ({"opacity": float("nan")}, "inputs:opacity"),
        ({"ior": -1.0}, "inputs:ior"),
        ({"diffuseColor": (float("inf"), 0, 0)}, "inputs:diffuseColor"),
        ({"emissiveColor": (-1, 0, 0)}, "inputs:emissiveColor"),
        ({"useSpecularWorkflow": 2}, "inputs:useSpecularWorkflow"),
    ],
)
def test_invalid_inputs_name_the_shader_and_input(stage, build, inputs, attribute):
    with pytest.raises(ValueError) as caught:
        mapped(stage, build, **inputs)
    message = str(caught.value)
    assert message.startswith("/Materials/M/Surface: " + attribute) and "\n" not in message


@pytest.mark.parametrize(
    "name, type_name, value",
    [("gl:shininess", Sdf.ValueTypeNames.Float, -1.0), ("gl:diffuse", Sdf.ValueTypeNames.Float, 0.5)],
)
def test_invalid_gl_overrides_name_the_material_and_attribute(stage, build, name, type_name, value):
    prim = build.preview_material(stage, "/Materials/M")
    build.set_custom(prim, name, type_name, value)
    with pytest.raises(ValueError, match=rf"^/Materials/M: {name}"):
        material_from_usd(prim, DEFAULT, lambda message: None)


# --- light-model settings ------------------------------------------------------------------------


def test_light_model_settings_from_custom_layer_data(stage):
    stage.GetRootLayer().customLayerData = {
        "warpLight": {"ambient": Gf.Vec3f(0.1, 0.2, 0.3), "localViewer": True, "separateSpecular": False}
    }
    assert read_light_model_settings(stage) == {
        "ambient": approx((0.1, 0.2, 0.3, 1.0)),
        "local_viewer": True,
        "separate_specular": False,
    }


def test_light_model_settings_are_optional(stage):
    assert read_light_model_settings(stage) == {}
    stage.GetRootLayer().customLayerData = {"warpLight": {"localViewer": True}}
    assert read_light_model_settings(stage) == {"local_viewer": True}


@pytest.mark.parametrize(
    "settings, key",
    [
        ({"ambient": 0.5}, "ambient"),
        ({"ambient": Gf.Vec2f(0.5, 0.5)}, "ambient"),
        ({"localViewer": 1}, "localViewer"),
        ({"separateSpecular": "yes"}, "separateSpecular"),
    ],
)
def test_light_model_settings_of_the_wrong_type_name_the_key(stage, settings, key):
    stage.GetRootLayer().customLayerData = {"warpLight": settings}
    with pytest.raises(ValueError, match=rf"warpLight.*{key}"):
        read_light_model_settings(stage)


def test_unknown_light_model_keys_warn(stage, warnings_seen):
    stage.GetRootLayer().customLayerData = {"warpLight": {"twoSided": True}}
    assert read_light_model_settings(stage, warn=warnings_seen) == {}
    assert len(warnings_seen) == 1 and "twoSided" in warnings_seen[0]


# --- the usd-wg assets ---------------------------------------------------------------------------


def _meshes(stage):
    return [prim for prim in stage.Traverse() if prim.IsA(UsdGeom.Mesh)]


def test_roughness_test_spheres_get_shininess_from_their_roughness(warnings_seen):
    stage = Usd.Stage.Open(str(ASSETS / "RoughnessTest" / "RoughnessTest.usdz"))
    cache: dict = {}
    shininess = {}
    for mesh in _meshes(stage):
        result = read_mesh_materials(mesh, DEFAULT, warn=warnings_seen, cache=cache)
        assert isinstance(result, MeshMaterials) and len(result.materials) == 1
        shininess[result.material_paths[0].rsplit("/", 1)[1]] = result.materials[0].shininess
    # constants 0, 0.33, 0.66: 2/r^4 - 2 = inf, 166.6 (both clamped to 128) and 8.5403...
    assert shininess["Const000"] == 128.0
    assert shininess["Const033"] == 128.0
    assert shininess["Const066"] == approx(2.0 / np.float32(0.66) ** 4 - 2.0, rel=1e-6)
    assert shininess["Const066"] == approx(8.5403, abs=1e-4)
    # textured roughness: uniform 256 x 256 TGA texels (0, 153, 211), channels r, g, b; Tex033 reads
    # it raw, Tex000 and Tex066 as sRGB (IEC 61966-2-1); one value per mesh, with a warning each
    srgb_211 = ((211 / 255 + 0.055) / 1.055) ** 2.4
    assert shininess["Tex000"] == 128.0  # r = 0
    assert shininess["Tex033"] == approx(2.0 / (153 / 255) ** 4 - 2.0, rel=1e-9)
    assert shininess["Tex066"] == approx(2.0 / srgb_211**4 - 2.0, rel=1e-9)
    textured_warnings = [message for message in warnings_seen if "inputs:roughness" in message]
    assert len(textured_warnings) == 3 and len(warnings_seen) == 6  # once per material


def test_alpha_blend_sort_test_takes_its_textured_opacity_from_the_texture():
    """Colour and opacity come from one texture through a UsdTransform2d of the st primvar, scale
    (0, 0, 0, a): black, with opacity a x the texel alpha. Over the whole mesh: the texture's mean
    alpha (the per-vertex path samples it at each vertex, tests/usd/test_fidelity_materials.py)."""
    from PIL import Image

    stage = Usd.Stage.Open(str(ASSETS / "AlphaBlendSortTest" / "AlphaBlendSortTest.usda"))
    warnings_seen: list[str] = []
    cache: dict = {}
    for mesh in _meshes(stage):
        result = read_mesh_materials(mesh, DEFAULT, warn=warnings_seen.append, cache=cache)
        texture = UsdShade.Shader(stage.GetPrimAtPath(result.material_paths[0] + "/Texture_6_diffuse"))
        scale = texture.GetInput("scale").Get()
        image = np.asarray(Image.open(texture.GetInput("file").Get().resolvedPath))
        material = result.materials[0]
        assert material.diffuse == approx((0.0, 0.0, 0.0, image[:, :, 3].mean() / 255.0 * scale[3]), rel=1e-9)
        assert material.specular == approx((0.04, 0.04, 0.04, 1.0))  # metallic 0, ior fallback 1.5
        assert material.shininess == 0.0  # roughness 1
    assert warnings_seen == []


# --- Materials built from the same specs ----------------------------------------------------

_COPIES = """#usda 1.0
def Scope "Proto" {
    def Material "M" {
        token outputs:surface.connect = </Proto/M/Surface.outputs:surface>
        def Shader "Surface" {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </Proto/M/Tex.outputs:rgb>
            float inputs:roughness = 0.5
            token outputs:surface
        }
        def Shader "Tex" {
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @%s@
            float2 inputs:st.connect = </Proto/M/Reader.outputs:result>
            float4 inputs:fallback = (0.125, 0.25, 0.5, 1)
            float3 outputs:rgb
        }
        def Shader "Reader" {
            uniform token info:id = "UsdPrimvarReader_float2"
            string inputs:varname = "st"
            float2 outputs:result
        }
    }
}
def Xform "A" (references = </Proto>) {
}
def Xform "B" (references = </Proto>) {
}
def Xform "C" (references = </Proto>) {
    over "M" {
        over "Surface" {
            float inputs:roughness = 0.9
        }
    }
}
"""


def _copies_stage(texture_file):
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.ImportFromString(_COPIES % texture_file)
    stage = Usd.Stage.Open(layer)
    meshes = []
    for name in "ABC":
        mesh = UsdGeom.Mesh.Define(stage, f"/{name}/Mesh")
        mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
        mesh.CreateFaceVertexCountsAttr([3])
        mesh.CreateFaceVertexIndicesAttr([0, 1, 2])
        UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(UsdShade.Material(stage.GetPrimAtPath(f"/{name}/M")))
        meshes.append(mesh.GetPrim())
    return stage, meshes


def test_materials_from_the_same_specs_map_alike_each_with_its_own_paths(tmp_path):
    """/A/M and /B/M come from one prototype (the same specs: /A and /B reference /Proto): the
    same GL material, each entry naming its own shader and nodes; /C/M overrides an input."""
    from PIL import Image

    texture = tmp_path / "spec.png"
    Image.new("RGB", (2, 2), (51, 102, 204)).save(texture)
    stage, meshes = _copies_stage(texture)
    cache, seen = {}, []
    found = [read_mesh_materials(mesh, DEFAULT, warn=seen.append, cache=cache).materials[0] for mesh in meshes]
    assert seen == []
    first, second, third = found
    assert second == first and third.shininess != first.shininess
    entries = {key[1]: entry for key, entry in cache.items() if isinstance(key, tuple) and key and key[0] == "surface inputs"}
    for name in "AB":
        entry = entries[f"/{name}/M"]
        assert str(entry.shader.GetPath()) == f"/{name}/M/Surface"
        assert {source.node for source in entry.sources.values()} == {f"/{name}/M/Tex"}
        assert {source.texture.node for source in entry.sources.values()} == {f"/{name}/M/Tex"}


def test_materials_from_the_same_specs_each_warn_with_their_own_paths(tmp_path):
    """A walk that warns is not reused: each copy warns, naming its own nodes."""
    stage, meshes = _copies_stage(tmp_path / "missing.png")
    cache, seen = {}, []
    for mesh in meshes[:2]:
        read_mesh_materials(mesh, DEFAULT, warn=seen.append, cache=cache)
    assert len(seen) == 2
    assert "/A/M/Tex" in seen[0] and "/B/M" not in seen[0]
    assert "/B/M/Tex" in seen[1] and "/A/M" not in seen[1]
