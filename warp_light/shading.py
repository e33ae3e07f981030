"""Shade a USD stage: USD reader -> engine -> writer. Orchestration only.

``shade_stage`` reads a composed stage at one time (meshes and viewer through
``usd.stage``, lights through ``usd.lights``, materials through ``usd.materials``), lights
every mesh with the engine and returns one :class:`MeshShading` per mesh. ``shade_file``
does that over one time or a frame range and writes the result with ``usd.write``.
``inspect_stage`` reports the same inputs, as the GL parameters they map to, without shading.

The choices made here (docs/usd-to-gl.md, "Viewer", "Meshes", "Output"):

* Light model: ambient = ``customLayerData["warpLight"]["ambient"]``, else the DomeLights'
  sum, else GL's (0.2, 0.2, 0.2, 1); local viewer and separate specular from
  ``customLayerData["warpLight"]``, else GL's defaults (off); explicit options override both.
  The viewer (``usd.stage.find_viewer``) gives ``viewer_position`` / ``viewer_direction``.
* Output interpolation: "faceVarying" when the normals are faceVarying (authored, uniform or
  faceted), when the mesh is doubleSided, when GeomSubsets bind more than one material, or
  when the vertex colour is uniform or faceVarying; else "vertex".
* doubleSided: GL two-sided lighting. Each face is front- or back-facing by its geometric
  normal (winding and orientation, after the transform) towards the viewer: with a
  perspective camera ``n . (eye - centroid) >= 0`` is front, otherwise (orthographic camera
  or GL's default eye) ``n . viewer_direction >= 0``. A back face is shaded with ``back=True``
  (negated normals, the same material: USD has no back material).
* Lights: each mesh gets the lights whose light link includes it. A stage with no UsdLux
  light at all (DomeLights count) gets ``lights.default_headlight`` with a warning, unless
  ``default_light=False``.
"""

from __future__ import annotations

import math
import os
import time as _clock
import warnings
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from pxr import Usd, UsdGeom

from .engine import shade as engine_shade
from .features import feature_key
from .model import Light, LightModel, Material
from .usd import lights as usd_lights
from .usd import materials as usd_materials
from .usd import stage as usd_stage
from .usd import write as usd_write
from .usd.stage import UsdInputError

__all__ = [
    "MeshShading",
    "ShadeSummary",
    "WarpLightWarning",
    "shade_stage",
    "shade_file",
    "inspect_stage",
    "parse_frames",
    "default_output_path",
    "PRECISIONS",
]

PRECISIONS = ("fp16", "fp32", "fp64")

#: The path reported for the default headlight of a stage without lights.
DEFAULT_LIGHT_PATH = "<default headlight>"

#: GL's scene ambient (table 2.10), used when the stage sets none.
_GL_SCENE_AMBIENT = (0.2, 0.2, 0.2, 1.0)

#: A single-frame job shows a progress bar over meshes from this many points on.
_LARGE_JOB_POINTS = 200_000

Warn = Callable[[str], None]


class WarpLightWarning(UserWarning):
    """A problem in the input that warp-light works around (a skipped mesh, a default light)."""


@dataclass
class MeshShading:
    """The lit colours of one mesh.

    Attributes:
        path: the mesh prim's path.
        colors: (N, 3) float32 RGB in [0, 1] (GL's colour sum).
        opacity: (N,) float32 alpha (the diffuse alpha).
        interpolation: "vertex" (N = points) or "faceVarying" (N = face corners).
        point_count: the mesh's number of points.
        lights: paths of the lights that light it.
        two_sided: the mesh is doubleSided (GL two-sided lighting).
        material_paths: the bound materials' paths ("" for GL's default material).
        normals_source: "primvars:normals", "normals", "faceted" or "smooth".
    """

    path: str
    colors: np.ndarray
    opacity: np.ndarray
    interpolation: str
    point_count: int
    lights: tuple[str, ...] = ()
    two_sided: bool = False
    material_paths: tuple[str, ...] = ()
    normals_source: str = ""


@dataclass
class ShadeSummary:
    """What ``shade_file`` did: the numbers of the one-line summary."""

    output: str
    meshes: int
    vertices: int
    lights: int
    frames: int
    seconds: float

    def line(self) -> str:
        return (
            f"{self.output}: {self.meshes} meshes, {self.vertices} vertices, {self.lights} lights, "
            f"{self.frames} frame{'s' if self.frames != 1 else ''}, {self.seconds:.2f} s"
        )


