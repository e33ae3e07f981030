"""Read a composed USD stage into plain arrays: meshes in world space, and the viewer.

This module is the "Meshes" and "Viewer" part of the USD-to-GL contract (docs/usd-to-gl.md):

* Meshes: every ``UsdGeom.Mesh`` that is active and not invisible in the composed stage,
  instance proxies included (``Usd.TraverseInstanceProxies``). Points go to world space
  through ``UsdGeom.XformCache`` in float64. Normals follow usdview: with
  ``subdivisionScheme = "none"``, ``primvars:normals`` if authored, else ``normals``, with
  their interpolation (indexed primvars flattened), else faceted face normals (faceVarying);
  ``bilinear`` meshes get faceted normals and ``catmullClark`` (the schema's fallback) and
  ``loop`` meshes smooth vertex normals of the cage (Storm's, ``usd.topology``), whatever is
  authored (``read_mesh`` cites the OpenUSD sources). Hole faces (``holeIndices``) count in
  no smooth normal and their corners' normals are zero. Normals are computed in the mesh's
  local space (as usdview does) honouring ``orientation``, then carried to world
  space by the inverse transpose (here ``sign(det) * cofactor(M)``, which equals
  ``|det| * inverse(M)^T`` and stays defined for a singular M), then normalized. A zero-area
  face or a singular transform gives a zero normal, never NaN. Authored normals under a
  translation or a uniform scale keep their directions: they are passed as stored, and
  normalized by the engine (GL_NORMALIZE, the same zero-length rule).
* Viewer: the camera named by the caller, else the stage's first ``UsdGeom.Camera`` in
  traversal order, else GL's default eye (the world origin, looking down -Z, orthographic).
  The infinite-viewer direction is the camera's +Z axis in world space.

Everything returned is numpy (float64 for geometry); nothing here knows about lighting.
Bad input raises :class:`UsdInputError` whose message names the file, the prim and the
attribute.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from typing import Callable, Iterable, Iterator

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom

from ..arrays import column_range
from . import topology
from .primvars import MeshTopology, element_count, expand_to_corners
from .transforms import (
    authored_world_normals,
    determinant_sign,
    may_overflow,
    normal_matrix,
    overflow_reason,
    transform_points,
    transform_source,
    unit_axis,
    world_matrix,
    world_normals,
    world_point_box,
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
    *,
    warn: Warn | None = None,
) -> Viewer:
    """The viewer: ``camera_path``, else the first camera in the stage, else GL's default eye.

    Without ``camera_path``, ``warn`` receives one line when the stage has several cameras
    (the first is taken). A stage without a camera gets GL's default eye; the pipeline warns
    where that matters (``pipeline.shader``).

    Raises:
        UsdInputError: ``camera_path`` is not a camera, or the camera's transform has no +Z axis.
    """
    if camera_path is not None:
        prim = stage.GetPrimAtPath(camera_path) if Sdf.Path.IsValidPathString(camera_path) else None
        if not prim or not prim.IsA(UsdGeom.Camera):
            raise UsdInputError("no UsdGeom.Camera at this path (--camera)", file=stage_file(stage), prim=camera_path)
    else:
        cameras = [p for p in stage.Traverse() if p.IsA(UsdGeom.Camera)]
        prim = cameras[0] if cameras else None
        if warn is not None and len(cameras) > 1:
            others = ", ".join(str(p.GetPath()) for p in cameras[1:4]) + (", ..." if len(cameras) > 4 else "")
            warn(f"{stage_file(stage)}: {len(cameras)} cameras; the viewer is the first, {cameras[0].GetPath()} "
                 f"(--camera PRIM chooses another: {others})")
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


def iter_mesh_prims(
    stage: Usd.Stage, time: Usd.TimeCode, *, purposes: Iterable[str] | None = None, warn: Warn | None = None
) -> Iterator[Usd.Prim]:
    """Every UsdGeom.Mesh usdview draws: active, loaded, defined, not invisible, of a drawn
    purpose (default: usdview's "default" and "proxy"), not a PointInstancer prototype (warned
    once per instancer) nor under a non-imageable prim; instance proxies included
    (``usd.traversal``)."""
    from .traversal import DEFAULT_PURPOSES, drawn_mesh_prims

    return drawn_mesh_prims(stage, time, purposes=DEFAULT_PURPOSES if purposes is None else purposes, warn=warn,
                            file=stage_file(stage))


@dataclass
class MeshGeometry:
    """One mesh in world space, ready to be lit.

    Attributes:
        path: the prim path (an instance proxy's path for instanced meshes).
        points: (P, 3) float64 world positions.
        face_vertex_counts: (F,) int32 vertices per face (as USD stores them).
        face_vertex_indices: (C,) int32 point index of each face corner ("face-vertex").
        normals: world normals, (P, 3) for "vertex" or (C, 3) for "faceVarying": unit float64
            (zero where undefined: zero-area face, singular transform, hole face; all zero
            when read with ``normals=False``), except authored normals under a translation or
            a uniform scale, which are the authored array as stored (``unit_normals`` False).
        normals_interpolation: "vertex" or "faceVarying".
        normals_source: "primvars:normals", "normals", "faceted", "smooth", or "unused"
            (``read_mesh(normals=False)``: no light reaches the mesh).
        face_normals: (F, 3) unit world geometric normals from the winding and orientation
            (what GL's facing test sees; zero for zero-area faces), computed only where
            something needs them: for doubleSided meshes (always) and faceted ones; else None.
        double_sided: the mesh's doubleSided.
        handedness_flipped: True when orientation is leftHanded xor the transform mirrors.
        hole_faces: (F,) bool, the faces of ``holeIndices`` (not drawn by usdview), or None.
        subdivision_scheme: the mesh's subdivisionScheme (the schema's fallback catmullClark
            when unauthored).
    """

    path: str
    points: np.ndarray
    face_vertex_counts: np.ndarray
    face_vertex_indices: np.ndarray
    normals: np.ndarray
    normals_interpolation: str
    normals_source: str
    face_normals: np.ndarray | None
    double_sided: bool
    handedness_flipped: bool = False
    hole_faces: np.ndarray | None = None
    subdivision_scheme: str = "catmullClark"
    #: what another time may reuse (``read_mesh(previous=...)``): None, or the world transform
    #: and which of topology and normals cannot vary over time
    reusable: "_Reusable | None" = None
    #: False when ``normals`` are authored ones as stored (a translation or uniform scale keeps
    #: their directions): not normalized, read-only; the engine normalizes every normal
    unit_normals: bool = True
    #: (low, high) per-column extremes of ``points`` (3-tuples of Python floats), when known
    #: exactly from the stored points' (a transform without a linear part), else None:
    #: culling's box without a pass over the world points
    world_box: tuple | None = None

    @property
    def point_count(self) -> int:
        return int(self.points.shape[0])

    @property
    def face_count(self) -> int:
        return int(self.face_vertex_counts.shape[0])

    @property
    def corner_count(self) -> int:
        return int(self.face_vertex_indices.shape[0])

    @functools.cached_property
    def corner_face(self) -> np.ndarray:
        """(C,) the face of each corner (made on first use: a vertex-interpolated mesh needs none)."""
        return topology.corner_faces(self.face_vertex_counts)

    @functools.cached_property
    def face_centroids(self) -> np.ndarray:
        """(F, 3) world face centroids (mean of the face's world points; an affine map keeps means)."""
        return topology.face_centroids(self.points, self.face_vertex_counts, self.face_vertex_indices)

    @property
    def topology(self) -> MeshTopology:
        """The (checked) topology, for the modules that read primvars of this mesh."""
        return MeshTopology(self.face_vertex_counts, self.face_vertex_indices, self.point_count)


@dataclass(frozen=True)
class _Reusable:
    """What of a mesh's read another time can take as is."""

    matrix: np.ndarray  # the (4, 4) world transform it was read with
    topology: bool  # faceVertexCounts, faceVertexIndices, holeIndices cannot vary
    normals: bool  # the normals used are authored and cannot vary (they do not depend on the points)
    transform: bool = False  # the world transform cannot vary (no transform of the prim or an ancestor may)


def _might_vary(attribute: Usd.Attribute) -> bool:
    return bool(attribute) and attribute.ValueMightBeTimeVarying()


def _normals_might_vary(mesh: UsdGeom.Mesh) -> bool:
    prim = mesh.GetPrim()
    return any(_might_vary(prim.GetAttribute(name)) for name in ("primvars:normals", "primvars:normals:indices", "normals"))


def _transform_might_vary(prim: Usd.Prim) -> bool:
    """The prim's world transform may vary: its own or an ancestor's transform might."""
    while prim and not prim.IsPseudoRoot():
        if prim.IsA(UsdGeom.Xformable) and UsdGeom.Xformable(prim).TransformMightBeTimeVarying():
            return True
        prim = prim.GetParent()
    return False


def _fail(stage: Usd.Stage, prim: Usd.Prim, attribute: str | None, message: str) -> UsdInputError:
    return UsdInputError(message, file=stage_file(stage), prim=str(prim.GetPath()), attribute=attribute)


def _fail_transform(stage: Usd.Stage, prim: Usd.Prim, message: str) -> UsdInputError:
    source, attribute = transform_source(prim)
    if source != prim:
        message = f"{message} (the transform of {source.GetPath()}, an ancestor of {prim.GetPath()})"
    return _fail(stage, source, attribute, message)


def _read_array(stage: Usd.Stage, attribute: Usd.Attribute, time: Usd.TimeCode, dtype, width: int | None,
                check_finite: bool = True) -> np.ndarray:
    """The attribute's array at ``time`` (empty if unset), finite-checked (unless the caller
    checks it); ``dtype`` None keeps the stored type (a view of the Vt array: float32 points are
    not copied)."""
    value = attribute.Get(time)
    if value is None:
        return np.zeros((0, width) if width else (0,), dtype=dtype or np.float64)
    array = np.asarray(value)
    if width is not None:
        array = array.reshape(-1, width)
    if check_finite and array.dtype.kind == "f" and not np.isfinite(array).all():  # checked before widening: half the bytes
        _fail_not_finite(stage, attribute, array)
    return array if dtype is None else array.astype(dtype, copy=False)


def _fail_not_finite(stage: Usd.Stage, attribute: Usd.Attribute, array: np.ndarray):
    bad = int(np.argwhere((~np.isfinite(array.reshape(array.shape[0], -1))).any(axis=1))[0, 0])
    raise _fail(stage, attribute.GetPrim(), attribute.GetName(), f"element {bad} is not finite ({array[bad].tolist()})")


def _read_points(stage: Usd.Stage, attribute: Usd.Attribute, time: Usd.TimeCode) -> tuple[np.ndarray, tuple | None]:
    """(points as stored, their per-column (low, high) as lists of Python floats, or None when
    there are none), finite-checked by that range (NaN and Inf reach the extremes): one pass
    that culling's box reuses."""
    points = _read_array(stage, attribute, time, None, 3, False)  # positional: tests wrap _read_array(*args)
    if points.shape[0] == 0:
        return points, None
    low, high = (part.tolist() for part in column_range(points))
    if not all(map(math.isfinite, low + high)):
        _fail_not_finite(stage, attribute, points)
    return points, (low, high)


def _authored_normals(stage: Usd.Stage, mesh: UsdGeom.Mesh, time: Usd.TimeCode, topology: MeshTopology) -> tuple[np.ndarray, str, str] | None:
    """(values, interpolation, source) of primvars:normals, else normals, else None."""
    primvar = UsdGeom.PrimvarsAPI(mesh.GetPrim()).GetPrimvar(UsdGeom.Tokens.normals)
    if primvar and primvar.HasAuthoredValue():
        attribute = primvar.GetAttr()
        interpolation = primvar.GetInterpolation()
        values = _read_array(stage, attribute, time, None, 3)  # as stored: widened once, if at all, by world_normals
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
        values = _read_array(stage, attribute, time, None, 3)  # as stored: widened once, if at all, by world_normals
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


#: subdivisionScheme values whose authored normals usdview uses (the others' are ignored).
_POLYGONAL_SCHEMES = (UsdGeom.Tokens.none,)
#: subdivisionScheme values that usdview draws with flat normals when it uses no authored ones.
_FLAT_SCHEMES = (UsdGeom.Tokens.none, UsdGeom.Tokens.bilinear)


def _hole_faces(stage: Usd.Stage, mesh: UsdGeom.Mesh, time: Usd.TimeCode, face_count: int) -> np.ndarray | None:
    """(F,) bool of holeIndices, or None when the mesh has no hole."""
    attribute = mesh.GetHoleIndicesAttr()
    if not attribute.HasAuthoredValue():
        return None
    holes = _read_array(stage, attribute, time, np.int64, None)
    if holes.shape[0] == 0:
        return None
    out_of_range = (holes < 0) | (holes >= face_count)
    if out_of_range.any():
        bad = int(np.argwhere(out_of_range)[0, 0])
        raise _fail(stage, mesh.GetPrim(), attribute.GetName(), f"entry {bad} is {int(holes[bad])}, out of range [0, {face_count}) of faces")
    mask = np.zeros(face_count, dtype=bool)
    mask[holes] = True
    return mask


def read_mesh(
    stage: Usd.Stage,
    prim: Usd.Prim,
    time: Usd.TimeCode,
    xform_cache: UsdGeom.XformCache,
    *,
    warn: Warn,
    normals: bool = True,
    previous: MeshGeometry | None = None,
) -> MeshGeometry | None:
    """One mesh in world space, or None (with a warning) when it has no points or no faces.

    Normals follow usdview (``usdImaging/meshAdapter.cpp`` ``UpdateForTime`` reads authored
    normals only when ``subdivisionScheme == none``; ``hdSt/mesh.cpp`` ``_UseSmoothNormals`` is
    false for ``none`` and ``bilinear``):

    * ``none``: the authored normals, else flat face normals ("faceted", faceVarying);
    * ``bilinear``: flat face normals, authored ones ignored;
    * ``catmullClark`` (also the schema's fallback when unauthored) and ``loop``: smooth normals
      of the cage (``topology.smooth_point_normals``, Storm's), authored ones ignored.

    ``holeIndices``: hole faces count in no smooth normal, and their corners of faceVarying
    normals are zero (no light then reaches them: emission and ambient only; usdview does not
    draw them at all). Each array is read once and every step is a whole-array operation.

    Args:
        normals: False when no light reaches the mesh (its colours cannot depend on normals):
            nothing is read or computed for normals, and they are all zero ("unused").
        previous: the same prim's read at another time (a frame range): what cannot vary
            (topology; authored normals under an unchanged transform) is taken from it, checked
            already, and only the rest is read ("read only what varies").

    Raises:
        UsdInputError: counts that do not add up, indices out of range, non-finite points or
            normals, or normals whose count does not match their interpolation.
    """
    mesh = UsdGeom.Mesh(prim)
    points_attribute = mesh.GetPointsAttr()
    counts_attribute = mesh.GetFaceVertexCountsAttr()
    indices_attribute = mesh.GetFaceVertexIndicesAttr()
    points, point_range = _read_points(stage, points_attribute, time)  # float32 as stored: widened where used
    reusable = None
    if previous is not None and previous.reusable is not None and previous.path == str(prim.GetPath()):
        reusable = previous.reusable
        if not (reusable.topology and previous.normals_source != "unused" and points.shape[0] == previous.point_count):
            reusable = None
    if reusable is not None:
        again = _read_again(stage, prim, xform_cache, points, point_range, previous, normals)
        if again is not None:
            return again
        # normals (or facing) that depend on the points or the transform: computed again, on the
        # previous read's topology (checked then; it cannot vary)
        counts, indices = previous.face_vertex_counts, previous.face_vertex_indices
    else:
        # int32 as stored (USD's int[]): no copies, half the memory of int64 on a 10M-vertex scene
        counts = _read_array(stage, counts_attribute, time, np.int32, None)
        indices = _read_array(stage, indices_attribute, time, np.int32, None)
        if points.shape[0] == 0 or counts.shape[0] == 0:
            warn(f"{stage_file(stage)}: {prim.GetPath()}: skipped, the mesh has no {'points' if points.shape[0] == 0 else 'faces'}")
            return None
        _check_topology(stage, prim, counts_attribute, indices_attribute, counts, indices, points.shape[0])
    matrix = world_matrix(xform_cache, prim)
    reason = overflow_reason(matrix)
    if reason is not None:
        raise _fail_transform(stage, prim, reason)
    world_points = transform_points(points, matrix)
    if may_overflow(points, matrix) and not np.isfinite(world_points).all():
        bad = int(np.argmin(np.isfinite(world_points).all(axis=1)))
        raise _fail_transform(stage, prim, f"the world transform carries points[{bad}] {points[bad].tolist()} beyond float64's range")
    mirrored = determinant_sign(matrix) < 0.0
    left_handed = mesh.GetOrientationAttr().Get(time) == UsdGeom.Tokens.leftHanded
    double_sided = bool(mesh.GetDoubleSidedAttr().Get(time))
    scheme = str(mesh.GetSubdivisionSchemeAttr().Get(time) or UsdGeom.Tokens.catmullClark)
    holes = previous.hole_faces if reusable is not None else _hole_faces(stage, mesh, time, counts.shape[0])

    def geometry(normal_values, unit_normals, interpolation, source, face_normals):
        reusable = None
        if previous is not None or _might_vary(points_attribute):  # a frame range: say what another time may take
            topology_static = not any(_might_vary(a) for a in (counts_attribute, indices_attribute, mesh.GetHoleIndicesAttr()))
            normals_static = source in ("normals", "primvars:normals") and not _normals_might_vary(mesh)
            reusable = _Reusable(matrix, topology_static, normals_static, not _transform_might_vary(prim))
        return MeshGeometry(
            path=str(prim.GetPath()), points=world_points, face_vertex_counts=counts, face_vertex_indices=indices,
            normals=normal_values, normals_interpolation=interpolation, normals_source=source, face_normals=face_normals,
            double_sided=double_sided, handedness_flipped=bool(left_handed != mirrored), hole_faces=holes,
            subdivision_scheme=scheme, reusable=reusable, unit_normals=unit_normals, world_box=world_point_box(point_range, matrix),
        )

    if not normals:  # no light reaches the mesh: same colours whatever the normals (and facing)
        face_normals = np.zeros((counts.shape[0], 3)) if double_sided else None
        return geometry(np.zeros((points.shape[0], 3)), True, "vertex", "unused", face_normals)

    to_world_normal = normal_matrix(matrix)
    authored = None
    if scheme in _POLYGONAL_SCHEMES:
        authored = _authored_normals(stage, mesh, time, MeshTopology(counts, indices, points.shape[0]))
    local_points = None
    face_normals = None
    if double_sided or (authored is None and scheme in _FLAT_SCHEMES):  # facing, or faceted normals
        local_points = np.asarray(points, dtype=np.float64)
        area_vectors = topology.face_area_vectors(local_points, counts, indices)
        if left_handed:
            area_vectors = np.negative(area_vectors, out=area_vectors)  # leftHanded: the front is clockwise
        face_normals = world_normals(area_vectors, to_world_normal)
        if holes is not None:
            face_normals[holes] = 0.0

    if authored is not None:
        values, interpolation, source = authored
        if interpolation in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
            return geometry(*authored_world_normals(values, to_world_normal), "vertex", source, face_normals)
        if interpolation == UsdGeom.Tokens.constant:
            unit = world_normals(values, to_world_normal)
            return geometry(np.repeat(unit, points.shape[0], axis=0), True, "vertex", source, face_normals)
        corner_face = topology.corner_faces(counts)
        corner_normals, unit = authored_world_normals(expand_to_corners(values, interpolation, indices, corner_face), to_world_normal)
        if holes is not None:
            if not corner_normals.flags.writeable:  # faceVarying normals as stored
                corner_normals = corner_normals.copy()
            corner_normals[holes[corner_face]] = 0.0
        return geometry(corner_normals, unit, "faceVarying", source, face_normals)
    if scheme in _FLAT_SCHEMES:  # each corner takes its face's normal
        return geometry(np.repeat(face_normals, counts, axis=0), True, "faceVarying", "faceted", face_normals)
    if local_points is None:
        local_points = np.asarray(points, dtype=np.float64)
    sums = topology.smooth_point_normals(local_points, counts, indices, holes)
    if left_handed:
        sums = np.negative(sums, out=sums)
    return geometry(world_normals(sums, to_world_normal), True, "vertex", "smooth", face_normals)


def _check_topology(stage, prim, counts_attribute, indices_attribute, counts: np.ndarray, indices: np.ndarray, point_count: int) -> None:
    """Counts that add up to the indices, indices within the points (one-line errors otherwise)."""
    if counts.min() < 0:
        bad = int(np.argwhere(counts < 0)[0, 0])
        raise _fail(stage, prim, counts_attribute.GetName(), f"face {bad} has a negative vertex count {int(counts[bad])}")
    if int(counts.sum()) != indices.shape[0]:
        raise _fail(
            stage, prim, counts_attribute.GetName(),
            f"the counts add up to {int(counts.sum())} but faceVertexIndices has {indices.shape[0]} entries",
        )
    if indices.shape[0] and _out_of_range(indices, point_count):
        out_of_range = (indices < 0) | (indices >= point_count)
        bad = int(np.argwhere(out_of_range)[0, 0])
        raise _fail(
            stage, prim, indices_attribute.GetName(),
            f"entry {bad} is {int(indices[bad])}, out of range [0, {point_count}) of points",
        )


def _out_of_range(indices: np.ndarray, count: int) -> bool:
    """Some index is outside [0, count): for int32 indices one pass, by their uint32 view, in
    which a negative index is at least 2^31, beyond any count of int32-indexed points."""
    if indices.dtype == np.int32:
        return int(indices.view(np.uint32).max()) >= count
    return bool(indices.min() < 0 or indices.max() >= count)


def _read_again(stage, prim, xform_cache, points, point_range, previous: MeshGeometry, normals: bool) -> MeshGeometry | None:
    """``read_mesh`` at another time of a mesh whose topology cannot vary, when its normals can be
    the previous read's (authored, cannot vary, same transform, not doubleSided): only the
    points are new. None otherwise (``read_mesh`` then computes the normals on the previous
    read's topology)."""
    reusable = previous.reusable
    if reusable.transform:  # checked at the first read
        matrix, same_transform = reusable.matrix, True
    else:
        matrix = world_matrix(xform_cache, prim)
        same_transform = bool(np.array_equal(matrix, reusable.matrix))
    if not (normals and reusable.normals and same_transform and not previous.double_sided):
        return None
    world_points = transform_points(points, matrix)
    if may_overflow(points, matrix) and not np.isfinite(world_points).all():
        bad = int(np.argmin(np.isfinite(world_points).all(axis=1)))
        raise _fail_transform(stage, prim, f"the world transform carries points[{bad}] {points[bad].tolist()} beyond float64's range")
    return MeshGeometry(
        path=previous.path, points=world_points, face_vertex_counts=previous.face_vertex_counts,
        face_vertex_indices=previous.face_vertex_indices, normals=previous.normals,
        normals_interpolation=previous.normals_interpolation, normals_source=previous.normals_source,
        face_normals=previous.face_normals, double_sided=previous.double_sided,
        handedness_flipped=previous.handedness_flipped, hole_faces=previous.hole_faces,
        subdivision_scheme=previous.subdivision_scheme, reusable=reusable, unit_normals=previous.unit_normals,
        world_box=world_point_box(point_range, matrix),
    )
