"""The GL lighting parameters: lights, materials and the light model.

Plain frozen dataclasses holding the state of OpenGL 2.1's fixed-function lighting
(section 2.14.1, table 2.10 for the defaults). Construction normalizes every value to
tuples of Python floats and validates it, so that the engine, the reference and the USD
layer can trust what they receive. No numpy-heavy logic, no Warp, no USD here.

Conventions:
    * Colours are RGBA; 3 components are accepted and get alpha 1.
    * Light positions are homogeneous (x, y, z, w): w = 0 is a directional light whose
      direction *towards the light* is (x, y, z); w != 0 is a positional light at
      (x, y, z) / w.
    * All geometry is in eye coordinates (GL with an identity modelview): the eye sits at
      ``LightModel.viewer_position`` (default the origin) and looks along
      ``-LightModel.viewer_direction`` (default down -Z).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, replace
from typing import Sequence

#: Where a positional light whose (x, y, z) / w overflows is placed along its ray (Light.point).
FAR_POINT = 1e300

RGBA = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]

#: Squared lengths below this (FLT_MIN, 2^-126) count as zero vectors everywhere: a normal,
#: light vector or half vector this short has no direction, in every precision alike.
ZERO_LENGTH_SQUARED = 2.0**-126

__all__ = [
    "Light",
    "Material",
    "LightModel",
    "RGBA",
    "ZERO_LENGTH_SQUARED",
    "cos_degrees",
    "as_rgba",
    "unit_vector",
]


def _finite_tuple(name: str, value, length: int | Sequence[int]) -> tuple[float, ...]:
    """Convert ``value`` to a tuple of finite floats of an allowed length, or raise ValueError."""
    lengths = (length,) if isinstance(length, int) else tuple(length)
    try:
        items = tuple(float(v) for v in value)
    except TypeError:
        raise TypeError(f"{name} must be a sequence of {' or '.join(map(str, lengths))} numbers, got {value!r}") from None
    except ValueError:
        raise ValueError(f"{name} must hold numbers, got {value!r}") from None
    if len(items) not in lengths:
        raise ValueError(f"{name} must have {' or '.join(map(str, lengths))} components, got {len(items)}: {value!r}")
    if not all(math.isfinite(v) for v in items):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return items


def as_rgba(name: str, value) -> RGBA:
    """A colour as an RGBA tuple of finite floats (alpha 1 when 3 components are given)."""
    items = _finite_tuple(name, value, (3, 4))
    return items + (1.0,) if len(items) == 3 else items  # type: ignore[return-value]


def _finite_scalar(name: str, value) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return number


def unit_vector(vector, zero_below_squared: float = ZERO_LENGTH_SQUARED) -> tuple[float, ...]:
    """``vector`` scaled to length 1 in float64, or zero when its squared length is below
    ``zero_below_squared`` (default: the zero-length threshold; 0: only a zero vector is zero).

    The length is math.hypot's, so that no component overflows or underflows when squared:
    a direction of 1e300 stays a direction. Host-side normalization of single vectors (the
    kernels' packing, culling); the reference has its own, on rows.
    """
    length = math.hypot(*vector)
    if length == 0.0 or length * length < zero_below_squared:
        return (0.0,) * len(vector)
    return tuple(c / length for c in vector)


def cos_degrees(angle: float) -> float:
    """cos of an angle in degrees, exact at the angles whose cosine is exactly representable.

    ``math.cos(math.radians(90))`` is 6.1e-17, not 0, which would put a vertex at exactly
    90 degrees outside a 90-degree spot cone in float64 but inside it in float32. The spot
    test must decide such boundary cases alike in every precision, so 0, 60, 90, 120 and 180
    degrees (the angles with exactly representable cosines) are looked up.
    """
    exact = {0.0: 1.0, 60.0: 0.5, 90.0: 0.0, 120.0: -0.5, 180.0: -1.0}
    if angle in exact:
        return exact[angle]
    return math.cos(math.radians(angle))


@dataclass(frozen=True)
class Light:
    """One GL light source (GL_LIGHTi), in eye coordinates. Defaults are GL_LIGHT0's.

    Args:
        position: homogeneous (x, y, z, w); w = 0 is directional (towards the light).
        ambient, diffuse, specular: RGBA intensities a_cli, d_cli, s_cli (may exceed 1).
        spot_direction: s_dli, the cone axis; normalized by the engine.
        spot_exponent: s_rli >= 0 (GL accepts [0, 128]; larger values are accepted here).
        spot_cutoff: c_rli in degrees. 180 means no spot. GL's API accepts only [0, 90] and
            180, but the equation is defined on all of [0, 180], and so is this class.
        attenuation: (k0, k1, k2) >= 0, not all zero; applies to positional lights only.
    """

    position: Vec4 = (0.0, 0.0, 1.0, 0.0)
    ambient: RGBA = (0.0, 0.0, 0.0, 1.0)
    diffuse: RGBA = (1.0, 1.0, 1.0, 1.0)
    specular: RGBA = (1.0, 1.0, 1.0, 1.0)
    spot_direction: Vec3 = (0.0, 0.0, -1.0)
    spot_exponent: float = 0.0
    spot_cutoff: float = 180.0
    attenuation: Vec3 = (1.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        position = _finite_tuple("Light.position", self.position, 4)
        if position[3] == 0.0 and position[0] == position[1] == position[2] == 0.0:
            raise ValueError(f"Light.position: a directional light (w = 0) needs a non-zero direction, got {self.position!r}")
        set_(self, "position", position)
        for name in ("ambient", "diffuse", "specular"):
            set_(self, name, as_rgba(f"Light.{name}", getattr(self, name)))
        set_(self, "spot_direction", _finite_tuple("Light.spot_direction", self.spot_direction, 3))
        exponent = _finite_scalar("Light.spot_exponent", self.spot_exponent)
        if exponent < 0.0:
            raise ValueError(f"Light.spot_exponent must be >= 0, got {self.spot_exponent!r}")
        set_(self, "spot_exponent", exponent)
        cutoff = _finite_scalar("Light.spot_cutoff", self.spot_cutoff)
        if not 0.0 <= cutoff <= 180.0:
            raise ValueError(f"Light.spot_cutoff must be in [0, 180] degrees, got {self.spot_cutoff!r}")
        set_(self, "spot_cutoff", cutoff)
        if cutoff != 180.0 and all(c == 0.0 for c in self.spot_direction):
            raise ValueError(f"Light.spot_direction must be non-zero for a spotlight (cutoff {cutoff}), got {self.spot_direction!r}")
        attenuation = _finite_tuple("Light.attenuation", self.attenuation, 3)
        if any(k < 0.0 for k in attenuation):
            raise ValueError(f"Light.attenuation coefficients must be >= 0, got {self.attenuation!r}")
        if all(k == 0.0 for k in attenuation):
            raise ValueError(f"Light.attenuation coefficients must not all be zero, got {self.attenuation!r}")
        set_(self, "attenuation", attenuation)

    # Derived facts, used by the feature key, culling and the kernels' host-side packing.
    @property
    def is_directional(self) -> bool:
        return self.position[3] == 0.0

    @property
    def point(self) -> Vec3:
        """The light's position (x, y, z) / w; for a directional light its (unnormalized) direction.

        Where (x, y, z) / w overflows (w subnormal, say 5e-324), the point is taken along the
        same ray at FAR_POINT (1e300) from the origin: the light is as good as directional there,
        as it is at any distance past 1e300 (attenuation by k1 or k2 is 0 at both), and every
        later difference stays finite.
        """
        x, y, z, w = self.position
        if w == 0.0:
            return (x, y, z)
        point = (x / w, y / w, z / w)
        if all(math.isfinite(c) for c in point):
            return point
        # (x, y, z) / w with the sign of w, scaled first so that nothing overflows
        largest = max(abs(x), abs(y), abs(z))
        direction = [c / largest * math.copysign(1.0, w) for c in (x, y, z)]
        length = math.hypot(*direction)
        return tuple(c / length * FAR_POINT for c in direction)  # type: ignore[return-value]

    @property
    def is_spot(self) -> bool:
        return self.spot_cutoff != 180.0

    @property
    def spot_cos_cutoff(self) -> float:
        return cos_degrees(self.spot_cutoff)

    @property
    def has_attenuation(self) -> bool:
        """True when attenuation can differ from 1 (a positional light with k != (1, 0, 0))."""
        return not self.is_directional and self.attenuation != (1.0, 0.0, 0.0)

    def replace(self, **changes) -> "Light":
        return replace(self, **changes)


@dataclass(frozen=True)
class Material:
    """One GL material (front or back), with table 2.10's defaults.

    Args:
        ambient, diffuse, specular, emission: RGBA reflectances a_cm, d_cm, s_cm and the
            emitted colour e_cm. The alpha of the lit colour is the alpha of ``diffuse``.
        shininess: s_rm >= 0 (GL accepts [0, 128]; larger values are accepted here).
    """

    ambient: RGBA = (0.2, 0.2, 0.2, 1.0)
    diffuse: RGBA = (0.8, 0.8, 0.8, 1.0)
    specular: RGBA = (0.0, 0.0, 0.0, 1.0)
    emission: RGBA = (0.0, 0.0, 0.0, 1.0)
    shininess: float = 0.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("ambient", "diffuse", "specular", "emission"):
            set_(self, name, as_rgba(f"Material.{name}", getattr(self, name)))
        shininess = _finite_scalar("Material.shininess", self.shininess)
        if shininess < 0.0:
            raise ValueError(f"Material.shininess must be >= 0, got {self.shininess!r}")
        set_(self, "shininess", shininess)

    def replace(self, **changes) -> "Material":
        return replace(self, **changes)


@dataclass(frozen=True)
class LightModel:
    """GL's light-model state (glLightModel), plus where the viewer is.

    Args:
        ambient: a_cs, the scene ambient colour.
        local_viewer: GL_LIGHT_MODEL_LOCAL_VIEWER: the half vector uses the direction from
            the vertex to the viewer instead of the constant ``viewer_direction``.
        two_side: GL_LIGHT_MODEL_TWO_SIDE. The array API shades one side per call
            (``shade(..., back=True)`` gives the back colour); the USD layer picks per face.
        separate_specular: GL_SEPARATE_SPECULAR_COLOR: specular goes into the secondary colour.
        viewer_position: where the eye is (GL: the origin of eye space). An extension, so that
            lighting can be computed in world space; used only with ``local_viewer``.
        viewer_direction: the direction from the scene towards an infinite viewer (GL: +Z).
            An extension for world-space lighting; normalized; used only without ``local_viewer``.
    """

    ambient: RGBA = (0.2, 0.2, 0.2, 1.0)
    local_viewer: bool = False
    two_side: bool = False
    separate_specular: bool = False
    viewer_position: Vec3 = (0.0, 0.0, 0.0)
    viewer_direction: Vec3 = (0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "ambient", as_rgba("LightModel.ambient", self.ambient))
        for name in ("local_viewer", "two_side", "separate_specular"):
            value = getattr(self, name)
            if not isinstance(value, (bool, int)) or value not in (0, 1):
                raise TypeError(f"LightModel.{name} must be a bool, got {value!r}")
            set_(self, name, bool(value))
        set_(self, "viewer_position", _finite_tuple("LightModel.viewer_position", self.viewer_position, 3))
        direction = _finite_tuple("LightModel.viewer_direction", self.viewer_direction, 3)
        length = math.hypot(*direction)  # no overflow: (1e300, 0, 0) is +X, not (0, 0, 0)
        if length == 0.0:
            raise ValueError(f"LightModel.viewer_direction must be non-zero, got {self.viewer_direction!r}")
        set_(self, "viewer_direction", tuple(c / length for c in direction))

    def replace(self, **changes) -> "LightModel":
        return replace(self, **changes)

    def one_sided(self) -> "LightModel":
        """This model with ``two_side`` off, every other value bit for bit (``replace`` would
        normalize viewer_direction again). The engine shades one side per call (``back``), so
        two_side changes no colour: a call plan holds the one-sided model, and calls that differ
        in two_side alone share their plan, kernel, constants and batch."""
        if not self.two_side:
            return self
        one_sided = copy.copy(self)
        object.__setattr__(one_sided, "two_side", False)
        return one_sided
