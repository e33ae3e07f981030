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
