"""Hard cases of attenuation: overflow to Inf, k0 = 0 at d = 0, tiny and huge coefficients.

att_i = 1 / (k0 + k1 d + k2 d^2) (section 2.14.1). The project's rules (reference.py): a zero
coefficient contributes nothing even where d or d^2 is infinite; a denominator below 2^-126
(k0 = 0 at d = 0) is taken as 2^-126, so that att is huge but finite; an infinite denominator
gives att = 0: the light contributes nothing, never NaN. In the engine, coefficients beyond
the kernel's type are clipped to its largest finite value, and a light farther than the
kernel's point limit (fp32: 1e18) is pulled in along its ray with its coefficients re-expanded
for the shorter distance (kernels._packed_attenuation), so that far lights keep their value.
"""

from __future__ import annotations

import pytest

import warp_light as wl
from hard_case_support import (
    BLACK,
    DARK,
    PRECISIONS,
    USD_TOLERANCE,
    WHITE,
    add_light,
    add_mesh,
    assert_close,
    check_case,
    new_stage,
    rgba,
    shade_usd,
)

HALF = rgba(0.5)
#: Ambient-only light and material: the colour is a_cm a_cli att = 0.25 att.
AMBIENT_ONLY = wl.Material(ambient=HALF, diffuse=BLACK)


def ambient_light(position, attenuation, **changes):
    return wl.Light(position=tuple(position) + (1.0,), ambient=HALF, diffuse=BLACK, specular=BLACK,
                    attenuation=attenuation, **changes)


@pytest.mark.parametrize(
    "attenuation, distance",
    [((0.0, 0.0, 1e300), 1e5), ((0.0, 0.0, 1e30), 1e5), ((0.0, 1e300, 0.0), 2.0), ((1.0, 0.0, 1.0), 1e15)],
    ids=["k2=1e300,d=1e5", "k2=1e30,d=1e5", "k1=1e300", "k2=1,d=1e15"],
)
@pytest.mark.parametrize("precision", PRECISIONS)
def test_overflowing_denominator_gives_no_contribution(precision, attenuation, distance):
    """k2 d^2 (or k1 d) beyond the type's range: Inf, att = 0, the light adds nothing (not NaN).
    A white diffuse light facing the vertex would otherwise give 1; only the emission stays."""
    light = wl.Light(position=(0.0, 0.0, 0.0, 1.0), ambient=WHITE, attenuation=attenuation)
    material = wl.Material(emission=(0.25, 0.0, 0.0, 1.0), ambient=WHITE, diffuse=WHITE)
    check_case([[distance, 0.0, 0.0]], [[-1.0, 0.0, 0.0]], [light], material, DARK, precision=precision,
               expected=[(0.25, 0.0, 0.0, 1.0)])


@pytest.mark.parametrize("attenuation", [(2.0, 0.0, 1e300), (2.0, 1e300, 0.0), (2.0, 1e300, 1e300)])
@pytest.mark.parametrize("precision", PRECISIONS)
def test_huge_coefficients_at_distance_zero_keep_k0(precision, attenuation):
    """d = 0 with k1 or k2 = 1e300 (Inf in float32): k1 d = k2 d^2 = 0, att = 1/k0 = 0.5 exactly.
    (Before the coefficients were clipped to float32's largest value, Inf x 0 = NaN saturated to 1.)"""
    check_case([[1.0, 2.0, 3.0], [1.0, 2.0, 4.0]], [[0.0, 0.0, 1.0]] * 2, [ambient_light((1.0, 2.0, 3.0), attenuation)],
               AMBIENT_ONLY, DARK, precision=precision, expected=[rgba(0.125), rgba(0.0)])


@pytest.mark.parametrize("precision", PRECISIONS)
def test_huge_constant_coefficient_gives_zero(precision):
    """k0 = 1e300: att = 1e-300 (float32: 1/3.4e38 = 2.9e-39), 0 to every precision's resolution."""
    check_case([[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]], [ambient_light((1.0, 0.0, 0.0), (1e300, 0.0, 0.0))],
               AMBIENT_ONLY, DARK, precision=precision, expected=[rgba(0.0)])


