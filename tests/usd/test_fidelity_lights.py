"""Production UsdLux lights come out as usdview shows them (issue 13): falloff per light, Storm's
Lambert 1/pi, brightness warnings, ShapingAPI on one-sided emitters, DomeLight.

Expected numbers are derived by hand from the authored values and from Storm's source, cited
per case (OpenUSD: pxr/imaging/hdSt/light.cpp, pxr/imaging/hdSt/shaders/simpleLighting.glslfx,
pxr/usdImaging/plugin/usdShaders/shaders/previewSurface.glslfx), never by running the mapping.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

from warp_light.model import LightModel, Material
from warp_light.reference import shade_reference
from warp_light.usd.lights import clamp_warning, light_falloff, read_lights, read_scene_ambient
from warp_light.usd.materials import material_from_usd, read_light_model_settings

approx = pytest.approx
DEFAULT = Usd.TimeCode.Default()


def lights_of(stage, warn=None, **options):
    kwargs = {} if warn is None else {"warn": warn}
    return {light.path: light.light for light in read_lights(stage, DEFAULT, UsdGeom.XformCache(), **options, **kwargs)}


# --- A: the falloff is chosen per light ------------------------------------------------------


def test_a_light_with_gl_attributes_keeps_gl_and_every_other_gets_storms_approximation(stage, build):
    gl = build.define_light(stage, "RectLight", "/GL", intensity=0.5, width=2.0, height=3.0)
    build.set_custom(gl, "gl:attenuation", Sdf.ValueTypeNames.Float3, Gf.Vec3f(1.0, 0.5, 0.0))
    ambient_only = build.define_light(stage, "SphereLight", "/GLAmbient", intensity=0.25)
    build.set_custom(ambient_only, "gl:ambient", Sdf.ValueTypeNames.Color3f, Gf.Vec3f(0.1, 0.1, 0.1))
    build.define_light(stage, "RectLight", "/Physical", intensity=10.0, width=2.0, height=3.0)
    build.define_light(stage, "DistantLight", "/Sun", intensity=3.0, angle=120.0)
    lights = lights_of(stage)
    assert light_falloff(gl) == "gl" and light_falloff(ambient_only) == "gl"
    assert light_falloff(stage.GetPrimAtPath("/Physical")) == "physical"
    # GL: the colour as authored, gl:attenuation, or GL's (1, 0, 0) where it authors another gl:*
    assert lights["/GL"].diffuse == approx((0.5, 0.5, 0.5, 1.0)) and lights["/GL"].attenuation == (1.0, 0.5, 0.0)
    assert lights["/GLAmbient"].diffuse == approx((0.25,) * 3 + (1.0,)) and lights["/GLAmbient"].attenuation == (1.0, 0.0, 0.0)
    # Storm (hdSt/light.cpp _ApproximateAreaLight): intensity x width x height, attenuation (0, 0, 1);
    # the diffuse colour / pi (Storm's Lambert term)
    assert lights["/Physical"].diffuse == approx((60.0 / math.pi,) * 3 + (1.0,))
    assert lights["/Physical"].specular == approx((60.0,) * 3 + (1.0,))
    assert lights["/Physical"].attenuation == (0.0, 0.0, 1.0)
    # a distant light x its solid angle, 2 pi (1 - cos 60) = pi sr, then / pi
    assert lights["/Sun"].diffuse == approx((3.0,) * 3 + (1.0,)) and not lights["/Sun"].has_attenuation


def test_the_override_forces_one_mode_for_every_light(stage, build):
    gl = build.define_light(stage, "SphereLight", "/GL", intensity=2.0, radius=1.0)
    build.set_custom(gl, "gl:attenuation", Sdf.ValueTypeNames.Float3, Gf.Vec3f(0.0, 1.0, 0.0))
    build.define_light(stage, "SphereLight", "/Physical", intensity=2.0, radius=1.0)
    forced_gl = lights_of(stage, falloff="gl", warn=lambda message: None)
    assert forced_gl["/Physical"].diffuse == approx((2.0,) * 3 + (1.0,)) and forced_gl["/Physical"].attenuation == (1.0, 0.0, 0.0)
    forced_physical = lights_of(stage, falloff="physical")
    for path in ("/GL", "/Physical"):  # pi r^2 = pi, / pi for the diffuse colour
        assert forced_physical[path].diffuse == approx((2.0,) * 3 + (1.0,))
        assert forced_physical[path].specular == approx((2.0 * math.pi,) * 3 + (1.0,))
        assert forced_physical[path].attenuation == (0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="falloff"):
        lights_of(stage, falloff="storm")


def test_the_layer_can_force_the_falloff(stage):
    stage.GetRootLayer().customLayerData = {"warpLight": {"falloff": "gl"}}
    assert read_light_model_settings(stage) == {"falloff": "gl"}
    stage.GetRootLayer().customLayerData = {"warpLight": {"falloff": "physical", "localViewer": True}}
    assert read_light_model_settings(stage) == {"falloff": "physical", "local_viewer": True}
    stage.GetRootLayer().customLayerData = {"warpLight": {"falloff": "inverse"}}
    with pytest.raises(ValueError, match=r"warpLight.*falloff.*'inverse'"):
        read_light_model_settings(stage)


def test_a_preview_surface_under_a_physical_light_gets_storms_lambert_brightness(stage, build):
    """previewSurface.glslfx, evaluateLight: d = diffuseColor x evaluateDirectDiffuse() = diffuseColor / PI,
    diffuse = NdotL x d x lightDiffuseIrradiance, with the irradiance intensity x area / distance^2
    (hdSt/light.cpp, simpleLighting.glslfx lightDistanceAttenuation). Storm also scales d by
    (1 - F), the Fresnel reflectance (0.04 at normal incidence for ior 1.5), which GL has no term
    for; the check is on the Lambert part. Scene ambient 0 and specular 0 leave the diffuse alone."""
    material = material_from_usd(build.preview_material(stage, "/M", diffuseColor=(0.5, 0.25, 0.125), ior=1.0), DEFAULT)
    build.define_light(stage, "SphereLight", "/Bulb", intensity=8.0, radius=0.5)
    UsdGeom.Xformable(stage.GetPrimAtPath("/Bulb")).AddTranslateOp().Set((0.0, 0.0, 2.0))
    (light,) = lights_of(stage).values()
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    lit = shade_reference(points, np.tile([0.0, 0.0, 1.0], (2, 1)), [light], material, LightModel(ambient=(0, 0, 0, 1))).color
    area = math.pi * 0.25
    for point, colour in zip(points, lit):
        to_light = np.array([0.0, 0.0, 2.0]) - point
        distance = np.linalg.norm(to_light)
        n_dot_l = to_light[2] / distance
        storm = np.array([0.5, 0.25, 0.125]) / math.pi * n_dot_l * 8.0 * area / distance**2
        np.testing.assert_allclose(colour[:3], storm, rtol=1e-12)


# --- A: brightness warnings ------------------------------------------------------------------


def test_a_gl_light_brighter_than_one_warns_once_and_dimmed_or_physical_ones_do_not(stage, build, warnings_seen):
    bright = build.define_light(stage, "DistantLight", "/Bright", intensity=3.0)
    build.set_custom(bright, "gl:ambient", Sdf.ValueTypeNames.Color3f, Gf.Vec3f(0, 0, 0))
    constant = build.define_light(stage, "SphereLight", "/Constant", intensity=3.0)
    build.set_custom(constant, "gl:attenuation", Sdf.ValueTypeNames.Float3, Gf.Vec3f(4.0, 0.0, 0.0))  # 3 / 4 <= 1
    far = build.define_light(stage, "SphereLight", "/Far", intensity=30.0)
    build.set_custom(far, "gl:attenuation", Sdf.ValueTypeNames.Float3, Gf.Vec3f(0.0, 0.0, 1.0))  # depends on distance
    build.define_light(stage, "RectLight", "/Physical", intensity=500.0)  # Storm's approximation, 1 / d^2
    lights_of(stage, warn=warnings_seen)
    assert len(warnings_seen) == 1
    assert warnings_seen[0].startswith("/Bright: its GL colour reaches 3")


def test_clamp_warning_fires_when_more_than_half_of_a_meshs_colours_clamp():
    colours = np.array([[1.0, 0.2, 0.2, 1.0], [0.5, 1.0, 0.0, 1.0], [0.9, 0.9, 0.9, 1.0], [1.0, 1.0, 1.0, 0.5]], np.float32)
    message = clamp_warning(colours, "/World/Mesh")
    assert message is not None and message.startswith("/World/Mesh: 3 of 4 lit colours saturate")
    assert clamp_warning(colours[1:3], "/World/Mesh") is None  # 1 of 2 is not more than half
    assert clamp_warning(colours[:0], "/World/Mesh") is None
    assert clamp_warning(np.full((3, 3), 0.999), "/M") is None


# --- E: ShapingAPI on one-sided emitters -----------------------------------------------------


@pytest.mark.parametrize("kind", ["RectLight", "DiskLight"])
def test_an_empty_shaping_api_leaves_a_one_sided_emitter_as_it_was(stage, build, kind):
    build.define_light(stage, kind, "/Plain")
    build.apply_shaping(build.define_light(stage, kind, "/Shaped"))  # schema fallbacks: cone 90, focus 0
    lights = lights_of(stage, falloff="gl")
    assert (lights["/Plain"].spot_cutoff, lights["/Plain"].spot_exponent) == (90.0, 1.0)
    assert lights["/Shaped"] == lights["/Plain"]


def _spot_factor_at(light, point):
    """GL's spot factor of ``light`` at ``point``, through the reference (the diffuse term of a
    white material facing the light, attenuation (1, 0, 0))."""
    position = np.asarray(light.position[:3])
    normal = (position - point) / np.linalg.norm(position - point)
    white = Material(diffuse=(1, 1, 1, 1), ambient=(0, 0, 0, 1))
    lit = shade_reference(point[None, :], normal[None, :], [light], white, LightModel(ambient=(0, 0, 0, 1))).color
    return lit[0, 0]


@pytest.mark.parametrize("cone", [90.0, 120.0, 180.0, 250.0])
def test_a_wide_cone_never_lights_behind_a_one_sided_emitter_and_keeps_its_focus(stage, build, cone):
    """Focus multiplies the emitter's own cosine: cos x cos^focus. The light faces -Z; a point 60
    degrees off the axis gets cos(60)^(1 + 2) = 1/8, a point behind it nothing, whatever the cone
    (Storm's spot test is skipped at cone >= 180 and its cone admits points behind at > 90:
    warp-light keeps the emitter one-sided, docs/usd-to-gl.md)."""
    prim = build.define_light(stage, "RectLight", "/Panel", intensity=0.5)
    build.apply_shaping(prim, cone_angle=cone, focus=2.0)
    (light,) = lights_of(stage, falloff="gl").values()
    assert light.spot_exponent == 3.0
    off_axis = np.array([math.sin(math.radians(60.0)), 0.0, -math.cos(math.radians(60.0))])
    assert _spot_factor_at(light, off_axis) == approx(0.5 * 0.125, rel=1e-12)
    assert _spot_factor_at(light, np.array([0.0, 0.3, 0.1])) == 0.0  # behind the panel (+Z side)
    assert _spot_factor_at(light, np.array([0.0, 1.0, -1e-9])) == approx(0.0, abs=1e-20)  # grazing


def test_a_sphere_lights_focus_survives_a_cone_of_180(stage, build, warnings_seen):
    """max(cos, 0)^focus is zero behind the light for focus > 0, so cutoff 90 is the same light as
    any wider cone and the focus is kept; with focus 0 a cone >= 180 is no spot (omnidirectional)."""
    build.apply_shaping(build.define_light(stage, "SphereLight", "/Focused"), cone_angle=180.0, focus=2.0)
    build.apply_shaping(build.define_light(stage, "SphereLight", "/Wide"), cone_angle=180.0, focus=0.0)
    build.apply_shaping(build.define_light(stage, "SphereLight", "/Behind"), cone_angle=135.0, focus=0.0)
    lights = lights_of(stage, falloff="gl", warn=warnings_seen)
    assert (lights["/Focused"].spot_cutoff, lights["/Focused"].spot_exponent) == (90.0, 2.0)
    assert not lights["/Wide"].is_spot
    assert (lights["/Behind"].spot_cutoff, lights["/Behind"].spot_exponent) == (135.0, 0.0)  # UsdLux's cone, behind included
    assert warnings_seen == []


@pytest.mark.parametrize("kind, exponent", [("RectLight", 1.0), ("SphereLight", 0.0)])
def test_a_negative_focus_is_ignored_not_an_error(stage, build, kind, exponent):
    # UsdLux ShapingAPI: "values < 0 are ignored"; Storm: SetSpotFalloff(GfMax(0.0f, shapingFocus))
    build.apply_shaping(build.define_light(stage, kind, "/L"), cone_angle=45.0, focus=-3.0)
    (light,) = lights_of(stage, falloff="gl").values()
    assert (light.spot_cutoff, light.spot_exponent) == (45.0, exponent)


def test_softness_focus_tint_and_ies_warn_once_per_light(stage, build, warnings_seen):
    prim = build.define_light(stage, "DiskLight", "/Soft")
    build.apply_shaping(prim, cone_angle=45.0, focus=1.0)
    shaping = UsdLux.ShapingAPI(prim)
    shaping.CreateShapingConeSoftnessAttr().Set(0.25)
    shaping.CreateShapingFocusTintAttr().Set(Gf.Vec3f(1.0, 0.5, 0.0))
    shaping.CreateShapingIesFileAttr().Set(Sdf.AssetPath("profile.ies"))
    plain = build.define_light(stage, "DiskLight", "/Sharp")
    build.apply_shaping(plain, cone_angle=45.0)
    UsdLux.ShapingAPI(plain).CreateShapingConeSoftnessAttr().Set(0.0)  # authored, but the fallback: no effect
    lights = lights_of(stage, falloff="gl", warn=warnings_seen)
    assert (lights["/Soft"].spot_cutoff, lights["/Soft"].spot_exponent) == (45.0, 2.0)
    assert len(warnings_seen) == 1
    assert warnings_seen[0].startswith("/Soft: inputs:shaping:cone:softness, inputs:shaping:focusTint, inputs:shaping:ies:file ignored")


# --- F: DomeLight ----------------------------------------------------------------------------


def _srgb(value: float) -> float:
    return value / 12.92 if value <= 0.04045 else ((value + 0.055) / 1.055) ** 2.4


def test_a_dome_lights_diffuse_multiplier_scales_the_scene_ambient(stage, build):
    # hdSt/light.cpp _PrepareDomeLight: diffuse = inputs:diffuse x colour x intensity
    build.define_light(stage, "DomeLight", "/Sky", color=Gf.Vec3f(1.0, 0.5, 0.25), intensity=0.5, diffuse=0.5)
    build.define_light(stage, "DomeLight", "/Fill", intensity=0.25, specular=0.0)  # the specular multiplier does not apply
    assert read_scene_ambient(stage, DEFAULT) == approx((0.5, 0.375, 0.3125, 1.0))


def test_a_dome_texture_contributes_its_mean_over_the_sphere(tmp_path, build):
    """A 4-row latlong image: rows at latitudes +-67.5 and +-22.5 degrees cover solid angles in the
    ratio cos 67.5 : cos 22.5; an 8-bit RGB PNG is sRGB-decoded (as UsdUVTexture's auto)."""
    from PIL import Image

    rows = [(255, 0, 0), (0, 255, 0), (0, 0, 255), (128, 128, 128)]  # top (north) row first
    Image.fromarray(np.array([[row, row] for row in rows], dtype=np.uint8)).save(tmp_path / "sky.png")
    stage = Usd.Stage.CreateNew(str(tmp_path / "scene.usda"))
    sky = build.define_light(stage, "DomeLight", "/Sky", intensity=2.0)
    sky.GetAttribute("inputs:texture:file").Set(Sdf.AssetPath("sky.png"))
    weights = np.cos(np.radians([67.5, 22.5, -22.5, -67.5]))
    linear = np.array([[_srgb(c / 255.0) for c in row] for row in rows])
    expected = 2.0 * (linear * weights[:, None]).sum(axis=0) / weights.sum()
    assert read_scene_ambient(stage, DEFAULT)[:3] == approx(tuple(expected), rel=1e-12)


def test_a_dome_texture_that_cannot_be_read_warns_and_leaves_the_colour(tmp_path, build, warnings_seen):
    (tmp_path / "sky.exr").write_bytes(b"\x76\x2f\x31\x01 OpenEXR, which Pillow does not read")
    stage = Usd.Stage.CreateNew(str(tmp_path / "scene.usda"))
    build.define_light(stage, "DomeLight", "/Sky", intensity=0.5).GetAttribute("inputs:texture:file").Set(Sdf.AssetPath("sky.exr"))
    build.define_light(stage, "DomeLight", "/Lost", intensity=0.25).GetAttribute("inputs:texture:file").Set(Sdf.AssetPath("none.hdr"))
    assert read_scene_ambient(stage, DEFAULT, warn=warnings_seen) == approx((0.75, 0.75, 0.75, 1.0))
    assert len(warnings_seen) == 2
    assert warnings_seen[0].startswith("/Sky: inputs:texture:file 'sky.exr' cannot decode the image")
    assert warnings_seen[1] == "/Lost: inputs:texture:file 'none.hdr' cannot be resolved; the dome's colour is used without its texture"
