"""UsdLux -> GL lights: one test per clause of the mapping (docs/usd-to-gl.md, "Lights").

Every expected number is derived by hand from the authored values (or, for the blackbody
colour, from pxr's own function), never by running the mapping.
"""

from __future__ import annotations

import math

import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

from warp_light.model import Light
from warp_light.usd.lights import (
    FALLOFFS,
    SceneLight,
    default_headlight,
    light_reaches,
    read_lights,
    read_scene_ambient,
)

approx = pytest.approx


def lights_of(stage, time=Usd.TimeCode.Default(), **options) -> dict[str, SceneLight]:
    # these cases test each mapping by itself: GL's unless a case asks for "physical" (the
    # per-light default is tested in test_fidelity_lights.py)
    options.setdefault("falloff", "gl")
    options.setdefault("warn", lambda message: None)  # the warnings have their own cases
    return {light.path: light for light in read_lights(stage, time, UsdGeom.XformCache(time), **options)}


def only_light(stage, **options) -> Light:
    (scene_light,) = lights_of(stage, **options).values()
    return scene_light.light


# --- colour ----------------------------------------------------------------------------------


def test_color_is_color_times_intensity_times_two_to_the_exposure(stage, build):
    build.define_light(stage, "DistantLight", "/L", color=Gf.Vec3f(1, 0.5, 0.25), intensity=2.0, exposure=1.0)
    light = only_light(stage)
    assert light.diffuse == approx((4.0, 2.0, 1.0, 1.0))
    assert light.specular == approx((4.0, 2.0, 1.0, 1.0))


def test_diffuse_and_specular_multipliers_scale_the_colour(stage, build):
    build.define_light(stage, "SphereLight", "/L", color=Gf.Vec3f(1, 0.5, 0.25), intensity=4.0, diffuse=0.5, specular=0.25)
    light = only_light(stage)
    assert light.diffuse == approx((2.0, 1.0, 0.5, 1.0))
    assert light.specular == approx((1.0, 0.5, 0.25, 1.0))


def test_negative_exposure_halves(stage, build):
    build.define_light(stage, "DistantLight", "/L", intensity=3.0, exposure=-2.0)
    assert only_light(stage).diffuse == approx((0.75, 0.75, 0.75, 1.0))


@pytest.mark.parametrize("temperature", [1500.0, 3000.0, 6500.0, 9000.0])
def test_color_temperature_multiplies_by_pxr_blackbody(stage, build, temperature):
    build.define_light(
        stage, "DistantLight", "/L", color=Gf.Vec3f(0.5, 1.0, 1.0), intensity=2.0,
        enableColorTemperature=True, colorTemperature=temperature,
    )
    tint = UsdLux.BlackbodyTemperatureAsRgb(temperature)
    expected = (0.5 * 2.0 * tint[0], 2.0 * tint[1], 2.0 * tint[2], 1.0)
    assert only_light(stage).diffuse == approx(expected, rel=1e-6)


def test_color_temperature_is_ignored_unless_enabled(stage, build):
    build.define_light(stage, "DistantLight", "/L", intensity=1.0, colorTemperature=2000.0)
    assert only_light(stage).diffuse == (1.0, 1.0, 1.0, 1.0)


def test_gl_ambient_is_the_custom_attribute_default_black(stage, build):
    plain = build.define_light(stage, "SphereLight", "/A")
    tinted = build.define_light(stage, "SphereLight", "/B", intensity=5.0)
    build.set_custom(tinted, "gl:ambient", Sdf.ValueTypeNames.Color3f, Gf.Vec3f(0.1, 0.2, 0.3))
    lights = lights_of(stage)
    assert lights[str(plain.GetPath())].light.ambient == (0.0, 0.0, 0.0, 1.0)
    # gl:ambient is not scaled by intensity: it is the GL parameter itself
    assert lights[str(tinted.GetPath())].light.ambient == approx((0.1, 0.2, 0.3, 1.0))


