"""Issue 13 through the pipeline (shade_stage / shade_file / the CLI): the falloff chosen per light
by default, the saturation warning, per-vertex material colours and emission (both sides),
``--no-textures`` and the MaterialX warning.

Expected colours are the float64 reference (warp_light.reference) given GL parameters derived
by hand from the authored values, never by running the mapping.
"""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
from PIL import Image
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade

import warp_light as wl
from warp_light import Light, LightModel, Material
from warp_light.cli import main
from warp_light.reference import shade_reference

TOLERANCE = 2e-6  # float32 results against the float64 reference
QUADS_NORMALS = np.tile([0.0, 0.0, 1.0], (6, 1))


def quiet(message: str) -> None:
    pass


def log():
    messages: list[str] = []
    return messages, messages.append


def rgba(result) -> np.ndarray:
    return np.concatenate([result.colors, result.opacity[:, None]], axis=1)


def points_of(mesh_prim) -> np.ndarray:
    return np.array(UsdGeom.Mesh(mesh_prim).GetPointsAttr().Get(), dtype=float)


def two_sided_quads(stage, build, *, double_sided=False):
    mesh = build.two_quads(stage)  # catmullClark (the fallback): smooth normals, all +Z here
    UsdGeom.Mesh(mesh).GetDoubleSidedAttr().Set(double_sided)
    return mesh


# --- the falloff per light, the option and the layer setting -------------------------------------


def _sphere_light_over_quads(stage, build, **custom):
    mesh = two_sided_quads(stage, build)
    light = build.define_light(stage, "SphereLight", "/Light", radius=0.5, intensity=0.6)
    UsdGeom.Xformable(light).AddTranslateOp().Set(Gf.Vec3d(1.0, 0.5, 2.0))
    for name, (type_name, value) in custom.items():
        build.set_custom(light, name, type_name, value)
    return mesh


def _physical(intensity=0.6, radius=0.5):
    area = math.pi * radius * radius  # hdSt/light.cpp _ApproximateAreaLight: pi r^2, 1 / d^2; Lambert's 1 / pi
    return Light(position=(1.0, 0.5, 2.0, 1.0), diffuse=(intensity * area / math.pi,) * 3, specular=(intensity * area,) * 3,
                 attenuation=(0.0, 0.0, 1.0))


GL_LIGHT = Light(position=(1.0, 0.5, 2.0, 1.0), diffuse=(0.6,) * 3, specular=(0.6,) * 3)  # GL's (1, 0, 0) attenuation


def test_by_default_a_light_without_gl_attributes_gets_storms_physical_falloff(stage, build):
    mesh = _sphere_light_over_quads(stage, build)
    (result,) = wl.shade_stage(stage, warn=quiet)
    expected = shade_reference(points_of(mesh), QUADS_NORMALS, [_physical()]).color
    np.testing.assert_allclose(rgba(result), expected, atol=TOLERANCE)
    gl = shade_reference(points_of(mesh), QUADS_NORMALS, [GL_LIGHT]).color
    assert np.abs(gl - expected).max() > 0.1  # the two modes differ here: the test can fail


def test_by_default_a_light_with_a_gl_attribute_keeps_gls_mapping(stage, build):
    mesh = _sphere_light_over_quads(stage, build, **{"gl:ambient": (Sdf.ValueTypeNames.Color3f, Gf.Vec3f(0, 0, 0))})
    (result,) = wl.shade_stage(stage, warn=quiet)
    expected = shade_reference(points_of(mesh), QUADS_NORMALS, [GL_LIGHT]).color
    np.testing.assert_allclose(rgba(result), expected, atol=TOLERANCE)


@pytest.mark.parametrize("where", ["option", "layer"])
def test_the_option_or_the_layer_forces_one_falloff(stage, build, where):
    mesh = _sphere_light_over_quads(stage, build)  # no gl:*: physical by default
    if where == "layer":
        stage.GetRootLayer().customLayerData = {"warpLight": {"falloff": "gl"}}
        (result,) = wl.shade_stage(stage, warn=quiet)
    else:
        (result,) = wl.shade_stage(stage, falloff="gl", warn=quiet)
    np.testing.assert_allclose(rgba(result), shade_reference(points_of(mesh), QUADS_NORMALS, [GL_LIGHT]).color, atol=TOLERANCE)


