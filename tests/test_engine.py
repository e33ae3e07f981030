"""The engine (warp_light.engine) against the float64 reference and hand-derived values.

Tolerances per precision (absolute, per channel, on colours in [0, 1]):
    fp64: 1e-12; fp32: 1e-5 (the spec's "about 1 part in 10^5"); fp16: 5e-3. Measured on
    72 random configurations of these scenarios (2026-12-13): fp64 9.2e-15, fp32 2.4e-6,
    fp16 3.3e-3 (half-precision vertex data and light points).
Vertices within a small margin of one of the equation's discontinuities (the spot cone's
edge, the f_i gate at n . VP = 0) are left out of the comparison: there a rounding in the
last place legitimately flips a term on or off. Each test checks that most vertices remain.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import warp_light as wl
from warp_light import engine

TOLERANCE = {"fp64": 1e-12, "fp32": 1e-5, "fp16": 5e-3}
#: Distance from a discontinuity below which a vertex is not compared (cosine units).
MARGIN = {"fp64": 1e-9, "fp32": 1e-4, "fp16": 1e-2}
PRECISIONS = ("fp64", "fp32", "fp16")


# --------------------------------------------------------------------------------------
# Random configurations


def unit_rows(rng, count):
    vectors = rng.normal(size=(count, 3))
    return vectors / np.linalg.norm(vectors, axis=1)[:, None]


def random_colour(rng, low=0.0, high=1.0):
    return tuple(rng.uniform(low, high, 3)) + (float(rng.uniform(0.2, 1.0)),)


def random_light(rng, *, directional=None, spot=None, attenuation=None):
    directional = rng.random() < 0.4 if directional is None else directional
    spot = rng.random() < 0.5 if spot is None else spot
    attenuation = rng.random() < 0.6 if attenuation is None else attenuation
    if directional:
        position = tuple(unit_rows(rng, 1)[0] * rng.uniform(0.5, 3.0)) + (0.0,)
    else:
        w = float(rng.choice([1.0, 2.0, 0.5]))
        position = tuple(rng.uniform(-6, 6, 3) * w) + (w,)
    parameters = dict(
        position=position,
        ambient=random_colour(rng, 0.0, 0.3),
        diffuse=random_colour(rng),
        specular=random_colour(rng),
    )
    if spot:
        parameters.update(
            spot_direction=tuple(rng.normal(size=3)),
            spot_cutoff=float(rng.choice([15.0, 45.0, 60.0, 89.0, 90.0, 120.0, float(rng.uniform(1, 179))])),
            spot_exponent=float(rng.choice([0.0, 1.0, 2.0, float(rng.uniform(0, 64))])),
        )
    if attenuation:
        parameters["attenuation"] = tuple(float(k) for k in rng.uniform(0.0, [1.5, 0.5, 0.1]))
        if parameters["attenuation"][0] == 0.0:
            parameters["attenuation"] = (1.0,) + parameters["attenuation"][1:]
    return wl.Light(**parameters)


def random_material(rng, shininess=None):
    return wl.Material(
        ambient=random_colour(rng, 0.0, 0.5),
        diffuse=random_colour(rng),
        specular=random_colour(rng, 0.0, 0.8),
        emission=random_colour(rng, 0.0, 0.2) if rng.random() < 0.5 else (0.0, 0.0, 0.0),
        shininess=float(rng.uniform(0.0, 64.0)) if shininess is None else shininess,
    )


def random_model(rng, *, local_viewer=None, separate_specular=None):
    return wl.LightModel(
        ambient=random_colour(rng, 0.0, 0.4),
        local_viewer=bool(rng.random() < 0.5) if local_viewer is None else local_viewer,
        separate_specular=bool(rng.random() < 0.5) if separate_specular is None else separate_specular,
        viewer_position=tuple(rng.uniform(-3, 3, 3)),
        viewer_direction=tuple(unit_rows(rng, 1)[0]),
    )


def scenario(name: str, seed: int) -> dict:
    """One call's keyword arguments for ``shade``/``shade_reference``, by feature."""
    rng = np.random.default_rng(seed)
    count = 400
    positions = rng.uniform(-5, 5, (count, 3))
    normals = unit_rows(rng, count) * rng.uniform(0.1, 3.0, (count, 1))  # unnormalized on purpose
    call = dict(positions=positions, normals=normals, material=random_material(rng), model=random_model(rng))
    if name == "directional":
        call["lights"] = [random_light(rng, directional=True, spot=False) for _ in range(3)]
        call["model"] = random_model(rng, local_viewer=False)
    elif name == "positional_attenuation":
        call["lights"] = [random_light(rng, directional=False, spot=False, attenuation=True) for _ in range(3)]
        call["model"] = random_model(rng, local_viewer=True)
    elif name == "spot":
        call["lights"] = [random_light(rng, directional=False, spot=True) for _ in range(3)]
    elif name == "directional_spot":
        call["lights"] = [random_light(rng, directional=True, spot=True) for _ in range(3)]
    elif name == "back":
        call["lights"] = [random_light(rng) for _ in range(3)]
        call["back"] = True
        call["back_material"] = random_material(rng)
        call["model"] = random_model(rng, separate_specular=True)
    elif name == "separate_specular":
        call["lights"] = [random_light(rng) for _ in range(2)]
        call["model"] = random_model(rng, separate_specular=True)
    elif name == "shininess_zero":
        call["lights"] = [random_light(rng) for _ in range(3)]
        call["material"] = random_material(rng, shininess=0.0)
    elif name == "shininess_large":
        call["lights"] = [random_light(rng) for _ in range(3)]
        call["material"] = random_material(rng, shininess=128.0)
    elif name == "vertex_color":
        call["lights"] = [random_light(rng) for _ in range(3)]
        call["vertex_color"] = rng.uniform(0, 1, (count, int(rng.choice([3, 4]))))
    elif name == "material_index":
        call["lights"] = [random_light(rng) for _ in range(3)]
        call["material"] = [random_material(rng) for _ in range(3)]
        call["material_index"] = rng.integers(0, 3, count)
    elif name == "many_lights":  # above MAX_UNROLLED_LIGHTS: the light loop
        call["lights"] = [random_light(rng) for _ in range(20)]
        call["material"] = [random_material(rng) for _ in range(2)]
        call["material_index"] = rng.integers(0, 2, count)
    elif name == "everything":
        call["lights"] = [random_light(rng) for _ in range(int(rng.integers(1, 9)))]
        if rng.random() < 0.5:
            call["vertex_color"] = rng.uniform(0, 1, (count, 4))
        call["back"] = bool(rng.random() < 0.3)
    else:
        raise KeyError(name)
    return call


