"""Range hard cases: no range error for any finite input (issue 11).

For any finite positions, normals, light points and viewer, ``wl.shade``, ``shade_split`` and
``shade_reference`` return finite colours in [0, 1] or raise ValueError naming the argument;
never an OverflowError, a FloatingPointError or a numpy warning. That covers subnormal
coordinates and extents, signed zeros, and magnitudes from 1e-300 to 1.7e308.

* fp16's position scale (a power of two taking the extent to about 1) is 1 for a subnormal
  extent: such a scene gets exactly the zero-extent scene's colours (its positions, 1e-308
  apart at most, round to the same half values). 2^-frexp(1.1e-313) overflowed (the case
  hypothesis 6.173 found).
* Light and viewer points are rebased and scaled as a mantissa and a power of two, so that a
  light 1e10 away from a scene scaled by 2^1000 is pulled in, not made Inf (then NaN).
* The reference takes the difference of two points halved where it overflows.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import warp_light as wl
from hard_case_support import PRECISIONS, TOLERANCE, assert_valid_colours

SPOT = dict(attenuation=(1.0, 0.5, 0.25), spot_cutoff=60.0, spot_direction=(0.0, 0.0, -1.0))


def _scene(position_magnitude: float, light_magnitude: float, seed: int = 1):
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-1.0, 1.0, (7, 3)) * position_magnitude
    positions[0] = 0.0
    positions[1] = -0.0
    normals = rng.normal(size=(7, 3))
    lights = [
        wl.Light(position=tuple(rng.uniform(-1.0, 1.0, 3) * light_magnitude) + (1.0,), **SPOT),
        wl.Light(position=tuple(rng.uniform(-1.0, 1.0, 3) * light_magnitude) + (1.0,), attenuation=(0.0, 1e-300, 0.0)),
        wl.Light(position=(0.0, 1.0, 1.0, 0.0)),
    ]
    model = wl.LightModel(local_viewer=True, viewer_position=tuple(rng.uniform(-1.0, 1.0, 3) * light_magnitude))
    material = wl.Material(specular=(1.0, 1.0, 1.0, 1.0), shininess=10.0)
    return positions, normals, lights, material, model


MAGNITUDES = [0.0, 5e-324, 1.1e-313, 1e-300, 1e-30, 1.0, 1e30, 1e300, 1.7e308]
LIGHT_MAGNITUDES = [1e-300, 1.0, 1e10, 1e300, 1.7e308]


@pytest.mark.parametrize("precision", PRECISIONS + ("reference",))
@pytest.mark.parametrize("position_magnitude", MAGNITUDES)
def test_any_finite_magnitude_gives_colours_or_a_value_error(precision, position_magnitude):
    for light_magnitude in LIGHT_MAGNITUDES:
        scene = _scene(position_magnitude, light_magnitude)
        with warnings.catch_warnings(), np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
            warnings.simplefilter("error")
            try:
                if precision == "reference":
                    colours = wl.shade_reference(*scene).color
                else:
                    colours = wl.shade(*scene, precision=precision)
                    split = wl.shade_split(*scene, precision=precision)
                    assert_valid_colours(split.primary, precision)
                    assert_valid_colours(split.secondary, precision)
            except ValueError as error:
                # only fp32/fp64 refuse, and only positions too wide for their squared distances
                assert precision in ("fp32", "fp64") and position_magnitude >= 1e30, error
                assert "positions" in str(error) and "precision" in str(error)
                continue
        assert_valid_colours(colours, f"{precision} at {position_magnitude:g}, lights at {light_magnitude:g}")


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("subnormal", [1.1e-313, 2.2250738585072e-313, 5e-324, -3e-320])
def test_a_subnormal_extent_shades_as_the_zero_extent(precision, subnormal):
    """The regression hypothesis 6.173 found (fp16 OverflowError in position_scale)."""
    zero = np.zeros((5, 3))
    tiny = zero.copy()
    tiny[0, 0] = subnormal
    tiny[3, 2] = -subnormal
    normals = np.random.default_rng(4).normal(size=(5, 3))
    lights = [wl.Light(position=(0.3, 0.2, 1.0, 1.0), attenuation=(1.0, 0.3, 0.2), specular=(1, 1, 1, 1))]
    material = wl.Material(specular=(1.0, 1.0, 1.0, 1.0), shininess=5.0)
    model = wl.LightModel(local_viewer=True)
    at_zero = wl.shade(zero, normals, lights, material, model, precision=precision, out_dtype=np.float64)
    at_tiny = wl.shade(tiny, normals, lights, material, model, precision=precision, out_dtype=np.float64)
    np.testing.assert_array_equal(at_tiny, at_zero)
    reference = wl.shade_reference(zero, normals, lights, material, model).color
    assert np.abs(at_zero - reference).max() <= TOLERANCE[precision]


@pytest.mark.parametrize("precision", PRECISIONS)
def test_a_tiny_scene_lit_by_tiny_lights(precision):
    """A scene of extent 1e-300 whose lights and viewer are 1e-300 away too.

    The reference, fp32 and fp64 follow the zero-length convention (reference.py: a vector
    whose squared length is below 2^-126 has no direction and a vertex that close to a light
    sits at it), so every vertex is "at" its lights. fp16 scales positions by a power of two to
    an extent of about 1 first (kernels.position_scale) and so sees the scene at unit size:
    its colours are those of the unit scene (the equation is scale-free once attenuation is
    off). Both are finite and valid; this pins which one each precision gives.
    """
    positions, normals, lights, material, model = _scene(1.0, 1.0, seed=7)
    lights = [light.replace(attenuation=(1.0, 0.0, 0.0)) for light in lights]
    scale = 2.0**-997

    def scaled(light):
        if light.is_directional:
            return light
        return light.replace(position=tuple(c * scale for c in light.point) + (1.0,))

    small = (positions * scale, normals, [scaled(light) for light in lights], material,
             model.replace(viewer_position=tuple(c * scale for c in model.viewer_position)))
    got = wl.shade(*small, precision=precision, out_dtype=np.float64)
    if precision == "fp16":
        expected = wl.shade_reference(positions, normals, lights, material, model).color
        assert np.abs(got - expected).max() <= 1e-2  # half's 2^-11 of the unit scene, as at any size
    else:
        expected = wl.shade_reference(*small).color
        assert np.abs(got - expected).max() <= TOLERANCE[precision]


def test_a_light_beyond_the_overflow_of_its_offset_is_far_not_nan():
    """A light at +1.7e308 seen from vertices at -1.7e308: the offset overflows float64; the
    light is attenuated to 0 (d = Inf) and its direction kept."""
    positions = np.array([[-1.7e308, 0.0, 0.0], [-1.7e308, 1.0, 0.0]])
    normals = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    far = wl.Light(position=(1.7e308, 0.0, 0.0, 1.0), attenuation=(1.0, 1.0, 0.0))
    unattenuated = wl.Light(position=(1.7e308, 0.0, 0.0, 1.0))
    material = wl.Material(ambient=(0.0, 0.0, 0.0, 1.0))
    model = wl.LightModel(ambient=(0.0, 0.0, 0.0, 1.0))
    with np.errstate(over="raise", invalid="raise"):
        attenuated = wl.shade_reference(positions, normals, [far], material, model).color
        lit = wl.shade_reference(positions, normals, [unattenuated], material, model).color
    np.testing.assert_array_equal(attenuated[:, :3], 0.0)
    np.testing.assert_allclose(lit[:, :3], 0.8, atol=1e-15)  # n.VP = 1, GL's LIGHT0 diffuse 1 x material 0.8
    fp16 = wl.shade(positions, normals, [unattenuated], material, model, precision="fp16", out_dtype=np.float64)
    np.testing.assert_allclose(fp16[:, :3], 0.8, atol=TOLERANCE["fp16"])


@pytest.mark.parametrize("precision", ["fp32", "fp16"])
def test_values_beyond_float32_are_packed_without_a_warning(precision):
    """Found by tools/fuzz.py (2026-12-15): fp32/fp16 narrowed the scene ambient and a
    directional light's attenuation (unused: att = 1) unclipped, so numpy warned "overflow
    encountered in cast". The colours: scene ambient 1e300 x material ambient 0.2 saturates to
    1; a directional light along the normal gives 0.04 + 0.8 = 0.84 whatever its k."""
    positions = np.zeros((2, 3))
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    huge_ambient = wl.LightModel(ambient=(1e300, 1e300, 1e300, 1.0))
    directional = wl.Light(position=(0.0, 0.0, 1.0, 0.0), attenuation=(0.0, 0.0, 1e300))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        saturated = wl.shade(positions, normals, [wl.Light()], wl.Material(), huge_ambient, precision=precision,
                             vertex_color=np.full((2, 3), 0.5))
        lit = wl.shade(positions, normals, [directional], precision=precision, out_dtype=np.float64)
    np.testing.assert_array_equal(saturated, 1.0)
    np.testing.assert_allclose(lit[:, :3], 0.84, atol=TOLERANCE[precision])
