"""usd.time.is_time_sampled: the layers-only negative agrees with asking every attribute.

The reference is ``ValueMightBeTimeVarying`` on every attribute of every prim (instance
proxies included), what the function did before its fast path; each case below is built so
that one source of variation (samples, a spline, value clips) is the only one on the stage.
"""

from __future__ import annotations


import pytest
from pxr import Sdf, Ts, Usd, UsdGeom

from tools.support.assets import asset_and_scene_files
from warp_light.usd import time as time_module
from warp_light.usd.time import _layer_may_animate as layer_may_animate
from warp_light.usd.time import is_time_sampled, opening_time

FILES = asset_and_scene_files()


@pytest.fixture(autouse=True, params=["as_is", "layers_first"])
def path_taken(request, monkeypatch):
    """Each case on both paths: small stages ask their attributes directly; with the threshold at
    0 every stage is answered from its layers first."""
    if request.param == "layers_first":
        monkeypatch.setattr(time_module, "_FEW_PRIMS", 0)
    return request.param


def every_attribute_asked(stage: Usd.Stage) -> bool:
    traversal = Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))
    return any(attribute.ValueMightBeTimeVarying() for prim in traversal for attribute in prim.GetAttributes())


def sphere_stage() -> tuple[Usd.Stage, Usd.Attribute]:
    stage = Usd.Stage.CreateInMemory()
    sphere = UsdGeom.Sphere.Define(stage, "/World/Ball")
    return stage, sphere.GetRadiusAttr()


def test_a_stage_without_samples_is_not_time_sampled():
    stage, radius = sphere_stage()
    radius.Set(2.0)
    assert not is_time_sampled(stage) and not every_attribute_asked(stage)
    assert opening_time(stage) == Usd.TimeCode.Default()


def test_one_time_sample_does_not_vary_but_two_do():
    stage, radius = sphere_stage()
    radius.Set(2.0, 5.0)
    assert not is_time_sampled(stage) and not every_attribute_asked(stage)  # one sample: constant
    radius.Set(3.0, 6.0)
    assert is_time_sampled(stage) and every_attribute_asked(stage)


def test_a_stronger_default_hides_weaker_samples():
    weak = Sdf.Layer.CreateAnonymous(".usda")
    weak_stage = Usd.Stage.Open(weak)
    radius = UsdGeom.Sphere.Define(weak_stage, "/Ball").GetRadiusAttr()
    radius.Set(1.0, 1.0)
    radius.Set(2.0, 2.0)
    root = Sdf.Layer.CreateAnonymous(".usda")
    root.subLayerPaths.append(weak.identifier)
    stage = Usd.Stage.Open(root)
    assert is_time_sampled(stage)
    stage.SetEditTarget(Usd.EditTarget(root))
    stage.GetPrimAtPath("/Ball").GetAttribute("radius").Set(4.0)  # a default in the stronger layer
    assert not every_attribute_asked(stage)
    assert not is_time_sampled(stage)


def test_a_spline_alone_varies():
    stage, radius = sphere_stage()
    spline = Ts.Spline()
    spline.SetKnot(Ts.Knot(time=0.0, value=1.0))
    spline.SetKnot(Ts.Knot(time=10.0, value=2.0))
    radius.SetSpline(spline)
    assert not stage.GetRootLayer().ListAllTimeSamples()  # the samples alone would say no
    assert layer_may_animate(stage.GetRootLayer())
    # the answer is usd-core's own: 26.x resolves splines (the attribute may vary), 25.2 only stores them
    assert is_time_sampled(stage) == every_attribute_asked(stage) == radius.ValueMightBeTimeVarying()
    if Usd.GetVersion() >= (0, 26, 0):
        assert is_time_sampled(stage)


def test_value_clips_alone_vary(tmp_path):
    clip = Sdf.Layer.CreateNew(str(tmp_path / "clip.usda"))
    clip_stage = Usd.Stage.Open(clip)
    clip_radius = UsdGeom.Sphere.Define(clip_stage, "/Ball").GetRadiusAttr()
    clip_radius.Set(1.0, 0.0)
    clip_radius.Set(3.0, 10.0)
    clip.Save()
    stage = Usd.Stage.CreateNew(str(tmp_path / "root.usda"))
    ball = UsdGeom.Sphere.Define(stage, "/Ball").GetPrim()
    clips = Usd.ClipsAPI(ball)
    clips.SetClipAssetPaths([Sdf.AssetPath("./clip.usda")])
    clips.SetClipPrimPath("/Ball")
    clips.SetClipActive([(0.0, 0.0)])
    clips.SetClipTimes([(0.0, 0.0), (10.0, 10.0)])
    root = stage.GetRootLayer()
    # the root layer's own evidence is its clip metadata (the clip layer may not be open yet)
    assert not root.ListAllTimeSamples() and layer_may_animate(root)
    assert every_attribute_asked(stage)
    assert is_time_sampled(stage)


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_agrees_with_asking_every_attribute(path):
    stage = Usd.Stage.Open(str(path), Usd.Stage.LoadAll)
    assert is_time_sampled(stage) == every_attribute_asked(stage)
