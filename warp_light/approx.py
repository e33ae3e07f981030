"""Approximations: speed bought with accuracy, each off by default and each with an error bound.

Data only (names, bounds, parsing, host-side power tables): the kernels' device functions
of each approximation live in warp_light.kernels.

An :class:`Approx` says which approximations a ``shade`` call may use; it is a field of the
FeatureKey (features.py), so that every combination compiles its own kernel and exact calls
(``Approx()``, the default) keep theirs. Parse one from the CLI's ``--approx NAME[,NAME]``
with :func:`parse`. The names and their documented bounds (absolute error of one term, per
colour channel, before GL's clamp, which can only shrink it):

``pow-squaring``
    x^e by repeated squaring when e is an integer (up to 2^20), else pow. Exact up to
    rounding: relative error <= 2 log2(e) + 1 ulps of the wide type (SQUARING_RELATIVE_ULPS).
``pow-table``
    Mesa's software path (src/mesa/tnl/t_vb_light.c's shine table, t_vb_lighttmp.h's
    GET_SHINE_TAB_ENTRY): x^e from a 256-entry table of (j/255)^e, linearly interpolated;
    x beyond the last interval (k = int(255 x) > 254) uses pow. One table per shininess and
    per spot exponent, built on the host. Bound: the exact interpolation error of x^e on that
    grid, :func:`table_error_bound` (0 for e in {0, 1}; 4.5e-4 at e = 16, 0.0246 at e = 128). Unlike Mesa, the
    first entry of an exponent-0 table is 0^0 = 1 (the spec; Mesa stores 0).
``pow-schlick``
    Schlick's rational approximation x^e ~ x / (e - e x + x) (C. Schlick, "An inexpensive
    BRDF model for physically-based rendering", 1994); e = 0 gives 1. Exact at x in {0, 1}
    and for e in {0, 1}; elsewhere :func:`schlick_error_bound` (0.188 at e = 16, 0.202 at
    e = 128): a cheap shape, not a close value.
``cutoff[=T]``
    Skip a light's contribution at a vertex when att_i * spot_i < T (default 1e-3, Mesa's
    attenuation threshold; Mesa tests attenuation alone). Bound: T * (a + d + s) per light
    skipped, with a, d, s the light's ambient, diffuse and specular colour products.
``infinite-viewer``
    The spec's own trade: half vectors use the viewer direction (0, 0, 1 in eye space)
    instead of the direction to the eye. Ambient and diffuse are unchanged (exactly);
    specular may change by up to s * 1 per light (it is a different light model, not a
    rounding), so its error is measured, not bounded usefully.
``rsqrt``
    Normalizations use the bit-trick reciprocal square root (0x5f3759df, or 0x5fe6eb50c7b537a9
    in float64) refined by two Newton steps instead of 1/sqrt. Relative error of a length
    <= RSQRT_RELATIVE_ERROR (5e-6): n . VP changes by a relative <= (1 + 5e-6)^2 - 1, and
    (n . h)^e by <= (1 + 5e-6)^e - 1 where h is exact (a directional light and the infinite
    viewer, whose h is packed on the host); more where h is itself normalized approximately.
``half-storage``
    Inputs stored in half, arithmetic in float32: that is warp-light's "fp16" precision
    (warp_light.kernels), so this name selects it. Bound: positions and normals rounded to
    half (2^-11 relative to the scene's extent), about 2e-3 absolute on a colour term of an
    ordinary scene; a vertex nearer a light than that rounding is rounded onto the light
    (and loses its direction to it), so near a bright light the error can reach 1.

Several names combine with commas (``pow-table,cutoff=1e-3``); the power names exclude each
other. ``exact`` (or an empty string) is no approximation.
"""

import math
from dataclasses import dataclass
from functools import cache
from typing import Iterable

import numpy as np

__all__ = [
    "Approx",
    "EXACT",
    "NAMES",
    "POWER_MODES",
    "DEFAULT_CUTOFF",
    "TABLE_SIZE",
    "RSQRT_RELATIVE_ERROR",
    "SQUARING_RELATIVE_ULPS",
    "parse",
    "as_approx",
    "effective",
    "table_error_bound",
    "schlick_error_bound",
    "power_table",
    "attach_power_tables",
    "SQUARING_LIMIT",
]

#: The ways x^e is computed: the key's ``power`` field.
POWER_MODES = ("exact", "squaring", "table", "schlick")

#: Mesa's attenuation threshold (t_vb_lighttmp.h skips a light when attenuation < 1e-3).
DEFAULT_CUTOFF = 1.0e-3

