"""Powers x^e on lanes: the specular (n . h)^s_rm and the spot (-VP . s_dl)^s_rl.

Three ways: a squaring chain baked in at code generation for an integer exponent (the
plan's exponents: ``lane_power_baked``), repeated squaring at run time for integers up to
approx.SQUARING_LIMIT, else pow (``lane_power``, exact up to rounding: both do the same
multiplications in the same order, so that baked and run-time results are bit-identical),
and warp_light.approx's power modes (``power_function``: table, Schlick), lane by lane.
0^0 = 1 in every mode.

In float32 arithmetic (fp32, fp16) the squarings produce no subnormal: (n . h)^32 of every
n . h below 0.065 is one, and each instruction producing one costs the CPU a microcode
assist (about a hundred cycles); they made the fp32 kernel of the peers workload a third
slower (1M x 8 spotlights, one thread, docs/performance-levers.md). An integer exponent e of
K bits flushes its base x to 0 below FLUSH_THRESHOLDS[K - 1] (the float32 t_K =
(2^-62)^(1 / 2^(K - 1))): there x^e <= x^(2^(K - 1)) < 2^-62, the value given up; elsewhere
every factor and product of the chain, up to x^(2^K), is at least about 2^-124, normal. One
test per chain, not one per product (which kept the kernel 35% slower than this), and the
same threshold in baked and run-time chains, so that they stay bit-identical.
"""


import functools

import numpy as np
import warp as wp

from ..approx import SQUARING_LIMIT, TABLE_SIZE
from .lanes import lane_types, scalar_types, warp_function

__all__ = ["FLUSH_THRESHOLDS", "lane_power", "lane_power_baked", "power_function"]


def _flush_thresholds() -> tuple[float, ...]:
    # t_1 = 2^-62, t_(k+1) = sqrt(t_k), each rounded to float32 (correctly rounded, as the
    # kernels' float32 sqrt would be); K up to SQUARING_LIMIT's bit length.
    values = [np.float32(2.0**-62)]
    while len(values) < SQUARING_LIMIT.bit_length():
        values.append(np.sqrt(values[-1]))
    return tuple(float(v) for v in values)


#: Float32 squaring chains of a K-bit exponent flush their base below FLUSH_THRESHOLDS[K - 1]
#: to 0 (the module docstring). Float64 chains do not: their subnormals need x^e < 2^-1022.
FLUSH_THRESHOLDS = _flush_thresholds()


def _flushes(precision: str) -> bool:
    return scalar_types(precision)[1] is wp.float32


@functools.cache
def _threshold_lookup(precision: str):
    """The wp.func ``threshold(exponent: int) -> wide``: FLUSH_THRESHOLDS of an exponent's bit length."""
    wide = scalar_types(precision)[1]
    table_type = wp.types.vector(len(FLUSH_THRESHOLDS), wide)

    def flush_threshold(exponent: int) -> wide:
        bits = int(0)
        remaining = exponent
        while remaining > 0:
            bits = bits + 1
            remaining = remaining // 2
        table = wp.static(table_type(*[wide(t) for t in FLUSH_THRESHOLDS]))
        return table[wp.max(bits, 1) - 1]

    return warp_function(flush_threshold, cache_key=("flush threshold", precision))


@functools.cache
def _lane_flush(precision: str, width: int):
    """The wp.func ``flush(x, threshold) -> lanes``: x, with the lanes below threshold set to 0."""
    _, wide, _, _ = scalar_types(precision)
    _, lanes, _ = lane_types(precision, width)

    def flush(x: lanes, threshold: wide) -> lanes:
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wp.where(x[j] >= threshold, x[j], wide(0.0))
        return result

    return warp_function(flush, cache_key=("flush", precision, width))


