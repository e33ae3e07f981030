"""The values of a UsdLux light's attributes, read and checked: numbers, colours, its colour C.

Attributes are read through the UsdLux getters; an attribute without an authored value falls
back to its pre-21.02 name (without the ``inputs:`` prefix) when that one is authored. Every
failure is a ValueError naming the prim path and the attribute (the pipeline adds the file).
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

from pxr import Usd, UsdLux

from .values import exact_bool, finite_number, finite_triple

__all__ = ["read_attribute", "schema_number", "custom_triple", "scale", "light_color"]

Warn = Callable[[str], None]


# ---------------------------------------------------------------------------------------------
# Reading and checking attribute values


def read_attribute(attr: Usd.Attribute, time) -> tuple[str, object]:
    """(name read, value) of a schema attribute: authored, else its pre-21.02 name, else fallback."""
    prim = attr.GetPrim()
    if attr.HasAuthoredValue():
        return attr.GetName(), attr.Get(time)
    legacy_name = attr.GetName().removeprefix("inputs:")
    legacy = prim.GetAttribute(legacy_name)
    if legacy and legacy.HasAuthoredValue():
        return legacy_name, legacy.Get(time)
    value = attr.Get(time)
    if value is None:  # a value block: the schema's fallback applies
        value = prim.GetPrimDefinition().GetAttributeFallbackValue(attr.GetName())
    return attr.GetName(), value


def schema_number(path: str, attr: Usd.Attribute, time, *, minimum: float | None = None) -> float:
    name, value = read_attribute(attr, time)
    return finite_number(path, name, value, minimum=minimum)


def custom_triple(prim: Usd.Prim, name: str, time, default: tuple[float, float, float]) -> tuple[float, float, float]:
    """A custom float3/color3f attribute (gl:...), or ``default`` when it has no value."""
    attr = prim.GetAttribute(name)
    value = attr.Get(time) if attr else None
    if value is None:
        return default
    return finite_triple(str(prim.GetPath()), name, value)


def scale(color: Sequence[float], factor: float, what: str = "") -> tuple[float, float, float]:
    """color x factor; ValueError "``what`` overflows" when a product is beyond float64."""
    scaled = (color[0] * factor, color[1] * factor, color[2] * factor)
    if not all(math.isfinite(c) for c in scaled):
        raise ValueError(f"{what} overflows ({tuple(color)!r} x {factor!r})")
    return scaled


# ---------------------------------------------------------------------------------------------
# Colour


def _blackbody(path: str, name: str, temperature: float, warn: Warn) -> tuple[float, float, float]:
    """UsdLux's own blackbody colour (normalized to luminance 1), as Storm applies it."""
    blackbody = getattr(UsdLux, "BlackbodyTemperatureAsRgb", None)
    if blackbody is None:  # usd-core without the binding: the temperature cannot be honoured
        warn(f"{path}: {name} ignored: this usd-core lacks UsdLux.BlackbodyTemperatureAsRgb")
        return (1.0, 1.0, 1.0)
    return tuple(float(c) for c in blackbody(temperature))  # type: ignore[return-value]


def light_color(prim: Usd.Prim, time, warn: Warn) -> tuple[float, float, float]:
    """C = color x intensity x 2^exposure (x blackbody(colorTemperature) when enabled), RGB."""
    path = str(prim.GetPath())
    api = UsdLux.LightAPI(prim)
    name, value = read_attribute(api.GetColorAttr(), time)
    color = finite_triple(path, name, value)
    intensity = schema_number(path, api.GetIntensityAttr(), time, minimum=0.0)
    exposure = schema_number(path, api.GetExposureAttr(), time)
    try:
        gain = intensity * 2.0**exposure
    except OverflowError:
        gain = math.inf
    if not math.isfinite(gain):
        raise ValueError(f"{path}: inputs:intensity x 2^inputs:exposure overflows ({intensity!r} x 2^{exposure!r})")
    name, value = read_attribute(api.GetEnableColorTemperatureAttr(), time)
    if exact_bool(path, name, value):
        name, value = read_attribute(api.GetColorTemperatureAttr(), time)
        temperature = finite_number(path, name, value, minimum=0.0)
        tint = _blackbody(path, name, temperature, warn)
        color = (color[0] * tint[0], color[1] * tint[1], color[2] * tint[2])
    return scale(color, gain, f"{path}: inputs:color x inputs:intensity x 2^inputs:exposure")
