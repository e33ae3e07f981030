"""The lanes kernel's vertex loads: the caller's (N, 3) positions and normals, read, rebased and
narrowed by the kernel itself (fp32 and fp64; fp16 keeps the host's lanes, see kernel.py).

The host used to rebase positions in float64, transpose them and the normals into padded
structure-of-arrays lanes of the stored type and bound the normals before the launch: about a
tenth of a large call, paid alike by fp32 and fp64 (docs/performance-levers.md, issue 15). Here
each lane group reads its W rows of the contiguous (N, 3) arrays (float32 or float64, chosen per
launch: a run-time branch, not one kernel per input dtype), subtracts the local origin in float64
and rounds once to the stored type: the host's arithmetic (a float64 subtraction, then numpy's
round-to-nearest cast), so the lanes hold the same bits. Rows past the launch's count (the last
group's tail) repeat its last row: finite, and their colours land in the output's padding.

The normals are bounded on the way: a group whose components are not all at most the precision's
squared_length_limit in magnitude (NaN and Inf included: ``!(|v| <= limit)``, in float64 before
narrowing) sets the launch's flag and is not shaded (its colours would be dropped, and NaN or
overflowed values must not reach the arithmetic: pow-table indexes a table by them); the host then
decides (arrays.has_huge_component: the error naming the row, or normalization on the host and a
second launch).

Native snippets: Warp's ``array[i]`` wraps negative indices and multiplies by a run-time stride;
the engine passes C-contiguous flat views, so row r's component c is ``data[3 r + c]`` (indices
in long long: a launch may pass more than 2^31 / 3 rows).
"""


import functools

import numpy as np
import warp as wp

from .. import precision as precision_tables
from .lanes import lane_types

__all__ = ["POSITIONS_WIDE", "NORMALS_WIDE", "vertex_loaders"]

#: Bits of the kernel's ``wide_inputs`` argument: the positions (normals) are float64, else float32.
POSITIONS_WIDE = 1
NORMALS_WIDE = 2


def _load_snippet(width: int, stored: str, bit: int, rebase: bool) -> str:
    """C++ of a lane group's component ``component`` of rows [first, first + W) (clamped to count - 1)."""
    offset = " - origin" if rebase else ""

    def body(source: str, array: str) -> str:
        return f"""
        const {source}* data = {array}.data + component;
        if (first + {width} <= count) {{
            const {source}* rows = data + 3 * (long long)first;
            for (int j = 0; j < {width}; ++j)
                result.c[j] = ({stored})((double)rows[3 * j]{offset});
        }} else {{
            for (int j = 0; j < {width}; ++j) {{
                const int row = first + j < count ? first + j : count - 1;
                result.c[j] = ({stored})((double)data[3 * (long long)row]{offset});
            }}
        }}"""

    return f"""
    wp::vec_t<{width}, {stored}> result;
    if (wide_inputs & {bit}) {{{body('double', 'wide')}
    }} else {{{body('float', 'narrow')}
    }}
    return result;
"""


def _largest_within(limit: float, dtype) -> str:
    """The largest finite value of ``dtype`` at most ``limit``, as a C++ literal: |x| <= it in
    ``dtype`` decides |x| <= limit exactly (NaN and Inf fail it), without converting x."""
    info = np.finfo(dtype)
    with np.errstate(over="ignore"):
        value = dtype(limit) if limit < float(info.max) else info.max
    if float(value) > limit:
        value = np.nextafter(value, dtype(0))
    return float(value).hex() + ("f" if dtype == np.float32 else "")


def _check_snippet(width: int, limit: float) -> str:
    """C++ setting flags[0] when a component of the group's normals is not within +-limit
    (a whole group: 3W values, a loop clang vectorizes into compares; the tail: the rest)."""

    def body(source: str, array: str, dtype) -> str:
        bound = _largest_within(limit, dtype)
        return f"""
        const {source}* data = {array}.data + 3 * (long long)first;
        if (first + {width} <= count) {{
            for (int k = 0; k < {3 * width}; ++k)
                ok &= (fabs(data[k]) <= {bound});
        }} else {{
            for (int k = 0; k < 3 * (count - first); ++k)
                ok &= (fabs(data[k]) <= {bound});
        }}"""

    return f"""
    bool ok = true;
    if (wide_inputs & {NORMALS_WIDE}) {{{body('double', 'wide', np.float64)}
    }} else {{{body('float', 'narrow', np.float32)}
    }}
    if (!ok) flags.data[0] = 1;
    return ok ? 0 : 1;
"""


@functools.cache
def vertex_loaders(precision: str, width: int) -> dict:
    """Warp functions of one precision and lane width (names carry both: Warp keys functions by name).

    Returns:
        ``positions(narrow, wide, wide_inputs, first, count, component, origin)``: stored lanes of
        (position - origin), rows first.. of the float32 (``narrow``) or float64 (``wide``) flat
        positions, by bit POSITIONS_WIDE of ``wide_inputs``; ``normals(narrow, wide, wide_inputs,
        first, count, component)``: stored lanes of a normal component (bit NORMALS_WIDE);
        ``check_normals(narrow, wide, wide_inputs, first, count, flags)``: flags[0] = 1 when a
        component of the group is beyond precision.squared_length_limit or not finite, and then
        returns 1 (else 0): the kernel shades no such group (a NaN could index a power table).
    """
    stored_lanes, _, _ = lane_types(precision, width)
    stored_name = precision_tables.scalar_type_name(precision)
    stored = f"wp::{stored_name}"
    limit = float(precision_tables.squared_length_limit(precision))

    specialized = _Specialized(f"{stored_name}_w{width}")

    @specialized.func_native(_load_snippet(width, stored, POSITIONS_WIDE, True))
    def load_positions(narrow: wp.array(dtype=wp.float32), wide: wp.array(dtype=wp.float64), wide_inputs: int,
                       first: int, count: int, component: int, origin: wp.float64) -> stored_lanes: ...

    @specialized.func_native(_load_snippet(width, stored, NORMALS_WIDE, False))
    def load_normals(narrow: wp.array(dtype=wp.float32), wide: wp.array(dtype=wp.float64), wide_inputs: int,
                     first: int, count: int, component: int) -> stored_lanes: ...

    @specialized.func_native(_check_snippet(width, limit))
    def check_normals(narrow: wp.array(dtype=wp.float32), wide: wp.array(dtype=wp.float64), wide_inputs: int,
                      first: int, count: int, flags: wp.array(dtype=wp.int32)) -> int: ...

    return {"positions": load_positions, "normals": load_normals, "check_normals": check_normals}


class _Specialized:
    """``@specialized.func_native(snippet)``: wp.func_native with ``tag`` appended to the function's
    name (Warp keys functions by name, and reads a native function's return type only when its
    source is decorated by an attribute named func_native)."""

    def __init__(self, tag: str):
        self.tag = tag

    def func_native(self, snippet: str):
        def decorate(function):
            function.__name__ = function.__qualname__ = f"{function.__name__}_{self.tag}"
            return wp.func_native(snippet)(function)

        return decorate
