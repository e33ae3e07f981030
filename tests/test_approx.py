"""warp_light.approx: each approximation's documented error bound, on adversarial inputs.

Every colour here is compared with the float64 reference (warp_light.reference), which is
exact: the bounds are those the approx module documents, and each test also checks that the
approximation is really in effect (an error well above rounding where the bound allows one).
"""

import math

import numpy as np
import pytest

import warp_light as wl
from warp_light import approx as approximations
from warp_light.approx import Approx

EXPONENTS = (0.0, 1.0, 5.0, 127.5, 128.0)

#: Rounding allowed on top of an approximation's bound (fp64 kernels; fp32 kernels).
ROUNDING = {"fp64": 1.0e-12, "fp32": 3.0e-5}


def adversarial_cosines() -> np.ndarray:
    """n . h (or the spot cosine) values: 0, near 0, table nodes and midpoints, near 1, 1."""
    near_zero = [0.0, 1.0e-12, 1.0e-6, 1.0e-3, 0.004, 1.0 / 255.0, 1.5 / 255.0]
    near_one = [0.99, 0.999, 253.5 / 255.0, 254.0 / 255.0, 254.5 / 255.0, 0.9999, 1.0 - 1.0e-7, 1.0]
    grid = np.linspace(0.0, 1.0, 1021)  # 4 points per table interval
    return np.unique(np.concatenate([near_zero, near_one, grid]))


def specular_scene(cosines: np.ndarray, shininess: float):
    """A directional light along +Z with the infinite viewer: h = +Z, and the colour is (n . h)^s.

    Normals (sqrt(1 - c^2), 0, c) give n . h = n . l = c; only the specular term is non-zero.
    """
    normals = np.stack([np.sqrt(1.0 - cosines**2), np.zeros_like(cosines), cosines], axis=1)
    positions = np.zeros_like(normals)
    light = wl.Light(position=(0.0, 0.0, 1.0, 0.0), diffuse=(0, 0, 0), specular=(1, 1, 1))
    material = wl.Material(ambient=(0, 0, 0), diffuse=(0, 0, 0), specular=(1, 1, 1), shininess=shininess)
    return positions, normals, [light], material, wl.LightModel()


def spot_scene(cosines: np.ndarray, exponent: float):
    """A spotlight at the origin along -Z (cutoff 90) over vertices on the unit sphere below it.

    The spot cosine of each vertex is ``cosines``; normals face the light, so the colour is
    the spot factor cosine^exponent times the diffuse term 1.
    """
    sines = np.sqrt(1.0 - cosines**2)
    positions = np.stack([sines, np.zeros_like(cosines), -cosines], axis=1)
    light = wl.Light(position=(0, 0, 0, 1), specular=(0, 0, 0), spot_direction=(0, 0, -1), spot_cutoff=90.0, spot_exponent=exponent)
    material = wl.Material(ambient=(0, 0, 0), diffuse=(1, 1, 1), specular=(0, 0, 0))
    return positions, -positions, [light], material, wl.LightModel()


def errors(scene, approx, precision="fp64") -> np.ndarray:
    positions, normals, lights, material, model = scene
    reference = wl.shade_reference(positions, normals, lights, material, model).color
    out = wl.shade(positions, normals, lights, material, model, precision=precision, approx=approx, out_dtype=np.float64)
    assert np.isfinite(out).all()
    return np.abs(out - reference)[:, :3].max(axis=1)


def power_bound(power: str, exponent: float, value: np.ndarray, precision: str) -> np.ndarray:
    if power == "table":
        return np.full_like(value, approximations.table_error_bound(exponent))
    if power == "schlick":
        return np.full_like(value, approximations.schlick_error_bound(exponent))
    if power == "squaring":
        epsilon = np.finfo(np.float64 if precision == "fp64" else np.float32).eps
        return approximations.SQUARING_RELATIVE_ULPS(exponent) * epsilon * value
    return np.zeros_like(value)


# --------------------------------------------------------------------------------------
# Parsing and the feature key


def test_parse_names_combinations_and_tags():
    assert approximations.parse("") == approximations.EXACT == approximations.parse("exact")
    combined = approximations.parse("pow-table, cutoff=1e-2,rsqrt")
    assert combined == Approx(power="table", cutoff=0.01, rsqrt=True)
    assert approximations.parse(combined.tag) == combined
    assert approximations.parse("cutoff").cutoff == 1.0e-3  # Mesa's threshold
    assert approximations.as_approx(["infinite-viewer", "half-storage"]) == Approx(infinite_viewer=True, half_storage=True)


@pytest.mark.parametrize(
    "text, message",
    [
        ("pow-fast", "unknown name 'pow-fast'"),
        ("pow-table,pow-schlick", "both set the power"),
        ("cutoff=2", r"cutoff threshold must be in \(0, 1\)"),
        ("cutoff=x", "cutoff threshold must be a number"),
    ],
)
def test_bad_names_are_refused_with_one_clear_line(text, message):
    with pytest.raises(ValueError, match=message):
        approximations.parse(text)
    with pytest.raises(ValueError, match=message):
        wl.shade(np.zeros((1, 3)), np.ones((1, 3)), [wl.Light()], approx=text)


