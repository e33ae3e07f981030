"""arrays.column_range: per-column extremes of (N, 3) rows, equal to numpy's axis-0 ones, NaN propagated."""

from __future__ import annotations

import numpy as np
import pytest

from warp_light.arrays import column_range


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("rows", [1, 2, 1023, 4095, 5000, 16_383, 16_384, 70_001])
def test_the_extremes_are_numpys_by_axis_zero(dtype, rows):
    values = np.random.default_rng(rows).standard_normal((rows, 3)).astype(dtype)
    low, high = column_range(values)
    np.testing.assert_array_equal(low, values.min(axis=0))
    np.testing.assert_array_equal(high, values.max(axis=0))
    assert low.dtype == high.dtype == dtype


@pytest.mark.parametrize("rows, bad_row", [(10, 3), (5000, 4999), (16_384, 16_000), (70_001, 70_000), (70_001, 12)])
def test_nan_and_inf_reach_the_extremes_of_their_column(rows, bad_row):
    values = np.zeros((rows, 3), dtype=np.float32)
    values[bad_row, 1] = np.nan
    values[rows - 1 - bad_row, 2] = np.inf
    low, high = column_range(values)
    assert np.isnan(low[1]) and np.isnan(high[1]) and high[2] == np.inf
    assert (low[0], high[0], low[2]) == (0.0, 0.0, 0.0)
