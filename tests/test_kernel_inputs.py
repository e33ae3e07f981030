"""The kernel's own vertex loads (warp_light.kernels.inputs) against the host's arithmetic, and the
engine paths around them: dtypes, strides, chunks, the tail group, the normals' flag and errors.

The loads are exact by construction (a float64 subtraction, then one rounding to the stored
type, as numpy's cast does), so the comparisons are array_equal: against numpy's float64 rebase
and cast, and between calls that must shade the same numbers (a float32 array and its float64
copy, one launch and many chunks, a huge normal and its float64 normalization).
"""

# (no `from __future__ import annotations`: Warp evaluates the probe kernel's annotations)

import math

import numpy as np
import pytest
import warp as wp

import warp_light as wl
from warp_light import engine, precision as precision_tables
from warp_light.kernels import lane_types
from warp_light.kernels.inputs import NORMALS_WIDE, POSITIONS_WIDE, vertex_loaders
from warp_light.reference import normalize_rows

LIGHTS = [
    wl.Light(position=(2.0, 3.0, 4.0, 1.0), diffuse=(0.9, 0.7, 0.5, 1.0), specular=(1.0, 1.0, 1.0, 1.0),
             spot_direction=(-0.4, -0.6, -0.8), spot_cutoff=50.0, spot_exponent=3.0, attenuation=(1.0, 0.05, 0.01)),
    wl.Light(position=(-0.3, 0.5, 1.0, 0.0), ambient=(0.05, 0.05, 0.05, 1.0)),
]
MATERIAL = wl.Material(specular=(0.5, 0.5, 0.5, 1.0), shininess=32.0)
MODEL = wl.LightModel(local_viewer=True)


def vertices(count: int, seed: int = 0, offset: float = 0.0):
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-5.0, 5.0, (count, 3)) + offset * np.array([1.0, -0.5, 0.25])
    normals = rng.normal(size=(count, 3)) * rng.uniform(0.1, 3.0, (count, 1))
    return positions, normals


_probes: dict = {}


def probe(precision: str):
    """A kernel writing the lanes the loaders build (rows x, y, z, nx, ny, nz of every lane) and their flag."""
    if precision in _probes:
        return _probes[precision]
    width = precision_tables.lane_width(precision)
    stored, _, _ = lane_types(precision, width)
    scalar = getattr(wp, precision_tables.scalar_type_name(precision))
    loaders = vertex_loaders(precision, width)

    def lanes_probe(positions32: wp.array(dtype=wp.float32), positions64: wp.array(dtype=wp.float64),
                    normals32: wp.array(dtype=wp.float32), normals64: wp.array(dtype=wp.float64), wide_inputs: int,
                    count: int, ox: wp.float64, oy: wp.float64, oz: wp.float64, out: wp.array2d(dtype=scalar),
                    flags: wp.array(dtype=wp.int32)):
        group = wp.tid()
        first = group * wp.static(width)
        x = wp.static(loaders["positions"])(positions32, positions64, wide_inputs, first, count, 0, ox)
        y = wp.static(loaders["positions"])(positions32, positions64, wide_inputs, first, count, 1, oy)
        z = wp.static(loaders["positions"])(positions32, positions64, wide_inputs, first, count, 2, oz)
        nx = wp.static(loaders["normals"])(normals32, normals64, wide_inputs, first, count, 0)
        ny = wp.static(loaders["normals"])(normals32, normals64, wide_inputs, first, count, 1)
        nz = wp.static(loaders["normals"])(normals32, normals64, wide_inputs, first, count, 2)
        for j in range(wp.static(width)):
            out[0, first + j] = x[j]
            out[1, first + j] = y[j]
            out[2, first + j] = z[j]
            out[3, first + j] = nx[j]
            out[4, first + j] = ny[j]
            out[5, first + j] = nz[j]
        wp.static(loaders["check_normals"])(normals32, normals64, wide_inputs, first, count, flags)  # (its result: the kernel's return)

    lanes_probe.__name__ = lanes_probe.__qualname__ = f"lanes_probe_{precision}"
    _probes[precision] = kernel = wp.kernel(lanes_probe, module="unique", enable_backward=False)
    return kernel


