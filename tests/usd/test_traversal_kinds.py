"""usd.traversal.drawn_mesh_prims decides per type name once: the same meshes as asking each prim.

The reference asks every prim (IsA PointInstancer, typed but not Imageable, IsA Mesh), as the
traversal did before it cached those answers by type name.
"""

from __future__ import annotations


import pytest
from pxr import Usd, UsdGeom, UsdShade

from tools.support.assets import asset_and_scene_files
from warp_light.usd.traversal import DEFAULT_PURPOSES, drawn_mesh_prims

FILES = asset_and_scene_files()
DEFAULT = Usd.TimeCode.Default()


def asked_per_prim(stage, time=DEFAULT, purposes=DEFAULT_PURPOSES):
    found = []
    iterator = iter(Usd.PrimRange(stage.GetPseudoRoot(), Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)))
    for prim in iterator:
        if prim.IsPseudoRoot():
            continue
        if prim.IsA(UsdGeom.PointInstancer) or (prim.GetTypeName() and not prim.IsA(UsdGeom.Imageable)):
            iterator.PruneChildren()
            continue
        if not prim.IsA(UsdGeom.Mesh):
            continue
        imageable = UsdGeom.Imageable(prim)
        if imageable.ComputeVisibility(time) != UsdGeom.Tokens.invisible and imageable.ComputePurpose() in purposes:
            found.append(prim.GetPath())
    return found


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_the_drawn_meshes_of_every_asset_and_scene(path):
    stage = Usd.Stage.Open(str(path), Usd.Stage.LoadAll)
    assert [prim.GetPath() for prim in drawn_mesh_prims(stage, DEFAULT)] == asked_per_prim(stage)


def test_types_decide_alike_wherever_they_appear():
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.Mesh.Define(stage, "/A/Mesh")
    UsdGeom.PointInstancer.Define(stage, "/A/Instancer")
    UsdGeom.Mesh.Define(stage, "/A/Instancer/Prototype")
    UsdShade.Material.Define(stage, "/A/Look")
    UsdGeom.Mesh.Define(stage, "/A/Look/Hidden")  # under a non-imageable typed prim: culled
    UsdGeom.Mesh.Define(stage, "/B/Mesh")
    UsdGeom.Mesh.Define(stage, "/B/Guide").CreatePurposeAttr(UsdGeom.Tokens.guide)
    UsdGeom.Mesh.Define(stage, "/B/Off").MakeInvisible()
    UsdGeom.PointInstancer.Define(stage, "/B/Instancer2")
    UsdGeom.Mesh.Define(stage, "/B/Instancer2/Prototype")
    stage.DefinePrim("/C/Typeless/Mesh", "Mesh")
    expected = asked_per_prim(stage)
    assert [str(p) for p in expected] == ["/A/Mesh", "/B/Mesh", "/C/Typeless/Mesh"]
    assert [prim.GetPath() for prim in drawn_mesh_prims(stage, DEFAULT)] == expected