@pytest.mark.parametrize("attenuation", [(0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 3.0, 1e-30)])
@pytest.mark.parametrize("precision", PRECISIONS)
def test_k0_zero_at_distance_zero_saturates_non_zero_terms_only(precision, attenuation):
    """k0 = 0 at d = 0: att = 1 / 2^-126 = 8.5e37: a non-zero ambient term saturates to 1; a zero
    term (green and blue light ambient 0) stays exactly 0, not 0 x Inf = NaN."""
    light = ambient_light((1.0, 2.0, 3.0), attenuation).replace(ambient=(1e-20, 0.0, 0.0, 1.0))
    check_case([[1.0, 2.0, 3.0]], [[0.0, 0.0, 1.0]], [light], wl.Material(ambient=WHITE, diffuse=BLACK), DARK,
               precision=precision, expected=[(1.0, 0.0, 0.0, 1.0)])


@pytest.mark.parametrize(
    "light_point, attenuation, value",
    [
        ((1e15, 0.0, 0.0), (0.0, 0.0, 1e-30), 0.25),  # k2 d^2 = 1
        ((1e20, 0.0, 0.0), (0.0, 1e-20, 0.0), 0.25),  # k1 d = 1; fp32 pulls the light in to 1e18
        ((1e150, 0.0, 0.0), (0.0, 0.0, 1e-300), 0.25),  # k2 d^2 = 1; k2 underflows float32
        ((1e20, 0.0, 0.0), (0.0, 0.0, 4e-40), 0.0625),  # k2 d^2 = 4
        ((1.0, 0.0, 0.0), (1e-30, 0.0, 0.0), 1.0),  # att = 1e30: saturates
    ],
    ids=["k2=1e-30,d=1e15", "k1=1e-20,d=1e20", "k2=1e-300,d=1e150", "k2=4e-40,d=1e20", "k0=1e-30"],
)
@pytest.mark.parametrize("precision", PRECISIONS)
def test_tiny_coefficients_far_away_keep_their_attenuation(precision, light_point, attenuation, value):
    check_case([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [[0.0, 0.0, 1.0]] * 2, [ambient_light(light_point, attenuation)],
               AMBIENT_ONLY, DARK, precision=precision, expected=[rgba(value)] * 2)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_usd_attenuation_overflow_and_distance_zero(precision):
    """Through USD: gl:attenuation (0, 0, 1e30) (float3) on a SphereLight 1e5 from a quad adds
    nothing; gl:attenuation (0, 0, 1) with a corner exactly at the light saturates that corner."""
    stage = new_stage()
    far = [[1e5, 0.0, 0.0], [1e5, 1.0, 0.0], [1e5, 1.0, 1.0], [1e5, 0.0, 1.0]]
    add_mesh(stage, "/Far", far, [4], [0, 1, 2, 3], normals=[[-1.0, 0.0, 0.0]] * 4)
    near = [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]]
    add_mesh(stage, "/Near", near, [3], [0, 1, 2], normals=[[0.0, 0.0, 1.0]] * 3)
    add_light(stage, "/Far_light", ambient=(1.0, 1.0, 1.0), attenuation=(0.0, 0.0, 1e30))
    colours, _, _ = shade_usd(stage, "/Far", precision)
    assert_close(colours, 0.0, USD_TOLERANCE[precision], "USD far quad")

    stage = new_stage()
    add_mesh(stage, "/Near", near, [3], [0, 1, 2], normals=[[0.0, 0.0, 1.0]] * 3)
    add_light(stage, "/Light", ambient=(0.5, 0.0, 0.0), attenuation=(0.0, 0.0, 1.0))
    colours, _, _ = shade_usd(stage, "/Near", precision)
    light = wl.Light(position=(0, 0, 0, 1), ambient=(0.5, 0.0, 0.0, 1.0), attenuation=(0.0, 0.0, 1.0))
    expected = wl.shade_reference(near, [[0.0, 0.0, 1.0]] * 3, [light], wl.Material(), DARK).color
    assert_close(expected[0], (1.0, 0.0, 0.0, 1.0), 1e-12, "reference at the light")
    assert_close(colours, expected[:, :3], USD_TOLERANCE[precision], f"USD near triangle {precision}")


@pytest.mark.parametrize("precision", PRECISIONS)
def test_usd_physical_falloff_at_the_light_is_finite(precision):
    """falloff="physical" (k = (0, 0, 1)): a vertex at a SphereLight gets a huge but finite att."""
    stage = new_stage()
    points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    add_mesh(stage, "/Triangle", points, [3], [0, 1, 2], normals=[[0.0, 0.0, 1.0]] * 3)
    add_light(stage, "/Light", ambient=(0.5, 0.0, 0.0))
    colours, _, _ = shade_usd(stage, "/Triangle", precision, falloff="physical")
    assert_close(colours[0], (1.0, 0.0, 0.0), USD_TOLERANCE[precision], "USD at the light")
