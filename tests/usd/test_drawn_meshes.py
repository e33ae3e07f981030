"""Issue 13 items 2, 5, 6, 7 and 13: the meshes shaded are those usdview draws, where and when
usdview draws them.

* PointInstancer prototypes: usdImaging culls a PointInstancer's subtree from direct drawing
  (pxr/usdImaging/usdImaging/pointInstancerAdapter.cpp, ShouldCullChildren returns true).
* Typed non-imageable prims cut their subtree (primAdapter.cpp, ShouldCullSubtree).
* Purposes: usdview shows "default" and "proxy" geometry by default
  (pxr/usdImaging/usdviewq/viewSettingsDataModel.py: displayGuide False, displayProxy True,
  displayRender False).
* Time: usdview opens a time-sampled stage at its start time code, else at 0
  (pxr/usdImaging/usdviewq/appController.py, _UpdateTimeSamples).
* UsdSkel: the skinned pose, as UsdSkel's linear blend skinning gives it (worked by hand below).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, UsdSkel

import warp_light as wl
from warp_light import Light, LightModel
from warp_light.cli import main
from warp_light.reference import shade_reference
from warp_light.usd.author import bind_material, define_preview_material
from warp_light.usd.time import opening_time

TOLERANCE = 2e-6
QUAD_POINTS = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]


def quad(stage, path, points=QUAD_POINTS):
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.GetPointsAttr().Set(points)
    mesh.GetFaceVertexCountsAttr().Set([4])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3])
    return mesh


def gl_light(stage, path="/Sun"):
    """A GL-authored DistantLight along +Z (intensity 1 as GL's white)."""
    sun = UsdLux.DistantLight.Define(stage, path)
    sun.GetIntensityAttr().Set(1.0)
    sun.GetPrim().CreateAttribute("gl:ambient", Sdf.ValueTypeNames.Color3f, custom=True).Set(Gf.Vec3f(0, 0, 0))
    return sun


def shaded_paths(stage, **options):
    return [result.path for result in wl.shade_stage(stage, **options)]


class Log(list):
    def __call__(self, message):
        self.append(message)


# --- PointInstancer prototypes and non-imageable subtrees ----------------------------------------


def test_point_instancer_prototypes_are_not_shaded_and_warned_once_per_instancer(stage):
    quad(stage, "/World/Plain")
    instancer = UsdGeom.PointInstancer.Define(stage, "/World/Forest")
    quad(stage, "/World/Forest/Prototypes/Tree/Trunk")
    quad(stage, "/World/Forest/Prototypes/Tree/Crown")
    outside = quad(stage, "/World/Rock")  # a prototype outside the instancer is drawn as itself too
    instancer.CreatePrototypesRel().SetTargets([Sdf.Path("/World/Forest/Prototypes/Tree"), outside.GetPath()])
    instancer.CreateProtoIndicesAttr([0, 0, 1])
    instancer.CreatePositionsAttr([(0, 0, 0), (5, 0, 0), (9, 0, 0)])
    gl_light(stage)
    log = Log()
    assert shaded_paths(stage, warn=log) == ["/World/Plain", "/World/Rock"]
    skipped = [m for m in log if "PointInstancer" in m]
    assert len(skipped) == 1 and "/World/Forest" in skipped[0] and "2 prototype mesh(es) are not shaded" in skipped[0], log


def test_a_mesh_under_a_typed_non_imageable_prim_is_not_drawn(stage):
    quad(stage, "/World/Drawn")
    UsdShade.Material.Define(stage, "/World/Looks/M")
    quad(stage, "/World/Looks/M/Preview")  # usdImaging's ShouldCullSubtree: under a Material
    stage.DefinePrim("/World/Untyped")
    quad(stage, "/World/Untyped/Kept")  # an untyped prim does not cut its subtree
    gl_light(stage)
    assert shaded_paths(stage, warn=Log()) == ["/World/Drawn", "/World/Untyped/Kept"]


# --- purposes -------------------------------------------------------------------------------------


def _purpose_stage(stage):
    for purpose in ("default", "render", "proxy", "guide"):
        mesh = quad(stage, f"/World/{purpose.capitalize()}")
        if purpose != "default":
            mesh.CreatePurposeAttr(purpose)
    guides = UsdGeom.Xform.Define(stage, "/World/Guides")
    guides.CreatePurposeAttr("guide")
    quad(stage, "/World/Guides/Inherits")  # no purpose of its own: the ancestor's guide
    gl_light(stage)


def test_purposes_default_to_usdviews_default_and_proxy(stage):
    _purpose_stage(stage)
    assert shaded_paths(stage, warn=Log()) == ["/World/Default", "/World/Proxy"]


def test_purposes_option_chooses_and_guides_inherit(stage):
    _purpose_stage(stage)
    assert shaded_paths(stage, purposes="guide", warn=Log()) == ["/World/Guide", "/World/Guides/Inherits"]
    assert len(shaded_paths(stage, purposes=("default", "render", "proxy", "guide"), warn=Log())) == 5
    with pytest.raises(ValueError, match="purposes"):
        wl.shade_stage(stage, purposes="default,hidden")


def test_cli_purposes(tmp_path, capsys):
    stage = Usd.Stage.CreateNew(str(tmp_path / "scene.usda"))
    _purpose_stage(stage)
    stage.GetRootLayer().Save()
    assert main(["shade", str(tmp_path / "scene.usda"), "-o", str(tmp_path / "a.usda"), "--purposes", "render"]) == 0
    assert ": 1 meshes" in capsys.readouterr().out
    written = Usd.Stage.Open(str(tmp_path / "a.usda"))
    lit = [p.GetPath() for p in written.Traverse() if UsdGeom.PrimvarsAPI(p).GetPrimvar("displayColor").HasAuthoredValue()]
    assert lit == [Sdf.Path("/World/Render")]
    assert main(["shade", str(tmp_path / "scene.usda"), "-o", str(tmp_path / "b.usda"), "--purposes", "everything"]) == 2
    assert "purposes" in capsys.readouterr().err


# --- time ------------------------------------------------------------------------------------------


def _animated(stage, *, time_range=True):
    """A quad under an xform with time samples only, and a quad whose points have time samples only."""
    xform = UsdGeom.Xform.Define(stage, "/World/Moving")
    translate = xform.AddTranslateOp()
    translate.Set(Gf.Vec3d(0, 0, -1), 1.0)
    translate.Set(Gf.Vec3d(0, 0, -9), 10.0)
    quad(stage, "/World/Moving/Q")
    sampled = UsdGeom.Mesh.Define(stage, "/World/Sampled")
    sampled.GetFaceVertexCountsAttr().Set([4])
    sampled.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3])
    sampled.GetPointsAttr().Set([(x + 2, y, z) for x, y, z in QUAD_POINTS], 1.0)
    sampled.GetPointsAttr().Set([(x + 2, y, z - 5) for x, y, z in QUAD_POINTS], 10.0)
    if time_range:
        stage.SetStartTimeCode(1.0)
        stage.SetEndTimeCode(10.0)
    light = UsdLux.SphereLight.Define(stage, "/Light")  # attenuation 1/d^2: the colours see the distance
    light.GetPrim().CreateAttribute("gl:attenuation", Sdf.ValueTypeNames.Float3, custom=True).Set(Gf.Vec3f(0, 0, 1))
    light.AddTranslateOp().Set(Gf.Vec3d(0.5, 0.5, 1.0))


