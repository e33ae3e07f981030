"""GL parameter defaults (OpenGL 2.1 table 2.10) and validation."""

import math

import pytest

import warp_light as wl
from warp_light.model import cos_degrees


def test_defaults_are_gl_light0_and_table_2_10():
    light = wl.Light()
    assert light.position == (0, 0, 1, 0) and light.is_directional
    assert light.ambient == (0, 0, 0, 1)
    assert light.diffuse == light.specular == (1, 1, 1, 1)
    assert light.spot_direction == (0, 0, -1) and light.spot_exponent == 0 and light.spot_cutoff == 180
    assert light.attenuation == (1, 0, 0) and not light.is_spot and not light.has_attenuation
    material = wl.Material()
    assert material.ambient == (0.2, 0.2, 0.2, 1) and material.diffuse == (0.8, 0.8, 0.8, 1)
    assert material.specular == material.emission == (0, 0, 0, 1) and material.shininess == 0
    model = wl.LightModel()
    assert model.ambient == (0.2, 0.2, 0.2, 1)
    assert not (model.local_viewer or model.two_side or model.separate_specular)


def test_three_component_colours_get_alpha_one():
    assert wl.Material(diffuse=(0.1, 0.2, 0.3)).diffuse == (0.1, 0.2, 0.3, 1.0)


def test_positional_point_divides_by_w():
    assert wl.Light(position=(2, 4, 6, 2)).point == (1, 2, 3)
    assert wl.Light(position=(0, 0, 5, 1), attenuation=(1, 1, 0)).has_attenuation


@pytest.mark.parametrize("angle, expected", [(0, 1.0), (60, 0.5), (90, 0.0), (120, -0.5), (180, -1.0)])
def test_cos_degrees_is_exact_where_representable(angle, expected):
    assert cos_degrees(angle) == expected


def test_cos_degrees_elsewhere():
    assert cos_degrees(45) == pytest.approx(math.sqrt(0.5), abs=1e-16)


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(spot_exponent=-1), "Light.spot_exponent"),
        (dict(spot_cutoff=181), "Light.spot_cutoff"),
        (dict(spot_cutoff=-0.5), "Light.spot_cutoff"),
        (dict(attenuation=(1, -1, 0)), "Light.attenuation"),
        (dict(attenuation=(0, 0, 0)), "Light.attenuation"),
        (dict(diffuse=(1, float("nan"), 1)), "Light.diffuse"),
        (dict(position=(0, 0, float("inf"), 1)), "Light.position"),
        (dict(position=(0, 0, 0, 0)), "Light.position"),
        (dict(position=(0, 0, 1)), "Light.position"),
        (dict(spot_cutoff=30, spot_direction=(0, 0, 0)), "Light.spot_direction"),
    ],
)
def test_light_validation_names_the_parameter(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment):
        wl.Light(**kwargs)


def test_spot_cutoff_accepts_the_whole_defined_range():
    assert wl.Light(spot_cutoff=135).spot_cutoff == 135


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(shininess=-1), "Material.shininess"),
        (dict(shininess=float("nan")), "Material.shininess"),
        (dict(emission=(1, 1)), "Material.emission"),
        (dict(specular=(1, 1, float("-inf"))), "Material.specular"),
    ],
)
def test_material_validation_names_the_parameter(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment):
        wl.Material(**kwargs)


def test_light_model_validation():
    with pytest.raises(ValueError, match="LightModel.viewer_direction"):
        wl.LightModel(viewer_direction=(0, 0, 0))
    with pytest.raises(TypeError, match="LightModel.local_viewer"):
        wl.LightModel(local_viewer="yes")
    assert wl.LightModel(viewer_direction=(0, 0, 2)).viewer_direction == (0, 0, 1)


def test_non_numeric_values_raise_type_error():
    with pytest.raises(TypeError, match="Material.shininess"):
        wl.Material(shininess="shiny")
    with pytest.raises(TypeError, match="Light.diffuse"):
        wl.Light(diffuse=1.0)
