"""usd.write.float_vt_array: the Vt arrays the writer authors hold exactly the given float32 values."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf, Vt

from warp_light.usd.write import float_vt_array


@pytest.mark.parametrize("rows", [0, 1, 7, 65_537])
def test_colours_and_opacities_read_back_exactly_as_usd_core_indexes_them(rows):
    engine_rows = np.random.default_rng(rows).random((rows, 4), dtype=np.float32)  # the engine's (N, 4)
    colours = float_vt_array(Vt.Vec3fArray, engine_rows[:, :3])  # a strided view: copied as it is
    alphas = float_vt_array(Vt.FloatArray, engine_rows[:, 3])
    assert (type(colours), len(colours), type(alphas), len(alphas)) == (Vt.Vec3fArray, rows, Vt.FloatArray, rows)
    np.testing.assert_array_equal(np.asarray(colours).reshape(rows, 3), engine_rows[:, :3])
    np.testing.assert_array_equal(np.asarray(alphas), engine_rows[:, 3])
    if rows:  # usd-core's own element access, not the buffer view
        assert colours[rows - 1] == Gf.Vec3f(*map(float, engine_rows[rows - 1, :3]))
        assert alphas[rows - 1] == float(engine_rows[rows - 1, 3])


def test_an_array_assigned_to_a_layer_keeps_its_values_and_others_do_not_share_them():
    values = np.array([(0.25, 0.5, 0.75), (1.0, 0.0, 0.125)], dtype=np.float32)
    layer = Sdf.Layer.CreateAnonymous(".usda")
    spec = Sdf.CreatePrimInLayer(layer, "/M")
    attribute = Sdf.AttributeSpec(spec, "primvars:displayColor", Sdf.ValueTypeNames.Color3fArray)
    attribute.default = float_vt_array(Vt.Vec3fArray, values)
    second = float_vt_array(Vt.Vec3fArray, values[::-1])  # a new array's storage is its own
    assert list(attribute.default) == [Gf.Vec3f(0.25, 0.5, 0.75), Gf.Vec3f(1.0, 0.0, 0.125)]
    assert list(second) == [Gf.Vec3f(1.0, 0.0, 0.125), Gf.Vec3f(0.25, 0.5, 0.75)]
