"""The sample scenes in scenes/: each opens and is a well-formed, lit, framed scene.

Independent checks straight on the composed stage with usd-core (no warp_light code), so
that a broken scene is caught here rather than as a confusing failure elsewhere.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdLux, UsdShade

SCENES = Path(__file__).resolve().parent.parent / "scenes"
SCENE_NAMES = ["distant_sphere", "point_lights", "spotlights", "two_sided", "subsets", "animated_light", "bunny"]


@pytest.fixture(scope="module", params=SCENE_NAMES)
def stage(request) -> Usd.Stage:
    path = SCENES / f"{request.param}.usda"
    assert path.is_file(), f"missing sample scene {path}"
    opened = Usd.Stage.Open(str(path))
    assert opened is not None
    return opened


def meshes(stage):
    return [UsdGeom.Mesh(prim) for prim in stage.Traverse() if prim.IsA(UsdGeom.Mesh)]


def lights(stage):
    return [prim for prim in stage.Traverse() if prim.HasAPI(UsdLux.LightAPI)]


def test_every_listed_scene_is_in_the_readme():
    readme = (SCENES / "README.md").read_text()
    on_disk = sorted(path.stem for path in SCENES.glob("*.usda"))
    assert on_disk == sorted(SCENE_NAMES)
    for name in SCENE_NAMES:
        assert f"{name}.usda" in readme


def test_stage_metadata(stage):
    assert stage.GetDefaultPrim().IsValid()
    assert UsdGeom.GetStageUpAxis(stage) in (UsdGeom.Tokens.y, UsdGeom.Tokens.z)
    assert stage.HasAuthoredMetadata("metersPerUnit")
    assert stage.HasAuthoredMetadata("upAxis")


def test_has_a_camera_that_sees_the_meshes(stage):
    cameras = [UsdGeom.Camera(prim) for prim in stage.Traverse() if prim.IsA(UsdGeom.Camera)]
    assert cameras
    time = stage.GetStartTimeCode()
    frustum = cameras[0].GetCamera(time).frustum
    bounds = UsdGeom.BBoxCache(time, [UsdGeom.Tokens.default_]).ComputeWorldBound(stage.GetPseudoRoot())
    center = bounds.ComputeCentroid()
    # The centre of the scene is in front of the camera and inside its view frustum.
    assert frustum.Intersects(Gf.Vec3d(center))


def test_has_lights_with_finite_non_negative_parameters(stage):
    found = lights(stage)
    assert any(not prim.IsA(UsdLux.DomeLight) for prim in found), "no light other than a dome"
    for prim in found:
        light = UsdLux.LightAPI(prim)
        color = np.array(light.GetColorAttr().Get(), dtype=float)
        intensity = light.GetIntensityAttr().Get()
        assert np.all(np.isfinite(color)) and np.all(color >= 0.0)
        assert math.isfinite(intensity) and intensity > 0.0
        attenuation = prim.GetAttribute("gl:attenuation")
        if attenuation:
            k = np.array(attenuation.Get(), dtype=float)
            assert k.shape == (3,) and np.all(k >= 0.0) and np.any(k > 0.0)


def test_mesh_topology_and_points(stage):
    found = meshes(stage)
    assert found
    for mesh in found:
        path = mesh.GetPath()
        points = np.array(mesh.GetPointsAttr().Get(), dtype=float)
        counts = np.array(mesh.GetFaceVertexCountsAttr().Get())
        indices = np.array(mesh.GetFaceVertexIndicesAttr().Get())
        assert len(points) > 0 and np.all(np.isfinite(points)), path
        assert np.all(counts >= 3), path
        assert counts.sum() == len(indices), path
        assert indices.min() >= 0 and indices.max() < len(points), path
        normals = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("normals")
        if normals and normals.HasValue():
            values = np.array(normals.ComputeFlattened(), dtype=float)
            expected = {"constant": 1, "uniform": len(counts), "vertex": len(points), "varying": len(points),
                        "faceVarying": len(indices)}[normals.GetInterpolation()]
            assert len(values) == expected, path
            assert np.allclose(np.linalg.norm(values, axis=1), 1.0, atol=1e-4), path


def test_windings_agree_with_authored_normals(stage):
    """Each face's winding (right-handed) points the same way as its authored vertex normals."""
    for mesh in meshes(stage):
        normals = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("normals")
        if not (normals and normals.HasValue()):
            continue
        points = np.array(mesh.GetPointsAttr().Get(), dtype=float)
        counts = np.array(mesh.GetFaceVertexCountsAttr().Get())
        indices = np.array(mesh.GetFaceVertexIndicesAttr().Get())
        values = np.array(normals.ComputeFlattened(), dtype=float)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        first, second, third = indices[starts], indices[starts + 1], indices[starts + 2]
        face_normal = np.cross(points[second] - points[first], points[third] - points[first])
        if normals.GetInterpolation() == "constant":
            vertex_normal = np.broadcast_to(values[0], face_normal.shape)
        else:
            vertex_normal = values[first] + values[second] + values[third]
        assert np.all(np.einsum("ij,ij->i", face_normal, vertex_normal) > 0.0), mesh.GetPath()


