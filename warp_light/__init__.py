"""warp-light: OpenGL 2.1 fixed-function per-vertex lighting in NVIDIA Warp kernels, for USD.

``import warp_light`` loads neither Warp nor pxr: the names that need them are imported on
first use (module ``__getattr__``), so that the model, the reference and the feature keys
cost only numpy.
"""

from .features import FeatureKey, LightBits, feature_key
from .model import Light, LightModel, Material
from .plan import CallPlan, merge_plans, plan_call
from .reference import Shaded, shade_reference

__version__ = "0.1.0"

#: Names of the engine (Warp), imported on first use.
_ENGINE_API = ("shade", "shade_split", "run_plan")
#: kernel_cache's (Warp too): compiling a scene's kernels ahead of time.
_KERNEL_CACHE_API = ("warmup",)
#: The USD API (warp_light.pipeline) imports pxr, which array-only users of the engine need not load.
_USD_API = (
    "shade_stage", "shade_file", "inspect_stage", "stage_engine_calls", "parse_frames", "default_output_path",
    "MeshShading", "ShadeSummary", "ShadeOptions", "ShadeStatistics", "WarpLightWarning", "UsdInputError",
)

__all__ = [
    "Light",
    "Material",
    "LightModel",
    "Shaded",
    "shade_reference",
    *_ENGINE_API,
    *_KERNEL_CACHE_API,
    "FeatureKey",
    "LightBits",
    "feature_key",
    "CallPlan",
    "plan_call",
    "merge_plans",
    *_USD_API,
]


def __getattr__(name: str):
    if name in _ENGINE_API:
        from . import engine

        value = globals()[name] = getattr(engine, name)  # found directly from now on (a small call's lookup)
        return value
    if name in _KERNEL_CACHE_API:
        from . import kernel_cache

        return getattr(kernel_cache, name)
    if name in _USD_API:
        from . import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module 'warp_light' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
