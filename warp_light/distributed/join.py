"""Joining a file's chunks into its output: one stitched layer, or USD value clips.

**Stitched** (the default): the chunks' samples are read back, in time order, into the same
``usd.write.MeshColors`` one process collects (meshes in order of first appearance, a reused
mesh's inherited time codes given the previous time code's values) and written by the same
``usd.write.write_output``. So the output's bytes are those of the in-process run: a primvar
whose values are equal at every time code of the whole range is one default value, the others
are time samples — decided over the whole range, never per chunk. The chunk files are then
removed.

**Value clips** (``join="clips"``, or ``"auto"`` when the stitched output would exceed
``CLIP_THRESHOLD_BYTES``): the chunk files stay, beside the output in ``STEM.chunks/``, as the
clips of a ``Usd.ClipsAPI`` clip set on each root prim, with a manifest listing the primvars
that vary; the output layer holds what one process would write but for those primvars' time
samples (their attribute specs, metadata and the defaults of the constant ones, decided over
the range from each chunk's digests). The join then reads and writes O(chunks) data instead
of O(frames x vertices): a stitched output of many GiB is held in memory by the join (as one
process holds it) and loaded whole by every reader, while clips are opened one at a time.
The composed values at every shaded time code equal the stitched ones; between two chunks'
time codes (fractional times) a clip holds its last sample where time samples interpolate.
"""

from __future__ import annotations

import json
import os
import time as _clock

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from ..usd import write as usd_write
from ..usd.stage import UsdInputError, Viewer
from .chunks import FileJob, chunk_directory
from .tasks import as_vt_array, primvar_names, read_chunk_values, sidecar_path

__all__ = ["last_viewer", "CLIP_THRESHOLD_BYTES", "JOINS", "stitched_bytes", "choose_join", "join_for", "collect_meshes", "join_stitched", "join_clips",
           "MANIFEST_NAME", "remove_chunks", "remove_sidecars", "remove_stale"]

#: ``join="auto"`` writes value clips when the stitched output would be larger than this.
CLIP_THRESHOLD_BYTES = 1 << 30

JOINS = ("auto", "stitch", "clips")

MANIFEST_NAME = "manifest.usda"

# bytes per written value in a .usdc layer: colour (3 float32) + opacity (1 float32); .usda
# writes them as text, about three times that
_BYTES_PER_ROW = 16
_TEXT_FACTOR = 3


def stitched_bytes(records: list[dict], output: str) -> int:
    """The stitched output's size estimated from the chunks' records (time samples only)."""
    rows = 0
    for chunk in records:
        for entry in chunk["meshes"]:
            parts = [p for p in entry.get("parts", []) if p]
            if parts:
                rows += len(entry["times"]) * parts[0]["rows"]
    factor = _TEXT_FACTOR if output.lower().endswith(".usda") else 1
    return rows * _BYTES_PER_ROW * factor


def choose_join(join: str, records: list[dict], output: str, flatten: bool, frames: int) -> str:
    """"stitch" or "clips" for ``join`` ("auto": clips above CLIP_THRESHOLD_BYTES, not with
    ``flatten``, which asks for one self-contained file, nor for a single chunk)."""
    return join_for(join, flatten, len(records), frames, lambda: stitched_bytes(records, output))


def join_for(join: str, flatten: bool, chunks: int, frames: int, output_bytes) -> str:
    """choose_join's rule, given the chunk count and a callable giving the stitched output's
    size (called only when ``join`` is "auto" and the size decides): also what the job asks
    before the chunks run, with a size estimated from its probe."""
    if join not in JOINS:
        raise ValueError(f"join must be one of {', '.join(JOINS)}, got {join!r}")
    if flatten or chunks < 2 or frames < 2:
        return "stitch"
    if join == "auto":
        return "clips" if output_bytes() > CLIP_THRESHOLD_BYTES else "stitch"
    return join