SCENARIOS = [
    "directional",
    "positional_attenuation",
    "spot",
    "directional_spot",
    "back",
    "separate_specular",
    "shininess_zero",
    "shininess_large",
    "vertex_color",
    "material_index",
    "many_lights",
    "everything",
]


def comparable_vertices(call: dict, margin: float) -> np.ndarray:
    """Vertices farther than ``margin`` from every discontinuity of the equation (float64).

    A directional spotlight's test is the same for every vertex and is computed from
    host-packed float64 constants in every precision, so its margin is float32's at most.
    """
    positions, normals = call["positions"], call["normals"]
    if call.get("back"):
        normals = -normals
    unit_normals = normals / np.linalg.norm(normals, axis=1)[:, None]
    keep = np.ones(len(positions), dtype=bool)
    for light in call["lights"]:
        point = np.asarray(light.point)
        if light.is_directional:
            vertex_to_light = np.broadcast_to(point / np.linalg.norm(point), positions.shape)
        else:
            offset = point - positions
            vertex_to_light = offset / np.linalg.norm(offset, axis=1)[:, None]
        # f_i switches specular on where n . VP_pli becomes positive.
        keep &= np.abs(np.einsum("ij,ij->i", unit_normals, vertex_to_light)) > margin
        if light.is_spot and light.spot_cos_cutoff > 0.0:
            axis = np.asarray(light.spot_direction) / np.linalg.norm(light.spot_direction)
            spot_margin = min(margin, MARGIN["fp32"]) if light.is_directional else margin
            keep &= np.abs(-vertex_to_light @ axis - light.spot_cos_cutoff) > spot_margin
    return keep


def engine_arguments(call: dict) -> dict:
    return {k: v for k, v in call.items() if k not in ("positions", "normals", "lights")}


def accurate(precision: str) -> dict:
    """Engine options that keep a precision's accuracy in the result (fp64 results as float64)."""
    return dict(precision=precision, out_dtype=np.float64)


# --------------------------------------------------------------------------------------
# The engine against the reference