# --------------------------------------------------------------------------------------
# Scene-level inputs


@dataclass
class _Scene:
    """The inputs shared by every mesh at one time."""

    file: str
    viewer: usd_stage.Viewer
    model: LightModel
    scene_lights: list
    default_light: Light | None
    xform_cache: UsdGeom.XformCache
    material_cache: dict = field(default_factory=dict)


def _make_warn(strict: bool, sink: Warn | None) -> Warn:
    def warn(message: str) -> None:
        if strict:
            raise UsdInputError(f"{message} (an error with --strict)")
        if sink is None:
            warnings.warn(message, WarpLightWarning, stacklevel=3)
        else:
            sink(message)

    return warn


def _once_each(sink: Warn | None) -> Warn:
    """A warn callable that passes each distinct message on once."""
    seen: set[str] = set()

    def warn(message: str) -> None:
        if message not in seen:
            seen.add(message)
            if sink is None:
                warnings.warn(message, WarpLightWarning, stacklevel=3)
            else:
                sink(message)

    return warn


def _as_input_error(error: Exception, file: str, prim: str | None = None) -> UsdInputError:
    """A ValueError/TypeError of a mapping module as a UsdInputError that names the file."""
    if isinstance(error, UsdInputError):
        return error
    return UsdInputError(str(error), file=file, prim=prim)


def _light_model_settings(stage: Usd.Stage, warn: Warn) -> dict:
    return dict(usd_materials.read_light_model_settings(stage, warn=warn) or {})


def _read_scene(stage: Usd.Stage, time: Usd.TimeCode, options: dict, warn: Warn, material_cache: dict | None = None) -> _Scene:
    file = usd_stage.stage_file(stage)
    xform_cache = UsdGeom.XformCache(time)
    viewer = usd_stage.find_viewer(stage, time, xform_cache, options.get("camera"))
    try:
        settings = _light_model_settings(stage, warn)
        scene_lights = usd_lights.read_lights(stage, time, xform_cache, falloff=options.get("falloff", "gl"), warn=warn)
        dome_ambient = usd_lights.read_scene_ambient(stage, time, warn=warn)
    except (ValueError, TypeError) as error:
        raise _as_input_error(error, file) from None

    def choose(name, *fallbacks):
        for value in (options.get(name), settings.get(name), *fallbacks):
            if value is not None:
                return value
        return None

    model = LightModel(
        ambient=choose("ambient", dome_ambient, _GL_SCENE_AMBIENT),
        local_viewer=bool(choose("local_viewer", False)),
        separate_specular=bool(choose("separate_specular", False)),
        viewer_position=viewer.position,
        viewer_direction=viewer.direction,
    )
    default_light = None
    if not scene_lights and dome_ambient is None and options.get("default_light", True):
        warn(f"{file}: the stage has no lights; using a default headlight from the viewer (--no-default-light turns it off)")
        default_light = usd_lights.default_headlight(viewer.direction)
    return _Scene(file, viewer, model, scene_lights, default_light, xform_cache, {} if material_cache is None else material_cache)


def _mesh_lights(scene: _Scene, mesh_path: str) -> tuple[list[Light], tuple[str, ...]]:
    if scene.default_light is not None:
        return [scene.default_light], (DEFAULT_LIGHT_PATH,)
    reaching = [light for light in scene.scene_lights if usd_lights.light_reaches(light, mesh_path)]
    return [light.light for light in reaching], tuple(light.path for light in reaching)


# --------------------------------------------------------------------------------------
# Per-mesh inputs


def _read_materials(prim: Usd.Prim, time: Usd.TimeCode, scene: _Scene, warn: Warn):
    try:
        return usd_materials.read_mesh_materials(prim, time, warn=warn, cache=scene.material_cache)
    except (ValueError, TypeError) as error:
        raise _as_input_error(error, scene.file, str(prim.GetPath())) from None


@dataclass
class _MeshInputs:
    """The engine's arguments for one mesh, one row per output element."""

    interpolation: str
    positions: np.ndarray
    normals: np.ndarray
    material: Material | list
    material_index: np.ndarray | None
    vertex_color: np.ndarray | None
    back_facing: np.ndarray | None  # (N,) bool for two-sided meshes


def _uses_several_materials(mesh_materials) -> bool:
    face_material = mesh_materials.face_material
    return face_material is not None and len(mesh_materials.materials) > 1 and np.unique(face_material).size > 1


