"""The engine's host side of one call: per-thread scratch, the positions' bounds, the lanes a
chunk launches with.

A small call (100 vertices x 1 light) is mostly this Python and numpy's per-call overhead, not
arithmetic (docs/performance-levers.md, issue 15), so each step here costs as few numpy calls as
it can: positions of a small call are copied once into a transposed float64 scratch array, whose
contiguous rows give the bounds in two reductions and are then rebased into the lanes; buffers
are reused per thread with their addresses kept; the launch's unchanged arguments are not set
again (kernels.launch).
"""

from __future__ import annotations

import ctypes
import threading

import numpy as np

from . import arrays, kernels
from . import precision as precision_tables
from .reference import normalize_rows

__all__ = ["Call", "position_bounds", "scratch"]

#: Calls with fewer vertices take their bounds from a transposed float64 copy of the positions
#: (arrays.column_range's threshold for plain axis-0 reductions, below which those cost more).
SMALL_CALL = 4096

_scratch = threading.local()


def scratch(rows: int, columns: int, dtype, slot: str = "lanes") -> tuple[np.ndarray, int]:
    """A (rows, columns) array of ``dtype`` reused by this thread from call to call, and its address.

    Fresh arrays of megabytes cost their page faults on every call (1M vertices x 1 light: a
    third of the call); the kernel only reads the lanes during its (synchronous) launch.
    ``slot`` separates buffers of one dtype that one call uses at once. The views of the
    shapes asked for are kept too (making one is a quarter of a microsecond).
    """
    views = getattr(_scratch, "views", None)
    if views is None:
        views = _scratch.views = {}
        _scratch.buffers = {}
    view = views.get((slot, dtype, rows, columns))
    if view is not None:
        return view
    buffers = _scratch.buffers
    size = rows * columns
    buffer = buffers.get((slot, dtype))
    if buffer is None or buffer.size < size:
        buffer = buffers[(slot, dtype)] = np.empty(size, dtype=dtype)
        views.clear()  # views of the former buffers: dropped with them
    if len(views) >= _VIEWS_KEPT:
        views.clear()
    view = views[(slot, dtype, rows, columns)] = (buffer[:size].reshape(rows, columns), buffer.ctypes.data)
    return view


#: Scratch views kept per thread (shapes of calls seen; more are made again).
_VIEWS_KEPT = 64


def address(array: np.ndarray) -> int:
    """The address of a writable array's first element (cheaper than ``array.ctypes.data``)."""
    return ctypes.addressof(ctypes.c_char.from_buffer(array))


def position_bounds(positions: np.ndarray) -> tuple[list, list, np.ndarray | None]:
    """(per-column minima, maxima) of (N, 3) positions as Python numbers (NaN and Inf reach
    them), and for a small call of floats the positions as a transposed (3, N) float64 scratch
    array (this thread's: valid until its next call), else None.

    A float64 copy holds every float exactly, so its bounds and its rebase are those of the
    positions; integers keep arrays.column_range (their bounds stay exact integers).
    """
    count = positions.shape[0]
    if count < SMALL_CALL and positions.dtype.kind == "f":
        positions64, _ = scratch(3, count, np.float64, slot="positions64")
        np.copyto(positions64, positions.T)
        return np.minimum.reduce(positions64, axis=1).tolist(), np.maximum.reduce(positions64, axis=1).tolist(), positions64
    low, high = arrays.column_range(positions)
    return low.tolist(), high.tolist(), None


