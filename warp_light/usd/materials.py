"""UsdShade materials to GL materials (``warp_light.model.Material``), GeomSubsets, colour material.

The materials half of the "USD to GL" contract (docs/usd-to-gl.md, sections "Materials" and
"Light-model settings"); every UsdShade / UsdPreviewSurface attribute name and the
``warpLight`` layer-metadata keys appear in this module only.

UsdPreviewSurface to GL:

* diffuse = diffuseColor with alpha = opacity; ambient = diffuseColor; emission = emissiveColor;
* metallic workflow (useSpecularWorkflow = 0): diffuse and ambient x (1 - metallic), specular
  Storm's F0 = mix(R^2 c, c, metallic), c = mix(1, diffuseColor, metallic),
  R = (1 - ior) / (1 + ior); specular workflow: specular = specularColor;
* shininess = 2 / r^4 - 2 clamped to [0, 128], r = roughness (r = 0 gives 128): the Blinn-Phong
  exponent whose lobe matches a Beckmann lobe of roughness r^2 (alpha = r^2).
* An input driven by a texture or another shader takes its own authored value, else the
  spec's fallback, with one warning per material.
* ``gl:ambient``, ``gl:diffuse``, ``gl:specular``, ``gl:emission`` (color3f) and ``gl:shininess``
  (float) on the Material prim override the mapped values.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from pxr import Usd, UsdGeom, UsdShade

from ..model import Material
from .lights import FALLOFFS
from .values import exact_bool, finite_number, finite_triple

__all__ = [
    "MeshMaterials",
    "read_mesh_materials",
    "material_from_usd",
    "read_light_model_settings",
    "shininess_from_roughness",
    "metallic_specular",
    "PREVIEW_SURFACE_FALLBACKS",
    "MAX_SHININESS",
]

Warn = Callable[[str], None]

#: The largest GL specular exponent (GL accepts [0, 128]).
MAX_SHININESS = 128.0

#: The UsdPreviewSurface inputs the mapping reads, with the spec's fallback values.
PREVIEW_SURFACE_FALLBACKS: dict[str, object] = {
    "diffuseColor": (0.18, 0.18, 0.18),
    "emissiveColor": (0.0, 0.0, 0.0),
    "useSpecularWorkflow": 0,
    "specularColor": (0.0, 0.0, 0.0),
    "metallic": 0.0,
    "roughness": 0.5,
    "opacity": 1.0,
    "ior": 1.5,
}
_COLOR_INPUTS = ("diffuseColor", "emissiveColor", "specularColor")
_UNIT_INPUTS = ("metallic", "roughness", "opacity")  # in [0, 1] by the spec

_PREVIEW_SURFACE_ID = "UsdPreviewSurface"

# Custom attributes on the Material prim overriding the mapped GL values.
_GL_COLOR_OVERRIDES = {"ambient": "gl:ambient", "diffuse": "gl:diffuse", "specular": "gl:specular", "emission": "gl:emission"}
_GL_SHININESS = "gl:shininess"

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

_INTERPOLATIONS = ("constant", "uniform", "vertex", "varying", "faceVarying")


@dataclass
class MeshMaterials:
    """The GL materials of one mesh.

    Attributes:
        materials: the distinct materials the mesh's faces use (at least one).
        face_material: (F,) int32 index into ``materials`` per face, or ``None`` when every
            face uses ``materials[0]`` (no GeomSubsets of family materialBind).
        vertex_color: (n, 4) float64 RGBA from primvars:displayColor / displayOpacity, or
            ``None``. Set only when no material is bound at all; it is GL_COLOR_MATERIAL with
            AMBIENT_AND_DIFFUSE (the ambient and diffuse RGBA of ``materials[0]`` are replaced).
        vertex_color_interpolation: how ``vertex_color`` maps onto the mesh: "constant" (n = 1),
            "uniform" (per face), "vertex" / "varying" (per point) or "faceVarying" (per
            face-vertex); ``None`` without ``vertex_color``.
        material_paths: the Material prim path of each entry of ``materials``; "" for GL's
            default material (no bound material).
    """

    materials: list[Material]
    face_material: np.ndarray | None = None
    vertex_color: np.ndarray | None = None
    vertex_color_interpolation: str | None = None
    material_paths: list[str] = field(default_factory=list)


# ---------------------------------------------------------------------------------------------
# UsdPreviewSurface


def shininess_from_roughness(roughness: float) -> float:
    """The GL specular exponent 2 / r^4 - 2 of a roughness r in [0, 1], clamped to [0, 128].

    r^4 <= 2 / 130 already gives an exponent >= 128, so the division never sees r = 0.
    """
    r4 = roughness**4
    if r4 <= 2.0 / (MAX_SHININESS + 2.0):
        return MAX_SHININESS
    return max(0.0, 2.0 / r4 - 2.0)


def _is_shader_output(attr: Usd.Attribute) -> bool:
    return UsdShade.Utils.GetType(attr.GetName()) == UsdShade.AttributeType.Output


def _input_value(shader: UsdShade.Shader, name: str, time) -> tuple[object, bool]:
    """(value, driven) of a UsdPreviewSurface input.

    An input connected to a Material or NodeGraph interface input takes that input's value;
    one connected to a shader output (a texture, a primvar reader...) is *driven*: it takes
    its own authored value, else the spec's fallback.
    """
    fallback = PREVIEW_SURFACE_FALLBACKS[name]
    shader_input = shader.GetInput(name)
    if not shader_input:
        return fallback, False
    own = shader_input.GetAttr().Get(time)
    if not shader_input.HasConnectedSource():
        return (fallback if own is None else own), False
    producers = shader_input.GetValueProducingAttributes(shaderOutputsOnly=False)
    if any(_is_shader_output(attr) for attr in producers):
        return (fallback if own is None else own), True
    for attr in producers:
        value = attr.Get(time)
        if value is not None:
            return value, False
    return (fallback if own is None else own), False


def _checked_input(where: str, name: str, value) -> object:
    """A UsdPreviewSurface input value checked against the spec's type and range."""
    attribute = f"inputs:{name}"
    if name in _COLOR_INPUTS:
        return finite_triple(where, attribute, value)
    if name == "useSpecularWorkflow":
        if isinstance(value, bool) or value not in (0, 1):
            raise ValueError(f"{where}: {attribute} must be 0 or 1, got {value!r}")
        return int(value)
    if name in _UNIT_INPUTS:
        return finite_number(where, attribute, value, minimum=0.0, maximum=1.0)
    return finite_number(where, attribute, value, minimum=0.0)  # ior