def _output_interpolation(geometry: usd_stage.MeshGeometry, mesh_materials) -> str:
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


def _back_facing_faces(geometry: usd_stage.MeshGeometry, viewer: usd_stage.Viewer) -> np.ndarray:
    """(F,) True where a face turns its back to the viewer (GL's facing test, by projection)."""
    if viewer.camera is not None and viewer.projection == UsdGeom.Tokens.perspective:
        towards_viewer = np.asarray(viewer.position) - geometry.face_centroids
    else:
        towards_viewer = np.broadcast_to(np.asarray(viewer.direction), geometry.face_normals.shape)
    return np.einsum("ij,ij->i", geometry.face_normals, towards_viewer) < 0.0


def _check_count(scene: _Scene, path: str, what: str, count: int, interpolation: str, geometry: usd_stage.MeshGeometry) -> None:
    expected = {
        "constant": 1,
        "uniform": geometry.face_count,
        "vertex": geometry.point_count,
        "varying": geometry.point_count,
        "faceVarying": geometry.corner_count,
    }.get(str(interpolation))
    if expected is None or count != expected:
        raise UsdInputError(
            f"{what} has {count} values for interpolation {interpolation!r}, which needs {expected}", file=scene.file, prim=path
        )


def _mesh_inputs(geometry: usd_stage.MeshGeometry, mesh_materials, scene: _Scene) -> _MeshInputs:
    interpolation = _output_interpolation(geometry, mesh_materials)
    materials = list(mesh_materials.materials) or [Material()]
    face_material = mesh_materials.face_material
    if face_material is not None:
        face_material = np.asarray(face_material, dtype=np.int64)
        _check_count(scene, geometry.path, "the per-face material index", face_material.shape[0], "uniform", geometry)
        if face_material.size and (face_material.min() < 0 or face_material.max() >= len(materials)):
            raise UsdInputError("a per-face material index is out of range", file=scene.file, prim=geometry.path)
    vertex_color = mesh_materials.vertex_color
    if vertex_color is not None:
        vertex_color = np.asarray(vertex_color, dtype=np.float64)
        vertex_color = vertex_color.reshape(vertex_color.shape[0], -1)
        _check_count(scene, geometry.path, "the vertex colour", vertex_color.shape[0], mesh_materials.vertex_color_interpolation, geometry)

    indices, corner_face = geometry.face_vertex_indices, geometry.corner_face
    if interpolation == "vertex":
        positions = geometry.points
        normals = geometry.normals
        if face_material is not None and len(materials) > 1:
            materials = [materials[int(face_material[0])]]  # one material over the whole mesh
        material_index = None
        if vertex_color is not None and mesh_materials.vertex_color_interpolation == UsdGeom.Tokens.constant:
            vertex_color = np.repeat(vertex_color, geometry.point_count, axis=0)
        back_facing = None
    else:
        positions = geometry.points[indices]
        normals = geometry.normals[indices] if geometry.normals_interpolation == "vertex" else geometry.normals
        material_index = face_material[corner_face] if face_material is not None and len(materials) > 1 else None
        if vertex_color is not None:
            vertex_color = usd_stage.expand_to_corners(vertex_color, mesh_materials.vertex_color_interpolation, indices, corner_face)
        back_facing = _back_facing_faces(geometry, scene.viewer)[corner_face] if geometry.double_sided else None
    material = materials if material_index is not None else materials[0]
    return _MeshInputs(interpolation, positions, normals, material, material_index, vertex_color, back_facing)


def _shade_arrays(positions, normals, lights, material, model, *, back, precision, material_index, vertex_color) -> np.ndarray:
    return engine_shade(
        positions, normals, lights, material, model, back=back, precision=precision,
        material_index=material_index, vertex_color=vertex_color,
    )


def _shade_inputs(inputs: _MeshInputs, lights: list[Light], model: LightModel, precision: str) -> np.ndarray:
    """(N, 4) lit colours; two-sided meshes shade their front and back corners separately."""
    if inputs.back_facing is None:
        return _shade_arrays(
            inputs.positions, inputs.normals, lights, inputs.material, model, back=False, precision=precision,
            material_index=inputs.material_index, vertex_color=inputs.vertex_color,
        )
    model = model.replace(two_side=True)
    colors = np.zeros((inputs.positions.shape[0], 4), dtype=np.float32)
    for back, selection in ((False, ~inputs.back_facing), (True, inputs.back_facing)):
        if not selection.any():
            continue
        colors[selection] = _shade_arrays(
            inputs.positions[selection], inputs.normals[selection], lights, inputs.material, model, back=back,
            precision=precision,
            material_index=None if inputs.material_index is None else inputs.material_index[selection],
            vertex_color=None if inputs.vertex_color is None else inputs.vertex_color[selection],
        )
    return colors


