"""The float64 reference against values derived by hand from the spec's equation."""

import math

import numpy as np
import pytest

import warp_light as wl
from warp_light.reference import shade_reference

BLACK = (0.0, 0.0, 0.0, 1.0)
WHITE = (1.0, 1.0, 1.0, 1.0)


def one_vertex(position, normal, lights, material=wl.Material(), model=wl.LightModel(), **kwargs):
    shaded = shade_reference(np.array([position], float), np.array([normal], float), lights, material, model, **kwargs)
    return shaded.primary[0], shaded.secondary[0], shaded.color[0]


def test_defaults_facing_the_default_light():
    # e + a_cm*a_cs + d_cm*d_cl (n.L = 1): 0 + 0.2*0.2 + 0.8*1 = 0.84; alpha = diffuse alpha.
    _, secondary, color = one_vertex((0, 0, -1), (0, 0, 1), [wl.Light()])
    np.testing.assert_allclose(color, [0.84, 0.84, 0.84, 1.0], atol=1e-15)
    np.testing.assert_array_equal(secondary, [0, 0, 0, 1])


def test_unnormalized_normal_is_normalized_and_diffuse_follows_the_cosine():
    _, _, color = one_vertex((0, 0, -1), (0, 3, 3), [wl.Light()])
    expected = 0.04 + 0.8 * math.cos(math.radians(45))
    np.testing.assert_allclose(color[:3], expected, atol=1e-15)


def test_emission_and_light_ambient_and_alpha():
    material = wl.Material(ambient=(0.5, 0.25, 1.0), diffuse=(0, 0, 0, 0.3), emission=(0.1, 0.2, 0.3))
    light = wl.Light(ambient=(0.2, 0.4, 0.6), diffuse=BLACK, specular=BLACK)
    model = wl.LightModel(ambient=(0.1, 0.1, 0.1))
    _, _, color = one_vertex((0, 0, -1), (0, 0, 1), [light], material, model)
    expected = np.array([0.1, 0.2, 0.3]) + np.array([0.5, 0.25, 1.0]) * 0.1 + np.array([0.5, 0.25, 1.0]) * [0.2, 0.4, 0.6]
    np.testing.assert_allclose(color, [*expected, 0.3], atol=1e-15)


def test_specular_infinite_viewer_blinn_phong():
    # Light along +Z, infinite viewer +Z: h = +Z. Normal tilted 30 degrees: n.L = n.h = cos 30.
    theta = math.radians(30)
    normal = (math.sin(theta), 0, math.cos(theta))
    material = wl.Material(ambient=BLACK, diffuse=BLACK, specular=(0.5, 0.5, 0.5), shininess=10)
    _, _, color = one_vertex((0, 0, -1), normal, [wl.Light()], material, wl.LightModel(ambient=BLACK))
    np.testing.assert_allclose(color[:3], 0.5 * math.cos(theta) ** 10, atol=1e-15)


def test_specular_local_viewer_uses_the_direction_to_the_eye():
    # Vertex (1, 0, -1), normal +Z, directional light +Z. VP_e = (-1, 0, 1)/sqrt2.
    # h = (0,0,1) + (-1,0,1)/sqrt2 ; n.h = h_z/|h|.
    material = wl.Material(ambient=BLACK, diffuse=BLACK, specular=WHITE, shininess=4)
    model = wl.LightModel(ambient=BLACK, local_viewer=True)
    _, _, color = one_vertex((1, 0, -1), (0, 0, 1), [wl.Light()], material, model)
    half = np.array([0, 0, 1]) + np.array([-1, 0, 1]) / math.sqrt(2)
    np.testing.assert_allclose(color[:3], (half[2] / np.linalg.norm(half)) ** 4, atol=1e-15)


def test_no_specular_on_the_unlit_side_f_i():
    material = wl.Material(specular=WHITE, shininess=1)
    # Normal facing away from the light: n.L < 0 so f_i = 0, even though n.h could be > 0 with
    # a local viewer placed behind; only a_cm*a_cs remains.
    _, _, color = one_vertex((0, 0, -1), (0, 0, -1), [wl.Light()], material)
    np.testing.assert_allclose(color[:3], 0.04, atol=1e-15)


