"""warp_light.usd.topology against independent per-face loops (Newell's formula written out).

The expected values are computed face by face in plain Python/numpy from the definitions:
Newell's area vector 1/2 sum_i p_i x p_{i+1} over the face's corners (in the original,
untranslated coordinates), the centroid as the mean of the corners, and smooth normals as
the per-point sum of the area vectors of the faces around it.
"""

from __future__ import annotations

import numpy as np
import pytest

from warp_light.usd import topology


def _newell(corner_points: np.ndarray) -> np.ndarray:
    total = np.zeros(3)
    for i in range(len(corner_points)):
        total += np.cross(corner_points[i], corner_points[(i + 1) % len(corner_points)])
    return 0.5 * total if len(corner_points) >= 3 else np.zeros(3)


def _mesh(counts, point_count=40, seed=0, offset=0.0):
    rng = np.random.default_rng(seed)
    counts = np.asarray(counts, dtype=np.int64)
    points = rng.normal(size=(point_count, 3)) + offset
    indices = rng.integers(0, point_count, int(counts.sum()))
    return points, counts, indices


def _by_loops(points, counts, indices):
    areas, centroids, start = [], [], 0
    for count in counts:
        corner_points = points[indices[start:start + count]]
        areas.append(_newell(corner_points))
        centroids.append(corner_points.mean(axis=0) if count else np.zeros(3))
        start += count
    return np.array(areas).reshape(-1, 3), np.array(centroids).reshape(-1, 3)


@pytest.mark.parametrize("counts", [
    [3] * 30,                 # all triangles: the (b - a) x (c - a) path
    [4] * 30,                 # all quads: the diagonal path
    [5] * 12,                 # one size, general path
    [3, 4, 5, 6, 3, 8, 4],    # mixed
    [3, 0, 4, 2, 1, 5],       # faces of 0, 1 and 2 corners: zero area
    [2] * 5,
])
def test_area_vectors_and_centroids_match_newell_face_by_face(counts):
    points, counts, indices = _mesh(counts)
    expected_areas, expected_centroids = _by_loops(points, counts, indices)
    np.testing.assert_allclose(topology.face_area_vectors(points, counts, indices), expected_areas, rtol=0, atol=1e-13)
    np.testing.assert_allclose(topology.face_centroids(points, counts, indices), expected_centroids, rtol=0, atol=1e-14)


def test_a_face_far_from_the_origin_keeps_its_area():
    """Translation invariance: at an offset of 1e7 the area vector of a unit square is still
    (0, 0, 1) to about 1e-9 (the classic p_i x p_{i+1} sum would cancel ~1e14-sized terms)."""
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64) + 1e7
    for counts in ([4], [4, 3]):
        points = np.vstack([square, square[:3]])
        indices = np.arange(sum(counts))
        area = topology.face_area_vectors(points, np.array(counts), indices)
        np.testing.assert_allclose(area[0], [0.0, 0.0, 1.0], atol=1e-8)


def test_point_sums_add_every_corner_of_a_point():
    indices = np.array([0, 1, 2, 2, 1, 3])
    values = np.arange(18, dtype=np.float64).reshape(6, 3)
    expected = np.zeros((5, 3))
    for corner, point in enumerate(indices):
        expected[point] += values[corner]
    np.testing.assert_array_equal(topology.point_sums(values, indices, 5), expected)


def test_face_starts_and_corner_faces():
    counts = np.array([3, 0, 4, 1])
    np.testing.assert_array_equal(topology.face_starts(counts), [0, 3, 3, 7])
    np.testing.assert_array_equal(topology.corner_faces(counts), [0, 0, 0, 2, 2, 2, 2, 3])
    assert topology.uniform_face_size(np.array([4, 4])) == 4
    assert topology.uniform_face_size(np.array([4, 3])) == 0
    assert topology.uniform_face_size(np.array([], dtype=np.int64)) == 0


def _storm_smooth_by_loops(points, counts, indices, excluded=None):
    """Hd_SmoothNormals written out: per corner (next - p) x (prev - p), added to its point."""
    sums, start = np.zeros((points.shape[0], 3)), 0
    for face, count in enumerate(counts):
        if count >= 3 and not (excluded is not None and excluded[face]):
            for k in range(count):
                here = points[indices[start + k]]
                following = points[indices[start + (k + 1) % count]]
                preceding = points[indices[start + (k - 1) % count]]
                sums[indices[start + k]] += np.cross(following - here, preceding - here)
        start += count
    return sums


@pytest.mark.parametrize("counts", [[3] * 30, [4] * 30, [5] * 12, [3, 4, 5, 6, 3, 8, 4], [3, 0, 4, 2, 1, 5], [2] * 5])
@pytest.mark.parametrize("with_holes", [False, True])
def test_smooth_point_normals_match_storms_corner_crosses_point_by_point(counts, with_holes):
    points, counts, indices = _mesh(counts, seed=4)
    excluded = (np.arange(counts.shape[0]) % 3 == 1) if with_holes else None
    np.testing.assert_allclose(
        topology.smooth_point_normals(points, counts, indices, excluded), _storm_smooth_by_loops(points, counts, indices, excluded),
        rtol=0, atol=1e-12,
    )
