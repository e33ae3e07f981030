"""The engine's host side of one call: per-thread scratch, the arrays' bounds, the launch arguments
of a chunk.

fp32 and fp64 kernels read the caller's (N, 3) positions and normals themselves (kernels.inputs:
the float64 rebase, the narrowing, the last group's tail and the normals' bound are in the
kernel), so a call's host work is the positions' bounds (the local origin, finiteness) and the
launch: the transposition into padded lanes, a tenth of a large call, is gone
(docs/performance-levers.md, issue 15). The normals are checked on the host only when the kernel
flags a chunk (a component beyond the precision's limit, or not finite: the error then names the
row, or the call runs again with normals normalized on the host).

fp16 kernels read lanes prepared here: rebased, scaled to about 1 and normalized on the host.

A small call (100 vertices x 1 light) is mostly Python's and numpy's per-call overhead, not
arithmetic, so each step here costs as few numpy calls as it can: the positions of a small call
of floats are copied once into a transposed float64 scratch array (:class:`Staged`), whose
contiguous rows give their bounds in two reductions (fp16: the normals too, bounded by one dot
product, and one subtraction rebases both into the lanes). Buffers and their views are reused per
thread with their addresses kept; the launch's unchanged arguments are not set again
(kernels.launch).
"""

from __future__ import annotations

import ctypes
import math
import threading

import numpy as np

from . import arrays, kernels
from . import precision as precision_tables
from .kernels import extent
from .kernels.inputs import NORMALS_WIDE, POSITIONS_WIDE
from .reference import normalize_rows

__all__ = ["BOUNDS_KERNEL_ROWS", "Call", "Flags", "Staged", "data_address", "has_huge_normal", "kernel_input", "position_bounds", "scratch", "stage"]

#: Calls with fewer vertices are staged (arrays.column_range's threshold for plain axis-0
#: reductions, below which those cost more).
SMALL_CALL = 4096
#: Calls of at least this many C-contiguous float32 or float64 positions take their bounds from
#: kernels.extent (one pass) instead of numpy (two).
BOUNDS_KERNEL_ROWS = 65_536
#: Scratch views kept per thread and kind (shapes of calls seen; others are made again).
_VIEWS_KEPT = 64


class _ThreadScratch(threading.local):
    """One thread's buffers (by slot and dtype) and kept views (by kind, then shape)."""

    def __init__(self):
        self.buffers: dict = {}
        self.views: dict = {"staged": {}, "lanes": {}}
        # the origin column of this thread's call (Call): positions' origin, zeros for the normals
        self.origin = np.zeros((6, 1))
        # the flag of this thread's single-chunk calls (Flags), and its address
        self.flag = np.zeros(1, dtype=np.int32)
        self.flag_address = self.flag.ctypes.data
        # kernels.extent's output: minima, maxima, the non-finite flag
        self.bounds = np.zeros(7)
        self.bounds_address = self.bounds.ctypes.data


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


def data_address(array: np.ndarray) -> int:
    """The address of a C-contiguous array's first element, writable or not."""
    try:
        return ctypes.addressof(ctypes.c_char.from_buffer(array))
    except (TypeError, ValueError):  # read-only (or empty)
        return array.ctypes.data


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


def stage(positions: np.ndarray, normals: np.ndarray | None) -> Staged | None:
    """This thread's Staged copy of a small call's (N, 3) float positions and normals (valid
    until its next call), or None (large calls, other dtypes).

    float16, float32 and float64 convert to float64 exactly, so the copy's bounds, rebase and
    narrowing are those of the arrays; integers and longer floats keep the general path.
    ``normals`` None: the positions alone (their bounds: kernels that read the arrays themselves),
    rows 3-5 left as they were.
    """
    count = positions.shape[0]
    if count >= SMALL_CALL or positions.dtype.char not in "efd" or (normals is not None and normals.dtype.char not in "efd"):
        return None
    staged = _scratch.views["staged"].get(count)
    if staged is None:
        buffer = _buffer("staged", np.float64, 6 * count)
        staged = _keep(_scratch.views["staged"], count, Staged(buffer, count))
    np.copyto(staged.positions, positions.T)
    if normals is not None:
        np.copyto(staged.normals, normals.T)
    return staged