def test_approx_is_part_of_the_feature_key():
    lights = [wl.Light(position=(1, 2, 3, 1), spot_cutoff=30.0)]
    exact = wl.feature_key(lights)
    assert wl.feature_key(lights, approx="exact") == exact and exact.approx.is_exact
    table = wl.feature_key(lights, approx="pow-table")
    assert table != exact and table.tag == exact.tag + "~pow-table"
    # infinite viewer and half storage change the model and the precision, not the kernel
    local = wl.LightModel(local_viewer=True)
    shiny = wl.Material(specular=(1, 1, 1))
    assert wl.feature_key(lights, shiny, local, approx="infinite-viewer") == wl.feature_key(lights, shiny, wl.LightModel())
    assert wl.feature_key(lights, approx="half-storage") == wl.feature_key(lights, precision="fp16")


# --------------------------------------------------------------------------------------
# Powers


@pytest.mark.parametrize("power", ["squaring", "table", "schlick"])
@pytest.mark.parametrize("scene_of", [specular_scene, spot_scene], ids=["specular", "spot"])
def test_power_approximations_stay_within_their_bounds(power, scene_of):
    cosines = adversarial_cosines()
    for exponent in EXPONENTS:
        scene = scene_of(cosines, exponent)
        error = errors(scene, f"pow-{power}")
        value = np.where(cosines > 0.0, cosines**exponent, 0.0)
        bound = power_bound(power, exponent, value, "fp64") + ROUNDING["fp64"]
        worst = int(np.argmax(error - bound))
        assert error[worst] <= bound[worst], (power, exponent, cosines[worst], error[worst], bound[worst])
        if exponent in (127.5, 128.0) and power in ("table", "schlick"):
            # in effect: the error reaches a good part of the bound (not an exact pow in disguise)
            assert error.max() > 0.3 * bound.max(), (power, exponent, error.max(), bound.max())
        if exponent in (0.0, 1.0):
            assert error.max() <= 1.0e-12, (power, exponent, error.max())  # exact there


@pytest.mark.parametrize("power", ["squaring", "table", "schlick"])
def test_power_approximations_in_fp32_kernels(power):
    cosines = adversarial_cosines()
    scene = specular_scene(cosines, 128.0)
    error = errors(scene, f"pow-{power}", precision="fp32")
    bound = power_bound(power, 128.0, cosines**128.0, "fp32") + ROUNDING["fp32"]
    assert (error <= bound).all(), (power, error.max(), cosines[np.argmax(error - bound)])


def test_table_error_bound_is_the_interpolation_error():
    # Independent of the kernel: a dense evaluation of Mesa's lookup in float64.
    for exponent in (0.5, 2.0, 16.0, 128.0):
        table = approximations.power_table(exponent)
        x = np.linspace(0.0, 254.999 / 255.0, 400_001)
        position = x * 255.0
        k = position.astype(int)
        lookup = table[k] + (position - k) * (table[k + 1] - table[k])
        dense = np.abs(lookup - x**exponent).max()
        assert dense <= approximations.table_error_bound(exponent) * (1 + 1e-9)
        assert dense >= approximations.table_error_bound(exponent) * 0.999


# --------------------------------------------------------------------------------------
# Light cut-off


@pytest.mark.parametrize("threshold", [1.0e-3, 1.0e-2])
def test_cutoff_skips_lights_below_the_threshold_at_the_cutoff_distance(threshold):
    # att = 1 / d^2: the cut-off distance is 1 / sqrt(threshold); vertices straddle it.
    cutoff_distance = 1.0 / math.sqrt(threshold)
    distances = cutoff_distance * np.concatenate([np.linspace(0.5, 2.0, 301), 1.0 + np.array([-1e-6, -1e-9, 1e-9, 1e-6])])
    positions = np.stack([distances, np.zeros_like(distances), np.zeros_like(distances)], axis=1)
    normals = np.tile([-1.0, 0.0, 0.0], (distances.size, 1))  # facing the light: n . l = 1
    light = wl.Light(position=(0, 0, 0, 1), attenuation=(0, 0, 1), ambient=(0.5, 0.5, 0.5), specular=(0, 0, 0))
    material = wl.Material(ambient=(1, 1, 1), diffuse=(0.8, 0.8, 0.8), specular=(0, 0, 0))
    model = wl.LightModel(ambient=(0, 0, 0))
    reference = wl.shade_reference(positions, normals, [light], material, model).color
    out = wl.shade(positions, normals, [light], material, model, precision="fp64", approx=f"cutoff={threshold}", out_dtype=np.float64)
    error = np.abs(out - reference)[:, :3].max(axis=1)
    attenuation = 1.0 / distances**2
    kept = attenuation >= threshold * (1 + 1e-12)
    skipped = attenuation < threshold * (1 - 1e-12)
    assert kept.any() and skipped.any()
    assert error[kept].max() <= 1.0e-12
    assert (out[skipped, :3] == 0.0).all()  # the light's whole contribution, ambient included
    # the documented bound: threshold * (ambient + diffuse products) for the one light skipped
    assert error[skipped].max() <= threshold * (0.5 + 0.8)
    assert error[skipped].max() > 0.5 * threshold * (0.5 + 0.8)  # and it is nearly reached


