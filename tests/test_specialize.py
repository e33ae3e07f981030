"""Specialization: the feature key of each sample scene, the everything-enabled comparison
path, batching of meshes into one engine call, and frames shaded only when something changed.

Expected keys are read off the scenes' descriptions (scenes/README.md, tools/make_scenes.py);
expected colours are the float64 reference or hand-derived numbers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade

import warp_light as wl
from warp_light import Light, LightModel, Material, features
from warp_light.pipeline import batching
from warp_light.reference import shade_reference
from warp_light.usd.author import define_preview_material, set_gl_material

SCENES = Path(__file__).resolve().parents[1] / "scenes"

#: The batching path's bound against per-mesh shading (and the everything-enabled path): a
#: batch rebases its positions on its own centre, so float32 positions round differently, and
#: a high specular exponent amplifies that (measured at most 5.1e-6, bunny.usda). The bound is
#: the engine's own fp32 tolerance against the float64 reference (tests/test_engine.py). Without
#: batching (fp16 is not batched; one mesh per call) the paths agree bit for bit; fp64 results,
#: rounded to float32, agree bit for bit on the sample scenes too.
BATCH_BOUND = 1e-5
TOLERANCE = 2e-6  # float32 results against the float64 reference


def quiet(_message):
    pass


# --------------------------------------------------------------------------------------
# The sample scenes' keys

#: Per scene: mesh -> the feature key tag of each side it is shaded with (front, then back).
SCENE_KEYS = {
    # one DistantLight, specular material: no attenuation, spot, emission, light ambient, local viewer
    "distant_sphere.usda": {"/World/Sphere": ["fp32[global_ambient](D-DS)"]},
    # three attenuated SphereLights, the third with gl:ambient; DomeLight ambient
    "point_lights.usda": {
        mesh: ["fp32[global_ambient](P-att-DS;P-att-DS;P-att-ADS)"] for mesh in ("/World/Floor", "/World/Torus", "/World/Sphere")
    },
    # three spots with attenuation (1, 0, 0): spot on, attenuation off
    "spotlights.usda": {"/World/Floor": ["fp32[global_ambient](P-spot-DS;P-spot-DS;P-spot-DS)"]},
    # a doubleSided tube: front and back kernels; the floor is one-sided
    "two_sided.usda": {
        "/World/Tube": ["fp32[global_ambient](D-DS;P-att-DS)", "fp32[global_ambient,back](D-DS;P-att-DS)"],
        "/World/Floor": ["fp32[global_ambient](D-DS;P-att-DS)"],
    },
    # GeomSubsets: indexed materials; the cube has an emissive face; the fill light has gl:ambient
    "subsets.usda": {
        "/World/Sphere": ["fp32[global_ambient,indexed_material](D-DS;D-ADS)"],
        "/World/Cube": ["fp32[emission,global_ambient,indexed_material](D-DS;D-ADS)"],
        "/World/Floor": ["fp32[global_ambient](D-DS;D-ADS)"],
    },
    "animated_light.usda": {mesh: ["fp32[global_ambient](P-att-DS)"] for mesh in ("/World/Floor", "/World/Sphere")},
    # key DistantLight, attenuated fill with gl:ambient, rim spotlight
    "bunny.usda": {mesh: ["fp32[global_ambient](D-DS;P-att-ADS;P-spot-DS)"] for mesh in ("/World/Bunny/bunny", "/World/Floor")},
}


#: Per scene: (distinct kernels, engine calls). Meshes sharing a kernel but for the material
#: index, and the same lights, are one call (subsets: the sphere and the floor; two_sided: the
#: tube's front and the floor), unless a mesh has batching.BATCH_JOB_LIMIT rows or more (the
#: bunny's 36,600 faceVarying rows are a call of their own).
SCENE_KERNELS = {
    "distant_sphere.usda": (1, 1),
    "point_lights.usda": (1, 1),
    "spotlights.usda": (1, 1),
    "two_sided.usda": (2, 2),
    "subsets.usda": (2, 2),
    "animated_light.usda": (1, 1),
    "bunny.usda": (1, 2),
}


@pytest.mark.parametrize("scene", sorted(SCENE_KEYS))
def test_sample_scene_feature_keys(scene):
    report = wl.inspect_stage(Usd.Stage.Open(str(SCENES / scene)), warn=quiet)
    keys = {mesh["path"]: [entry["key"] for entry in mesh["specialization"]["feature_keys"]] for mesh in report["meshes"]}
    assert keys == SCENE_KEYS[scene]
    assert (report["kernels"]["count"], report["kernels"]["engine_calls"]) == SCENE_KERNELS[scene]
    for mesh in report["meshes"]:
        for entry in mesh["specialization"]["feature_keys"]:
            terms = entry["terms"]
            assert terms["local_viewer"] is False and terms["separate_specular"] is False and terms["light_loop"] is False
            assert terms["two_sided"] == mesh["two_sided"]
            assert terms["material"] == ("indexed" if "indexed_material" in entry["key"] else "constant")


def test_sample_scene_terms_in_words():
    report = wl.inspect_stage(Usd.Stage.Open(str(SCENES / "distant_sphere.usda")), warn=quiet)
    (entry,) = report["meshes"][0]["specialization"]["feature_keys"]
    on = {name for name, value in entry["terms"].items() if value is True}
    assert on == {"global_ambient", "diffuse", "specular", "directional"}
    assert entry["light_count"] == 1


def test_inspect_reports_dropped_lights_and_kernel_cache(tmp_path):
    stage = Usd.Stage.CreateInMemory()
    quad(stage, "/Floor", 0.0)
    spot = UsdLux.SphereLight.Define(stage, "/Miss")
    UsdGeom.Xformable(spot).AddTranslateOp().Set(Gf.Vec3d(20, 0, 2))  # its -Z cone misses the floor
    UsdLux.ShapingAPI.Apply(spot.GetPrim()).CreateShapingConeAngleAttr(20.0)
    UsdLux.SphereLight.Define(stage, "/Hit").AddTranslateOp().Set(Gf.Vec3d(0.5, 0.5, 2))
    below = UsdLux.SphereLight.Define(stage, "/Below")
    below.AddTranslateOp().Set(Gf.Vec3d(0.5, 0.5, -2))
    black = UsdLux.SphereLight.Define(stage, "/Black")
    black.GetIntensityAttr().Set(0.0)
    linked = UsdLux.SphereLight.Define(stage, "/Elsewhere")
    UsdLux.LightAPI(linked).GetLightLinkCollectionAPI().GetExcludesRel().AddTarget("/Floor")
    report = wl.inspect_stage(stage, falloff="gl")  # the lights' intensities as GL colours (no gl:* authored)
    specialization = report["meshes"][0]["specialization"]
    assert specialization["lights_kept"] == ["/Hit"]
    assert {entry["path"]: entry["reason"] for entry in specialization["lights_dropped"]} == {
        "/Miss": "outside-spot-cone", "/Below": "behind-every-face", "/Black": "black", "/Elsewhere": "light-linking",
    }
    assert report["meshes"][0]["lights"] == ["/Miss", "/Hit", "/Below", "/Black"]  # the existing key: linking only
    kernels = report["kernels"]
    assert kernels["count"] == 1 and kernels["list"][0]["key"] == "fp32[global_ambient](P-D)"
    wl.shade_stage(stage, falloff="gl")  # compiles (or loads) the kernel: now it is in the cache
    assert wl.inspect_stage(stage, falloff="gl")["kernels"]["cached"] == 1


# --------------------------------------------------------------------------------------
# Everything enabled


def test_everything_enabled_key_has_every_term_and_every_light():
    lights = [Light(position=(0, 0, 1, 0), diffuse=(0, 0, 0), specular=(0, 0, 0)), Light(position=(1, 2, 3, 1))]
    key = features.feature_key(lights, Material(), LightModel(), specialize=False)
    assert key.emission and key.global_ambient and len(key.lights) == 2
    assert all(all(getattr(bits, name) for name in ("directional", "positional", "spot", "attenuation", "ambient", "diffuse", "specular")) for bits in key.lights)
    assert not key.local_viewer and not key.separate_specular  # the model's choices are kept
    specialized = features.feature_key(lights, Material(), LightModel())
    assert specialized.tag == "fp32[global_ambient](P-D)"


@pytest.mark.parametrize("precision", ["fp16", "fp32", "fp64"])
def test_everything_enabled_gives_the_same_colours_bit_for_bit(precision):
    rng = np.random.default_rng(5)
    count = 3000
    positions, normals = rng.normal(size=(count, 3)) * 2, rng.normal(size=(count, 3))
    lights = [
        Light(position=(1, 2, 3, 0), specular=(0.5, 0.5, 0.5)),
        Light(position=(0, 0, 4, 1), attenuation=(1, 0.1, 0.05), ambient=(0.1, 0.1, 0.1)),
        Light(position=(0, 4, 0, 1), spot_cutoff=30, spot_direction=(0, -1, 0), spot_exponent=4),
        Light(position=(3, 0, 0, 1), diffuse=(0, 0, 0), specular=(0, 0, 0)),  # black
        Light(position=(3, 0, 0, 1), spot_exponent=7.0),  # an exponent without a cone: spot 1
    ]
    materials = [Material(specular=(0.3, 0.3, 0.3), shininess=20), Material(emission=(0.1, 0, 0))]
    models = [LightModel(), LightModel(local_viewer=True, separate_specular=True, viewer_position=(0, 0, 10))]
    for model in models:
        for extra in ({}, {"material_index": rng.integers(0, 2, count)}, {"vertex_color": rng.random((count, 4))}):
            material = materials if "material_index" in extra else materials[0]
            specialized = wl.shade(positions, normals, lights, material, model, precision=precision, **extra)
            everything = wl.shade(positions, normals, lights, material, model, precision=precision, specialize=False, **extra)
            np.testing.assert_array_equal(everything, specialized)
            if model == models[0] and not extra:  # and both are right
                reference = shade_reference(positions, normals, lights, materials[0]).color
                assert np.abs(everything - reference).max() <= (5e-3 if precision == "fp16" else TOLERANCE)


@pytest.mark.parametrize("scene", sorted(SCENE_KEYS))
def test_everything_enabled_usd_path_agrees_within_the_bound(scene):
    stage = Usd.Stage.Open(str(SCENES / scene))
    specialized = wl.shade_stage(stage, warn=quiet)
    everything = wl.shade_stage(stage, warn=quiet, specialize=False)
    assert [r.path for r in specialized] == [r.path for r in everything]
    for a, b in zip(specialized, everything):
        assert np.abs(a.colors - b.colors).max() <= BATCH_BOUND, a.path
        np.testing.assert_array_equal(a.opacity, b.opacity)
    # without batching, culling and specialized kernels change no bit
    unbatched = wl.shade_stage(stage, warn=quiet, batch=False)
    for a, b in zip(unbatched, everything):
        np.testing.assert_array_equal(a.colors, b.colors)


# --------------------------------------------------------------------------------------
# Batching


def quad(stage, path, z, *, x=0.0, material=None, double_sided=False):
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.GetPointsAttr().Set([(x, 0, z), (x + 1, 0, z), (x + 1, 1, z), (x, 1, z)])
    mesh.GetFaceVertexCountsAttr().Set([4])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3])
    mesh.GetSubdivisionSchemeAttr().Set("none")
    if double_sided:
        mesh.GetDoubleSidedAttr().Set(True)
    if material is not None:
        UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)
    return mesh


def material(stage, path, diffuse):
    result = define_preview_material(stage, path, {"diffuseColor": diffuse})
    set_gl_material(result, specular=(0.25, 0.25, 0.25), shininess=8.0)
    return result


def gl_material(diffuse):
    return Material(ambient=diffuse, diffuse=diffuse, specular=(0.25, 0.25, 0.25), shininess=8.0)


@pytest.fixture
def count_engine_calls(monkeypatch):
    calls = []
    original = batching.EngineCall.run

    def counting(call):
        calls.append(call.vertex_count)
        return original(call)

    monkeypatch.setattr(batching.EngineCall, "run", counting)
    return calls


def test_meshes_sharing_a_kernel_and_lights_are_shaded_in_one_engine_call(count_engine_calls):
    stage = Usd.Stage.CreateInMemory()
    colours = [(0.8, 0.2, 0.2), (0.2, 0.8, 0.2), (0.2, 0.2, 0.8)]
    materials = [material(stage, f"/M{i}", c) for i, c in enumerate(colours)]
    for index in range(6):
        quad(stage, f"/Q{index}", -0.1 * index, x=2.0 * index, material=materials[index % 3])
    UsdLux.SphereLight.Define(stage, "/Light").AddTranslateOp().Set(Gf.Vec3d(5, 0.5, 3))
    batched = wl.shade_stage(stage, falloff="gl")  # intensity 1 as GL's white (no gl:* authored)
    assert count_engine_calls == [24]  # six quads of four corners in one call
    count_engine_calls.clear()
    separate = wl.shade_stage(stage, specialize=False, falloff="gl")
    assert count_engine_calls == [4] * 6
    light = Light(position=(5, 0.5, 3, 1), ambient=(0, 0, 0))
    for index, (a, b) in enumerate(zip(batched, separate)):
        assert np.abs(a.colors - b.colors).max() <= BATCH_BOUND
        points = np.array([(2.0 * index + dx, dy, -0.1 * index) for dx, dy in ((0, 0), (1, 0), (1, 1), (0, 1))])
        expected = shade_reference(points, np.tile([0, 0, 1.0], (4, 1)), [light], gl_material(colours[index % 3])).color
        np.testing.assert_allclose(a.colors, expected[:, :3], atol=TOLERANCE)


def test_meshes_with_different_kernels_or_lights_are_not_batched(count_engine_calls):
    stage = Usd.Stage.CreateInMemory()
    quad(stage, "/A", 0.0)
    quad(stage, "/B", 0.0, x=3.0)
    emissive = UsdShade.Material.Define(stage, "/Glow")
    emissive.GetPrim().CreateAttribute("gl:emission", Sdf.ValueTypeNames.Color3f, custom=True).Set(Gf.Vec3f(0.5, 0, 0))
    quad(stage, "/C", 0.0, x=6.0, material=emissive)
    near = UsdLux.SphereLight.Define(stage, "/Near")
    near.AddTranslateOp().Set(Gf.Vec3d(0.5, 0.5, 1))
    UsdLux.LightAPI(near).GetLightLinkCollectionAPI().GetExcludesRel().AddTarget("/B")
    UsdLux.DistantLight.Define(stage, "/Sun").GetIntensityAttr().Set(0.5)
    results = {r.path: r for r in wl.shade_stage(stage, warn=quiet)}
    assert sorted(count_engine_calls) == [4, 4, 4]  # A: Near + Sun; B: Sun only; C: emission
    assert results["/B"].lights == ("/Sun",)


# --------------------------------------------------------------------------------------
# Frames


def animated_scene(path: Path, *, camera_moves=False) -> Path:
    """Static meshes A and S, a mesh W whose points move, a light M that moves (linked to B
    only), a spot that moves but never reaches A, and a static light for A and S."""
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(5)
    shiny = material(stage, "/Looks/Shiny", (0.5, 0.5, 0.5))
    matte = UsdShade.Material.Define(stage, "/Looks/Matte")  # GL's default material: no specular
    quad(stage, "/A", 0.0, material=matte)
    quad(stage, "/B", 0.0, x=3.0, material=matte)
    quad(stage, "/S", 0.0, x=6.0, material=shiny)
    wobbly = quad(stage, "/W", 0.0, x=9.0, material=matte)
    for frame in range(1, 6):
        wobbly.GetPointsAttr().Set([(9, 0, 0.1 * frame), (10, 0, 0), (10, 1, 0), (9, 1, 0)], frame)
    still = UsdLux.SphereLight.Define(stage, "/Still")
    still.AddTranslateOp().Set(Gf.Vec3d(0.5, 0.5, 2))
    UsdLux.LightAPI(still).GetLightLinkCollectionAPI().GetExcludesRel().AddTarget("/B")
    moving = UsdLux.SphereLight.Define(stage, "/Moving")
    UsdLux.LightAPI(moving).GetLightLinkCollectionAPI().CreateIncludeRootAttr(False)
    UsdLux.LightAPI(moving).GetLightLinkCollectionAPI().GetIncludesRel().AddTarget("/B")
    translate = moving.AddTranslateOp()
    spot = UsdLux.SphereLight.Define(stage, "/AwaySpot")
    UsdLux.ShapingAPI.Apply(spot.GetPrim()).CreateShapingConeAngleAttr(30.0)
    spot_translate = spot.AddTranslateOp()
    UsdLux.LightAPI(spot).GetLightLinkCollectionAPI().CreateIncludeRootAttr(False)
    UsdLux.LightAPI(spot).GetLightLinkCollectionAPI().GetIncludesRel().AddTarget("/A")
    spot.AddRotateXOp().Set(180.0)  # its cone points up (+Z), away from the floor quads
    camera = UsdGeom.Camera.Define(stage, "/Camera")
    camera_translate = camera.AddTranslateOp()
    camera_rotate = camera.AddRotateYOp()  # turning changes the infinite viewer's direction
    for frame in range(1, 6):
        translate.Set(Gf.Vec3d(3.5, 0.5, 1.0 + 0.25 * frame), frame)
        spot_translate.Set(Gf.Vec3d(0.5 + 0.1 * frame, 0.5, 1.0), frame)
        camera_translate.Set(Gf.Vec3d(0.3 * frame if camera_moves else 0.0, 0.5, 10.0), frame)
        camera_rotate.Set(3.0 * frame if camera_moves else 0.0, frame)
    stage.GetRootLayer().Save()
    return path


def sampled(layer, path):
    attribute = layer.GetAttributeAtPath(f"{path}.primvars:displayColor")
    return layer.ListTimeSamplesForPath(attribute.path), attribute.default


def test_static_meshes_are_shaded_once_and_written_as_a_default_value(tmp_path, count_engine_calls):
    source = animated_scene(tmp_path / "anim.usda")
    output = tmp_path / "out.usda"
    summary = wl.shade_file(source, output, frames="1:5", warn=quiet, falloff="gl")
    layer = Sdf.Layer.FindOrOpen(str(output))
    for still in ("/A", "/S"):  # A's moving spot never reaches it; S has specular but the camera is still
        samples, default = sampled(layer, still)
        assert samples == [] and default is not None, still
    for moving in ("/B", "/W"):
        samples, default = sampled(layer, moving)
        assert samples == [1.0, 2.0, 3.0, 4.0, 5.0] and default is None, moving
    # frame 1: A and S share a kernel and lights (one call), B, W; frames 2-5: B and W only
    assert summary.engine_calls == len(count_engine_calls) == 3 + 4 * 2
    assert summary.mesh_shadings == 4 + 4 * 2
    # the moving light's colours are right at every frame
    stage = Usd.Stage.Open(layer)
    attribute = stage.GetPrimAtPath("/B").GetAttribute("primvars:displayColor")
    points = np.array([(3, 0, 0), (4, 0, 0), (4, 1, 0), (3, 1, 0)], float)
    for frame in range(1, 6):
        light = Light(position=(3.5, 0.5, 1.0 + 0.25 * frame, 1.0), ambient=(0, 0, 0))
        expected = shade_reference(points, np.tile([0, 0, 1.0], (4, 1)), [light]).color
        np.testing.assert_allclose(np.array(attribute.Get(frame)), expected[:, :3], atol=TOLERANCE)


def test_everything_enabled_recomputes_every_frame_with_the_same_output(tmp_path, count_engine_calls):
    source = animated_scene(tmp_path / "anim.usda")
    fast, slow = tmp_path / "fast.usda", tmp_path / "slow.usda"
    wl.shade_file(source, fast, frames="1:5", warn=quiet, falloff="gl")
    specialized_calls = len(count_engine_calls)
    count_engine_calls.clear()
    summary = wl.shade_file(source, slow, frames="1:5", specialize=False, warn=quiet, falloff="gl")
    assert summary.engine_calls == len(count_engine_calls) == 4 * 5 > specialized_calls
    fast_stage, slow_stage = Usd.Stage.Open(str(fast)), Usd.Stage.Open(str(slow))
    for path in ("/A", "/B", "/S", "/W"):
        for frame in range(1, 6):
            a = np.array(fast_stage.GetPrimAtPath(path).GetAttribute("primvars:displayColor").Get(frame))
            b = np.array(slow_stage.GetPrimAtPath(path).GetAttribute("primvars:displayColor").Get(frame))
            assert np.abs(a - b).max() <= BATCH_BOUND


def test_a_moving_camera_recomputes_only_meshes_with_specular(tmp_path, count_engine_calls):
    source = animated_scene(tmp_path / "anim.usda", camera_moves=True)
    output = tmp_path / "out.usda"
    summary = wl.shade_file(source, output, frames="1:5", warn=quiet, falloff="gl")
    layer = Sdf.Layer.FindOrOpen(str(output))
    assert sampled(layer, "/A")[0] == []  # diffuse only: the viewer does not matter
    assert sampled(layer, "/S")[0] == [1.0, 2.0, 3.0, 4.0, 5.0]  # specular follows the camera
    # frames 2-5: B, W and S (S no longer batched with A)
    assert summary.engine_calls == 3 + 4 * 3


def test_a_time_varying_material_or_ancestor_transform_makes_a_mesh_vary(tmp_path, count_engine_calls):
    path = tmp_path / "varying.usda"
    stage = Usd.Stage.CreateNew(str(path))
    fading = material(stage, "/Looks/Fading", (0.5, 0.5, 0.5))
    colour = UsdShade.Shader(stage.GetPrimAtPath("/Looks/Fading/Surface")).GetInput("diffuseColor")
    quad(stage, "/Painted", 0.0, material=fading)
    UsdGeom.Xform.Define(stage, "/Moving")
    quad(stage, "/Moving/Child", 0.0, x=3.0)
    quad(stage, "/Still", 0.0, x=6.0)
    mover = UsdGeom.Xformable(stage.GetPrimAtPath("/Moving")).AddTranslateOp()
    for frame in (1, 2, 3):
        colour.Set(Gf.Vec3f(0.2 * frame, 0.5, 0.5), frame)
        mover.Set(Gf.Vec3d(0, 0, -0.5 * frame), frame)
    UsdLux.SphereLight.Define(stage, "/Light").AddTranslateOp().Set(Gf.Vec3d(4.5, 0.5, 2))
    stage.GetRootLayer().Save()
    output = tmp_path / "out.usda"
    summary = wl.shade_file(path, output, frames="1:3", warn=quiet, falloff="gl")
    layer = Sdf.Layer.FindOrOpen(str(output))
    assert sampled(layer, "/Painted")[0] == [1.0, 2.0, 3.0]
    assert sampled(layer, "/Moving/Child")[0] == [1.0, 2.0, 3.0]
    assert sampled(layer, "/Still")[0] == [] and sampled(layer, "/Still")[1] is not None
    assert summary.mesh_shadings == 3 + 2 * 2  # /Still once
    lit_stage = Usd.Stage.Open(layer)  # (kept: its prims expire with it)
    lit = lit_stage.GetPrimAtPath("/Painted").GetAttribute("primvars:displayColor")
    points = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], float)
    light = Light(position=(4.5, 0.5, 2.0, 1.0), ambient=(0, 0, 0))
    for frame in (1, 2, 3):
        diffuse = (0.2 * frame, 0.5, 0.5)
        expected = shade_reference(points, np.tile([0, 0, 1.0], (4, 1)), [light], gl_material(diffuse)).color
        np.testing.assert_allclose(np.array(lit.Get(frame)), expected[:, :3], atol=TOLERANCE)


def test_kernel_cache_status_follows_warps_cache_directory(tmp_path):
    """In a fresh process with an empty kernel cache: not cached, then compiled by shading,
    then cached, and the reported module directory is the one Warp wrote."""
    import subprocess
    import sys

    script = f"""
import json, os, warp as wp
wp.config.kernel_cache_dir = {str(tmp_path / 'cache')!r}
from pxr import Usd
import warp_light as wl
stage = Usd.Stage.Open({str(SCENES / 'distant_sphere.usda')!r})
before = wl.inspect_stage(stage)["kernels"]
wl.shade_stage(stage)
after = wl.inspect_stage(stage)["kernels"]
print(json.dumps({{"before": before, "after": after, "dirs": sorted(os.listdir(wp.config.kernel_cache_dir))}}))
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                          cwd=str(SCENES.parent), env=dict(__import__("os").environ, PYTHONPATH=str(SCENES.parent)))
    assert done.returncode == 0, done.stderr
    import json

    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert (result["before"]["count"], result["before"]["cached"]) == (1, 0)
    assert (result["after"]["count"], result["after"]["cached"]) == (1, 1)
    module = result["after"]["list"][0]["module"]
    assert module in result["dirs"] and result["before"]["list"][0]["module"] == module
