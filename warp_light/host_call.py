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
    ``slot`` separates buffers of one dtype that one call uses at once.
    """
    buffers = getattr(_scratch, "buffers", None)
    if buffers is None:
        buffers = _scratch.buffers = {}
    size = rows * columns
    entry = buffers.get((slot, dtype))
    if entry is None or entry[0].size < size:
        buffer = np.empty(size, dtype=dtype)
        entry = buffers[(slot, dtype)] = (buffer, buffer.ctypes.data)
    return entry[0][:size].reshape(rows, columns), entry[1]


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

    def __init__(self, key, kernel, packed, positions, positions64, normals, normalize_on_host, origin, material_index, vertex_color,
                 outputs, scale=1.0):
        self.key = key
        self.kernel = kernel
        self.packed = packed
        self.positions = positions
        self.positions64 = positions64
        self.normals = normals
        self.normalize_on_host = normalize_on_host
        self.origin = origin
        self.scale = scale
        self.material_index = material_index
        self.vertex_color = vertex_color
        self.outputs = tuple((index, out, address(out), out.strides[0]) for index, out in enumerate(outputs, start=7) if out is not None)

    def run(self, start: int, stop: int) -> None:
        """Shade vertices [start, stop): start is a multiple of the lane width."""
        key = self.key
        np_scalar = kernels.scalar_types(key.precision)[2]
        width = precision_tables.lane_width(key.precision)
        count = stop - start
        groups = -(-count // width)
        padded = groups * width
        # Structure of arrays, one row per component, padded to whole lane groups; the
        # rebase (in float64, then narrowed: precision stays where the vertices are) and
        # the transposition are one pass. Padding is zero (a vertex at the origin without
        # a normal: finite), and its results land in the rows past N, dropped.
        rows = 10 if key.vertex_color else 6
        lanes, lanes_address = scratch(rows, padded, np_scalar)
        if count < padded:
            lanes[:, count:] = 0.0
        # (iterating in the order of the (3, n) output, through the (n, 3) input's transposed
        # view, is 2.5x faster than the other way round: measured in docs/performance-levers.md)
        source = self.positions[start:stop].T if self.positions64 is None else self.positions64[:, start:stop]
        origin = self.origin[:, None]
        if self.scale == 1.0:
            np.subtract(source, origin, out=lanes[0:3, :count], dtype=np.float64, casting="unsafe")
        else:  # fp16: scaled to an extent of about 1 in float64 too (kernels.position_scale)
            lanes[0:3, :count] = np.subtract(source, origin, dtype=np.float64) * self.scale
        normals = self.normals[start:stop]
        if self.normalize_on_host:
            with np.errstate(under="ignore"):
                normals = normalize_rows(np.asarray(normals, dtype=np.float64))  # the reference's rule
        np.copyto(lanes[3:6, :count], normals.T, casting="unsafe")
        if key.vertex_color:
            colours = self.vertex_color[start:stop]
            limit = precision_tables.colour_limit(precision_tables.scalar_dtype(key.precision))
            lanes[9, :count] = 1.0
            np.copyto(lanes[6 : 6 + colours.shape[1], :count], np.clip(colours, -limit, limit).T, casting="unsafe")
        state = kernels.launch_state(self.kernel)
        state.set_dim(groups)
        item = lanes.itemsize
        state.set_buffer(0, lanes_address, (rows, groups), (padded * item, width * item))
        if key.indexed_material:
            indices, indices_address = scratch(1, padded, np.int32)
            indices[0, count:] = 0
            indices[0, :count] = self.material_index[start:stop]
            state.set_buffer(1, indices_address, (groups,), (width * 4,))
        state.set_constants(self.packed)
        for index, _, out_address, row in self.outputs:
            state.set_buffer(index, out_address + start * row, (padded,), (row,))
        state.run()
