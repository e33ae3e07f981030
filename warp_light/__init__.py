"""warp-light: OpenGL 2.1 fixed-function per-vertex lighting in NVIDIA Warp kernels, for USD."""

from .engine import shade, shade_split
from .features import FeatureKey, LightBits, feature_key
from .model import Light, LightModel, Material
from .reference import Shaded, shade_reference

__all__ = [
    "Light",
    "Material",
    "LightModel",
    "Shaded",
    "shade_reference",
    "shade",
    "shade_split",
    "FeatureKey",
    "LightBits",
    "feature_key",
]
__version__ = "0.1.0"

# The USD API (shading.py) imports pxr, which array-only users of the engine need not load:
# it is imported on first use of one of these names.
_USD_API = ("shade_stage", "shade_file", "inspect_stage", "MeshShading", "UsdInputError")
__all__ += list(_USD_API)


def __getattr__(name: str):
    if name in _USD_API:
        from . import shading

        return getattr(shading, name)
    raise AttributeError(f"module 'warp_light' has no attribute {name!r}")