def _preview_surface_inputs(shader: UsdShade.Shader, time) -> tuple[dict[str, object], list[str]]:
    """The checked values of the mapped inputs, and the names of those driven by other shaders."""
    where = str(shader.GetPath())
    values, driven = {}, []
    for name in PREVIEW_SURFACE_FALLBACKS:
        value, is_driven = _input_value(shader, name, time)
        values[name] = _checked_input(where, name, value)
        if is_driven:
            driven.append(f"inputs:{name}")
    return values, driven


def metallic_specular(diffuse_color, metallic: float, ior: float) -> tuple[float, float, float]:
    """Storm's specular colour F0 of the metallic workflow (previewSurface.glslfx, evaluateLight).

    F0 = mix(R^2 c, c, metallic) with c = mix(1, diffuseColor, metallic) and
    R = (1 - ior) / (1 + ior): R^2 = 0.04 at the default ior 1.5.
    """
    r2 = ((1.0 - ior) / (1.0 + ior)) ** 2
    tint = tuple((1.0 - metallic) + metallic * c for c in diffuse_color)
    return tuple(t * (r2 * (1.0 - metallic) + metallic) for t in tint)  # type: ignore[return-value]


def _gl_from_preview_surface(values: dict[str, object]) -> Material:
    """The GL material of checked UsdPreviewSurface input values.

    Metallic workflow (useSpecularWorkflow = 0), as Storm (previewSurface.glslfx): the diffuse
    colour is diffuseColor x (1 - metallic) ("pure metals have no diffuse"), the ambient
    follows it, the specular colour is ``metallic_specular``. Specular workflow: diffuse and
    ambient diffuseColor, specular specularColor.
    """
    diffuse_color = values["diffuseColor"]
    if values["useSpecularWorkflow"] == 1:
        specular = values["specularColor"]
    else:
        metallic = values["metallic"]
        specular = metallic_specular(diffuse_color, metallic, values["ior"])
        diffuse_color = tuple(c * (1.0 - metallic) for c in diffuse_color)
    return Material(
        ambient=(*diffuse_color, 1.0),
        diffuse=(*diffuse_color, values["opacity"]),
        specular=(*specular, 1.0),
        emission=(*values["emissiveColor"], 1.0),
        shininess=shininess_from_roughness(values["roughness"]),
    )