# --- distant lights --------------------------------------------------------------------------


def test_distant_light_points_towards_its_world_plus_z(stage, build):
    parent = UsdGeom.Xform.Define(stage, "/World")
    parent.AddTranslateOp().Set((5, 6, 7))  # translation does not move a direction
    parent.AddScaleOp().Set((3, 3, 3))  # nor does uniform scale (the direction is normalized)
    prim = build.define_light(stage, "DistantLight", "/World/Sun", intensity=1.0)
    UsdGeom.Xformable(prim).AddRotateXOp().Set(90.0)  # right-handed: +Z -> -Y
    light = only_light(stage)
    assert light.is_directional
    assert light.position == approx((0.0, -1.0, 0.0, 0.0), abs=1e-12)


def test_distant_light_under_a_mirror_follows_the_mirrored_axis(stage, build):
    prim = build.define_light(stage, "DistantLight", "/Sun", intensity=1.0)
    UsdGeom.Xformable(prim).AddScaleOp().Set((1, 1, -1))  # determinant -1
    assert only_light(stage).position == approx((0.0, 0.0, -1.0, 0.0))


def test_distant_light_with_a_collapsed_axis_is_an_error(stage, build):
    prim = build.define_light(stage, "DistantLight", "/Flat")
    UsdGeom.Xformable(prim).AddScaleOp().Set((1, 1, 0))
    with pytest.raises(ValueError, match=r"^/Flat\.xformOp:scale: .*Z axis"):
        lights_of(stage)


# --- positional lights -----------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["SphereLight", "DiskLight", "RectLight", "CylinderLight"])
def test_positional_lights_sit_at_their_world_origin(stage, build, kind):
    UsdGeom.Xform.Define(stage, "/World").AddTranslateOp().Set((10, 0, 0))
    prim = build.define_light(stage, kind, "/World/Light")
    UsdGeom.Xformable(prim).AddTranslateOp().Set((1, 2, 3))
    light = only_light(stage)
    assert light.position == approx((11.0, 2.0, 3.0, 1.0))
    assert light.attenuation == (1.0, 0.0, 0.0)


def test_sphere_and_cylinder_without_shaping_are_not_spots(stage, build):
    build.define_light(stage, "SphereLight", "/S")
    build.define_light(stage, "CylinderLight", "/C")
    for scene_light in lights_of(stage).values():
        assert scene_light.light.spot_cutoff == 180.0
        assert not scene_light.light.is_spot


@pytest.mark.parametrize("kind", ["DiskLight", "RectLight"])
def test_disk_and_rect_without_shaping_are_lambertian_emitters(stage, build, kind):
    prim = build.define_light(stage, kind, "/L")
    UsdGeom.Xformable(prim).AddRotateYOp().Set(90.0)  # right-handed: -Z -> -X
    light = only_light(stage)
    assert (light.spot_cutoff, light.spot_exponent) == (90.0, 1.0)
    assert light.spot_direction == approx((-1.0, 0.0, 0.0), abs=1e-12)


@pytest.mark.parametrize("kind, exponent", [("SphereLight", 5.0), ("DiskLight", 6.0), ("RectLight", 6.0), ("CylinderLight", 5.0)])
def test_shaping_api_gives_cutoff_exponent_and_minus_z_direction(stage, build, kind, exponent):
    prim = build.define_light(stage, kind, "/Spot")
    build.apply_shaping(prim, cone_angle=30.0, focus=5.0)
    UsdGeom.Xformable(prim).AddRotateXOp().Set(-90.0)  # right-handed: -Z -> -Y
    light = only_light(stage)
    # one-sided emitters: focus multiplies their own cosine, cos^(1 + focus)
    assert (light.spot_cutoff, light.spot_exponent) == (30.0, exponent)
    assert light.spot_direction == approx((0.0, -1.0, 0.0), abs=1e-12)


