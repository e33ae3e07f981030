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
* An input driven by a UsdUVTexture takes the texture's value over the mesh (its sample at a
  constant st, else its mean); one driven by a primvar reader or another shader its own
  authored value, else the spec's fallback. ``read_vertex_material`` gives the per-vertex
  colours (GL_COLOR_MATERIAL, and an emission to add after shading) where textures and
  primvar readers drive diffuseColor, opacity, metallic or emissiveColor. Inputs GL cannot
  vary per vertex warn, once per material.
* ``gl:ambient``, ``gl:diffuse``, ``gl:specular``, ``gl:emission`` (color3f) and ``gl:shininess``
  (float) on the Material prim override the mapped values.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdShade

from ..model import Material
from . import textures
from .lights import FALLOFFS
from .primvars import INTERPOLATIONS, MeshTopology, element_count, expand_to_corners, read_topology
from .values import exact_bool, finite_number, finite_triple

__all__ = [
    "MeshMaterials",
    "read_mesh_materials",
    "material_from_usd",
    "read_light_model_settings",
    "read_vertex_material",
    "materialx_warnings",
    "VertexMaterial",
    "InputSource",
    "PER_VERTEX_INPUTS",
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


@dataclass(frozen=True)
class InputSource:
    """What drives a UsdPreviewSurface input connected to another shader's output.

    Attributes:
        kind: "texture" (a UsdUVTexture), "primvar" (a UsdPrimvarReader_*) or "other".
        node: the driving shader's prim path.
        node_id: its info:id.
        output: the output's name ("rgb", "r", "result", ...).
        texture: the UsdUVTexture read (kind "texture").
        varname: the primvar a reader reads (kind "primvar"), without "primvars:".
        width: the components of the reader's output (kind "primvar").
        fallback: the reader's fallback, ``width`` numbers (kind "primvar").
    """

    kind: str
    node: str
    node_id: str
    output: str
    texture: textures.UVTexture | None = None
    varname: str | None = None
    width: int = 0
    fallback: tuple[float, ...] = ()


#: UsdPrimvarReader ids the per-vertex path reads, with their output width (UsdPreviewSurface spec).
_PRIMVAR_READER_WIDTHS = {
    "UsdPrimvarReader_float": 1,
    "UsdPrimvarReader_float2": 2,
    "UsdPrimvarReader_float3": 3,
    "UsdPrimvarReader_float4": 4,
    "UsdPrimvarReader_normal": 3,
    "UsdPrimvarReader_point": 3,
    "UsdPrimvarReader_vector": 3,
}
_UV_TEXTURE_ID = "UsdUVTexture"

#: The inputs the engine can take per vertex: diffuseColor x (1 - metallic) with opacity as
#: alpha is GL_COLOR_MATERIAL's colour; emissiveColor is added after shading (``VertexMaterial``).
PER_VERTEX_INPUTS = ("diffuseColor", "opacity", "metallic", "emissiveColor")

_WIDTHS = {"diffuseColor": 3, "emissiveColor": 3, "specularColor": 3}  # the others are scalars


def _source_of(attr: Usd.Attribute, warn: Warn) -> InputSource:
    """The InputSource of a shader output attribute."""
    shader = UsdShade.Shader(attr.GetPrim())
    node = str(attr.GetPrim().GetPath())
    node_id = str(shader.GetShaderId() or "") if shader else ""
    output = attr.GetBaseName()
    if node_id == _UV_TEXTURE_ID:
        return InputSource("texture", node, node_id, output, texture=textures.read_uv_texture(shader, warn))
    if node_id in _PRIMVAR_READER_WIDTHS:
        width = _PRIMVAR_READER_WIDTHS[node_id]
        varname = shader.GetInput("varname").Get() if shader.GetInput("varname") else None
        fallback = shader.GetInput("fallback").Get() if shader.GetInput("fallback") else None
        try:
            numbers = tuple(float(c) for c in fallback) if width > 1 else (float(fallback),)
        except (TypeError, ValueError):
            numbers = ()
        if len(numbers) != width or not all(np.isfinite(numbers)):
            numbers = (0.0,) * width  # the spec's fallback
        return InputSource("primvar", node, node_id, output, varname=str(varname or "") or None, width=width, fallback=numbers)
    return InputSource("other", node, node_id, output)


def _input_value(shader: UsdShade.Shader, name: str, time, warn: Warn = lambda message: None) -> tuple[object, InputSource | None]:
    """(value, source) of a UsdPreviewSurface input.

    An input connected to a Material or NodeGraph interface input takes that input's value
    (source None); one connected to a shader output (through node graphs too) has that
    shader as its source, and the value is the input's own authored value, else the spec's
    fallback (the caller may replace it, e.g. by a texture's mean).
    """
    fallback = PREVIEW_SURFACE_FALLBACKS[name]
    shader_input = shader.GetInput(name)
    if not shader_input:
        return fallback, None
    own = shader_input.GetAttr().Get(time)
    own = fallback if own is None else own
    if not shader_input.HasConnectedSource():
        return own, None
    producers = shader_input.GetValueProducingAttributes(shaderOutputsOnly=False)
    for attr in producers:
        if _is_shader_output(attr):
            return own, _source_of(attr, warn)
    for attr in producers:
        value = attr.Get(time)
        if value is not None:
            return value, None
    return own, None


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


def _fit(picked: np.ndarray, width: int) -> np.ndarray:
    """(n, k) values brought to ``width`` columns (one channel is repeated, extra channels
    dropped, missing ones 0), as a connection between mismatched types reads them."""
    if picked.shape[1] == width:
        return picked
    if picked.shape[1] == 1:
        return np.repeat(picked, width, axis=1)
    if picked.shape[1] > width:
        return picked[:, :width]
    return np.concatenate([picked, np.zeros((picked.shape[0], width - picked.shape[1]))], axis=1)


def _output_channels(source: InputSource) -> tuple[int, ...]:
    if source.kind == "texture":
        return textures.OUTPUT_CHANNELS.get(source.output, (0, 1, 2))
    return tuple(range(source.width))


def _in_range(name: str, values: np.ndarray) -> np.ndarray:
    """Values sampled from a texture or primvar limited to the input's range (the spec's
    ranges; a scale or bias may take a texel outside them)."""
    if name in _UNIT_INPUTS:
        return np.clip(values, 0.0, 1.0)
    return np.maximum(values, 0.0)


def _texture_constant_value(name: str, source: InputSource, warn: Warn) -> object:
    """The one value a texture gives an input over a whole mesh: its sample at the node's
    constant st when no primvar reader feeds st (exactly what Storm shows), else the
    texture's mean."""
    texture = source.texture
    rgba = texture.sample(None, 1, warn) if texture.st_primvar is None else textures.texture_mean(texture, warn)[None, :]
    value = _in_range(name, _fit(rgba[:, list(_output_channels(source))], _WIDTHS.get(name, 1)))[0]
    return tuple(float(c) for c in value) if name in _WIDTHS else float(value[0])


def _preview_surface_inputs(shader: UsdShade.Shader, time, *, use_textures: bool = True, warn: Warn = lambda message: None):
    """(checked values, sources, problems) of the mapped inputs.

    ``values`` are the constants of the GL material: an input driven by a UsdUVTexture takes
    the texture's value over the mesh (``_texture_constant_value``; with ``use_textures``),
    any other driven input its own authored value, else the fallback. ``sources`` maps each driven input to its InputSource. ``problems``
    lists the inputs that the per-mesh, per-vertex path cannot honour, one phrase each.
    """
    where = str(shader.GetPath())
    values, sources, problems = {}, {}, []
    for name in PREVIEW_SURFACE_FALLBACKS:
        value, source = _input_value(shader, name, time, warn)
        if source is not None:
            sources[name] = source
            if source.kind == "texture" and use_textures:
                value = _texture_constant_value(name, source, warn)
        values[name] = _checked_input(where, name, value)
    metallic_workflow = values["useSpecularWorkflow"] == 0
    for name, source in sources.items():
        attribute = f"inputs:{name}"
        if source.kind == "other":
            problems.append(f"{attribute} is driven by {source.node} ({source.node_id or 'no info:id'}), which is not "
                            "a UsdUVTexture or primvar reader: its authored or fallback value")
        elif source.kind == "texture" and not use_textures:
            problems.append(f"{attribute}: textures are off: its authored or fallback value")
        elif name not in PER_VERTEX_INPUTS:
            if source.kind == "texture":
                what = "the texture's mean" if source.texture.st_primvar else "the texture at its constant st"
            else:
                what = "its authored or fallback value"
            problems.append(f"{attribute} from {source.node} cannot vary per vertex in GL: {what}")
    if metallic_workflow and ("metallic" in sources or ("diffuseColor" in sources and values["metallic"] > 0.0)):
        problems.append("the metallic workflow's specular colour depends on per-vertex values: it uses their mean")
    return values, sources, problems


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


def material_from_usd(material_prim: Usd.Prim, time, warn: Warn = warnings.warn, *, use_textures: bool = True) -> Material:
    """The GL material of a UsdShade Material prim (constant over the mesh).

    Args:
        material_prim: a prim of type Material.
        time: a ``Usd.TimeCode`` (or a number of one).
        warn: called with one line when the surface is not a UsdPreviewSurface or when some
            of its driven inputs cannot be honoured (see ``_preview_surface_inputs``).
        use_textures: False (``--no-textures``) ignores UsdUVTexture nodes: their inputs
            take the authored or fallback value. True: the texture's mean, which
            ``read_vertex_material`` replaces per vertex where the engine can take it.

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
    # one line per material: read_mesh_materials forwards only a material's first warning
    messages: list[str] = []
    values, _, problems = _preview_surface_inputs(shader, time, use_textures=use_textures, warn=messages.append)
    if problems:
        messages.append(f"{where}: " + "; ".join(problems))
    if messages:
        warn("; ".join(dict.fromkeys(messages)))
    return _apply_gl_overrides(material_prim, time, _gl_from_preview_surface(values))


def materialx_warnings(stage: Usd.Stage) -> list[str]:
    """One line per MaterialX document (.mtlx) the stage references that usd-core cannot load.

    usd-core has no MaterialX file format, so a look referenced from a .mtlx file composes to
    nothing: the Material prims it defines are missing and the meshes bound to them get GL's
    default material. usd-core's own message is a composition error; this names the file and
    the prim that references it, once per file.
    """
    import re

    readable = Sdf.FileFormat.FindByExtension("mtlx") is not None
    messages, seen = [], set()
    for error in stage.GetCompositionErrors():
        text = str(error)
        match = re.search(r"@([^@]*\.mtlx)@", text, flags=re.IGNORECASE)
        if match is None or match.group(1) in seen:
            continue
        seen.add(match.group(1))
        site = getattr(error, "rootSite", None)
        where = f" (referenced by {site.path})" if site is not None and hasattr(site, "path") else ""
        reason = "it cannot be opened" if readable else "this usd-core has no MaterialX file format"
        messages.append(
            f"{match.group(1)}: a MaterialX look that cannot be loaded{where}: {reason}; the materials it defines are "
            "missing, so meshes bound to them get GL's default material"
        )
    return messages


# ---------------------------------------------------------------------------------------------
# Per-vertex material colours: textures and primvar readers


@dataclass
class VertexMaterial:
    """The per-element material of a mesh whose inputs come from textures or primvar readers.

    Attributes:
        color: (n, 4) float64 RGBA, GL_COLOR_MATERIAL with AMBIENT_AND_DIFFUSE (the engine's
            ``vertex_color``): diffuseColor x (1 - metallic) in the metallic workflow, alpha
            the opacity; a face whose material has no per-vertex input holds that material's
            diffuse RGBA.
        emission: (n, 3) float64 emission, >= 0, to add to the shaded colour after shading
            with ``materials`` (whose emission is then zero), clamping the sum to 1; None when
            no emission varies.
        interpolation: "constant", "vertex" (per point) or "faceVarying" (per face corner).
        materials: the mesh's materials (``MeshMaterials.materials``), with emission (0, 0, 0, 1)
            when ``emission`` carries it.
    """

    color: np.ndarray
    emission: np.ndarray | None
    interpolation: str
    materials: list[Material]


_DOMAIN_ORDER = {domain: rank for rank, domain in enumerate(textures.DOMAINS)}


def _material_sources(material_prim: Usd.Prim, time, use_textures: bool, cache: dict | None):
    """(values, per-vertex sources) of a Material's UsdPreviewSurface, or None; once per time via ``cache``."""
    key = ("per-vertex sources", str(material_prim.GetPath()), use_textures, _time_key(time))
    if cache is not None and key in cache:
        return cache[key]
    result = None
    shader = _surface_shader(material_prim)
    if shader is not None and shader.GetShaderId() == _PREVIEW_SURFACE_ID:
        values, sources, _ = _preview_surface_inputs(shader, time, use_textures=use_textures)
        usable = {
            name: source for name, source in sources.items()
            if name in PER_VERTEX_INPUTS and (source.kind == "primvar" or (source.kind == "texture" and use_textures))
        }
        if values["useSpecularWorkflow"] == 1:
            usable.pop("metallic", None)
        if _has_gl_value(material_prim, "gl:diffuse", time):  # the override replaces the mapped colour
            usable.pop("diffuseColor", None)
            usable.pop("metallic", None)
        if _has_gl_value(material_prim, "gl:emission", time):
            usable.pop("emissiveColor", None)
        if usable:
            result = (values, usable)
    if cache is not None:
        cache[key] = result
    return result


def _has_gl_value(prim: Usd.Prim, name: str, time) -> bool:
    attr = prim.GetAttribute(name)
    return bool(attr) and attr.Get(time) is not None


def _source_domain(mesh_prim: Usd.Prim, source: InputSource, time, topology) -> tuple[str, tuple | None]:
    """(domain, (values, interpolation) of the primvar read, or None) of one source on the mesh."""
    if source.kind == "texture":
        name, width = source.texture.st_primvar, 2
    else:
        name, width = source.varname, source.width
    primvar = textures.read_mesh_primvar(mesh_prim, name, time, width, topology) if name else None
    return ("constant", None) if primvar is None else (textures.domain_of(primvar[1]), primvar)


def _evaluate(source: InputSource, primvar, domain: str, count: int, topology, warn: Warn) -> np.ndarray:
    """(count, k) values of a source at the elements of ``domain`` (its output's k channels)."""
    if source.kind == "texture":
        st = None if primvar is None else textures.to_domain(primvar[0], primvar[1], domain, topology)
        # an unreadable file was reported by material_from_usd, which mapped this material first
        return source.texture.sample(st, count, None)[:, list(_output_channels(source))]
    if primvar is None:
        return np.tile(np.asarray(source.fallback, dtype=np.float64), (count, 1))
    return textures.to_domain(primvar[0], primvar[1], domain, topology)


def read_vertex_material(
    mesh_prim: Usd.Prim,
    time,
    mesh_materials: MeshMaterials,
    *,
    use_textures: bool = True,
    warn: Warn = warnings.warn,
    cache: dict | None = None,
) -> VertexMaterial | None:
    """The per-element material colours of a mesh, where a bound UsdPreviewSurface takes
    diffuseColor, opacity, metallic or emissiveColor from a UsdUVTexture (sampled at the
    mesh's st primvar, ``textures.UVTexture.sample``) or a UsdPrimvarReader (the mesh's
    primvar, e.g. displayColor).

    Args:
        mesh_prim: the UsdGeom.Mesh prim.
        time: a ``Usd.TimeCode`` (or a number of one).
        mesh_materials: ``read_mesh_materials`` of the mesh (materials, per-face index, paths).
        use_textures: False (``--no-textures``) samples no texture (primvar readers still apply).
        warn: where unreadable textures and repaired texture inputs are reported (once each).
        cache: the dict shared with ``read_mesh_materials``: each Material's sources are
            read once per time code.

    Returns:
        None when no material of the mesh has such an input, or the mesh already has
        displayColor as its colour material (no bound material). Otherwise the colours on
        the smallest domain that holds them: constant, per point, or per face corner (a
        texture at faceVarying st with a seam, or per-face materials).

    Raises:
        ValueError: a primvar whose width, values or count do not fit; the message names the
            mesh and the primvar.
    """
    if mesh_materials.vertex_color is not None:
        return None
    stage = mesh_prim.GetStage()
    paths = mesh_materials.material_paths or [""] * len(mesh_materials.materials)
    found = [_material_sources(stage.GetPrimAtPath(path), time, use_textures, cache) if path else None for path in paths]
    if all(entry is None for entry in found):
        return None
    topology = textures.MeshTopology.of_mesh(mesh_prim, time)
    per_face = mesh_materials.face_material is not None and len(mesh_materials.materials) > 1
    domain = "faceVarying" if per_face else "constant"
    read = []
    for entry in found:
        placed = {}
        if entry is not None:
            for name, source in entry[1].items():
                source_domain, primvar = _source_domain(mesh_prim, source, time, topology)
                placed[name] = (source, primvar)
                if _DOMAIN_ORDER[source_domain] > _DOMAIN_ORDER[domain]:
                    domain = source_domain
        read.append(placed)
    count = topology.count(domain)
    emission_varies = any("emissiveColor" in placed for placed in read)

    colors, emissions = [], []
    for material, entry, placed in zip(mesh_materials.materials, found, read):
        color = np.tile(np.asarray(material.diffuse, dtype=np.float64), (count, 1))
        emission = np.tile(np.asarray(material.emission[:3], dtype=np.float64), (count, 1))
        values = {name: _in_range(name, _fit(_evaluate(source, primvar, domain, count, topology, warn), _WIDTHS.get(name, 1)))
                  for name, (source, primvar) in placed.items()}
        if "diffuseColor" in values or "metallic" in values:
            rgb = values.get("diffuseColor", np.tile(np.asarray(entry[0]["diffuseColor"], dtype=np.float64), (count, 1)))
            if entry[0]["useSpecularWorkflow"] == 0:
                metallic = values.get("metallic", np.full((count, 1), entry[0]["metallic"]))
                rgb = rgb * (1.0 - metallic)
            color[:, :3] = rgb
        if "opacity" in values:
            color[:, 3] = values["opacity"][:, 0]
        if "emissiveColor" in values:
            emission = values["emissiveColor"]
        colors.append(color)
        emissions.append(emission)

    if per_face:
        corner_face = np.repeat(np.arange(len(topology.face_vertex_counts)), topology.face_vertex_counts)
        slot = np.asarray(mesh_materials.face_material)[corner_face]
        rows = np.arange(count)
        color = np.stack(colors)[slot, rows]
        emission = np.stack(emissions)[slot, rows]
    else:
        color, emission = colors[0], emissions[0]
    if domain == "faceVarying":
        per_point = textures.collapse_to_vertex(np.concatenate([color, emission], axis=1), topology)
        if per_point is not None:
            domain, color, emission = "vertex", per_point[:, :4], per_point[:, 4:]
    materials = list(mesh_materials.materials)
    if emission_varies:
        materials = [material.replace(emission=(0.0, 0.0, 0.0, material.emission[3])) for material in materials]
    return VertexMaterial(color=color, emission=emission if emission_varies else None, interpolation=domain, materials=materials)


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
    own = _bound_material(mesh_prim)
    subsets = UsdShade.MaterialBindingAPI(mesh_prim).GetMaterialBindSubsets()
    face_count = topology.face_count if subsets else 0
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
    mesh_prim: Usd.Prim, time, *, topology: MeshTopology | None = None, warn: Warn = warnings.warn, cache: dict | None = None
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
