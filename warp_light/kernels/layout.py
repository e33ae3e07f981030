"""The layout of the packed per-call constants: named offsets shared by the packer and the kernel.

One flat array of the wide type holds, in order:

* globals, ``GLOBAL_SIZE``: the viewer (3: the local viewer's rebased position, or the
  infinite viewer's direction) and the scene ambient a_cs (3);
* per material, ``MATERIAL_SIZE``: the base colour (3: e_cm + a_cm*a_cs, or e_cm alone with
  vertex colours), the diffuse alpha and the shininess;
* per light, ``LIGHT_SIZE``: its point (3: rebased, for a positional light) or unit direction
  towards it (directional); the unit spot axis (3); cos(cutoff); the spot exponent;
  k0, k1, k2 (3); the unit half vector of a directional light and the infinite viewer (3);
  1 if directional else 0;
* per (material, light), ``PRODUCT_SIZE``: a_cm*a_cli (3), d_cm*d_cli (3), s_cm*s_cli (3);
  with vertex colours a_cli and d_cli alone.

With the pow-table approximation the power tables follow (approx.attach_power_tables), and
the exponent slots hold their tables' offsets. fp32's float64 copies of the viewer and the
light points (packing.pack_points64) have a layout of their own, ``*64`` below.

Pure Python: no Warp. A vector's components are at its offset + 0, 1, 2.
"""

from __future__ import annotations

__all__ = [
    "ALPHA",
    "AMBIENT_PRODUCT",
    "ATTENUATION",
    "BASE",
    "COS_CUTOFF",
    "DIFFUSE_PRODUCT",
    "GLOBAL_SIZE",
    "HALF",
    "IS_DIRECTIONAL",
    "LIGHTS64",
    "LIGHT_SIZE",
    "MATERIAL_SIZE",
    "POINT",
    "POINT64_SIZE",
    "PRODUCT_SIZE",
    "SCENE_AMBIENT",
    "SHININESS",
    "SPECULAR_PRODUCT",
    "SPOT_AXIS",
    "SPOT_EXPONENT",
    "VIEWER",
    "VIEWER64",
    "ConstantLayout",
    "point64_offset",
]

# globals
VIEWER = 0
SCENE_AMBIENT = 3
GLOBAL_SIZE = 6

# in a material's block
BASE = 0
ALPHA = 3
SHININESS = 4
MATERIAL_SIZE = 5

# in a light's block
POINT = 0
SPOT_AXIS = 3
COS_CUTOFF = 6
SPOT_EXPONENT = 7
ATTENUATION = 8
HALF = 11
IS_DIRECTIONAL = 14
LIGHT_SIZE = 15

# in a (material, light) block
AMBIENT_PRODUCT = 0
DIFFUSE_PRODUCT = 3
SPECULAR_PRODUCT = 6
PRODUCT_SIZE = 9

# the float64 points: the viewer, then one point per light
VIEWER64 = 0
LIGHTS64 = 3
POINT64_SIZE = 3


def point64_offset(light: int) -> int:
    """The offset of light ``light``'s point in the float64 points."""
    return LIGHTS64 + POINT64_SIZE * light


class ConstantLayout:
    """Offsets of the blocks of a packed constant array of ``material_count`` materials and
    ``light_count`` lights (the kernel takes light_count, light_base and product_base as
    launch arguments)."""

    __slots__ = ("light_base", "light_count", "material_count", "product_base", "size")

    def __init__(self, material_count: int, light_count: int):
        self.material_count = material_count
        self.light_count = light_count
        self.light_base = GLOBAL_SIZE + MATERIAL_SIZE * material_count
        self.product_base = self.light_base + LIGHT_SIZE * light_count
        self.size = self.product_base + PRODUCT_SIZE * material_count * light_count

    def material(self, index: int) -> int:
        """The offset of material ``index``'s block."""
        return GLOBAL_SIZE + MATERIAL_SIZE * index

    def light(self, index: int) -> int:
        """The offset of light ``index``'s block."""
        return self.light_base + LIGHT_SIZE * index

    def product(self, material: int, light: int) -> int:
        """The offset of the products of material ``material`` and light ``light``."""
        return self.product_base + PRODUCT_SIZE * (material * self.light_count + light)