@functools.cache
def power_function(power: str, precision: str):
    """The wp.func ``power(constants, x, exponent) -> wide`` of a power mode, x in [0, 1].

    For "table" the exponent argument is the offset of the exponent's table in
    ``constants`` (attach_power_tables); the other modes ignore ``constants``.
    """
    wide = scalar_types(precision)[1]
    limit = wide(SQUARING_LIMIT)
    last = TABLE_SIZE - 2

    if power == "exact":

        def power_exact(constants: wp.array(dtype=wide), x: wide, exponent: wide) -> wide:
            return wp.pow(x, exponent)

        return warp_function(power_exact, cache_key=("power", power, precision))

    if power == "squaring":
        flush = _flushes(precision)
        threshold = _threshold_lookup(precision)

        def power_squaring(constants: wp.array(dtype=wide), x: wide, exponent: wide) -> wide:
            if exponent == wp.floor(exponent) and exponent <= wp.static(limit):
                remaining = int(exponent)
                base = x
                if wp.static(flush):  # no subnormal in the chain (FLUSH_THRESHOLDS)
                    base = wp.where(x >= wp.static(threshold)(remaining), x, wide(0.0))
                result = wide(1.0)
                while remaining > 0:
                    if remaining % 2 == 1:
                        result = result * base
                    base = base * base
                    remaining = remaining // 2
                return result
            return wp.pow(x, exponent)

        return warp_function(power_squaring, cache_key=("power", power, precision))

    if power == "table":

        def power_table_lookup(constants: wp.array(dtype=wide), x: wide, table: wide) -> wide:
            offset = int(table)
            position = x * wide(255.0)
            k = int(position)
            if k > wp.static(last):
                return wp.pow(x, constants[offset + wp.static(TABLE_SIZE)])
            low = constants[offset + k]
            return low + (position - wide(k)) * (constants[offset + k + 1] - low)

        return warp_function(power_table_lookup, cache_key=("power", power, precision))

    if power == "schlick":

        def power_schlick(constants: wp.array(dtype=wide), x: wide, exponent: wide) -> wide:
            if exponent == wide(0.0):
                return wide(1.0)  # 0^0 = 1, and x / x elsewhere
            return x / (exponent - exponent * x + x)

        return warp_function(power_schlick, cache_key=("power", power, precision))

    raise ValueError(f"unknown power mode {power!r}")


@functools.cache
def lane_power(precision: str, width: int, power: str, role: str):
    """(uniform, per-lane) Warp functions x^e on lanes for one use ("spot" or "specular").

    uniform(constants, x, e) takes one exponent for every lane, per_lane(constants, x, e)
    one per lane (indexed materials' shininess). "exact" and "squaring": integer exponents
    up to 2^20 by repeated squaring (exact up to rounding: SQUARING_RELATIVE_ULPS), others
    by pow; 0^0 = 1 either way. "table" and "schlick": warp_light.approx's function, lane by
    lane. One pair per use, so that a switched-off power is not compiled.
    """
    _, wide, _, _ = scalar_types(precision)
    _, lanes, _ = lane_types(precision, width)
    squaring_limit = wide(SQUARING_LIMIT)
    by_squaring = power in ("exact", "squaring")
    scalar_power = power_function("squaring" if by_squaring else power, precision)
    key = ("lane power", precision, width, power, role)
    flush = _lane_flush(precision, width)  # as lane_power_baked's (FLUSH_THRESHOLDS)
    threshold = _threshold_lookup(precision)

    def power_uniform(constants: wp.array(dtype=wide), x: lanes, exponent: wide) -> lanes:
        if wp.static(by_squaring):
            if exponent == wp.floor(exponent) and exponent <= wp.static(squaring_limit):
                remaining = int(exponent)
                base = x
                if wp.static(_flushes(precision)):
                    base = flush(x, wp.static(threshold)(remaining))
                result = lanes(wide(1.0))
                while remaining > 0:
                    if remaining % 2 == 1:
                        result = wp.cw_mul(result, base)
                    base = wp.cw_mul(base, base)
                    remaining = remaining // 2
                return result
            powered = lanes()
            for j in range(wp.static(width)):
                powered[j] = wp.pow(x[j], exponent)
            return powered
        else:
            approximated = lanes()
            for j in range(wp.static(width)):
                approximated[j] = wp.static(scalar_power)(constants, x[j], exponent)
            return approximated

    def power_per_lane(constants: wp.array(dtype=wide), x: lanes, exponent: lanes) -> lanes:
        result = lanes()
        for j in range(wp.static(width)):
            result[j] = wp.static(scalar_power)(constants, x[j], exponent[j])
        return result

    return warp_function(power_uniform, cache_key=key), warp_function(power_per_lane, cache_key=key)


@functools.cache
def lane_power_baked(precision: str, width: int, exponent: int):
    """x^exponent on lanes by a squaring chain unrolled at code generation (x^0 = 1, 0^0 included).

    Exact up to rounding (at most SQUARING_RELATIVE_ULPS(exponent) ulps). A uniform exponent
    read at run time costs a loop that clang does not vectorize (1M x 8 spotlights, one
    thread: 62 ms against 34 ms baked).
    """
    _, wide, _, _ = scalar_types(precision)
    _, lanes, _ = lane_types(precision, width)
    bit_count = max(exponent.bit_length(), 1)
    flush = _lane_flush(precision, width)  # float32: no subnormal in the chain (FLUSH_THRESHOLDS)
    threshold = wide(FLUSH_THRESHOLDS[bit_count - 1])

    def power_baked(x: lanes) -> lanes:
        result = lanes(wide(1.0))
        base = x
        if wp.static(_flushes(precision)):
            base = flush(x, wp.static(threshold))
        for bit in range(wp.static(bit_count)):
            if wp.static((exponent >> bit) & 1 == 1):
                result = wp.cw_mul(result, base)
            base = wp.cw_mul(base, base)
        return result

    return warp_function(power_baked, cache_key=("baked power", precision, width, exponent))
