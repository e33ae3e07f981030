"""Bounds of a mesh's arrays for culling (warp_light.culling): the box of the positions and the
per-axis bounds and cone of the unit normals, in whole-array numpy passes.

Pure numpy: no Warp, no USD.
"""

from __future__ import annotations

import math
import weakref

import numpy as np

from .arrays import column_range

def _floats(vector) -> tuple[float, float, float]:
    return (float(vector[0]), float(vector[1]), float(vector[2]))


#: Rows reduced together as one long row by ``_column_reduce``.
_REDUCE_BLOCK = 256


def _column_reduce(ufunc: np.ufunc, rows: np.ndarray) -> np.ndarray:
    """``ufunc`` (here np.add: the unit rows' sums; minima and maxima are arrays.column_range)
    over the rows of a C-ordered (N, 3) float array, per column.

    numpy's axis-0 reduction of an (N, 3) array is many times slower than a flat one, and a
    transposed copy costs a fresh array: blocks of rows are reduced as long rows instead (no copy)."""
    rows = np.ascontiguousarray(rows)
    count, columns = rows.shape
    full = count // _REDUCE_BLOCK * _REDUCE_BLOCK
    parts = []
    if full:
        blocks = rows[:full].reshape(-1, _REDUCE_BLOCK * columns)
        parts.append(ufunc.reduce(ufunc.reduce(blocks, axis=0).reshape(_REDUCE_BLOCK, columns), axis=0))
    if full < count:
        parts.append(ufunc.reduce(rows[full:], axis=0))
    return parts[0] if len(parts) == 1 else ufunc(parts[0], parts[1])


def _unit_columns(columns: np.ndarray) -> np.ndarray:
    """The directions of the non-zero columns of a (3, N) array (zero columns left out),
    without a length threshold. Columns whose squared length under- or overflows float64 are
    scaled by their largest component first (rare, so only those pay for it)."""
    x, y, z = columns
    with np.errstate(over="ignore", under="ignore"):  # such columns take the scaled path below
        squared = x * x + y * y + z * z
    plain = (squared > 0.0) & (squared < math.inf)
    if plain.all():
        return columns * (1.0 / np.sqrt(squared))
    units = columns[:, plain] * (1.0 / np.sqrt(squared[plain]))
    odd = ~plain & (np.abs(columns).max(axis=0) > 0.0)
    if odd.any():
        scaled = columns[:, odd] / np.abs(columns[:, odd]).max(axis=0)
        units = np.concatenate([units, scaled / np.sqrt((scaled * scaled).sum(axis=0))], axis=1)
    return units


def _unit(vector) -> np.ndarray:
    vector = np.asarray(vector, dtype=np.float64)
    largest = float(np.abs(vector).max())
    if largest == 0.0:
        return np.zeros(3)
    scaled = vector / largest
    return scaled / math.sqrt(float(scaled @ scaled))


def _angle(a, b) -> float:
    """The angle between two non-zero vectors in radians, accurate near 0 and pi (atan2 form)."""
    ax, ay, az = (float(c) for c in a)
    bx, by, bz = (float(c) for c in b)
    cross = math.hypot(ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx)  # (np.cross is slow on 3-vectors)
    return math.atan2(cross, ax * bx + ay * by + az * bz)


def _box_part(positions: np.ndarray) -> tuple:
    """(low, high, center, radius) of (N, 3) float rows (N > 0)."""
    # min and max are exact in the input's own type: no float64 copy of the points
    return _box_of_range(*column_range(positions))


def _box_of_range(low, high) -> tuple:
    """(low, high, center, radius) of the per-column extremes of some rows (3 numbers each).

    Python floats: the same float64 operations as numpy's on 3-vectors, without their
    per-call overhead (a mesh's box is made per frame)."""
    low, high = _floats(low), _floats(high)
    center = tuple((a + b) * 0.5 for a, b in zip(low, high))
    radius = 0.5 * math.hypot(*(b - a for a, b in zip(low, high)))  # the box's half diagonal: no pass over the points
    return (low, high, center, radius)


def _normal_part(given, back_facing, unit_normals: bool) -> tuple:
    """(normal_low, normal_high, normal_axis, normal_angle, has_normals) of the normals a mesh is
    shaded with (``MeshBounds.from_arrays``' rules)."""
    normals = _float_rows(given)
    if back_facing is not None:
        normals = np.where(np.asarray(back_facing, dtype=bool)[:, None], -normals, normals)
    if unit_normals:
        # the bounds of an (N, 3) float64 array are kept for it (its rows are bounded as given)
        owner = given if back_facing is None and isinstance(given, np.ndarray) and given.dtype == np.float64 and given.ndim == 2 else None
        normal_part = _unit_rows_bounds(normals, owner)
        if normal_part is not None:
            return normal_part
    normal_part = _normal_bounds(normals)
    if normal_part is None:
        zero = (0.0, 0.0, 0.0)
        return (zero, zero, zero, math.pi, False)
    return normal_part


def _float_rows(rows) -> np.ndarray:
    """An (N, 3) C-ordered array of a floating type (float32 and float64 kept as they are:
    the bounds convert a block at a time)."""
    rows = np.asarray(rows)
    if rows.dtype not in (np.float32, np.float64):
        rows = rows.astype(np.float64)
    return np.ascontiguousarray(rows.reshape(-1, 3))


#: Rows per block in the normal bounds: a block's float64 temporaries (a few of 3 x 8 bytes a
#: row) stay in the core's cache, where whole-array temporaries of a big mesh cost their page
#: faults each time (250,000 rows: several 6 MB arrays).
_NORMAL_BLOCK = 8192


_ONES = np.ones(3)


