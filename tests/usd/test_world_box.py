"""usd.stage.MeshGeometry.world_box: the world points' per-column extremes, taken from the stored
points' where that is exact (a transform without a linear part), for culling's box."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Usd, UsdGeom, Vt

from warp_light.arrays import column_range
from warp_light.culling import DeferredBounds
from warp_light.usd import author
from warp_light.usd.stage import read_mesh

DEFAULT = Usd.TimeCode.Default()


def mesh_stage(points: np.ndarray, **transform):
    stage = Usd.Stage.CreateInMemory()
    count = points.shape[0] - points.shape[0] % 3
    mesh = author.define_mesh(stage, "/M", points, [3] * (count // 3), list(range(count)), subdivision_scheme=UsdGeom.Tokens.none)
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(points))
    author.add_transform_ops(mesh, **transform)
    return stage


def read(stage):
    return read_mesh(stage, stage.GetPrimAtPath("/M"), DEFAULT, UsdGeom.XformCache(DEFAULT), warn=print)


@pytest.mark.parametrize("rows", [3, 4098, 20_001])
@pytest.mark.parametrize("translate", [None, (0.0, 0.0, 0.0), (1e8 + 0.1, -3.3, 7e-3), (-2.5e15, 1.0, 0.0)])
def test_the_box_is_the_world_points_extremes_exactly(rows, translate):
    # points of many magnitudes: the sums round, and the extremes must round the same way
    generator = np.random.default_rng(rows)
    points = (generator.standard_normal((rows, 3)) * 10.0 ** generator.integers(-3, 6, (rows, 1))).astype(np.float32)
    geometry = read(mesh_stage(points, translate=translate))
    low, high = column_range(geometry.points)
    assert geometry.world_box is not None
    np.testing.assert_array_equal(geometry.world_box[0], low)
    np.testing.assert_array_equal(geometry.world_box[1], high)
    # culling's box from it is the one it would reduce from the world points
    given = DeferredBounds(geometry.points, geometry.normals, box=geometry.world_box)
    reduced = DeferredBounds(geometry.points, geometry.normals)
    for part in ("low", "high", "center", "radius"):
        assert getattr(given, part) == getattr(reduced, part)


@pytest.mark.parametrize("transform", [{"scale": (2.0, 2.0, 2.0)}, {"rotate_xyz": (0.0, 0.0, 30.0)}])
def test_a_linear_part_leaves_the_box_to_culling(transform):
    points = np.arange(36, dtype=np.float32).reshape(12, 3)
    assert read(mesh_stage(points, **transform)).world_box is None


def test_a_non_finite_point_is_still_named():
    points = np.zeros((6, 3), dtype=np.float32)
    points[4, 1] = np.nan
    with pytest.raises(ValueError, match=r"/M\.points: element 4 is not finite"):
        read(mesh_stage(points, translate=(1.0, 2.0, 3.0)))
