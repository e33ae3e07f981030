"""Production UsdPreviewSurface networks come out as usdview shows them (issue 13): the metallic
workflow, primvar-driven colour, textures sampled per vertex.

Expected numbers are derived by hand from the authored values, texels and Storm's source, cited
per case (OpenUSD pxr/usdImaging/plugin/usdShaders/shaders/previewSurface.glslfx, the
UsdPreviewSurface specification), never by running the mapping.
"""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade

from warp_light.model import Light, LightModel, Material
from warp_light.reference import shade_reference
from warp_light.usd.materials import material_from_usd, materialx_warnings, read_mesh_materials
from warp_light.usd.vertex_material import read_vertex_material

approx = pytest.approx
DEFAULT = Usd.TimeCode.Default()


def mapped(stage, build, **inputs):
    return material_from_usd(build.preview_material(stage, "/M", **inputs), DEFAULT)


# --- B: the metallic workflow ----------------------------------------------------------------


def test_a_metal_has_no_diffuse_and_its_specular_is_its_colour(stage, build):
    """previewSurface.glslfx evaluateLight: "pure metals have no diffuse", d *= 1 - metallic;
    F0 = mix(R^2 c, c, 1) = c = mix(1, diffuseColor, 1) = diffuseColor."""
    gold = mapped(stage, build, diffuseColor=(1.0, 0.766, 0.336), metallic=1.0, roughness=0.5)
    assert gold.diffuse == approx((0.0, 0.0, 0.0, 1.0))
    assert gold.ambient == approx((0.0, 0.0, 0.0, 1.0))
    assert gold.specular == approx((1.0, 0.766, 0.336, 1.0))


def test_partly_metallic_diffuse_ambient_and_f0(stage, build):
    # metallic 0.25, ior 2: R = -1/3, R^2 = 1/9; c = 0.75 + 0.25 d; F0 = c (0.75 / 9 + 0.25)
    diffuse = (0.8, 0.4, 0.2)
    material = mapped(stage, build, diffuseColor=diffuse, metallic=0.25, ior=2.0, opacity=0.5)
    assert material.diffuse == approx((0.6, 0.3, 0.15, 0.5))
    assert material.ambient == approx((0.6, 0.3, 0.15, 1.0))
    expected = tuple((0.75 + 0.25 * d) * (0.75 / 9.0 + 0.25) for d in diffuse)
    assert material.specular[:3] == approx(expected)


def test_dielectric_f0_is_r_squared_grey(stage, build):
    # metallic 0: c = 1, F0 = R^2 = ((1 - 1.5) / 2.5)^2 = 0.04, diffuse untouched
    material = mapped(stage, build, diffuseColor=(0.5, 0.25, 0.125))
    assert material.specular == approx((0.04, 0.04, 0.04, 1.0))
    assert material.diffuse == approx((0.5, 0.25, 0.125, 1.0))


def test_the_specular_workflow_ignores_metallic(stage, build):
    # useSpecularWorkflow = 1: F0 = specularColor and no (1 - metallic) on the diffuse (Storm skips both)
    material = mapped(stage, build, useSpecularWorkflow=1, diffuseColor=(0.5, 0.5, 0.5), specularColor=(0.25, 0.5, 0.75), metallic=1.0)
    assert material.diffuse == approx((0.5, 0.5, 0.5, 1.0))
    assert material.ambient == approx((0.5, 0.5, 0.5, 1.0))
    assert material.specular == approx((0.25, 0.5, 0.75, 1.0))


# --- C and D: inputs from primvar readers and textures, per vertex ----------------------------

# A 2 x 2 RGB image, file rows top first: top row (t = 1) red, green; bottom row (t = 0) blue, white.
TOP_LEFT, TOP_RIGHT, BOTTOM_LEFT, BOTTOM_RIGHT = (200, 0, 0), (0, 100, 0), (0, 0, 50), (255, 255, 255)


def _png(pixels) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(np.asarray(pixels, dtype=np.uint8)).save(buffer, format="PNG")
    return buffer.getvalue()


