"""Read a stage into what the preview renderer needs: triangles, per-corner colours, camera rays.

The renderer (warp_light/render.py) ray casts triangles and interpolates the colours of their
three corners with barycentric weights, as GL's Gouraud shading does. This module turns a
composed stage into those plain arrays, in world space, and never imports warp:

* Meshes: those of :func:`warp_light.usd.stage.iter_mesh_prims` (active, not invisible,
  instance proxies included), in world space through :func:`read_mesh`, which also validates
  counts, indices and finiteness. Polygons become triangle fans (corner 0, k, k + 1), and each
  triangle keeps the face-vertex (corner) indices it came from.
* Colours: ``primvars:<name>`` (default ``displayColor``), flattened if indexed, with its
  interpolation: vertex/varying (per point), faceVarying (per corner), uniform (per face) or
  constant. A mesh without the primvar is drawn in :data:`MISSING_COLOR` with a warning.
* Camera: a ``UsdGeom.Camera`` (``GetCamera(time).frustum``: perspective or orthographic),
  its window conformed to the image's aspect ratio by enlarging it, so that the whole
  aperture stays in view (CameraUtil's "fit" policy), rays starting on the near clipping plane. Without a camera, a
  perspective view that frames the stage's bounds from the front (+Z for Y-up stages, -Y for
  Z-up), looking at the centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom

from .primvars import MeshTopology, element_count, expand_to_corners
from .stage import UsdInputError, iter_mesh_prims, read_mesh, stage_file

__all__ = [
    "MISSING_COLOR",
    "RenderCamera",
    "RenderInput",
    "fan_triangles",
    "read_camera",
    "framing_camera",
    "read_render_input",
]

#: The colour of a mesh that has no colour primvar (a neutral mid grey).
MISSING_COLOR = (0.5, 0.5, 0.5)

Warn = Callable[[str], None]


@dataclass(frozen=True)
class RenderCamera:
    """A pinhole or orthographic camera in world space.

    Attributes:
        position: the eye, world units.
        axes: (3, 3) rows are the camera's unit X (right), Y (up) and Z (backwards) axes in world space.
        projection: "perspective" or "orthographic".
        window: (left, right, bottom, top) of the image window: on the plane one unit in front
            of the eye for perspective (tangents of the half angles), in world units for orthographic.
        near: distance of the near clipping plane along the view axis, world units (rays start there).
        path: the camera prim, or None for a framing default.
    """

    position: tuple[float, float, float]
    axes: np.ndarray
    projection: str
    window: tuple[float, float, float, float]
    near: float = 0.0
    path: str | None = None

    def conformed_window(self, aspect: float) -> tuple[float, float, float, float]:
        """The window enlarged about its centre to ``aspect`` = width / height (CameraUtil "fit")."""
        left, right, bottom, top = self.window
        center_x, center_y = (left + right) / 2, (bottom + top) / 2
        half_width, half_height = (right - left) / 2, (top - bottom) / 2
        if half_width / half_height < aspect:
            half_width = half_height * aspect
        else:
            half_height = half_width / aspect
        return (center_x - half_width, center_x + half_width, center_y - half_height, center_y + half_height)

    def rays(self, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """One ray per pixel centre, row 0 at the top.

        Returns:
            (origins, directions): each (height * width, 3) float64, directions unit length,
            origins on the near plane.
        """
        left, right, bottom, top = self.conformed_window(width / height)
        x = left + (np.arange(width) + 0.5) / width * (right - left)
        y = top - (np.arange(height) + 0.5) / height * (top - bottom)
        grid_x, grid_y = np.meshgrid(x, y)  # (height, width)
        right_axis, up_axis, back_axis = np.asarray(self.axes, dtype=np.float64)
        position = np.asarray(self.position, dtype=np.float64)
        if self.projection == "orthographic":
            origins = position + grid_x[..., None] * right_axis + grid_y[..., None] * up_axis - self.near * back_axis
            directions = np.broadcast_to(-back_axis, origins.shape)
        else:
            towards = grid_x[..., None] * right_axis + grid_y[..., None] * up_axis - back_axis  # view-axis length 1
            origins = position + self.near * towards
            directions = towards / np.linalg.norm(towards, axis=-1, keepdims=True)
        return origins.reshape(-1, 3), np.ascontiguousarray(directions.reshape(-1, 3))


@dataclass
class RenderInput:
    """Everything the ray caster needs, as numpy arrays in world space.

    Attributes:
        points: (P, 3) float64 world positions of all meshes, concatenated.
        triangles: (T, 3) int64 indices into ``points``, fans of the faces.
        corner_colors: (T, 3, 3) float32 colour at each triangle corner.
        triangle_mesh: (T,) index into ``mesh_paths`` of the mesh of each triangle.
        triangle_corners: (T, 3) the face-vertex (corner) index, within its mesh, of each triangle corner.
        mesh_paths: the rendered meshes' prim paths.
        camera: the view.
    """

    points: np.ndarray
    triangles: np.ndarray
    corner_colors: np.ndarray
    triangle_mesh: np.ndarray
    triangle_corners: np.ndarray
    mesh_paths: list[str]
    camera: RenderCamera
    warnings: list[str] = field(default_factory=list)

    @property
    def triangle_count(self) -> int:
        return int(self.triangles.shape[0])


def fan_triangles(face_vertex_counts: np.ndarray) -> np.ndarray:
    """Triangle fans of polygons as corner (face-vertex) indices.

    Face f with n corners starting at corner s gives triangles (s, s + k, s + k + 1) for
    k = 1 .. n - 2; faces with fewer than 3 corners give none.

    Returns:
        (T, 3) int64 corner indices.
    """
    counts = np.asarray(face_vertex_counts, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]) if counts.size else counts
    per_face = np.maximum(counts - 2, 0)
    first = np.repeat(starts, per_face)
    # k within each face: 1 .. n-2
    offsets = np.arange(per_face.sum()) - np.repeat(np.cumsum(per_face) - per_face, per_face) + 1
    return np.stack([first, first + offsets, first + offsets + 1], axis=1)


def _read_colors(stage: Usd.Stage, prim: Usd.Prim, primvar_name: str, time, topology: MeshTopology):
    """(values (K, 3) float64, interpolation) of the colour primvar, or None when it is not authored."""
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar(primvar_name)
    if not primvar or not primvar.HasValue():
        return None
    attribute = f"primvars:{primvar_name}"
    flattened = primvar.ComputeFlattened(time)
    if flattened is None:
        return None
    values = np.asarray(flattened, dtype=np.float64)
    if values.ndim == 1:  # float[]: a grey level per element
        values = values[:, None]
    if values.ndim != 2 or values.shape[1] not in (1, 3, 4):
        raise UsdInputError(f"a colour needs 1, 3 or 4 components, got shape {values.shape}",
                            file=stage_file(stage), prim=str(prim.GetPath()), attribute=attribute)
    values = np.repeat(values, 3, axis=1) if values.shape[1] == 1 else values[:, :3]
    if not np.isfinite(values).all():
        bad = int(np.argwhere(~np.isfinite(values).any(axis=1))[0, 0])
        raise UsdInputError(f"element {bad} is not finite", file=stage_file(stage), prim=str(prim.GetPath()), attribute=attribute)
    interpolation = str(primvar.GetInterpolation())
    expected = element_count(interpolation, topology)
    if expected is None:
        raise UsdInputError(f"unknown interpolation {interpolation!r}", file=stage_file(stage), prim=str(prim.GetPath()), attribute=attribute)
    if values.shape[0] != expected:
        raise UsdInputError(f"{values.shape[0]} values for interpolation {interpolation!r}, which needs {expected}",
                            file=stage_file(stage), prim=str(prim.GetPath()), attribute=attribute)
    return values, interpolation


def read_camera(stage: Usd.Stage, path: str, time) -> RenderCamera:
    """The UsdGeom.Camera at ``path`` as a RenderCamera.

    Raises:
        UsdInputError: no such prim, or it is not a UsdGeom.Camera.
    """
    prim = _prim_or_none(stage, path)
    if not prim or not prim.IsA(UsdGeom.Camera):
        raise UsdInputError("no UsdGeom.Camera at this path", file=stage_file(stage), prim=path)
    frustum = UsdGeom.Camera(prim).GetCamera(time).frustum
    window = frustum.GetWindow()
    axes = np.array(Gf.Matrix4d().SetRotate(frustum.GetRotation()), dtype=np.float64)[:3, :3]
    projection = "orthographic" if frustum.GetProjectionType() == Gf.Frustum.Orthographic else "perspective"
    near = max(float(frustum.GetNearFar().GetMin()), 0.0)
    return RenderCamera(
        position=tuple(float(c) for c in frustum.GetPosition()),
        axes=axes,
        projection=projection,
        window=(window.GetMin()[0], window.GetMax()[0], window.GetMin()[1], window.GetMax()[1]),
        near=near,
        path=str(prim.GetPath()),
    )


def _prim_or_none(stage: Usd.Stage, path: str) -> Usd.Prim | None:
    if not Sdf.Path.IsValidPathString(path):
        return None
    prim = stage.GetPrimAtPath(path)
    return prim if prim.IsValid() else None


def framing_camera(points: np.ndarray, up_axis: str = "Y", vertical_fov_degrees: float = 40.0) -> RenderCamera:
    """A perspective camera in front of the bounds of ``points`` that sees all of them.

    The eye looks at the centre of the bounding box from +Z (Y-up) or -Y (Z-up), at the
    distance where the bounding sphere fits the vertical field of view.
    """
    if points.shape[0] == 0:
        low, high = np.full(3, -1.0), np.full(3, 1.0)
    else:
        low, high = points.min(axis=0), points.max(axis=0)
    center = low / 2 + high / 2  # halves first: no overflow near float64's limit
    half_extent = high / 2 - low / 2
    largest = float(np.abs(half_extent).max())
    # the length of the half diagonal, scaled by its largest component (no overflow)
    radius = max(largest * float(np.linalg.norm(half_extent / largest)) if largest > 0.0 else 0.0, 1e-6)
    half_angle = math.radians(vertical_fov_degrees) / 2
    distance = radius / math.sin(half_angle)
    if up_axis == "Z":
        axes = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    else:
        axes = np.eye(3)
    tangent = math.tan(half_angle)
    return RenderCamera(
        position=tuple(center + distance * axes[2]),
        axes=axes,
        projection="perspective",
        window=(-tangent, tangent, -tangent, tangent),
        near=max(distance - radius, 0.0) * 0.5,
        path=None,
    )


def _first_camera(stage: Usd.Stage) -> str | None:
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Camera):
            return str(prim.GetPath())
    return None


def read_render_input(
    stage: Usd.Stage,
    *,
    time=None,
    camera: str | None = None,
    primvar: str = "displayColor",
    warn: Warn | None = None,
) -> RenderInput:
    """Triangles, per-corner colours and the camera of a composed stage.

    Args:
        stage: the composed stage.
        time: a Usd.TimeCode or number; None means Usd.TimeCode.EarliestTime() (the first time
            sample where there are any, so that a multi-frame result shows its first frame).
        camera: a UsdGeom.Camera prim path; None: the stage's first camera, else a framing default.
        primvar: the colour primvar's name without the ``primvars:`` prefix.
        warn: called with each warning (default: collected in ``RenderInput.warnings`` only).

    Raises:
        UsdInputError: bad mesh data, a colour primvar of the wrong size or with non-finite
            values, or a ``camera`` that is not a UsdGeom.Camera.
    """
    warnings: list[str] = []

    def note(message: str) -> None:
        warnings.append(message)
        if warn is not None:
            warn(message)

    time_code = Usd.TimeCode.EarliestTime() if time is None else Usd.TimeCode(time)
    xform_cache = UsdGeom.XformCache(time_code)
    all_points, all_triangles, all_colors, all_mesh, all_corners, paths = [], [], [], [], [], []
    offset = 0
    uncoloured = []
    for prim in iter_mesh_prims(stage, time_code):
        mesh = read_mesh(stage, prim, time_code, xform_cache, warn=note)
        if mesh is None:
            continue
        corners = fan_triangles(mesh.face_vertex_counts)
        colors = _read_colors(stage, prim, primvar, time_code, mesh.topology)
        if colors is None:
            uncoloured.append(mesh.path)
            corner_values = np.broadcast_to(np.asarray(MISSING_COLOR), (mesh.corner_count, 3))
        else:
            corner_values = expand_to_corners(colors[0], colors[1], mesh.face_vertex_indices, mesh.corner_face)
        all_points.append(mesh.points)
        all_triangles.append(mesh.face_vertex_indices[corners] + offset)
        all_colors.append(np.asarray(corner_values, dtype=np.float32)[corners])
        all_mesh.append(np.full(corners.shape[0], len(paths), dtype=np.int64))
        all_corners.append(corners)
        paths.append(mesh.path)
        offset += mesh.point_count
    if uncoloured:
        shown = ", ".join(uncoloured[:3]) + (f" and {len(uncoloured) - 3} more" if len(uncoloured) > 3 else "")
        note(f"{stage_file(stage)}: no primvars:{primvar} on {shown}; drawn in grey")

    points = np.concatenate(all_points) if all_points else np.zeros((0, 3))
    camera_path = camera if camera is not None else _first_camera(stage)
    if camera_path is not None:
        view = read_camera(stage, camera_path, time_code)
    else:
        view = framing_camera(points, str(UsdGeom.GetStageUpAxis(stage)))
    return RenderInput(
        points=points,
        triangles=np.concatenate(all_triangles) if all_triangles else np.zeros((0, 3), dtype=np.int64),
        corner_colors=np.concatenate(all_colors) if all_colors else np.zeros((0, 3, 3), dtype=np.float32),
        triangle_mesh=np.concatenate(all_mesh) if all_mesh else np.zeros(0, dtype=np.int64),
        triangle_corners=np.concatenate(all_corners) if all_corners else np.zeros((0, 3), dtype=np.int64),
        mesh_paths=paths,
        camera=view,
        warnings=warnings,
    )
