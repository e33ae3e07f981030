"""Per-vertex material colours: UsdPreviewSurface inputs driven by textures and primvar readers.

Where a bound UsdPreviewSurface takes diffuseColor, opacity, metallic or emissiveColor from a
UsdUVTexture or a UsdPrimvarReader, ``read_vertex_material`` evaluates them per element of
the mesh: GL_COLOR_MATERIAL colours (the engine's ``vertex_color``) and an emission to add
after shading (docs/usd-to-gl.md, "Textures and primvar readers").
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Callable

import numpy as np
from pxr import Usd

from ..model import Material
from . import textures
from .preview_surface import (
    _WIDTHS,
    PER_VERTEX_INPUTS,
    InputSource,
    _fit,
    _in_range,
    _output_channels,
    surface_inputs,
)
from .primvars import MeshTopology
from .time import time_key

if TYPE_CHECKING:
    from .materials import MeshMaterials

__all__ = ["VertexMaterial", "read_vertex_material", "with_vertex_material"]

Warn = Callable[[str], None]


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

#: ``cache`` key prefix of a Material's one-row colour and emission (no primvar of the mesh read).
_ONE_ROW = "per-vertex one row"


def _material_sources(stage: Usd.Stage, path: str, time, use_textures: bool, cache: dict | None):
    """(values, per-vertex sources, the path of the Material whose walk it took) of the
    UsdPreviewSurface of the Material at ``path``, or None; once per time via ``cache`` (the
    prim is looked up only then). Copies (``usd.material_copies``) share the third."""
    key = ("per-vertex sources", path, use_textures, time_key(time))
    if cache is not None and key in cache:
        return cache[key]
    material_prim = stage.GetPrimAtPath(path)
    result = None
    surface = surface_inputs(material_prim, time, use_textures=use_textures, cache=cache)
    if surface.values is not None:
        values, sources = surface.values, surface.sources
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
            result = (values, usable, surface.copy_of or path)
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
    """(rows, k) values of a source at the elements of ``domain`` (its output's k channels):
    ``count`` rows, or one when they are the same everywhere (no primvar, or a constant one:
    every later step is elementwise, so that row stands for all of them)."""
    uniform = primvar is None or primvar[1] == "constant"
    rows, domain = (1, "constant") if uniform else (count, domain)
    if source.kind == "texture":
        st = None if primvar is None else textures.to_domain(primvar[0], primvar[1], domain, topology)
        # an unreadable file was reported by material_from_usd, which mapped this material first
        return source.texture.sample(st, rows, None)[:, list(_output_channels(source))]
    if primvar is None:
        return np.tile(np.asarray(source.fallback, dtype=np.float64), (rows, 1))
    return textures.to_domain(primvar[0], primvar[1], domain, topology)


def _rows(values: np.ndarray, count: int) -> np.ndarray:
    """(count, k) of one row that stands for all (``_evaluate``), or the values as they are."""
    return np.repeat(values, count, axis=0) if len(values) != count else values


def read_vertex_material(
    mesh_prim: Usd.Prim,
    time,
    mesh_materials: MeshMaterials,
    *,
    topology: MeshTopology | None = None,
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
        topology: the mesh's topology as ``usd.stage.read_mesh`` read it
            (``MeshGeometry.topology``); None reads it here.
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
    found = [_material_sources(stage, path, time, use_textures, cache) if path else None for path in paths]
    if all(entry is None for entry in found):
        return None
    if topology is None:
        topology = MeshTopology.of_mesh(mesh_prim, time)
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

    # per material: its colours and emission on ``count`` rows, or on one row where they are
    # the same on every element (elementwise from one-row sources: the same numbers)
    colors, emissions = [], []
    for material, entry, placed in zip(mesh_materials.materials, found, read):
        shared = None
        if entry is not None and cache is not None and all(primvar is None for _, primvar in placed.values()):
            # no primvar of the mesh is read: one row that depends on the Material alone (and is the
            # same for its copies, whose GL material is their original's)
            shared = (_ONE_ROW, entry[2], material, use_textures, time_key(time))
            known = cache.get(shared)
            if known is not None:  # copies: a caller may write into the arrays it gets
                colors.append(known[0].copy())
                emissions.append(known[1].copy())
                continue
        values = {name: _in_range(name, _fit(_evaluate(source, primvar, domain, count, topology, warn), _WIDTHS.get(name, 1)))
                  for name, (source, primvar) in placed.items()}
        rows = max((len(value) for value in values.values()), default=1)
        color = np.tile(np.asarray(material.diffuse, dtype=np.float64), (rows, 1))
        emission = np.tile(np.asarray(material.emission[:3], dtype=np.float64), (rows, 1))
        if "diffuseColor" in values or "metallic" in values:
            rgb = values.get("diffuseColor", np.tile(np.asarray(entry[0]["diffuseColor"], dtype=np.float64), (rows, 1)))
            if entry[0]["useSpecularWorkflow"] == 0:
                metallic = values.get("metallic", np.full((rows, 1), entry[0]["metallic"]))
                rgb = rgb * (1.0 - metallic)
            color[:, :3] = rgb
        if "opacity" in values:
            color[:, 3] = values["opacity"][:, 0]
        if "emissiveColor" in values:
            emission = values["emissiveColor"]
        if shared is not None:
            cache[shared] = (color.copy(), emission.copy())
        colors.append(color)
        emissions.append(emission)

    if per_face:
        slot = np.asarray(mesh_materials.face_material)[topology.corner_face]
        if all(len(color) == 1 for color in colors) and all(len(emission) == 1 for emission in emissions):
            color = np.concatenate(colors)[slot]  # one row per material: picked per corner
            emission = np.concatenate(emissions)[slot]
        else:
            rows = np.arange(count)
            color = np.stack([_rows(color, count) for color in colors])[slot, rows]
            emission = np.stack([_rows(emission, count) for emission in emissions])[slot, rows]
    else:
        color, emission = _rows(colors[0], count), _rows(emissions[0], count)
    if domain == "faceVarying":
        per_point = textures.collapse_to_vertex(np.concatenate([color, emission], axis=1), topology)
        if per_point is not None:
            domain, color, emission = "vertex", per_point[:, :4], per_point[:, 4:]
    materials = list(mesh_materials.materials)
    if emission_varies:
        materials = [material.replace(emission=(0.0, 0.0, 0.0, material.emission[3])) for material in materials]
    return VertexMaterial(color=color, emission=emission if emission_varies else None, interpolation=domain, materials=materials)


def with_vertex_material(
    mesh_prim: Usd.Prim,
    time,
    mesh_materials: MeshMaterials,
    *,
    topology: MeshTopology | None = None,
    use_textures: bool = True,
    warn: Warn = warnings.warn,
    cache: dict | None = None,
) -> MeshMaterials:
    """``mesh_materials`` with the per-vertex material of ``read_vertex_material`` in place
    (``vertex_color``, ``vertex_emission``, the materials with their emission moved out), or
    unchanged when the mesh has none. Same arguments and errors as ``read_vertex_material``.
    """
    vertex = read_vertex_material(mesh_prim, time, mesh_materials, topology=topology, use_textures=use_textures, warn=warn,
                                  cache=cache)
    if vertex is None:
        return mesh_materials
    return replace(mesh_materials, materials=vertex.materials, vertex_color=vertex.color,
                   vertex_color_interpolation=vertex.interpolation, vertex_emission=vertex.emission)