def test_zero_to_the_zero_is_one_for_shininess_zero():
    # n.L = 1/sqrt2 > 0 (f_i = 1) but n.h = 0: the spec's 0^0 = 1 gives full specular.
    light = wl.Light(position=(1, 0, 0, 0), diffuse=BLACK)
    material = wl.Material(ambient=BLACK, specular=(0.25, 0.25, 0.25), shininess=0)
    _, _, color = one_vertex((0, 0, -1), (1, 0, -1), [light], material, wl.LightModel(ambient=BLACK))
    np.testing.assert_allclose(color[:3], 0.25, atol=1e-15)


def test_attenuation_of_a_positional_light():
    light = wl.Light(position=(0, 0, 1, 1), attenuation=(1.0, 0.5, 0.25))
    material = wl.Material(ambient=BLACK)
    _, _, color = one_vertex((0, 0, -1), (0, 0, 1), [light], material)
    # d = 2: att = 1 / (1 + 0.5*2 + 0.25*4) = 1/3; n.L = 1.
    np.testing.assert_allclose(color[:3], 0.8 / 3, atol=1e-15)


def test_homogeneous_light_position_is_divided_by_w():
    light = wl.Light(position=(0, 0, 2, 2), attenuation=(0, 1, 0))
    _, _, color = one_vertex((0, 0, -1), (0, 0, 1), [light], wl.Material(ambient=BLACK))
    np.testing.assert_allclose(color[:3], 0.8 / 2, atol=1e-15)


@pytest.mark.parametrize(
    "vertex, expected_spot",
    [((0.5, 0.0, -1.0), (1 / math.sqrt(1.25)) ** 2), ((2.0, 0.0, -1.0), 0.0)],
)
def test_spotlight_inside_and_outside_the_cone(vertex, expected_spot):
    light = wl.Light(position=(0, 0, 0, 1), spot_direction=(0, 0, -2), spot_cutoff=45, spot_exponent=2,
                     ambient=WHITE, diffuse=BLACK, specular=BLACK)
    material = wl.Material(ambient=WHITE)
    _, _, color = one_vertex(vertex, (0, 0, 1), [light], material, wl.LightModel(ambient=BLACK))
    np.testing.assert_allclose(color[:3], expected_spot, atol=1e-15)


def test_directional_spotlight_applies_the_spot_factor():
    # The spec's spot rule has no w condition. Light towards +Z, so light-to-vertex is -Z; the
    # spot axis is 60 degrees off it: dot = 0.5, exponent 1, cutoff 89 -> spot = 0.5.
    light = wl.Light(position=(0, 0, 1, 0), spot_direction=(0, math.sqrt(3) / 2, -0.5), spot_cutoff=89,
                     spot_exponent=1, specular=BLACK)
    material = wl.Material(ambient=BLACK, diffuse=WHITE)
    _, _, color = one_vertex((0, 0, -1), (0, 0, 1), [light], material, wl.LightModel(ambient=BLACK))
    np.testing.assert_allclose(color[:3], 0.5, atol=1e-15)


def test_spot_cutoff_90_includes_a_clamped_dot_of_zero():
    # Exponent 0: 0^0 = 1 inside the cone; a vertex at 90 degrees is on the boundary (>=).
    light = wl.Light(position=(0, 0, 0, 1), spot_direction=(0, 0, -1), spot_cutoff=90, ambient=WHITE,
                     diffuse=BLACK, specular=BLACK)
    _, _, color = one_vertex((1, 0, 0), (0, 0, 1), [light], wl.Material(ambient=WHITE), wl.LightModel(ambient=BLACK))
    np.testing.assert_allclose(color[:3], 1.0)


def test_separate_specular_goes_to_the_secondary_colour():
    material = wl.Material(ambient=BLACK, diffuse=(0.3, 0.3, 0.3), specular=(0.5, 0.5, 0.5), shininess=1)
    model = wl.LightModel(ambient=BLACK, separate_specular=True)
    primary, secondary, color = one_vertex((0, 0, -1), (0, 0, 1), [wl.Light()], material, model)
    np.testing.assert_allclose(primary, [0.3, 0.3, 0.3, 1.0], atol=1e-15)
    np.testing.assert_allclose(secondary, [0.5, 0.5, 0.5, 1.0], atol=1e-15)
    np.testing.assert_allclose(color, [0.8, 0.8, 0.8, 1.0], atol=1e-15)


