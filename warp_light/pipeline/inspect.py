"""``inspect_stage``: the stage as GL sees it, as the stable JSON of ``warp-light inspect --json``.

The viewer, light model, lights and meshes (docs/usd-to-gl.md), and the specialization
(docs/specialization.md): per mesh its feature key per side shaded, with the terms on and off,
the kernel its engine call launches (its batch's), the lights kept and each dropped light's
reason; at the top the distinct kernels the scene runs and whether each is in Warp's kernel
cache already. Everything is computed from the same plans and engine calls ``shade_stage``
makes, after culling.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from pxr import Usd

from ..features import FeatureKey
from ..model import Light, Material
from .batching import MeshPlan, engine_calls
from .options import ShadeOptions
from .scene import DEFAULT_LIGHT_PATH
from .shade import as_time_code
from .shader import StageShader

__all__ = ["inspect_stage"]


@dataclass(frozen=True)
class _NotLookedUp:
    """The cache status of a kernel when the cache is not looked up (``kernel_cache=False``)."""

    module: None = None
    directory: None = None
    cached: None = None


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


def _effects(plan: MeshPlan) -> list[str]:
    """Which optional terms of the equation a mesh calls for, after culling: the terms of its
    sides' call plans, in words (a term listed is a term a kernel it launches computes)."""
    keys = [job.key for job in plan.jobs]
    effects = ["two-sided"] if plan.inputs.back_facing is not None else []
    named = {
        "emission": any(key.emission for key in keys),
        "scene ambient": any(key.global_ambient for key in keys),
        "per-face materials": any(key.indexed_material for key in keys),
        "vertex colour": any(key.vertex_color for key in keys),
        "light ambient": any(bits.ambient for key in keys for bits in key.lights),
        "diffuse": any(bits.diffuse for key in keys for bits in key.lights),
        "specular": any(key.any_specular for key in keys),
        "spot": any(bits.spot for key in keys for bits in key.lights),
        "attenuation": any(bits.attenuation for key in keys for bits in key.lights),
        "local viewer": any(key.local_viewer for key in keys),
        "separate specular": any(key.separate_specular for key in keys),
    }
    return effects + [name for name, wanted in named.items() if wanted]


def _key_terms(key: FeatureKey, two_sided: bool) -> dict:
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


def _specialization_json(plan: MeshPlan, launched: dict, statuses: dict) -> dict:
    dropped = [] if plan.cull is None else [
        {"path": plan.candidates[index][0], "reason": reason} for index, reason in plan.cull.dropped
    ]
    entries = []
    for job in plan.jobs:
        call_plan = launched[id(job)]
        entries.append({
            "side": "back" if job.back else "front",
            "key": str(job.plan),
            "kernel": call_plan.kernel_name,
            "runs_as": str(call_plan),
            "cached": statuses[call_plan.kernel_name].cached,
            "light_count": len(job.plan.lights),
            "terms": _key_terms(job.key, plan.inputs.back_facing is not None),
        })
    return {"feature_keys": entries, "lights_kept": list(plan.kept_paths), "lights_dropped": dropped}


def _kernels_json(calls, statuses: dict) -> dict:
    """The distinct kernels the scene runs (one per engine call's kernel) and their cache status."""
    needed: dict = {}
    for call in calls:
        entry = needed.setdefault(call.plan.kernel_name, {"plan": call.plan, "meshes": set(), "calls": 0})
        entry["meshes"].update(job.path for job in call.jobs)
        entry["calls"] += 1
    kernels = []
    for name, entry in needed.items():
        status = statuses[name]
        kernels.append({
            "key": str(entry["plan"]), "kernel": name, "module": status.module, "cached": status.cached,
            "meshes": len(entry["meshes"]), "engine_calls": entry["calls"],
        })
    looked_up = all(kernel["cached"] is not None for kernel in kernels)
    return {
        "count": len(kernels),
        "cached": sum(1 for kernel in kernels if kernel["cached"]) if looked_up else None,
        "engine_calls": sum(kernel["engine_calls"] for kernel in kernels),
        "cache_dir": os.path.dirname(statuses[next(iter(needed))].directory) if needed and looked_up else None,
        "list": kernels,
    }


def inspect_stage(
    stage: Usd.Stage, time=None, options: ShadeOptions | None = None, *, kernel_cache: bool = True, **keywords
) -> dict:
    """The stage as GL sees it, in world space: viewer, light model, lights and meshes.

    Takes the options of ``shade_stage``. The result is the stable JSON of ``warp-light
    inspect --json`` (docs/usd-to-gl.md): a mesh's "material" is one material, or a list of
    one per GeomSubset material when GeomSubsets bind several. The specialization
    (docs/specialization.md) is in extra keys: per mesh "specialization" (its feature key per
    side shaded (its own call plan, with the terms on and off), the kernel its engine call
    launches (``CallPlan.kernel_name``, its batch's, baked exponents included) and whether it
    is cached, the lights kept and each dropped light's reason), and at the top "kernels" (the
    distinct kernels the scene runs, in ``precision``). The cache status imports Warp;
    ``kernel_cache=False`` leaves it out ("cached", "module" and "cache_dir" are None) and
    imports no Warp.
    """
    options = ShadeOptions.from_keywords(options, **keywords)
    time_code = Usd.TimeCode.Default() if time is None else as_time_code(time)
    shader = StageShader(stage, options)
    scene, plans = shader.plans(time_code)
    calls = engine_calls([job for plan in plans for job in plan.jobs], options)
    launched = {id(job): call.plan for call in calls for job in call.jobs}
    statuses = _kernel_statuses({call.plan.kernel_name: call.plan for call in calls}, kernel_cache)
    lights = [_light_json(light.path, light.light) for light in scene.scene_lights]
    if scene.default_light is not None:
        lights.append(_light_json(DEFAULT_LIGHT_PATH, scene.default_light))
    meshes = []
    for plan in plans:
        geometry, mesh_materials, inputs = plan.geometry, plan.mesh_materials, plan.inputs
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
                "effects": _effects(plan),
                "specialization": _specialization_json(plan, launched, statuses),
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
        "precision": options.engine_precision,
        "kernels": _kernels_json(calls, statuses),
    }


def _kernel_statuses(plans: dict, look_up: bool) -> dict:
    """The kernel cache status per kernel name (imports Warp when looking up, and there are kernels)."""
    if not look_up:
        return {name: _NotLookedUp() for name in plans}
    if not plans:
        return {}
    from ..kernel_cache import kernel_status

    return {name: kernel_status(plan) for name, plan in plans.items()}