def _reader(stage, path, kind, varname, fallback=None):
    reader = UsdShade.Shader.Define(stage, path)
    reader.CreateIdAttr(kind)
    reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set(varname)
    if fallback is not None:
        type_name = {"UsdPrimvarReader_float": Sdf.ValueTypeNames.Float, "UsdPrimvarReader_float2": Sdf.ValueTypeNames.Float2,
                     "UsdPrimvarReader_float3": Sdf.ValueTypeNames.Float3}[kind]
        reader.CreateInput("fallback", type_name).Set(fallback)
    return reader


def _connect(surface, name, source, output, type_name=Sdf.ValueTypeNames.Color3f):
    surface_input = surface.GetInput(name) or surface.CreateInput(name, type_name)
    surface_input.ConnectToSource(source.ConnectableAPI(), output)


def _texture(stage, path, file, st_reader=None, **inputs):
    node = UsdShade.Shader.Define(stage, path)
    node.CreateIdAttr("UsdUVTexture")
    node.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(file)
    node.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set(inputs.pop("color_space", "raw"))
    for name, (type_name, value) in inputs.items():
        node.CreateInput(name, type_name).Set(value)
    if st_reader is not None:
        node.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(st_reader.ConnectableAPI(), "result")
    return node


def _set_primvar(mesh_prim, name, type_name, values, interpolation, indices=None):
    primvar = UsdGeom.PrimvarsAPI(mesh_prim).CreatePrimvar(name, type_name, interpolation)
    primvar.Set(values)
    if indices is not None:
        primvar.SetIndices(indices)
    return primvar


def _vertex_material(mesh, warn=None, **options):
    log = [] if warn is None else warn
    materials = read_mesh_materials(mesh, DEFAULT, warn=log.append if isinstance(log, list) else log)
    return read_vertex_material(mesh, DEFAULT, materials, warn=log.append if isinstance(log, list) else log, **options), materials


# two_quads: points (0,0) (1,0) (2,0) (0,1) (1,1) (2,1); faces [0 1 4 3] [1 2 5 4]
DISPLAY_COLORS = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.5, 0.5, 0.0), (0.0, 0.5, 0.5), (0.25, 0.25, 0.25)]


def test_a_primvar_reader_of_display_color_is_gl_color_material(stage, build):
    """The common export: diffuseColor <- UsdPrimvarReader_float3(displayColor). GL_COLOR_MATERIAL
    with AMBIENT_AND_DIFFUSE is exactly a per-vertex diffuse (and ambient) colour."""
    mesh = build.two_quads(stage)
    _set_primvar(mesh, "displayColor", Sdf.ValueTypeNames.Color3fArray, DISPLAY_COLORS, UsdGeom.Tokens.vertex)
    material = build.preview_material(stage, "/M", roughness=1.0)
    _connect(build.surface_shader(material), "diffuseColor", _reader(stage, "/M/Colour", "UsdPrimvarReader_float3", "displayColor"), "result")
    build.bind(mesh, material)
    log: list[str] = []
    vertex, materials = _vertex_material(mesh, log)
    assert log == []  # no "texture" warning any more
    assert vertex.interpolation == "vertex" and vertex.emission is None
    np.testing.assert_allclose(vertex.color, np.hstack([DISPLAY_COLORS, np.ones((6, 1))]), rtol=0, atol=1e-7)
    # lit by GL: a light along the normal, diffuse 1, scene ambient 0.2, specular 0.04 (n.h)^0
    light = Light(position=(0, 0, 1, 0))
    points = np.array(UsdGeom.Mesh(mesh).GetPointsAttr().Get(), dtype=float)
    lit = shade_reference(points, np.tile([0, 0, 1.0], (6, 1)), [light], vertex.materials[0], LightModel(),
                          vertex_color=vertex.color).color
    np.testing.assert_allclose(lit[:, :3], np.minimum(np.asarray(DISPLAY_COLORS) * 1.2 + 0.04, 1.0), atol=1e-6)


