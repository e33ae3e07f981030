"""usd.lights.light_prims: UsdLux's C++ light list answers "no lights"; the traversal the rest.

The reference is the Python traversal the function always did (prims with LightAPI among the
active, loaded, defined, non-abstract prims, instance proxies included, in traversal order).
"""

from __future__ import annotations


import pytest
from pxr import Sdf, Usd, UsdLux

from tools.support.assets import asset_and_scene_files
from warp_light.usd.lights import light_prims

FILES = asset_and_scene_files()
TRAVERSAL = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)


def traversed(stage):
    return [prim.GetPath() for prim in Usd.PrimRange.Stage(stage, TRAVERSAL) if prim.HasAPI(UsdLux.LightAPI)]


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_the_light_prims_of_every_asset_and_scene(path):
    stage = Usd.Stage.Open(str(path), Usd.Stage.LoadAll)
    assert [prim.GetPath() for prim in light_prims(stage)] == traversed(stage)


def test_lights_that_are_not_drawn_are_not_found(tmp_path):
    payload = Sdf.Layer.CreateNew(str(tmp_path / "payload.usda"))
    payload_stage = Usd.Stage.Open(payload)
    UsdLux.SphereLight.Define(payload_stage, "/Rig/Key")
    payload_stage.SetDefaultPrim(payload_stage.GetPrimAtPath("/Rig"))
    payload.Save()
    stage = Usd.Stage.CreateNew(str(tmp_path / "root.usda"), load=Usd.Stage.LoadNone)
    stage.DefinePrim("/Unloaded").GetPayloads().AddPayload(str(tmp_path / "payload.usda"))
    UsdLux.DistantLight.Define(stage, "/Off/Sun").GetPrim().GetParent().SetActive(False)
    stage.DefinePrim("/Class", "").SetSpecifier(Sdf.SpecifierClass)
    UsdLux.RectLight.Define(stage, "/Class/Abstract")
    UsdLux.LightFilter.Define(stage, "/Filter")
    assert UsdLux.LightListAPI(stage.GetPseudoRoot()).ComputeLightList(UsdLux.LightListAPI.ComputeModeIgnoreCache)
    assert light_prims(stage) == [] == traversed(stage)
    stage.Load("/Unloaded")
    assert [prim.GetPath() for prim in light_prims(stage)] == traversed(stage) == [Sdf.Path("/Unloaded/Key")]


def test_instanced_lights_are_found_in_traversal_order():
    stage = Usd.Stage.CreateInMemory()
    UsdLux.SphereLight.Define(stage, "/Proto/Lamp")
    for name in ("B", "A"):
        prim = stage.DefinePrim(f"/{name}")
        prim.GetReferences().AddInternalReference("/Proto")
        prim.SetInstanceable(True)
    found = [str(prim.GetPath()) for prim in light_prims(stage)]
    assert found == ["/Proto/Lamp", "/B/Lamp", "/A/Lamp"] and [Sdf.Path(p) for p in found] == traversed(stage)
