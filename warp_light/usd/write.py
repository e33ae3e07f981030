"""Write lit colours back into USD: overs in a new layer, time samples, an atomic save.

This module is the "Output" part of the USD-to-GL contract (docs/usd-to-gl.md):

* The output is a new layer that sublayers the input (by a path relative to the output when
  possible) and holds only ``over`` specs: per mesh ``primvars:displayColor`` (color3f[]) and
  ``primvars:displayOpacity`` (float[]) with the interpolation of the lit values ("vertex" or
  "faceVarying"). ``flatten=True`` writes a self-contained stage instead (the input composed
  with the overs). A primvar name other than ``displayColor`` writes ``primvars:NAME`` and its
  alpha as ``primvars:NAMEOpacity`` (a trailing "Color" replaced by "Opacity": displayColor ->
  displayOpacity).
* Colour space: the values are GL's lit colours exactly as the fixed-function pipeline leaves
  them in the colour sum (clamped to [0, 1], no transfer function applied). They are tagged
  with the attribute's ``colorSpace`` metadata ``lin_rec709_scene``
  (``Gf.ColorSpaceNames.LinearRec709``, USD's default colour space for colour attributes,
  which usd-core 26 reads with ``Usd.Attribute.GetColorSpace``), and the layer's documentation
  says so. A viewer that applies an sRGB display transform to linear colours (usdview with
  colour correction on) therefore shows them lighter than a GL window showing the same numbers.
* Meshes under an instance are written by turning that instance's ``instanceable`` off in
  the new layer: an instance proxy cannot carry its own opinions, and each instance is lit
  in its own place.
* Time samples: a primvar whose values are the same at every written time gets one default
  value (so a mesh whose inputs do not vary is written once); otherwise one time sample per
  time. Colour and opacity are decided separately (a moving light changes the colours only).
* The save is atomic: the layer is exported to a temporary file in the output's directory
  and renamed over the output with ``os.replace``; on any failure the temporary file is
  removed and nothing is left behind.
* ``preview_material=True`` also writes an unlit UsdPreviewSurface material that shows the
  colour primvar as its emissive colour and binds it over every written mesh and GeomSubset,
  so that usdview shows the colours as computed (``usd.preview_material`` has the layout);
  the bindings are checked with ``ComputeBoundMaterial`` and a warning names any prim where
  another binding still wins.
* Stage metadata that UsdValidation checks (defaultPrim, upAxis, metersPerUnit) and the
  timing metadata (timeCodesPerSecond, framesPerSecond, start/endTimeCode, so that the
  sublayer needs no time offset) are copied from the input's root layer.
"""

from __future__ import annotations

import ctypes
import functools
import os
import tempfile
import warnings
from dataclasses import dataclass, field

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

__all__ = [
    "COLOR_SPACE",
    "MeshColors",
    "opacity_primvar_name",
    "build_layer",
    "write_output",
    "save_atomically",
    "sublayer_path",
    "check_output_path",
    "write_settings",
    "default_output_extension",
    "float_vt_array",
    "SETTINGS_KEY",
    "PROVENANCE_KEY",
]

#: The colour space tagged on the written colours (see the module docstring).
COLOR_SPACE = str(Gf.ColorSpaceNames.LinearRec709)

#: Root-layer metadata copied into the new layer.
_COPIED_LAYER_METADATA = (
    "defaultPrim",
    "upAxis",
    "metersPerUnit",
    "kilogramsPerUnit",
    "timeCodesPerSecond",
    "framesPerSecond",
    "startTimeCode",
    "endTimeCode",
)

_WRITABLE_EXTENSIONS = (".usda", ".usdc", ".usd")


@dataclass
class MeshColors:
    """The lit colours of one mesh at one or more times.

    Attributes:
        path: the mesh prim's path.
        interpolation: "vertex" or "faceVarying".
        samples: time code (float) -> (colors (N, 3), opacity (N,)); the key None is the
            default value (a single-time run at Usd.TimeCode.Default()).
        opaque: every sample's opacity is 1, when the caller knows it (None: the writer looks).
    """

    path: str
    interpolation: str
    samples: dict = field(default_factory=dict)
    opaque: bool | None = None

    def is_constant_over_time(self, part: int | None = None) -> bool:
        """True when every sample holds the same values (then one default value is written).

        Args:
            part: 0 for the colours only, 1 for the opacity only, None for both.
        """
        parts = (0, 1) if part is None else (part,)
        values = list(self.samples.values())
        first = values[0]
        # a sample reused from an earlier time holds the same arrays: equal without a comparison
        return all(
            sample[k] is first[k] or (sample[k].shape == first[k].shape and np.array_equal(sample[k], first[k]))
            for sample in values[1:] for k in parts
        )


