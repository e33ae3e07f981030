"""The engine's host side of one call: per-thread scratch, the arrays' bounds, the lanes a
chunk launches with.

A small call (100 vertices x 1 light) is mostly Python's and numpy's per-call overhead, not
arithmetic (docs/performance-levers.md, issue 15), so each step here costs as few numpy calls as
it can. The positions and normals of a small call of floats are copied once into a transposed
float64 scratch array (:class:`Staged`): its contiguous rows give the positions' bounds in two
reductions and bound the normals in one dot product (float64 squares of narrower floats cannot
overflow: no error state to set), and one subtraction rebases positions and normals together
into the lanes. Buffers and their views are reused per thread with their addresses kept; the
launch's unchanged arguments are not set again (kernels.launch).
"""

from __future__ import annotations

import ctypes
import math
import threading

import numpy as np

from . import arrays, kernels
from . import precision as precision_tables
from .reference import normalize_rows

__all__ = ["Call", "Staged", "has_huge_normal", "position_bounds", "scratch", "stage"]

#: Calls with fewer vertices are staged (arrays.column_range's threshold for plain axis-0
#: reductions, below which those cost more).
SMALL_CALL = 4096
#: Scratch views kept per thread and kind (shapes of calls seen; others are made again).
_VIEWS_KEPT = 64


class _ThreadScratch(threading.local):
    """One thread's buffers (by slot and dtype) and kept views (by kind, then shape)."""

    def __init__(self):
        self.buffers: dict = {}
        self.views: dict = {"staged": {}, "lanes": {}}
        # the origin column of this thread's call (Call): positions' origin, zeros for the normals
        self.origin = np.zeros((6, 1))


_scratch = _ThreadScratch()


def _buffer(slot: str, dtype, size: int) -> np.ndarray:
    """This thread's flat buffer of ``slot`` and ``dtype``, of at least ``size`` elements.

    Fresh arrays of megabytes cost their page faults on every call (1M vertices x 1 light: a
    third of the call); the kernel only reads the lanes during its (synchronous) launch.
    ``slot`` separates buffers of one dtype that one call uses at once. A buffer that grows
    drops the thread's kept views (of the former buffers; views in use keep theirs alive).
    """
    buffers = _scratch.buffers
    buffer = buffers.get((slot, dtype))
    if buffer is None or buffer.size < size:
        buffer = buffers[(slot, dtype)] = np.empty(size, dtype=dtype)
        for views in _scratch.views.values():
            views.clear()
    return buffer


def _keep(views: dict, key, view):
    if len(views) >= _VIEWS_KEPT:
        views.clear()
    views[key] = view
    return view


def scratch(rows: int, columns: int, dtype, slot: str) -> tuple[np.ndarray, int]:
    """A (rows, columns) array of ``dtype`` reused by this thread from call to call (``slot``: its
    use, one buffer each), and its address."""
    buffer = _buffer(slot, dtype, rows * columns)
    return buffer[: rows * columns].reshape(rows, columns), buffer.ctypes.data


def address(array: np.ndarray) -> int:
    """The address of a writable array's first element (cheaper than ``array.ctypes.data``)."""
    return ctypes.addressof(ctypes.c_char.from_buffer(array))


class Staged:
    """A small call's positions and normals as one transposed (6, N) float64 scratch array.

    Attributes:
        rows: (6, N): positions in rows 0-2, normals in rows 3-5.
        positions, normals: views of rows 0-2 and 3-5; normals_flat: the normals' rows as one
            (3N,) view.
    """

    __slots__ = ("rows", "positions", "normals", "normals_flat")

    def __init__(self, buffer: np.ndarray, count: int):
        self.rows = buffer[: 6 * count].reshape(6, count)
        self.positions, self.normals = self.rows[0:3], self.rows[3:6]
        self.normals_flat = buffer[3 * count : 6 * count]


