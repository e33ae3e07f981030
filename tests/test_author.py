"""warp_light.usd.author, the USD authoring kit: shapes wind as documented, the stage holds
exactly what was asked, and tools/make_scenes.py (built on it) reproduces scenes/ byte for byte.

Expected values are derived by hand: a face's normal is the cross product of two edges (USD's
rightHanded winding), a sphere's outward normal is its point minus its centre.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdShade

from warp_light.usd import author

REPO = Path(__file__).resolve().parents[1]


def face_normals(mesh: author.MeshArrays) -> np.ndarray:
    """Unit normals of each face from its first three corners (counter-clockwise: outward)."""
    starts = np.concatenate([[0], np.cumsum(mesh.face_vertex_counts)[:-1]])
    a, b, c = (mesh.points[mesh.face_vertex_indices[starts + k]] for k in range(3))
    normals = np.cross(b - a, c - a)
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def test_grid_xy_faces_plus_z_and_runs_along_x_first():
    grid = author.grid_xy(4, 3, spacing=0.5, origin=(1.0, 2.0, -3.0))
    assert grid.points.shape == (12, 3) and list(grid.face_vertex_counts) == [4] * 6
    np.testing.assert_array_equal(grid.points[5], [1.5, 2.5, -3.0])  # row 1, column 1
    np.testing.assert_allclose(face_normals(grid), np.tile([0.0, 0.0, 1.0], (6, 1)))
    np.testing.assert_array_equal(grid.normals, np.tile([0.0, 0.0, 1.0], (12, 1)))


def test_grid_xz_faces_plus_y_and_is_centred():
    grid = author.grid_xz(2.0, 4.0, 2, 4, height=0.5)
    np.testing.assert_allclose(grid.points.min(axis=0), [-1.0, 0.5, -2.0])
    np.testing.assert_allclose(grid.points.max(axis=0), [1.0, 0.5, 2.0])
    np.testing.assert_allclose(face_normals(grid), np.tile([0.0, 1.0, 0.0], (8, 1)), atol=1e-12)


def test_uv_sphere_faces_point_outwards_from_its_centre():
    centre = np.array([1.0, -2.0, 0.5])
    sphere = author.uv_sphere(2.0, 12, 6, center=centre)
    np.testing.assert_allclose(np.linalg.norm(sphere.points - centre, axis=1), 2.0)
    np.testing.assert_allclose(sphere.normals, (sphere.points - centre) / 2.0, atol=1e-12)
    starts = np.concatenate([[0], np.cumsum(sphere.face_vertex_counts)[:-1]])
    face_centres = np.array([sphere.points[sphere.face_vertex_indices[s:s + n]].mean(axis=0)
                             for s, n in zip(starts, sphere.face_vertex_counts)])
    assert np.all(np.einsum("ij,ij->i", face_normals(sphere), face_centres - centre) > 0)
    assert sphere.face_vertex_counts.sum() == sphere.face_vertex_indices.size == 12 * 3 * 2 + 12 * 4 * 4


def test_quad_xy_faces_plus_z():
    quad = author.quad_xy(origin=(0.0, 1.0, 2.0), size=2.0)
    np.testing.assert_array_equal(quad.points[2], [2.0, 3.0, 2.0])
    np.testing.assert_allclose(face_normals(quad), [[0.0, 0.0, 1.0]])


def test_a_stage_holds_what_was_asked_and_nothing_else():
    stage = author.create_stage(None, up_axis="Z", meters_per_unit=0.01, default_prim="/World")
    quad = author.quad_xy()
    mesh = author.define_mesh(stage, "/World/Quad", quad.points, quad.face_vertex_counts, quad.face_vertex_indices)
    author.set_normals(mesh, [[0.0, 0.0, 1.0]] * 4, "vertex")
    material = author.define_preview_material(stage, "/World/Looks/Red", {"diffuseColor": (1.0, 0.0, 0.0), "roughness": 0.25})
    author.set_gl_material(material, specular=(0.5, 0.5, 0.5), shininess=12.0)
    author.bind_material(mesh, material)
    light = author.define_light(stage, "/World/Spot", "SphereLight", intensity=2.0)
    author.set_gl_attenuation(light, (1.0, 0.5, 0.25))
    author.apply_shaping(light, cone_angle=30.0)
    author.add_transform_ops(light, translate=(0.0, 0.0, 5.0))

    assert UsdGeom.GetStageUpAxis(stage) == "Z" and UsdGeom.GetStageMetersPerUnit(stage) == 0.01
    assert stage.GetDefaultPrim().GetPath() == "/World"
    assert mesh.GetSubdivisionSchemeAttr().Get() == "none" and not mesh.GetDoubleSidedAttr().HasAuthoredValue()
    assert list(mesh.GetFaceVertexIndicesAttr().Get()) == [0, 1, 2, 3] and mesh.GetNormalsInterpolation() == "vertex"
    bound, _ = UsdShade.MaterialBindingAPI(mesh.GetPrim()).ComputeBoundMaterial()
    assert bound.GetPath() == "/World/Looks/Red"
    shader = author.preview_surface_shader(material)
    assert shader.GetIdAttr().Get() == "UsdPreviewSurface" and shader.GetPath() == "/World/Looks/Red/Surface"
    assert {i.GetBaseName(): i.Get() for i in shader.GetInputs()} == {"diffuseColor": Gf.Vec3f(1, 0, 0), "roughness": 0.25}
    assert material.GetPrim().GetAttribute("gl:shininess").Get() == 12.0
    assert not material.GetPrim().GetAttribute("gl:ambient")  # not asked for: not authored
    prim = light.GetPrim()
    assert prim.GetAttribute("gl:attenuation").Get() == Gf.Vec3f(1.0, 0.5, 0.25)
    assert not prim.GetAttribute("inputs:color").HasAuthoredValue() and prim.GetAttribute("inputs:intensity").Get() == 2.0
    assert prim.GetAttribute("inputs:shaping:cone:angle").Get() == 30.0
    assert not prim.GetAttribute("inputs:shaping:focus").HasAuthoredValue()
    world = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default())
    assert world.ExtractTranslation() == Gf.Vec3d(0.0, 0.0, 5.0)


def test_a_preview_input_the_specification_lacks_is_refused():
    stage = author.create_stage(None)
    with pytest.raises(ValueError, match="no input diffuse"):
        author.define_preview_material(stage, "/M", {"diffuse": (1.0, 1.0, 1.0)})


def test_look_at_points_minus_z_at_the_target():
    matrix = author.look_at((1.0, 2.0, 3.0), (1.0, 2.0, -7.0))
    np.testing.assert_allclose(np.array(matrix.TransformDir(Gf.Vec3d(0, 0, -1))), [0.0, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(np.array(matrix.ExtractTranslation()), [1.0, 2.0, 3.0])


def test_the_kit_imports_neither_warp_nor_the_engine():
    """It ships in the package for preview materials: the USD layer never imports Warp."""
    tree = ast.parse((REPO / "warp_light" / "usd" / "author.py").read_text())
    imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
    imported |= {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module}
    assert imported == {"__future__", "math", "collections.abc", "typing", "numpy", "pxr"}


@pytest.mark.slow
def test_make_scenes_reproduces_the_sample_scenes_byte_for_byte(tmp_path):
    done = subprocess.run([sys.executable, str(REPO / "tools" / "make_scenes.py"), "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    expected = sorted(path for path in (REPO / "scenes").glob("*.usda") if ".lit." not in path.name)
    assert sorted(path.name for path in tmp_path.glob("*.usda")) == [path.name for path in expected]
    for path in expected:
        assert (tmp_path / path.name).read_bytes() == path.read_bytes(), path.name