def float_vt_array(vt_type, values: np.ndarray):
    """A ``Vt.Vec3fArray`` or ``Vt.FloatArray`` holding float32 ``values`` ((N, 3) or (N,)).

    ``FromNumpy`` converts element by element (about 8 ms for 1M colours); a new Vt array
    (value-initialized, its storage its own and not yet shared) is filled here by one numpy
    copy into that storage instead (about 0.6 ms), where ``_direct_fill_works`` has checked that
    usd-core exposes the storage itself; elsewhere ``FromNumpy``.
    """
    values = np.asarray(values, dtype=np.float32)
    if not _direct_fill_works():
        return vt_type.FromNumpy(np.ascontiguousarray(values))
    array = vt_type(values.shape[0])
    if values.size:
        storage = _storage(array, values.size)
        rows = _rows_as_items(values)
        if rows is not None:  # one 12-byte item per row: 2.8 ms for 1M rows of (N, 4), row by row 7.4
            storage.view(rows.dtype)[...] = rows
        else:
            storage.reshape(values.shape)[...] = values  # one copy
    return array


def _rows_as_items(values: np.ndarray) -> np.ndarray | None:
    """An (N, 3) float32 array whose rows are not packed (e.g. the RGB of (N, 4) RGBA rows) as (N,)
    12-byte items, so that numpy copies one item per row instead of looping over 3 floats; else None."""
    if values.ndim != 2 or values.shape[1] != 3 or values.strides[1] != 4 or values.flags.c_contiguous:
        return None
    try:
        return values.view(np.dtype((np.void, 12)))[:, 0]
    except ValueError:  # a layout numpy cannot view so
        return None


def _storage(array, size: int) -> np.ndarray:
    """A writable flat float32 view of a new (unshared) float Vt array's storage: usd-core's
    buffer view is read-only, since a shared Vt array's storage must not change; this one's
    is not shared until it is assigned, and it lives while ``array`` does (the caller's)."""
    address = np.asarray(array).__array_interface__["data"][0]
    return np.ctypeslib.as_array((ctypes.c_float * size).from_address(address))


@functools.cache
def _direct_fill_works() -> bool:
    """Whether a Vt array filled through ``_storage`` reads back the values (usd-core's own
    indexing) for both array types: once per process."""
    try:
        colours = Vt.Vec3fArray(2)
        _storage(colours, 6)[...] = np.arange(1, 7, dtype=np.float32)
        alphas = Vt.FloatArray(2)
        _storage(alphas, 2)[...] = (0.25, 0.5)
        return (colours[0] == Gf.Vec3f(1, 2, 3) and colours[1] == Gf.Vec3f(4, 5, 6)
                and tuple(alphas) == (0.25, 0.5) and np.asarray(colours).tolist() == [[1, 2, 3], [4, 5, 6]])
    except Exception:  # noqa: BLE001 - any failure: the conversion usd-core offers
        return False


def opacity_primvar_name(color_primvar: str) -> str:
    """The opacity primvar that goes with a colour primvar: displayColor -> displayOpacity."""
    stem = color_primvar[: -len("Color")] if color_primvar.endswith("Color") and color_primvar != "Color" else color_primvar
    return stem + "Opacity"


def sublayer_path(input_path: str, output_path: str) -> str:
    """The input's path as the output layer should write it: relative ("./x.usda") when possible."""
    input_path = os.path.abspath(input_path)
    output_dir = os.path.dirname(os.path.abspath(output_path))
    try:
        relative = os.path.relpath(input_path, output_dir)
    except ValueError:  # another drive (Windows): no relative path exists
        return input_path.replace(os.sep, "/")
    relative = relative.replace(os.sep, "/")
    return relative if relative.startswith("../") else "./" + relative


def _copy_layer_metadata(source: Sdf.Layer, target: Sdf.Layer) -> None:
    source_root = source.pseudoRoot
    for key in _COPIED_LAYER_METADATA:
        if source_root.HasInfo(key):
            target.pseudoRoot.SetInfo(key, source_root.GetInfo(key))


#: warp-light's dictionary in a layer's customLayerData: light-model settings (read by
#: ``usd.materials.read_light_model_settings``) and, in an output, the run's provenance.
SETTINGS_KEY = "warpLight"
#: The provenance's key in that dictionary.
PROVENANCE_KEY = "provenance"


