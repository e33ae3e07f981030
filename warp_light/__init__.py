"""warp-light: OpenGL 2.1 fixed-function per-vertex lighting in NVIDIA Warp kernels, for USD."""

from .model import Light, LightModel, Material
from .reference import Shaded, shade_reference

__all__ = ["Light", "Material", "LightModel", "Shaded", "shade_reference"]
__version__ = "0.1.0"