def _surface_shader(material_prim: Usd.Prim) -> UsdShade.Shader | None:
    shader, _, _ = UsdShade.Material(material_prim).ComputeSurfaceSource()
    return shader if shader and shader.GetPrim().IsValid() else None


def _apply_gl_overrides(material_prim: Usd.Prim, time, material: Material) -> Material:
    """The gl:* custom attributes of the Material prim replace the mapped values (alpha kept)."""
    where = str(material_prim.GetPath())
    changes = {}
    for field_name, attribute in _GL_COLOR_OVERRIDES.items():
        attr = material_prim.GetAttribute(attribute)
        value = attr.Get(time) if attr else None
        if value is not None:
            rgb = finite_triple(where, attribute, value)
            changes[field_name] = (*rgb, getattr(material, field_name)[3])
    attr = material_prim.GetAttribute(_GL_SHININESS)
    value = attr.Get(time) if attr else None
    if value is not None:
        changes["shininess"] = finite_number(where, _GL_SHININESS, value, minimum=0.0)
    return material.replace(**changes) if changes else material


def material_from_usd(material_prim: Usd.Prim, time, warn: Warn = warnings.warn) -> Material:
    """The GL material of a UsdShade Material prim.

    Args:
        material_prim: a prim of type Material.
        time: a ``Usd.TimeCode`` (or a number of one).
        warn: called with one line when the surface is not a UsdPreviewSurface or when some
            of its inputs are driven by textures or other shaders.

    Raises:
        ValueError: an input or gl:* attribute of the wrong type, non-finite or out of range;
            the message names the prim path and the attribute.
    """
    where = str(material_prim.GetPath())
    shader = _surface_shader(material_prim)
    if shader is None:
        warn(f"{where}: no universal surface shader; GL's default material (with any gl:* overrides)")
        return _apply_gl_overrides(material_prim, time, Material())
    shader_id = shader.GetShaderId()
    if shader_id != _PREVIEW_SURFACE_ID:
        warn(f"{where}: surface shader {shader.GetPath()} is {shader_id!r}, not {_PREVIEW_SURFACE_ID}; GL's default material")
        return _apply_gl_overrides(material_prim, time, Material())
    values, driven = _preview_surface_inputs(shader, time)
    if driven:
        warn(
            f"{where}: {', '.join(driven)} driven by a texture or shader; using the authored or fallback "
            "value (per-vertex texture sampling is not supported)"
        )
    return _apply_gl_overrides(material_prim, time, _gl_from_preview_surface(values))


# ---------------------------------------------------------------------------------------------
# Binding, subsets, cache


def _time_key(time) -> float | None:
    code = time if isinstance(time, Usd.TimeCode) else Usd.TimeCode(time)
    return None if code.IsDefault() else code.GetValue()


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


