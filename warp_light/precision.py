"""Per-precision tables, in one place: types, epsilons, lane widths and value limits.

A precision ("fp16", "fp32", "fp64") names a pair of types: the *scalar* type, in which the
kernels store vertex data (positions, normals, vertex colours) and to which lit colours are
rounded once, and the *wide* type of the arithmetic in between (warp_light.kernels explains
why). fp16 stores half and computes in float32.

A leaf module: it imports nothing of warp_light, and no Warp. Warp types are named here
(``scalar_type_name``), and the kernels look them up in Warp.
"""

from __future__ import annotations

import math
import sys

import numpy as np

__all__ = [
    "PRECISIONS",
    "check_precision",
    "scalar_dtype",
    "wide_dtype",
    "output_dtype",
    "scalar_type_name",
    "wide_type_name",
    "output_type_name",
    "epsilons",
    "lane_width",
    "LANE_WIDTH",
    "HALF_MAX",
    "point_limit",
    "squared_length_limit",
    "coordinate_limit",
    "colour_limit",
    "precise_half_vector",
    "position_scale",
]

#: The precisions a kernel can be instantiated in (the CLI's --precision values).
PRECISIONS = ("fp16", "fp32", "fp64")

#: (scalar, wide) numpy types of each precision.
_TYPES = {
    "fp16": (np.float16, np.float32),
    "fp32": (np.float32, np.float32),
    "fp64": (np.float64, np.float64),
}

#: The type of the colours the kernels write: float64 for fp64 (keeping its accuracy), else float32.
_OUTPUT = {"fp16": np.float32, "fp32": np.float32, "fp64": np.float64}

#: (epsilon of the scalar type, epsilon of the wide type).
_EPSILONS = {"fp16": (2.0**-10, 2.0**-23), "fp32": (2.0**-23, 2.0**-23), "fp64": (2.0**-52, 2.0**-52)}

#: Lanes per kernel thread: a thread shades W consecutive vertices held in fixed-length Warp
#: vectors, so that clang vectorizes across vertices (AVX-512: 16 floats, 8 doubles). fp16
#: computes in float32, so it takes float32's width.
LANE_WIDTH = {"fp32": 16, "fp64": 8, "fp16": 16}

#: Half's largest finite value.
HALF_MAX = 65504.0

#: Positional light and viewer points farther than this from the local origin are pulled in
#: along their ray to this distance (per wide type), so that squared distances stay finite.
#: Directions change by less than (scene size / limit); attenuated light is ~0 either way.
_POINT_LIMIT = {np.float32: 1.0e18, np.float64: 1.0e150}

#: Colours are clipped to +- this in a type before they are stored in it: anything this
#: large saturates to 1 or 0 after GL's clamp anyway, and it keeps products finite in float32.
_COLOUR_LIMIT = {np.float16: HALF_MAX, np.float32: 2.0**64, np.float64: 2.0**64}


def check_precision(precision: str) -> str:
    """``precision`` if it is one of PRECISIONS; ValueError naming the allowed values otherwise."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    return precision


def scalar_dtype(precision: str) -> type:
    """The numpy type vertex data are stored in (float16, float32 or float64)."""
    return _TYPES[precision][0]


def wide_dtype(precision: str) -> type:
    """The numpy type of the arithmetic and of the packed constants (float32 or float64)."""
    return _TYPES[precision][1]


def output_dtype(precision: str) -> type:
    """The numpy type of the colours the kernels write."""
    return _OUTPUT[precision]


def scalar_type_name(precision: str) -> str:
    """The Warp (and numpy) name of the scalar type, e.g. ``"float16"``."""
    return np.dtype(scalar_dtype(precision)).name


def wide_type_name(precision: str) -> str:
    """The Warp (and numpy) name of the wide type."""
    return np.dtype(wide_dtype(precision)).name


def output_type_name(precision: str) -> str:
    """The Warp (and numpy) name of the output type."""
    return np.dtype(output_dtype(precision)).name


def epsilons(precision: str) -> tuple[float, float]:
    """(epsilon of the scalar type, epsilon of the wide type); ValueError for an unknown precision."""
    return _EPSILONS[check_precision(precision)]


def lane_width(precision: str) -> int:
    """Vertices per kernel thread of a precision (the lanes kernel's W)."""
    return LANE_WIDTH[precision]


def point_limit(wide: type) -> float:
    """How far from the local origin light and viewer points may be in a wide type (see _POINT_LIMIT)."""
    return _POINT_LIMIT[wide]


def squared_length_limit(precision: str) -> float:
    """The largest vector component whose square the precision's arithmetic holds (with margin)."""
    return _POINT_LIMIT[wide_dtype(precision)]


def coordinate_limit(precision: str) -> float:
    """The largest |coordinate| (after rebasing) a precision's kernels take.

    fp32 and fp64 keep squared distances finite in their wide type. fp16 takes any: its
    positions are scaled to about 1 before they are stored in half (see position_scale).
    """
    return math.inf if precision == "fp16" else squared_length_limit(precision)


def colour_limit(dtype: type) -> float:
    """Colours are clipped to +- this before they are stored in ``dtype`` (a numpy float type)."""
    return _COLOUR_LIMIT[np.dtype(dtype).type]


def precise_half_vector(precision: str) -> bool:
    """Whether the precision's kernels redo ill-conditioned half vectors in float64 (fp32; warp_light.kernels)."""
    return precision == "fp32"


def position_scale(precision: str, extent: float) -> float:
    """The power of two rebased positions are multiplied by before narrowing (1 but for fp16).

    fp16 stores positions in half, whose largest value is 65504 and whose normal range ends
    at 6.1e-5: a scene larger overflows it, a smaller one falls into subnormals. Scaled to an
    extent in [0.5, 1), every scene gets half's 2^-11 relative to its size. The equation is
    invariant under the scaling once light points, the local viewer and the attenuation
    scale with it (kernels.pack_constants), and a power of two makes the scaling exact.

    Args:
        precision: the kernel's precision.
        extent: the largest |rebased coordinate| of the call's positions.
    """
    # A subnormal extent is scaled like a zero one (by 1): 2^-frexp would overflow, and the
    # positions, 1e-308 apart at most, round to the same half values either way.
    if precision != "fp16" or not sys.float_info.min <= extent < math.inf:
        return 1.0
    return math.ldexp(1.0, -math.frexp(extent)[1])
