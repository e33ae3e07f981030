"""shade --preview-material: the unlit preview material wins every binding and reads the lit primvar.

The stage written here binds materials in every way that could beat a plain direct binding
on a mesh: GeomSubsets with their own materials, an ancestor bound strongerThanDescendants,
preview- and full-purpose bindings, a mesh inside an instance and one inside a reference
with its own binding, and a translucent unbound mesh. The expectations are enumerated from
the composed stage independently of the code under test (every Mesh, every materialBind
GeomSubset) and resolved with UsdShade's own ComputeBoundMaterial.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, UsdValidation

import warp_light as wl
from warp_light.cli import main as cli_main
from warp_light.usd import author

SCOPE = "/World/WarpLightPreview"
OPAQUE = f"{SCOPE}/Unlit"
TRANSLUCENT = f"{SCOPE}/UnlitTranslucent"
PURPOSES = ("", "preview", "full")


# ------------------------------------------------------------------------------------------
# The input stage


def strip(stage, path, x, faces=1):
    """``faces`` unit quads side by side along +X from (x, 0, 0), facing +Z."""
    points = [(x + i, y, 0.0) for i in range(faces + 1) for y in (0.0, 1.0)]
    indices = [index for face in range(faces) for index in (2 * face, 2 * face + 2, 2 * face + 3, 2 * face + 1)]
    return author.define_mesh(stage, path, points, [4] * faces, indices, subdivision_scheme="none")


def surface_material(stage, path, diffuse):
    return author.define_preview_material(stage, path, {"diffuseColor": diffuse})


def write_asset(path):
    stage = author.create_stage(path, up_axis=UsdGeom.Tokens.y, meters_per_unit=1.0, default_prim="/Asset")
    author.bind_material(strip(stage, "/Asset/Body", 0.0), surface_material(stage, "/Asset/Looks/AssetRed", (0.9, 0.1, 0.1)))
    stage.GetRootLayer().Save()


def write_scene(directory, *, collision=False, self_collection=False):
    """The input (see the module docstring); returns its path."""
    write_asset(directory / "asset.usda")
    stage = author.create_stage(directory / "scene.usda", up_axis=UsdGeom.Tokens.y, meters_per_unit=1.0, default_prim="/World")
    red = surface_material(stage, "/World/Looks/Red", (0.8, 0.1, 0.1))
    green = surface_material(stage, "/World/Looks/Green", (0.1, 0.8, 0.1))
    blue = surface_material(stage, "/World/Looks/Blue", (0.1, 0.1, 0.8))

    plain = strip(stage, "/World/Plain", 0.0, faces=2)
    author.bind_material(plain, red)
    author.bind_material(plain, blue, purpose=UsdShade.Tokens.full)
    for name, faces, material in (("Left", [0], blue), ("Right", [1], green)):
        author.define_material_subset(plain, name, faces, material)
    author.set_material_subsets_family(plain, UsdGeom.Tokens.partition)
    if self_collection:  # a collection binding on the mesh itself beats any direct binding there
        collection = Usd.CollectionAPI.Apply(plain.GetPrim(), "own")
        collection.IncludePath(plain.GetPath())
        UsdShade.MaterialBindingAPI(plain.GetPrim()).Bind(collection, green, "ownBinding")

    strong = UsdGeom.Xform.Define(stage, "/World/Strong")
    author.bind_material(strong, green, strength=UsdShade.Tokens.strongerThanDescendants)
    author.bind_material(strip(stage, "/World/Strong/Q", 3.0), red)

    previewed = UsdGeom.Xform.Define(stage, "/World/Previewed")
    author.bind_material(previewed, blue, purpose=UsdShade.Tokens.preview)
    author.bind_material(strip(stage, "/World/Previewed/Q", 5.0), red)

    proto = stage.DefinePrim("/Proto", "Xform")
    proto.SetSpecifier(Sdf.SpecifierClass)
    author.bind_material(strip(stage, "/Proto/Q", 7.0), red)
    instance = UsdGeom.Xform.Define(stage, "/World/Instance").GetPrim()
    instance.GetInherits().AddInherit("/Proto")
    instance.SetInstanceable(True)

    referenced = stage.DefinePrim("/World/Ref")
    referenced.GetReferences().AddReference("./asset.usda")

    glass = strip(stage, "/World/Glass", 9.0)
    glass.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set([Gf.Vec3f(0.2, 0.4, 0.6)])
    glass.CreateDisplayOpacityPrimvar(UsdGeom.Tokens.constant).Set([0.5])

    if collision:
        UsdGeom.Scope.Define(stage, SCOPE)
    author.define_light(stage, "/World/Sun", "DistantLight", intensity=1.0)
    stage.GetRootLayer().Save()
    return directory / "scene.usda"


# ------------------------------------------------------------------------------------------
# Independent enumeration and checks


def bindable_prims(stage):
    """Every Mesh and every materialBind GeomSubset of the composed stage (instance proxies too)."""
    found = []
    for prim in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()):
        if prim.IsA(UsdGeom.Mesh) and not prim.GetPath().HasPrefix("/Proto"):
            found.append(prim)
            found += [subset.GetPrim() for subset in UsdGeom.Subset.GetGeomSubsets(UsdGeom.Imageable(prim), UsdGeom.Tokens.face, "materialBind")]
    return found


def bound_material(prim, purpose=""):
    material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(purpose)
    return str(material.GetPath()) if material else None


def validation_errors(path) -> set:
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(str(path)))
    return {(error.GetName(), error.GetMessage()) for error in errors if error.GetType() == UsdValidation.ValidationErrorType.Error}


def digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def mesh_of(prim):
    return prim if prim.IsA(UsdGeom.Mesh) else prim.GetParent()


def surface_of(material_path, stage):
    material = UsdShade.Material(stage.GetPrimAtPath(material_path))
    shader = material.ComputeSurfaceSource()[0]
    assert shader.GetIdAttr().Get() == "UsdPreviewSurface"
    return shader


def reader_of(shader, input_name):
    """(the connected reader shader's id, its varname), or None when the input is not connected."""
    if not shader.GetPrim().HasAttribute(f"inputs:{input_name}"):
        return None
    connection = shader.GetInput(input_name)
    if not connection.HasConnectedSource():
        return None
    source = connection.GetConnectedSource()[0]
    reader = UsdShade.Shader(source.GetPrim())
    return reader.GetIdAttr().Get(), reader.GetInput("varname").Get()


@pytest.fixture
def scene(tmp_path):
    return write_scene(tmp_path)


# ------------------------------------------------------------------------------------------
# Tests


def test_the_input_binds_other_materials_everywhere(scene):
    # The precondition that makes the next tests meaningful: no prim already shows displayColor.
    stage = Usd.Stage.Open(str(scene))
    expected = {
        "/World/Plain": "/World/Looks/Red", "/World/Plain/Left": "/World/Looks/Blue", "/World/Plain/Right": "/World/Looks/Green",
        "/World/Strong/Q": "/World/Looks/Green", "/World/Instance/Q": "/World/Looks/Red", "/World/Ref/Body": "/World/Ref/Looks/AssetRed",
        "/World/Glass": None, "/World/Previewed/Q": "/World/Looks/Red",
    }
    assert {str(prim.GetPath()): bound_material(prim) for prim in bindable_prims(stage)} == expected
    assert bound_material(stage.GetPrimAtPath("/World/Previewed/Q"), "preview") == "/World/Looks/Blue"
    assert bound_material(stage.GetPrimAtPath("/World/Plain"), "full") == "/World/Looks/Blue"


@pytest.mark.parametrize("flatten", [False, True])
def test_every_mesh_and_subset_resolves_to_the_preview_material_for_every_purpose(scene, tmp_path, flatten):
    before = {path: digest(path) for path in (scene, tmp_path / "asset.usda")}
    output = tmp_path / ("flat.usda" if flatten else "scene.lit.usda")
    wl.shade_file(scene, output, preview_material=True, flatten=flatten, warn=lambda message: None)

    assert {path: digest(path) for path in before} == before  # the input is never modified
    lit = Usd.Stage.Open(str(output))
    prims = bindable_prims(lit)
    assert len(prims) == 8
    opacity = np.array(lit.GetPrimAtPath("/World/Glass").GetAttribute("primvars:displayOpacity").Get())
    assert np.all(opacity < 1.0)  # the translucent case is exercised
    for prim in prims:
        expected = TRANSLUCENT if mesh_of(prim).GetPath() == "/World/Glass" else OPAQUE
        for purpose in PURPOSES:
            assert bound_material(prim, purpose) == expected, (prim.GetPath(), purpose)
    if flatten:
        assert not Sdf.Layer.FindOrOpen(str(output)).subLayerPaths
    # The input, opened alone, still resolves its own materials.
    assert bound_material(Usd.Stage.Open(str(scene)).GetPrimAtPath("/World/Plain/Left")) == "/World/Looks/Blue"


@pytest.mark.parametrize("flatten", [False, True])
def test_output_passes_usd_validation_with_no_new_error(scene, tmp_path, flatten):
    output = tmp_path / ("flat.usda" if flatten else "scene.lit.usda")
    wl.shade_file(scene, output, preview_material=True, flatten=flatten, warn=lambda message: None)
    assert validation_errors(output) <= validation_errors(scene)


def test_shader_network_is_unlit_and_reads_the_written_primvars(scene, tmp_path):
    output = tmp_path / "scene.lit.usda"
    wl.shade_file(scene, output, preview_material=True, warn=lambda message: None)
    lit = Usd.Stage.Open(str(output))
    for material_path, opacity_reader in ((OPAQUE, None), (TRANSLUCENT, ("UsdPrimvarReader_float", "displayOpacity"))):
        surface = surface_of(material_path, lit)
        values = {name: surface.GetInput(name).Get() for name in ("diffuseColor", "specularColor", "useSpecularWorkflow", "roughness", "metallic", "occlusion")}
        assert values == {"diffuseColor": Gf.Vec3f(0, 0, 0), "specularColor": Gf.Vec3f(0, 0, 0), "useSpecularWorkflow": 1,
                          "roughness": 1.0, "metallic": 0.0, "occlusion": 0.0}
        assert reader_of(surface, "emissiveColor") == ("UsdPrimvarReader_float3", "warpLightPreviewDisplayColor")
        assert reader_of(surface, "opacity") == opacity_reader
    # displayColor keeps GL's numbers (as written without the option); the primvar the reader
    # names holds them sRGB-decoded, with the same interpolation.
    plain = tmp_path / "plain.lit.usda"
    wl.shade_file(scene, plain, warn=lambda message: None)
    reference = Usd.Stage.Open(str(plain))
    for prim in bindable_prims(lit):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor")
        expected = reference.GetPrimAtPath(prim.GetPath()).GetAttribute("primvars:displayColor").Get()
        assert primvar.HasAuthoredValue() and np.array_equal(np.array(primvar.Get()), np.array(expected)), prim.GetPath()
        decoded = UsdGeom.PrimvarsAPI(prim).GetPrimvar("warpLightPreviewDisplayColor")
        assert decoded.GetInterpolation() == primvar.GetInterpolation()
        np.testing.assert_allclose(hydra_float_to_srgb(np.array(decoded.Get(), dtype=np.float64)), np.array(expected), atol=2e-6)


def hydra_float_to_srgb(value):
    """Hydra's colour-correction pass, usdview's default (Display > Color Management > sRGB):
    FloatToSRGB of pxr/imaging/hdx/shaders/colorCorrection.glslfx, written out as it is there:
    mix(v * 12.92, 1.055 * pow(v, 1 / 2.4) - 0.055, step(0.0031308, v))."""
    step = (value >= 0.0031308).astype(np.float64)
    return value * 12.92 * (1.0 - step) + (1.055 * np.power(value, 1.0 / 2.4) - 0.055) * step


def test_the_decoded_colour_round_trips_through_hydras_srgb_pass():
    """usdview's default view shows GL's framebuffer values: FloatToSRGB(decode(g)) = g for every
    8-bit level, across the knee of the sRGB curve (0.0031308 linear, 0.0404 encoded), at 0 and 1,
    stored in float32 as the primvar is (Storm's float16 colour buffer rounds by 2^-11 more)."""
    from warp_light.usd.preview_material import srgb_decode

    knee = 12.92 * 0.0031308
    gl = np.concatenate([np.arange(256) / 255.0, [0.0, knee - 1e-6, knee, knee + 1e-6, 0.5, 1.0]])
    decoded = srgb_decode(gl).astype(np.float32).astype(np.float64)
    np.testing.assert_allclose(hydra_float_to_srgb(decoded), gl, atol=2e-6, rtol=0)
    assert np.all(np.round(hydra_float_to_srgb(decoded) * 255) == np.round(gl * 255))  # the same 8-bit pixels
    assert srgb_decode(np.array([0.5]))[0] == pytest.approx(0.214041, abs=1e-6)  # ((0.5 + 0.055) / 1.055)^2.4
    # without the decode, usdview would show 0.5 as FloatToSRGB(0.5) = 0.7354 (188/255)
    assert hydra_float_to_srgb(np.array([0.5]))[0] == pytest.approx(0.735357, abs=1e-6)


def test_without_the_option_nothing_is_bound(scene, tmp_path):
    output = tmp_path / "scene.lit.usda"
    wl.shade_file(scene, output, warn=lambda message: None)
    lit = Usd.Stage.Open(str(output))
    assert not lit.GetPrimAtPath(SCOPE)
    assert bound_material(lit.GetPrimAtPath("/World/Plain/Left")) == "/World/Looks/Blue"


def test_cli_primvar_name_reaches_the_readers(scene, tmp_path):
    output = tmp_path / "named.lit.usda"
    assert cli_main(["shade", str(scene), "-o", str(output), "--preview-material", "--primvar", "litColor"]) == 0
    lit = Usd.Stage.Open(str(output))
    assert reader_of(surface_of(OPAQUE, lit), "emissiveColor") == ("UsdPrimvarReader_float3", "warpLightPreviewLitColor")
    assert reader_of(surface_of(TRANSLUCENT, lit), "opacity") == ("UsdPrimvarReader_float", "litOpacity")
    glass = UsdGeom.PrimvarsAPI(lit.GetPrimAtPath("/World/Glass"))
    assert glass.GetPrimvar("litColor").HasAuthoredValue() and glass.GetPrimvar("litOpacity").HasAuthoredValue()
    assert glass.GetPrimvar("warpLightPreviewLitColor").HasAuthoredValue()
    assert bound_material(lit.GetPrimAtPath("/World/Plain/Right"), "preview") == OPAQUE


def test_scope_name_never_collides_with_the_input(tmp_path):
    scene = write_scene(tmp_path, collision=True)
    output = tmp_path / "scene.lit.usda"
    wl.shade_file(scene, output, preview_material=True, warn=lambda message: None)
    lit = Usd.Stage.Open(str(output))
    assert not lit.GetPrimAtPath(SCOPE).GetChildren()  # the input's own prim is left alone
    assert bound_material(lit.GetPrimAtPath("/World/Plain"), "preview") == f"{SCOPE}1/Unlit"


def test_stage_without_default_prim_gets_a_root_scope(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "bare.usda"))
    strip(stage, "/Q", 0.0)
    stage.GetRootLayer().Save()
    output = tmp_path / "bare.lit.usda"
    wl.shade_file(tmp_path / "bare.usda", output, preview_material=True, warn=lambda message: None)
    assert bound_material(Usd.Stage.Open(str(output)).GetPrimAtPath("/Q"), "preview") == "/WarpLightPreview/Unlit"