def test_shaping_api_schema_defaults_are_cone_90_focus_0(stage, build):
    prim = build.define_light(stage, "SphereLight", "/Spot")
    build.apply_shaping(prim)
    light = only_light(stage)
    assert (light.spot_cutoff, light.spot_exponent) == (90.0, 0.0)


@pytest.mark.parametrize("angle", [180.0, 200.0])
def test_cone_angles_of_180_and_above_are_no_spot(stage, build, angle):
    prim = build.define_light(stage, "SphereLight", "/Wide")
    build.apply_shaping(prim, cone_angle=angle, focus=0.0)
    light = only_light(stage)
    assert light.spot_cutoff == 180.0
    assert not light.is_spot


def test_spot_with_a_collapsed_axis_is_an_error_but_a_point_light_is_not(stage, build):
    point = build.define_light(stage, "SphereLight", "/Point")
    UsdGeom.Xformable(point).AddScaleOp().Set((0, 0, 0))  # a point needs no axis
    UsdGeom.Xformable(point).AddTranslateOp().Set((1, 2, 3))  # applied before the scale
    assert only_light(stage).position == approx((0.0, 0.0, 0.0, 1.0))
    spot = build.define_light(stage, "DiskLight", "/Spot")
    UsdGeom.Xformable(spot).AddScaleOp().Set((1, 1, 0))
    with pytest.raises(ValueError, match=r"^/Spot\.xformOp:scale: .*Z axis"):
        lights_of(stage)


# --- attenuation -----------------------------------------------------------------------------


def test_gl_attenuation_is_the_custom_attribute(stage, build):
    prim = build.define_light(stage, "SphereLight", "/L")
    build.set_custom(prim, "gl:attenuation", Sdf.ValueTypeNames.Float3, Gf.Vec3f(1.0, 0.5, 0.25))
    assert only_light(stage).attenuation == (1.0, 0.5, 0.25)


def test_distant_lights_ignore_gl_attenuation(stage, build):
    prim = build.define_light(stage, "DistantLight", "/L", intensity=1.0)
    build.set_custom(prim, "gl:attenuation", Sdf.ValueTypeNames.Float3, Gf.Vec3f(0.0, 0.0, 1.0))
    assert not only_light(stage).has_attenuation


@pytest.mark.parametrize(
    "kind, sizes, area",
    [
        ("SphereLight", {"radius": 2.0}, math.pi * 4.0),
        ("DiskLight", {"radius": 0.5}, math.pi * 0.25),
        ("RectLight", {"width": 2.0, "height": 3.0}, 6.0),
        ("CylinderLight", {"length": 4.0, "radius": 0.5}, 2.0),  # Storm's length x radius
    ],
)
def test_physical_falloff_is_storms_inverse_square_times_area(stage, build, kind, sizes, area):
    prim = build.define_light(stage, kind, "/L", intensity=3.0, **sizes)
    build.set_custom(prim, "gl:attenuation", Sdf.ValueTypeNames.Float3, Gf.Vec3f(1.0, 1.0, 1.0))  # replaced
    light = only_light(stage, falloff="physical")
    assert light.attenuation == (0.0, 0.0, 1.0)
    # Storm's Lambert term divides by pi (previewSurface.glslfx, simpleLighting.glslfx): the diffuse colour carries it
    assert light.diffuse == approx((3.0 * area / math.pi,) * 3 + (1.0,))
    assert light.specular == approx((3.0 * area,) * 3 + (1.0,))


def test_physical_falloff_with_normalize_does_not_scale_by_area(stage, build):
    build.define_light(stage, "SphereLight", "/L", intensity=3.0, radius=2.0, normalize=True)
    light = only_light(stage, falloff="physical")
    assert light.attenuation == (0.0, 0.0, 1.0)
    assert light.diffuse == approx((3.0 / math.pi,) * 3 + (1.0,))
    assert light.specular == approx((3.0, 3.0, 3.0, 1.0))