def _plain(value):
    """A provenance value as customLayerData can hold it: None dropped (by the caller), tuples as lists of floats."""
    if isinstance(value, dict):
        return {str(key): _plain(item) for key, item in value.items() if item is not None}
    if isinstance(value, (tuple, list)):
        return Vt.DoubleArray([float(item) for item in value])
    return value


def write_settings(source: Sdf.Layer, target: Sdf.Layer, layer_settings: dict | None, provenance: dict | None) -> None:
    """The output's ``customLayerData["warpLight"]``.

    It holds the input root layer's light-model settings with the run's explicit ones over
    them (``layer_settings``: the keys of ``read_light_model_settings``, e.g. ``localViewer``),
    so that shading the output again gives the same colours, and under ``"provenance"`` what
    made the output (tool, version, input, settings). A provenance the input carried (it was an
    output itself) is replaced; its input is then the earlier output.
    """
    inherited = source.customLayerData.get(SETTINGS_KEY)
    settings = dict(inherited) if isinstance(inherited, dict) else {}
    settings.pop(PROVENANCE_KEY, None)
    settings.update({key: value for key, value in (layer_settings or {}).items() if value is not None})
    if provenance:
        settings[PROVENANCE_KEY] = _plain(provenance)
    if settings:
        data = dict(target.customLayerData)
        data[SETTINGS_KEY] = settings
        target.customLayerData = data


def _deinstance_ancestors(stage: Usd.Stage, layer: Sdf.Layer, path: Sdf.Path) -> None:
    """Author instanceable = false over every instance above ``path`` (so its overs apply)."""
    for ancestor in reversed(path.GetParentPath().GetPrefixes()):
        prim = stage.GetPrimAtPath(ancestor)
        if prim and prim.IsInstance():
            Sdf.CreatePrimInLayer(layer, ancestor).instanceable = False


def _block_stale_indices(prim: Usd.Prim | None, prim_spec: Sdf.PrimSpec, name: str) -> None:
    """Block the input's ``NAME:indices`` under the written values (they index the input's
    values, not ours: every element would show the value the first index picks)."""
    if prim is None:
        return
    indices = prim.GetAttribute(f"{name}:indices")
    if indices and indices.HasAuthoredValue():
        Sdf.AttributeSpec(prim_spec, f"{name}:indices", Sdf.ValueTypeNames.IntArray, Sdf.VariabilityVarying).default = Sdf.ValueBlock()


def _author_primvar(
    layer: Sdf.Layer, prim_spec: Sdf.PrimSpec, name: str, value_type, mesh: MeshColors, part: int, convert,
    input_prim: Usd.Prim | None = None,
) -> None:
    """One primvar: a default value when it does not change over the samples, else time samples."""
    interpolation, samples = mesh.interpolation, mesh.samples
    constant = len(samples) == 1 or mesh.is_constant_over_time(part)
    attribute = Sdf.AttributeSpec(prim_spec, name, value_type, Sdf.VariabilityVarying)
    attribute.SetInfo(UsdGeom.Tokens.interpolation, interpolation)
    if value_type == Sdf.ValueTypeNames.Color3fArray:
        attribute.SetInfo("colorSpace", COLOR_SPACE)
    _block_stale_indices(input_prim, prim_spec, name)
    if constant:
        attribute.default = convert(next(iter(samples.values())))
        return
    for time, value in samples.items():
        layer.SetTimeSample(attribute.path, float(time), convert(value))


def _is_opaque(mesh: MeshColors) -> bool:
    """Every opacity of every sample is 1 (GL's alpha, exactly)."""
    if mesh.opaque is not None:
        return mesh.opaque
    # the extremes: two reductions, no (N,) mask (NaN fails both comparisons)
    return all(sample[1].size == 0 or (float(sample[1].min()) == 1.0 and float(sample[1].max()) == 1.0)
               for sample in mesh.samples.values())


def _author_opaque(prim_spec: Sdf.PrimSpec, name: str, input_prim: Usd.Prim | None) -> None:
    """An opaque mesh's opacity: nothing when the input has none (a per-vertex 1 flips Storm's
    draw to the masked material tag and doubles the file), else one constant 1 over the input's."""
    if input_prim is None:
        return
    existing = input_prim.GetAttribute(name)
    if not (existing and existing.HasAuthoredValue()):
        return
    attribute = Sdf.AttributeSpec(prim_spec, name, Sdf.ValueTypeNames.FloatArray, Sdf.VariabilityVarying)
    attribute.SetInfo(UsdGeom.Tokens.interpolation, UsdGeom.Tokens.constant)
    attribute.default = Vt.FloatArray([1.0])
    _block_stale_indices(input_prim, prim_spec, name)


