"""Reading a stage at one time: the scene-wide inputs, and one mesh's inputs.

The choices (docs/usd-to-gl.md, "Viewer", "Light-model settings", "Lights"):

* Light model: ambient = ``customLayerData["warpLight"]["ambient"]``, else the DomeLights'
  sum, else GL's (0.2, 0.2, 0.2, 1); local viewer and separate specular from
  ``customLayerData["warpLight"]``, else GL's defaults (off); explicit options override both.
  The viewer (``usd.stage.find_viewer``) gives ``viewer_position`` / ``viewer_direction``.
* Lights: each mesh gets the lights whose light link includes it. A stage with no UsdLux
  light at all (DomeLights count) gets ``usd.lights.default_headlight`` with a warning, unless
  ``default_light=False``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from pxr import Usd, UsdGeom

from ..culling import DeferredBounds
from ..model import Light, LightModel
from ..usd import lights as usd_lights
from ..usd import materials as usd_materials
from ..usd import stage as usd_stage
from ..usd.mesh_inputs import MeshInputs, mesh_inputs
from ..usd.stage import UsdInputError
from ..usd.vertex_material import with_vertex_material
from .options import ShadeOptions, Warn

__all__ = ["DEFAULT_LIGHT_PATH", "Scene", "MeshRead", "read_scene", "read_mesh", "light_candidates", "as_input_error"]

#: The path reported for the default headlight of a stage without lights.
DEFAULT_LIGHT_PATH = "<default headlight>"

#: GL's scene ambient (table 2.10), used when the stage sets none.
GL_SCENE_AMBIENT = (0.2, 0.2, 0.2, 1.0)


@dataclass
class Scene:
    """The inputs shared by every mesh at one time.

    Attributes:
        file: the stage's file (for messages).
        viewer: the viewer (camera or GL's default eye).
        model: the GL light model, viewer included.
        scene_lights: the stage's lights (``usd.lights.SceneLight``), DomeLights excluded.
        default_light: the headlight of a stage without lights, or None.
        xform_cache: the transform cache at this time.
        material_cache: shared by every mesh (and frame): each Material is mapped once per time.
        light_prims: the stage's prims with UsdLux's LightAPI (``usd.lights.light_prims``).
    """

    file: str
    viewer: usd_stage.Viewer
    model: LightModel
    scene_lights: list
    default_light: Light | None
    xform_cache: UsdGeom.XformCache
    material_cache: dict = field(default_factory=dict)
    light_prims: list | None = None


@dataclass
class MeshRead:
    """One mesh as read at one time: geometry, materials, the engine's inputs, culling's bounds.

    Attributes:
        bounds: culling's view of the mesh (None when not specializing).
        viewer: the viewer the inputs were made for (two-sided facing depends on it).
    """

    geometry: usd_stage.MeshGeometry
    mesh_materials: usd_materials.MeshMaterials
    inputs: MeshInputs
    bounds: DeferredBounds | None
    viewer: usd_stage.Viewer

    def follow_viewer(self, scene: Scene, specialize: bool) -> None:
        """Re-decide a two-sided mesh's facing for the scene's viewer, if it moved."""
        if self.inputs.back_facing is not None and self.viewer != scene.viewer:
            self.inputs = mesh_inputs(self.geometry, self.mesh_materials, scene.viewer, scene.file)
            self.bounds = _bounds(self.inputs, self.geometry) if specialize else None
            self.viewer = scene.viewer


def as_input_error(error: Exception, file: str, prim: str | None = None) -> UsdInputError:
    """A ValueError/TypeError of a mapping module as a UsdInputError that names the file (and
    the prim, unless the message starts with it already)."""
    if isinstance(error, UsdInputError):
        return error
    message = str(error)
    if prim is not None and message.startswith((prim + ":", prim + ".")):
        prim = None
    return UsdInputError(message, file=file, prim=prim)


def read_scene(stage: Usd.Stage, time: Usd.TimeCode, options: ShadeOptions, warn: Warn, material_cache: dict | None = None,
               previous: Scene | None = None, static: Callable[[Usd.Prim], bool] | None = None,
               viewer: usd_stage.Viewer | None = None) -> Scene:
    """The viewer, light model and lights at ``time``.

    Args:
        previous, static: over frames, the scene at an earlier time, and a test of whether
            nothing of a prim (its attributes, its ancestors') can vary: its lights whose prims
            are static are taken as they are, the others read again.
        viewer: the viewer, when it is known not to vary (else it is found at ``time``).

    Raises:
        UsdInputError: a bad camera, light or light-model setting.
    """
    file = usd_stage.stage_file(stage)
    xform_cache = UsdGeom.XformCache(time)
    if viewer is None:
        viewer = usd_stage.find_viewer(stage, time, xform_cache, options.camera, warn=options.note_sink())
    kept = {} if previous is None or static is None else {light.path: light for light in previous.scene_lights}

    def static_light(prim: Usd.Prim) -> usd_lights.SceneLight | None:
        light = kept.get(str(prim.GetPath()))
        return light if light is not None and static(prim) else None

    try:
        settings = dict(usd_materials.read_light_model_settings(stage, warn=warn) or {})
        falloff = options.falloff or settings.get("falloff")  # the option, else the layer's, else per light
        # one traversal for both (over frames, the previous scene's: activation cannot vary)
        light_prims = previous.light_prims if previous is not None and previous.light_prims is not None else usd_lights.light_prims(stage)
        scene_lights = usd_lights.read_lights(stage, time, xform_cache, falloff=falloff, warn=warn, prims=light_prims,
                                              previous=static_light if kept else None)
        dome_ambient = usd_lights.read_scene_ambient(stage, time, warn=warn, prims=light_prims)
    except (ValueError, TypeError) as error:
        raise as_input_error(error, file) from None

    def choose(name, *fallbacks):
        for value in (getattr(options, name), settings.get(name), *fallbacks):
            if value is not None:
                return value
        return None

    model = LightModel(
        ambient=choose("ambient", dome_ambient, GL_SCENE_AMBIENT),
        local_viewer=bool(choose("local_viewer", False)),
        separate_specular=bool(choose("separate_specular", False)),
        viewer_position=viewer.position,
        viewer_direction=viewer.direction,
    )
    default_light = None
    if not scene_lights and dome_ambient is None and options.default_light:
        warn(f"{file}: the stage has no lights; using a default headlight from the viewer (--no-default-light turns it off)")
        default_light = usd_lights.default_headlight(viewer.direction)
    return Scene(file, viewer, model, scene_lights, default_light, xform_cache, {} if material_cache is None else material_cache,
                 light_prims)


def _bounds(inputs: MeshInputs, geometry: usd_stage.MeshGeometry) -> DeferredBounds:
    # computed as far as culling needs them (a light that lights the mesh needs no normal
    # bounds); normals that are unit or zero already (MeshGeometry.unit_normals) need no
    # normalized copy for them; the box of the points as read, when exact, when the rows are the points
    box = geometry.world_box if inputs.positions is geometry.points else None
    return DeferredBounds(inputs.positions, inputs.normals, inputs.back_facing, unit_normals=geometry.unit_normals, box=box)


def read_mesh(stage: Usd.Stage, prim: Usd.Prim, time: Usd.TimeCode, scene: Scene, warn: Warn, specialize: bool,
              normals: bool = True, previous: usd_stage.MeshGeometry | None = None, use_textures: bool = True,
              materials: usd_materials.MeshMaterials | None = None) -> MeshRead | None:
    """One mesh's geometry, materials and engine inputs, or None for a skipped mesh (warned).

    ``normals=False`` (no light reaches the mesh) reads no normals; ``previous`` (the mesh's read
    at an earlier frame) lets ``usd.stage.read_mesh`` read only what varies. The materials
    include the per-vertex colours of textures and primvar readers (``usd.vertex_material``;
    textures only with ``use_textures``); ``materials`` (the mesh's at an earlier frame, when
    nothing they read may vary) are taken as they are instead.

    Raises:
        UsdInputError: bad geometry or materials, naming the file, the prim and the attribute.
    """
    geometry = usd_stage.read_mesh(stage, prim, time, scene.xform_cache, warn=warn, normals=normals, previous=previous)
    if geometry is None:
        return None
    if materials is not None:
        inputs = mesh_inputs(geometry, materials, scene.viewer, scene.file)
        return MeshRead(geometry, materials, inputs, _bounds(inputs, geometry) if specialize else None, scene.viewer)
    try:
        topology = geometry.topology
        mesh_materials = usd_materials.read_mesh_materials(
            prim, time, topology=topology, warn=warn, cache=scene.material_cache, use_textures=use_textures
        )
        mesh_materials = with_vertex_material(
            prim, time, mesh_materials, use_textures=use_textures, warn=warn, cache=scene.material_cache, topology=topology
        )
    except (ValueError, TypeError) as error:
        raise as_input_error(error, scene.file, geometry.path) from None
    inputs = mesh_inputs(geometry, mesh_materials, scene.viewer, scene.file)
    return MeshRead(geometry, mesh_materials, inputs, _bounds(inputs, geometry) if specialize else None, scene.viewer)


def light_candidates(scene: Scene, mesh_path: str) -> list[tuple[str, Light, bool]]:
    """(path, light, reaches) of every light of the scene for one mesh (reaches: light linking)."""
    if scene.default_light is not None:
        return [(DEFAULT_LIGHT_PATH, scene.default_light, True)]
    return [(light.path, light.light, usd_lights.light_reaches(light, mesh_path)) for light in scene.scene_lights]
