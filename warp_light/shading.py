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

Specialization (docs/specialization.md; ``specialize=False`` turns all of it off, for
comparisons: the same colours bit for bit, except that a batch's own rebasing origin rounds
float32 positions differently, within the engine's fp32 tolerance of 1e-5):

* Culling: each mesh's lights are culled exactly (``culling.cull_lights``: light linking,
  black, outside the spot cone, behind every face) before any kernel runs; its feature key is
  that of the lights kept.
* Batching: the sides of meshes (one job each; two-sided meshes have a front and a back job)
  that share a feature key (but for the material index) and the same lights and light model are
  shaded in one engine call, their materials merged into one list selected per vertex. Not in
  fp16, where a batch's larger extent would coarsen half's rounding of the positions.
* Frames (``shade_file(frames=...)``): a mesh whose prim, GeomSubsets, ancestors and bound
  materials have no attribute that ``ValueMightBeTimeVarying`` is read once; lights and the
  viewer are read once when no light or camera (or their ancestors) varies. Such a mesh is shaded
  again only when its kept lights, the light model or (for specular or two-sided meshes) the
  viewer changed; otherwise its colours are reused, and ``usd.write`` writes them once, as a
  default value.
"""

from __future__ import annotations

import functools
import math
import os
import time as _clock
import warnings
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np
from pxr import Usd, UsdGeom, UsdLux

from .approx import RSQRT_RELATIVE_ERROR, as_approx
from .culling import CullResult, MeshBounds, cull_lights, precision_epsilons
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

#: The most time codes a frame range may hold.
MAX_FRAMES = 1_000_000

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
    engine_calls: int = 0
    mesh_shadings: int = 0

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
    """A ValueError/TypeError of a mapping module as a UsdInputError that names the file (and
    the prim, unless the message starts with it already)."""
    if isinstance(error, UsdInputError):
        return error
    message = str(error)
    if prim is not None and message.startswith((prim + ":", prim + ".")):
        prim = None
    return UsdInputError(message, file=file, prim=prim)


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


def _shade_arrays(positions, normals, lights, material, model, *, back, precision, material_index, vertex_color, specialize=True, approx=None) -> np.ndarray:
    """The one place that calls the engine (tests count engine calls by wrapping it)."""
    return engine_shade(
        positions, normals, lights, material, model, back=back, precision=precision,
        material_index=material_index, vertex_color=vertex_color, specialize=specialize, approx=approx,
    )


# --------------------------------------------------------------------------------------
# Specialization: culling, feature keys, batching (docs/specialization.md)


@dataclass
class _Job:
    """One side of one mesh as one engine call would shade it."""

    mesh: int  # index of the mesh in the frame's list
    path: str  # the mesh prim's path (engine errors name it)
    rows: np.ndarray | None  # (N,) bool: the mesh's output rows; None: all of them
    positions: np.ndarray
    normals: np.ndarray
    materials: tuple
    material_index: np.ndarray | None
    vertex_color: np.ndarray | None
    back: bool
    model: LightModel
    lights: tuple
    key: object  # features.FeatureKey


@dataclass
class _MeshPlan:
    """A mesh's inputs, its culled lights and its jobs at one time."""

    geometry: usd_stage.MeshGeometry
    mesh_materials: object
    inputs: _MeshInputs
    light_paths: tuple[str, ...]  # the lights light linking lets reach it
    candidates: list  # (path, Light, reaches) of every light of the scene
    bounds: MeshBounds | None  # None when not specializing (no culling)
    cull: CullResult | None = None
    jobs: list = field(default_factory=list)

    @property
    def kept_paths(self) -> tuple[str, ...]:
        if self.cull is None:
            return self.light_paths
        return tuple(self.candidates[i][0] for i in self.cull.kept_indices)


def _candidates(scene: _Scene, mesh_path: str) -> list:
    if scene.default_light is not None:
        return [(DEFAULT_LIGHT_PATH, scene.default_light, True)]
    return [(light.path, light.light, usd_lights.light_reaches(light, mesh_path)) for light in scene.scene_lights]


def _mesh_bounds(inputs: _MeshInputs) -> MeshBounds:
    return MeshBounds.from_arrays(inputs.positions, inputs.normals, inputs.back_facing)


