"""Hard cases of precision: fp16's range, high exponents, grazing light, colours far above 1,
and the sum of 1000 small contributions.

fp16 kernels hold vertex data in half (positions rebased and scaled by a power of two to an
extent of about 1) but compute geometry (directions, distances, squared distances,
attenuation, both powers) in float32 and accumulate the colour sums in float32, rounding to
half once (kernels.py). So distances and squared distances beyond half's range (65504) or
below its normal range (6.1e-5), and powers down to float32's, cost no more than the rounding
of the inputs and of the result: measured below 1e-3 here (docs/hard-cases.md).
"""

from __future__ import annotations

import numpy as np
import pytest

import warp_light as wl
from hard_case_support import (
    BLACK,
    DARK,
    PRECISIONS,
    TOLERANCE,
    USD_TOLERANCE,
    WHITE,
    add_light,
    add_mesh,
    assert_close,
    engine_shade,
    assert_valid_colours,
    check_case,
    new_stage,
    record,
    rgba,
    shade_usd,
)

# --------------------------------------------------------------------------------------
# fp16: distances, squared distances and powers outside half's range

FP16_RANGE_CASES = {
    # name: (light point, attenuation, vertex x positions); the light is on +X, normals face it
    "d^2=9e4>65504": ((300.0, 0.0, 0.0), (0.0, 0.0, 1e-5), (0.0, 1.0)),
    "d=1e5>65504": ((1e5, 0.0, 0.0), (0.0, 1e-5, 0.0), (0.0, 1.0)),
    "d^2=2.5e-7<6e-5": ((1e-3, 0.0, 0.0), (0.0, 0.0, 1e6), (0.0, 5e-4)),
    "d=1e-6": ((1e-6, 0.0, 0.0), (0.0, 1e6, 0.0), (0.0, 5e-7)),
}


@pytest.mark.parametrize("case", FP16_RANGE_CASES)
@pytest.mark.parametrize("precision", PRECISIONS)
def test_distances_outside_half_range(precision, case):
    light_point, attenuation, xs = FP16_RANGE_CASES[case]
    positions = [[x, 0.0, 0.0] for x in xs]
    light = wl.Light(position=tuple(light_point) + (1.0,), attenuation=attenuation)
    colours = check_case(positions, [[1.0, 0.0, 0.0]] * len(xs), [light], precision=precision)
    assert colours[:, 0].min() > 0.05  # lit: att is neither 0 nor saturated by a range problem


@pytest.mark.parametrize("size", [2e5, 1e9, 1e-6], ids=lambda s: f"{s:g}")
@pytest.mark.parametrize("precision", PRECISIONS)
def test_scene_extents_outside_half_range(precision, size):
    """A scene 2e5 or 1e9 wide (beyond half's 65504) or 1e-6 wide (below its normal range): fp16
    stores positions scaled by a power of two (kernels.position_scale), so it shades them with
    the error it has on a unit scene. (fp32 refuses extents beyond 1e18, fp64 beyond 1e150.)"""
    rng = np.random.default_rng(3)
    positions = rng.uniform(-0.5, 0.5, (50, 3)) * size
    normals = rng.normal(size=(50, 3))
    lights = [wl.Light(position=(0.3 * size, 0.8 * size, 0.6 * size, 1.0), attenuation=(0.5, 0.5 / size, 0.5 / size**2),
                       specular=WHITE),
              wl.Light(position=(0.0, 0.0, 0.0, 1.0), spot_cutoff=60.0, spot_direction=(0.0, 0.0, 1.0), spot_exponent=2.0)]
    model = wl.LightModel(local_viewer=True, viewer_position=(0.0, 0.0, 2.0 * size))
    material = wl.Material(specular=rgba(0.5), shininess=16.0)
    colours = check_case(positions, normals, lights, material, model, precision=precision)
    assert colours[:, :3].std() > 0.05


@pytest.mark.parametrize("precision", PRECISIONS)
def test_powers_below_half_range(precision):
    """0.9^128 = 1.4e-6 and 0.5^128 = 2.9e-39 (below half's smallest subnormal, 6e-8): in float32
    they are computed, and what they add is below half's resolution of the sum."""
    cosines = np.array([0.9, 0.5, 0.99])
    normals = np.stack([np.sqrt(1.0 - cosines**2), np.zeros(3), cosines], axis=1)
    specular = wl.Material(ambient=BLACK, diffuse=BLACK, specular=WHITE, shininess=128.0)
    check_case(np.zeros((3, 3)), normals, [wl.Light(position=(0.0, 0.0, 1.0, 0.0))], specular, DARK,
               precision=precision, expected=[rgba(c**128) for c in cosines])
    spot = wl.Light(position=(0.0, 0.0, 0.0, 1.0), ambient=WHITE, diffuse=BLACK, specular=BLACK, spot_exponent=128.0,
                    spot_cutoff=89.0, spot_direction=(0.0, 0.0, -1.0))
    positions = np.stack([np.sqrt(1.0 - cosines**2), np.zeros(3), -cosines], axis=1) * 3.0
    check_case(positions, [[0.0, 0.0, 1.0]] * 3, [spot], wl.Material(ambient=WHITE), DARK, precision=precision,
               expected=[rgba(c**128) for c in cosines])


