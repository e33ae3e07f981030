"""usd.material_copies: a Material built from the same specs as one walked takes its walk.

The reference is the Material walked on its own (no run cache shared with its copies): every
field of its SurfaceInputs and its GL material must come out the same, on every Material of
every asset and sample scene, and on hand-built stages where the specs alone do not decide
(a connection that leaves the Material, a reference arc below it, value clips above it).
"""

from __future__ import annotations

from dataclasses import fields

import pytest
from pxr import Sdf, Usd, UsdShade

from tools.support.assets import ASSETS, asset_and_scene_files
from warp_light.usd import material_copies, preview_surface

FILES = asset_and_scene_files()
DEFAULT = Usd.TimeCode.Default()


def materials_of(stage):
    return [p for p in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()) if p.IsA(UsdShade.Material)]


def comparable(entry: preview_surface.SurfaceInputs):
    """Every field of a SurfaceInputs as plain values (textures without their run state)."""
    def source(input_source):
        texture = input_source.texture
        texture_fields = None if texture is None else tuple(
            (f.name, getattr(texture, f.name)) for f in fields(texture) if f.compare)
        return (input_source.kind, input_source.node, input_source.node_id, input_source.output, input_source.varname,
                input_source.width, input_source.fallback, texture_fields)

    shader = None if entry.shader is None else str(entry.shader.GetPath())
    return (shader, entry.values, {name: source(s) for name, s in entry.sources.items()}, entry.problems, entry.messages)


def assert_copies_match_own_walks(stage):
    shared = {}
    for material in materials_of(stage):
        taken = preview_surface.surface_inputs(material, DEFAULT, cache=shared)
        alone = preview_surface.surface_inputs(material, DEFAULT, cache={})
        assert comparable(taken) == comparable(alone), material.GetPath()
        seen_shared, seen_alone = [], []
        assert (preview_surface.material_from_usd(material, DEFAULT, seen_shared.append, cache=shared)
                == preview_surface.material_from_usd(material, DEFAULT, seen_alone.append, cache={}))
        assert seen_shared == seen_alone
    return shared


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_every_material_of_the_assets_maps_as_its_own_walk(path):
    assert_copies_match_own_walks(Usd.Stage.Open(str(path), Usd.Stage.LoadAll))


def test_the_vehicle_kit_wheels_take_the_body_materials_walks():
    path = ASSETS / "usd-wg/Vehicles/USD_Mini_Car_Kit/assets/vehicles/formula/asset/formulaFullAsset.usda"
    if not path.is_file():
        pytest.skip("shared/assets is beside the clone")
    stage = Usd.Stage.Open(str(path), Usd.Stage.LoadAll)
    shared = assert_copies_match_own_walks(stage)
    records = shared[preview_surface._COPIES]
    assert len(materials_of(stage)) == 16 and len(records) == 4  # red, two greys, window: each walked once
    assert all(record[3] for record in records.values() if record[3] is not None)


_LIBRARY = """#usda 1.0
def Scope "Proto" {
    def Material "M" {
        token outputs:surface.connect = </Proto/M/Surface.outputs:surface>
        def Shader "Surface" {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </Proto/%s.outputs:rgb>
            token outputs:surface
        }
        def Shader "Tex" {
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @%s@
            float3 outputs:rgb
        }
    }
    def Shader "Tex" {
        uniform token info:id = "UsdUVTexture"
        asset inputs:file = @%s@
        float4 inputs:scale = (0.5, 0.5, 0.5, 1)
        float3 outputs:rgb
    }
}
"""


@pytest.fixture
def texture(tmp_path):
    from PIL import Image

    path = tmp_path / "swatch.png"
    Image.new("RGB", (2, 2), (51, 102, 204)).save(path)
    return path


def _library_stage(texture, target: str, copies=("/A", "/B")):
    library = Sdf.Layer.CreateAnonymous(".usda")
    library.ImportFromString(_LIBRARY % (target, texture, texture))
    stage = Usd.Stage.CreateInMemory()
    for path in copies:
        stage.DefinePrim(path).GetReferences().AddReference(library.identifier, "/Proto")
    return stage, library