def stage(positions: np.ndarray, normals: np.ndarray) -> Staged | None:
    """This thread's Staged copy of a small call's (N, 3) float positions and normals (valid
    until its next call), or None (large calls, other dtypes).

    float16, float32 and float64 convert to float64 exactly, so the copy's bounds, rebase and
    narrowing are those of the arrays; integers and longer floats keep the general path.
    """
    count = positions.shape[0]
    if count >= SMALL_CALL or positions.dtype.char not in "efd" or normals.dtype.char not in "efd":
        return None
    staged = _scratch.views["staged"].get(count)
    if staged is None:
        buffer = _buffer("staged", np.float64, 6 * count)
        staged = _keep(_scratch.views["staged"], count, Staged(buffer, count))
    np.copyto(staged.positions, positions.T)
    np.copyto(staged.normals, normals.T)
    return staged


def position_bounds(positions: np.ndarray, staged: Staged | None) -> tuple[list, list]:
    """(per-column minima, maxima) of (N, 3) positions as Python numbers (NaN and Inf reach them)."""
    if staged is not None:
        rows = staged.positions
        return np.minimum.reduce(rows, axis=1).tolist(), np.maximum.reduce(rows, axis=1).tolist()
    low, high = arrays.column_range(positions)
    return low.tolist(), high.tolist()


def has_huge_normal(normals: np.ndarray, staged: Staged | None, limit: float) -> bool:
    """arrays.has_huge_component(normals, limit), settled by the staged copy's sum of squares
    when the normals are narrower than float64 (their float64 squares cannot overflow)."""
    if staged is not None and normals.dtype.char != "d":
        flat = staged.normals_flat
        squares = float(np.dot(flat, flat))
        if math.isfinite(squares) and math.sqrt(squares) <= limit:
            return False
    return arrays.has_huge_component(normals, limit)  # the exact check, and the error naming the row