# --------------------------------------------------------------------------------------
# Exponent 128 with n.h just below 1


@pytest.mark.parametrize("precision", PRECISIONS)
def test_shininess_128_with_n_dot_h_just_below_one(precision):
    """x^128 amplifies the error of x by 128: float32's n.h (rounded to 6e-8) gives up to
    128 x 6e-8 = 7.6e-6 (measured 3e-6); n.h = cos(1e-4) = 1 - 5e-9 rounds to 1 in float32."""
    angles = np.array([1e-4, 1e-3, 1e-2, 0.05, 0.1, 0.2])
    normals = np.stack([np.sin(angles), np.zeros_like(angles), np.cos(angles)], axis=1)
    specular = wl.Material(ambient=BLACK, diffuse=BLACK, specular=WHITE, shininess=128.0)
    check_case(np.zeros((6, 3)), normals, [wl.Light(position=(0.0, 0.0, 1.0, 0.0))], specular, DARK,
               precision=precision, expected=[rgba(np.cos(a) ** 128) for a in angles])


@pytest.mark.parametrize("exponent", [1e4, 1e30, 1e300])
@pytest.mark.parametrize("precision", PRECISIONS)
def test_exponents_far_above_128_stay_finite(precision, exponent):
    """Accepted beyond GL's 128 (1e300 is Inf in float32): colours finite and in [0, 1], n.h = 1
    gives 1^s = 1 and n.h = 0.5 gives 0. (In between, x^s's error is s times x's: fp32 is only
    meaningful for s x 6e-8 << 1; docs/hard-cases.md.)"""
    normals = [[0.0, 0.0, 1.0], [np.sqrt(0.75), 0.0, 0.5]]
    material = wl.Material(ambient=BLACK, diffuse=BLACK, specular=WHITE, shininess=exponent)
    colours = check_case(np.zeros((2, 3)), normals, [wl.Light(position=(0.0, 0.0, 1.0, 0.0))], material, DARK,
                         precision=precision, expected=[rgba(1.0), rgba(0.0)])
    assert_valid_colours(colours, precision)


# --------------------------------------------------------------------------------------
# n.L tiny and positive near grazing

GRAZING = np.array([1e-3, 1e-7, 1e-12, 1e-20, 1e-30])


@pytest.mark.parametrize("precision", PRECISIONS)
def test_grazing_light_is_continuous(precision):
    """n = (1, 0, eps), light +Z: diffuse 0.8 eps and specular 0.5 eps^10: tiny, finite, not 0/0."""
    normals = np.stack([np.ones_like(GRAZING), np.zeros_like(GRAZING), GRAZING], axis=1)
    material = wl.Material(ambient=BLACK, specular=rgba(0.5), shininess=10.0)
    check_case(np.zeros((5, 3)), normals, [wl.Light(position=(0.0, 0.0, 1.0, 0.0))], material, DARK,
               precision=precision, expected=[rgba(0.8 * e / np.hypot(1.0, e) + 0.5 * (e / np.hypot(1.0, e)) ** 10) for e in GRAZING])


@pytest.mark.parametrize("precision", ["fp64", "fp32"])
def test_grazing_light_with_shininess_zero_keeps_the_specular_gate_open(precision):
    """The f_i gate is a discontinuity of the spec: n.VP > 0 however small gives the full 0^0
    specular. fp64 and fp32 keep n.VP = eps > 0 down to 1e-30: specular 0.5 (+ diffuse ~0)."""
    normals = np.stack([np.ones_like(GRAZING), np.zeros_like(GRAZING), GRAZING], axis=1)
    material = wl.Material(ambient=BLACK, specular=rgba(0.5), shininess=0.0)
    check_case(np.zeros((5, 3)), normals, [wl.Light(position=(0.0, 0.0, 1.0, 0.0))], material, DARK,
               precision=precision, expected=[rgba(0.5 + 0.8 * e / np.hypot(1.0, e)) for e in GRAZING])


def test_grazing_light_with_shininess_zero_in_fp16_closes_the_gate_below_half_resolution():
    """fp16 stores the (host-normalized) normal in half: a component below 2^-25 = 3e-8 rounds to
    0, so n.VP = 0 and f_i = 0 there: no specular. This is the one documented fp16 departure at
    the f_i discontinuity (eps >= 1e-7 still opens it)."""
    normals = np.stack([np.ones_like(GRAZING), np.zeros_like(GRAZING), GRAZING], axis=1)
    material = wl.Material(ambient=BLACK, specular=rgba(0.5), shininess=0.0)
    colours = wl.shade(np.zeros((5, 3)), normals, [wl.Light(position=(0.0, 0.0, 1.0, 0.0))], material, DARK, precision="fp16")
    assert_close(colours[:2, 0], [0.5 + 0.8e-3, 0.5], TOLERANCE["fp16"], "eps 1e-3, 1e-7")
    np.testing.assert_array_equal(colours[2:, :3], 0.0)


