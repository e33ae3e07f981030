"""An unlit preview material over the lit colours, so that usdview shows them as computed.

``warp-light shade --preview-material`` (``shade_file(..., preview_material=True)``) adds, in
the output layer only, a ``UsdShade.Material`` per kind of mesh and binds it over every
shaded mesh and every one of its ``materialBind`` GeomSubsets:

* Layout: a ``Scope`` named ``WarpLightPreview`` (``WarpLightPreview1``, ... when the input
  already has a prim of that name) under the stage's default prim, or at the root when the
  default prim is missing, an instance or a gprim. It holds ``Unlit`` (opaque meshes) and
  ``UnlitTranslucent`` (meshes whose opacity is below 1 somewhere, at some time), each a
  UsdPreviewSurface ``Surface`` fed by UsdPrimvarReader shaders::

      Unlit/Surface        UsdPreviewSurface: diffuseColor (0, 0, 0), useSpecularWorkflow 1,
                           specularColor (0, 0, 0), roughness 1, metallic 0, occlusion 0,
                           emissiveColor <- Color.outputs:result
                           (UnlitTranslucent: opacity <- Opacity.outputs:result)
      Unlit/Color          UsdPrimvarReader_float3, varname = the decoded colour primvar
                           (warpLightPreviewDisplayColor for displayColor, see below)
      Unlit/Opacity        UsdPrimvarReader_float, varname = its opacity primvar (displayOpacity)

  With no diffuse and no specular a light adds nothing, so what is drawn is the emissive
  colour, i.e. the primvar. ``occlusion`` 0 is there because Storm (usdview's renderer)
  multiplies all light, direct and indirect, by it, while its specular workflow still has a
  Fresnel term at grazing angles (F90 = 1, pxr/usdImaging/plugin/usdShaders/shaders/
  previewSurface.glslfx) and its dome-light specular a bias term that a black specularColor
  does not remove; occlusion does not scale the emissive colour.
* What usdview shows is GL's framebuffer: usdview's default colour management (sRGB, Display >
  Color Management) encodes Storm's linear image with Hydra's ``FloatToSRGB``
  (pxr/imaging/hdx/shaders/colorCorrection.glslfx: ``mix(v * 12.92, 1.055 v^(1/2.4) - 0.055,
  step(0.0031308, v))``), which would brighten GL's numbers. So the material does not read
  the colour primvar itself but a second primvar, ``decoded_primvar_name(primvar)``, written
  here beside it with the same interpolation and times: GL's colour decoded by the exact
  inverse of that formula (``srgb_decode``). The colour pass then gives back GL's values,
  with no setting changed. ``primvars:displayColor`` keeps GL's numbers; only this second
  primvar is authored for the preview.
* Binding, so that the preview material wins over the input's own bindings: a direct
  binding with ``bindMaterialAs = strongerThanDescendants`` on each mesh and a direct binding
  on each of its ``materialBind`` GeomSubsets (so renderers that ignore the strength still
  resolve it), all authored as explicit targets in the output layer (the strongest layer),
  for the all-purpose binding and for the "preview" / "full" purposes where the input binds
  with those purposes (a purpose-specific binding anywhere above wins over an all-purpose
  one). An ancestor's binding authored ``strongerThanDescendants`` would still win, so the
  output layer re-authors its strength as ``weakerThanDescendants`` (its other descendants
  then keep their own bindings, as they would without the strength).
  ``check_bindings`` confirms with ``ComputeBoundMaterial`` that every mesh and subset
  resolves to the preview material and reports those that do not (a collection binding
  authored on the mesh itself, for example).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, Vt

from warp_light.usd.author import connect_preview_input, define_preview_material, define_primvar_reader, preview_surface_shader

__all__ = ["SCOPE_NAME", "PreviewMaterials", "scope_path", "author_preview_material", "check_bindings", "srgb_decode",
           "decoded_primvar_name"]

#: The name of the scope that holds the preview materials (a number is appended on collision).
SCOPE_NAME = "WarpLightPreview"

OPAQUE_NAME = "Unlit"
TRANSLUCENT_NAME = "UnlitTranslucent"

#: The purposes bound besides the all-purpose binding, where the input uses them.
_PURPOSES = (UsdShade.Tokens.preview, UsdShade.Tokens.full)

_API_SCHEMA = "MaterialBindingAPI"

#: The decoded values are linear Rec.709 too (the tag usd.write gives the colour primvar).
_LINEAR_COLOR_SPACE = str(Gf.ColorSpaceNames.LinearRec709)

#: Hydra's FloatToSRGB switches from its linear segment to its power segment at this linear value.
_SRGB_LINEAR_KNEE = 0.0031308


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    """The linear values that Hydra's FloatToSRGB (hdx colorCorrection.glslfx) encodes to ``encoded``.

    The inverse is taken segment by segment with Hydra's own knee (0.0031308 on the linear
    side, i.e. 12.92 x 0.0031308 on the encoded side), so that FloatToSRGB(srgb_decode(g)) = g
    up to rounding, across the knee too. Values in [0, 1].
    """
    encoded = np.clip(np.asarray(encoded, dtype=np.float64), 0.0, 1.0)
    linear_segment = encoded / 12.92
    power_segment = ((encoded + 0.055) / 1.055) ** 2.4
    return np.where(linear_segment < _SRGB_LINEAR_KNEE, linear_segment, power_segment)


def decoded_primvar_name(primvar: str) -> str:
    """The name (without "primvars:") of the decoded colour primvar the preview material reads."""
    return f"warpLightPreview{primvar[:1].upper()}{primvar[1:]}"


@dataclass
class PreviewMaterials:
    """What ``author_preview_material`` wrote.

    Attributes:
        scope: the scope's path.
        bound: prim path (mesh or GeomSubset) -> the material path bound there.
        purposes: the binding purposes authored ("" is the all-purpose binding).
        weakened: ancestor binding relationships re-authored weakerThanDescendants.
    """

    scope: str
    bound: dict = field(default_factory=dict)
    purposes: tuple = ("",)
    weakened: list = field(default_factory=list)


def scope_path(stage: Usd.Stage) -> Sdf.Path:
    """Where the preview materials go: under the default prim when it can hold a child, else the root."""
    parent = Sdf.Path.absoluteRootPath
    default_prim = stage.GetDefaultPrim()
    if default_prim and not (default_prim.IsInstance() or default_prim.IsInstanceProxy() or default_prim.IsA(UsdGeom.Gprim)):
        parent = default_prim.GetPath()
    name, number = SCOPE_NAME, 0
    while stage.GetPrimAtPath(parent.AppendChild(name)):
        number += 1
        name = f"{SCOPE_NAME}{number}"
    return parent.AppendChild(name)


def _define_material(stage: Usd.Stage, path: Sdf.Path, color_primvar: str, opacity_primvar: str | None) -> None:
    """One unlit UsdPreviewSurface material at ``path`` of ``stage`` (see the module docstring)."""
    black = (0.0, 0.0, 0.0)
    material = define_preview_material(stage, str(path), {
        "diffuseColor": black, "useSpecularWorkflow": 1, "specularColor": black,
        "roughness": 1.0, "metallic": 0.0, "occlusion": 0.0})
    surface = preview_surface_shader(material)
    color = define_primvar_reader(stage, str(path.AppendChild("Color")), color_primvar, "float3", black)
    connect_preview_input(surface, "emissiveColor", color)
    if opacity_primvar is not None:
        opacity = define_primvar_reader(stage, str(path.AppendChild("Opacity")), opacity_primvar, "float", 1.0)
        connect_preview_input(surface, "opacity", opacity)


def _author_decoded_colors(layer: Sdf.Layer, meshes, color_primvar: str) -> None:
    """The decoded colour primvar of every mesh, beside its colour primvar (same interpolation,
    a default value or the same time samples)."""
    name = "primvars:" + decoded_primvar_name(color_primvar)
    for mesh in meshes:
        spec = Sdf.CreatePrimInLayer(layer, Sdf.Path(mesh.path))
        attribute = Sdf.AttributeSpec(spec, name, Sdf.ValueTypeNames.Color3fArray, Sdf.VariabilityVarying)
        attribute.SetInfo(UsdGeom.Tokens.interpolation, mesh.interpolation)
        attribute.SetInfo("colorSpace", _LINEAR_COLOR_SPACE)

        def convert(value):
            return Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(srgb_decode(value[0]), dtype=np.float32))

        if len(mesh.samples) == 1 or mesh.is_constant_over_time(0):
            attribute.default = convert(next(iter(mesh.samples.values())))
        else:
            for time, value in mesh.samples.items():
                layer.SetTimeSample(attribute.path, float(time), convert(value))


def _write_scope(layer: Sdf.Layer, scope: Sdf.Path, color_primvar: str, opacity_primvar: str, kinds: set) -> None:
    """The scope and its materials, authored with UsdShade on a scratch stage and copied into ``layer``."""
    scratch = Usd.Stage.CreateInMemory()
    decoded = decoded_primvar_name(color_primvar)
    UsdGeom.Scope.Define(scratch, scope).GetPrim().SetDocumentation(
        f"Unlit preview materials written by warp-light shade --preview-material: emissiveColor reads "
        f"primvars:{decoded}, primvars:{color_primvar} (GL's colours) sRGB-decoded so that usdview's default sRGB "
        "colour correction shows GL's values; diffuse and specular are zero.")
    for name in sorted(kinds):
        _define_material(scratch, scope.AppendChild(name), decoded, opacity_primvar if name == TRANSLUCENT_NAME else None)
    if scope.GetParentPath() != Sdf.Path.absoluteRootPath:
        Sdf.CreatePrimInLayer(layer, scope.GetParentPath())  # CopySpec needs the parent spec
    Sdf.CopySpec(scratch.GetRootLayer(), scope, layer, scope)


def _binding_name(purpose: str) -> str:
    return UsdShade.Tokens.materialBinding + (f":{purpose}" if purpose else "")


def _relationship_purpose(relationship: Usd.Relationship) -> str:
    """The purpose of a binding relationship (material:binding[:collection][:PURPOSE][:NAME])."""
    parts = relationship.GetName().split(":")
    if len(parts) >= 3 and parts[2] == "collection":
        return parts[3] if len(parts) == 5 else ""
    return parts[2] if len(parts) == 3 else ""


def _bind(layer: Sdf.Layer, path: Sdf.Path, material: Sdf.Path, purposes, stronger: bool) -> None:
    """Explicit direct bindings of ``material`` on ``path`` in ``layer`` (MaterialBindingAPI applied)."""
    spec = Sdf.CreatePrimInLayer(layer, path)
    schemas = spec.GetInfo("apiSchemas") if spec.HasInfo("apiSchemas") else Sdf.TokenListOp()
    if _API_SCHEMA not in schemas.prependedItems and _API_SCHEMA not in schemas.explicitItems:
        schemas.prependedItems = list(schemas.prependedItems) + [_API_SCHEMA]
        spec.SetInfo("apiSchemas", schemas)
    for purpose in purposes:
        name = _binding_name(purpose)
        relationship = spec.relationships[name] if name in spec.relationships else Sdf.RelationshipSpec(spec, name, custom=False)
        relationship.targetPathList.explicitItems = [material]
        if stronger:
            relationship.SetInfo(UsdShade.Tokens.bindMaterialAs, UsdShade.Tokens.strongerThanDescendants)


def _weaken_ancestors(stage: Usd.Stage, layer: Sdf.Layer, path: Sdf.Path, weakened: set) -> None:
    """Re-author as weakerThanDescendants every strongerThanDescendants binding above ``path``."""
    for ancestor in path.GetParentPath().GetPrefixes():
        prim = stage.GetPrimAtPath(ancestor)
        if not prim:
            continue
        for relationship in prim.GetRelationships():
            if not relationship.GetName().startswith(UsdShade.Tokens.materialBinding):
                continue
            if relationship.GetPath() in weakened:
                continue
            if UsdShade.MaterialBindingAPI.GetMaterialBindingStrength(relationship) != UsdShade.Tokens.strongerThanDescendants:
                continue
            owner = Sdf.CreatePrimInLayer(layer, ancestor)
            name = relationship.GetName()
            spec = owner.relationships[name] if name in owner.relationships else Sdf.RelationshipSpec(owner, name, custom=False)
            spec.SetInfo(UsdShade.Tokens.bindMaterialAs, UsdShade.Tokens.weakerThanDescendants)
            weakened.add(relationship.GetPath())


def _purposes_in_use(stage: Usd.Stage, prims) -> tuple:
    """"" plus each of preview / full for which a purpose-specific binding resolves on one of ``prims``."""
    used = [""]
    for purpose in _PURPOSES:
        for prim in prims:
            _, relationship = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(purpose)
            if relationship and _relationship_purpose(relationship) == purpose:
                used.append(purpose)
                break
    return tuple(used)


def _is_translucent(samples: dict) -> bool:
    return any(np.any(np.asarray(value[1]) < 1.0) for value in samples.values())


def author_preview_material(stage: Usd.Stage, layer: Sdf.Layer, meshes, color_primvar: str, opacity_primvar: str,
                            prepare_prim=None) -> PreviewMaterials:
    """Write the preview materials and their bindings into ``layer`` (the output's overs).

    Args:
        stage: the composed input stage (to find subsets, bindings and a free scope name).
        layer: the layer to write into.
        meshes: the ``usd.write.MeshColors`` written (meshes without samples are skipped).
        color_primvar, opacity_primvar: the primvar names, without "primvars:".
        prepare_prim: called as ``prepare_prim(layer, path)`` before a mesh is bound (the
            writer's de-instancing, so that meshes under instances can hold opinions).

    Returns:
        A ``PreviewMaterials``.
    """
    meshes = [mesh for mesh in meshes if mesh.samples]
    scope = scope_path(stage)
    kind_of = {mesh.path: TRANSLUCENT_NAME if _is_translucent(mesh.samples) else OPAQUE_NAME for mesh in meshes}
    result = PreviewMaterials(scope=str(scope))
    if not meshes:
        return result
    _write_scope(layer, scope, color_primvar, opacity_primvar, set(kind_of.values()))
    _author_decoded_colors(layer, meshes, color_primvar)
    targets = {mesh.path: UsdGeom.Mesh.Get(stage, mesh.path).GetPrim() for mesh in meshes}
    subsets = {path: [subset.GetPrim() for subset in UsdShade.MaterialBindingAPI(prim).GetMaterialBindSubsets()]
               for path, prim in targets.items()}
    purposes = _purposes_in_use(stage, [p for path, prim in targets.items() for p in [prim, *subsets[path]]])
    weakened: set = set()
    for path, prim in targets.items():
        material = scope.AppendChild(kind_of[path])
        mesh_path = Sdf.Path(path)
        if prepare_prim is not None:
            prepare_prim(layer, mesh_path)
        _weaken_ancestors(stage, layer, mesh_path, weakened)
        _bind(layer, mesh_path, material, purposes, stronger=True)
        result.bound[path] = str(material)
        for subset in subsets[path]:
            _bind(layer, subset.GetPath(), material, purposes, stronger=False)
            result.bound[str(subset.GetPath())] = str(material)
    result.purposes = purposes
    result.weakened = sorted(str(path) for path in weakened)
    return result


def check_bindings(composed: Usd.Stage, materials: PreviewMaterials) -> list[str]:
    """Prims that do not resolve to their preview material, one line each (empty when all do).

    Args:
        composed: the output composed over the input.
        materials: what ``author_preview_material`` wrote.
    """
    problems = []
    for path, expected in materials.bound.items():
        prim = composed.GetPrimAtPath(path)
        if not prim:
            problems.append(f"{path}: not found in the composed output")
            continue
        for purpose in ("",) + _PURPOSES:
            material, relationship = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(purpose)
            if not material or str(material.GetPath()) != expected:
                winner = relationship.GetPath() if relationship else "no binding"
                problems.append(f"{path}: the {purpose or 'all-purpose'} binding resolves to "
                                f"{material.GetPath() if material else 'nothing'} (from {winner}), not {expected}")
    return problems