def position_bounds(positions: np.ndarray, staged: Staged | None) -> tuple[list, list]:
    """(per-column minima, maxima) of (N, 3) positions as Python numbers (NaN and Inf reach them:
    a non-finite value gives NaN bounds).

    Large C-contiguous float32 and float64 positions are reduced in one pass by kernels.extent
    (Warp initialized: engine._init_warp); numpy's reductions decide the sign of a zero bound.
    """
    if staged is not None:
        rows = staged.positions
        return np.minimum.reduce(rows, axis=1).tolist(), np.maximum.reduce(rows, axis=1).tolist()
    dtype = positions.dtype
    if positions.shape[0] >= BOUNDS_KERNEL_ROWS and (dtype == _FLOAT32 or dtype == _FLOAT64) and positions.flags.c_contiguous:
        out = _scratch.bounds
        extent.column_bounds(data_address(positions), positions.shape[0], dtype.name, _scratch.bounds_address)
        if out[6]:
            return [math.nan] * 3, [math.nan] * 3
        low, high = out[0:3].tolist(), out[3:6].tolist()
        if 0.0 not in low and 0.0 not in high:
            return low, high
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


#: Kernel argument indices (kernels/kernel.py's order) of the inputs the kernel reads itself.
_COUNT, _POSITIONS32, _POSITIONS64, _NORMALS32, _NORMALS64, _WIDE_INPUTS, _ORIGIN, _FLAGS = 10, 11, 12, 13, 14, 15, 16, 19
_FLOAT32, _FLOAT64 = np.dtype(np.float32), np.dtype(np.float64)


def kernel_input(array: np.ndarray, other) -> np.ndarray:
    """``array`` as the kernel reads it: C-contiguous native float32 or float64 (no copy when it
    is one already); any other dtype converted to ``other`` (numpy's cast, as the host's lanes
    took it)."""
    dtype = array.dtype
    if dtype == _FLOAT32 or dtype == _FLOAT64:
        return array if array.flags.c_contiguous else np.ascontiguousarray(array)
    return np.ascontiguousarray(array, dtype=other)


class Flags:
    """One int32 flag per chunk of a call, set by the kernel when a chunk's normals need the
    host's check (kernels.inputs); a single-chunk call uses this thread's own."""

    __slots__ = ("values", "address")

    def __init__(self, chunks: int):
        if chunks == 1:
            self.values, self.address = _scratch.flag, _scratch.flag_address
            self.values[0] = 0
        else:
            self.values = np.zeros(chunks, dtype=np.int32)
            self.address = address(self.values)

    def raised(self) -> bool:
        values = self.values
        return bool(values[0]) if values.shape[0] == 1 else bool(values.any())


