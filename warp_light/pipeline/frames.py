"""Frame ranges: what does not vary is read once, and colours that cannot change are reused.

A mesh whose prim, GeomSubsets, ancestors and bound materials have no attribute that might vary
(``usd.time.TimeDependence``) is *static*: it is read once. Lights and the viewer are read
once when no light or camera (or their ancestors) varies. A static mesh is shaded again only
when its kept lights, the light model or (for specular or two-sided meshes) the viewer
changed; otherwise its colours are reused, and ``usd.write`` writes them once, as a default
value. Reuse is off for one frame and without specialization.
"""

from __future__ import annotations

from pxr import Usd

from ..usd.time import TimeDependence
from .batching import MeshPlan
from .scene import MeshRead, Scene

__all__ = ["FrameReuse"]


class FrameReuse:
    """What one run over frames keeps between them.

    Args:
        stage: the composed stage.
        enabled: reuse at all (several frames, specializing); when False every frame reads
            and shades everything, and the lights and viewer count as varying.
    """

    def __init__(self, stage: Usd.Stage, enabled: bool):
        self.enabled = enabled
        self._dependence = TimeDependence(stage) if enabled else None
        self.lights_vary = self._dependence.lights() if enabled else True
        self.cameras_vary = self._dependence.cameras() if enabled else True
        self.visibility_varies = self._dependence.visibility() if enabled else True
        self._reads: dict[str, MeshRead] = {}
        self._static: dict[str, bool] = {}
        self._previous: dict[str, tuple] = {}
        self._viewerless: dict = {}  # id(light model) -> (it, the same without its viewer) (_signature)
        self._viewerless_by_value: dict = {}  # light model -> the same without its viewer: equal models share one

    @property
    def scene_varies(self) -> bool:
        """The lights or the viewer may change between frames (the scene is read every frame)."""
        return self.lights_vary or self.cameras_vary

    def read(self, path: str) -> MeshRead | None:
        """The static mesh's read, if it was read at an earlier frame."""
        return self._reads.get(path)

    def prim_static(self, prim: Usd.Prim) -> bool:
        """Nothing of the prim (its attributes, its ancestors') may vary: a light read at one frame holds at all."""
        return self.enabled and not self._dependence.with_ancestors(prim)

    def materials_static(self, prim: Usd.Prim, material_paths) -> bool:
        """Nothing the mesh's materials read may vary (``TimeDependence.materials``): a mesh whose
        geometry alone varies keeps its materials from frame to frame."""
        return self.enabled and not self._dependence.materials(prim, material_paths)

    def keep_read(self, prim: Usd.Prim, entry: MeshRead) -> None:
        """Keep a mesh's read for the next frames if nothing it depends on may vary."""
        if not self.enabled:
            return
        path = entry.geometry.path
        static = self._static.get(path)
        if static is None:
            static = self._static[path] = not self._dependence.mesh(prim, entry.mesh_materials.material_paths)
        if static:
            self._reads[path] = entry

    def _signature(self, plan: MeshPlan, scene: Scene):
        """What a static mesh's colours depend on besides its geometry and materials."""
        needs_viewer = plan.inputs.back_facing is not None or any(job.key.any_specular for job in plan.jobs)
        model = scene.model
        if not needs_viewer:  # the model without its viewer, made once per model (replace validates: 30 us a mesh and frame)
            # by the model object (a frame's meshes share it; hashing its fields cost more), held in the entry
            entry = self._viewerless.get(id(model))
            if entry is None or entry[0] is not model:
                if len(self._viewerless) > 1024 or len(self._viewerless_by_value) > 1024:  # the models of many frames ago
                    self._viewerless.clear()
                    self._viewerless_by_value.clear()
                entry = self._viewerless[id(model)] = (model, self._viewerless_by_value.get(model) or model.replace(
                    viewer_position=(0.0, 0.0, 0.0), viewer_direction=(0.0, 0.0, 1.0)))
                self._viewerless_by_value.setdefault(model, entry[1])
            model = entry[1]
        return (tuple(job.lights for job in plan.jobs), model, scene.viewer if needs_viewer else None)

    def previous_result(self, plan: MeshPlan, scene: Scene):
        """The static mesh's colours from an earlier frame, if nothing they depend on changed."""
        path = plan.geometry.path
        if not self.enabled or path not in self._reads:
            return None
        previous = self._previous.get(path)
        plan.reuse_signature = signature = self._signature(plan, scene)  # keep_result takes it (same frame, same scene)
        if previous is not None and previous[0] == signature:
            return previous[1]
        return None

    def keep_result(self, plan: MeshPlan, scene: Scene, result) -> None:
        """Keep a static mesh's colours for the next frames."""
        if self.enabled and plan.geometry.path in self._reads:
            signature = plan.reuse_signature if plan.reuse_signature is not None else self._signature(plan, scene)
            self._previous[plan.geometry.path] = (signature, result)
