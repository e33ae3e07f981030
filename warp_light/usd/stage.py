"""Read a composed USD stage into plain arrays: meshes in world space, and the viewer.

This module is the "Meshes" and "Viewer" part of the USD-to-GL contract (docs/usd-to-gl.md):

* Meshes: every ``UsdGeom.Mesh`` that is active and not invisible in the composed stage,
  instance proxies included (``Usd.TraverseInstanceProxies``). Points go to world space
  through ``UsdGeom.XformCache`` in float64. Normals are ``primvars:normals`` if authored,
  else ``normals``, with their interpolation (indexed primvars flattened); without authored
  normals, ``subdivisionScheme = "none"`` gives faceted face normals (faceVarying) and a
  subdivided mesh gets smooth area-weighted vertex normals (vertex). Normals are computed in
  the mesh's local space (as usdview does) honouring ``orientation``, then carried to world
  space by the inverse transpose (here ``sign(det) * cofactor(M)``, which equals
  ``|det| * inverse(M)^T`` and stays defined for a singular M), then normalized. A zero-area
  face or a singular transform gives a zero normal, never NaN.
* Viewer: the camera named by the caller, else the stage's first ``UsdGeom.Camera`` in
  traversal order, else GL's default eye (the world origin, looking down -Z, orthographic).
  The infinite-viewer direction is the camera's +Z axis in world space.

Everything returned is numpy (float64 for geometry); nothing here knows about lighting.
Bad input raises :class:`UsdInputError` whose message names the file, the prim and the
attribute.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom

from .primvars import MeshTopology, element_count, expand_to_corners
from .transforms import (
    determinant_sign,
    normal_matrix,
    overflow_reason,
    transform_points,
    transform_source,
    unit_axis,
    world_matrix,
)

__all__ = [
    "UsdInputError",
    "Viewer",
    "MeshGeometry",
    "open_stage",
    "iter_mesh_prims",
    "read_mesh",
    "find_viewer",
    "world_matrix",
]

Warn = Callable[[str], None]

#: Squared lengths below this count as zero (the same threshold as warp_light.model).
_ZERO_LENGTH_SQUARED = 2.0**-126


class UsdInputError(ValueError):
    """Bad USD input: the message names the file, the prim path and the attribute.

    Args:
        message: what is wrong, e.g. "index 7 out of range [0, 4)".
        file: the stage's root layer (or the file that failed to open).
        prim: the prim path, if the problem is on a prim.
        attribute: the attribute name, if the problem is in an attribute.
    """

    def __init__(self, message: str, *, file: str | None = None, prim: str | None = None, attribute: str | None = None):
        self.reason = message
        self.file = file
        self.prim = prim
        self.attribute = attribute
        super().__init__(self._format())

    def _format(self) -> str:
        where = ""
        if self.prim:
            where = str(self.prim) + (f".{self.attribute}" if self.attribute else "")
        elif self.attribute:
            where = self.attribute
        parts = [part for part in (self.file, where) if part]
        return ": ".join(parts + [self.reason])


def stage_file(stage: Usd.Stage) -> str:
    """The file a stage was opened from (its root layer's path, or identifier if anonymous)."""
    layer = stage.GetRootLayer()
    return layer.realPath or layer.identifier


def open_stage(path: str | os.PathLike) -> Usd.Stage:
    """Open a USD file as a composed stage (all payloads loaded).

    Raises:
        UsdInputError: the file is missing or is not a USD file usd-core can read.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise UsdInputError("no such file", file=path)
    if not Sdf.FileFormat.FindByExtension(os.path.splitext(path)[1].lstrip(".") or "none"):
        raise UsdInputError("not a USD file (unknown extension)", file=path)
    try:
        stage = Usd.Stage.Open(path, Usd.Stage.LoadAll)
    except Tf.ErrorException as error:
        first_line = str(error).strip().splitlines()[-1].strip() if str(error).strip() else "cannot be read"
        raise UsdInputError(f"not a readable USD file ({first_line})", file=path) from None
    if stage is None:
        raise UsdInputError("not a readable USD file", file=path)
    return stage


# --------------------------------------------------------------------------------------
# Viewer


@dataclass(frozen=True)
class Viewer:
    """Where the lighting is seen from, in world space.

    Attributes:
        position: the eye (the camera's world origin), world units.
        direction: unit vector from the scene towards an infinite viewer (the camera's +Z).
        projection: "perspective" or "orthographic" (GL's default eye is orthographic).
        camera: the camera prim's path, or None for GL's default eye.
    """

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
    projection: str = "orthographic"
    camera: str | None = None


def find_viewer(
    stage: Usd.Stage,
    time: Usd.TimeCode,
    xform_cache: UsdGeom.XformCache,
    camera_path: str | None = None,
) -> Viewer:
    """The viewer: ``camera_path``, else the first camera in the stage, else GL's default eye.

    Raises:
        UsdInputError: ``camera_path`` is not a camera, or the camera's transform has no +Z axis.
    """
    if camera_path is not None:
        prim = stage.GetPrimAtPath(camera_path) if Sdf.Path.IsValidPathString(camera_path) else None
        if not prim or not prim.IsA(UsdGeom.Camera):
            raise UsdInputError("no UsdGeom.Camera at this path (--camera)", file=stage_file(stage), prim=camera_path)
    else:
        prim = next((p for p in stage.Traverse() if p.IsA(UsdGeom.Camera)), None)
        if prim is None:
            return Viewer()
    matrix = world_matrix(xform_cache, prim)
    reason = overflow_reason(matrix)
    axis_z = unit_axis(matrix, 2) if reason is None else None  # the image of the camera's +Z axis
    if reason is not None or axis_z is None:
        source, attribute = transform_source(prim)
        raise UsdInputError(
            reason or "the camera's world transform collapses its +Z axis (singular)", file=stage_file(stage),
            prim=str(source.GetPath()), attribute=attribute,
        )
    position = matrix[3, :3]
    projection = UsdGeom.Camera(prim).GetProjectionAttr().Get(time) or UsdGeom.Tokens.perspective
    return Viewer(
        position=tuple(float(c) for c in position),
        direction=axis_z,
        projection=str(projection),
        camera=str(prim.GetPath()),
    )


# --------------------------------------------------------------------------------------
# Meshes


def iter_mesh_prims(stage: Usd.Stage, time: Usd.TimeCode) -> Iterator[Usd.Prim]:
    """Every UsdGeom.Mesh that is active, loaded, defined and not invisible; instance proxies included."""
    predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    for prim in Usd.PrimRange(stage.GetPseudoRoot(), predicate):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        if UsdGeom.Imageable(prim).ComputeVisibility(time) == UsdGeom.Tokens.invisible:
            continue
        yield prim


@dataclass
class MeshGeometry:
    """One mesh in world space, ready to be lit.

    Attributes:
        path: the prim path (an instance proxy's path for instanced meshes).
        points: (P, 3) float64 world positions.
        face_vertex_counts: (F,) vertices per face.
        face_vertex_indices: (C,) point index of each face corner ("face-vertex").
        corner_face: (C,) the face of each corner.
        normals: unit world normals, (P, 3) for "vertex" or (C, 3) for "faceVarying"
            (zero where undefined: zero-area face, singular transform).
        normals_interpolation: "vertex" or "faceVarying".
        normals_source: "primvars:normals", "normals", "faceted" or "smooth".
        face_normals: (F, 3) unit world geometric normals from the winding and orientation
            (what GL's facing test sees); zero for zero-area faces.
        face_centroids: (F, 3) world face centroids (mean of the face's points).
        double_sided: the mesh's doubleSided.
        handedness_flipped: True when orientation is leftHanded xor the transform mirrors.
    """

    path: str
    points: np.ndarray
    face_vertex_counts: np.ndarray
    face_vertex_indices: np.ndarray
    corner_face: np.ndarray
    normals: np.ndarray
    normals_interpolation: str
    normals_source: str
    face_normals: np.ndarray
    face_centroids: np.ndarray
    double_sided: bool
    handedness_flipped: bool = False

    @property
    def point_count(self) -> int:
        return int(self.points.shape[0])

    @property
    def face_count(self) -> int:
        return int(self.face_vertex_counts.shape[0])

    @property
    def corner_count(self) -> int:
        return int(self.face_vertex_indices.shape[0])

    @property
    def topology(self) -> MeshTopology:
        """The (checked) topology, for the modules that read primvars of this mesh."""
        return MeshTopology(self.face_vertex_counts, self.face_vertex_indices, self.point_count)


def _normalize_rows(vectors: np.ndarray) -> np.ndarray:
    """Unit rows; rows too short to have a direction become zero (no NaN)."""
    length_squared = np.einsum("ij,ij->i", vectors, vectors)
    has_direction = length_squared >= _ZERO_LENGTH_SQUARED
    inverse = np.where(has_direction, 1.0 / np.sqrt(np.where(has_direction, length_squared, 1.0)), 0.0)
    return vectors * inverse[:, None]


def _next_corner(counts: np.ndarray) -> np.ndarray:
    """For each corner, the index of the next corner around its face."""
    corner_count = int(counts.sum())
    starts = np.repeat(np.cumsum(counts) - counts, counts)
    position_in_face = np.arange(corner_count) - starts
    return starts + (position_in_face + 1) % np.repeat(counts, counts)


def _sum_rows_by(index: np.ndarray, rows: np.ndarray, count: int) -> np.ndarray:
    """(count, 3): the sum of ``rows`` grouped by ``index`` (np.bincount, much faster than np.add.at)."""
    return np.column_stack([np.bincount(index, weights=rows[:, k], minlength=count) for k in range(rows.shape[1])])


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b (several times faster than np.cross on large (N, 3) arrays)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _face_area_vectors(points: np.ndarray, counts: np.ndarray, indices: np.ndarray, corner_face: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Newell area vectors (length = face area, right-hand rule on the winding) and centroids."""
    face_count = counts.shape[0]
    safe_counts = np.maximum(counts, 1)[:, None]
    corner_points = points[indices]
    centroids = _sum_rows_by(corner_face, corner_points, face_count) / safe_counts
    relative = corner_points - centroids[corner_face]  # centred: precise far from the origin
    crosses = 0.5 * _cross_rows(relative, relative[_next_corner(counts)])
    return _sum_rows_by(corner_face, crosses, face_count), centroids


def _fail(stage: Usd.Stage, prim: Usd.Prim, attribute: str | None, message: str) -> UsdInputError:
    return UsdInputError(message, file=stage_file(stage), prim=str(prim.GetPath()), attribute=attribute)


def _fail_transform(stage: Usd.Stage, prim: Usd.Prim, message: str) -> UsdInputError:
    source, attribute = transform_source(prim)
    if source != prim:
        message = f"{message} (the transform of {source.GetPath()}, an ancestor of {prim.GetPath()})"
    return _fail(stage, source, attribute, message)


def _read_array(stage: Usd.Stage, attribute: Usd.Attribute, time: Usd.TimeCode, dtype, width: int | None) -> np.ndarray:
    value = attribute.Get(time)
    if value is None:
        return np.zeros((0, width) if width else (0,), dtype=dtype)
    array = np.asarray(value, dtype=dtype)
    if width is not None:
        array = array.reshape(-1, width)
    if array.dtype.kind == "f" and not np.isfinite(array).all():
        bad = int(np.argwhere((~np.isfinite(array.reshape(array.shape[0], -1))).any(axis=1))[0, 0])
        raise _fail(stage, attribute.GetPrim(), attribute.GetName(), f"element {bad} is not finite ({array[bad].tolist()})")
    return array


def _authored_normals(stage: Usd.Stage, mesh: UsdGeom.Mesh, time: Usd.TimeCode, topology: MeshTopology) -> tuple[np.ndarray, str, str] | None:
    """(values, interpolation, source) of primvars:normals, else normals, else None."""
    primvar = UsdGeom.PrimvarsAPI(mesh.GetPrim()).GetPrimvar(UsdGeom.Tokens.normals)
    if primvar and primvar.HasAuthoredValue():
        attribute = primvar.GetAttr()
        interpolation = primvar.GetInterpolation()
        values = _read_array(stage, attribute, time, np.float64, 3)
        if primvar.IsIndexed():
            indices = np.asarray(primvar.GetIndices(time), dtype=np.int64)
            if indices.size and (indices.min() < 0 or indices.max() >= values.shape[0]):
                bad = int(indices[(indices < 0) | (indices >= values.shape[0])][0])
                raise _fail(stage, mesh.GetPrim(), attribute.GetName() + ":indices", f"index {bad} out of range [0, {values.shape[0]})")
            values = values[indices]
        source = attribute.GetName()
    elif mesh.GetNormalsAttr().HasAuthoredValue():
        attribute = mesh.GetNormalsAttr()
        interpolation = mesh.GetNormalsInterpolation()
        values = _read_array(stage, attribute, time, np.float64, 3)
        source = attribute.GetName()
    else:
        return None
    expected = element_count(interpolation, topology)
    if expected is None:
        raise _fail(stage, mesh.GetPrim(), attribute.GetName(), f"unknown interpolation {interpolation!r}")
    if values.shape[0] != expected:
        raise _fail(
            stage, mesh.GetPrim(), attribute.GetName(),
            f"{values.shape[0]} normals for interpolation {interpolation!r}, which needs {expected}",
        )
    return values, str(interpolation), source


def read_mesh(
    stage: Usd.Stage,
    prim: Usd.Prim,
    time: Usd.TimeCode,
    xform_cache: UsdGeom.XformCache,
    *,
    warn: Warn,
) -> MeshGeometry | None:
    """One mesh in world space, or None (with a warning) when it has no points or no faces.

    Raises:
        UsdInputError: counts that do not add up, indices out of range, non-finite points or
            normals, or normals whose count does not match their interpolation.
    """
    mesh = UsdGeom.Mesh(prim)
    points_attribute = mesh.GetPointsAttr()
    counts_attribute = mesh.GetFaceVertexCountsAttr()
    indices_attribute = mesh.GetFaceVertexIndicesAttr()
    points = _read_array(stage, points_attribute, time, np.float64, 3)
    counts = _read_array(stage, counts_attribute, time, np.int64, None)
    indices = _read_array(stage, indices_attribute, time, np.int64, None)
    if points.shape[0] == 0 or counts.shape[0] == 0:
        warn(f"{stage_file(stage)}: {prim.GetPath()}: skipped, the mesh has no {'points' if points.shape[0] == 0 else 'faces'}")
        return None
    if (counts < 0).any():
        bad = int(np.argwhere(counts < 0)[0, 0])
        raise _fail(stage, prim, counts_attribute.GetName(), f"face {bad} has a negative vertex count {int(counts[bad])}")
    if int(counts.sum()) != indices.shape[0]:
        raise _fail(
            stage, prim, counts_attribute.GetName(),
            f"the counts add up to {int(counts.sum())} but faceVertexIndices has {indices.shape[0]} entries",
        )
    out_of_range = (indices < 0) | (indices >= points.shape[0])
    if out_of_range.any():
        bad = int(np.argwhere(out_of_range)[0, 0])
        raise _fail(
            stage, prim, indices_attribute.GetName(),
            f"entry {bad} is {int(indices[bad])}, out of range [0, {points.shape[0]}) of points",
        )

    matrix = world_matrix(xform_cache, prim)
    reason = overflow_reason(matrix)
    if reason is not None:
        raise _fail_transform(stage, prim, reason)
    world_points = transform_points(points, matrix)
    if not np.isfinite(world_points).all():
        bad = int(np.argmin(np.isfinite(world_points).all(axis=1)))
        raise _fail_transform(stage, prim, f"the world transform carries points[{bad}] {points[bad].tolist()} beyond float64's range")
    to_world_normal = normal_matrix(matrix)
    mirrored = determinant_sign(matrix) < 0.0
    left_handed = mesh.GetOrientationAttr().Get(time) == UsdGeom.Tokens.leftHanded

    corner_face = np.repeat(np.arange(counts.shape[0]), counts)
    area_vectors, centroids = _face_area_vectors(points, counts, indices, corner_face)
    if left_handed:
        area_vectors = -area_vectors  # leftHanded: the front is clockwise
    authored = _authored_normals(stage, mesh, time, MeshTopology(counts, indices, points.shape[0]))
    if authored is not None:
        values, interpolation, source = authored
        if interpolation in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
            local_normals, normals_interpolation = values, "vertex"
        elif interpolation == UsdGeom.Tokens.constant:
            local_normals, normals_interpolation = np.repeat(values, points.shape[0], axis=0), "vertex"
        else:
            local_normals = expand_to_corners(values, interpolation, indices, corner_face)
            normals_interpolation = "faceVarying"
    elif mesh.GetSubdivisionSchemeAttr().Get(time) == UsdGeom.Tokens.none:
        local_normals, normals_interpolation, source = None, "faceVarying", "faceted"
    else:
        local_normals = _sum_rows_by(indices, area_vectors[corner_face], points.shape[0])  # area-weighted per point
        normals_interpolation, source = "vertex", "smooth"

    face_normals = _normalize_rows(area_vectors @ to_world_normal)
    if local_normals is None:  # faceted: each corner takes its face's normal
        normals = face_normals[corner_face]
    else:
        normals = _normalize_rows(local_normals @ to_world_normal)
    return MeshGeometry(
        path=str(prim.GetPath()),
        points=world_points,
        face_vertex_counts=counts,
        face_vertex_indices=indices,
        corner_face=corner_face,
        normals=normals,
        normals_interpolation=normals_interpolation,
        normals_source=source,
        face_normals=face_normals,
        face_centroids=transform_points(centroids, matrix),
        double_sided=bool(mesh.GetDoubleSidedAttr().Get(time)),
        handedness_flipped=bool(left_handed != mirrored),
    )
