"""UsdPreviewSurface to GL materials (``warp_light.model.Material``): one Material prim, one GL material.

The "Materials" section of docs/usd-to-gl.md:

* diffuse = diffuseColor with alpha = opacity; ambient = diffuseColor; emission = emissiveColor;
* metallic workflow (useSpecularWorkflow = 0): diffuse and ambient x (1 - metallic), specular
  Storm's F0 = mix(R^2 c, c, metallic), c = mix(1, diffuseColor, metallic),
  R = (1 - ior) / (1 + ior); specular workflow: specular = specularColor;
* shininess = 2 / r^4 - 2 clamped to [0, 128], r = roughness (r = 0 gives 128): the Blinn-Phong
  exponent whose lobe matches a Beckmann lobe of roughness r^2 (alpha = r^2).
* An input driven by a UsdUVTexture takes the texture's value over the mesh (its sample at a
  constant st, else its mean); one driven by a primvar reader or another shader its own
  authored value, else the spec's fallback (``usd.vertex_material`` gives the per-vertex
  colours). Inputs GL cannot vary per vertex warn, once per material.
* ``gl:ambient``, ``gl:diffuse``, ``gl:specular``, ``gl:emission`` (color3f) and ``gl:shininess``
  (float) on the Material prim override the mapped values.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np
from pxr import Sdf, Usd, UsdShade

from ..model import Material
from . import material_copies, textures
from .time import time_key
from .values import finite_number, finite_triple

__all__ = [
    "InputSource",
    "MAX_SHININESS",
    "PER_VERTEX_INPUTS",
    "PREVIEW_SURFACE_FALLBACKS",
    "SurfaceInputs",
    "surface_inputs",
    "material_from_usd",
    "materialx_warnings",
    "metallic_specular",
    "shininess_from_roughness",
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


def _source_of(attr: Usd.Attribute, warn: Warn, images: textures.ImageStore | None = None) -> InputSource:
    """The InputSource of a shader output attribute (a texture's image decoded in ``images``)."""
    prim = attr.GetPrim()
    shader = UsdShade.Shader(prim)
    node = str(prim.GetPath())
    node_id = str(shader.GetShaderId() or "") if shader else ""
    output = attr.GetBaseName()
    if node_id == _UV_TEXTURE_ID:
        return InputSource("texture", node, node_id, output, texture=textures.read_uv_texture(shader, warn, images))
    if node_id in _PRIMVAR_READER_WIDTHS:
        width = _PRIMVAR_READER_WIDTHS[node_id]
        inputs = textures.shader_inputs(shader)
        varname = inputs["varname"].Get() if "varname" in inputs else None
        fallback = inputs["fallback"].Get() if "fallback" in inputs else None
        try:
            numbers = tuple(float(c) for c in fallback) if width > 1 else (float(fallback),)
        except (TypeError, ValueError):
            numbers = ()
        if len(numbers) != width or not all(np.isfinite(numbers)):
            numbers = (0.0,) * width  # the spec's fallback
        return InputSource("primvar", node, node_id, output, varname=str(varname or "") or None, width=width, fallback=numbers)
    return InputSource("other", node, node_id, output)


def _input_value(shader: UsdShade.Shader, name: str, time, warn: Warn = lambda message: None,
                 images: textures.ImageStore | None = None, inputs: dict | None = None) -> tuple[object, InputSource | None]:
    """(value, source) of a UsdPreviewSurface input.

    An input connected to a Material or NodeGraph interface input takes that input's value
    (source None); one connected to a shader output (through node graphs too) has that
    shader as its source, and the value is the input's own authored value, else the spec's
    fallback (the caller may replace it, e.g. by a texture's mean). ``inputs``:
    ``textures.shader_inputs(shader)``, when known.
    """
    fallback = PREVIEW_SURFACE_FALLBACKS[name]
    shader_input = (textures.shader_inputs(shader) if inputs is None else inputs).get(name)
    if shader_input is None:
        return fallback, None
    own = shader_input.GetAttr().Get(time)
    own = fallback if own is None else own
    if not textures.is_connected(shader_input):
        return own, None
    producers = shader_input.GetValueProducingAttributes(shaderOutputsOnly=False)
    for attr in producers:
        if _is_shader_output(attr):
            return own, _source_of(attr, warn, images)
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


#: ``_checked_input`` of each fallback: what an input that is not there reads as.
_CHECKED_FALLBACKS = {name: _checked_input("fallback", name, value) for name, value in PREVIEW_SURFACE_FALLBACKS.items()}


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
    texture, channels = source.texture, _output_channels(source)
    if texture.st_primvar is None:
        rgba = texture.sample(None, 1, warn)
    else:
        rgba = textures.texture_mean(texture, warn, channels)[None, :]
    value = _in_range(name, _fit(rgba[:, list(channels)], _WIDTHS.get(name, 1)))[0]
    return tuple(float(c) for c in value) if name in _WIDTHS else float(value[0])


def _preview_surface_inputs(shader: UsdShade.Shader, time, *, use_textures: bool = True, warn: Warn = lambda message: None,
                            images: textures.ImageStore | None = None):
    """(checked values, sources, problems) of the mapped inputs.

    ``values`` are the constants of the GL material: an input driven by a UsdUVTexture takes
    the texture's value over the mesh (``_texture_constant_value``; with ``use_textures``),
    any other driven input its own authored value, else the fallback. ``sources`` maps each driven input to its InputSource. ``problems``
    lists the inputs that the per-mesh, per-vertex path cannot honour, one phrase each.
    """
    where = str(shader.GetPath())
    values, sources, problems = {}, {}, []
    inputs = textures.shader_inputs(shader)
    for name in PREVIEW_SURFACE_FALLBACKS:
        if name not in inputs:  # no such input: the spec's fallback (already a checked value)
            values[name] = _CHECKED_FALLBACKS[name]
            continue
        value, source = _input_value(shader, name, time, warn, images, inputs)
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
    present = gl_properties(material_prim)
    if not present:
        return material
    where = str(material_prim.GetPath())
    changes = {}
    for field_name, attribute in _GL_COLOR_OVERRIDES.items():
        attr = material_prim.GetAttribute(attribute) if attribute in present else None
        value = attr.Get(time) if attr else None
        if value is not None:
            rgb = finite_triple(where, attribute, value)
            changes[field_name] = (*rgb, getattr(material, field_name)[3])
    attr = material_prim.GetAttribute(_GL_SHININESS) if _GL_SHININESS in present else None
    value = attr.Get(time) if attr else None
    if value is not None:
        changes["shininess"] = finite_number(where, _GL_SHININESS, value, minimum=0.0)
    return material.replace(**changes) if changes else material


def gl_properties(material_prim: Usd.Prim) -> frozenset:
    """The names of the Material prim's properties in the gl: namespace (authored or built in),
    in one call: most Materials have none, and then no gl:* attribute is asked for."""
    return frozenset(name for name in material_prim.GetPropertyNames() if name.startswith("gl:"))


@dataclass(frozen=True)
class SurfaceInputs:
    """A Material's surface shader, read once per time (``surface_inputs``).

    Attributes:
        shader: its universal surface shader, or None.
        values, sources, problems: ``_preview_surface_inputs`` of a UsdPreviewSurface (None,
            {} and () for another shader or none).
        messages: the warnings reading it gave (repaired texture inputs, unreadable files).
        copy_of: the path of the Material whose walk this copy took (``usd.material_copies``), or None.
    """

    shader: UsdShade.Shader | None
    values: dict | None
    sources: dict
    problems: tuple
    messages: tuple
    copy_of: str | None = None


def surface_inputs(material_prim: Usd.Prim, time, *, use_textures: bool = True, cache: dict | None = None) -> SurfaceInputs:
    """The surface shader of a Material and its UsdPreviewSurface inputs: the shader network is
    walked, and its textures read, once per (Material, time, ``use_textures``) of a ``cache``
    (``usd.materials.read_mesh_materials``'s, one per run), where the GL material and the
    per-vertex sources (``usd.vertex_material``) both find it; its textures' images are
    decoded in the run's ``textures.image_store``."""
    path = str(material_prim.GetPath())
    key = ("surface inputs", path, time_key(time), use_textures)
    if cache is not None and key in cache:
        return cache[key]
    specs, entry = _copy_of(material_prim, key, cache) if cache is not None else (None, None)
    if entry is not None:
        cache[key] = entry
        return entry
    shader = _surface_shader(material_prim)
    if shader is None or shader.GetShaderId() != _PREVIEW_SURFACE_ID:
        entry = SurfaceInputs(shader, None, {}, (), ())
    else:
        messages: list[str] = []
        values, sources, problems = _preview_surface_inputs(shader, time, use_textures=use_textures, warn=messages.append,
                                                            images=textures.image_store(cache))
        entry = SurfaceInputs(shader, values, sources, tuple(problems), tuple(messages))
    if cache is not None:
        cache[key] = entry
        copies = cache[_COPIES]
        if specs not in copies and entry.values is not None and not entry.messages and not entry.problems:
            # a walk that warned is not taken by copies: each warns, naming its own paths; whether
            # its specs are portable is asked when a copy comes
            copies[specs] = [path, entry, material_prim, None]
    return entry


# Copies (usd.material_copies): a Material built from the same specs as one walked already takes
# that one's SurfaceInputs with its own paths.

_COPIES = "material copies"  # cache key: {(spec key, time key, use_textures): [path, SurfaceInputs, prim, shareable]}
_COPIES_ALLOWED = "material copies allowed"  # cache key: material_copies.stage_allows
_CLIPPED = "material clips"  # cache key: material_copies.clipped's memo


def _copy_of(material_prim: Usd.Prim, key: tuple, cache: dict) -> tuple[tuple, SurfaceInputs | None]:
    """(the Material's spec key; the SurfaceInputs of a copy walked already, moved to its paths,
    or None). Whether copies can be taken at all is asked only when one is found: a stage
    without copies pays for the keys alone."""
    copies = cache.setdefault(_COPIES, {})
    specs = (material_copies.spec_key(material_prim), key[2], key[3])
    walked = copies.get(specs)  # [path, SurfaceInputs, prim, shareable or None (not asked yet)]
    if walked is None:
        return specs, None
    clips = cache.setdefault(_CLIPPED, {})
    if walked[3] is None:  # once per key, at its first copy
        allowed = cache.get(_COPIES_ALLOWED)
        if allowed is None:
            allowed = cache[_COPIES_ALLOWED] = material_copies.stage_allows(material_prim.GetStage())
        walked[3] = allowed and not material_copies.clipped(walked[2], clips) and material_copies.portable(walked[2])
    if not walked[3] or material_copies.clipped(material_prim, clips):
        return specs, None
    return specs, _moved(walked[1], walked[0], key[1], material_prim.GetStage())


def _moved(entry: SurfaceInputs, source: str, target: str, stage: Usd.Stage) -> SurfaceInputs | None:
    """``entry`` of the Material at ``source`` as its copy at ``target`` has it: the same values,
    its nodes under ``target`` (warnings name them), fresh texture state; None if a node is not
    under ``source`` (never, for a portable Material: then it is walked)."""
    prefix = source + "/"

    def move(node: str) -> str:
        if not node.startswith(prefix):
            raise LookupError(node)
        return target + node[len(source):]

    def moved_source(input_source: InputSource) -> InputSource:
        texture = input_source.texture
        if texture is not None:
            texture = _with_fields(texture, node=move(texture.node), _warned=set(), _constant=[])
        return _with_fields(input_source, node=move(input_source.node), texture=texture)

    try:
        shader = UsdShade.Shader(stage.GetPrimAtPath(move(str(entry.shader.GetPath()))))
        sources = {name: moved_source(input_source) for name, input_source in entry.sources.items()}
    except LookupError:
        return None
    return SurfaceInputs(shader, dict(entry.values), sources, (), (), copy_of=source)


def _with_fields(instance, **changes):
    """``dataclasses.replace`` of a frozen dataclass without ``__post_init__`` or init-only
    fields (InputSource, UVTexture): the same field values, without re-running ``__init__``'s
    per-field ``object.__setattr__`` (a tenth of a copy's cost, twice per texture)."""
    copy = object.__new__(type(instance))
    fields = copy.__dict__
    fields.update(instance.__dict__)
    fields.update(changes)
    return copy


def material_from_usd(material_prim: Usd.Prim, time, warn: Warn = warnings.warn, *, use_textures: bool = True,
                      cache: dict | None = None) -> Material:
    """The GL material of a UsdShade Material prim (constant over the mesh).

    Args:
        material_prim: a prim of type Material.
        time: a ``Usd.TimeCode`` (or a number of one).
        warn: called with one line when the surface is not a UsdPreviewSurface or when some
            of its driven inputs cannot be honoured (see ``_preview_surface_inputs``).
        use_textures: False (``--no-textures``) ignores UsdUVTexture nodes: their inputs
            take the authored or fallback value. True: the texture's mean, which
            ``read_vertex_material`` replaces per vertex where the engine can take it.
        cache: the run's material cache (``surface_inputs``), or None.

    Raises:
        ValueError: an input or gl:* attribute of the wrong type, non-finite or out of range;
            the message names the prim path and the attribute.
    """
    where = str(material_prim.GetPath())
    entry = surface_inputs(material_prim, time, use_textures=use_textures, cache=cache)
    shader = entry.shader
    if shader is None:
        warn(f"{where}: no universal surface shader; GL's default material (with any gl:* overrides)")
        return _apply_gl_overrides(material_prim, time, Material())
    if entry.values is None:
        warn(f"{where}: surface shader {shader.GetPath()} is {shader.GetShaderId()!r}, not {_PREVIEW_SURFACE_ID}; GL's default material")
        return _apply_gl_overrides(material_prim, time, Material())
    # one line per material: read_mesh_materials forwards only a material's first warning
    messages = list(entry.messages)
    if entry.problems:
        messages.append(f"{where}: " + "; ".join(entry.problems))
    if messages:
        warn("; ".join(dict.fromkeys(messages)))
    # a copy's gl:* overrides compose from the same specs as its original's: that GL material
    key = ("gl material", entry.copy_of or where, time_key(time), use_textures)
    if cache is not None and not messages and key in cache:
        return cache[key]
    material = _apply_gl_overrides(material_prim, time, _gl_from_preview_surface(entry.values))
    if cache is not None and not messages:
        cache[key] = material
    return material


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