class LaneViews:
    """This thread's scratch lanes of one chunk shape, and the views a chunk fills.

    Attributes:
        lanes: (rows, padded) array: positions (rows 0-2), normals (3-5), vertex colours (6-9).
        address: its first element's address.
        padding: the columns past the chunk's vertices (zeroed per chunk), or None.
        positions, normals: the rows' views of the chunk's vertices.
        shape, strides: the lanes as the kernel's (rows, groups) array of W-lane vectors.
    """

    __slots__ = ("lanes", "address", "padding", "positions", "normals", "shape", "strides")

    def __init__(self, np_scalar, rows: int, count: int, width: int):
        groups = -(-count // width)
        padded = groups * width
        self.lanes, self.address = scratch(rows, padded, np_scalar)
        self.padding = self.lanes[:, count:] if count < padded else None
        self.positions = self.lanes[0:3, :count]
        self.normals = self.lanes[3:6, :count]
        item = self.lanes.itemsize
        self.shape, self.strides = (rows, groups), (padded * item, width * item)


def lane_views(np_scalar, rows: int, count: int, width: int) -> LaneViews:
    """This thread's LaneViews of a chunk shape (kept: a small call's slicing costs as much as its kernel)."""
    kept = getattr(_scratch, "lane_views", None)
    if kept is None:
        kept = _scratch.lane_views = {}
    views = kept.get((np_scalar, rows, count))
    # views of a scratch buffer since replaced (grown) are not reused
    if views is None or views.lanes.base is not _scratch.buffers[("lanes", np_scalar)]:
        if len(kept) >= _VIEWS_KEPT:
            kept.clear()
        views = kept[(np_scalar, rows, count)] = LaneViews(np_scalar, rows, count, width)
    return views


class Call:
    """Everything one shade call launches with; ``run(start, stop)`` shades one chunk.

    Args:
        key: the plan's feature key.
        kernel: its lanes kernel.
        packed: the call's constants (engine._Packed: constants, layout, points64).
        positions, normals: (N, 3) arrays of the call.
        positions64: the positions as a transposed (3, N) float64 array (position_bounds), or None.
        normalize_on_host: normals are normalized here (float64) before they are narrowed.
        origin: the local origin (3,) positions are rebased on, in float64.
        material_index, vertex_color: the call's optional arrays, or None.
        outputs: (colour, primary, secondary) arrays of whole lane groups, or None each.
        scale: the power of two rebased positions are multiplied by (fp16; else 1).
    """

    __slots__ = ("key", "kernel", "packed", "positions", "positions64", "normals", "normalize_on_host", "origin", "scale",
                 "material_index", "vertex_color", "outputs")

    def __init__(self, key, kernel, packed, positions, positions64, normals, normalize_on_host, origin, material_index, vertex_color,
                 outputs, scale=1.0):
        self.key = key
        self.kernel = kernel
        self.packed = packed
        self.positions = positions
        self.positions64 = positions64
        self.normals = normals
        self.normalize_on_host = normalize_on_host
        self.origin = np.array(origin)[:, None]
        self.scale = scale
        self.material_index = material_index
        self.vertex_color = vertex_color
        # (argument index, array, address, row stride) of each output the kernel writes
        self.outputs = [(index, out, address(out), out.strides[0]) for index, out in zip((7, 8, 9), outputs) if out is not None]

    def run(self, start: int, stop: int) -> None:
        """Shade vertices [start, stop): start is a multiple of the lane width."""
        key = self.key
        width = precision_tables.lane_width(key.precision)
        count = stop - start
        # Structure of arrays, one row per component, padded to whole lane groups; the
        # rebase (in float64, then narrowed: precision stays where the vertices are) and
        # the transposition are one pass. Padding is zero (a vertex at the origin without
        # a normal: finite), and its results land in the rows past N, dropped.
        views = lane_views(kernels.scalar_types(key.precision)[2], 10 if key.vertex_color else 6, count, width)
        lanes = views.lanes
        if views.padding is not None:
            views.padding.fill(0)
        # (iterating in the order of the (3, n) output, through the (n, 3) input's transposed
        # view, is 2.5x faster than the other way round: measured in docs/performance-levers.md)
        if self.positions64 is None:
            source = self.positions[start:stop].T
        else:
            source = self.positions64 if start == 0 and stop == self.positions64.shape[1] else self.positions64[:, start:stop]
        if self.scale == 1.0:
            np.subtract(source, self.origin, out=views.positions, dtype=np.float64, casting="unsafe")
        else:  # fp16: scaled to an extent of about 1 in float64 too (kernels.position_scale)
            views.positions[...] = np.subtract(source, self.origin, dtype=np.float64) * self.scale
        normals = self.normals[start:stop]
        if self.normalize_on_host:
            with np.errstate(under="ignore"):
                normals = normalize_rows(np.asarray(normals, dtype=np.float64))  # the reference's rule
        np.copyto(views.normals, normals.T, casting="unsafe")
        if key.vertex_color:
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
            indices, indices_address = scratch(1, padded, np.int32)
            indices[0, count:] = 0
            indices[0, :count] = self.material_index[start:stop]
            state.set_buffer(1, indices_address, (groups,), (width * 4,))
        state.set_constants(self.packed)
        for index, _, out_address, row in self.outputs:
            state.set_buffer(index, out_address + start * row, (padded,), (row,))
        state.run()