def _warn_dangling_bindings(prim: Usd.Prim, warn: Warn) -> None:
    """One warning per direct binding of ``prim`` whose target is not a Material on the stage
    (ComputeBoundMaterial skips it: the mesh gets what else binds, or GL's default)."""
    binding = UsdShade.MaterialBindingAPI(prim)
    for purpose in (UsdShade.Tokens.allPurpose, *_BINDING_PURPOSES):
        relationship = binding.GetDirectBindingRel(purpose)
        if not relationship:
            continue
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


def _resolve(material_prim: Usd.Prim | None, time, warn: Warn, cache: dict | None) -> tuple[str, Material]:
    """(path, GL material) of a bound Material (or GL's default), resolved once per time via ``cache``."""
    if material_prim is None:
        return "", Material()
    path = str(material_prim.GetPath())
    key = (path, _time_key(time))
    if cache is not None and key in cache:
        return path, cache[key]
    material = material_from_usd(material_prim, time, _Quiet(warn, cache, path))
    if cache is not None:
        cache[key] = material
    return path, material


def _face_count(mesh_prim: Usd.Prim, time) -> int:
    counts = UsdGeom.Mesh(mesh_prim).GetFaceVertexCountsAttr().Get(time)
    return 0 if counts is None else len(counts)


def _subset_faces(subset: UsdGeom.Subset, time, face_count: int) -> np.ndarray:
    """The checked face indices of a materialBind subset."""
    indices = subset.GetIndicesAttr().Get(time)
    faces = np.asarray(indices if indices is not None else [], dtype=np.int64)
    if faces.size and (faces.min() < 0 or faces.max() >= face_count):
        bad = int(faces[(faces < 0) | (faces >= face_count)][0])
        raise ValueError(f"{subset.GetPath()}: indices holds face {bad}, out of range for {face_count} faces")
    return faces


def _face_keys(mesh_prim: Usd.Prim, time, warn: Warn) -> tuple[list[Usd.Prim | None], np.ndarray | None]:
    """The materials bound per face: (bound Material prims, per-face index into them or None)."""
    _warn_dangling_bindings(mesh_prim, warn)
    own = _bound_material(mesh_prim)
    subsets = UsdShade.MaterialBindingAPI(mesh_prim).GetMaterialBindSubsets()
    face_count = _face_count(mesh_prim, time) if subsets else 0
    if face_count == 0:  # no subsets, or no faces for them to select
        return [own], None
    face_slot = np.zeros(face_count, dtype=np.int32)  # slot 0: the mesh's own binding
    claimed = np.zeros(face_count, dtype=bool)
    bound = [own]
    for subset in subsets:
        if subset.GetElementTypeAttr().Get() != UsdGeom.Tokens.face:
            warn(f"{subset.GetPath()}: a materialBind subset of {subset.GetElementTypeAttr().Get()!r} elements; ignored")
            continue
        faces = _subset_faces(subset, time, face_count)
        overlap = claimed[faces]
        if overlap.any():  # family materialBind must not overlap: the first subset keeps the face
            warn(f"{subset.GetPath()}: {int(overlap.sum())} face(s) already in another materialBind subset; kept there")
            faces = faces[~overlap]
        _warn_dangling_bindings(subset.GetPrim(), warn)
        bound.append(_bound_material(subset.GetPrim()))
        face_slot[faces] = len(bound) - 1
        claimed[faces] = True
    return bound, face_slot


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
    if interpolation not in _INTERPOLATIONS:
        raise ValueError(f"{where}: {name} has unknown interpolation {interpolation!r}")
    try:
        array = np.asarray(values, dtype=np.float64).reshape(-1, width)
    except ValueError:
        raise ValueError(f"{where}: {name} must hold {width}-component values") from None
    if not np.isfinite(array).all():
        raise ValueError(f"{where}: {name} holds non-finite values")
    return array, interpolation