def _material_tuple(inputs: _MeshInputs) -> tuple:
    return tuple(inputs.material) if isinstance(inputs.material, list) else (inputs.material,)


def _plan_jobs(
    plan: _MeshPlan, mesh: int, model: LightModel, precision: str, specialize: bool, position_error: float,
    length_error: float = 0.0, approx=None,
) -> None:
    """Cull the mesh's lights (when specializing) and split it into jobs, one per side."""
    inputs = plan.inputs
    materials = _material_tuple(inputs)
    lights = [light for _, light, _ in plan.candidates]
    reaches = [reaches for _, _, reaches in plan.candidates]
    if specialize:
        plan.cull = cull_lights(
            plan.bounds, lights, materials, has_vertex_color=inputs.vertex_color is not None, reaches=reaches,
            precision=precision, position_error=position_error, length_error=length_error,
        )
        kept = plan.cull.kept
    else:  # everything enabled: light linking still decides (it is semantics, not culling)
        kept = tuple(light for light, reach in zip(lights, reaches) if reach)
    sides = [(False, None)] if inputs.back_facing is None else [(False, ~inputs.back_facing), (True, inputs.back_facing)]
    side_model = model  # two-sided lighting is the back flag per call; the engine ignores model.two_side
    for back, rows in sides:
        if rows is not None and not rows.any():
            continue
        def take(array):
            return None if array is None or rows is None else array[rows]
        job = _Job(
            mesh=mesh, path=plan.geometry.path, rows=rows,
            positions=inputs.positions if rows is None else inputs.positions[rows],
            normals=inputs.normals if rows is None else inputs.normals[rows],
            materials=materials,
            material_index=inputs.material_index if rows is None else take(inputs.material_index),
            vertex_color=inputs.vertex_color if rows is None else take(inputs.vertex_color),
            back=back, model=side_model, lights=kept, key=None,
        )
        job.key = _job_key(
            kept, materials, side_model, back, job.material_index is not None, job.vertex_color is not None, precision, specialize,
            approx,
        )
        plan.jobs.append(job)


@functools.lru_cache(maxsize=1024)
def _job_key(lights, materials, model, back, has_material_index, has_vertex_color, precision, specialize, approx=None):
    """features.feature_key of a job (the key its engine call compiles), cached (many meshes share their inputs)."""
    return feature_key(
        lights, materials if len(materials) > 1 else materials[0], model, back=back,
        has_material_index=has_material_index, has_vertex_color=has_vertex_color, precision=precision, specialize=specialize,
        approx=approx,
    )


def _batch_key(job: _Job):
    """Jobs with equal batch keys run in one engine call: the same kernel but for the
    material index (a batch of several materials selects them per vertex) and the same lights."""
    return (replace(job.key, indexed_material=False), job.lights, job.model)


class _JobFailed(Exception):
    """The engine refused one job's arrays (a ValueError/TypeError naming its argument)."""

    def __init__(self, job: _Job, error: Exception):
        super().__init__(str(error))
        self.job, self.error = job, error


#: The USD attribute behind each engine argument, for the messages of engine errors.
_ENGINE_ARGUMENT_SOURCES = {"positions": "points (in world space)", "vertex_color": "primvars:displayColor"}


def _engine_input_error(failure: _JobFailed, file: str) -> UsdInputError:
    """An engine error as bad input naming the file, the mesh and (where one maps) the attribute."""
    message = " ".join(str(failure.error).split())
    argument = message.split("[", 1)[0].split(" ", 1)[0]
    return UsdInputError(message, file=file, prim=failure.job.path, attribute=_ENGINE_ARGUMENT_SOURCES.get(argument))


def _run_batch(jobs: list[_Job], precision: str, specialize: bool, approx=None) -> list[np.ndarray]:
    """Shade jobs in one engine call (concatenated, materials merged); (N_j, 4) colours per job.

    When the engine refuses a batch (e.g. its extent is beyond the precision's range), each job
    runs alone; the one it refuses raises _JobFailed.
    """
    first = jobs[0]
    if len(jobs) == 1:
        material = list(first.materials) if first.material_index is not None else first.materials[0]
        try:
            return [
                _shade_arrays(
                    first.positions, first.normals, list(first.lights), material, first.model, back=first.back,
                    precision=precision, material_index=first.material_index, vertex_color=first.vertex_color,
                    specialize=specialize, approx=approx,
                )
            ]
        except (ValueError, TypeError) as error:
            raise _JobFailed(first, error) from None
    try:
        return _run_merged(jobs, precision, specialize, approx)
    except (ValueError, TypeError):
        return [colors for job in jobs for colors in _run_batch([job], precision, specialize, approx)]