def test_a_binding_that_still_wins_is_reported(tmp_path):
    scene = write_scene(tmp_path, self_collection=True)
    messages = []
    wl.shade_file(scene, tmp_path / "scene.lit.usda", preview_material=True, warn=messages.append)
    reported = [message for message in messages if message.startswith("preview material:")]
    # The all-purpose collection binding authored on /World/Plain itself beats a direct binding
    # there, for the mesh and its two subsets; the preview and full purposes are bound
    # purpose-specifically (the input uses them), which wins over it; nothing else is reported.
    assert len(reported) == 3 and all("all-purpose binding resolves to /World/Looks/Green" in message for message in reported)
    assert {message.split(":")[1].strip() for message in reported} == {"/World/Plain", "/World/Plain/Left", "/World/Plain/Right"}


def test_the_cli_reports_it_on_one_line(tmp_path, capsys):
    scene = write_scene(tmp_path, self_collection=True)
    assert cli_main(["shade", str(scene), "-o", str(tmp_path / "scene.lit.usda"), "--preview-material"]) == 0
    lines = [line for line in capsys.readouterr().err.splitlines() if "preview material" in line]
    assert lines and all(line.startswith("warp-light: warning: preview material: /World/Plain") for line in lines)


# ------------------------------------------------------------------------------------------
# Why occlusion is 0: Storm's UsdPreviewSurface, as its shader computes it (re-derived here from
# pxr/usdImaging/plugin/usdShaders/shaders/previewSurface.glslfx: Schlick Fresnel with F90 = 1 in
# the specular workflow, GGX-like D and G, a dome-light split-sum term with a bias that no F0
# removes, everything but the emissive colour scaled by occlusion).