def test_a_primvar_reader_in_the_metallic_workflow_scales_by_one_minus_metallic_and_warns(stage, build):
    mesh = build.two_quads(stage)
    _set_primvar(mesh, "displayColor", Sdf.ValueTypeNames.Color3fArray, DISPLAY_COLORS, UsdGeom.Tokens.vertex)
    material = build.preview_material(stage, "/M", metallic=0.75)
    _connect(build.surface_shader(material), "diffuseColor", _reader(stage, "/M/Colour", "UsdPrimvarReader_float3", "displayColor"), "result")
    build.bind(mesh, material)
    log: list[str] = []
    vertex, _ = _vertex_material(mesh, log)
    np.testing.assert_allclose(vertex.color[:, :3], np.asarray(DISPLAY_COLORS) * 0.25, atol=1e-7)
    assert len(log) == 1 and "specular colour depends on per-vertex values" in log[0]


def test_a_missing_primvar_gives_the_readers_fallback_and_uniform_opacity_goes_face_varying(stage, build):
    mesh = build.two_quads(stage)
    _set_primvar(mesh, "displayOpacity", Sdf.ValueTypeNames.FloatArray, [0.25, 0.75], UsdGeom.Tokens.uniform)
    material = build.preview_material(stage, "/M")
    surface = build.surface_shader(material)
    _connect(surface, "diffuseColor", _reader(stage, "/M/Colour", "UsdPrimvarReader_float3", "nowhere", Gf.Vec3f(0.5, 0.25, 1.0)), "result")
    _connect(surface, "opacity", _reader(stage, "/M/Alpha", "UsdPrimvarReader_float", "displayOpacity"), "result", Sdf.ValueTypeNames.Float)
    build.bind(mesh, material)
    vertex, _ = _vertex_material(mesh)
    # uniform values need face corners; points 1 and 4 are shared by faces of different opacity
    assert vertex.interpolation == "faceVarying" and vertex.color.shape == (8, 4)
    np.testing.assert_allclose(vertex.color[:, :3], np.tile([0.5, 0.25, 1.0], (8, 1)), atol=1e-7)
    np.testing.assert_allclose(vertex.color[:, 3], [0.25] * 4 + [0.75] * 4, atol=1e-7)


def _textured_quads(stage, build, tmp_path, st, interpolation, *, name="diffuseColor", output="rgb", indices=None, **texture_inputs):
    tmp_path.mkdir(exist_ok=True)
    (tmp_path / "t.png").write_bytes(_png([[TOP_LEFT, TOP_RIGHT], [BOTTOM_LEFT, BOTTOM_RIGHT]]))
    layer_stage = Usd.Stage.CreateNew(str(tmp_path / "scene.usda"))
    mesh = build.two_quads(layer_stage)
    _set_primvar(mesh, "st", Sdf.ValueTypeNames.TexCoord2fArray, st, interpolation, indices)
    material = build.preview_material(layer_stage, "/M", roughness=1.0)
    reader = _reader(layer_stage, "/M/St", "UsdPrimvarReader_float2", "st")
    node = _texture(layer_stage, "/M/Texture", "t.png", reader, wrapS=(Sdf.ValueTypeNames.Token, "clamp"),
                    wrapT=(Sdf.ValueTypeNames.Token, "clamp"), **texture_inputs)
    type_name = Sdf.ValueTypeNames.Color3f if name.endswith("Color") else Sdf.ValueTypeNames.Float
    _connect(build.surface_shader(material), name, node, output, type_name)
    build.bind(mesh, material)
    return layer_stage, mesh


# st per point at texel centres (0.25 / 0.75) and between them (0.5): bilinear weights 1 or 1/2
VERTEX_ST = [(0.25, 0.25), (0.5, 0.25), (0.75, 0.25), (0.25, 0.75), (0.5, 0.75), (0.75, 0.75)]
TEXEL_AT_POINT = np.array([
    BOTTOM_LEFT, np.add(BOTTOM_LEFT, BOTTOM_RIGHT) / 2, BOTTOM_RIGHT, TOP_LEFT, np.add(TOP_LEFT, TOP_RIGHT) / 2, TOP_RIGHT,
], dtype=float) / 255.0