def _run_merged(jobs: list[_Job], precision: str, specialize: bool, approx=None) -> list[np.ndarray]:
    """Several jobs in one engine call, their materials merged into one list selected per vertex."""
    first = jobs[0]
    merged: list[Material] = []
    slot: dict[Material, int] = {}
    indices = []
    for job in jobs:
        remap = np.array([slot.setdefault(m, len(slot)) for m in job.materials], dtype=np.int64)
        indices.append(remap[job.material_index] if job.material_index is not None else np.full(job.positions.shape[0], remap[0]))
    merged = list(slot)
    vertex_color = None
    if first.vertex_color is not None:
        vertex_color = np.concatenate([_as_rgba_rows(job.vertex_color) for job in jobs])
    colors = _shade_arrays(
        np.concatenate([job.positions for job in jobs]), np.concatenate([job.normals for job in jobs]),
        list(first.lights), merged if len(merged) > 1 else merged[0], first.model, back=first.back, precision=precision,
        material_index=np.concatenate(indices) if len(merged) > 1 else None, vertex_color=vertex_color,
        specialize=specialize, approx=approx,
    )
    ends = np.cumsum([job.positions.shape[0] for job in jobs])
    return np.split(colors, ends[:-1])


def _as_rgba_rows(colors: np.ndarray) -> np.ndarray:
    if colors.shape[1] == 4:
        return colors
    return np.concatenate([colors, np.ones((colors.shape[0], 1), dtype=colors.dtype)], axis=1)


def _scene_position_error(plans: list[_MeshPlan], precision: str, batching: bool) -> float | None:
    """The rounding of positions culling must allow for: the diagonal of everything that may
    share an engine call (all meshes when batching; None: each mesh's own, culling's default)."""
    if not batching or not plans or plans[0].bounds is None:
        return None
    low = np.min([plan.bounds.low for plan in plans], axis=0)
    high = np.max([plan.bounds.high for plan in plans], axis=0)
    scalar_epsilon, wide_epsilon = precision_epsilons(precision)
    with np.errstate(over="ignore", invalid="ignore"):
        diagonal = high - low
        length = float(np.sqrt(np.dot(diagonal, diagonal)))
    if not np.isfinite(length):  # beyond float64: the length of the quartered diagonal, scaled back (may be Inf)
        quarter = np.ldexp(high, -2) - np.ldexp(low, -2)
        largest = float(np.abs(quarter).max())
        length = 4.0 * largest * float(np.sqrt(np.dot(quarter / largest, quarter / largest)))
    return length * 2.0 * (scalar_epsilon + wide_epsilon)


def _shade_jobs(jobs: list[_Job], precision: str, specialize: bool, batching: bool, counter: dict, approx=None) -> list[np.ndarray]:
    """Colours per job; jobs sharing a batch key are shaded in one engine call."""
    groups: dict = {}
    for position, job in enumerate(jobs):
        group_key = _batch_key(job) if batching else position
        groups.setdefault(group_key, []).append(position)
    colors: list = [None] * len(jobs)
    for members in groups.values():
        counter["engine_calls"] = counter.get("engine_calls", 0) + 1
        for position, result in zip(members, _run_batch([jobs[m] for m in members], precision, specialize, approx)):
            colors[position] = result
    return colors


# --------------------------------------------------------------------------------------
# Time dependence (frame ranges)