def build_layer(
    stage: Usd.Stage,
    meshes: list[MeshColors],
    *,
    sublayer: str,
    primvar: str = "displayColor",
    frames: tuple[float, float] | None = None,
    preview_material: bool = False,
    warn=None,
    layer_settings: dict | None = None,
    provenance: dict | None = None,
) -> Sdf.Layer:
    """An anonymous layer that sublayers ``sublayer`` and holds the colours as overs.

    Args:
        stage: the composed input stage (for its metadata and to find instances).
        meshes: the colours to write.
        sublayer: the input's path as the new layer should refer to it.
        primvar: the colour primvar's name, without "primvars:".
        frames: (first, last) time written, to set start/endTimeCode when the input has none.
        preview_material: also bind the unlit preview material (``usd.preview_material``).
        warn: receives a message per prim where another binding still wins (default:
            ``warnings.warn``).
        layer_settings, provenance: see ``write_settings`` (customLayerData["warpLight"]).
    """
    if not Sdf.Path.IsValidNamespacedIdentifier(primvar):
        raise ValueError(f"primvar: {primvar!r} is not a valid USD attribute name")
    color_name = f"primvars:{primvar}"
    opacity_name = f"primvars:{opacity_primvar_name(primvar)}"
    layer = Sdf.Layer.CreateAnonymous(".usda")
    _copy_layer_metadata(stage.GetRootLayer(), layer)
    if frames is not None and not layer.HasStartTimeCode():
        layer.startTimeCode, layer.endTimeCode = float(frames[0]), float(frames[1])
    layer.documentation = (
        f"Lit by warp-light (OpenGL 2.1 fixed-function per-vertex lighting). {color_name} and "
        f"{opacity_name} hold GL's clamped colour sum with no transfer function applied; "
        f"colour space {COLOR_SPACE}."
    )
    layer.subLayerPaths.append(sublayer)
    write_settings(stage.GetRootLayer(), layer, layer_settings, provenance)
    with Sdf.ChangeBlock():  # one change notification for the whole layer, not one per spec
        for mesh in meshes:
            if not mesh.samples:
                continue
            path = Sdf.Path(mesh.path)
            _deinstance_ancestors(stage, layer, path)
            prim_spec = Sdf.CreatePrimInLayer(layer, path)
            input_prim = stage.GetPrimAtPath(path) or None
            _author_primvar(
                layer, prim_spec, color_name, Sdf.ValueTypeNames.Color3fArray, mesh, 0,
                lambda value: float_vt_array(Vt.Vec3fArray, value[0]), input_prim,
            )
            if _is_opaque(mesh):
                _author_opaque(prim_spec, opacity_name, input_prim)
            else:
                _author_primvar(
                    layer, prim_spec, opacity_name, Sdf.ValueTypeNames.FloatArray, mesh, 1,
                    lambda value: float_vt_array(Vt.FloatArray, value[1]), input_prim,
                )
    if preview_material:
        _add_preview_material(stage, layer, meshes, primvar, warn)
    return layer


def _add_preview_material(stage: Usd.Stage, layer: Sdf.Layer, meshes: list[MeshColors], primvar: str, warn=None) -> None:
    """The preview material and its bindings in ``layer``; warns where another binding still wins.

    The bindings are checked on a scratch layer holding the same opinions (the output layer's
    relative sublayer path cannot be resolved while it is anonymous) over the input.
    """
    from . import preview_material  # it uses this module's de-instancing

    def author(target: Sdf.Layer):
        return preview_material.author_preview_material(
            stage, target, meshes, primvar, opacity_primvar_name(primvar),
            prepare_prim=lambda target_layer, path: _deinstance_ancestors(stage, target_layer, path),
        )

    author(layer)
    scratch = Sdf.Layer.CreateAnonymous(".usda")
    written = author(scratch)
    scratch.subLayerPaths.append(stage.GetRootLayer().identifier)
    for problem in preview_material.check_bindings(Usd.Stage.Open(scratch, Usd.Stage.LoadAll), written):
        if warn is None:
            warnings.warn(f"preview material: {problem}", stacklevel=3)
        else:
            warn(f"preview material: {problem}")


def _output_extension(output_path: str) -> str:
    extension = os.path.splitext(output_path)[1].lower()
    if extension not in _WRITABLE_EXTENSIONS:
        raise ValueError(f"output {output_path}: the extension must be one of {', '.join(_WRITABLE_EXTENSIONS)}, got {extension or 'none'!r}")
    return extension