def max_error(got: np.ndarray, expected: np.ndarray, keep: np.ndarray) -> float:
    return float(np.abs(got[keep] - expected[keep]).max())


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("name", SCENARIOS)
def test_engine_matches_reference(name, precision):
    seed = SCENARIOS.index(name)
    call = scenario(name, seed)
    expected = wl.shade_reference(call["positions"], call["normals"], call["lights"], **engine_arguments(call))
    got = wl.shade_split(call["positions"], call["normals"], call["lights"], **engine_arguments(call), **accurate(precision))
    keep = comparable_vertices(call, MARGIN[precision])
    assert keep.mean() > 0.6, "too few vertices away from the discontinuities to compare"
    for part, got_part, expected_part in (
        ("primary", got.primary, expected.primary),
        ("secondary", got.secondary, expected.secondary),
    ):
        error = max_error(got_part, expected_part, keep)
        assert error <= TOLERANCE[precision], f"{name} {precision} {part}: max error {error:.3g}"
    assert np.isfinite(got.primary).all() and np.isfinite(got.secondary).all()


@pytest.mark.parametrize("name", SCENARIOS)
def test_shade_colour_matches_reference_fp32(name):
    """shade() (the colour-sum kernels) on every scenario; one precision keeps compiles few."""
    call = scenario(name, 100 + SCENARIOS.index(name))
    expected = wl.shade_reference(call["positions"], call["normals"], call["lights"], **engine_arguments(call)).color
    colour = wl.shade(call["positions"], call["normals"], call["lights"], **engine_arguments(call))
    keep = comparable_vertices(call, MARGIN["fp32"])
    assert keep.mean() > 0.6
    assert max_error(colour, expected, keep) <= TOLERANCE["fp32"]


@pytest.mark.parametrize("precision", ["fp64", "fp32"])
def test_shade_is_the_colour_sum_of_shade_split(precision):
    call = scenario("separate_specular", 3)
    # In the kernels' own output type (float64 for fp64), the colour sum is exactly reproducible.
    options = dict(precision=precision, out_dtype=np.float64 if precision == "fp64" else np.float32)
    parts = wl.shade_split(call["positions"], call["normals"], call["lights"], **engine_arguments(call), **options)
    colour = wl.shade(call["positions"], call["normals"], call["lights"], **engine_arguments(call), **options)
    np.testing.assert_array_equal(colour, parts.color)


def test_output_dtypes():
    call = scenario("directional", 0)
    for precision in PRECISIONS:
        colour = wl.shade(call["positions"], call["normals"], call["lights"], precision=precision)
        assert colour.dtype == np.float32 and colour.shape == (400, 4)  # the API contract
        parts = wl.shade_split(call["positions"], call["normals"], call["lights"], precision=precision)
        assert parts.primary.dtype == np.float32 and parts.secondary.dtype == np.float32
        wide = wl.shade(call["positions"], call["normals"], call["lights"], precision=precision, out_dtype=np.float64)
        assert wide.dtype == np.float64
        np.testing.assert_array_equal(wide.astype(np.float32), colour)
    with pytest.raises(ValueError, match="out_dtype must be numpy.float32 or numpy.float64"):
        wl.shade(call["positions"], call["normals"], call["lights"], out_dtype=np.int32)


def test_far_from_the_origin_fp32_is_rebased():
    """Positions near 1e7 with a light one unit away: float32 needs the local origin."""
    rng = np.random.default_rng(7)
    centre = np.array([1.0e7, -2.0e7, 3.0e6])
    positions = centre + rng.uniform(-1, 1, (300, 3))
    normals = unit_rows(rng, 300)
    light = wl.Light(position=tuple(centre + [0.3, 1.5, -0.2]) + (1.0,), specular=(1, 1, 1), attenuation=(0.5, 0.3, 0.2))
    material = wl.Material(specular=(0.6, 0.6, 0.6), shininess=10.0)
    model = wl.LightModel(local_viewer=True, viewer_position=tuple(centre + [0.0, 0.0, 4.0]))
    expected = wl.shade_reference(positions, normals, [light], material, model).color
    got = wl.shade(positions, normals, [light], material, model, precision="fp32")
    keep = comparable_vertices(dict(positions=positions, normals=normals, lights=[light]), MARGIN["fp32"])
    assert np.abs(got[keep] - expected[keep]).max() <= TOLERANCE["fp32"]