def loaded_lanes(precision: str, positions, normals, origin, count: int | None = None):
    """(6, padded) lanes and the flag the loaders give for the first ``count`` rows of the arrays."""
    engine._init_warp()
    count = positions.shape[0] if count is None else count
    width = precision_tables.lane_width(precision)
    groups = -(-count // width)
    scalar = precision_tables.scalar_dtype(precision)
    out = wp.zeros((6, groups * width), dtype=getattr(wp, precision_tables.scalar_type_name(precision)), device="cpu")
    flags = wp.zeros(1, dtype=wp.int32, device="cpu")
    empty32, empty64 = wp.zeros(0, dtype=wp.float32, device="cpu"), wp.zeros(0, dtype=wp.float64, device="cpu")

    def flat(array):
        return wp.array(np.ascontiguousarray(array).reshape(-1), device="cpu")

    wide = (POSITIONS_WIDE if positions.dtype == np.float64 else 0) | (NORMALS_WIDE if normals.dtype == np.float64 else 0)
    arguments = [
        flat(positions) if positions.dtype == np.float32 else empty32, flat(positions) if positions.dtype == np.float64 else empty64,
        flat(normals) if normals.dtype == np.float32 else empty32, flat(normals) if normals.dtype == np.float64 else empty64,
        wide, count, *map(float, origin), out, flags,
    ]
    wp.launch(probe(precision), dim=groups, inputs=arguments, device="cpu")
    assert out.numpy().dtype == scalar
    return out.numpy(), int(flags.numpy()[0])


def host_lanes(precision: str, positions, normals, origin, count: int):
    """The host's former lanes: float64 rebase then numpy's cast; the tail repeats the last row."""
    width = precision_tables.lane_width(precision)
    padded = -(-count // width) * width
    rows = np.minimum(np.arange(padded), count - 1)
    stored = precision_tables.scalar_dtype(precision)
    rebased = (positions[rows].astype(np.float64) - np.asarray(origin, dtype=np.float64)).T.astype(stored)
    return np.concatenate([rebased, normals[rows].T.astype(stored)])


@pytest.mark.parametrize("precision", ["fp32", "fp64"])
@pytest.mark.parametrize("offset", [0.0, 1e3, 1e7])
def test_the_kernels_lanes_are_the_hosts_float64_rebase(precision, offset):
    positions, normals = vertices(37, seed=3, offset=offset)  # 37: a tail in both lane widths
    origin = tuple(positions.min(axis=0) * 0.5 + positions.max(axis=0) * 0.5)
    for position_dtype in (np.float32, np.float64):
        for normal_dtype in (np.float32, np.float64):
            p, n = positions.astype(position_dtype), normals.astype(normal_dtype)
            for count in (37, 16, 9, 1):
                lanes, flag = loaded_lanes(precision, p[:count], n[:count], origin)
                np.testing.assert_array_equal(lanes, host_lanes(precision, p, n, origin, count),
                                              err_msg=f"{position_dtype.__name__} {normal_dtype.__name__} {count}")
                assert flag == 0


@pytest.mark.parametrize("precision", ["fp32", "fp64"])
def test_the_normals_flag_marks_what_the_host_must_check(precision):
    positions, normals = vertices(40)
    limit = precision_tables.squared_length_limit(precision)
    for dtype in (np.float32, np.float64):
        representable = limit < float(np.finfo(dtype).max)  # (fp64's 1e150 is beyond float32)
        below = beyond = None
        if representable:
            below = dtype(limit) if dtype(limit) <= limit else np.nextafter(dtype(limit), dtype(0))  # the largest within it
            beyond = np.nextafter(below, dtype(np.inf))
        for bad in [np.nan, np.inf, -np.inf] + ([beyond] if representable else []):
            n = normals.astype(dtype)
            n[33, 2] = bad
            assert loaded_lanes(precision, positions, n, (0.0, 0.0, 0.0))[1] == 1, (dtype, bad)
            # beyond the launch's count (the rows its tail repeats are those before): not read
            assert loaded_lanes(precision, positions, n, (0.0, 0.0, 0.0), count=33)[1] == 0, (dtype, bad)
        if representable:
            n = normals.astype(dtype)
            n[5] = (below, -below, 0.0)  # at the limit: the kernel takes it
            assert loaded_lanes(precision, positions, n, (0.0, 0.0, 0.0))[1] == 0


def shade(positions, normals, precision="fp32", **options):
    return wl.shade(positions, normals, LIGHTS, MATERIAL, MODEL, precision=precision, **options)


@pytest.fixture
def chunked():
    """Calls above 2,000 vertices split into chunks of 1,040 (65 fp32 / 130 fp64 lane groups) over two threads."""
    previous = engine.configure(parallel_threshold=2000, chunk_size=1040, workers=2)
    yield
    engine.configure(**{field: getattr(previous, field) for field in ("parallel_threshold", "chunk_size", "workers")})


@pytest.mark.parametrize("precision", ["fp32", "fp64"])
def test_float32_arrays_and_their_float64_copies_shade_alike(precision):
    positions, normals = vertices(1001, seed=1, offset=100.0)
    p32, n32 = positions.astype(np.float32), normals.astype(np.float32)
    expected = shade(p32, n32, precision)
    assert np.isfinite(expected).all()
    for p, n in ((p32.astype(np.float64), n32), (p32, n32.astype(np.float64)), (p32.astype(np.float64), n32.astype(np.float64))):
        np.testing.assert_array_equal(shade(p, n, precision), expected)


@pytest.mark.parametrize("precision", ["fp32", "fp64"])
def test_strided_and_converted_inputs_shade_as_their_float64_copies(precision):
    positions, normals = vertices(333, seed=2, offset=1e7)
    expected = shade(positions, normals, precision)
    wide_positions = np.zeros((333, 5))
    wide_positions[:, 1:4] = positions
    np.testing.assert_array_equal(shade(wide_positions[:, 1:4], normals[::-1][::-1], precision), expected)
    np.testing.assert_array_equal(shade(np.asfortranarray(positions), np.asfortranarray(normals), precision), expected)
    big_endian = positions.astype(">f8"), normals.astype(">f8")
    np.testing.assert_array_equal(shade(*big_endian, precision), expected)
    small = np.rint(positions[:, :]).astype(np.int64), np.rint(normals * 4).astype(np.int32)
    np.testing.assert_array_equal(shade(*small, precision), shade(*(a.astype(np.float64) for a in small), precision))
    half = normals.astype(np.float16)
    np.testing.assert_array_equal(shade(positions, half, precision), shade(positions, half.astype(np.float64), precision))


@pytest.mark.parametrize("precision", ["fp32", "fp64"])
@pytest.mark.parametrize("count", [2001, 4095, 5003])
def test_chunks_shade_as_one_launch(precision, count, chunked):
    positions, normals = vertices(count, seed=count, offset=1e7)
    p32 = (positions - 1e7).astype(np.float32)
    chunks = shade(positions, normals, precision), shade(p32, normals.astype(np.float32), precision)
    engine.configure(parallel_threshold=10**9)
    np.testing.assert_array_equal(chunks[0], shade(positions, normals, precision))
    np.testing.assert_array_equal(chunks[1], shade(p32, normals.astype(np.float32), precision))


@pytest.mark.parametrize("precision", ["fp32", "fp64"])
@pytest.mark.parametrize("count", [300, 5003])
def test_huge_normals_are_normalized_on_the_host(precision, count, chunked):
    positions, normals = vertices(count, seed=4)
    huge = normals.copy()
    huge[count - 1] *= 1e200  # in the last chunk's tail group
    huge[count // 3] = (1e300, -1e300, 3e299)  # squares overflow float64 too
    colours = shade(positions, huge, precision)
    assert np.isfinite(colours).all()
    with np.errstate(over="ignore", under="ignore"):
        np.testing.assert_array_equal(colours, shade(positions, normalize_rows(huge), precision))
    assert not np.array_equal(huge, normals)  # (the input was not normalized in place)
    np.testing.assert_array_equal(huge[: count // 3], normals[: count // 3])


@pytest.mark.parametrize("precision", ["fp32", "fp64"])
@pytest.mark.parametrize("count", [50, 5003])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_non_finite_normals_name_their_first_row(precision, count, dtype, chunked):
    positions, normals = vertices(count, seed=5)
    normals = normals.astype(dtype)
    for row, value in ((count - 1, np.nan), (count // 2, -np.inf), (7, np.inf)):
        normals[row, 1] = value
        before = normals.copy()
        with pytest.raises(ValueError, match=rf"^normals\[{row}\] is not finite"):
            shade(positions, normals, precision)
        np.testing.assert_array_equal(normals, before)


def test_errors_keep_their_order_normals_vertex_colours_extent():
    positions, normals = vertices(40)
    colours = np.full((40, 4), 0.5)
    colours[3, 2] = np.nan
    far = positions.copy()
    far[0, 0] = 1e30  # beyond fp32's coordinate limit
    normals[9, 0] = np.nan
    with pytest.raises(ValueError, match=r"^normals\[9\] is not finite"):
        shade(positions, normals, vertex_color=colours)
    with pytest.raises(ValueError, match=r"^normals\[9\] is not finite"):
        shade(far, normals)
    normals[9, 0] = 1.0
    with pytest.raises(ValueError, match=r"^vertex_color\[3\] is not finite"):
        shade(far, normals, vertex_color=colours)
    with pytest.raises(ValueError, match="^positions extend"):
        shade(far, normals)



@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("count", [16, 17, 65_536, 100_003])
def test_the_bounds_kernel_gives_numpys_bounds(dtype, count):
    from warp_light import arrays, host_call
    from warp_light.kernels import extent

    engine._init_warp()
    positions = vertices(count, seed=count, offset=1e7)[0].astype(dtype)
    out = np.zeros(7)
    extent.column_bounds(positions.ctypes.data, count, np.dtype(dtype).name, out.ctypes.data)
    low, high = arrays.column_range(positions)
    assert out[:3].tolist() == low.tolist() and out[3:6].tolist() == high.tolist() and out[6] == 0.0
    assert host_call.position_bounds(positions, None) == (low.tolist(), high.tolist())
    for row, column, value in ((count - 1, 2, np.nan), (count // 2, 0, np.inf), (0, 1, -np.inf)):
        bad = positions.copy()
        bad[row, column] = value
        extent.column_bounds(bad.ctypes.data, count, np.dtype(dtype).name, out.ctypes.data)
        assert out[6] == 1.0
        if count >= host_call.BOUNDS_KERNEL_ROWS:
            with pytest.raises(ValueError, match=rf"^positions\[{row}\] is not finite"):
                shade(bad, np.ones_like(bad))


def test_a_zero_bound_keeps_numpys_sign():
    from warp_light import arrays, host_call

    engine._init_warp()
    positions = vertices(host_call.BOUNDS_KERNEL_ROWS, seed=8)[0]
    positions[:, 0] = np.abs(positions[:, 0])
    positions[::2, 0] = -0.0
    positions[1::4, 0] = 0.0
    low, high = arrays.column_range(positions)
    bounds = host_call.position_bounds(positions, None)
    assert bounds == (low.tolist(), high.tolist())
    assert [math.copysign(1.0, value) for value in bounds[0]] == [math.copysign(1.0, value) for value in low.tolist()]


@pytest.mark.parametrize("precision", ["fp32", "fp64"])
def test_flagged_groups_are_not_shaded_so_no_nan_reaches_a_power_table(precision):
    # pow-table indexes its table by int(x): a NaN from an unnormalized normal would read far
    # outside the constants; the flagged group is skipped, then the host normalizes or refuses
    positions, normals = vertices(5003, seed=9)
    huge = normals.copy()
    huge[::7] *= 1e300
    colours = shade(positions, huge, precision, approx="pow-table")
    with np.errstate(over="ignore", under="ignore"):
        np.testing.assert_array_equal(colours, shade(positions, normalize_rows(huge), precision, approx="pow-table"))
    huge[4000, 2] = np.nan
    with pytest.raises(ValueError, match=r"^normals\[4000\] is not finite"):
        shade(positions, huge, precision, approx="pow-table")
