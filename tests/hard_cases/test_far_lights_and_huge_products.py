"""Two findings of tools/fuzz.py (F2, F3 in docs/hard-cases.md), fixed and pinned.

F2: a positional light whose (x, y, z) / w overflows (w = 5e-324) was dropped by the engine
(0.04 instead of 0.84) and made the reference divide Inf by Inf (NaN with attenuation). It now
sits on its ray at model.FAR_POINT = 1e300: as good as directional. Hand-derived: a vertex at
the origin with normal +Z, GL's default material (ambient 0.2, diffuse 0.8) and scene ambient
0.2, under a white light straight above: 0.2 * 0.2 + 0.8 * 1 = 0.84; with attenuation
(0, 0, 1) at d >= 1e300 the light adds 0 (and its ambient too): 0.04.

F3: colour products past the largest double (a_cm a_cli = 1e300 * 1e300) times an attenuation
that underflows to 0 gave NaN in the reference. Products are clipped to +-2^64 in the
reference as the engine packs them, so the term is 0 in both.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import warp_light as wl
from hard_case_support import PRECISIONS, TOLERANCE

ORIGIN_UP = (np.zeros((2, 3)), np.tile([0.0, 0.0, 1.0], (2, 1)))



@pytest.mark.parametrize("w", [5e-324, 1e-310, 2.2e-308])
@pytest.mark.parametrize("attenuation, expected", [((1.0, 0.0, 0.0), 0.84), ((0.0, 0.0, 1.0), 0.04), ((0.0, 1.0, 0.0), 0.04)])
def test_a_light_whose_point_overflows_is_far_along_its_ray(w, attenuation, expected):
    positions, normals = ORIGIN_UP
    light = wl.Light(position=(0.0, 0.0, 1.0, w), attenuation=attenuation)
    assert light.point == ((0.0, 0.0, 1e300) if w < 1e-308 else (0.0, 0.0, 1.0 / w))  # 1 / w overflows below 5.6e-309
    with warnings.catch_warnings(), np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
        warnings.simplefilter("error")
        reference = wl.shade_reference(positions, normals, [light]).color
        np.testing.assert_allclose(reference[:, :3], expected, rtol=0, atol=1e-15)
        for precision in PRECISIONS:
            colours = wl.shade(positions, normals, [light], precision=precision, out_dtype=np.float64)
            np.testing.assert_allclose(colours[:, :3], expected, rtol=0, atol=TOLERANCE[precision])


def test_a_negative_tiny_w_puts_the_light_on_the_other_side():
    positions, normals = ORIGIN_UP
    light = wl.Light(position=(0.0, 0.0, 1.0, -5e-324))
    assert light.point == (0.0, 0.0, -1e300)
    np.testing.assert_allclose(wl.shade_reference(positions, normals, [light]).color[:, :3], 0.04, atol=1e-15)  # behind: ambient only


@pytest.mark.parametrize("precision", PRECISIONS + ("reference",))
def test_colour_products_past_the_largest_double_times_zero_attenuation_are_zero(precision):
    positions = np.tile([0.0, 0.0, 1e300], (2, 1))
    normals = np.tile([0.0, 0.0, 1.0], (2, 1))
    light = wl.Light(position=(0.0, 0.0, 0.0, 1.0), ambient=(0.0, 1e300, 0.0, 0.0), diffuse=(0.0, 0.0, 0.0, 0.0),
                     specular=(0.0, 0.0, 0.0, 0.0), attenuation=(0.0, 0.0, 1.0))
    material = wl.Material(ambient=(0.0, 1e300, 0.0, 0.0), diffuse=(0.0, 0.0, 0.0, 1.0))
    model = wl.LightModel(ambient=(0.0, 0.0, 0.0, 0.0))
    with warnings.catch_warnings(), np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
        warnings.simplefilter("error")
        if precision == "reference":
            colours = wl.shade_reference(positions, normals, [light], material, model).color
        else:
            colours = wl.shade(positions, normals, [light], material, model, precision=precision)
    np.testing.assert_array_equal(colours, np.tile([0.0, 0.0, 0.0, 1.0], (2, 1)))


def test_the_scene_ambient_product_is_clipped_like_the_others():
    """e_cm + a_cm a_cs past the largest double saturates to 1 (not Inf, not NaN)."""
    positions, normals = ORIGIN_UP
    model = wl.LightModel(ambient=(1e300, 1e300, 1e300, 1.0))
    material = wl.Material(ambient=(1e300, 0.5, 0.0, 1.0))
    reference = wl.shade_reference(positions, normals, [], material, model).color
    np.testing.assert_array_equal(reference[:, :3], np.tile([1.0, 1.0, 0.0], (2, 1)))