def test_physical_falloff_scales_distant_lights_by_their_solid_angle(stage, build):
    build.define_light(stage, "DistantLight", "/Sun", intensity=3.0, angle=120.0)
    # a cone of apex 120 degrees: 2 pi (1 - cos 60) = pi steradians
    light = only_light(stage, falloff="physical")
    assert light.diffuse == approx((3.0,) * 3 + (1.0,))  # x pi steradians / pi (Lambert)
    assert light.specular == approx((3.0 * math.pi,) * 3 + (1.0,))
    assert light.is_directional and not light.has_attenuation


def test_physical_falloff_gives_the_fallback_sun_about_storms_brightness(stage, build):
    build.define_light(stage, "DistantLight", "/Sun")  # UsdLux fallbacks: intensity 50000, angle 0.53
    solid_angle = 2.0 * math.pi * (1.0 - math.cos(math.radians(0.53) / 2.0))
    assert only_light(stage, falloff="physical").diffuse[0] == approx(50000.0 * solid_angle / math.pi, rel=1e-6)
    assert 1.06 < 50000.0 * solid_angle / math.pi < 1.08


def test_gl_falloff_warns_about_the_fallback_sun_intensity(stage, build, warnings_seen):
    build.define_light(stage, "DistantLight", "/Sun")
    build.define_light(stage, "DistantLight", "/Authored", intensity=1.0)
    lights = read_lights(stage, Usd.TimeCode.Default(), UsdGeom.XformCache(), falloff="gl", warn=warnings_seen)
    assert {light.path: light.light.diffuse[0] for light in lights} == {"/Sun": 50000.0, "/Authored": 1.0}
    assert len(warnings_seen) == 1 and warnings_seen[0].startswith("/Sun: inputs:intensity")


def test_unknown_falloff_is_an_error(stage):
    assert FALLOFFS == ("gl", "physical")
    with pytest.raises(ValueError, match="falloff"):
        lights_of(stage, falloff="inverse")


# --- dome lights -----------------------------------------------------------------------------


def test_dome_lights_add_up_to_the_scene_ambient(stage, build):
    build.define_light(stage, "DomeLight", "/Red", color=Gf.Vec3f(1, 0, 0), intensity=0.5)
    build.define_light(stage, "DomeLight", "/Grey", intensity=0.125, exposure=1.0)
    assert read_scene_ambient(stage, Usd.TimeCode.Default()) == approx((0.75, 0.25, 0.25, 1.0))
    assert lights_of(stage) == {}  # not GL lights


def test_no_dome_light_means_no_scene_ambient(stage, build):
    build.define_light(stage, "DistantLight", "/Sun", intensity=1.0)
    hidden = build.define_light(stage, "DomeLight", "/Hidden")
    UsdGeom.Imageable(hidden).MakeInvisible()
    assert read_scene_ambient(stage, Usd.TimeCode.Default()) is None


# --- light linking ---------------------------------------------------------------------------


def test_light_link_collection_decides_which_meshes_a_light_reaches(stage, build):
    build.define_light(stage, "DistantLight", "/Everywhere", intensity=1.0)
    linked = build.define_light(stage, "DistantLight", "/Linked", intensity=1.0)
    collection = UsdLux.LightAPI(linked).GetLightLinkCollectionAPI()
    collection.CreateIncludeRootAttr().Set(False)
    collection.CreateIncludesRel().AddTarget("/World/A")
    collection.CreateExcludesRel().AddTarget("/World/A/Skip")
    lights = lights_of(stage)
    assert all(light_reaches(lights["/Everywhere"], path) for path in ("/World/A", "/World/B", "/Other"))
    reaches = {path: light_reaches(lights["/Linked"], path) for path in ("/World/A", "/World/A/Child", "/World/A/Skip", "/World/B")}
    assert reaches == {"/World/A": True, "/World/A/Child": True, "/World/A/Skip": False, "/World/B": False}