def storm_light_added(inputs, n_dot_l, n_dot_e, n_dot_h, e_dot_h, dome_bias):
    """Light Storm adds to the emissive colour (per channel, one light plus a dome), float64."""
    diffuse, specular = np.array(inputs["diffuseColor"], float), np.array(inputs["specularColor"], float)
    roughness, occlusion = max(0.001, inputs["roughness"]), inputs["occlusion"]
    fresnel = (1.0 - e_dot_h) ** 5
    if inputs["useSpecularWorkflow"] == 1:
        f0, f90 = specular, np.ones(3)
    else:
        f0 = f90 = diffuse * inputs["metallic"] + (1.0 - inputs["metallic"])  # (metallic workflow, unused here)
    f = f0 + (f90 - f0) * fresnel
    alpha2 = (roughness * roughness) ** 2
    distribution = (alpha2 + 0.001) / (np.pi * ((n_dot_h ** 2) * (alpha2 - 1.0) + 1.0) ** 2)
    k = roughness * roughness / 2
    geometric = n_dot_e / (n_dot_e * (1 - k) + k) * n_dot_l / (n_dot_l * (1 - k) + k)
    direct_specular = f * geometric * distribution / (4 * n_dot_l * n_dot_e + 0.001)
    direct_diffuse = diffuse / np.pi * (1.0 - f)
    direct = occlusion * n_dot_l * (direct_diffuse + direct_specular)
    indirect = occlusion * (direct_diffuse * np.pi + (f * 0.5 + dome_bias))  # unit dome irradiance and prefilter
    return direct + indirect