class _TimeDependence:
    """Which inputs can change over time: attribute ValueMightBeTimeVarying on a prim, its
    ancestors (transforms, visibility) and what it depends on. Conservative: any varying
    attribute counts, whatever it is."""

    def __init__(self, stage: Usd.Stage):
        self.stage = stage
        self._prims: dict[str, bool] = {}
        self._chains: dict[str, bool] = {}
        self._subtrees: dict[str, bool] = {}

    def _own(self, prim: Usd.Prim) -> bool:
        path = str(prim.GetPath())
        if path not in self._prims:
            self._prims[path] = any(attribute.ValueMightBeTimeVarying() for attribute in prim.GetAttributes())
        return self._prims[path]

    def with_ancestors(self, prim: Usd.Prim) -> bool:
        """The prim's own attributes, or an ancestor's (xformOps, visibility), may vary."""
        path = str(prim.GetPath())
        if path not in self._chains:
            parent = prim.GetParent()
            self._chains[path] = self._own(prim) or (bool(parent) and not parent.IsPseudoRoot() and self.with_ancestors(parent))
        return self._chains[path]

    def subtree(self, path: str) -> bool:
        """Some prim at or under ``path`` (a Material network) has a varying attribute."""
        if path not in self._subtrees:
            prim = self.stage.GetPrimAtPath(path) if path else None
            self._subtrees[path] = bool(prim) and any(self._own(p) for p in Usd.PrimRange(prim, Usd.TraverseInstanceProxies()))
        return self._subtrees[path]

    def mesh(self, prim: Usd.Prim, material_paths) -> bool:
        """Points, normals, topology, primvars, GeomSubsets, transform or a bound material may vary."""
        return (
            self.with_ancestors(prim)
            or any(self._own(child) for child in prim.GetChildren())
            or any(self.subtree(path) for path in material_paths)
        )

    def of_type(self, test) -> bool:
        traversal = Usd.PrimRange.Stage(self.stage, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))
        return any(self.with_ancestors(prim) for prim in traversal if test(prim))

    def lights(self) -> bool:
        return self.of_type(lambda prim: prim.HasAPI(UsdLux.LightAPI))

    def cameras(self) -> bool:
        return self.of_type(lambda prim: prim.IsA(UsdGeom.Camera))


@dataclass
class _Cached:
    """A static mesh's inputs, read once."""

    geometry: usd_stage.MeshGeometry
    mesh_materials: object
    inputs: _MeshInputs
    bounds: MeshBounds | None
    viewer: usd_stage.Viewer  # the viewer the inputs were made for (two-sided facing)