def _topology(mesh_prim: Usd.Prim, time) -> tuple[np.ndarray, np.ndarray, int]:
    mesh = UsdGeom.Mesh(mesh_prim)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time) or [], dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    points = mesh.GetPointsAttr().Get(time)
    return counts, indices, 0 if points is None else len(points)


def _check_count(where: str, name: str, array: np.ndarray, interpolation: str, topology) -> None:
    counts, indices, point_count = topology
    expected = {
        "constant": 1,
        "uniform": len(counts),
        "vertex": point_count,
        "varying": point_count,
        "faceVarying": len(indices),
    }[interpolation]
    if len(array) != expected:
        raise ValueError(f"{where}: {name} has {len(array)} values; {interpolation} interpolation needs {expected}")


def _to_face_varying(array: np.ndarray, interpolation: str, topology) -> np.ndarray:
    counts, indices, _ = topology
    if interpolation == "constant":
        return np.repeat(array, len(indices), axis=0)
    if interpolation == "uniform":
        return np.repeat(array, counts, axis=0)
    if interpolation in ("vertex", "varying"):
        if indices.size and (indices.min() < 0 or indices.max() >= len(array)):
            raise ValueError("the face-vertex indices are out of range of the points")
        return array[indices]
    return array


def _common(color, opacity, topology) -> tuple[np.ndarray, np.ndarray, str]:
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


def _display_color(mesh_prim: Usd.Prim, time) -> tuple[np.ndarray, str] | None:
    """GL_COLOR_MATERIAL colours (n, 4) from displayColor / displayOpacity, with their interpolation.

    Without displayColor the RGB is GL's default diffuse (0.8); without displayOpacity alpha is 1.
    """
    gprim = UsdGeom.Gprim(mesh_prim)
    color = _primvar_values(mesh_prim, gprim.GetDisplayColorPrimvar(), time, 3)
    opacity = _primvar_values(mesh_prim, gprim.GetDisplayOpacityPrimvar(), time, 1)
    if color is None and opacity is None:
        return None
    where = str(mesh_prim.GetPath())
    topology = _topology(mesh_prim, time)
    default_rgb = np.asarray([Material().diffuse[:3]])
    color = color or (default_rgb, "constant")
    opacity = opacity or (np.ones((1, 1)), "constant")
    _check_count(where, gprim.GetDisplayColorPrimvar().GetName(), color[0], color[1], topology)
    _check_count(where, gprim.GetDisplayOpacityPrimvar().GetName(), opacity[0], opacity[1], topology)
    try:
        rgb, alpha, interpolation = _common(color, opacity, topology)
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None
    return np.concatenate([rgb, alpha], axis=1), interpolation


def read_mesh_materials(mesh_prim: Usd.Prim, time, *, warn: Warn = warnings.warn, cache: dict | None = None) -> MeshMaterials:
    """The GL materials of a mesh: bound Materials, GeomSubsets per face, or displayColor.

    Args:
        mesh_prim: a UsdGeom.Mesh prim (an instance proxy is fine).
        time: a ``Usd.TimeCode`` (or a number of one).
        warn: called with one line per material that cannot be mapped exactly (once per
            material when ``cache`` is shared).
        cache: a dict shared across meshes (and frames) of one stage: each Material prim is
            resolved once per time code. Its contents are internal.

    Raises:
        ValueError: invalid material values, subset indices out of range, display primvars
            whose counts do not match the mesh; the message names the prim and attribute.
    """
    bound, face_slot = _face_keys(mesh_prim, time, warn)
    if face_slot is not None:  # drop slots no face uses (e.g. the mesh's own when subsets cover all)
        used = np.unique(face_slot)
        bound = [bound[slot] for slot in used]
        face_slot = np.searchsorted(used, face_slot).astype(np.int32)
    resolved = [_resolve(prim, time, warn, cache) for prim in bound]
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
        display = _display_color(mesh_prim, time)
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