#: Entries of a power table (Mesa's SHINE_TABLE_SIZE).
TABLE_SIZE = 256

#: Each table is followed by its exponent (for pow beyond the last interval).
_TABLE_STRIDE = TABLE_SIZE + 1

#: Relative error of the two-Newton-step reciprocal square root (one step: 1.752e-3,
#: Lomont 2003; the second squares it: 1.5 * 1.752e-3^2 = 4.6e-6), with float32 rounding.
RSQRT_RELATIVE_ERROR = 5.0e-6

#: Integer exponents up to this use repeated squaring; larger ones use pow.
SQUARING_LIMIT = 2**20

#: NAME -> help text; the CLI lists these.
NAMES = {
    "exact": "no approximation (the default)",
    "pow-squaring": "x^e by repeated squaring for integer e (exact up to rounding)",
    "pow-table": "x^e from Mesa's 256-entry table with linear interpolation",
    "pow-schlick": "Schlick's x / (e - e x + x)",
    "cutoff[=T]": f"skip a light where att * spot < T (default {DEFAULT_CUTOFF:g}, Mesa's)",
    "infinite-viewer": "the infinite viewer in place of a local viewer",
    "rsqrt": "bit-trick reciprocal square root + 2 Newton steps in normalizations",
    "half-storage": "half inputs, float32 arithmetic (warp-light's fp16 precision)",
}


def SQUARING_RELATIVE_ULPS(exponent: float) -> float:  # noqa: N802 (a documented constant's formula)
    """The ulps of relative error repeated squaring may add for an integer exponent."""
    return 2.0 * math.log2(max(exponent, 2.0)) + 1.0


@dataclass(frozen=True)
class Approx:
    """Which approximations a call may use (all off: exact).

    Attributes:
        power: "exact", "squaring", "table" or "schlick": how x^e (specular and spot) is computed.
        cutoff: skip a light at a vertex where att * spot is below this; None: never.
        infinite_viewer: the infinite viewer in place of a local viewer.
        rsqrt: the approximate reciprocal square root in normalizations.
        half_storage: half inputs, float32 arithmetic (the fp16 precision).
    """

    power: str = "exact"
    cutoff: "float | None" = None
    infinite_viewer: bool = False
    rsqrt: bool = False
    half_storage: bool = False

    def __post_init__(self) -> None:
        if self.power not in POWER_MODES:
            raise ValueError(f"approx power must be one of {', '.join(POWER_MODES)}, got {self.power!r}")
        if self.cutoff is not None:
            cutoff = float(self.cutoff)
            if not (math.isfinite(cutoff) and 0.0 < cutoff < 1.0):
                raise ValueError(f"approx cutoff threshold must be in (0, 1), got {self.cutoff!r}")
            object.__setattr__(self, "cutoff", cutoff)

    @property
    def is_exact(self) -> bool:
        return self == EXACT

    @property
    def kernel_part(self) -> "Approx":
        """What the kernel compiles (infinite viewer and half storage act on the model and precision)."""
        return Approx(power=self.power, cutoff=self.cutoff, rsqrt=self.rsqrt)

    @property
    def tag(self) -> str:
        """The NAME[,NAME] text that parses back to this (``exact`` when nothing is on)."""
        names = []
        if self.power != "exact":
            names.append(f"pow-{self.power}")
        if self.cutoff is not None:
            names.append("cutoff" if self.cutoff == DEFAULT_CUTOFF else f"cutoff={self.cutoff:g}")
        if self.infinite_viewer:
            names.append("infinite-viewer")
        if self.rsqrt:
            names.append("rsqrt")
        if self.half_storage:
            names.append("half-storage")
        return ",".join(names) or "exact"

    def __str__(self) -> str:
        return self.tag


EXACT = Approx()


def parse(text: str) -> Approx:
    """An Approx from ``NAME[,NAME]`` (see the module docstring); ValueError naming a bad name."""
    if not isinstance(text, str):
        raise TypeError(f"approx must be a string like 'pow-table,cutoff=1e-3', got {text!r}")
    settings: dict = {}
    for raw in text.split(","):
        name = raw.strip().lower()
        if name in ("", "exact"):
            continue
        if name.startswith("pow-") and name[4:] in POWER_MODES[1:]:
            if "power" in settings:
                raise ValueError(f"approx: {settings['power_name']} and {name} both set the power; choose one")
            settings["power"], settings["power_name"] = name[4:], name
        elif name == "cutoff" or name.startswith("cutoff="):
            value = name.partition("=")[2] or str(DEFAULT_CUTOFF)
            try:
                settings["cutoff"] = float(value)
            except ValueError:
                raise ValueError(f"approx: cutoff threshold must be a number, got {value!r}") from None
        elif name == "infinite-viewer":
            settings["infinite_viewer"] = True
        elif name == "rsqrt":
            settings["rsqrt"] = True
        elif name == "half-storage":
            settings["half_storage"] = True
        else:
            raise ValueError(f"approx: unknown name {raw.strip()!r}; known: {', '.join(NAMES)}")
    settings.pop("power_name", None)
    return Approx(**settings)