# --------------------------------------------------------------------------------------
# Chunking: bit-identical whatever the split


@pytest.fixture
def restore_parallelism():
    previous = engine.configure()
    yield
    engine.configure(workers=previous.workers, parallel_threshold=previous.parallel_threshold, chunk_size=previous.chunk_size)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_results_are_bit_identical_whatever_the_chunking(precision, restore_parallelism):
    call = scenario("everything", 11)
    call["lights"] = call["lights"] + [random_light(np.random.default_rng(5), spot=True) for _ in range(2)]
    arguments = dict(engine_arguments(call), precision=precision)
    engine.configure(parallel_threshold=10**9)
    single = wl.shade_split(call["positions"], call["normals"], call["lights"], **arguments)
    for workers, chunk_size in ((2, None), (2, 37), (1, 100), (3, 1), (2, 399)):
        engine.configure(workers=workers, parallel_threshold=0, chunk_size=chunk_size)
        chunked = wl.shade_split(call["positions"], call["normals"], call["lights"], **arguments)
        np.testing.assert_array_equal(chunked.primary, single.primary, err_msg=f"{workers} workers, chunks {chunk_size}")
        np.testing.assert_array_equal(chunked.secondary, single.secondary)


def test_large_call_uses_the_pool_and_matches_single_launch(restore_parallelism):
    rng = np.random.default_rng(2)
    count = 50_000
    positions = rng.uniform(-5, 5, (count, 3)).astype(np.float32)
    normals = unit_rows(rng, count).astype(np.float32)
    lights = [random_light(rng, spot=True) for _ in range(2)]
    engine.configure(parallel_threshold=10**9)
    single = wl.shade(positions, normals, lights)
    engine.configure(workers=2, parallel_threshold=20_000, chunk_size=None)
    assert len(engine._chunk_bounds(count, engine.configure())) == 2
    np.testing.assert_array_equal(wl.shade(positions, normals, lights), single)


# --------------------------------------------------------------------------------------
# Hand-derived values


def shade_one(normal, lights, material=wl.Material(), model=wl.LightModel(), position=(0.0, 0.0, 0.0), **options):
    """The colour of one vertex, in every precision (fp64 result returned, all compared)."""
    results = {
        precision: wl.shade(np.array([position]), np.array([normal]), lights, material, model, **accurate(precision), **options)[0]
        for precision in PRECISIONS
    }
    for precision in ("fp32", "fp16"):
        np.testing.assert_allclose(results[precision], results["fp64"], atol=TOLERANCE[precision], rtol=0)
    return results["fp64"]


def test_default_light_and_material():
    # GL defaults: LIGHT0 directional towards +Z, diffuse 1; material a 0.2, d 0.8; scene ambient 0.2.
    light = [wl.Light()]
    np.testing.assert_allclose(shade_one((0, 0, 1), light), [0.04 + 0.8, 0.84, 0.84, 1.0], atol=1e-12)
    np.testing.assert_allclose(shade_one((0, 0, -1), light), [0.04, 0.04, 0.04, 1.0], atol=1e-12)
    # GL_NORMALIZE: a long normal at 45 degrees gives cos 45.
    expected = 0.04 + 0.8 / math.sqrt(2.0)
    np.testing.assert_allclose(shade_one((3, 0, 3), light), [expected] * 3 + [1.0], atol=1e-12)


def test_back_side_negates_the_normal_and_uses_the_back_material():
    light = [wl.Light()]
    back_material = wl.Material(ambient=(0, 0, 0), diffuse=(0.5, 0.25, 0.0, 0.5))
    colour = shade_one((0, 0, -1), light, back=True, back_material=back_material)
    np.testing.assert_allclose(colour, [0.5, 0.25, 0.0, 0.5], atol=1e-12)


def test_positional_light_attenuation():
    # Light 2 units above the vertex: att = 1 / (1 + 0*2 + 1*4) = 0.2; diffuse 0.8 * 0.2.
    light = [wl.Light(position=(0, 0, 4, 2), attenuation=(1, 0, 1))]  # (0, 0, 4) / w 2
    np.testing.assert_allclose(shade_one((0, 0, 1), light), [0.04 + 0.16] * 3 + [1.0], atol=1e-12)