def test_storm_adds_no_light_to_the_preview_surface_and_would_without_occlusion(scene, tmp_path):
    output = tmp_path / "scene.lit.usda"
    wl.shade_file(scene, output, preview_material=True, warn=lambda message: None)
    lit = Usd.Stage.Open(str(output))  # kept: the shader schema needs its stage alive
    surface = surface_of(OPAQUE, lit)
    inputs = {name: surface.GetInput(name).Get() for name in
              ("diffuseColor", "specularColor", "useSpecularWorkflow", "roughness", "metallic", "occlusion")}
    rng = np.random.default_rng(8)
    grazing = dict(n_dot_l=0.6, n_dot_e=0.05, n_dot_h=0.3, e_dot_h=0.02, dome_bias=0.04)
    for _ in range(50):
        angles = dict(zip(("n_dot_l", "n_dot_e", "n_dot_h", "e_dot_h"), rng.uniform(0.01, 1.0, 4)))
        assert np.all(storm_light_added(inputs, **angles, dome_bias=rng.uniform(0, 0.1)) == 0.0)
    assert np.all(storm_light_added(inputs, **grazing) == 0.0)
    # A black specularColor alone still reflects light at grazing angles: occlusion 0 is needed.
    assert np.all(storm_light_added(dict(inputs, occlusion=1.0), **grazing) > 0.01)