def test_cutoff_applies_to_attenuation_times_spot():
    # Spot factor c^e with attenuation 1: the product crosses the threshold inside the cone.
    cosines = np.linspace(0.05, 1.0, 500)
    scene = spot_scene(cosines, 4.0)
    threshold = 1.0e-2
    error = errors(scene, f"cutoff={threshold}")
    spot = cosines**4.0
    assert error[spot >= threshold * (1 + 1e-9)].max() <= 1.0e-12
    assert (error[spot < threshold * (1 - 1e-9)] > 0.0).all()
    assert error.max() <= threshold * 1.0


# --------------------------------------------------------------------------------------
# Reciprocal square root, infinite viewer, half storage


def test_rsqrt_stays_within_its_relative_bound():
    rng = np.random.default_rng(7)
    count = 4000
    normals = rng.normal(size=(count, 3)) * 10.0 ** rng.uniform(-3, 3, (count, 1))
    positions = rng.uniform(-1, 1, (count, 3))
    epsilon = approximations.RSQRT_RELATIVE_ERROR
    # diffuse from a positional light: n . VP, two approximate normalizations
    diffuse_light = wl.Light(position=(0.5, 3.0, 2.0, 1.0), specular=(0, 0, 0))
    diffuse_scene = (positions, normals, [diffuse_light], wl.Material(ambient=(0, 0, 0)), wl.LightModel(ambient=(0, 0, 0)))
    error = errors(diffuse_scene, "rsqrt")
    n_dot_l = wl.shade_reference(*diffuse_scene).color[:, 0] / 0.8
    assert (error <= ((1 + epsilon) ** 2 - 1) * n_dot_l * 0.8 + 1e-12).all()
    assert error.max() > 1.0e-8  # in effect
    # specular (n . h)^128 with the host's exact half vector: the normal's error, to the power 128
    cosines = adversarial_cosines()
    specular = specular_scene(cosines, 128.0)
    error = errors(specular, "rsqrt")
    assert (error <= ((1 + epsilon) ** 128 - 1) * cosines**128 + 1e-12).all()


def test_infinite_viewer_is_the_reference_without_local_viewer():
    rng = np.random.default_rng(3)
    positions = rng.uniform(-1, 1, (2000, 3))
    normals = rng.normal(size=(2000, 3))
    lights = [wl.Light(position=(2, 1, 3, 1)), wl.Light(position=(0, 1, 1, 0), diffuse=(0.3, 0.3, 0.3))]
    material = wl.Material(specular=(1, 1, 1), shininess=20.0)
    local = wl.LightModel(local_viewer=True, viewer_position=(0, 0, 4))
    out = wl.shade(positions, normals, lights, material, local, precision="fp64", approx="infinite-viewer", out_dtype=np.float64)
    infinite = wl.shade_reference(positions, normals, lights, material, wl.LightModel()).color
    exact = wl.shade_reference(positions, normals, lights, material, local).color
    assert np.abs(out - infinite).max() <= 1.0e-12
    assert np.abs(out - exact).max() > 1.0e-2  # a different light model where specular is
    # ambient and diffuse are unchanged
    matte = wl.Material(specular=(0, 0, 0))
    out = wl.shade(positions, normals, lights, matte, local, precision="fp64", approx="infinite-viewer", out_dtype=np.float64)
    assert np.abs(out - wl.shade_reference(positions, normals, lights, matte, local).color).max() <= 1.0e-12


def test_half_storage_is_the_fp16_precision():
    rng = np.random.default_rng(5)
    positions = rng.uniform(-3, 3, (3000, 3))
    normals = rng.normal(size=(3000, 3))
    lights = [wl.Light(position=(2, 1, 3, 1), attenuation=(1, 0.1, 0.02), spot_cutoff=60, spot_exponent=3, spot_direction=(-2, -1, -3))]
    material = wl.Material(specular=(1, 1, 1), shininess=16.0)
    half = wl.shade(positions, normals, lights, material, approx="half-storage")
    assert np.array_equal(half, wl.shade(positions, normals, lights, material, precision="fp16"))
    error = np.abs(half - wl.shade_reference(positions, normals, lights, material).color).max()
    assert 1.0e-5 < error <= 4.0e-3  # half's 2^-11 on positions and normals; not fp32's 1e-7