def test_a_light_without_a_collection_query_reaches_everything():
    headlight = SceneLight(path="/headlight", light=Light(), kind="DistantLight")
    assert light_reaches(headlight, Sdf.Path("/Anything"))


# --- which lights ----------------------------------------------------------------------------


def test_inactive_and_invisible_lights_are_skipped(stage, build):
    build.define_light(stage, "SphereLight", "/On")
    build.define_light(stage, "SphereLight", "/Off").SetActive(False)
    UsdGeom.Imageable(build.define_light(stage, "SphereLight", "/Hidden")).MakeInvisible()
    UsdGeom.Imageable(UsdGeom.Xform.Define(stage, "/HiddenGroup")).MakeInvisible()
    build.define_light(stage, "SphereLight", "/HiddenGroup/Inner")
    assert list(lights_of(stage)) == ["/On"]


def test_lights_inside_instances_are_found_at_their_proxy_paths(stage, build):
    build.define_light(stage, "SphereLight", "/Prototype/Bulb")
    UsdGeom.Xformable(stage.GetPrimAtPath("/Prototype/Bulb")).AddTranslateOp().Set((0, 1, 0))
    stage.GetPrimAtPath("/Prototype").SetSpecifier(Sdf.SpecifierClass)
    for index, x in enumerate((5.0, -5.0)):
        instance = UsdGeom.Xform.Define(stage, f"/Lamp{index}")
        instance.AddTranslateOp().Set((x, 0, 0))
        instance.GetPrim().GetInherits().AddInherit("/Prototype")
        instance.GetPrim().SetInstanceable(True)
    lights = lights_of(stage)
    assert set(lights) == {"/Lamp0/Bulb", "/Lamp1/Bulb"}
    assert lights["/Lamp1/Bulb"].light.position == approx((-5.0, 1.0, 0.0, 1.0))


def test_lights_without_gl_equivalent_are_skipped_with_a_warning(stage, build, warnings_seen):
    build.define_light(stage, "PortalLight", "/Portal")
    build.define_light(stage, "SphereLight", "/Bulb")
    lights = read_lights(stage, Usd.TimeCode.Default(), UsdGeom.XformCache(), falloff="gl", warn=warnings_seen)
    assert [light.path for light in lights] == ["/Bulb"]
    assert len(warnings_seen) == 1 and warnings_seen[0].startswith("/Portal: PortalLight")


def test_lights_are_read_at_the_given_time(stage, build):
    prim = build.define_light(stage, "SphereLight", "/Animated")
    UsdLux.LightAPI(prim).GetIntensityAttr().Set(1.0, 0.0)
    UsdLux.LightAPI(prim).GetIntensityAttr().Set(3.0, 10.0)
    translate = UsdGeom.Xformable(prim).AddTranslateOp()
    translate.Set((0, 0, 0), 0.0)
    translate.Set((10, 0, 0), 10.0)
    light = lights_of(stage, Usd.TimeCode(5.0))["/Animated"].light
    assert light.diffuse == approx((2.0, 2.0, 2.0, 1.0))
    assert light.position == approx((5.0, 0.0, 0.0, 1.0))


# --- pre-21.02 attribute names ---------------------------------------------------------------