def test_specular_with_the_infinite_viewer():
    light = [wl.Light()]
    material = wl.Material(diffuse=(0.2, 0.2, 0.2), specular=(0.5, 0.5, 0.5), shininess=2.0)
    # n = l = h = +Z: 0.04 + 0.2 + 0.5.
    np.testing.assert_allclose(shade_one((0, 0, 1), light, material), [0.74] * 3 + [1.0], atol=1e-12)
    # n at 45 degrees: n.l = n.h = 1/sqrt(2); specular 0.5 * (1/2).
    expected = 0.04 + 0.2 / math.sqrt(2.0) + 0.25
    np.testing.assert_allclose(shade_one((1, 0, 1), light, material), [expected] * 3 + [1.0], atol=1e-12)


def test_separate_specular_goes_to_the_secondary_colour():
    light = [wl.Light()]
    material = wl.Material(diffuse=(0.7, 0.7, 0.7), specular=(0.5, 0.5, 0.5), shininess=1.0)
    model = wl.LightModel(separate_specular=True)
    parts = wl.shade_split(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]), light, material, model, **accurate("fp64"))
    np.testing.assert_allclose(parts.primary[0], [0.74, 0.74, 0.74, 1.0], atol=1e-12)
    np.testing.assert_allclose(parts.secondary[0], [0.5, 0.5, 0.5, 1.0], atol=1e-12)
    np.testing.assert_allclose(shade_one((0, 0, 1), light, material, model), [1.0, 1.0, 1.0, 1.0], atol=1e-12)


def test_directional_spotlight_piglit_infinite_spot_light():
    # piglit general/infinite-spot-light: a directional spot, cutoff 89, exponent 1, at 60
    # degrees off its axis must give 0.5.
    axis = (math.sin(math.radians(60)), 0.0, -math.cos(math.radians(60)))
    light = [wl.Light(position=(0, 0, 1, 0), spot_direction=axis, spot_cutoff=89.0, spot_exponent=1.0)]
    material = wl.Material(ambient=(0, 0, 0), diffuse=(1, 1, 1))
    model = wl.LightModel(ambient=(0, 0, 0))
    np.testing.assert_allclose(shade_one((0, 0, 1), light, material, model), [0.5, 0.5, 0.5, 1.0], atol=1e-12)


def test_zero_to_the_zero_is_one_for_shininess_zero():
    # Light and viewer placed so that h is exactly perpendicular to n while n . l > 0.
    light = [wl.Light(position=(1.0, 0.0, 0.1, 0.0), diffuse=(0, 0, 0))]
    model = wl.LightModel(ambient=(0, 0, 0), viewer_direction=(0.0, 1.0, -0.1))
    normal = (0.0, 0.0, 1.0)
    for shininess, expected in ((0.0, 0.5), (1.0, 0.0)):
        material = wl.Material(ambient=(0, 0, 0), specular=(0.5, 0.5, 0.5), shininess=shininess)
        np.testing.assert_allclose(shade_one(normal, light, material, model)[:3], [expected] * 3, atol=1e-12)


def test_zero_normal_gets_emission_and_ambient_only():
    light = [wl.Light(ambient=(0.1, 0.1, 0.1))]
    material = wl.Material(emission=(0.25, 0, 0))
    # e + a_cm a_cs + att spot a_cm a_cli = 0.25 + 0.04 + 0.02 (R); 0.06 (G, B).
    np.testing.assert_allclose(shade_one((0, 0, 0), light, material), [0.31, 0.06, 0.06, 1.0], atol=1e-12)


def test_vertex_at_a_spotlight_is_inside_its_cone():
    light = [wl.Light(position=(1, 2, 3, 1), ambient=(0.5, 0.5, 0.5), spot_cutoff=10.0, spot_exponent=3.0)]
    # VP is zero there (no diffuse); spot = 1, att = 1: 0.04 + 0.2 * 0.5.
    colour = shade_one((0, 0, 1), light, position=(1.0, 2.0, 3.0))
    np.testing.assert_allclose(colour, [0.14, 0.14, 0.14, 1.0], atol=1e-12)


