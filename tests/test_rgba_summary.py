"""pipeline.batching.rgba_summary: clamped rows and opacity of lit (N, 4) colours in one pass."""

import numpy as np
import pytest

from warp_light.pipeline.batching import rgba_summary


def _reference(colors: np.ndarray) -> tuple[int, bool]:
    rows = colors.astype(np.float64)
    return int(sum(1 for row in rows if max(row[0], row[1], row[2]) >= 1.0)), bool(all(row[3] == 1.0 for row in rows))


@pytest.mark.parametrize("seed", range(6))
def test_counts_the_rows_with_a_clamped_channel_and_sees_any_alpha_below_one(seed):
    rng = np.random.default_rng(seed)
    colors = rng.random((997, 4), dtype=np.float32)
    colors[rng.random(997) < 0.3, rng.integers(0, 3)] = 1.0  # some rows clamped, in one channel
    colors[rng.random(997) < 0.1, :3] = 1.0
    colors[:, 3] = 1.0
    if seed % 2:
        colors[rng.integers(0, 997), 3] = np.nextafter(np.float32(1.0), np.float32(0.0))  # one alpha just below 1
    colors[5, :3] = (0.0, -0.0, np.nextafter(np.float32(1.0), np.float32(0.0)))  # -0.0 and the float below 1: not clamped
    assert rgba_summary(colors) == _reference(colors)


def test_an_empty_mesh_and_arrays_it_does_not_read():
    assert rgba_summary(np.zeros((0, 4), np.float32)) == (0, True)
    assert rgba_summary(np.ones((4, 4), np.float64)) is None
    assert rgba_summary(np.ones((8, 4), np.float32)[::2]) is None
    assert rgba_summary(np.ones((4, 3), np.float32)) is None
