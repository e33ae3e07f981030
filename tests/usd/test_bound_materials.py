"""materials._bound_materials (one ComputeBoundMaterials per purpose over many prims) gives
each prim what _bound_material (ComputeBoundMaterial per prim) gives it.

The stage mixes what usdview's resolution distinguishes: preview-purpose and full-purpose
bindings, all-purpose ones (preview falls back to them), a binding inherited from an ancestor,
bindingStrength strongerThanDescendants, a collection binding, a dangling target and no
binding at all; the expected Material of each subset is also written out by hand.
"""

from __future__ import annotations

from pxr import Sdf, Usd, UsdGeom, UsdShade

from warp_light.usd import materials


def _stage():
    stage = Usd.Stage.CreateInMemory()
    made = {name: UsdShade.Material.Define(stage, f"/Looks/{name}") for name in ("A", "B", "C", "D")}
    root = UsdGeom.Xform.Define(stage, "/World")
    mesh = UsdGeom.Mesh.Define(stage, "/World/Mesh")
    subsets = {}
    for name in ("preview", "full", "all", "inherited", "none", "dangling", "collection"):  # under the mesh
        subsets[name] = UsdGeom.Subset.Define(stage, f"/World/Mesh/{name}")
    api = UsdShade.MaterialBindingAPI.Apply
    api(subsets["preview"].GetPrim()).Bind(made["A"], materialPurpose=UsdShade.Tokens.preview)
    api(subsets["preview"].GetPrim()).Bind(made["B"], materialPurpose=UsdShade.Tokens.full)
    api(subsets["full"].GetPrim()).Bind(made["C"], materialPurpose=UsdShade.Tokens.full)
    only_full = UsdGeom.Subset.Define(stage, "/Other/onlyFull")  # no all-purpose binding above it: full is asked
    api(only_full.GetPrim()).Bind(made["C"], materialPurpose=UsdShade.Tokens.full)
    subsets["onlyFull"] = only_full
    api(subsets["all"].GetPrim()).Bind(made["D"])
    api(mesh.GetPrim()).Bind(made["B"])  # inherited by the subsets without their own
    subsets["dangling"].GetPrim().CreateRelationship("material:binding").SetTargets([Sdf.Path("/Looks/Missing")])
    api(subsets["dangling"].GetPrim())
    collection = Usd.CollectionAPI.Apply(root.GetPrim(), "picked")
    collection.GetIncludesRel().AddTarget(subsets["collection"].GetPath())
    api(root.GetPrim()).Bind(collection, made["C"], "picked", bindingStrength=UsdShade.Tokens.strongerThanDescendants)
    return stage, subsets, mesh


def test_together_is_one_by_one():
    stage, subsets, mesh = _stage()
    prims = [mesh.GetPrim()] + [subset.GetPrim() for subset in subsets.values()]
    together = materials._bound_materials(prims)
    one_by_one = [materials._bound_material(prim) for prim in prims]
    assert together == one_by_one
    by_name = dict(zip(["mesh", *subsets], [None if prim is None else str(prim.GetPath()) for prim in together]))
    # "full": purpose preview falls back to the all-purpose binding the mesh gives it before full is asked;
    # "dangling": its own binding is the nearest, and its target is no Material: nothing (not the mesh's);
    # "collection": the collection binding on /World, stronger than descendants, wins over the mesh's
    assert by_name == {
        "mesh": "/Looks/B", "preview": "/Looks/A", "full": "/Looks/B", "all": "/Looks/D", "inherited": "/Looks/B",
        "none": "/Looks/B", "dangling": None, "collection": "/Looks/C", "onlyFull": "/Looks/C",
    }


def test_nothing_bound_anywhere_is_none():
    stage = Usd.Stage.CreateInMemory()
    prims = [UsdGeom.Subset.Define(stage, f"/M/s{number}").GetPrim() for number in range(3)]
    assert materials._bound_materials(prims) == [None, None, None]
    assert materials._bound_materials([]) == []