def test_attenuation_denominator_floor_saturates_without_nan():
    # k0 = 0 at d = 0: the denominator is floored at 2^-126; the non-zero term saturates.
    light = [wl.Light(position=(1, 2, 3, 1), ambient=(0.5, 0, 0), attenuation=(0, 1, 0))]
    colour = shade_one((0, 0, 1), light, position=(1.0, 2.0, 3.0))
    np.testing.assert_allclose(colour, [1.0, 0.04, 0.04, 1.0], atol=1e-12)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_extreme_values_never_produce_nan(precision):
    rng = np.random.default_rng(3)
    positions = np.vstack([rng.uniform(-1e3, 1e3, (50, 3)), [[0.0, 0.0, 0.0]]])
    normals = np.vstack([unit_rows(rng, 50) * 1e6, [[0.0, 0.0, 0.0]]])
    lights = [
        wl.Light(position=(0, 0, 0, 1), ambient=(1e30, -1e30, 1e30), diffuse=(1e20, 0, 1), attenuation=(0, 0, 1e-30)),
        wl.Light(position=(1e300, 0, 0, 1), diffuse=(1, 1, 1), attenuation=(1, 0, 0)),
        wl.Light(position=(0, 1e-300, 0, 0), specular=(1e10, 1, 1), spot_cutoff=0.0, spot_exponent=1e9),
    ]
    material = wl.Material(ambient=(1e10, 1, 1), specular=(1, 1, 1), shininess=1e6)
    colour = wl.shade(positions, normals, lights, material, precision=precision)
    assert np.isfinite(colour).all() and (colour >= 0).all() and (colour <= 1).all()


@pytest.mark.parametrize("precision", PRECISIONS)
def test_long_and_short_normals_keep_their_direction(precision):
    rng = np.random.default_rng(4)
    directions = unit_rows(rng, 60)
    scales = np.repeat([1e-12, 1e-3, 1e5, 1e30], 15)[:, None]
    positions = rng.uniform(-1, 1, (60, 3))
    light = [wl.Light(position=(0.3, 0.4, 1.0, 0.0))]
    expected = wl.shade_reference(positions, directions, light).color
    got = wl.shade(positions, directions * scales, light, **accurate(precision))
    assert np.abs(got - expected).max() <= TOLERANCE[precision]


def test_fp16_scales_positions_beyond_half_range():
    # fp16 stores positions scaled to an extent of about 1 (kernels.position_scale): a scene
    # wider than half's 65504 is shaded, not refused (tests/hard_cases has the attenuated cases).
    positions = np.array([[0.0, 0.0, 0.0], [2.0e5, 0.0, 0.0]])
    normals = np.array([[0.0, 0.0, 1.0]] * 2)
    colour = wl.shade(positions, normals, [wl.Light()], precision="fp16")
    np.testing.assert_allclose(colour, [[0.84, 0.84, 0.84, 1.0]] * 2, atol=1e-3)
    # Far from the origin is fine: the extent counts, not the distance to the origin.
    colour = wl.shade(positions + 1.0e9, normals, [wl.Light()], precision="fp32")
    np.testing.assert_allclose(colour, [[0.84, 0.84, 0.84, 1.0]] * 2, atol=1e-6)


def test_positions_beyond_the_fp32_range_are_refused():
    positions = np.array([[0.0, 0.0, 0.0], [1.0e19, 0.0, 0.0]])  # squared distances overflow float32
    normals = np.array([[0.0, 0.0, 1.0]] * 2)
    with pytest.raises(ValueError, match="positions extend .* precision 'fp32'.*use precision='fp64'"):
        wl.shade(positions, normals, [wl.Light()], precision="fp32")
    np.testing.assert_allclose(wl.shade(positions, normals, [wl.Light()], precision="fp64"), [[0.84] * 3 + [1.0]] * 2)


def test_no_lights_and_no_vertices():
    colour = wl.shade(np.zeros((2, 3)), np.array([[0, 0, 1.0], [0, 1.0, 0]]), [], wl.Material(emission=(0.1, 0.2, 0.3)))
    np.testing.assert_allclose(colour, [[0.14, 0.24, 0.34, 1.0]] * 2, atol=1e-6)
    empty = wl.shade(np.zeros((0, 3)), np.zeros((0, 3)), [wl.Light()])
    assert empty.shape == (0, 4)


# --------------------------------------------------------------------------------------
# Validation