def _ordered_times(entry: dict) -> list:
    times = list(entry["times"]) + list(entry["inherited"])
    return times if None in times else sorted(times)


def collect_meshes(job: FileJob, records: list[dict], primvar: str) -> list[usd_write.MeshColors]:
    """The file's ``MeshColors`` over the whole range, as one process collects them."""
    by_path: dict[str, usd_write.MeshColors] = {}
    latest: dict[str, tuple] = {}
    for spec, chunk in zip(job.chunks, records):
        values = read_chunk_values(spec.path, chunk, primvar)
        for entry in chunk["meshes"]:
            path = entry["path"]
            mesh = by_path.setdefault(path, usd_write.MeshColors(path, entry["interpolation"]))
            if mesh.interpolation != entry["interpolation"]:
                raise UsdInputError(
                    f"the lit values change interpolation over the frames ({mesh.interpolation} -> {entry['interpolation']})",
                    file=job.input, prim=path,
                )
            own = values.get(path, {})
            for time in _ordered_times(entry):
                value = own[time] if time in own else latest.get(path)
                if value is None:
                    raise RuntimeError(f"chunk {spec.path}: {path} reuses colours that no earlier chunk holds")
                mesh.samples[time] = latest[path] = value
    return list(by_path.values())


def last_viewer(records: list[dict]) -> Viewer | None:
    """The viewer of the range's last scene read, as one process's ``StageShader.viewer``
    (only its camera: what the output's provenance names)."""
    viewer = records[-1].get("viewer")
    return None if viewer is None else Viewer(camera=viewer["camera"])


def _settings(output_provenance, job: FileJob, records: list[dict]) -> tuple[dict | None, dict | None]:
    if output_provenance is None:
        return None, None
    return output_provenance(job.input, viewer=last_viewer(records))


def join_stitched(job: FileJob, records: list[dict], stage: Usd.Stage, *, primvar: str, flatten: bool,
                  preview_material: bool, warn=None, keep_chunks: bool = False, output_provenance=None) -> dict:
    """Write the file's output from its chunks exactly as one process would, then remove the chunks.

    ``output_provenance(input, viewer=)`` gives the (layer settings, provenance) one process
    writes into customLayerData (``pipeline.shade``'s), or None for none.

    Returns:
        Seconds per step: ``read`` (the chunks' values), ``write`` (``write_output``), ``remove``.
    """
    started = _clock.perf_counter()
    meshes = collect_meshes(job, records, primvar)  # views of the memory-mapped sidecars
    read = _clock.perf_counter()
    layer_settings, provenance = _settings(output_provenance, job, records)
    usd_write.write_output(stage, meshes, job.output, primvar=primvar, flatten=flatten, frames=job.frame_range,
                           preview_material=preview_material, warn=warn, layer_settings=layer_settings, provenance=provenance)
    del meshes  # the maps, before their files go
    written = _clock.perf_counter()
    if not keep_chunks:
        remove_chunks(job)
    return {"read": read - started, "write": written - read, "remove": _clock.perf_counter() - written}


def remove_sidecars(job: FileJob) -> None:
    """Remove the file's chunk sidecars (the value clips do not use them)."""
    for spec in job.chunks:
        if os.path.exists(sidecar_path(spec.path)):
            os.unlink(sidecar_path(spec.path))


def remove_chunks(job: FileJob) -> None:
    """Remove the file's chunk files, their sidecars and their directory (if nothing else is in it)."""
    remove_sidecars(job)
    for spec in job.chunks:
        if os.path.exists(spec.path):
            os.unlink(spec.path)
    directory = chunk_directory(job.output)
    manifest = os.path.join(directory, MANIFEST_NAME)
    if os.path.exists(manifest):
        os.unlink(manifest)
    try:
        os.rmdir(directory)
    except OSError:
        pass


