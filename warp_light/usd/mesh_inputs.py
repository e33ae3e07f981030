"""One mesh's engine inputs: one row per output element, the output interpolation, the facing.

The "Output interpolation" and "doubleSided" clauses of docs/usd-to-gl.md:

* Output interpolation: "faceVarying" when the normals are faceVarying (authored, uniform or
  faceted), when the mesh is doubleSided, when GeomSubsets bind more than one material, or
  when the vertex colour is uniform or faceVarying; else "vertex".
* doubleSided: GL two-sided lighting. Each face is front- or back-facing by its geometric
  normal (winding and orientation, after the transform) towards the viewer: with a
  perspective camera ``n . (eye - centroid) >= 0`` is front, otherwise (orthographic camera
  or GL's default eye) ``n . viewer_direction >= 0``. A back face is shaded with ``back=True``
  (negated normals, the same material: USD has no back material).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import UsdGeom

from ..model import Material
from .materials import MeshMaterials
from .primvars import element_count, expand_to_corners
from .stage import MeshGeometry, UsdInputError, Viewer

__all__ = ["MeshInputs", "mesh_inputs", "back_facing_faces", "output_interpolation", "ENGINE_ARGUMENT_ATTRIBUTES"]

#: The USD attribute behind each engine argument, for the messages of engine errors.
ENGINE_ARGUMENT_ATTRIBUTES = {"positions": "points (in world space)", "vertex_color": "primvars:displayColor"}


@dataclass
class MeshInputs:
    """The engine's arguments for one mesh, one row per output element.

    Attributes:
        interpolation: "vertex" (rows = points) or "faceVarying" (rows = face corners).
        positions: (N, 3) float64 world positions.
        normals: (N, 3) world normals: unit float64 (zero where undefined), or authored ones
            as stored when ``MeshGeometry.unit_normals`` is False (the engine normalizes them).
        material: one Material, or the list that ``material_index`` selects from.
        material_index: (N,) int64 per-row index into ``material``, or None.
        vertex_color: (N, 3|4) float64 GL_COLOR_MATERIAL colours, or None.
        back_facing: (N,) bool rows of back faces for two-sided meshes, else None.
        emission: (N, 3) float64 emission to add to the shaded colours (the sum clamped to
            1, on both sides), or None (``MeshMaterials.vertex_emission``).
    """

    interpolation: str
    positions: np.ndarray
    normals: np.ndarray
    material: Material | list
    material_index: np.ndarray | None
    vertex_color: np.ndarray | None
    back_facing: np.ndarray | None
    emission: np.ndarray | None = None

    @property
    def materials(self) -> tuple[Material, ...]:
        """The material(s) as a tuple (one entry unless indexed)."""
        return tuple(self.material) if isinstance(self.material, list) else (self.material,)


def _uses_several_materials(mesh_materials: MeshMaterials) -> bool:
    face_material = mesh_materials.face_material
    return face_material is not None and len(mesh_materials.materials) > 1 and np.unique(face_material).size > 1


def output_interpolation(geometry: MeshGeometry, mesh_materials: MeshMaterials) -> str:
    """"faceVarying" or "vertex": the interpolation of the lit values (module docstring)."""
    color_per_face = mesh_materials.vertex_color is not None and mesh_materials.vertex_color_interpolation in (
        UsdGeom.Tokens.uniform,
        UsdGeom.Tokens.faceVarying,
    )
    if (
        geometry.double_sided
        or geometry.normals_interpolation == "faceVarying"
        or _uses_several_materials(mesh_materials)
        or color_per_face
    ):
        return "faceVarying"
    return "vertex"


def back_facing_faces(geometry: MeshGeometry, viewer: Viewer) -> np.ndarray:
    """(F,) True where a face turns its back to the viewer (GL's facing test, by projection)."""
    if viewer.camera is not None and viewer.projection == UsdGeom.Tokens.perspective:
        with np.errstate(over="ignore", invalid="ignore"):
            towards_viewer = np.asarray(viewer.position) - geometry.face_centroids
            facing = np.einsum("ij,ij->i", geometry.face_normals, towards_viewer)
        overflowed = ~np.isfinite(facing)
        if overflowed.any():  # points near float64's limit: the same signs from a 2^-4 scaled difference
            scaled = np.ldexp(np.asarray(viewer.position), -4) - np.ldexp(geometry.face_centroids[overflowed], -4)
            facing[overflowed] = np.einsum("ij,ij->i", geometry.face_normals[overflowed], scaled)
        return facing < 0.0
    towards_viewer = np.broadcast_to(np.asarray(viewer.direction), geometry.face_normals.shape)
    return np.einsum("ij,ij->i", geometry.face_normals, towards_viewer) < 0.0


def _check_count(file: str, path: str, what: str, count: int, interpolation: str, geometry: MeshGeometry) -> None:
    expected = element_count(interpolation, geometry.topology)
    if expected is None or count != expected:
        raise UsdInputError(f"{what} has {count} values for interpolation {interpolation!r}, which needs {expected}", file=file, prim=path)


def mesh_inputs(geometry: MeshGeometry, mesh_materials: MeshMaterials, viewer: Viewer, file: str) -> MeshInputs:
    """The engine's arguments for one mesh (facing decided for ``viewer``).

    Raises:
        UsdInputError: per-face material indices or vertex colours that do not fit the mesh.
    """
    interpolation = output_interpolation(geometry, mesh_materials)
    materials = list(mesh_materials.materials) or [Material()]
    face_material = mesh_materials.face_material
    if face_material is not None:
        face_material = np.asarray(face_material, dtype=np.int64)
        _check_count(file, geometry.path, "the per-face material index", face_material.shape[0], "uniform", geometry)
        if face_material.size and (face_material.min() < 0 or face_material.max() >= len(materials)):
            raise UsdInputError("a per-face material index is out of range", file=file, prim=geometry.path)
    vertex_color = mesh_materials.vertex_color
    if vertex_color is not None:
        vertex_color = np.asarray(vertex_color, dtype=np.float64)
        vertex_color = vertex_color.reshape(vertex_color.shape[0], -1)
        _check_count(file, geometry.path, "the vertex colour", vertex_color.shape[0], mesh_materials.vertex_color_interpolation, geometry)
    emission = mesh_materials.vertex_emission
    if emission is not None:
        emission = np.asarray(emission, dtype=np.float64).reshape(-1, 3)
        _check_count(file, geometry.path, "the vertex emission", emission.shape[0], mesh_materials.vertex_color_interpolation, geometry)

    indices = geometry.face_vertex_indices
    if interpolation == "vertex":
        positions = geometry.points
        normals = geometry.normals
        if face_material is not None and len(materials) > 1:
            materials = [materials[int(face_material[0])]]  # one material over the whole mesh
        material_index = None
        if vertex_color is not None and mesh_materials.vertex_color_interpolation == UsdGeom.Tokens.constant:
            vertex_color = np.repeat(vertex_color, geometry.point_count, axis=0)
            if emission is not None:
                emission = np.repeat(emission, geometry.point_count, axis=0)
        back_facing = None
    else:
        corner_face = geometry.corner_face  # made on first use: a vertex-interpolated mesh needs none
        positions = geometry.points[indices]
        normals = geometry.normals[indices] if geometry.normals_interpolation == "vertex" else geometry.normals
        material_index = face_material[corner_face] if face_material is not None and len(materials) > 1 else None
        if vertex_color is not None:
            vertex_color = expand_to_corners(vertex_color, mesh_materials.vertex_color_interpolation, indices, corner_face)
            if emission is not None:
                emission = expand_to_corners(emission, mesh_materials.vertex_color_interpolation, indices, corner_face)
        back_facing = back_facing_faces(geometry, viewer)[corner_face] if geometry.double_sided else None
    material = materials if material_index is not None else materials[0]
    return MeshInputs(interpolation, positions, normals, material, material_index, vertex_color, back_facing, emission)