def save_atomically(layer: Sdf.Layer, output_path: str) -> None:
    """Export ``layer`` to ``output_path`` through a temporary file in the same directory.

    Raises:
        OSError: the directory is not writable or the export failed; nothing is left behind.
    """
    output_path = os.path.abspath(output_path)
    directory, name = os.path.split(output_path)
    extension = _output_extension(output_path)
    descriptor, temporary = tempfile.mkstemp(prefix=f".{name}.", suffix=extension, dir=directory)
    os.close(descriptor)
    try:
        if not layer.Export(temporary):
            raise OSError(f"output {output_path}: usd-core could not write the layer")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)  # mkstemp makes 0600; give the usual permissions
        os.replace(temporary, output_path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise


#: A text input at most this large gets a text output by default (``default_output_extension``).
TEXT_OUTPUT_LIMIT = 4 * 1024 * 1024


def default_output_extension(input_path: str) -> str:
    """The output format when none is asked for: ".usda" for a text input of at most
    ``TEXT_OUTPUT_LIMIT`` bytes (a small scene stays readable and diffable), ".usdc" otherwise
    (a binary input, a .usdz package, or a large text one: crate writes several times faster
    than text and is several times smaller; docs/pipeline.md measures it)."""
    extension = os.path.splitext(input_path)[1].lower()
    if extension == ".usda" or (extension == ".usd" and not _is_crate(input_path)):
        try:
            return ".usda" if os.path.getsize(input_path) <= TEXT_OUTPUT_LIMIT else ".usdc"
        except OSError:
            return ".usda"
    return ".usdc"


def _is_crate(path: str) -> bool:
    try:
        with open(path, "rb") as handle:
            return handle.read(8) == b"PXR-USDC"
    except OSError:
        return False


def check_output_path(input_path: str | None, output_path: str) -> None:
    """Refuse an output that cannot be written, before any work is done.

    Raises:
        ValueError: an unwritable extension, a missing directory, or the input itself.
    """
    _output_extension(output_path)
    directory = os.path.dirname(os.path.abspath(output_path))
    if not os.path.isdir(directory):
        raise ValueError(f"output {output_path}: the directory {directory} does not exist")
    if input_path and os.path.exists(output_path) and os.path.samefile(input_path, output_path):
        raise ValueError(f"output {output_path}: is the input file, which is never modified")


def write_output(
    stage: Usd.Stage,
    meshes: list[MeshColors],
    output_path: str,
    *,
    primvar: str = "displayColor",
    flatten: bool = False,
    frames: tuple[float, float] | None = None,
    preview_material: bool = False,
    warn=None,
    layer_settings: dict | None = None,
    provenance: dict | None = None,
) -> None:
    """Write the colours as a new layer over the stage's root layer file (or flattened).

    Args:
        stage: the input stage, opened from a file (an in-memory stage needs ``flatten``).
        meshes: the colours to write.
        output_path: where to write (.usda, .usdc or .usd); never the input itself.
        primvar: the colour primvar's name, without "primvars:".
        flatten: write one self-contained stage instead of a layer over the input.
        frames: (first, last) time written, for start/endTimeCode.
        preview_material: also bind an unlit material that shows the colours as computed.
        warn: receives the preview material's warnings (default: ``warnings.warn``).
        layer_settings, provenance: customLayerData["warpLight"] (``write_settings``).
    """
    root = stage.GetRootLayer()
    input_path = root.realPath
    check_output_path(input_path, output_path)
    if not input_path and not flatten:
        raise ValueError("output: the stage is not from a file, so it cannot be sublayered; use flatten")
    if flatten:
        # Compose input + overs (the input by its identifier: anchoring does not matter here).
        overs = build_layer(stage, meshes, sublayer=root.identifier, primvar=primvar, frames=frames,
                            preview_material=preview_material, warn=warn, layer_settings=layer_settings, provenance=provenance)
        composed = Usd.Stage.Open(overs, Usd.Stage.LoadAll)
        layer = composed.Flatten()
        layer.documentation = overs.documentation
        write_settings(overs, layer, None, None)  # the flattened root keeps warp-light's dictionary
    else:
        layer = build_layer(stage, meshes, sublayer=sublayer_path(input_path, output_path), primvar=primvar, frames=frames,
                            preview_material=preview_material, warn=warn, layer_settings=layer_settings, provenance=provenance)
    save_atomically(layer, output_path)
