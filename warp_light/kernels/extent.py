"""The per-column minima and maxima of a large call's (N, 3) positions in one pass (a Warp kernel).

Once the lanes kernel reads the positions itself (kernels.inputs), their bounds (the local
origin, the extent check, finiteness) are the largest part of a large call's host work: numpy
takes one pass for the minima and another for the maxima (1M float32 rows: 1.1 ms); this kernel
takes one, 48 values (16 rows, the columns repeating every 3) at a time in independent running
minima, maxima and sums of ``v - v`` (0 for a finite v, NaN otherwise), which clang vectorizes
(0.6 ms; docs/performance-levers.md, issue 15).

Minima and maxima are exact in any order, but for the sign of a zero: the engine takes numpy's
bounds whenever one of them is zero (host_call.position_bounds), so that the origin keeps its bits.
"""


import functools

import warp as wp

from .launch import launch_state

__all__ = ["column_bounds"]

#: (data, rows, out): the kernels' placeholder arguments for their recorded launches.
_ARGUMENTS = [None, 0, None]


def _snippet(source: str) -> str:
    """C++ writing out[0:3] = the columns' minima, out[3:6] their maxima, out[6] = 1 if a value is
    not finite (else 0), of ``rows`` >= 16 rows of C-contiguous (N, 3) ``source`` values."""
    return f"""
    const {source}* p = data.data;
    const long long values = 3 * (long long)rows;
    {source} low[48], high[48], check[48];
    for (int k = 0; k < 48; ++k) {{ low[k] = p[k]; high[k] = p[k]; check[k] = p[k] - p[k]; }}
    long long i = 48;
    for (; i + 48 <= values; i += 48) {{
        for (int k = 0; k < 48; ++k) {{
            const {source} v = p[i + k];
            low[k] = v < low[k] ? v : low[k];
            high[k] = v > high[k] ? v : high[k];
            check[k] += v - v;
        }}
    }}
    for (; i < values; ++i) {{
        const int k = (int)(i % 3);
        const {source} v = p[i];
        low[k] = v < low[k] ? v : low[k];
        high[k] = v > high[k] ? v : high[k];
        check[k] += v - v;
    }}
    bool finite = true;
    for (int c = 0; c < 3; ++c) {{
        {source} lo = low[c], hi = high[c];
        for (int k = c; k < 48; k += 3) {{
            lo = low[k] < lo ? low[k] : lo;
            hi = high[k] > hi ? high[k] : hi;
            finite &= check[k] == 0;
        }}
        out.data[c] = (double)lo;
        out.data[3 + c] = (double)hi;
    }}
    out.data[6] = finite ? 0.0 : 1.0;
"""


@wp.func_native(_snippet("float"))
def column_bounds_float32(data: wp.array(dtype=wp.float32), rows: int, out: wp.array(dtype=wp.float64)): ...


@wp.func_native(_snippet("double"))
def column_bounds_float64(data: wp.array(dtype=wp.float64), rows: int, out: wp.array(dtype=wp.float64)): ...


def bounds_float32(data: wp.array(dtype=wp.float32), rows: int, out: wp.array(dtype=wp.float64)):
    column_bounds_float32(data, rows, out)


def bounds_float64(data: wp.array(dtype=wp.float64), rows: int, out: wp.array(dtype=wp.float64)):
    column_bounds_float64(data, rows, out)


@functools.cache
def _kernel(dtype: str):
    """The bounds kernel of "float32" or "float64" positions, loaded (compiled or from Warp's
    kernel cache) on first use."""
    from .kernel import MODULE_OPTIONS

    function = bounds_float32 if dtype == "float32" else bounds_float64
    kernel = wp.kernel(function, module="unique", enable_backward=False, module_options=MODULE_OPTIONS)
    wp.load_module(kernel.module, device="cpu")
    return kernel


def load(dtype: str) -> None:
    """Compile (or load from Warp's kernel cache) the bounds kernel of "float32" or "float64"."""
    _kernel(dtype)


def column_bounds(data: int, rows: int, dtype: str, out_address: int) -> None:
    """Write the bounds of ``rows`` (>= 16) C-contiguous (N, 3) rows of ``dtype`` ("float32" or
    "float64") at address ``data`` into the 7 float64 at ``out_address`` (minima, maxima, the
    non-finite flag), in this thread."""
    state = launch_state(_kernel(dtype), arguments=_ARGUMENTS)
    item = 4 if dtype == "float32" else 8
    state.set_buffer(0, data, (3 * rows,), (item,))
    state.set_int(1, rows)
    state.set_buffer(2, out_address, (7,), (8,))
    state.run()