# --------------------------------------------------------------------------------------
# The public API


def _check_options(options: dict) -> None:
    known = {"camera", "precision", "local_viewer", "separate_specular", "ambient", "falloff", "default_light", "strict", "warn"}
    unknown = set(options) - known
    if unknown:
        raise TypeError(f"unknown option(s): {', '.join(sorted(unknown))}")
    precision = options.get("precision", "fp32")
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")


def _as_time_code(time) -> Usd.TimeCode:
    return time if isinstance(time, Usd.TimeCode) else Usd.TimeCode(float(time))


def _shade_stage(
    stage: Usd.Stage,
    time: Usd.TimeCode,
    options: dict,
    on_mesh: Callable[[], None] | None = None,
    material_cache: dict | None = None,
) -> list[MeshShading]:
    _check_options(options)
    warn = _make_warn(bool(options.get("strict", False)), options.get("warn"))
    scene = _read_scene(stage, time, options, warn, material_cache)
    precision = options.get("precision", "fp32")
    results = []
    for prim in usd_stage.iter_mesh_prims(stage, time):
        geometry = usd_stage.read_mesh(stage, prim, time, scene.xform_cache, warn=warn)
        if geometry is not None:
            mesh_materials = _read_materials(prim, time, scene, warn)
            inputs = _mesh_inputs(geometry, mesh_materials, scene)
            lights, light_paths = _mesh_lights(scene, geometry.path)
            colors = _shade_inputs(inputs, lights, scene.model, precision)
            results.append(
                MeshShading(
                    path=geometry.path,
                    colors=np.ascontiguousarray(colors[:, :3], dtype=np.float32),
                    opacity=np.ascontiguousarray(colors[:, 3], dtype=np.float32),
                    interpolation=inputs.interpolation,
                    point_count=geometry.point_count,
                    lights=light_paths,
                    two_sided=geometry.double_sided,
                    material_paths=tuple(mesh_materials.material_paths),
                    normals_source=geometry.normals_source,
                )
            )
        if on_mesh is not None:
            on_mesh()
    return results


def shade_stage(stage: Usd.Stage, time=Usd.TimeCode.Default(), **options) -> list[MeshShading]:
    """Light every visible mesh of a composed stage at one time.

    Args:
        stage: the composed stage (``Usd.Stage``).
        time: a ``Usd.TimeCode`` or a time code number.
        **options:
            camera (str | None): the viewer camera's prim path (default: the first camera).
            precision ("fp16" | "fp32" | "fp64"): the engine's precision (default "fp32").
            local_viewer (bool | None): GL_LIGHT_MODEL_LOCAL_VIEWER (None: from the file).
            separate_specular (bool | None), ambient (RGB(A) | None): override the file's.
            falloff ("gl" | "physical"): attenuation of positional lights (see usd/lights.py).
            default_light (bool): add a headlight to a stage without lights (default True).
            strict (bool): warnings become errors.
            warn (callable(str)): receives warnings (default: ``warnings.warn``).

    Returns:
        One ``MeshShading`` per shaded mesh, in stage traversal order.

    Raises:
        UsdInputError: bad input; the message names the file, the prim and the attribute.
    """
    return _shade_stage(stage, _as_time_code(time), options)


def parse_frames(text: str) -> list[float]:
    """``"START:END[:STEP]"`` -> the time codes START, START+STEP, ... up to END inclusive.

    Raises:
        ValueError: not of that form, END < START or STEP <= 0.
    """
    parts = text.split(":")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        start, end = float(parts[0]), float(parts[1])
        step = float(parts[2]) if len(parts) == 3 else 1.0
    except ValueError:
        raise ValueError(f"--frames: expected START:END[:STEP] (numbers), got {text!r}") from None
    if not all(math.isfinite(v) for v in (start, end, step)) or step <= 0.0 or end < start:
        raise ValueError(f"--frames: need finite START <= END and STEP > 0, got {text!r}")
    count = int(math.floor((end - start) / step + 1e-9)) + 1
    return [start + index * step for index in range(count)]