def test_the_option_wins_over_the_layer(stage, build):
    mesh = _sphere_light_over_quads(stage, build)
    stage.GetRootLayer().customLayerData = {"warpLight": {"falloff": "gl"}}
    (result,) = wl.shade_stage(stage, falloff="physical", warn=quiet)
    np.testing.assert_allclose(rgba(result), shade_reference(points_of(mesh), QUADS_NORMALS, [_physical()]).color, atol=TOLERANCE)


def test_the_cli_falloff_defaults_to_per_light(tmp_path, build):
    stage = Usd.Stage.CreateNew(str(tmp_path / "scene.usda"))
    mesh = _sphere_light_over_quads(stage, build)
    stage.GetRootLayer().Save()
    cases = (([], _physical()), (["--falloff", "gl"], GL_LIGHT), (["--falloff", "physical"], _physical()))
    for index, (arguments, light) in enumerate(cases):
        output = tmp_path / f"lit{index}.usda"
        assert main(["shade", str(tmp_path / "scene.usda"), "-o", str(output), *arguments]) == 0
        lit = Usd.Stage.Open(str(output))
        colors = np.array(UsdGeom.PrimvarsAPI(lit.GetPrimAtPath(mesh.GetPath())).GetPrimvar("displayColor").Get())
        expected = shade_reference(points_of(mesh), QUADS_NORMALS, [light]).color[:, :3]
        np.testing.assert_allclose(colors, expected, atol=TOLERANCE, err_msg=str(arguments))


# --- the saturation warning ----------------------------------------------------------------------


def test_a_mesh_whose_colours_mostly_saturate_warns_once(stage, build):
    two_sided_quads(stage, build)
    light = build.define_light(stage, "DistantLight", "/Sun", intensity=0.9)
    build.set_custom(light, "gl:ambient", Sdf.ValueTypeNames.Color3f, Gf.Vec3f(0, 0, 0))
    messages, warn = log()
    wl.shade_stage(stage, warn=warn)
    assert not any("saturate" in m for m in messages)  # 0.2 x 0.2 + 0.8 x 0.9 = 0.76: nothing clamps
    light.GetAttribute("inputs:intensity").Set(1.5)  # 0.04 + 0.8 x 1.5 = 1.24: every vertex clamps
    messages, warn = log()
    wl.shade_stage(stage, warn=warn)
    saturated = [m for m in messages if "saturate" in m]
    assert len(saturated) == 1 and "/World/Mesh: 6 of 6 lit colours saturate" in saturated[0], messages


# --- per-vertex material colours and emission ----------------------------------------------------

DISPLAY_COLORS = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.5, 0.5, 0.0), (0.0, 0.5, 0.5), (0.25, 0.25, 0.25)]
EMISSION = [(0.5, 0.0, 0.0), (0.0, 0.25, 0.0), (0.0, 0.0, 0.125), (0.9, 0.9, 0.9), (0.0, 0.0, 0.0), (0.1, 0.2, 0.3)]


def _reader(stage, path, varname):
    reader = UsdShade.Shader.Define(stage, path)
    reader.CreateIdAttr("UsdPrimvarReader_float3")
    reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set(varname)
    return reader


def _connect(surface, name, source):
    surface.CreateInput(name, Sdf.ValueTypeNames.Color3f).ConnectToSource(source.ConnectableAPI(), "result")


def _primvar(mesh, name, values):
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(name, Sdf.ValueTypeNames.Color3fArray, UsdGeom.Tokens.vertex).Set(values)


def _primvar_material(stage, build, mesh, *, emission=False):
    _primvar(mesh, "displayColor", DISPLAY_COLORS)
    material = build.preview_material(stage, "/M", roughness=1.0)
    surface = build.surface_shader(material)
    _connect(surface, "diffuseColor", _reader(stage, "/M/Colour", "displayColor"))
    if emission:
        _primvar(mesh, "glow", EMISSION)
        _connect(surface, "emissiveColor", _reader(stage, "/M/Glow", "glow"))
    build.bind(mesh, material)