class _StageShader:
    """Shades a stage at one or more times, reusing what does not change between them.

    Args:
        stage: the composed stage.
        options: the shade_stage options (``specialize=False`` turns off culling,
            specialized kernels, batching and reuse: the comparison path).
        frames: the number of times that will be shaded (reuse only pays for several).
    """

    def __init__(self, stage: Usd.Stage, options: dict, frames: int = 1):
        self.stage = stage
        self.options = options
        self.precision = options.get("precision", "fp32")
        self.specialize = bool(options.get("specialize", True))
        self.approx = as_approx(options.get("approx"))  # warp_light.approx; passed to every engine call
        if self.approx.half_storage:
            self.precision = "fp16"  # what half storage is (and culling and batching must know it)
        # approximate normalizations (rsqrt) scale directions: culling's spot test allows for it
        self._length_error = 4.0 * RSQRT_RELATIVE_ERROR if self.approx.rsqrt else 0.0
        # fp16 keeps one call per mesh: a batch's larger extent would coarsen half's rounding
        self.batching = self.specialize and self.precision != "fp16"
        self.reuse = self.specialize and frames > 1
        self.warn = _make_warn(bool(options.get("strict", False)), options.get("warn"))
        self.material_cache: dict = {}
        self.counter: dict = {"engine_calls": 0, "mesh_shadings": 0, "reused": 0, "mesh_reads": 0}
        self.dependence = _TimeDependence(stage) if self.reuse else None
        self._lights_vary = self.dependence.lights() if self.reuse else True
        self._cameras_vary = self.dependence.cameras() if self.reuse else True
        self._scene: _Scene | None = None
        self._cache: dict[str, _Cached] = {}
        self._static: dict[str, bool] = {}
        self._previous: dict[str, tuple] = {}

    def scene(self, time: Usd.TimeCode) -> _Scene:
        """The scene inputs at ``time``; lights and viewer are read again only if they may vary."""
        if self._scene is None or self._lights_vary or self._cameras_vary:
            self._scene = _read_scene(self.stage, time, self.options, self.warn, self.material_cache)
        else:
            self._scene.xform_cache = UsdGeom.XformCache(time)
        return self._scene

    def _read(self, prim: Usd.Prim, time: Usd.TimeCode, scene: _Scene):
        """(geometry, materials, inputs, bounds) of a mesh, or None for a skipped mesh."""
        path = str(prim.GetPath())
        cached = self._cache.get(path)
        if cached is not None:
            if cached.inputs.back_facing is not None and cached.viewer != scene.viewer:
                cached.inputs = _mesh_inputs(cached.geometry, cached.mesh_materials, scene)  # facing follows the viewer
                cached.bounds, cached.viewer = _mesh_bounds(cached.inputs) if self.specialize else None, scene.viewer
            return cached
        self.counter["mesh_reads"] += 1
        geometry = usd_stage.read_mesh(self.stage, prim, time, scene.xform_cache, warn=self.warn)
        if geometry is None:
            return None
        mesh_materials = _read_materials(prim, time, scene, self.warn)
        inputs = _mesh_inputs(geometry, mesh_materials, scene)
        entry = _Cached(geometry, mesh_materials, inputs, _mesh_bounds(inputs) if self.specialize else None, scene.viewer)
        if self.reuse:
            static = self._static.get(path)
            if static is None:
                static = self._static[path] = not self.dependence.mesh(prim, mesh_materials.material_paths)
            if static:
                self._cache[path] = entry
        return entry

    def plans(self, time: Usd.TimeCode, on_mesh: Callable[[], None] | None = None) -> tuple[_Scene, list[_MeshPlan]]:
        """Every mesh's plan at ``time`` (inputs read, lights culled, jobs made)."""
        scene = self.scene(time)
        plans = []
        for prim in usd_stage.iter_mesh_prims(self.stage, time):
            entry = self._read(prim, time, scene)
            if entry is not None:
                geometry = entry.geometry
                candidates = _candidates(scene, geometry.path)
                plans.append(
                    _MeshPlan(
                        geometry, entry.mesh_materials, entry.inputs,
                        tuple(path for path, _, reaches in candidates if reaches), candidates, entry.bounds,
                    )
                )
            if on_mesh is not None:
                on_mesh()
        position_error = _scene_position_error(plans, self.precision, self.batching)
        for index, plan in enumerate(plans):
            _plan_jobs(plan, index, scene.model, self.precision, self.specialize, position_error, self._length_error, self.approx)
        return scene, plans

    def _signature(self, plan: _MeshPlan, scene: _Scene):
        """What a static mesh's colours depend on besides its geometry and materials."""
        needs_viewer = plan.inputs.back_facing is not None or any(job.key.any_specular for job in plan.jobs)
        model = scene.model if needs_viewer else scene.model.replace(viewer_position=(0.0, 0.0, 0.0), viewer_direction=(0.0, 0.0, 1.0))
        return (tuple(job.lights for job in plan.jobs), model, scene.viewer if needs_viewer else None)

    def shade(self, time: Usd.TimeCode, on_mesh: Callable[[], None] | None = None) -> list[MeshShading]:
        """Every mesh's colours at ``time``; static meshes whose inputs did not change are reused."""
        scene, plans = self.plans(time, on_mesh)
        results: list = [None] * len(plans)
        jobs = []
        for index, plan in enumerate(plans):
            path = plan.geometry.path
            signature = self._signature(plan, scene) if self.reuse and path in self._cache else None
            previous = self._previous.get(path)
            if signature is not None and previous is not None and previous[0] == signature:
                results[index] = previous[1]
                self.counter["reused"] += 1
                continue
            jobs.extend(plan.jobs)
        try:
            colors_per_job = _shade_jobs(jobs, self.precision, self.specialize, self.batching, self.counter, self.approx)
        except _JobFailed as failure:
            raise _engine_input_error(failure, scene.file) from None
        colors_per_mesh: dict[int, np.ndarray] = {}
        for job, colors in zip(jobs, colors_per_job):
            plan = plans[job.mesh]
            if job.rows is None:
                colors_per_mesh[job.mesh] = colors
            else:
                target = colors_per_mesh.setdefault(job.mesh, np.zeros((plan.inputs.positions.shape[0], 4), dtype=np.float32))
                target[job.rows] = colors
        for index, colors in colors_per_mesh.items():
            plan = plans[index]
            self.counter["mesh_shadings"] += 1
            results[index] = MeshShading(
                path=plan.geometry.path,
                colors=np.ascontiguousarray(colors[:, :3], dtype=np.float32),
                opacity=np.ascontiguousarray(colors[:, 3], dtype=np.float32),
                interpolation=plan.inputs.interpolation,
                point_count=plan.geometry.point_count,
                lights=plan.light_paths,
                two_sided=plan.geometry.double_sided,
                material_paths=tuple(plan.mesh_materials.material_paths),
                normals_source=plan.geometry.normals_source,
            )
            if self.reuse and plan.geometry.path in self._cache:
                self._previous[plan.geometry.path] = (self._signature(plan, scene), results[index])
        for index, plan in enumerate(plans):
            if results[index] is None:  # a mesh with no rows to shade
                results[index] = MeshShading(
                    path=plan.geometry.path, colors=np.zeros((0, 3), np.float32), opacity=np.zeros(0, np.float32),
                    interpolation=plan.inputs.interpolation, point_count=plan.geometry.point_count, lights=plan.light_paths,
                    two_sided=plan.geometry.double_sided, material_paths=tuple(plan.mesh_materials.material_paths),
                    normals_source=plan.geometry.normals_source,
                )
        return results