def _lit_at(points, light_position=(0.5, 0.5, 1.0)):
    light = Light(position=(*light_position, 1.0), attenuation=(0, 0, 1))
    return shade_reference(np.asarray(points, float), np.tile([0, 0, 1.0], (4, 1)), [light], model=LightModel()).color[:, :3]


@pytest.mark.parametrize("time_range, opening", [(True, 1.0), (False, 0.0)])
def test_a_time_sampled_stage_is_shaded_where_usdview_opens_it(stage, time_range, opening):
    _animated(stage, time_range=time_range)
    results = {r.path: r for r in wl.shade_stage(stage, warn=Log())}
    assert sorted(results) == ["/World/Moving/Q", "/World/Sampled"]  # neither skipped nor at the origin
    # at 0 the samples hold their first value (t = 1): the same positions either way
    moved = [(x, y, z - 1) for x, y, z in QUAD_POINTS]
    np.testing.assert_allclose(results["/World/Moving/Q"].colors, _lit_at(moved), atol=TOLERANCE)
    np.testing.assert_allclose(results["/World/Sampled"].colors, _lit_at([(x + 2, y, z) for x, y, z in QUAD_POINTS]), atol=TOLERANCE)
    assert opening_time(stage) == Usd.TimeCode(opening)


def test_shade_file_says_which_time_it_chose(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "anim.usda"))
    _animated(stage)
    stage.GetRootLayer().Save()
    summary = wl.shade_file(tmp_path / "anim.usda", tmp_path / "lit.usda", warn=Log())
    assert summary.opening_time == 1.0 and "at time 1 (the stage is time-sampled" in summary.line()
    explicit = wl.shade_file(tmp_path / "anim.usda", tmp_path / "lit10.usda", time=10.0, warn=Log())
    assert explicit.opening_time is None and "at time" not in explicit.line()