def test_surfaces_have_preview_materials(stage):
    for mesh in meshes(stage):
        material, _ = UsdShade.MaterialBindingAPI(mesh.GetPrim()).ComputeBoundMaterial()
        subsets = UsdShade.MaterialBindingAPI(mesh.GetPrim()).GetMaterialBindSubsets()
        assert material or subsets, f"{mesh.GetPath()} has no material"
        bound = [material] if material else []
        bound += [UsdShade.MaterialBindingAPI(s.GetPrim()).ComputeBoundMaterial()[0] for s in subsets]
        for each in bound:
            shader = each.ComputeSurfaceSource()[0]
            assert shader.GetIdAttr().Get() == "UsdPreviewSurface"


def test_spotlight_cone_edges_cross_the_fine_plane():
    stage = Usd.Stage.Open(str(SCENES / "spotlights.usda"))
    floor = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Floor"))
    cache = UsdGeom.XformCache()
    to_world = np.array(cache.GetLocalToWorldTransform(floor.GetPrim()))
    points = np.array(floor.GetPointsAttr().Get(), dtype=float) @ to_world[:3, :3] + to_world[3, :3]
    assert len(floor.GetFaceVertexCountsAttr().Get()) >= 200 * 200
    spots = [prim for prim in lights(stage) if prim.HasAPI(UsdLux.ShapingAPI)]
    assert len(spots) >= 2
    for prim in spots:
        matrix = cache.GetLocalToWorldTransform(prim)
        position = np.array(matrix.ExtractTranslation())
        axis = -np.array(matrix.TransformDir(Gf.Vec3d(0, 0, 1)).GetNormalized())
        cone = UsdLux.ShapingAPI(prim).GetShapingConeAngleAttr().Get()
        to_points = points - position
        cosine = to_points @ axis / np.linalg.norm(to_points, axis=1)
        inside = cosine >= math.cos(math.radians(cone))
        # Some plane vertices inside and some outside the cone, and the edge is not at the rim.
        assert 100 < inside.sum() < 0.5 * len(points), prim.GetPath()


def test_subsets_bind_different_materials():
    stage = Usd.Stage.Open(str(SCENES / "subsets.usda"))
    for path in ("/World/Sphere", "/World/Cube"):
        binding = UsdShade.MaterialBindingAPI(stage.GetPrimAtPath(path))
        subsets = binding.GetMaterialBindSubsets()
        assert len(subsets) >= 3
        materials = {UsdShade.MaterialBindingAPI(s.GetPrim()).ComputeBoundMaterial()[0].GetPath() for s in subsets}
        assert len(materials) == len(subsets)
        faces = len(UsdGeom.Mesh(stage.GetPrimAtPath(path)).GetFaceVertexCountsAttr().Get())
        valid, reason = UsdGeom.Subset.ValidateSubsets(subsets, faces, binding.GetMaterialBindSubsetsFamilyType())
        assert valid, reason


