"""Polygon-mesh arithmetic in bulk: face area vectors, centroids, smooth normals (numpy only).

A mesh's faces are contiguous runs of ``faceVertexIndices`` (``faceVertexCounts`` long each),
so per-face sums are ``np.add.reduceat`` over those runs, and meshes of one face size (all
triangles, all quads: nearly every production mesh) reshape to ``(F, k, 3)`` and need no
grouping at all. Every function here is a whole-array operation: no Python loop runs per
face or per point.

Smooth normals are Storm's (``pxr/imaging/hd/smoothNormals.cpp``, ``Hd_SmoothNormals``, what
usdview draws for a subdivided mesh's cage): per point, the sum over the corners that use it of
``(next - p) x (prev - p)``, ``next`` and ``prev`` the corner's neighbours around its face.

Area vectors are Newell's: half the sum over a face's edges of ``p_i x p_{i+1}``, whose length
is the face's area and whose direction is the right-hand normal of its winding. They are
computed on the corners *relative to the face's first corner* (translation-invariant, and
precise far from the origin), which gives the same vector as the classic formula; for
triangles that is ``(b - a) x (c - a) / 2`` and for quads ``(c - a) x (d - b) / 2``, both
exact expressions of Newell's sum.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "face_starts",
    "corner_faces",
    "face_area_vectors",
    "face_centroids",
    "point_sums",
    "smooth_point_normals",
    "uniform_face_size",
]


def face_starts(counts: np.ndarray) -> np.ndarray:
    """(F,) index of each face's first corner in faceVertexIndices."""
    starts = np.empty(counts.shape[0], dtype=np.int64)
    if counts.shape[0]:
        starts[0] = 0
        np.cumsum(counts[:-1], out=starts[1:])
    return starts


def corner_faces(counts: np.ndarray) -> np.ndarray:
    """(C,) the face of every corner."""
    return np.repeat(np.arange(counts.shape[0], dtype=np.int64), counts)


def uniform_face_size(counts: np.ndarray) -> int:
    """The common vertex count of every face, or 0 if faces differ in size (or there are none)."""
    if counts.shape[0] == 0:
        return 0
    first = int(counts[0])
    return first if bool((counts == first).all()) else 0


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b on (..., 3) arrays (faster than np.cross on large arrays)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _segment_sums(rows: np.ndarray, starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Per face, the sum of its contiguous run of ``rows``; zero for faces of no corner."""
    if rows.shape[0] == 0:
        return np.zeros((counts.shape[0],) + rows.shape[1:], dtype=rows.dtype)
    nonempty = counts > 0
    sums = np.zeros((counts.shape[0],) + rows.shape[1:], dtype=rows.dtype)
    # reduceat sums rows[start_i : start_{i+1}]; empty faces are left out of its index list
    sums[nonempty] = np.add.reduceat(rows, starts[nonempty], axis=0)
    return sums


def face_area_vectors(points: np.ndarray, counts: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """(F, 3) Newell area vectors: length = area, direction = the winding's right-hand normal.

    Faces of fewer than three corners have a zero vector.

    Args:
        points: (P, 3) float64 points.
        counts: (F,) faceVertexCounts (validated: non-negative, summing to len(indices)).
        indices: (C,) faceVertexIndices (validated: in range).
    """
    face_count = counts.shape[0]
    size = uniform_face_size(counts)
    if size == 3:
        corners = points[indices].reshape(face_count, 3, 3)
        return 0.5 * _cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    if size == 4:
        corners = points[indices].reshape(face_count, 4, 3)
        return 0.5 * _cross(corners[:, 2] - corners[:, 0], corners[:, 3] - corners[:, 1])
    if size and size < 3:
        return np.zeros((face_count, 3))
    starts = face_starts(counts)
    corner_face = corner_faces(counts)
    corner_points = points[indices]
    relative = corner_points - corner_points[starts][corner_face]  # from the face's first corner
    # the next corner around each face: +1, wrapping at the face's end
    following = np.arange(1, indices.shape[0] + 1, dtype=np.int64)
    ends = starts + counts - 1
    has_corners = counts > 0
    following[ends[has_corners]] = starts[has_corners]
    crosses = _cross(relative, relative[following]) if indices.shape[0] else np.zeros((0, 3))
    area = 0.5 * _segment_sums(crosses, starts, counts)
    area[counts < 3] = 0.0
    return area


def face_centroids(points: np.ndarray, counts: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """(F, 3) mean of each face's corner points (zero for a face of no corner)."""
    face_count = counts.shape[0]
    size = uniform_face_size(counts)
    if size:
        corners = points[indices].reshape(face_count, size, 3)
        total = corners[:, 0].copy()
        for k in range(1, size):  # a loop over the face size only; (F, k, 3).mean(axis=1) is ~6x slower
            total += corners[:, k]
        return total / size
    sums = _segment_sums(points[indices], face_starts(counts), counts)
    return sums / np.maximum(counts, 1)[:, None]


def point_sums(values: np.ndarray, indices: np.ndarray, point_count: int) -> np.ndarray:
    """(P, k): per point, the sum of the corner ``values`` (C, k) of the corners that use it.

    One ``np.bincount`` per column (several times faster than ``np.add.at``).
    """
    return np.column_stack([np.bincount(indices, weights=values[:, k], minlength=point_count) for k in range(values.shape[1])])


def _following_and_preceding(counts: np.ndarray, starts: np.ndarray, corner_count: int) -> tuple[np.ndarray, np.ndarray]:
    """(C,) the next and the previous corner around each corner's face (wrapping at its ends)."""
    following = np.arange(1, corner_count + 1, dtype=np.int64)
    preceding = np.arange(-1, corner_count - 1, dtype=np.int64)
    has_corners = counts > 0
    first, last = starts[has_corners], (starts + counts - 1)[has_corners]
    following[last] = first
    preceding[first] = last
    return following, preceding


def smooth_point_normals(points: np.ndarray, counts: np.ndarray, indices: np.ndarray, excluded_faces: np.ndarray | None = None) -> np.ndarray:
    """(P, 3) Storm's smooth normals, unnormalized: per point the sum of ``(next - p) x (prev - p)``
    over its corners (module docstring). Zero for a point that no counted face uses.

    Faces of fewer than three corners add nothing (their corner crosses are zero or cancel).

    Args:
        points: (P, 3) float64 points.
        counts: (F,) faceVertexCounts (validated).
        indices: (C,) faceVertexIndices (validated).
        excluded_faces: (F,) bool, faces that count in no normal (holes), or None.
    """
    point_count, face_count = points.shape[0], counts.shape[0]
    size = uniform_face_size(counts)
    if size >= 3:
        corners = points[indices].reshape(face_count, size, 3)
        crosses = _cross(np.roll(corners, -1, axis=1) - corners, np.roll(corners, 1, axis=1) - corners)
        if excluded_faces is not None:
            crosses[excluded_faces] = 0.0
        crosses = crosses.reshape(-1, 3)
    else:
        corner_points = points[indices]
        following, preceding = _following_and_preceding(counts, face_starts(counts), indices.shape[0])
        crosses = _cross(corner_points[following] - corner_points, corner_points[preceding] - corner_points)
        dropped = counts < 3 if excluded_faces is None else (counts < 3) | excluded_faces
        if dropped.any():
            crosses[np.repeat(dropped, counts)] = 0.0
    return point_sums(crosses, indices, point_count)
