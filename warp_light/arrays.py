"""The engine's checks of a call's arrays: shapes, dtypes, finiteness, extents (numpy only).

Each raises TypeError or ValueError naming the argument (and for a non-finite value its first
bad row). Small calls are dominated by such overheads, so the checks use as few numpy
reductions as they can: one min and one max per position column (which NaN and Inf reach),
one dot product bounding every normal component.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from . import precision as precision_tables

__all__ = ["check_extent", "check_finite_rows", "column_range", "has_huge_component", "material_index_array", "vertex_array"]



def vertex_array(name: str, value, columns: Sequence[int], count: int | None) -> np.ndarray:
    """A (N, c) numeric array with c in ``columns``, all finite; TypeError/ValueError otherwise."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as error:
        raise TypeError(f"{name} must be an (N, {'|'.join(map(str, columns))}) array of numbers: {error}") from None
    if array.dtype.kind not in "fiu":
        raise TypeError(f"{name} must hold real numbers, got dtype {array.dtype}")
    if array.ndim != 2 or array.shape[1] not in columns:
        raise ValueError(f"{name} must have shape (N, {'|'.join(map(str, columns))}), got {array.shape}")
    if count is not None and array.shape[0] != count:
        raise ValueError(f"{name} must have {count} rows (one per position), got {array.shape[0]}")
    return array


def column_range(array: np.ndarray, block: int = 1024) -> tuple[np.ndarray, np.ndarray]:
    """Per-column minimum and maximum of an (N, 3) array (NaN propagates).

    numpy's axis-0 reduction of an (N, 3) array is ~20x slower than a flat one, so whole
    blocks of rows are reduced as long rows first, and fewer rows (an array of under 16 blocks,
    the blocks' result, the rows after the last block) through a transposed copy, whose rows
    reduce contiguously (4,000 rows: 9 us against 160 us by axis 0).
    """
    array = np.ascontiguousarray(array)
    count, columns = array.shape
    if count < 16 * block:  # below ~20 blocks the transposed copy is the faster (5,000 rows: 9 us against 24 us)
        return _transposed_range(array)
    full = count // block * block
    lows, highs = [], []
    if full:
        blocks = array[:full].reshape(-1, block * columns)
        lows.append(_transposed_range(np.minimum.reduce(blocks, axis=0).reshape(block, columns))[0])
        highs.append(_transposed_range(np.maximum.reduce(blocks, axis=0).reshape(block, columns))[1])
    if full < count:
        low, high = _transposed_range(array[full:])
        lows.append(low)
        highs.append(high)
    return np.min(lows, axis=0), np.max(highs, axis=0)


def _transposed_range(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-column (minimum, maximum) of a few (N, c) rows, by their (c, N) copy."""
    columns_first = np.ascontiguousarray(rows.T)
    return columns_first.min(axis=1), columns_first.max(axis=1)


def check_finite_rows(name: str, array: np.ndarray) -> None:
    """Raise ValueError naming the first row of ``array`` holding NaN or Inf."""
    if array.dtype.kind == "f" and not np.isfinite(array).all():
        row = int(np.argmin(np.isfinite(array).all(axis=1)))
        raise ValueError(f"{name}[{row}] is not finite: {array[row].tolist()}")


def check_extent(extent: float, precision: str) -> None:
    """Rebased positions must fit the precision's kernels (see precision.coordinate_limit);
    ``extent``: the largest distance of a coordinate from the bounding box's centre."""
    limit = precision_tables.coordinate_limit(precision)
    if extent > limit:
        wider = "fp32" if precision == "fp16" else "fp64"
        raise ValueError(
            f"positions extend {extent:.3g} from the centre of their bounding box, beyond what precision "
            f"{precision!r} holds ({limit:.3g}); use precision={wider!r}" + (" or split the mesh" if precision == "fp64" else "")
        )


def has_huge_component(normals: np.ndarray, limit: float) -> bool:
    """Whether some normal component exceeds ``limit`` in magnitude (then normals are normalized
    on the host: their squares would overflow the kernel); ValueError naming the first row
    holding NaN or Inf.

    One dot product of all components bounds them all: a finite sum of squares S means every
    |component| <= sqrt(S). Only when it does not settle the question (S not finite: NaN,
    Inf or an overflow; or sqrt(S) > limit) are the components compared one by one.
    """
    if normals.dtype.kind != "f" or normals.size == 0:
        return False  # integers are finite, and were never normalized on the host
    flat = normals.reshape(-1)
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow or NaN is handled below, not warned about
        # einsum, not np.dot: OpenBLAS threads a dot of more than 10,000 elements, and with the
        # other core busy one of 187,500 took ~11 ms instead of 0.06 ms (the pipeline's calls)
        squares = float(np.einsum("i,i->", flat, flat))
    if math.isfinite(squares) and math.sqrt(squares) <= limit:
        return False
    low, high = value_range(normals)
    if not (math.isfinite(low) and math.isfinite(high)):
        check_finite_rows("normals", normals)
    return max(high, -low) > limit


def value_range(array: np.ndarray) -> tuple[float, float]:
    """(minimum, maximum) of every value of ``array`` as floats (NaN propagates); (0, 0) when empty."""
    if array.size == 0:
        return 0.0, 0.0
    return float(array.min()), float(array.max())


def material_index_array(value, count: int, material_count: int) -> np.ndarray:
    try:
        index = np.asarray(value)
    except (TypeError, ValueError) as error:
        raise TypeError(f"material_index must be an (N,) array of integers: {error}") from None
    if index.dtype.kind not in "iu":
        raise TypeError(f"material_index must hold integers, got dtype {index.dtype}")
    if index.shape != (count,):
        raise ValueError(f"material_index must have shape ({count},), got {index.shape}")
    if count:
        low, high = int(index.min()), int(index.max())
        if low < 0 or high >= material_count:
            row = int(np.argmax((index < 0) | (index >= material_count)))
            raise ValueError(
                f"material_index[{row}] = {int(index[row])} is out of range for {material_count} material(s)"
            )
    return index