def default_output_path(input_path: str | os.PathLike) -> str:
    """Beside the input, its stem + ".lit.usda" (scene.usdz -> scene.lit.usda)."""
    input_path = os.fspath(input_path)
    stem = os.path.splitext(os.path.basename(input_path))[0]
    return os.path.join(os.path.dirname(input_path), stem + ".lit.usda")


def _progress_bar(total: int, unit: str, enabled: bool):
    from tqdm import tqdm

    # disable=None: tqdm shows nothing when stderr is not a terminal.
    return tqdm(total=total, unit=unit, disable=None if enabled else True, leave=False)


def shade_file(
    input: str | os.PathLike,
    output: str | os.PathLike | None = None,
    *,
    time: float | None = None,
    frames: Sequence[float] | str | None = None,
    primvar: str = "displayColor",
    flatten: bool = False,
    progress: bool = False,
    preview_material: bool = False,
    **options,
) -> ShadeSummary:
    """Shade a USD file and write the colours to a new file (the input is never modified).

    Args:
        input: the USD file.
        output: where to write (default: ``default_output_path(input)``).
        time: one time code (default: the default time), or
        frames: a list of time codes or "START:END[:STEP]"; the values become time samples
            (a mesh whose colours do not change is written once, as a default value).
        primvar: the colour primvar written (primvars:NAME; its alpha goes to the matching
            opacity primvar, see ``usd.write.opacity_primvar_name``).
        flatten: write a self-contained stage instead of a layer over the input.
        progress: show a progress bar on stderr for multi-frame or large jobs.
        preview_material: also bind, in the output only, an unlit material showing the colour
            primvar as its emissive colour (``usd.preview_material``), for usdview.
        **options: as for ``shade_stage``.

    Returns:
        A ``ShadeSummary``.

    Raises:
        UsdInputError: bad input (nothing is written).
        ValueError: bad arguments (nothing is written).
    """
    started = _clock.perf_counter()
    input_path = os.fspath(input)
    output_path = os.fspath(output) if output is not None else default_output_path(input_path)
    if time is not None and frames is not None:
        raise ValueError("time and frames are exclusive")
    if isinstance(frames, str):
        frames = parse_frames(frames)
    times = [Usd.TimeCode.Default()] if frames is None and time is None else [Usd.TimeCode(float(t)) for t in (frames or [time])]
    if not times:
        raise ValueError("frames: no time to shade")
    _check_options(options)
    usd_write.check_output_path(input_path, output_path)
    stage = usd_stage.open_stage(input_path)

    by_path: dict[str, usd_write.MeshColors] = {}
    light_paths: set[str] = set()
    vertices = 0
    prims_per_frame = sum(1 for _ in usd_stage.iter_mesh_prims(stage, times[0]))
    per_mesh_bar = len(times) == 1 and prims_per_frame > 1 and _stage_point_count(stage, times[0]) >= _LARGE_JOB_POINTS
    bar = _progress_bar(prims_per_frame if per_mesh_bar else len(times), "mesh" if per_mesh_bar else "frame", progress and (per_mesh_bar or len(times) > 1))
    options = dict(options, warn=_once_each(options.get("warn")))  # a frame range repeats the same warnings
    material_cache: dict = {}  # shared over frames: each material is mapped once per time, warned about once
    with bar:
        for time_code in times:
            results = _shade_stage(stage, time_code, options, bar.update if per_mesh_bar else None, material_cache)
            if not per_mesh_bar:
                bar.update()
            for result in results:
                entry = by_path.setdefault(result.path, usd_write.MeshColors(result.path, result.interpolation))
                if entry.interpolation != result.interpolation:
                    raise UsdInputError(
                        f"the lit values change interpolation over the frames ({entry.interpolation} -> {result.interpolation})",
                        file=input_path, prim=result.path,
                    )
                key = None if time_code.IsDefault() else time_code.GetValue()
                entry.samples[key] = (result.colors, result.opacity)
                light_paths.update(result.lights)
                vertices += result.point_count
    frame_range = None if frames is None else (times[0].GetValue(), times[-1].GetValue())
    usd_write.write_output(stage, list(by_path.values()), output_path, primvar=primvar, flatten=flatten, frames=frame_range,
                            preview_material=preview_material)
    return ShadeSummary(
        output=output_path,
        meshes=len(by_path),
        vertices=vertices // len(times),
        lights=len(light_paths),
        frames=len(times),
        seconds=_clock.perf_counter() - started,
    )