# --------------------------------------------------------------------------------------
# The public API


def _check_options(options: dict) -> None:
    known = {
        "camera", "precision", "local_viewer", "separate_specular", "ambient", "falloff", "default_light", "strict", "warn",
        "specialize", "approx",
    }
    unknown = set(options) - known
    if unknown:
        raise TypeError(f"unknown option(s): {', '.join(sorted(unknown))}")
    precision = options.get("precision", "fp32")
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    as_approx(options.get("approx"))  # ValueError naming a bad approximation


def _as_time_code(time) -> Usd.TimeCode:
    return time if isinstance(time, Usd.TimeCode) else Usd.TimeCode(float(time))


def _shade_stage(stage: Usd.Stage, time: Usd.TimeCode, options: dict) -> list[MeshShading]:
    _check_options(options)
    return _StageShader(stage, options).shade(time)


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
            specialize (bool): True (default): exact light culling per mesh, kernels with only
                the terms each mesh needs, meshes sharing a kernel and lights batched into one
                engine call, and over frames unchanged meshes shaded once. False: the
                "everything enabled" comparison path (no culling, every term compiled in,
                one engine call per mesh side, every frame recomputed); same colours.
            approx (str | None): approximations, "NAME[,NAME]" (warp_light.approx); None: exact.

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
    span = (end - start) / step  # Inf when END - START overflows
    if not span < MAX_FRAMES:
        raise ValueError(f"--frames: more than {MAX_FRAMES} time codes in {text!r}")
    count = int(math.floor(span + 1e-9)) + 1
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
    # one shader over the frames: its material cache maps each material once per time (warned
    # about once), and what does not vary over the frames is read and shaded once
    shader = _StageShader(stage, options, frames=len(times))
    with bar:
        for time_code in times:
            results = shader.shade(time_code, bar.update if per_mesh_bar else None)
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
                            preview_material=preview_material, warn=options["warn"])
    return ShadeSummary(
        output=output_path,
        meshes=len(by_path),
        vertices=vertices // len(times),
        lights=len(light_paths),
        frames=len(times),
        seconds=_clock.perf_counter() - started,
        engine_calls=shader.counter["engine_calls"],
        mesh_shadings=shader.counter["mesh_shadings"],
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


def _key_terms(key, two_sided: bool) -> dict:
    """What a feature key compiles in (True) and leaves out (False), by name."""
    lights = key.lights
    if key.vertex_color:
        material = "vertex colour"
    elif key.indexed_material:
        material = "indexed"
    else:
        material = "constant"
    return {
        "emission": key.emission,
        "global_ambient": key.global_ambient,
        "light_ambient": any(bits.ambient for bits in lights),
        "diffuse": any(bits.diffuse for bits in lights),
        "specular": key.any_specular,
        "attenuation": any(bits.attenuation for bits in lights),
        "spot": any(bits.spot for bits in lights),
        "directional": any(bits.directional for bits in lights),
        "positional": any(bits.positional for bits in lights),
        "local_viewer": key.local_viewer,
        "separate_specular": key.separate_specular,
        "two_sided": two_sided,
        "back": key.back,
        "material": material,
        "light_loop": key.light_loop,
    }


def _specialization_json(plan: _MeshPlan) -> dict:
    dropped = [] if plan.cull is None else [
        {"path": plan.candidates[index][0], "reason": reason} for index, reason in plan.cull.dropped
    ]
    return {
        "feature_keys": [
            {
                "side": "back" if job.back else "front",
                "key": job.key.tag,
                "light_count": len(job.lights),
                "terms": _key_terms(job.key, plan.inputs.back_facing is not None),
            }
            for job in plan.jobs
        ],
        "lights_kept": list(plan.kept_paths),
        "lights_dropped": dropped,
    }


def _kernels_json(plans: list[_MeshPlan], batching: bool) -> dict:
    """The distinct kernels the scene runs (batches: one per batch key) and their cache status."""
    from .kernel_cache import kernel_status  # imports warp

    needed: dict = {}
    groups: dict = {}
    for plan in plans:
        for job in plan.jobs:
            groups.setdefault(_batch_key(job) if batching else id(job), []).append((plan, job))
    for members in groups.values():
        materials = {m for _, job in members for m in job.materials}
        key = members[0][1].key
        if len(members) > 1:
            key = replace(key, indexed_material=len(materials) > 1)
        entry = needed.setdefault(key, {"meshes": set(), "calls": 0})
        entry["meshes"].update(plan.geometry.path for plan, _ in members)
        entry["calls"] += 1
    kernels = []
    for key, entry in needed.items():
        status = kernel_status(key)
        kernels.append(
            {"key": key.tag, "module": status.module, "cached": status.cached, "meshes": len(entry["meshes"]), "engine_calls": entry["calls"]}
        )
    return {
        "count": len(kernels),
        "cached": sum(1 for kernel in kernels if kernel["cached"]),
        "engine_calls": sum(kernel["engine_calls"] for kernel in kernels),
        "cache_dir": os.path.dirname(kernel_status(next(iter(needed))).directory) if needed else None,
        "list": kernels,
    }


def inspect_stage(stage: Usd.Stage, time=Usd.TimeCode.Default(), **options) -> dict:
    """The stage as GL sees it, in world space: viewer, light model, lights and meshes.

    Takes the options of ``shade_stage``. The result is the stable JSON of ``warp-light
    inspect --json`` (docs/usd-to-gl.md): a mesh's "material" is one material, or a list of
    one per GeomSubset material when GeomSubsets bind several. The specialization
    (docs/specialization.md) is in extra keys: per mesh "specialization" (its feature key per
    side shaded, with the terms on and off, the lights kept and each dropped light's reason),
    and at the top "kernels" (the distinct kernels the scene needs, in ``precision``, and
    whether each is in Warp's kernel cache already).
    """
    _check_options(options)
    time = _as_time_code(time)
    shader = _StageShader(stage, options)
    scene, plans = shader.plans(time)
    lights = [_light_json(light.path, light.light) for light in scene.scene_lights]
    if scene.default_light is not None:
        lights.append(_light_json(DEFAULT_LIGHT_PATH, scene.default_light))
    meshes = []
    for plan in plans:
        geometry, mesh_materials, inputs = plan.geometry, plan.mesh_materials, plan.inputs
        mesh_lights = [light for _, light, reaches in plan.candidates if reaches]
        paths = list(mesh_materials.material_paths) + [""] * len(mesh_materials.materials)
        described = [_material_json(m, p) for m, p in zip(mesh_materials.materials, paths)]
        meshes.append(
            {
                "path": geometry.path,
                "vertices": geometry.point_count,
                "interpolation": inputs.interpolation,
                "two_sided": geometry.double_sided,
                "material": described if len(described) > 1 else described[0],
                "lights": list(plan.light_paths),
                "normals": geometry.normals_source,
                "effects": _effects(inputs, mesh_lights, scene.model),
                "specialization": _specialization_json(plan),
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
        "precision": shader.precision,
        "kernels": _kernels_json(plans, shader.batching),
    }