def test_non_finite_vertex_data_names_the_first_bad_index():
    positions = np.zeros((10, 3))
    normals = np.tile([0.0, 0.0, 1.0], (10, 1))
    bad = positions.copy()
    bad[7, 1] = np.nan
    bad[9, 0] = np.inf
    with pytest.raises(ValueError, match=r"positions\[7\]"):
        wl.shade(bad, normals, [wl.Light()])
    bad_normals = normals.copy()
    bad_normals[4, 2] = -np.inf
    with pytest.raises(ValueError, match=r"normals\[4\]"):
        wl.shade(positions, bad_normals, [wl.Light()])
    colours = np.ones((10, 3))
    colours[2, 0] = np.nan
    with pytest.raises(ValueError, match=r"vertex_color\[2\]"):
        wl.shade(positions, normals, [wl.Light()], vertex_color=colours)


@pytest.mark.parametrize(
    "positions, normals, error, match",
    [
        (np.zeros((4, 2)), np.zeros((4, 3)), ValueError, "positions must have shape"),
        (np.zeros(12), np.zeros((4, 3)), ValueError, "positions must have shape"),
        (np.zeros((4, 3)), np.zeros((5, 3)), ValueError, "normals must have 4 rows"),
        (np.zeros((4, 3)), np.zeros((4, 4)), ValueError, "normals must have shape"),
        (np.array([["a", "b", "c"]]), np.zeros((1, 3)), TypeError, "positions must hold real numbers"),
        (np.zeros((1, 3)), np.zeros((1, 3), dtype=complex), TypeError, "normals must hold real numbers"),
    ],
)
def test_bad_arrays(positions, normals, error, match):
    with pytest.raises(error, match=match):
        wl.shade(positions, normals, [wl.Light()])


def test_bad_parameters():
    positions, normals = np.zeros((3, 3)), np.tile([0.0, 0.0, 1.0], (3, 1))
    materials = [wl.Material(), wl.Material(diffuse=(1, 0, 0))]
    with pytest.raises(ValueError, match=r"material_index\[1\] = 2 is out of range for 2"):
        wl.shade(positions, normals, [wl.Light()], materials, material_index=[0, 2, 1])
    with pytest.raises(ValueError, match=r"material_index\[0\] = -1"):
        wl.shade(positions, normals, [wl.Light()], materials, material_index=[-1, 0, 1])
    with pytest.raises(TypeError, match="material_index must hold integers"):
        wl.shade(positions, normals, [wl.Light()], materials, material_index=[0.0, 1.0, 1.0])
    with pytest.raises(ValueError, match=r"material_index must have shape \(3,\)"):
        wl.shade(positions, normals, [wl.Light()], materials, material_index=[0, 1])
    with pytest.raises(ValueError, match="material_index .* is required"):
        wl.shade(positions, normals, [wl.Light()], materials)
    with pytest.raises(ValueError, match="precision must be one of"):
        wl.shade(positions, normals, [wl.Light()], precision="fp8")
    with pytest.raises(TypeError, match=r"lights\[1\] must be a Light"):
        wl.shade(positions, normals, [wl.Light(), "sun"])
    with pytest.raises(TypeError, match="single Light"):
        wl.shade(positions, normals, wl.Light())
    with pytest.raises(TypeError, match=r"material\[0\] must be a Material"):
        wl.shade(positions, normals, [wl.Light()], ["red"])
    with pytest.raises(ValueError, match="vertex_color must have shape"):
        wl.shade(positions, normals, [wl.Light()], vertex_color=np.ones((3, 2)))


def test_material_index_selects_the_material():
    positions, normals = np.zeros((3, 3)), np.tile([0.0, 0.0, 1.0], (3, 1))
    plain = wl.Material(ambient=(0, 0, 0), diffuse=(1, 0, 0))
    other = wl.Material(ambient=(0, 0, 0), diffuse=(0, 0.5, 0, 0.25))
    colour = wl.shade(positions, normals, [wl.Light()], [plain, other], material_index=np.array([1, 0, 1]))
    np.testing.assert_allclose(colour, [[0, 0.5, 0, 0.25], [1, 0, 0, 1], [0, 0.5, 0, 0.25]], atol=1e-7)


# --------------------------------------------------------------------------------------
# Call plans: run_plan and merged plans