def test_a_diffuse_texture_is_sampled_at_each_vertexs_st(stage, build, tmp_path):
    kept, mesh = _textured_quads(stage, build, tmp_path, VERTEX_ST, UsdGeom.Tokens.vertex)
    vertex, _ = _vertex_material(mesh)
    assert vertex.interpolation == "vertex"
    np.testing.assert_allclose(vertex.color, np.hstack([TEXEL_AT_POINT, np.ones((6, 1))]), atol=1e-12)
    # the constant material (what a mesh without the per-vertex path gets): the texture's mean
    (material,) = read_mesh_materials(mesh, DEFAULT, warn=lambda m: None).materials
    mean = np.mean([TOP_LEFT, TOP_RIGHT, BOTTOM_LEFT, BOTTOM_RIGHT], axis=0) / 255.0
    assert material.diffuse[:3] == approx(tuple(mean), abs=1e-12)


def test_seamed_face_varying_st_gives_face_varying_colours_and_a_seamless_one_vertex_colours(stage, build, tmp_path):
    corner_points = [0, 1, 4, 3, 1, 2, 5, 4]
    seamless = [VERTEX_ST[point] for point in corner_points]
    kept, mesh = _textured_quads(stage, build, tmp_path, seamless, UsdGeom.Tokens.faceVarying)
    vertex, _ = _vertex_material(mesh)
    assert vertex.interpolation == "vertex"  # every corner of a point has the same st
    np.testing.assert_allclose(vertex.color[:, :3], TEXEL_AT_POINT, atol=1e-12)

    seamed = list(seamless)
    seamed[4] = seamed[7] = (0.75, 0.25)  # the second face's corners at points 1 and 4 move: a seam
    kept, mesh = _textured_quads(Usd.Stage.CreateInMemory(), build, tmp_path / "seamed", seamed, UsdGeom.Tokens.faceVarying)
    vertex, _ = _vertex_material(mesh)
    assert vertex.interpolation == "faceVarying" and vertex.color.shape == (8, 4)
    expected = TEXEL_AT_POINT[corner_points].copy()
    expected[4] = expected[7] = np.asarray(BOTTOM_RIGHT) / 255.0
    np.testing.assert_allclose(vertex.color[:, :3], expected, atol=1e-12)