class LaneViews:
    """This thread's scratch lanes of one chunk shape, and the views a chunk fills.

    Attributes:
        lanes: (rows, padded) array: positions (rows 0-2), normals (3-5), vertex colours (6-9).
        address: its first element's address.
        padding: the columns past the chunk's vertices (zeroed per chunk), or None.
        vertices, positions, normals: views of rows 0-5, 0-2 and 3-5 for the chunk's vertices.
        shape, strides: the lanes as the kernel's (rows, groups) array of W-lane vectors.
        width: W, the vertices of a lane group.
    """

    __slots__ = ("width", "lanes", "address", "padding", "vertices", "positions", "normals", "shape", "strides")

    def __init__(self, buffer: np.ndarray, rows: int, count: int, width: int):
        groups = -(-count // width)
        padded = groups * width
        self.width = width
        self.lanes = buffer[: rows * padded].reshape(rows, padded)
        self.address = buffer.ctypes.data
        self.padding = self.lanes[:, count:] if count < padded else None
        self.vertices, self.positions, self.normals = self.lanes[0:6, :count], self.lanes[0:3, :count], self.lanes[3:6, :count]
        item = self.lanes.itemsize
        self.shape, self.strides = (rows, groups), (padded * item, width * item)


def lane_views(precision: str, rows: int, count: int) -> LaneViews:
    """This thread's LaneViews of a chunk shape (kept: a small call's slicing costs as much as its kernel)."""
    key = (precision, rows, count)
    views = _scratch.views["lanes"].get(key)
    if views is None:
        width = precision_tables.lane_width(precision)
        buffer = _buffer("lanes", kernels.scalar_types(precision)[2], rows * -(-count // width) * width)
        views = _keep(_scratch.views["lanes"], key, LaneViews(buffer, rows, count, width))
    return views


class Call:
    """Everything one shade call launches with; ``run(start, stop)`` shades one chunk.

    Args:
        key: the plan's feature key.
        kernel: its lanes kernel.
        packed: the call's constants (engine._Packed: constants, layout, points64).
        positions, normals: (N, 3) arrays of the call.
        staged: their Staged copy (stage), or None.
        normalize_on_host: normals are normalized here (float64) before they are narrowed.
        origin: the local origin (x, y, z) positions are rebased on, in float64.
        material_index, vertex_color: the call's optional arrays, or None.
        outputs: (kernel argument index, array of whole lane groups) of each output: 7 the
            colour, 8 the primary and 9 the secondary colour.
        scale: the power of two rebased positions are multiplied by (fp16; else 1).
    """

    __slots__ = ("key", "kernel", "packed", "positions", "staged", "normals", "normalize_on_host", "origin", "scale",
                 "material_index", "vertex_color", "outputs")

    def __init__(self, key, kernel, packed, positions, staged, normals, normalize_on_host, origin, material_index, vertex_color,
                 outputs, scale=1.0):
        self.key = key
        self.kernel = kernel
        self.packed = packed
        self.positions = positions
        self.staged = staged
        self.normals = normals
        self.normalize_on_host = normalize_on_host
        # a (6, 1) column: the origin, then zeros for the normals (n - 0 = n exactly, -0 included);
        # this thread's, read by the chunks while the thread waits for them
        self.origin = column = _scratch.origin
        column[0, 0], column[1, 0], column[2, 0] = origin
        self.scale = scale
        self.material_index = material_index
        self.vertex_color = vertex_color
        # (argument index, array, address, row stride) of each output the kernel writes
        self.outputs = [(index, out, address(out), out.strides[0]) for index, out in outputs]

    def run(self, start: int, stop: int) -> None:
        """Shade vertices [start, stop): start is a multiple of the lane width."""
        key = self.key
        count = stop - start
        # Structure of arrays, one row per component, padded to whole lane groups; the
        # rebase (in float64, then narrowed: precision stays where the vertices are) and
        # the transposition are one pass. Padding is zero (a vertex at the origin without
        # a normal: finite), and its results land in the rows past N, dropped.
        views = lane_views(key.precision, 10 if key.vertex_color else 6, count)
        width = views.width
        if views.padding is not None:
            views.padding.fill(0)
        staged = self.staged
        whole = start == 0 and stop == self.positions.shape[0]
        if staged is not None and self.scale == 1.0 and not self.normalize_on_host:
            np.subtract(staged.rows if whole else staged.rows[:, start:stop], self.origin, out=views.vertices, casting="unsafe")
        else:
            # (iterating in the order of the (3, n) output, through the (n, 3) input's transposed
            # view, is 2.5x faster than the other way round: measured in docs/performance-levers.md)
            if staged is None:
                source = self.positions[start:stop].T
            else:
                source = staged.positions if whole else staged.positions[:, start:stop]
            if self.scale == 1.0:
                np.subtract(source, self.origin[:3], out=views.positions, dtype=np.float64, casting="unsafe")
            else:  # fp16: scaled to an extent of about 1 in float64 too (kernels.position_scale)
                views.positions[...] = np.subtract(source, self.origin[:3], dtype=np.float64) * self.scale
            normals = self.normals[start:stop]
            if self.normalize_on_host:
                with np.errstate(under="ignore"):
                    normals = normalize_rows(np.asarray(normals, dtype=np.float64))  # the reference's rule
            np.copyto(views.normals, normals.T, casting="unsafe")
        if key.vertex_color:
            lanes = views.lanes
            colours = self.vertex_color[start:stop]
            limit = precision_tables.colour_limit(precision_tables.scalar_dtype(key.precision))
            lanes[9, :count] = 1.0
            np.copyto(lanes[6 : 6 + colours.shape[1], :count], np.clip(colours, -limit, limit).T, casting="unsafe")
        state = kernels.launch_state(self.kernel)
        groups = views.shape[1]
        padded = groups * width
        state.set_dim(groups)
        state.set_buffer(0, views.address, views.shape, views.strides)
        if key.indexed_material:
            indices, indices_address = scratch(1, padded, np.int32, slot="material_index")
            indices[0, count:] = 0
            indices[0, :count] = self.material_index[start:stop]
            state.set_buffer(1, indices_address, (groups,), (width * 4,))
        state.set_constants(self.packed)
        for index, _, out_address, row in self.outputs:
            state.set_buffer(index, out_address + start * row, (padded,), (row,))
        state.run()