class Call:
    """Everything one shade call launches with; ``run(start, stop, slot)`` shades one chunk.

    fp32 and fp64 kernels read the caller's positions and normals themselves (kernels.inputs:
    rebase in float64, narrowing, the tail group, the normals' bound); fp16 kernels read lanes
    prepared here (rebased, scaled, normalized on the host).

    Args:
        key: the plan's feature key.
        kernel: its lanes kernel.
        packed: the call's constants (engine._Packed: constants, layout, points64).
        positions, normals: (N, 3) arrays of the call (for fp32 and fp64 as kernel_input made
            them, unless normalize_on_host: then the caller's normals).
        staged: their Staged copy (stage; fp16), or None.
        normalize_on_host: normals are normalized here (float64) before they are narrowed.
        origin: the local origin (x, y, z) positions are rebased on, in float64.
        material_index, vertex_color: the call's optional arrays, or None.
        outputs: (kernel argument index, array of whole lane groups) of each output: 7 the
            colour, 8 the primary and 9 the secondary colour.
        scale: the power of two rebased positions are multiplied by (fp16; else 1).
        chunks: how many chunks the call runs in (one flag each).
    """

    __slots__ = ("key", "kernel", "packed", "positions", "staged", "normals", "normalize_on_host", "origin", "scale",
                 "material_index", "vertex_color", "outputs", "host_lanes", "origin_xyz", "flags", "wide_inputs", "rows")

    def __init__(self, key, kernel, packed, positions, staged, normals, normalize_on_host, origin, material_index, vertex_color,
                 outputs, scale=1.0, chunks=1):
        self.key = key
        self.kernel = kernel
        self.packed = packed
        self.positions = positions
        self.staged = staged
        self.normals = normals
        self.normalize_on_host = normalize_on_host
        self.host_lanes = key.precision == "fp16"
        if self.host_lanes:
            # a (6, 1) column: the origin, then zeros for the normals (n - 0 = n exactly, -0 included);
            # this thread's, read by the chunks while the thread waits for them
            self.origin = column = _scratch.origin
            column[0, 0], column[1, 0], column[2, 0] = origin
        else:
            self.origin_xyz = origin
            self.wide_inputs = ((POSITIONS_WIDE if positions.dtype == _FLOAT64 else 0)
                                | (NORMALS_WIDE if normalize_on_host or normals.dtype == _FLOAT64 else 0))
            # (address, item size) of the positions, and of the normals unless normalized per chunk
            self.rows = ((data_address(positions), positions.itemsize),
                         None if normalize_on_host else (data_address(normals), normals.itemsize))
        self.flags = Flags(chunks)
        self.scale = scale
        self.material_index = material_index
        self.vertex_color = vertex_color
        # (argument index, array, address, row stride) of each output the kernel writes
        self.outputs = [(index, out, address(out), out.strides[0]) for index, out in outputs]

    def run(self, start: int, stop: int, slot: int = 0) -> None:
        """Shade vertices [start, stop): start is a multiple of the lane width; ``slot``: the chunk's flag."""
        key = self.key
        count = stop - start
        state = kernels.launch_state(self.kernel)
        vertex_color = key.vertex_color
        if self.host_lanes:
            views = self._host_lanes(start, stop)
        elif vertex_color:
            views = lane_views(key.precision, 10, count)  # rows 6-9 only: the kernel reads rows 0-5 from the arrays
            if views.padding is not None:
                views.padding[6:].fill(0)
        else:
            views = None
        width = precision_tables.lane_width(key.precision)
        groups = -(-count // width)
        padded = groups * width
        state.set_dim(groups)
        if views is not None:
            state.set_buffer(0, views.address, views.shape, views.strides)
        if vertex_color:
            lanes = views.lanes
            colours = self.vertex_color[start:stop]
            limit = precision_tables.colour_limit(precision_tables.scalar_dtype(key.precision))
            lanes[9, :count] = 1.0
            np.copyto(lanes[6 : 6 + colours.shape[1], :count], np.clip(colours, -limit, limit).T, casting="unsafe")
        if not self.host_lanes:
            normals = None
            state.set_int(_COUNT, count)
            positions_rows, normals_rows = self.rows
            _set_rows(state, _POSITIONS32, positions_rows, start, count)
            if normals_rows is None:
                with np.errstate(under="ignore"):  # the reference's rule, in float64; narrowed by the kernel
                    normals = np.ascontiguousarray(normalize_rows(np.asarray(self.normals[start:stop], dtype=np.float64)))
                _set_rows(state, _NORMALS32, (normals.ctypes.data, 8), 0, count)
            else:
                _set_rows(state, _NORMALS32, normals_rows, start, count)
            state.set_int(_WIDE_INPUTS, self.wide_inputs)
            x, y, z = self.origin_xyz
            state.set_int(_ORIGIN, x)
            state.set_int(_ORIGIN + 1, y)
            state.set_int(_ORIGIN + 2, z)
            state.set_buffer(_FLAGS, self.flags.address + 4 * slot, (1,), (4,))
        if key.indexed_material:
            indices, indices_address = scratch(1, padded, np.int32, slot="material_index")
            indices[0, count:] = 0
            indices[0, :count] = self.material_index[start:stop]
            state.set_buffer(1, indices_address, (groups,), (width * 4,))
        state.set_constants(self.packed)
        for index, _, out_address, row in self.outputs:
            state.set_buffer(index, out_address + start * row, (padded,), (row,))
        state.run()

    def _host_lanes(self, start: int, stop: int) -> LaneViews:
        """fp16's lanes of vertices [start, stop): rebased (in float64, then narrowed: precision
        stays where the vertices are) and scaled, normalized normals; transposition in the same pass."""
        key = self.key
        count = stop - start
        # Padding is zero (a vertex at the origin without a normal: finite), and its results
        # land in the rows past N, dropped.
        views = lane_views(key.precision, 10 if key.vertex_color else 6, count)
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
        return views


def _set_rows(state, index: int, rows: tuple, start: int, count: int) -> None:
    """``count`` rows from ``start`` of a C-contiguous (N, 3) float32 or float64 array ((address,
    item size)) as the kernel's flat argument ``index`` (float32) or ``index + 1`` (float64); the
    other one set to no array."""
    data, item = rows
    wide = item == 8
    state.set_descriptor(index + (not wide), None)
    state.set_buffer(index + wide, data + 3 * item * start, (3 * count,), (item,))