def _gl_sun(stage, build, rotate_x=0.0):
    light = build.define_light(stage, "DistantLight", "/Sun", intensity=1.0)
    build.set_custom(light, "gl:ambient", Sdf.ValueTypeNames.Color3f, Gf.Vec3f(0, 0, 0))
    UsdGeom.Xformable(light).AddRotateXOp().Set(rotate_x)
    return light


def test_a_primvar_reader_of_display_color_is_lit_as_gl_color_material(stage, build):
    """diffuseColor <- UsdPrimvarReader_float3(displayColor): GL_COLOR_MATERIAL (issue 13 item 8)."""
    mesh = two_sided_quads(stage, build)
    _primvar_material(stage, build, mesh)
    _gl_sun(stage, build)
    (result,) = wl.shade_stage(stage, warn=quiet)
    assert result.interpolation == "vertex"
    # roughness 1: shininess 0, F0 = 0.04 grey (metallic 0, ior 1.5): (n.h)^0 = 1
    material = Material(specular=(0.04, 0.04, 0.04), shininess=0.0)
    vertex_color = np.hstack([DISPLAY_COLORS, np.ones((6, 1))])
    expected = shade_reference(points_of(mesh), QUADS_NORMALS, [Light(position=(0, 0, 1, 0))], material, LightModel(),
                               vertex_color=vertex_color).color
    np.testing.assert_allclose(rgba(result), expected, atol=TOLERANCE)
    np.testing.assert_allclose(result.colors, np.minimum(np.asarray(DISPLAY_COLORS) * 1.2 + 0.04, 1.0), atol=TOLERANCE)


def test_per_vertex_emission_is_added_after_shading_on_both_sides(stage, build):
    """emissiveColor <- a primvar reader: min(lit + e, 1) per vertex, front and back faces alike
    (doubleSided: the back face is lit with negated normals, and still emits)."""
    mesh = build.two_quads(stage)
    UsdGeom.Mesh(mesh).GetSubdivisionSchemeAttr().Set("none")
    UsdGeom.Mesh(mesh).GetDoubleSidedAttr().Set(True)
    # a perspective camera on the -Z side looking towards +Z: both faces turn their back to it
    camera = UsdGeom.Camera.Define(stage, "/Camera")
    camera.AddTranslateOp().Set(Gf.Vec3d(1.0, 0.5, -5.0))
    camera.AddRotateYOp().Set(180.0)
    _primvar_material(stage, build, mesh, emission=True)
    _gl_sun(stage, build)
    (result,) = wl.shade_stage(stage, warn=quiet)
    assert result.interpolation == "faceVarying" and result.colors.shape == (8, 3)
    corners = [0, 1, 4, 3, 1, 2, 5, 4]
    material = Material(specular=(0.04, 0.04, 0.04), shininess=0.0, emission=(0.0, 0.0, 0.0))
    vertex_color = np.hstack([DISPLAY_COLORS, np.ones((6, 1))])[corners]
    view = LightModel(viewer_position=(1.0, 0.5, -5.0), viewer_direction=(0.0, 0.0, -1.0))
    back = shade_reference(points_of(mesh)[corners], np.tile([0.0, 0.0, 1.0], (8, 1)), [Light(position=(0, 0, 1, 0))], material,
                           view, back=True, vertex_color=vertex_color).color
    expected = np.minimum(back[:, :3] + np.asarray(EMISSION)[corners], 1.0)
    np.testing.assert_allclose(result.colors, expected, atol=TOLERANCE)
    assert (np.asarray(EMISSION)[corners] > 0).any() and np.abs(expected - back[:, :3]).max() > 0.1