def grid(offset: float, count: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """Positions on a grid of 1/8 (exact in every precision, and after any rebasing by a
    multiple of 1/16) and unit normals along the axes."""
    steps = np.arange(count)
    positions = np.stack([steps % 8 / 8.0 + offset, steps // 8 / 8.0, np.zeros(count)], axis=1)
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])[steps % 4]
    return positions, normals


@pytest.mark.parametrize("precision", ["fp32", "fp64"])
def test_merged_plans_give_the_colours_of_separate_calls_bit_for_bit(precision):
    # Rebasing on the merged call's centre changes no position here (dyadic coordinates), so
    # merged and separate calls compute the same numbers: the colours agree bit for bit.
    lights = [wl.Light(position=(0.5, 0.25, 2.0, 1.0), specular=(0.5, 0.5, 0.5), attenuation=(1, 0.25, 0)), wl.Light(position=(1, 1, 1, 0))]
    red = wl.Material(diffuse=(1, 0, 0), specular=(1, 1, 1), shininess=20)
    green = wl.Material(diffuse=(0, 1, 0, 0.5), specular=(0.5, 1, 1), shininess=7)
    model = wl.LightModel(local_viewer=True, viewer_position=(0.5, 0.5, 4.0))
    meshes = [grid(0.0), grid(2.0, 24), grid(-3.0, 17)]
    indices = [None, np.arange(24) % 2, None]
    plans = [
        wl.plan_call(lights, red, model, vertex_count=40, precision=precision),
        wl.plan_call(lights, [green, red], model, vertex_count=24, has_material_index=True, precision=precision),
        wl.plan_call(lights, green, model, vertex_count=17, precision=precision),
    ]
    separate = [
        wl.run_plan(plan, positions, normals, material_index=index) for plan, (positions, normals), index in zip(plans, meshes, indices)
    ]
    merged, maps = wl.merge_plans(plans)
    assert merged.key.indexed_material and merged.materials == (red, green)
    material_index = np.concatenate(
        [remap[index] if index is not None else np.full(len(positions), remap[0]) for remap, (positions, _), index in zip(maps, meshes, indices)]
    )
    together = wl.run_plan(
        merged, np.concatenate([m[0] for m in meshes]), np.concatenate([m[1] for m in meshes]), material_index=material_index
    )
    np.testing.assert_array_equal(together, np.concatenate(separate))


def test_run_plan_checks_its_arrays_against_the_plan():
    positions, normals = np.zeros((3, 3)), np.tile([0.0, 0.0, 1.0], (3, 1))
    plan = wl.plan_call([wl.Light()], wl.Material(), wl.LightModel(), vertex_count=3)
    with pytest.raises(ValueError, match="plan is for vertex_count=3"):
        wl.run_plan(plan, np.zeros((4, 3)), np.zeros((4, 3)))
    with pytest.raises(ValueError, match="made without has_vertex_color"):
        wl.run_plan(plan, positions, normals, vertex_color=np.ones((3, 3)))
    coloured = wl.plan_call([wl.Light()], wl.Material(), wl.LightModel(), vertex_count=3, has_vertex_color=True)
    with pytest.raises(ValueError, match="vertex_color .* is required"):
        wl.run_plan(coloured, positions, normals)
    indexed = wl.plan_call([wl.Light()], [wl.Material(), wl.Material(diffuse=(1, 0, 0))], wl.LightModel(), vertex_count=3, has_material_index=True)
    with pytest.raises(ValueError, match="material_index .* is required"):
        wl.run_plan(indexed, positions, normals)
    with pytest.raises(TypeError, match="plan must be a CallPlan"):
        wl.run_plan(plan.key, positions, normals)
    split = wl.plan_call([wl.Light()], wl.Material(), wl.LightModel(), vertex_count=3, split=True)
    assert isinstance(wl.run_plan(split, positions, normals), wl.Shaded)
    np.testing.assert_array_equal(wl.run_plan(plan, positions, normals), wl.shade(positions, normals, [wl.Light()]))


@pytest.mark.parametrize("back", [False, True])
def test_two_side_changes_no_colour(back):
    positions, normals = grid(0.0)
    lights = [wl.Light(position=(0.5, 0.25, 2.0, 1.0), specular=(0.5, 0.5, 0.5))]
    material = wl.Material(specular=(1, 1, 1), shininess=9)
    one = wl.shade(positions, normals, lights, material, wl.LightModel(), back=back)
    two = wl.shade(positions, normals, lights, material, wl.LightModel(two_side=True), back=back)
    np.testing.assert_array_equal(two, one)
    facing = one[normals[:, 2] == (-1.0 if back else 1.0)]
    assert (facing[:, :3] > 0.1).all()  # the side shaded is lit: the comparison is not of zeros
