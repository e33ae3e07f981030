"""usd.stage.read_mesh: authored normals under a translation or uniform scale are passed as stored.

Their directions are the world normals' (the normal matrix is a positive scalar), so the
array is not widened nor normalized (``MeshGeometry.unit_normals`` False): the engine normalizes
every normal (GL_NORMALIZE). The colours must then be the float64 reference's on the
normalized rows, whatever the authored lengths; other transforms still normalize.
"""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

import warp_light as wl
from warp_light.pipeline import shade_stage
from warp_light.reference import shade_reference
from warp_light.usd import author
from warp_light.usd.stage import read_mesh

DEFAULT = Usd.TimeCode.Default()

#: 16 authored normals of lengths 0.25 to 4 (float32 exact), facing the light above, a zero one
#: and one too short to have a direction (squared length below 2^-126: zero, both here and in
#: the engine)
NORMALS = np.array(
    [(0.0, 0.0, 2.0), (0.0, 3.0, 4.0), (0.5, 0.0, 0.5), (0.0, 0.0, 0.25), (1.0, 1.0, 1.0), (0.0, -0.75, 1.0),
     (4.0, 0.0, 3.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1e-20), (-1.0, 0.5, 2.0), (0.0, 0.0, 1.0), (0.25, 0.25, 0.5),
     (0.0, 2.0, 0.0), (-3.0, 0.0, 4.0), (0.0, 0.0, -1.0), (1.5, -1.5, 3.0)], dtype=np.float32)


def grid_stage(transform: dict):
    stage = Usd.Stage.CreateInMemory()
    arrays = author.grid_xy(4, 4, spacing=1.0 / 3.0)
    mesh = author.define_mesh(stage, "/M", arrays.points, arrays.face_vertex_counts, arrays.face_vertex_indices,
                              subdivision_scheme=UsdGeom.Tokens.none)
    author.set_normals(mesh, NORMALS, UsdGeom.Tokens.vertex)
    author.add_transform_ops(mesh, **transform)
    author.bind_material(mesh.GetPrim(), author.define_preview_material(stage, "/Red", {"diffuseColor": (0.8, 0.1, 0.1)}))
    light = UsdLux.SphereLight.Define(stage, "/Light")
    light.AddTranslateOp().Set(Gf.Vec3d(3.0, 0.5, 2.0))
    light.GetPrim().CreateAttribute("gl:attenuation", Sdf.ValueTypeNames.Float3, custom=True).Set(Gf.Vec3f(1, 0, 0.1))
    return stage, np.asarray(arrays.points, dtype=np.float64)


def read(stage):
    return read_mesh(stage, stage.GetPrimAtPath("/M"), DEFAULT, UsdGeom.XformCache(DEFAULT), warn=print)


@pytest.mark.parametrize("transform", [{"translate": (5.0, -2.0, 1.0)}, {"translate": (1.0, 0.0, 0.0), "scale": (3.0, 3.0, 3.0)}])
def test_normals_under_a_translation_or_uniform_scale_are_the_authored_array(transform):
    geometry = read(grid_stage(transform)[0])
    assert geometry.unit_normals is False
    assert geometry.normals.dtype == np.float32 and not geometry.normals.flags.writeable
    np.testing.assert_array_equal(geometry.normals, NORMALS)


def test_normals_under_a_rotation_are_carried_and_normalized():
    geometry = read(grid_stage({"rotate_xyz": (90.0, 0.0, 0.0)})[0])
    assert geometry.unit_normals is True
    # about X by 90 degrees: (x, y, z) -> (x, -z, y), then unit (zero where there is no direction)
    rotated = np.stack([NORMALS[:, 0], -NORMALS[:, 2], NORMALS[:, 1]], axis=1).astype(np.float64)
    lengths = np.linalg.norm(rotated, axis=1)
    expected = np.divide(rotated, lengths[:, None], out=np.zeros_like(rotated), where=lengths[:, None] ** 2 >= 2.0**-126)
    np.testing.assert_allclose(geometry.normals, expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize("precision, tolerance", [("fp16", 5e-3), ("fp32", 2e-6), ("fp64", 6e-8)])  # fp64: float32 colours, half an ulp; fp16: tests/test_engine.py's
@pytest.mark.parametrize("specialize", [True, False])
def test_colours_of_unnormalized_authored_normals_are_the_references(precision, tolerance, specialize):
    """The float64 reference on hand-made world arrays (it normalizes any length itself) and GL
    parameters: UsdPreviewSurface ambient = diffuse = diffuseColor, specular 0.04, shininess 30
    at the fallback roughness (as tests/test_pipeline.py derives them); GL's default light model."""
    offset = np.array([5.0, -2.0, 1.0])
    stage, points = grid_stage({"translate": tuple(offset)})
    (result,) = shade_stage(stage, precision=precision, specialize=specialize, warn=lambda message: None)
    light = wl.Light(position=(3.0, 0.5, 2.0, 1.0), attenuation=(1, 0, 0.1))
    red = wl.Material(ambient=(0.8, 0.1, 0.1, 1), diffuse=(0.8, 0.1, 0.1, 1), specular=(0.04, 0.04, 0.04, 1), shininess=30.0)
    reference = shade_reference(points + offset, NORMALS.astype(np.float64), [light], red).color
    np.testing.assert_allclose(result.colors, reference[:, :3], rtol=0, atol=tolerance)
    # the zero and the too-short normal get ambient only, as GL gives a normal of no direction
    np.testing.assert_allclose(result.colors[[7, 8]], np.tile(0.2 * np.array([0.8, 0.1, 0.1]), (2, 1)), atol=tolerance)
