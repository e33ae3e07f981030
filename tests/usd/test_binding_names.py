"""usd.materials reads direct bindings by relationship name: the names UsdShade gives them."""

from __future__ import annotations

from pxr import Usd, UsdShade

from warp_light.usd import materials


def test_direct_binding_names_are_usdshades():
    stage = Usd.Stage.CreateInMemory()
    binding = UsdShade.MaterialBindingAPI.Apply(stage.DefinePrim("/Mesh", "Mesh"))
    purposes = (UsdShade.Tokens.allPurpose, UsdShade.Tokens.preview, UsdShade.Tokens.full)
    assert materials._DIRECT_BINDINGS == tuple(binding.GetDirectBindingRel(purpose).GetName() for purpose in purposes)


def test_each_dangling_direct_binding_warns_once_naming_its_relationship():
    stage = Usd.Stage.CreateInMemory()
    mesh = stage.DefinePrim("/Mesh", "Mesh")
    stage.DefinePrim("/NotAMaterial", "Scope")
    mesh.CreateRelationship("material:binding").SetTargets(["/Missing"])
    mesh.CreateRelationship("material:binding:preview").SetTargets(["/NotAMaterial"])
    mesh.CreateRelationship("material:binding:full").SetTargets([])
    seen = []
    found = materials.read_mesh_materials(mesh, Usd.TimeCode.Default(), warn=seen.append)
    assert seen == [
        "/Mesh.material:binding: targets /Missing, which is not a Material on the stage; ignored",
        "/Mesh.material:binding:preview: targets /NotAMaterial, which is not a Material on the stage; ignored",
    ]
    assert found.material_paths == [""]  # GL's default material
