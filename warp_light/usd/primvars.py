"""Primvar interpolation: how many values each interpolation holds, and spreading them over corners.

The one table of UsdGeom's interpolations (constant, uniform, vertex, varying, faceVarying) and
the element count each needs on a mesh of P points, F faces and C face corners; every module
that checks or expands a primvar uses it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from pxr import Usd, UsdGeom

__all__ = ["INTERPOLATIONS", "MeshTopology", "element_count", "expand_to_corners", "read_topology"]

#: UsdGeom's interpolations, in the order of the specification.
INTERPOLATIONS = ("constant", "uniform", "vertex", "varying", "faceVarying")


class MeshTopology(NamedTuple):
    """A mesh's topology as read once (``usd.stage.MeshGeometry.topology``).

    Attributes:
        face_vertex_counts: (F,) int64 vertices per face.
        face_vertex_indices: (C,) int64 point index of each face corner.
        point_count: P, the number of points.
    """

    face_vertex_counts: np.ndarray
    face_vertex_indices: np.ndarray
    point_count: int

    @property
    def face_count(self) -> int:
        return int(self.face_vertex_counts.shape[0])

    @property
    def corner_count(self) -> int:
        return int(self.face_vertex_indices.shape[0])

    @property
    def corner_face(self) -> np.ndarray:
        """(C,) the face of each corner."""
        return np.repeat(np.arange(self.face_count), self.face_vertex_counts)

    def count(self, interpolation: str) -> int:
        """The number of values a primvar of ``interpolation`` holds on this mesh.

        Raises:
            KeyError: an interpolation UsdGeom does not have.
        """
        count = element_count(interpolation, self)
        if count is None:
            raise KeyError(interpolation)
        return count

    @classmethod
    def of_mesh(cls, mesh_prim: Usd.Prim, time) -> MeshTopology:
        """``read_topology``: the topology of a mesh prim, unchecked."""
        return read_topology(mesh_prim, time)


def element_count(interpolation: str, topology: MeshTopology) -> int | None:
    """The number of values a primvar of ``interpolation`` holds on the mesh (None: unknown interpolation)."""
    return {
        "constant": 1,
        "uniform": topology.face_count,
        "vertex": topology.point_count,
        "varying": topology.point_count,
        "faceVarying": topology.corner_count,
    }.get(str(interpolation))


def expand_to_corners(values: np.ndarray, interpolation: str, face_vertex_indices: np.ndarray, corner_face: np.ndarray) -> np.ndarray:
    """A primvar's values, one row per face corner (faceVarying), whatever its interpolation.

    The values must have the element count of their interpolation (checked by the caller).
    """
    if interpolation == UsdGeom.Tokens.constant:
        return np.broadcast_to(values[:1], (face_vertex_indices.shape[0],) + values.shape[1:]).copy()
    if interpolation == UsdGeom.Tokens.uniform:
        return values[corner_face]
    if interpolation in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        return values[face_vertex_indices]
    return values


def read_topology(mesh_prim: Usd.Prim, time) -> MeshTopology:
    """The topology of a mesh prim, unchecked, for callers that have not read the mesh with
    ``usd.stage.read_mesh`` (which checks it and provides ``MeshGeometry.topology``)."""
    mesh = UsdGeom.Mesh(mesh_prim)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time) or [], dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    points = mesh.GetPointsAttr().Get(time)
    return MeshTopology(counts, indices, 0 if points is None else len(points))
