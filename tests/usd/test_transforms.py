"""usd/transforms.py: may_overflow against the transformed points themselves."""

import numpy as np
import pytest

from warp_light.usd.transforms import may_overflow, transform_points


def matrix(scale: float, shift: float) -> np.ndarray:
    m = np.eye(4) * scale
    m[3, :3] = shift
    m[3, 3] = 1.0
    return m


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("scale, shift", [(1.0, 0.0), (1e250, 0.0), (1e270, 0.0), (1.0, 1.7e308), (1e-300, 1e-300), (1e290, 1.0)])
def test_may_overflow_is_false_only_when_no_point_can_overflow(dtype, scale, shift):
    finfo = np.finfo(dtype)
    for points in (np.array([[1.0, -2.0, 3.0]], dtype), np.array([[finfo.max, -finfo.max, 0.0]], dtype)):
        with np.errstate(over="ignore"):
            world = transform_points(points, matrix(scale, shift))
        if not may_overflow(points, matrix(scale, shift)):
            assert np.isfinite(world).all()
        if not np.isfinite(world).all():
            assert may_overflow(points, matrix(scale, shift))


def test_float32_points_under_a_moderate_transform_need_no_check():
    """float32 points are bounded by their type: no pass over them decides it."""
    points = np.full((4, 3), np.finfo(np.float32).max, dtype=np.float32)
    assert not may_overflow(points, matrix(1e200, 1e200))
    assert may_overflow(points.astype(np.float64) * 1e100, matrix(1e200, 0.0))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_transform_points_is_the_row_vector_product(dtype):
    rng = np.random.default_rng(5)
    points = rng.normal(size=(50, 3)).astype(dtype)
    translation = matrix(1.0, 0.0)
    translation[3, :3] = (1.5, -2.25, 1e8)
    general = translation.copy()
    general[:3, :3] = rng.normal(size=(3, 3))
    for m in (translation, general):
        expected = points.astype(np.float64) @ m[:3, :3] + m[3, :3]
        world = transform_points(points, m)
        assert world.dtype == np.float64 and not np.shares_memory(world, points)
        np.testing.assert_array_equal(world, expected)
