"""Float32 squaring chains (warp_light/kernels/powers.py) flush their base where x^e < 2^-62.

A specular-only scene whose colour is (n . h)^e itself: a directional light with the infinite
viewer (h = (0, 0, 1)) and normals with n_z = x, so that every value of the chain, down to
the subnormal range, reaches the output. Baked (large call) and run-time (small call)
chains must flush at the same threshold and agree bit for bit; fp64 does not flush.
"""

import numpy as np
import pytest

import warp_light as wl
from warp_light import plan as plan_module
from warp_light.kernels.powers import FLUSH_THRESHOLDS

LIGHT = wl.Light(position=(0.0, 0.0, 1.0, 0.0), ambient=(0, 0, 0), diffuse=(0, 0, 0), specular=(1, 1, 1))
MODEL = wl.LightModel(ambient=(0, 0, 0, 1), local_viewer=False)


def specular_only(exponent: int, x: np.ndarray):
    material = wl.Material(ambient=(0, 0, 0), diffuse=(0, 0, 0), specular=(1, 1, 1), emission=(0, 0, 0), shininess=float(exponent))
    normals = np.stack([np.sqrt(1.0 - x * x), np.zeros_like(x), x], axis=1)
    return np.zeros((len(x), 3)), normals, [LIGHT], material, MODEL


def test_the_thresholds_are_the_float32_square_root_chain_of_2_to_the_minus_62():
    assert FLUSH_THRESHOLDS[0] == 2.0**-62 and len(FLUSH_THRESHOLDS) == 21  # exponents up to 2^20
    for k, threshold in enumerate(FLUSH_THRESHOLDS):
        assert np.float32(threshold) == threshold
        assert threshold ** (2**k) == pytest.approx(2.0**-62, rel=2.0**k * 2.0**-22)


@pytest.mark.parametrize("exponent", [1, 2, 5, 32, 100])
def test_fp32_chains_flush_below_the_threshold_alike_when_baked_and_at_run_time(exponent, monkeypatch):
    threshold = FLUSH_THRESHOLDS[exponent.bit_length() - 1]
    below = threshold * np.array([0.01, 0.5, 0.999])
    above = np.minimum(threshold * np.array([1.001, 1.5, 3.0]), 1.0)
    scene = specular_only(exponent, np.concatenate([below, above]))
    count = len(scene[0])
    assert wl.plan_call(scene[2], scene[3], scene[4], vertex_count=count, precision="fp32").exponents is None
    run_time = wl.shade(*scene, precision="fp32")
    monkeypatch.setattr(plan_module, "BAKE_THRESHOLD", 1)
    assert wl.plan_call(scene[2], scene[3], scene[4], vertex_count=count, precision="fp32").exponents == (exponent, (None,))
    baked = wl.shade(*scene, precision="fp32")
    np.testing.assert_array_equal(baked, run_time)
    reference = wl.shade_reference(*scene).color
    assert (baked[: len(below), :3] == 0.0).all() and (reference[: len(below), :3] < 2.0**-62).all()
    np.testing.assert_allclose(baked[len(below):, :3], reference[len(below):, :3], rtol=1e-5 * exponent, atol=0)
    assert (baked[len(below):, :3] >= 2.0**-125).all()  # kept, and normal: x^e >= x^(2^K) >= ~2^-124


def test_fp64_keeps_what_fp32_flushes():
    x = np.array([0.05, 0.2, 0.5])  # x^32: 2.3e-42 (a float32 subnormal), 4.3e-23, 2.3e-10
    scene = specular_only(32, x)
    fp64 = wl.shade(*scene, precision="fp64", out_dtype=np.float64)
    np.testing.assert_allclose(fp64[:, 0], x**32, rtol=1e-12)
    fp32 = wl.shade(*scene, precision="fp32")
    assert fp32[0, 0] == 0.0 and fp32[1, 0] == 0.0 and fp32[2, 0] == pytest.approx(0.5**32, rel=1e-5)