def _texture_scene(tmp_path, build):
    """Two quads whose diffuseColor is a 2 x 2 texture (raw colour space) read at vertex st."""
    pixels = [[(200, 0, 0), (0, 100, 0)], [(0, 0, 50), (255, 255, 255)]]  # rows top first
    buffer = io.BytesIO()
    Image.fromarray(np.asarray(pixels, dtype=np.uint8)).save(buffer, format="PNG")
    (tmp_path / "t.png").write_bytes(buffer.getvalue())
    stage = Usd.Stage.CreateNew(str(tmp_path / "scene.usda"))
    mesh = two_sided_quads(stage, build)
    st = [(0.25, 0.25), (0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.25, 0.75), (0.75, 0.75)]
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set(st)
    material = build.preview_material(stage, "/M", roughness=1.0)
    reader = UsdShade.Shader.Define(stage, "/M/St")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("st")
    node = UsdShade.Shader.Define(stage, "/M/Texture")
    node.CreateIdAttr("UsdUVTexture")
    node.CreateInput("file", Sdf.ValueTypeNames.Asset).Set("t.png")
    node.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("raw")
    node.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
    build.surface_shader(material).CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(node.ConnectableAPI(), "rgb")
    build.bind(mesh, material)
    _gl_sun(stage, build)
    stage.GetRootLayer().Save()
    texels = np.array([(0, 0, 50), (0, 0, 50), (255, 255, 255), (200, 0, 0), (200, 0, 0), (0, 100, 0)], dtype=float) / 255.0
    return stage, mesh, texels


def test_a_diffuse_texture_colours_the_vertices_and_no_textures_turns_it_off(tmp_path, build):
    stage, mesh, texels = _texture_scene(tmp_path, build)
    material = Material(specular=(0.04, 0.04, 0.04), shininess=0.0)
    sun = [Light(position=(0, 0, 1, 0))]
    (result,) = wl.shade_stage(stage, warn=quiet)
    expected = shade_reference(points_of(mesh), QUADS_NORMALS, sun, material, vertex_color=np.hstack([texels, np.ones((6, 1))])).color
    np.testing.assert_allclose(rgba(result), expected, atol=TOLERANCE)
    messages, warn = log()
    (off,) = wl.shade_stage(stage, textures=False, warn=warn)
    grey = Material(ambient=(0.18,) * 3, diffuse=(0.18,) * 3, specular=(0.04, 0.04, 0.04), shininess=0.0)  # the spec's fallback
    np.testing.assert_allclose(rgba(off), shade_reference(points_of(mesh), QUADS_NORMALS, sun, grey).color, atol=TOLERANCE)
    assert any("textures are off" in m for m in messages)


def test_the_cli_no_textures_flag(tmp_path, build, capsys):
    stage, mesh, texels = _texture_scene(tmp_path, build)
    output = tmp_path / "lit.usda"
    assert main(["shade", str(tmp_path / "scene.usda"), "-o", str(output), "--no-textures"]) == 0
    lit = Usd.Stage.Open(str(output))
    colors = np.array(UsdGeom.PrimvarsAPI(lit.GetPrimAtPath("/World/Mesh")).GetPrimvar("displayColor").Get())
    np.testing.assert_allclose(colors, np.full((6, 3), 0.18 * 0.2 + 0.18 + 0.04), atol=TOLERANCE)
    assert "textures are off" in capsys.readouterr().err


# --- MaterialX -----------------------------------------------------------------------------------


def test_a_materialx_look_warns_once_per_stage_over_frames(tmp_path, build):
    (tmp_path / "look.mtlx").write_text('<?xml version="1.0"?><materialx version="1.38"></materialx>')
    stage = Usd.Stage.CreateNew(str(tmp_path / "scene.usda"))
    two_sided_quads(stage, build)
    for name in ("A", "B"):
        stage.DefinePrim(f"/Looks/{name}").GetReferences().AddReference("./look.mtlx", f"/MaterialX/Materials/{name}")
    _gl_sun(stage, build)
    stage.GetRootLayer().Save()
    messages, warn = log()
    wl.shade_file(tmp_path / "scene.usda", tmp_path / "lit.usda", frames="1:3", warn=warn)
    materialx = [m for m in messages if "MaterialX" in m]
    assert len(materialx) == 1 and "look.mtlx" in materialx[0], messages