def test_a_static_stage_stays_at_the_default_time(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "static.usda"))
    quad(stage, "/Q")
    gl_light(stage)
    stage.GetRootLayer().Save()
    summary = wl.shade_file(tmp_path / "static.usda", tmp_path / "lit.usda", warn=Log())
    assert summary.opening_time is None
    written = Usd.Stage.Open(str(tmp_path / "lit.usda"))
    colors = UsdGeom.PrimvarsAPI(written.GetPrimAtPath("/Q")).GetPrimvar("displayColor").GetAttr()
    assert colors.GetNumTimeSamples() == 0 and colors.Get() is not None  # a default value


# --- UsdSkel ---------------------------------------------------------------------------------------


def _skinned_quad(stage, *, animated=False):
    """Joint "a" at rest, joint "a/b" animated +2 along Z (to +4 at t = 10 when animated);
    points 0, 1 weighted 1 to "a", points 2, 3 to "a/b"; bind and rest transforms identity."""
    UsdSkel.Root.Define(stage, "/Root")
    skeleton = UsdSkel.Skeleton.Define(stage, "/Root/Skel")
    skeleton.CreateJointsAttr(["a", "a/b"])
    skeleton.CreateBindTransformsAttr([Gf.Matrix4d(1), Gf.Matrix4d(1)])
    skeleton.CreateRestTransformsAttr([Gf.Matrix4d(1), Gf.Matrix4d(1)])
    animation = UsdSkel.Animation.Define(stage, "/Root/Skel/Anim")
    animation.CreateJointsAttr(["a", "a/b"])
    translations = animation.CreateTranslationsAttr()
    if animated:
        translations.Set([Gf.Vec3f(0, 0, 0), Gf.Vec3f(0, 0, 0)], 0.0)
        translations.Set([Gf.Vec3f(0, 0, 0), Gf.Vec3f(0, 0, 4)], 10.0)
    else:
        translations.Set([Gf.Vec3f(0, 0, 0), Gf.Vec3f(0, 0, 2)])
    animation.CreateRotationsAttr([Gf.Quatf(1, 0, 0, 0)] * 2)
    animation.CreateScalesAttr([Gf.Vec3h(1, 1, 1)] * 2)
    UsdSkel.BindingAPI.Apply(skeleton.GetPrim()).CreateAnimationSourceRel().SetTargets([animation.GetPath()])
    mesh = quad(stage, "/Root/Mesh")
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
    binding.CreateJointIndicesPrimvar(False, 1).Set([0, 0, 1, 1])
    binding.CreateJointWeightsPrimvar(False, 1).Set([1.0] * 4)
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1))
    light = UsdLux.SphereLight.Define(stage, "/Light")
    light.GetPrim().CreateAttribute("gl:attenuation", Sdf.ValueTypeNames.Float3, custom=True).Set(Gf.Vec3f(0, 0, 1))
    light.AddTranslateOp().Set(Gf.Vec3d(0.5, 0.5, 3.0))
    return mesh