def test_pre_21_02_names_without_inputs_prefix_are_read(stage):
    prim = UsdLux.DiskLight.Define(stage, "/Old").GetPrim()
    prim.CreateAttribute("intensity", Sdf.ValueTypeNames.Float).Set(2.0)
    prim.CreateAttribute("exposure", Sdf.ValueTypeNames.Float).Set(1.0)
    prim.CreateAttribute("color", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(1, 0.5, 0.25))
    prim.CreateAttribute("specular", Sdf.ValueTypeNames.Float).Set(0.5)
    UsdLux.ShapingAPI.Apply(prim)
    prim.CreateAttribute("shaping:cone:angle", Sdf.ValueTypeNames.Float).Set(45.0)
    prim.CreateAttribute("shaping:focus", Sdf.ValueTypeNames.Float).Set(3.0)
    light = only_light(stage)
    assert light.diffuse == approx((4.0, 2.0, 1.0, 1.0))
    assert light.specular == approx((2.0, 1.0, 0.5, 1.0))
    assert (light.spot_cutoff, light.spot_exponent) == (45.0, 4.0)  # a disk: cos x cos^focus


def test_authored_inputs_win_over_pre_21_02_names(stage, build):
    prim = build.define_light(stage, "SphereLight", "/Both", intensity=7.0)
    prim.CreateAttribute("intensity", Sdf.ValueTypeNames.Float).Set(2.0)
    assert only_light(stage).diffuse == (7.0, 7.0, 7.0, 1.0)


# --- bad values ------------------------------------------------------------------------------


def _author_bad(stage, build, case):
    prim = build.define_light(stage, "SphereLight", "/World/Bad")
    api = UsdLux.LightAPI(prim)
    if case == "intensity":
        api.GetIntensityAttr().Set(-1.0)
    elif case == "color":
        api.GetColorAttr().Set(Gf.Vec3f(float("nan"), 0, 0))
    elif case == "exposure":
        api.GetExposureAttr().Set(float("inf"))
    elif case == "diffuse":
        api.GetDiffuseAttr().Set(-0.5)
    elif case == "shaping:cone:angle":
        build.apply_shaping(prim, cone_angle=-10.0)
    elif case == "shaping:focus":
        build.apply_shaping(prim, cone_angle=30.0, focus=float("nan"))  # negative is ignored, NaN is not a number
    elif case == "gl:attenuation":
        build.set_custom(prim, "gl:attenuation", Sdf.ValueTypeNames.Float3, Gf.Vec3f(1, -1, 0))
    elif case == "gl:ambient":
        build.set_custom(prim, "gl:ambient", Sdf.ValueTypeNames.Float, 0.5)  # not a colour


@pytest.mark.parametrize(
    "case", ["intensity", "color", "exposure", "diffuse", "shaping:cone:angle", "shaping:focus", "gl:attenuation", "gl:ambient"]
)
def test_invalid_values_name_the_prim_and_attribute(stage, build, case):
    _author_bad(stage, build, case)
    with pytest.raises(ValueError) as caught:
        lights_of(stage)
    message = str(caught.value)
    assert message.startswith("/World/Bad: ") and case in message and "\n" not in message


def test_all_zero_gl_attenuation_is_an_error(stage, build):
    prim = build.define_light(stage, "SphereLight", "/Z")
    build.set_custom(prim, "gl:attenuation", Sdf.ValueTypeNames.Float3, Gf.Vec3f(0, 0, 0))
    with pytest.raises(ValueError, match=r"^/Z: gl:attenuation"):
        lights_of(stage)


def test_an_overflowing_exposure_is_an_error(stage, build):
    build.define_light(stage, "SphereLight", "/Bright", intensity=1e30, exposure=2000.0)
    with pytest.raises(ValueError, match=r"^/Bright: .*exposure"):
        lights_of(stage)


# --- default light ---------------------------------------------------------------------------


def test_default_headlight_is_a_white_directional_light_from_the_viewer():
    light = default_headlight((0.0, 0.0, 2.0))
    assert light == Light(position=(0.0, 0.0, 1.0, 0.0), ambient=(0, 0, 0), diffuse=(1, 1, 1), specular=(1, 1, 1))
    assert default_headlight((3.0, 0.0, 4.0)).position == approx((0.6, 0.0, 0.8, 0.0))
    with pytest.raises(ValueError, match="viewer_direction"):
        default_headlight((0.0, 0.0, 0.0))
