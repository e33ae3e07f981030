"""Checked conversion of USD attribute values to Python floats, shared by the mapping modules.

Every failure is a ValueError with one line naming where the value came from (a prim path and
an attribute, or a dictionary key), so that the caller only has to add the file name. No
attribute names live here: the mapping modules pass them in.
"""

from __future__ import annotations

import math

__all__ = ["finite_number", "finite_triple", "exact_bool"]


def finite_number(where: str, name: str, value, *, minimum: float | None = None, maximum: float | None = None) -> float:
    """``value`` as a finite float within [minimum, maximum] (each bound optional).

    Args:
        where: the prim path (or dictionary) the value belongs to.
        name: the attribute (or key) name.
        value: what USD returned.
    """
    if isinstance(value, bool) or value is None:
        raise ValueError(f"{where}: {name} must be a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: {name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{where}: {name} must be finite, got {value!r}")
    if minimum is not None and number < minimum:
        raise ValueError(f"{where}: {name} must be >= {minimum:g}, got {number!r}")
    if maximum is not None and number > maximum:
        raise ValueError(f"{where}: {name} must be <= {maximum:g}, got {number!r}")
    return number


def finite_triple(where: str, name: str, value, *, non_negative: bool = True) -> tuple[float, float, float]:
    """``value`` (a Gf.Vec3f, list or tuple) as three finite floats, each >= 0 unless told otherwise."""
    if isinstance(value, (str, bytes)) or value is None:
        raise ValueError(f"{where}: {name} must be 3 numbers, got {value!r}")
    try:
        items = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: {name} must be 3 numbers, got {value!r}") from None
    if len(items) != 3:
        raise ValueError(f"{where}: {name} must have 3 components, got {len(items)}: {value!r}")
    if not all(math.isfinite(v) for v in items):
        raise ValueError(f"{where}: {name} must be finite, got {items!r}")
    if non_negative and any(v < 0.0 for v in items):
        raise ValueError(f"{where}: {name} must be >= 0, got {items!r}")
    return items  # type: ignore[return-value]


def exact_bool(where: str, name: str, value) -> bool:
    """``value`` when it is a bool (USD's ``bool``), else ValueError: 1 or "yes" are not accepted."""
    if not isinstance(value, bool):
        raise ValueError(f"{where}: {name} must be a bool, got {value!r}")
    return value