def _stage_point_count(stage: Usd.Stage, time: Usd.TimeCode) -> int:
    total = 0
    for prim in usd_stage.iter_mesh_prims(stage, time):
        points = UsdGeom.Mesh(prim).GetPointsAttr().Get(time)
        total += len(points) if points is not None else 0
    return total


# --------------------------------------------------------------------------------------
# inspect


def _light_json(path: str, light: Light) -> dict:
    return {
        "path": path,
        "position": list(light.position),
        "ambient": list(light.ambient),
        "diffuse": list(light.diffuse),
        "specular": list(light.specular),
        "spot_direction": list(light.spot_direction),
        "spot_exponent": light.spot_exponent,
        "spot_cutoff": light.spot_cutoff,
        "attenuation": list(light.attenuation),
    }


def _material_json(material: Material, path: str) -> dict:
    return {
        "path": path,
        "ambient": list(material.ambient),
        "diffuse": list(material.diffuse),
        "specular": list(material.specular),
        "emission": list(material.emission),
        "shininess": material.shininess,
    }


def _effects(inputs: _MeshInputs, lights: list[Light], model: LightModel) -> list[str]:
    """Which optional terms of the equation a mesh calls for: the engine's feature key, in words.

    Derived with ``features.feature_key`` from the same arguments the engine receives, so a
    term listed here is a term the engine's kernel computes (zero products are left out).
    """
    key = feature_key(
        lights, inputs.material, model, has_material_index=inputs.material_index is not None,
        has_vertex_color=inputs.vertex_color is not None,
    )
    effects = ["two-sided"] if inputs.back_facing is not None else []
    named = {
        "emission": key.emission,
        "scene ambient": key.global_ambient,
        "per-face materials": key.indexed_material,
        "vertex colour": key.vertex_color,
        "light ambient": any(bits.ambient for bits in key.lights),
        "diffuse": any(bits.diffuse for bits in key.lights),
        "specular": key.any_specular,
        "spot": any(bits.spot for bits in key.lights),
        "attenuation": any(bits.attenuation for bits in key.lights),
        "local viewer": key.local_viewer,
        "separate specular": key.separate_specular,
    }
    return effects + [name for name, wanted in named.items() if wanted]


def inspect_stage(stage: Usd.Stage, time=Usd.TimeCode.Default(), **options) -> dict:
    """The stage as GL sees it, in world space: viewer, light model, lights and meshes.

    Takes the options of ``shade_stage`` (precision is ignored). The result is the stable
    JSON of ``warp-light inspect --json`` (docs/usd-to-gl.md): a mesh's "material" is one
    material, or a list of one per GeomSubset material when GeomSubsets bind several.
    """
    _check_options(options)
    time = _as_time_code(time)
    warn = _make_warn(bool(options.get("strict", False)), options.get("warn"))
    scene = _read_scene(stage, time, options, warn)
    lights = [_light_json(light.path, light.light) for light in scene.scene_lights]
    if scene.default_light is not None:
        lights.append(_light_json(DEFAULT_LIGHT_PATH, scene.default_light))
    meshes = []
    for prim in usd_stage.iter_mesh_prims(stage, time):
        geometry = usd_stage.read_mesh(stage, prim, time, scene.xform_cache, warn=warn)
        if geometry is None:
            continue
        mesh_materials = _read_materials(prim, time, scene, warn)
        inputs = _mesh_inputs(geometry, mesh_materials, scene)
        mesh_lights, light_paths = _mesh_lights(scene, geometry.path)
        paths = list(mesh_materials.material_paths) + [""] * len(mesh_materials.materials)
        described = [_material_json(m, p) for m, p in zip(mesh_materials.materials, paths)]
        meshes.append(
            {
                "path": geometry.path,
                "vertices": geometry.point_count,
                "interpolation": inputs.interpolation,
                "two_sided": geometry.double_sided,
                "material": described if len(described) > 1 else described[0],
                "lights": list(light_paths),
                "normals": geometry.normals_source,
                "effects": _effects(inputs, mesh_lights, scene.model),
            }
        )
    return {
        "viewer": {
            "position": list(scene.viewer.position),
            "direction": list(scene.viewer.direction),
            "local_viewer": scene.model.local_viewer,
            "camera": scene.viewer.camera,
        },
        "model": {"ambient": list(scene.model.ambient), "separate_specular": scene.model.separate_specular},
        "lights": lights,
        "meshes": meshes,
    }