def _normal_bounds(normals: np.ndarray) -> tuple | None:
    """(normal_low, normal_high, normal_axis, normal_angle, True) of the non-zero rows of an
    (N, 3) float array, or None when every row is zero.

    Two passes over blocks of rows. The first normalizes each block (in float64), sums its
    unit rows (the cone's axis) and bounds them per axis, keeping each row's inverse length;
    the second finds the row farthest from the axis from (row . axis) x inverse length. A block
    with a zero row, or one whose squared length under- or overflows, keeps its unit rows as
    ``_unit_columns`` makes them instead (rare)."""
    count = normals.shape[0]
    total = np.zeros(3)
    lows, highs, blocks = [], [], []  # blocks: (start, inverse lengths or None, unit columns or None)
    for start in range(0, count, _NORMAL_BLOCK):
        rows = np.asarray(normals[start:start + _NORMAL_BLOCK], dtype=np.float64)
        with np.errstate(over="ignore", under="ignore"):  # such rows take _unit_columns below
            squared = (rows * rows) @ _ONES
        if ((squared > 0.0) & (squared < math.inf)).all():
            inverse = 1.0 / np.sqrt(squared)
            units = rows * inverse[:, None]
            total += _column_reduce(np.add, units)
            low, high = column_range(units)
            blocks.append((start, inverse, None))
        else:
            columns = _unit_columns(np.ascontiguousarray(rows.T))
            if columns.shape[1] == 0:
                continue
            total += columns.sum(axis=1)
            low, high = columns.min(axis=1), columns.max(axis=1)
            blocks.append((start, None, columns))
        lows.append(low)
        highs.append(high)
    if not blocks:
        return None
    if np.abs(total).max() > 0.0:
        axis = _unit(total)
    else:  # the unit rows cancel: any of them is an axis (the cone is then the whole sphere)
        start, inverse, columns = blocks[0]
        axis = normals[start] * inverse[0] if columns is None else columns[:, 0]
    # the largest angle from the axis is at the smallest cosine; its angle by atan2 of the
    # perpendicular and parallel parts (accurate for narrow cones, unlike arccos), plus
    # 1e-7 rad for rows whose cosines tie within rounding (they differ by < 1.5e-8 rad)
    widest, smallest = None, math.inf
    for start, inverse, columns in blocks:
        if columns is None:
            rows = np.asarray(normals[start:start + inverse.shape[0]], dtype=np.float64)
            cosines = (rows @ axis) * inverse
            row = int(np.argmin(cosines))
            candidate = rows[row] * inverse[row]
        else:
            cosines = axis @ columns
            row = int(np.argmin(cosines))
            candidate = columns[:, row]
        if cosines[row] < smallest:
            smallest, widest = float(cosines[row]), candidate
    angle = min(_angle(widest, axis) + 1e-7, math.pi)
    return (_floats(np.min(lows, axis=0)), _floats(np.max(highs, axis=0)), _floats(axis), angle, True)


def _row_dots(rows: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """rows @ vector for (N, 3) rows, a block of rows at a time: OpenBLAS threads a product of
    a few hundred thousand rows, and with the other core busy its threads' wake-up costs
    milliseconds (250,000 rows: 14 ms against 0.35 ms in one thread, measured under load)."""
    if rows.shape[0] <= _DOT_BLOCK:
        return rows @ vector
    out = np.empty(rows.shape[0], dtype=np.result_type(rows.dtype, vector.dtype))
    for start in range(0, rows.shape[0], _DOT_BLOCK):
        np.matmul(rows[start:start + _DOT_BLOCK], vector, out=out[start:start + _DOT_BLOCK])
    return out


#: Rows per product in ``_row_dots`` (OpenBLAS runs 40,000 rows in one thread).
_DOT_BLOCK = 32768


#: Normal bounds of unit rows by the id of the array they were taken from (weakly held: an entry
#: goes with its array), so that a mesh whose normals do not change over frames (only its points
#: are animated) is not bounded again.
_UNIT_ROWS_BOUNDS: dict[int, tuple] = {}


def _unit_rows_bounds(normals: np.ndarray, owner: np.ndarray | None) -> tuple | None:
    """(normal_low, normal_high, normal_axis, normal_angle, has_normals) of (N, 3) rows that
    are unit or zero (``from_arrays(unit_normals=True)``), or None when some row may be zero (a
    zero row would widen the box to 0 and could be taken for the widest row of the cone: the
    general path leaves zero rows out). ``owner``: the caller's array whose rows ``normals``
    are (a view), or None; the bounds are kept for it, and the same array object is taken to
    hold the same rows again (MeshInputs' normals are never written after they are made)."""
    key = id(owner)
    if owner is not None:
        entry = _UNIT_ROWS_BOUNDS.get(key)
        if entry is not None and entry[0]() is owner:
            return entry[1]
    mean = _column_reduce(np.add, normals)
    if not np.abs(mean).max() > 0.0:
        return None
    axis = _unit(mean)
    cosines = _row_dots(normals, axis)
    widest_row = int(np.argmin(cosines))
    # a zero row has a cosine of exactly 0; a unit row almost never has (exactly perpendicular)
    if cosines[widest_row] <= 0.0 and (cosines == 0.0).any():
        return None
    angle = min(_angle(normals[widest_row], axis) + 1e-7, math.pi)
    normal_low, normal_high = column_range(normals)
    result = (_floats(normal_low), _floats(normal_high), _floats(axis), angle, True)
    if owner is not None:
        _UNIT_ROWS_BOUNDS[key] = (weakref.ref(owner, lambda _, key=key: _UNIT_ROWS_BOUNDS.pop(key, None)), result)
    return result