# --------------------------------------------------------------------------------------
# Colours far above 1 before clamping


@pytest.mark.parametrize("precision", PRECISIONS)
def test_intensities_in_the_thousands(precision):
    """Diffuse (5000, 3000, 1e-4) and specular 2000 through 1/d^2: most channels clamp to 1, the
    faint one stays exact, the far vertices (d^2 ~ 1e4) are mid-range. An intensity I amplifies
    every rounding by I att: where the unclamped sum still ends below 1 with I att >> 1 (n.VP
    ~ 1e-3, grazing) the error bound is the precision's tolerance times I att (fp16 holds n.VP
    to 2^-11: at I att = 500 that is no digit at all; fp32 measured 2.6e-5 at I att = 555)."""
    rng = np.random.default_rng(7)
    positions = np.concatenate([rng.normal(size=(30, 3)), rng.normal(size=(30, 3)) + [0.0, 0.0, -95.0]])
    normals = rng.normal(size=(60, 3))
    light = wl.Light(position=(1.0, 2.0, 3.0, 1.0), diffuse=(5000.0, 3000.0, 1e-4, 1.0), specular=rgba(2000.0),
                     attenuation=(0.0, 0.0, 1.0))
    material = wl.Material(specular=rgba(0.2), shininess=20.0)
    colours = engine_shade(positions, normals, [light], material, precision=precision)
    assert_valid_colours(colours, precision)
    reference = wl.shade_reference(positions, normals, [light], material).color
    gain = 5000.0 / np.sum((positions - light.point) ** 2, axis=1)  # I att, the amplification
    bound = TOLERANCE[precision] * np.maximum(1.0, gain)[:, None]
    record(f"{precision} error / (tolerance x I att)", float(np.max(np.abs(colours - reference) / bound)), 1.0)
    assert (np.abs(colours - reference) <= bound).all(), np.max(np.abs(colours - reference) / bound)
    assert (reference[:, 0] == 1.0).any() and ((reference[:, 0] > 0.1) & (reference[:, 0] < 0.9)).any()
    far = gain < 1.0  # the far group: no amplification, the plain tolerance
    assert far.sum() == 30
    assert_close(colours[far], reference[far], TOLERANCE[precision], f"{precision}, the far group")


@pytest.mark.parametrize("precision", PRECISIONS)
def test_usd_intensities_in_the_thousands(precision):
    stage = new_stage(ambient=(0.2, 0.2, 0.2))
    points = [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]]
    add_mesh(stage, "/Quad", points, [4], [0, 1, 2, 3], normals=[[0.0, 0.0, 1.0]] * 4)
    add_light(stage, "/Far", color=(1.0, 0.5, 1e-7), intensity=5000.0, attenuation=(0.0, 0.0, 1.0), translate=(0.0, 0.0, 80.0))
    colours, _, _ = shade_usd(stage, "/Quad", precision)
    light = wl.Light(position=(0.0, 0.0, 80.0, 1.0), diffuse=(5000.0, 2500.0, 5000.0 * 1e-7, 1.0),
                     specular=(5000.0, 2500.0, 5000.0 * 1e-7, 1.0), attenuation=(0.0, 0.0, 1.0))
    expected = wl.shade_reference(points, [[0.0, 0.0, 1.0]] * 4, [light], wl.Material(), wl.LightModel()).color
    assert_close(colours, expected[:, :3], USD_TOLERANCE[precision], f"USD {precision}")
    assert 0.3 < expected[0, 0] < 0.9  # 0.8 x 5000 / 6402 + 0.04: mid-range, not clamped


# --------------------------------------------------------------------------------------
# 1000 lights, each contributing a tiny amount

#: The summation error bound per precision (measured on the configurations below: see
#: docs/hard-cases.md; fp16 summed in half, before the kernels accumulated in float32, was off
#: by 1.5e-2).
SUM_BOUND = {"fp64": 1e-12, "fp32": 1e-5, "fp16": 5e-4}


@pytest.mark.parametrize("each", [2e-4, 1e-5], ids=["2e-4", "1e-5"])
@pytest.mark.parametrize("precision", PRECISIONS)
def test_thousand_small_lights_sum_accurately(precision, each):
    rng = np.random.default_rng(2)
    positions = rng.uniform(-1.0, 1.0, (100, 3))
    normals = rng.normal(size=(100, 3))
    lights = [
        wl.Light(position=tuple(rng.normal(size=3)) + (0.0,), ambient=rgba(each), diffuse=(3 * each, 2 * each, each, 1.0),
                 specular=BLACK)
        for _ in range(1000)
    ]
    material = wl.Material(ambient=WHITE)
    colours = engine_shade(positions, normals, lights, material, DARK, precision=precision)
    reference = wl.shade_reference(positions, normals, lights, material, DARK).color
    assert reference[:, :3].max() < 0.9 and reference[:, :3].min() > 0.5 * 1000 * each  # no clamping
    assert_close(colours, reference, SUM_BOUND[precision], f"{precision}, 1000 lights of {each:g}")