def test_copies_inside_their_material_are_taken(texture):
    stage, _library = _library_stage(texture, "M/Tex")
    shared = assert_copies_match_own_walks(stage)
    assert material_copies.portable(stage.GetPrimAtPath("/A/M"))
    entry = shared[("surface inputs", "/B/M", None, True)]
    assert entry.copy_of == "/A/M"
    assert entry.sources["diffuseColor"].node == "/B/M/Tex" and entry.sources["diffuseColor"].texture.node == "/B/M/Tex"
    assert [record[0] for record in shared[preview_surface._COPIES].values()] == ["/A/M"]


def test_a_connection_leaving_the_material_is_not_portable(texture):
    stage, _library = _library_stage(texture, "Tex")  # /Proto/Tex: outside the Material, inside each copy's own /X/Tex
    assert not material_copies.portable(stage.GetPrimAtPath("/A/M"))
    shared = assert_copies_match_own_walks(stage)
    assert shared[("surface inputs", "/B/M", None, True)].sources["diffuseColor"].node == "/B/Tex"


def test_a_reference_below_the_material_is_not_portable(texture):
    stage, library = _library_stage(texture, "M/Tex")
    library.GetPrimAtPath("/Proto/M/Tex").referenceList.Prepend(Sdf.Reference(primPath="/Proto/Tex"))
    assert not material_copies.portable(stage.GetPrimAtPath("/A/M"))
    assert_copies_match_own_walks(stage)


def test_a_material_referenced_itself_has_its_own_key(texture):
    """/B/M references the Material itself, /A the Scope above it: /B/M's own spec (holding the
    arc) is in its stack, so the keys differ and each is walked."""
    stage, library = _library_stage(texture, "M/Tex", copies=("/A",))
    stage.DefinePrim("/B")
    stage.DefinePrim("/B/M").GetReferences().AddReference(library.identifier, "/Proto/M")
    assert material_copies.spec_key(stage.GetPrimAtPath("/A/M")) != material_copies.spec_key(stage.GetPrimAtPath("/B/M"))
    assert_copies_match_own_walks(stage)


def test_clips_above_a_material_stop_its_copies(tmp_path, texture):
    stage, _library = _library_stage(texture, "M/Tex")
    Usd.ClipsAPI(stage.GetPrimAtPath("/B")).SetClipAssetPaths([Sdf.AssetPath(str(tmp_path / "clip.usda"))])
    known = {}
    assert material_copies.clipped(stage.GetPrimAtPath("/B/M"), known)
    assert not material_copies.clipped(stage.GetPrimAtPath("/A/M"), known)
    shared = assert_copies_match_own_walks(stage)
    assert [record[0] for record in shared[preview_surface._COPIES].values()] == ["/A/M"]
    assert shared[("surface inputs", "/B/M", None, True)].copy_of is None  # walked: clips reach it


def test_a_stage_with_expression_variables_takes_no_copies(texture):
    stage, _library = _library_stage(texture, "M/Tex")
    stage.GetRootLayer().expressionVariables = {"LOOK": "a"}
    assert not material_copies.stage_allows(stage)
    shared = assert_copies_match_own_walks(stage)
    assert [record[3] for record in shared[preview_surface._COPIES].values()] == [False]
    assert shared[("surface inputs", "/B/M", None, True)].copy_of is None


def test_materials_under_instances_map_as_their_own_walks(texture):
    stage, _library = _library_stage(texture, "M/Tex", copies=())
    library_identifier = _library.identifier
    for name in ("P", "Q", "R"):
        prim = stage.DefinePrim(f"/{name}")
        prim.GetReferences().AddReference(library_identifier, "/Proto")
        prim.SetInstanceable(name != "R")
    proxies = [stage.GetPrimAtPath(f"/{name}/M") for name in "PQ"]
    assert all(prim.IsInstanceProxy() for prim in proxies)
    shared = assert_copies_match_own_walks(stage)
    assert shared[("surface inputs", "/Q/M", None, True)].sources["diffuseColor"].node == "/Q/M/Tex"