def _skinned_expected(lift):
    # linear blend skinning with identity bind transforms: each point moves with its one joint
    points = np.array([(0, 0, 0), (1, 0, 0), (1, 1, lift), (0, 1, lift)], float)
    normal = np.array([0.0, -lift, 1.0]) / math.hypot(lift, 1.0)  # (1, 0, 0) x (0, 1, lift), a planar quad
    light = Light(position=(0.5, 0.5, 3.0, 1.0), attenuation=(0, 0, 1))
    return shade_reference(points, np.tile(normal, (4, 1)), [light]).color[:, :3]


def test_a_skinned_mesh_is_lit_in_its_skinned_pose_and_the_stage_is_restored(stage):
    mesh = _skinned_quad(stage)
    layers = list(stage.GetSessionLayer().subLayerPaths)
    (result,) = wl.shade_stage(stage, warn=Log())
    np.testing.assert_allclose(result.colors, _skinned_expected(2.0), atol=TOLERANCE)
    assert np.abs(_skinned_expected(2.0) - _skinned_expected(0.0)).max() > 0.05  # the rest pose differs
    assert list(stage.GetSessionLayer().subLayerPaths) == layers
    assert list(mesh.GetPointsAttr().Get()) == [Gf.Vec3f(*p) for p in QUAD_POINTS]


def test_an_animated_skin_is_baked_at_the_shaded_time(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "skin.usda"))
    _skinned_quad(stage, animated=True)
    stage.GetRootLayer().Save()
    summary = wl.shade_file(tmp_path / "skin.usda", tmp_path / "lit.usda", frames="0:10:5", warn=Log())
    assert summary.frames == 3
    written = Usd.Stage.Open(str(tmp_path / "lit.usda"))
    colors = UsdGeom.PrimvarsAPI(written.GetPrimAtPath("/Root/Mesh")).GetPrimvar("displayColor").GetAttr()
    for time, lift in ((0.0, 0.0), (5.0, 2.0), (10.0, 4.0)):  # translations interpolate linearly
        np.testing.assert_allclose(np.array(colors.Get(time)), _skinned_expected(lift), atol=TOLERANCE, err_msg=str(time))
    text = written.GetRootLayer().ExportToString()
    assert "points" not in text and "xformOp" not in text and "Xform" not in text  # nothing of the bake is written


# --- cameras and de-instancing (notes) -------------------------------------------------------------


def _specular(stage, mesh):
    bind_material(mesh, define_preview_material(stage, "/M", {"roughness": 0.3}))


def test_no_camera_is_noted_where_the_viewer_matters_even_with_strict(stage):
    mesh = quad(stage, "/Q")
    gl_light(stage)
    log = Log()
    wl.shade_stage(stage, warn=log)  # GL's default material: no specular, one-sided: the eye does not matter
    assert not any("no camera" in m for m in log)
    _specular(stage, mesh)
    log = Log()
    wl.shade_stage(stage, warn=log, strict=True)
    noted = [m for m in log if "no camera" in m]
    assert len(noted) == 1 and "specular highlights" in noted[0] and "GL's default eye" in noted[0]


def test_several_cameras_note_the_first_is_taken(stage):
    quad(stage, "/Q")
    gl_light(stage)
    for name in ("Main", "Side", "Top"):
        UsdGeom.Camera.Define(stage, f"/Cameras/{name}")
    log = Log()
    wl.shade_stage(stage, warn=log)
    noted = [m for m in log if "cameras" in m]
    assert len(noted) == 1 and "3 cameras; the viewer is the first, /Cameras/Main" in noted[0] and "/Cameras/Side" in noted[0]
    log = Log()
    wl.shade_stage(stage, camera="/Cameras/Top", warn=log)
    assert not any("cameras" in m for m in log)


def test_de_instancing_is_counted(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "instances.usda"))
    quad(stage, "/Prototype/Q")
    for name in ("A", "B", "C"):
        prim = stage.DefinePrim(f"/World/{name}")
        prim.GetReferences().AddInternalReference("/Prototype")
        prim.SetInstanceable(True)
    gl_light(stage)
    stage.GetRootLayer().Save()
    log = Log()
    wl.shade_file(tmp_path / "instances.usda", tmp_path / "lit.usda", warn=log)
    noted = [m for m in log if "non-instanceable" in m]
    assert len(noted) == 1 and "3 instance(s) made non-instanceable" in noted[0], log
