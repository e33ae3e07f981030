"""usd.write.float_vt_array on (N, 3) views whose rows are not packed: each row copied as one item."""

import numpy as np
import pytest
from pxr import Vt

from warp_light.usd.write import float_vt_array


@pytest.mark.parametrize("layout", ["rgba", "wide", "reversed", "every_other"])
def test_unpacked_rows_read_back_as_usd_core_indexes_them(layout):
    rng = np.random.default_rng(7)
    wide = rng.random((501, 4 if layout == "rgba" else 5), dtype=np.float32)
    view = {"rgba": wide[:, :3], "wide": wide[:, 1:4], "reversed": wide[::-1, :3], "every_other": wide[::2, 2:5]}[layout]
    colours = float_vt_array(Vt.Vec3fArray, view)
    assert len(colours) == view.shape[0]
    # usd-core's own element access against the float64 values of the rows
    for row in (0, 1, view.shape[0] // 2, view.shape[0] - 1):
        assert tuple(float(c) for c in colours[row]) == tuple(float(c) for c in view[row].astype(np.float64))
    np.testing.assert_array_equal(np.asarray(colours), view)