def test_an_opacity_texture_gives_the_alpha_and_an_indexed_st_is_flattened(stage, build, tmp_path):
    # indexed st: 2 distinct values, corners of the first face at the bottom-left texel, others at the top-right
    kept, mesh = _textured_quads(stage, build, tmp_path, [(0.25, 0.25), (0.75, 0.75)], UsdGeom.Tokens.vertex,
                              name="opacity", output="r", indices=[0, 0, 1, 0, 1, 1])
    vertex, _ = _vertex_material(mesh)
    np.testing.assert_allclose(vertex.color[:, 3], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], atol=1e-12)  # r of blue and green is 0
    kept, mesh = _textured_quads(Usd.Stage.CreateInMemory(), build, tmp_path / "second", [(0.25, 0.75), (0.75, 0.25)], UsdGeom.Tokens.vertex,
                              name="opacity", output="r", indices=[0, 0, 1, 0, 1, 1])
    vertex, _ = _vertex_material(mesh)
    np.testing.assert_allclose(vertex.color[:, 3], [200 / 255, 200 / 255, 1.0, 200 / 255, 1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(vertex.color[:, :3], np.full((6, 3), 0.18), atol=1e-7)  # the spec's diffuseColor


def test_a_transform2d_between_the_reader_and_the_texture_moves_st(stage, build, tmp_path):
    """UsdTransform2d (UsdPreviewSurface spec): st x scale, rotated counter-clockwise, translated."""
    kept, mesh = _textured_quads(stage, build, tmp_path, [(0.0, 0.0)] * 6, UsdGeom.Tokens.vertex)
    layer_stage = mesh.GetStage()
    transform = UsdShade.Shader.Define(layer_stage, "/M/Transform")
    transform.CreateIdAttr("UsdTransform2d")
    transform.CreateInput("in", Sdf.ValueTypeNames.Float2).ConnectToSource(
        UsdShade.Shader(layer_stage.GetPrimAtPath("/M/St")).ConnectableAPI(), "result")
    transform.CreateInput("scale", Sdf.ValueTypeNames.Float2).Set((2.0, 2.0))
    transform.CreateInput("rotation", Sdf.ValueTypeNames.Float).Set(90.0)
    transform.CreateInput("translation", Sdf.ValueTypeNames.Float2).Set((0.25, 0.75))
    UsdShade.Shader(layer_stage.GetPrimAtPath("/M/Texture")).GetInput("st").ConnectToSource(transform.ConnectableAPI(), "result")
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    st.Set([(0.0, 0.0), (0.25, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)])
    vertex, _ = _vertex_material(mesh)
    # (0, 0) -> (0.25, 0.75): top left; (0.25, 0) x 2 = (0.5, 0), rotated 90 = (0, 0.5), + t = (0.25, 1.25): clamped top left
    np.testing.assert_allclose(vertex.color[0, :3], np.asarray(TOP_LEFT) / 255.0, atol=1e-12)
    np.testing.assert_allclose(vertex.color[1, :3], np.asarray(TOP_LEFT) / 255.0, atol=1e-12)
    st.Set([(0.25, 0.0)] + [(0.0, -0.125)] * 5)  # (0, -0.25) rotated 90 = (0.25, 0) + t = (0.5, 0.75)
    vertex, _ = _vertex_material(mesh)
    np.testing.assert_allclose(vertex.color[1, :3], (np.asarray(TOP_LEFT) + TOP_RIGHT) / 2 / 255.0, atol=1e-12)


def test_a_per_vertex_emission_added_after_shading_is_gls_clamped_sum(stage, build, tmp_path):
    """GL: c = min(e + rest, 1). With e >= 0 and rest >= 0, min(min(rest, 1) + e, 1) == min(rest + e, 1),
    so shading without emission and adding the per-vertex emission on the host is exact."""
    kept, mesh = _textured_quads(stage, build, tmp_path, VERTEX_ST, UsdGeom.Tokens.vertex, name="emissiveColor")
    vertex, _ = _vertex_material(mesh)
    np.testing.assert_allclose(vertex.emission, TEXEL_AT_POINT, atol=1e-12)
    (material,) = vertex.materials
    assert material.emission == (0.0, 0.0, 0.0, 1.0)
    assert vertex.color[:, :3] == approx(np.full((6, 3), 0.18))
    points = np.array(UsdGeom.Mesh(mesh).GetPointsAttr().Get(), dtype=float)
    normals = np.tile([0, 0, 1.0], (6, 1))
    light = Light(position=(0.3, 0.2, 1.0, 0.0), diffuse=(3.0, 3.0, 3.0, 1.0))  # saturates some channels
    without = shade_reference(points, normals, [light], material, vertex_color=vertex.color).color
    host_sum = np.minimum(without[:, :3] + vertex.emission, 1.0)
    for row in range(6):  # GL with each vertex's own emission
        own = material.replace(emission=(*vertex.emission[row], 1.0))
        exact = shade_reference(points[row:row + 1], normals[row:row + 1], [light], own, vertex_color=vertex.color[row:row + 1]).color
        np.testing.assert_allclose(host_sum[row], exact[0, :3], atol=1e-15)


def test_a_specular_texture_takes_its_mean_with_a_warning(stage, build, tmp_path):
    kept, mesh = _textured_quads(stage, build, tmp_path, VERTEX_ST, UsdGeom.Tokens.vertex, name="specularColor")
    UsdShade.Shader(mesh.GetStage().GetPrimAtPath("/M/Surface")).CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
    log: list[str] = []
    vertex, materials = _vertex_material(mesh, log)
    assert vertex is None  # nothing per vertex
    mean = np.mean([TOP_LEFT, TOP_RIGHT, BOTTOM_LEFT, BOTTOM_RIGHT], axis=0) / 255.0
    assert materials.materials[0].specular[:3] == approx(tuple(mean), abs=1e-12)
    assert len(log) == 1 and "inputs:specularColor from /M/Texture cannot vary per vertex in GL: the texture's mean" in log[0]


def test_no_textures_turns_sampling_off_but_keeps_primvar_readers(stage, build, tmp_path):
    kept, mesh = _textured_quads(stage, build, tmp_path, VERTEX_ST, UsdGeom.Tokens.vertex)
    vertex, _ = _vertex_material(mesh, use_textures=False)
    assert vertex is None
    log: list[str] = []
    assert material_from_usd(mesh.GetStage().GetPrimAtPath("/M"), DEFAULT, log.append, use_textures=False).diffuse[:3] == approx((0.18,) * 3)
    assert log == ["/M: inputs:diffuseColor: textures are off: its authored or fallback value"]


def test_an_undecodable_texture_warns_once_and_gives_its_fallback(stage, build, tmp_path):
    kept, mesh = _textured_quads(stage, build, tmp_path, VERTEX_ST, UsdGeom.Tokens.vertex,
                              fallback=(Sdf.ValueTypeNames.Float4, (0.5, 0.25, 0.125, 1.0)))
    (tmp_path / "t.png").write_bytes(b"\x76\x2f\x31\x01 an OpenEXR header, or anything Pillow cannot read")
    # nothing decoded outlives a run (textures.ImageStore): the rewritten file is read again
    log: list[str] = []
    vertex, _ = _vertex_material(mesh, log)
    np.testing.assert_allclose(vertex.color[:, :3], np.tile([0.5, 0.25, 0.125], (6, 1)), atol=1e-7)
    undecodable = [message for message in log if "t.png" in message]
    assert len(undecodable) == 1
    assert undecodable[0] == ("/M/Texture: texture 't.png' cannot decode the image (Pillow cannot identify its format); "
                              "using its fallback [0.5, 0.25, 0.125, 1.0]")


def test_a_gl_diffuse_override_wins_over_the_texture(stage, build, tmp_path):
    kept, mesh = _textured_quads(stage, build, tmp_path, VERTEX_ST, UsdGeom.Tokens.vertex)
    build.set_custom(mesh.GetStage().GetPrimAtPath("/M"), "gl:diffuse", Sdf.ValueTypeNames.Color3f, Gf.Vec3f(0.5, 0.5, 0.5))
    vertex, materials = _vertex_material(mesh)
    assert vertex is None and materials.materials[0].diffuse[:3] == (0.5, 0.5, 0.5)


def test_subsets_mix_a_textured_material_with_a_constant_one_per_face(stage, build, tmp_path):
    kept, mesh = _textured_quads(stage, build, tmp_path, VERTEX_ST, UsdGeom.Tokens.vertex)
    layer_stage = mesh.GetStage()
    plain = build.preview_material(layer_stage, "/Plain", diffuseColor=(0.5, 0.25, 0.125), opacity=0.5)
    subset = UsdShade.MaterialBindingAPI(mesh).CreateMaterialBindSubset("right", [1])
    build.bind(subset.GetPrim(), plain)
    vertex, materials = _vertex_material(mesh)
    assert len(materials.materials) == 2 and vertex.interpolation == "faceVarying"
    corner_points = [0, 1, 4, 3]
    np.testing.assert_allclose(vertex.color[:4, :3], TEXEL_AT_POINT[corner_points], atol=1e-12)
    np.testing.assert_allclose(vertex.color[4:], np.tile([0.5, 0.25, 0.125, 0.5], (4, 1)), atol=1e-7)


def test_a_mesh_without_a_bound_material_keeps_its_display_colour_path(stage, build):
    mesh = build.two_quads(stage)
    _set_primvar(mesh, "displayColor", Sdf.ValueTypeNames.Color3fArray, DISPLAY_COLORS, UsdGeom.Tokens.vertex)
    vertex, materials = _vertex_material(mesh)
    assert vertex is None and materials.vertex_color is not None and materials.materials == [Material()]


def test_a_materialx_look_usd_core_cannot_load_warns_naming_the_file(tmp_path):
    (tmp_path / "chess.mtlx").write_text('<?xml version="1.0"?><materialx version="1.38"></materialx>')
    stage = Usd.Stage.CreateNew(str(tmp_path / "scene.usda"))
    for name in ("King", "Queen"):
        stage.DefinePrim(f"/Looks/{name}").GetReferences().AddReference("./chess.mtlx", f"/MaterialX/Materials/{name}")
    messages = materialx_warnings(stage)
    assert len(messages) == 1  # once per file
    assert messages[0].startswith(f"{tmp_path / 'chess.mtlx'}: a MaterialX look that cannot be loaded (referenced by /Looks/")
    assert "GL's default material" in messages[0]
    assert materialx_warnings(Usd.Stage.CreateInMemory()) == []