def _constancy(records: list[dict]) -> dict[tuple[str, int], bool]:
    """(mesh, part) -> its values are equal at every time code of the range (from the digests)."""
    digest: dict[tuple[str, int], str] = {}
    constant: dict[tuple[str, int], bool] = {}
    for chunk in records:
        for entry in chunk["meshes"]:
            for part in (0, 1):
                key = (entry["path"], part)
                info = entry["parts"][part] if entry.get("parts") else None
                if info is None:  # every time code inherited: equal to the time code before
                    constant.setdefault(key, True)
                    continue
                if key not in digest:
                    digest[key] = info["first"]
                    constant.setdefault(key, True)
                constant[key] = constant[key] and info["constant"] and info["first"] == digest[key]
    return constant


def _fill_inherited(job: FileJob, records: list[dict], varying: set[str], primvar: str) -> None:
    """Write into each chunk file the samples its reused meshes inherit (so each clip holds every
    time code of its range for the primvars that vary), in time order."""
    color_name, opacity_name = primvar_names(primvar)
    latest: dict[str, tuple[str, float]] = {}  # mesh -> (chunk file, time code) of its latest sample
    for spec, chunk in zip(job.chunks, records):
        pending = [e for e in chunk["meshes"] if e["inherited"] and e["path"] in varying]
        if pending:
            layer = Sdf.Layer.OpenAsAnonymous(spec.path)
            for entry in pending:
                source_path, source_time = latest[entry["path"]]
                source = Sdf.Layer.OpenAsAnonymous(source_path) if source_path != spec.path else layer
                prim_path = Sdf.Path(entry["path"])
                prim_spec = Sdf.CreatePrimInLayer(layer, prim_path)
                for part, (name, value_type) in enumerate(
                    ((color_name, Sdf.ValueTypeNames.Color3fArray), (opacity_name, Sdf.ValueTypeNames.FloatArray))
                ):
                    attribute_path = prim_path.AppendProperty(name)
                    value = source.QueryTimeSample(attribute_path, source_time)
                    array = np.array(value, dtype=np.float32).reshape((-1, 3) if part == 0 else (-1,))
                    attribute = layer.GetAttributeAtPath(attribute_path)
                    if attribute is None:
                        attribute = Sdf.AttributeSpec(prim_spec, name, value_type, Sdf.VariabilityVarying)
                        attribute.SetInfo(UsdGeom.Tokens.interpolation, entry["interpolation"])
                    for time in entry["inherited"]:
                        layer.SetTimeSample(attribute_path, float(time), as_vt_array(array, part))
                entry["times"] = sorted(entry["times"] + entry["inherited"])
                entry["inherited"] = []
            data = dict(layer.customLayerData)
            record = dict(data["warpLight"])
            stored = json.loads(record["chunk"])
            stored["meshes"] = chunk["meshes"]
            record["chunk"] = json.dumps(stored)
            data["warpLight"] = record
            layer.customLayerData = data
            usd_write.save_atomically(layer, spec.path)
        for entry in chunk["meshes"]:
            if entry["times"]:
                latest[entry["path"]] = (spec.path, max(entry["times"]))


