"""UsdShade bindings to GL materials per face, colour material, and the light-model settings.

The "Binding", "GeomSubsets", "displayColor" and "Light-model settings" sections of
docs/usd-to-gl.md: a mesh's bound Materials (purpose preview, falling back to all-purpose,
then full; GeomSubsets of family materialBind per face), each mapped once per time by
``usd.preview_surface``; primvars:displayColor / displayOpacity as GL_COLOR_MATERIAL when no
material is bound; the root layer's ``customLayerData["warpLight"]``. The UsdShade attribute
names live in this module, ``usd.preview_surface`` and ``usd.vertex_material``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from pxr import Usd, UsdGeom, UsdShade

from ..model import Material
from .lights import FALLOFFS
from .preview_surface import (
    MAX_SHININESS,
    PER_VERTEX_INPUTS,
    PREVIEW_SURFACE_FALLBACKS,
    InputSource,
    material_from_usd,
    materialx_warnings,
    metallic_specular,
    shininess_from_roughness,
)
from .primvars import (
    INTERPOLATIONS,
    MeshTopology,
    element_count,
    expand_to_corners,
    read_topology,
)
from .textures import texture_seconds
from .time import time_key
from .values import exact_bool, finite_triple

__all__ = [
    "MeshMaterials",
    "read_mesh_materials",
    "material_from_usd",
    "read_light_model_settings",
    "materialx_warnings",
    "InputSource",
    "PER_VERTEX_INPUTS",
    "shininess_from_roughness",
    "metallic_specular",
    "PREVIEW_SURFACE_FALLBACKS",
    "MAX_SHININESS",
    "texture_seconds",
]

Warn = Callable[[str], None]

# The root layer's customLayerData dictionary holding the light-model settings.
_LAYER_SETTINGS = "warpLight"
_LAYER_SETTINGS_KEYS = {
    "ambient": "ambient",
    "localViewer": "local_viewer",
    "separateSpecular": "separate_specular",
    "falloff": "falloff",
}

_BINDING_PURPOSES = (UsdShade.Tokens.preview, UsdShade.Tokens.full)  # preview falls back to allPurpose
_SUBSET_FAMILY = UsdShade.Tokens.materialBind

#: ``cache`` key of the set of material paths already warned about.
_WARNED = "warned material paths"


@dataclass
class MeshMaterials:
    """The GL materials of one mesh.

    Attributes:
        materials: the distinct materials the mesh's faces use (at least one).
        face_material: (F,) int32 index into ``materials`` per face, or ``None`` when every
            face uses ``materials[0]`` (no GeomSubsets of family materialBind).
        vertex_color: (n, 4) float64 RGBA, GL_COLOR_MATERIAL with AMBIENT_AND_DIFFUSE (the
            ambient and diffuse RGBA of the materials are replaced), or ``None``: from
            primvars:displayColor / displayOpacity when no material is bound at all, or the
            colours of textures and primvar readers (``usd.vertex_material.with_vertex_material``).
        vertex_color_interpolation: how ``vertex_color`` maps onto the mesh: "constant" (n = 1),
            "uniform" (per face), "vertex" / "varying" (per point) or "faceVarying" (per
            face-vertex); ``None`` without ``vertex_color``.
        vertex_emission: (n, 3) float64 emission on the elements of ``vertex_color`` (same
            interpolation), added to the shaded colour after shading (the sum clamped to 1);
            the materials' own emission is then zero. ``None``: the materials' emission.
        material_paths: the Material prim path of each entry of ``materials``; "" for GL's
            default material (no bound material).
    """

    materials: list[Material]
    face_material: np.ndarray | None = None
    vertex_color: np.ndarray | None = None
    vertex_color_interpolation: str | None = None
    material_paths: list[str] = field(default_factory=list)
    vertex_emission: np.ndarray | None = None


# ---------------------------------------------------------------------------------------------
# Binding, subsets, cache


def _bound_material(prim: Usd.Prim) -> Usd.Prim | None:
    """The Material bound to ``prim`` for previews, as usdview resolves it.

    Purpose preview (which falls back to all-purpose bindings), then full.
    """
    binding = UsdShade.MaterialBindingAPI(prim)
    for purpose in _BINDING_PURPOSES:
        material, _ = binding.ComputeBoundMaterial(purpose)
        if material and material.GetPrim().IsValid():
            return material.GetPrim()
    return None


def _bound_materials(prims: list[Usd.Prim]) -> list[Usd.Prim | None]:
    """``_bound_material`` of each prim, resolved together (``ComputeBoundMaterials`` shares
    one binding cache over the prims: a mesh's subsets ask the same ancestors)."""
    bound: list[Usd.Prim | None] = [None] * len(prims)
    pending = list(range(len(prims)))
    for purpose in _BINDING_PURPOSES:
        if not pending:
            break
        materials, _ = UsdShade.MaterialBindingAPI.ComputeBoundMaterials([prims[index] for index in pending], purpose)
        unbound = []
        for index, material in zip(pending, materials):
            if material and material.GetPrim().IsValid():
                bound[index] = material.GetPrim()
            else:
                unbound.append(index)
        pending = unbound
    return bound


#: The direct-binding relationships, all-purpose first (``MaterialBindingAPI.GetDirectBindingRel``'s names).
_DIRECT_BINDINGS = tuple(
    UsdShade.Tokens.materialBinding + ("" if purpose == UsdShade.Tokens.allPurpose else ":" + purpose)
    for purpose in (UsdShade.Tokens.allPurpose, *_BINDING_PURPOSES)
)


def _warn_dangling_bindings(prim: Usd.Prim, warn: Warn) -> None:
    """One warning per direct binding of ``prim`` whose target is not a Material on the stage
    (ComputeBoundMaterial skips it: the mesh gets what else binds, or GL's default)."""
    for name in _DIRECT_BINDINGS:
        if not prim.HasRelationship(name):  # most prims have one binding or none: a third of the calls
            continue
        relationship = prim.GetRelationship(name)  # GetDirectBindingRel without the API object
        for target in relationship.GetTargets():
            material = prim.GetStage().GetPrimAtPath(target)
            if not material or not material.IsA(UsdShade.Material):
                warn(f"{prim.GetPath()}.{relationship.GetName()}: targets {target}, which is not a Material on the stage; ignored")


class _Quiet:
    """A warn callable that forwards each material's warnings only the first time."""

    def __init__(self, warn: Warn, cache: dict | None, path: str):
        self._warn, self._path = warn, path
        self._warned = cache.setdefault(_WARNED, set()) if cache is not None else set()

    def __call__(self, message: str) -> None:
        if self._path not in self._warned:
            self._warned.add(self._path)
            self._warn(message)


def _resolve(material_prim: Usd.Prim | None, time, warn: Warn, cache: dict | None, use_textures: bool = True) -> tuple[str, Material]:
    """(path, GL material) of a bound Material (or GL's default), resolved once per time via ``cache``."""
    if material_prim is None:
        return "", Material()
    path = str(material_prim.GetPath())
    key = (path, time_key(time), use_textures)
    if cache is not None and key in cache:
        return path, cache[key]
    material = material_from_usd(material_prim, time, _Quiet(warn, cache, path), use_textures=use_textures, cache=cache)
    if cache is not None:
        cache[key] = material
    return path, material


def _subset_faces(subset: UsdGeom.Subset, time, face_count: int) -> np.ndarray:
    """The checked face indices of a materialBind subset."""
    indices = subset.GetIndicesAttr().Get(time)
    faces = np.asarray(indices if indices is not None else [], dtype=np.int64)
    if faces.size and (faces.min() < 0 or faces.max() >= face_count):
        bad = int(faces[(faces < 0) | (faces >= face_count)][0])
        raise ValueError(f"{subset.GetPath()}: indices holds face {bad}, out of range for {face_count} faces")
    return faces


def _face_keys(mesh_prim: Usd.Prim, time, topology: MeshTopology, warn: Warn) -> tuple[list[Usd.Prim | None], np.ndarray | None]:
    """The materials bound per face: (bound Material prims, per-face index into them or None)."""
    _warn_dangling_bindings(mesh_prim, warn)
    subsets = UsdShade.MaterialBindingAPI(mesh_prim).GetMaterialBindSubsets()
    face_count = topology.face_count if subsets else 0
    if face_count == 0:  # no subsets, or no faces for them to select
        return [_bound_material(mesh_prim)], None
    face_slot = np.zeros(face_count, dtype=np.int32)  # slot 0: the mesh's own binding
    claimed = np.zeros(face_count, dtype=bool)
    bound: list[Usd.Prim | None] = [None]  # slot 0 is looked up below, if a face keeps it
    bound_prims = []  # the subsets' prims, in slot order, looked up together below
    for subset in subsets:
        if subset.GetElementTypeAttr().Get() != UsdGeom.Tokens.face:
            warn(f"{subset.GetPath()}: a materialBind subset of {subset.GetElementTypeAttr().Get()!r} elements; ignored")
            continue
        faces = _subset_faces(subset, time, face_count)
        overlap = claimed[faces]
        if overlap.any():  # family materialBind must not overlap: the first subset keeps the face
            warn(f"{subset.GetPath()}: {int(overlap.sum())} face(s) already in another materialBind subset; kept there")
            faces = faces[~overlap]
        subset_prim = subset.GetPrim()
        _warn_dangling_bindings(subset_prim, warn)
        bound_prims.append(subset_prim)
        face_slot[faces] = len(bound_prims)
        claimed[faces] = True
    if claimed.all():  # no face keeps the mesh's own binding (read_mesh_materials drops the slot)
        return bound + _bound_materials(bound_prims), face_slot
    return _bound_materials([mesh_prim, *bound_prims]), face_slot


# ---------------------------------------------------------------------------------------------
# displayColor / displayOpacity


def _primvar_values(mesh_prim: Usd.Prim, primvar: UsdGeom.Primvar, time, width: int) -> tuple[np.ndarray, str] | None:
    """(flattened values as (n, width) float64, interpolation) of an authored primvar, else None."""
    if not primvar or not primvar.HasAuthoredValue():
        return None
    values = primvar.ComputeFlattened(time)
    if values is None:
        return None
    where, name = str(mesh_prim.GetPath()), primvar.GetName()
    interpolation = str(primvar.GetInterpolation())
    if interpolation not in INTERPOLATIONS:
        raise ValueError(f"{where}: {name} has unknown interpolation {interpolation!r}")
    try:
        array = np.asarray(values, dtype=np.float64).reshape(-1, width)
    except ValueError:
        raise ValueError(f"{where}: {name} must hold {width}-component values") from None
    if not np.isfinite(array).all():
        raise ValueError(f"{where}: {name} holds non-finite values")
    return array, interpolation


def _check_count(where: str, name: str, array: np.ndarray, interpolation: str, topology: MeshTopology) -> None:
    expected = element_count(interpolation, topology)
    if len(array) != expected:
        raise ValueError(f"{where}: {name} has {len(array)} values; {interpolation} interpolation needs {expected}")


def _to_face_varying(array: np.ndarray, interpolation: str, topology: MeshTopology) -> np.ndarray:
    return expand_to_corners(array, interpolation, topology.face_vertex_indices, topology.corner_face)


def _common(color, opacity, topology: MeshTopology) -> tuple[np.ndarray, np.ndarray, str]:
    """displayColor and displayOpacity brought to one interpolation (constant broadcasts)."""
    (rgb, rgb_interp), (alpha, alpha_interp) = color, opacity
    per_point = ("vertex", "varying")
    if rgb_interp == alpha_interp or (rgb_interp in per_point and alpha_interp in per_point):
        return rgb, alpha, rgb_interp
    if rgb_interp == "constant":
        return np.repeat(rgb, len(alpha), axis=0), alpha, alpha_interp
    if alpha_interp == "constant":
        return rgb, np.repeat(alpha, len(rgb), axis=0), rgb_interp
    return _to_face_varying(rgb, rgb_interp, topology), _to_face_varying(alpha, alpha_interp, topology), "faceVarying"


def _display_color(mesh_prim: Usd.Prim, time, topology: MeshTopology) -> tuple[np.ndarray, str] | None:
    """GL_COLOR_MATERIAL colours (n, 4) from displayColor / displayOpacity, with their interpolation.

    Without displayColor the RGB is GL's default diffuse (0.8); without displayOpacity alpha is 1.
    """
    gprim = UsdGeom.Gprim(mesh_prim)
    color = _primvar_values(mesh_prim, gprim.GetDisplayColorPrimvar(), time, 3)
    opacity = _primvar_values(mesh_prim, gprim.GetDisplayOpacityPrimvar(), time, 1)
    if color is None and opacity is None:
        return None
    where = str(mesh_prim.GetPath())
    default_rgb = np.asarray([Material().diffuse[:3]])
    color = color or (default_rgb, "constant")
    opacity = opacity or (np.ones((1, 1)), "constant")
    _check_count(where, gprim.GetDisplayColorPrimvar().GetName(), color[0], color[1], topology)
    _check_count(where, gprim.GetDisplayOpacityPrimvar().GetName(), opacity[0], opacity[1], topology)
    rgb, alpha, interpolation = _common(color, opacity, topology)
    return np.concatenate([rgb, alpha], axis=1), interpolation


def read_mesh_materials(
    mesh_prim: Usd.Prim,
    time,
    *,
    topology: MeshTopology | None = None,
    warn: Warn = warnings.warn,
    cache: dict | None = None,
    use_textures: bool = True,
) -> MeshMaterials:
    """The GL materials of a mesh: bound Materials, GeomSubsets per face, or displayColor.

    Args:
        mesh_prim: a UsdGeom.Mesh prim (an instance proxy is fine).
        time: a ``Usd.TimeCode`` (or a number of one).
        topology: the mesh's topology as ``usd.stage.read_mesh`` read and checked it
            (``MeshGeometry.topology``); None reads it here (unchecked).
        warn: called with one line per material that cannot be mapped exactly (once per
            material when ``cache`` is shared).
        cache: a dict shared across meshes (and frames) of one stage: each Material prim is
            resolved once per time code. Its contents are internal.

    Raises:
        ValueError: invalid material values, subset indices out of range, display primvars
            whose counts do not match the mesh; the message names the prim and attribute.
    """
    if topology is None:
        topology = read_topology(mesh_prim, time)
    bound, face_slot = _face_keys(mesh_prim, time, topology, warn)
    if face_slot is not None:  # drop slots no face uses (e.g. the mesh's own when subsets cover all)
        used = np.unique(face_slot)
        bound = [bound[slot] for slot in used]
        face_slot = np.searchsorted(used, face_slot).astype(np.int32)
    resolved = [_resolve(prim, time, warn, cache, use_textures) for prim in bound]
    # one entry per distinct Material prim
    paths: list[str] = []
    materials: list[Material] = []
    remap = np.empty(len(resolved), dtype=np.int32)
    for slot, (path, material) in enumerate(resolved):
        if path not in paths:
            paths.append(path)
            materials.append(material)
        remap[slot] = paths.index(path)
    if face_slot is not None:
        face_slot = remap[face_slot]
        if len(materials) == 1:
            face_slot = None
    result = MeshMaterials(materials=materials, face_material=face_slot, material_paths=paths)
    if all(prim is None for prim in bound):
        display = _display_color(mesh_prim, time, topology)
        if display is not None:
            result.vertex_color, result.vertex_color_interpolation = display
    return result


# ---------------------------------------------------------------------------------------------
# Light-model settings


def read_light_model_settings(stage: Usd.Stage, *, warn: Warn = warnings.warn) -> dict[str, object]:
    """The light-model settings of the root layer's customLayerData["warpLight"].

    Recognized keys: ``ambient`` (float3), ``localViewer`` (bool), ``separateSpecular`` (bool),
    ``falloff`` (string, "gl" or "physical": one falloff mode for every light, see
    ``lights.light_falloff``).

    Returns:
        A dict with the keys that are set among ``ambient`` (RGBA, alpha 1),
        ``local_viewer`` and ``separate_specular`` (LightModel's field names) and ``falloff``
        (``lights.read_lights``'s argument); empty when the layer has no such dictionary.
        Unknown keys are ignored with a warning.

    Raises:
        ValueError: a value of the wrong type, naming the key.
    """
    data = stage.GetRootLayer().customLayerData.get(_LAYER_SETTINGS)
    where = f"customLayerData[{_LAYER_SETTINGS!r}]"
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"root layer: {where} must be a dictionary, got {data!r}")
    settings: dict[str, object] = {}
    for key, value in data.items():
        if key == "provenance":  # what made an output (usd.write.write_settings): not a setting
            continue
        if key not in _LAYER_SETTINGS_KEYS:
            warn(f"root layer: {where} key {key!r} is not a light-model setting; ignored")
        elif key == "ambient":
            settings["ambient"] = (*finite_triple(f"root layer: {where}", key, value), 1.0)
        elif key == "falloff":
            if not isinstance(value, str) or value not in FALLOFFS:
                raise ValueError(f"root layer: {where}: {key} must be one of {', '.join(map(repr, FALLOFFS))}, got {value!r}")
            settings["falloff"] = value
        else:
            settings[_LAYER_SETTINGS_KEYS[key]] = exact_bool(f"root layer: {where}", key, value)
    return settings