def test_two_sided_surface_is_open_and_double_sided():
    stage = Usd.Stage.Open(str(SCENES / "two_sided.usda"))
    tube = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Tube"))
    assert tube.GetDoubleSidedAttr().Get() is True
    indices = np.array(tube.GetFaceVertexIndicesAttr().Get())
    counts = np.array(tube.GetFaceVertexCountsAttr().Get())
    # Open: some edges belong to one face only.
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    edges = {}
    for start, count in zip(starts, counts):
        face = indices[start:start + count]
        for a, b in zip(face, np.roll(face, -1)):
            key = (min(a, b), max(a, b))
            edges[key] = edges.get(key, 0) + 1
    assert any(uses == 1 for uses in edges.values())
    # The camera sees both sides: some faces face it, some face away.
    camera = UsdGeom.Camera(stage.GetPrimAtPath("/World/Camera")).GetCamera(Usd.TimeCode.Default())
    eye = np.array(camera.frustum.GetPosition())
    world = np.array(UsdGeom.XformCache().GetLocalToWorldTransform(tube.GetPrim()))
    points = np.array(tube.GetPointsAttr().Get(), dtype=float)
    points = points @ world[:3, :3] + world[3, :3]
    a, b, c = points[indices[starts]], points[indices[starts + 1]], points[indices[starts + 2]]
    facing = np.einsum("ij,ij->i", np.cross(b - a, c - a), eye - a)
    assert (facing > 0).sum() > 100 and (facing < 0).sum() > 100


def test_animated_light_moves_over_frames_1_to_24():
    stage = Usd.Stage.Open(str(SCENES / "animated_light.usda"))
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (1, 24)
    light = stage.GetPrimAtPath("/World/Lights/Orbit")
    positions = {frame: np.array(UsdGeom.Xformable(light).ComputeLocalToWorldTransform(frame).ExtractTranslation())
                 for frame in range(1, 25)}
    assert len({tuple(np.round(p, 6)) for p in positions.values()}) == 24
    for mesh in meshes(stage):
        assert mesh.GetPointsAttr().GetNumTimeSamples() == 0


def test_bunny_references_the_bundled_asset_with_its_license():
    stage = Usd.Stage.Open(str(SCENES / "bunny.usda"))
    bunny = stage.GetPrimAtPath("/World/Bunny/bunny")
    assert bunny.IsA(UsdGeom.Mesh)
    assert len(UsdGeom.Mesh(bunny).GetFaceVertexCountsAttr().Get()) > 10000
    assert (SCENES / "assets" / "LICENSE-warp.md").read_text().count("Apache License") >= 1
    assert len([p for p in lights(stage) if not p.IsA(UsdLux.DomeLight)]) >= 3


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_scene_shades_to_sensible_colours(name, tmp_path):
    """Shaded with the defaults, every mesh gets finite colours in [0, 1], neither black nor blown out."""
    from warp_light.pipeline import shade_file

    output = tmp_path / f"{name}.lit.usda"
    shade_file(SCENES / f"{name}.usda", output, warn=lambda message: None)
    shaded = Usd.Stage.Open(str(output))
    count = 0
    for mesh in meshes(shaded):
        primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("displayColor")
        colors = np.array(primvar.ComputeFlattened(), dtype=float)
        assert colors.ndim == 2 and colors.shape[1] == 3 and len(colors) > 0, mesh.GetPath()
        assert np.all(np.isfinite(colors)) and colors.min() >= 0.0 and colors.max() <= 1.0, mesh.GetPath()
        saturated_any = np.mean(np.any(colors >= 0.999, axis=1))
        saturated_all = np.mean(np.all(colors >= 0.999, axis=1))
        assert saturated_any < 0.05 and saturated_all < 0.01, f"{mesh.GetPath()}: blown out ({saturated_any:.1%} of vertices clip)"
        assert 0.05 < colors.mean() < 0.8, f"{mesh.GetPath()}: mean colour {colors.mean():.3f}"
        count += 1
    assert count == len(meshes(Usd.Stage.Open(str(SCENES / f"{name}.usda"))))