def join_clips(job: FileJob, records: list[dict], stage: Usd.Stage, *, primvar: str, preview_material: bool, warn=None,
               output_provenance=None) -> None:
    """Write the file's output as a layer over the input whose varying primvars come from value
    clips (the chunk files) through a manifest."""
    color_name, opacity_name = primvar_names(primvar)
    constant = _constancy(records)
    varying_meshes = {path for (path, _), is_constant in constant.items() if not is_constant}
    _fill_inherited(job, records, varying_meshes, primvar)

    # one value per mesh (its first): build_layer writes them as defaults with the writer's metadata
    first_values: dict[str, usd_write.MeshColors] = {}
    for spec, chunk in zip(job.chunks, records):
        needed = [e for e in chunk["meshes"] if e["path"] not in first_values and e["times"]]
        if not needed:
            continue
        values = read_chunk_values(spec.path, {"meshes": needed}, primvar)
        for entry in needed:
            first_time = entry["times"][0]
            mesh = usd_write.MeshColors(entry["path"], entry["interpolation"])
            mesh.samples[first_time] = values[entry["path"]][first_time]
            first_values[entry["path"]] = mesh
    order = []
    for chunk in records:
        for entry in chunk["meshes"]:
            if entry["path"] not in order:
                order.append(entry["path"])
    meshes = [first_values[path] for path in order if path in first_values]

    input_path = stage.GetRootLayer().realPath
    usd_write.check_output_path(input_path, job.output)
    layer_settings, provenance = _settings(output_provenance, job, records)
    layer = usd_write.build_layer(stage, meshes, sublayer=usd_write.sublayer_path(input_path, job.output), primvar=primvar,
                                  frames=job.frame_range, preview_material=preview_material, warn=warn,
                                  layer_settings=layer_settings, provenance=provenance)
    interpolations = {path: mesh.interpolation for path, mesh in first_values.items()}
    directory = chunk_directory(job.output)
    manifest = Sdf.Layer.CreateAnonymous(".usda")
    roots: set[str] = set()
    for (path, part), is_constant in constant.items():
        if is_constant:
            continue
        name, value_type = ((color_name, Sdf.ValueTypeNames.Color3fArray), (opacity_name, Sdf.ValueTypeNames.FloatArray))[part]
        attribute_path = Sdf.Path(path).AppendProperty(name)
        attribute = layer.GetAttributeAtPath(attribute_path)
        if attribute is None:  # a varying opacity whose first value is opaque: the writer wrote none
            attribute = Sdf.AttributeSpec(layer.GetPrimAtPath(path), name, value_type, Sdf.VariabilityVarying)
        # (or its constant 1 over the input's): the interpolation of the lit values, no default
        attribute.SetInfo(UsdGeom.Tokens.interpolation, interpolations[path])
        attribute.ClearDefaultValue()
        manifest_prim = Sdf.CreatePrimInLayer(manifest, Sdf.Path(path))
        if manifest.GetAttributeAtPath(attribute_path) is None:
            Sdf.AttributeSpec(manifest_prim, name, value_type, Sdf.VariabilityVarying)
        roots.add(str(Sdf.Path(path).GetPrefixes()[0]))
    usd_write.save_atomically(manifest, os.path.join(directory, MANIFEST_NAME))
    relative = os.path.relpath(directory, os.path.dirname(os.path.abspath(job.output))).replace(os.sep, "/")
    asset_paths = [f"./{relative}/{os.path.basename(spec.path)}" for spec in job.chunks]
    first, last = job.times[0], job.times[-1]
    for root in sorted(roots):
        clips = {
            "default": {
                "assetPaths": Sdf.AssetPathArray(asset_paths),
                "primPath": root,
                "active": Vt.Vec2dArray([Gf.Vec2d(spec.times[0], index) for index, spec in enumerate(job.chunks)]),
                "times": Vt.Vec2dArray([Gf.Vec2d(first, first), Gf.Vec2d(last, last)]),
                "manifestAssetPath": Sdf.AssetPath(f"./{relative}/{MANIFEST_NAME}"),
                # a mesh absent over a whole chunk (invisible there) has no samples in that
                # clip: interpolate from the clips around it, as one layer's samples would
                "interpolateMissingClipValues": True,
            }
        }
        layer.GetPrimAtPath(root).SetInfo("clips", clips)
    usd_write.save_atomically(layer, job.output)
    remove_sidecars(job)


def remove_stale(directory: str, keep: set[str]) -> None:
    """Remove chunk files of an earlier, differently chunked run (not in ``keep``), and their sidecars."""
    if not os.path.isdir(directory):
        return
    keep = keep | {sidecar_path(path) for path in keep}
    for name in os.listdir(directory):
        path = os.path.join(directory, name)
        if name.startswith("chunk_") and path not in keep and os.path.isfile(path):
            os.unlink(path)