def test_back_side_uses_negated_normal_and_back_material():
    back_material = wl.Material(ambient=BLACK, diffuse=(0, 1, 0, 0.5))
    # The normal faces away from the light; its back side faces it.
    _, _, color = one_vertex((0, 0, -1), (0, 0, -1), [wl.Light()], back=True, back_material=back_material)
    np.testing.assert_allclose(color, [0, 1, 0, 0.5], atol=1e-15)


def test_colours_are_clamped_before_and_after_the_sum():
    light = wl.Light(diffuse=(5, 5, 5))
    _, _, color = one_vertex((0, 0, -1), (0, 0, 1), [light])
    np.testing.assert_array_equal(color, [1, 1, 1, 1])


def test_vertex_at_a_positional_light_keeps_only_ambient():
    light = wl.Light(position=(0, 0, -1, 1), ambient=(0.5, 0.5, 0.5), attenuation=(2, 0, 0))
    _, _, color = one_vertex((0, 0, -1), (0, 0, 1), [light], wl.Material(ambient=WHITE), wl.LightModel(ambient=BLACK))
    # att = 1/k0 = 0.5; direction undefined so no diffuse or specular.
    np.testing.assert_allclose(color[:3], 0.25, atol=1e-15)


def test_zero_normal_gives_emission_and_ambient_only():
    material = wl.Material(emission=(0.1, 0.1, 0.1), specular=WHITE)
    light = wl.Light(ambient=(0.5, 0.5, 0.5))
    _, _, color = one_vertex((0, 0, -1), (0, 0, 0), [light], material)
    np.testing.assert_allclose(color[:3], 0.1 + 0.2 * 0.2 + 0.2 * 0.5, atol=1e-15)


def test_vertex_color_replaces_ambient_and_diffuse():
    shaded = shade_reference(np.array([[0, 0, -1.0]]), np.array([[0, 0, 1.0]]), [wl.Light()],
                             vertex_color=np.array([[1.0, 0.5, 0.0, 0.25]]))
    # ambient 0.2 * vertex colour + diffuse 1.0 * vertex colour, clamped; alpha from the vertex colour.
    np.testing.assert_allclose(shaded.color[0], [1.0, 0.6, 0.0, 0.25], atol=1e-15)


def test_material_index_selects_per_vertex():
    red = wl.Material(ambient=BLACK, diffuse=(1, 0, 0))
    blue = wl.Material(ambient=BLACK, diffuse=(0, 0, 1))
    shaded = shade_reference(np.array([[0, 0, -1.0]] * 3), np.array([[0, 0, 1.0]] * 3), [wl.Light()], [red, blue],
                             material_index=np.array([1, 0, 1]))
    np.testing.assert_array_equal(shaded.color[:, :3], [[0, 0, 1], [1, 0, 0], [0, 0, 1]])


def test_huge_attenuation_overflow_gives_zero_not_nan():
    # d = 1e200: d^2 overflows to inf, so att = 1/inf = 0 (and k1 = 0 must not make 0*inf = NaN).
    light = wl.Light(position=(0, 0, 1e200, 1), attenuation=(1, 0, 1), ambient=WHITE)
    shaded = shade_reference(np.array([[0, 0, 0.0]]), np.array([[0, 0, 1.0]]), [light], wl.Material(ambient=WHITE))
    np.testing.assert_array_equal(shaded.color[0], [0.2, 0.2, 0.2, 1.0])


def test_far_light_keeps_its_direction():
    # |VP|^2 overflows float64 but the direction to the light is still +Z: full diffuse.
    light = wl.Light(position=(0, 0, 1e200, 1))
    shaded = shade_reference(np.array([[0, 0, 0.0]]), np.array([[0, 0, 1.0]]), [light], wl.Material(ambient=BLACK))
    np.testing.assert_allclose(shaded.color[0], [0.8, 0.8, 0.8, 1.0], atol=1e-15)