def as_approx(value) -> Approx:
    """None, an Approx, a ``NAME[,NAME]`` string or a sequence of names, as an Approx."""
    if value is None:
        return EXACT
    if isinstance(value, Approx):
        return value
    if isinstance(value, str):
        return parse(value)
    if isinstance(value, Iterable):
        return parse(",".join(str(item) for item in value))
    raise TypeError(f"approx must be None, an Approx or a string like 'pow-table,cutoff=1e-3', got {value!r}")


def effective(model, precision: str, approx: Approx):
    """(model, precision) a call runs with: infinite viewer and half storage act here."""
    if approx.infinite_viewer and model.local_viewer:
        model = model.replace(local_viewer=False)
    if approx.half_storage:
        precision = "fp16"
    return model, precision


# --------------------------------------------------------------------------------------
# Error bounds (float64, independent of the kernels)


@cache
def table_error_bound(exponent: float) -> float:
    """The largest |table lookup - x^e| over x in [0, 1] (exact interpolation error, float64).

    On each interval [a, b] of the grid j/255 the interpolation error of the convex or
    concave x^e peaks where the slope of x^e equals the chord's, x* = (slope / e)^(1/(e-1));
    this evaluates it there, interval by interval (the last interval, k > 254, is pow).
    """
    e = float(exponent)
    if e in (0.0, 1.0):
        return 0.0
    grid = np.arange(TABLE_SIZE, dtype=np.float64) / (TABLE_SIZE - 1)
    low, high = grid[:-1], grid[1:]
    f_low, f_high = low**e, high**e
    slope = (f_high - f_low) / (high - low)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        peak = (slope / e) ** (1.0 / (e - 1.0))
    peak = np.clip(np.nan_to_num(peak, nan=0.0, posinf=1.0), low, high)
    error = np.abs(f_low + slope * (peak - low) - peak**e)
    return float(error.max())


@cache
def schlick_error_bound(exponent: float) -> float:
    """The largest |x / (e - e x + x) - x^e| over x in [0, 1] (dense grid plus a margin, float64)."""
    e = float(exponent)
    if e in (0.0, 1.0):
        return 0.0
    x = np.linspace(0.0, 1.0, 200_001)
    error = np.abs(x / (e - e * x + x) - x**e).max()
    return float(error) * 1.001 + 1.0e-12  # grid spacing 5e-6: the peak is flat to far below 0.1%


# --------------------------------------------------------------------------------------
# Power tables (host side)


def power_table(exponent: float) -> np.ndarray:
    """(j / 255)^e for j = 0..255 (0^0 = 1, the spec), then e itself, float64."""
    grid = np.arange(TABLE_SIZE, dtype=np.float64) / (TABLE_SIZE - 1)
    return np.append(np.power(grid, float(exponent)), float(exponent))


def attach_power_tables(constants: np.ndarray, exponent_slots: Iterable[int]) -> np.ndarray:
    """Append one power table per exponent slot; each slot then holds its table's offset.

    The kernel's table lookup reads ``constants[offset + k]`` and, beyond the table,
    ``pow(x, constants[offset + 256])``. Offsets are integers far below 2^24 (exact in
    float32). Slots with equal exponents share a table.

    Args:
        constants: the packed constant array (kernels.pack_constants), any float dtype.
        exponent_slots: indices of the shininess and spot exponent values in it.
    """
    slots = list(exponent_slots)
    tables: list[np.ndarray] = []
    offsets: dict[float, int] = {}
    out = constants.copy()
    for slot in slots:
        exponent = float(constants[slot])
        if exponent not in offsets:
            offsets[exponent] = constants.shape[0] + _TABLE_STRIDE * len(tables)
            tables.append(power_table(exponent))
        out[slot] = offsets[exponent]
    if not tables:
        return out
    return np.concatenate([out, np.concatenate(tables).astype(constants.dtype)])
