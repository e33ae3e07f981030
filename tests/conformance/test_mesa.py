"""Conformance against Mesa's llvmpipe, an independent implementation of GL lighting.

Three parties: Mesa (tools/support/mesa_oracle.py: OSMesa, feedback mode), the float64 reference
(warp_light.reference) and the engine (warp_light.shade). On generic configurations all three
agree within 1e-5 per channel (fp16: see ENGINE_TOLERANCE). Where Mesa departs from the spec,
a test named after the departure asserts Mesa's actual value *and* the spec's value, which the
reference and the engine give.

The departures were measured on Mesa 22.3.6 (llvmpipe, LLVM 15), whose fixed-function
lighting is the vertex program that src/mesa/main/ffvertex_prog.c generates. Mesa's *software
tnl* path (src/mesa/tnl/t_vb_lighttmp.h) departs in other ways (0^0 and the 1e-3 attenuation
cut-off); llvmpipe does not run that path, and the tests below show that it does not depart there.
"""

from __future__ import annotations

import numpy as np
import pytest

import warp_light as wl
from mesa_configs import random_config

#: Mesa (float32, llvmpipe's pow) against the float64 reference, per channel: GL asks for
#: about 1 part in 10^5. Measured maximum over the seeds below: 3.9e-6.
MESA_TOLERANCE = 1e-5
#: The engine against Mesa, per precision. fp16 keeps 11 significant bits (2^-11 = 4.9e-4 per
#: rounding) and a sum of 8 lights rounds many times: 1.2e-2, as in tests/test_engine.py (piglit
#: allows 1e-2 per channel). Measured maximum: 6.5e-3.
ENGINE_TOLERANCE = {"fp64": 1e-5, "fp32": 1e-5, "fp16": 1.2e-2}
SEEDS = range(32)
BLACK = (0.0, 0.0, 0.0, 1.0)
WHITE = (1.0, 1.0, 1.0, 1.0)
DARK = wl.LightModel(ambient=BLACK)  # no scene ambient: only the light under test contributes


def _assert_close(actual, expected, tolerance, what):
    difference = np.abs(np.asarray(actual, dtype=np.float64) - np.asarray(expected, dtype=np.float64))
    worst = np.unravel_index(np.argmax(difference), difference.shape)
    assert difference.max() <= tolerance, (
        f"{what}: max |difference| {difference.max():.3g} > {tolerance:g} at vertex {worst[0]} channel {worst[1]}:"
        f" {np.asarray(actual)[worst]} vs {np.asarray(expected)[worst]}"
    )


# ---------------------------------------------------------------------------------------------
# The reference against Mesa


@pytest.mark.parametrize("back", [False, True], ids=["front", "back"])
@pytest.mark.parametrize("seed", SEEDS)
def test_reference_matches_mesa_on_random_configurations(mesa, seed, back):
    config = random_config(seed)
    arguments = (config.positions, config.normals, config.lights, config.material, config.model)
    expected = mesa.mesa_shade_split(*arguments, back=back, back_material=config.back_material)
    actual = wl.shade_reference(*arguments, back=back, back_material=config.back_material)
    what = f"seed {seed} ({config.describe()})"
    assert actual.color[:, :3].std() > 1e-3, f"{what}: every vertex has the same colour, a vacuous comparison"
    _assert_close(actual.primary, expected.primary, MESA_TOLERANCE, f"primary, {what}")
    _assert_close(actual.secondary, expected.secondary, MESA_TOLERANCE, f"secondary, {what}")
    _assert_close(actual.color, expected.color, MESA_TOLERANCE, f"colour, {what}")


@pytest.mark.parametrize("seed", range(100, 108))
def test_high_exponents_agree_within_their_conditioning(mesa, seed):
    """Shininess and spot exponents up to GL's 128: the tolerance grows with the exponent.

    x^s amplifies the relative error of x by s: float32's n.h (a few ulps of 6e-8) gives about
    s * 2e-7 relative error at s = 128 in any float32 implementation, before Mesa's own pow.
    So the tolerance is 1e-5 * max(1, s_max / 32) (4e-5 at 128). Measured: at most 3.4e-6 on
    these seeds, 1.2e-5 (0.4 of its tolerance) over 60 other seeds with exponents up to 128.
    """
    config = random_config(seed, max_exponent=128.0)
    largest_exponent = max(
        [config.material.shininess, config.back_material.shininess] + [light.spot_exponent for light in config.lights]
    )
    tolerance = MESA_TOLERANCE * max(1.0, largest_exponent / 32.0)
    arguments = (config.positions, config.normals, config.lights, config.material, config.model)
    for back in (False, True):
        expected = mesa.mesa_shade(*arguments, back=back, back_material=config.back_material)
        actual = wl.shade_reference(*arguments, back=back, back_material=config.back_material).color
        _assert_close(actual, expected, tolerance, f"seed {seed} back={back} ({config.describe()})")


def test_vertex_colors_and_material_lists_match_mesa(mesa):
    """GL_COLOR_MATERIAL (AMBIENT_AND_DIFFUSE) from vertex colours, and per-vertex materials."""
    config = random_config(7)
    rng = np.random.default_rng(7)
    count = config.positions.shape[0]
    vertex_color = rng.uniform(0.0, 1.0, (count, 4)).astype(np.float32)
    materials = [config.material, config.back_material, wl.Material()]
    material_index = rng.integers(0, len(materials), count)
    for options in ({"vertex_color": vertex_color}, {"material_index": material_index}):
        material = materials if "material_index" in options else config.material
        arguments = (config.positions, config.normals, config.lights, material, config.model)
        expected = mesa.mesa_shade(*arguments, **options)
        actual = wl.shade_reference(*arguments, **options).color
        _assert_close(actual, expected, MESA_TOLERANCE, f"{sorted(options)} ({config.describe()})")


# ---------------------------------------------------------------------------------------------
# The oracle itself: how it reads what it reads


def test_back_colours_from_triangles_equal_points_with_negated_normals(mesa):
    """Mesa's two-sided lighting on back-facing triangles gives what section 2.14.1 defines as
    the back colour: the front equation with -n and the back material (the oracle's two ways)."""
    config = random_config(3)
    arguments = (config.positions, config.normals, config.lights, config.material, config.model)
    triangles = mesa.mesa_shade(*arguments, back=True, back_material=config.back_material, two_sided="triangles")
    negated = mesa.mesa_shade(*arguments, back=True, back_material=config.back_material, two_sided="negate")
    front = mesa.mesa_shade(*arguments)
    _assert_close(triangles, negated, 1e-7, "triangles vs negated normals")
    assert np.abs(triangles - front).max() > 0.1, "the back colours must differ from the front ones here"


def test_feedback_reports_the_primary_colour_only_with_separate_specular(mesa):
    """Why mesa_shade_split needs a second pass: with GL_SEPARATE_SPECULAR_COLOR, Mesa's feedback
    colour is c_pri (the specular is missing), not the colour sum."""
    light = wl.Light(position=(0.0, 0.0, 1.0, 0.0), diffuse=(0.25, 0.25, 0.25, 1.0), specular=WHITE)
    material = wl.Material(ambient=BLACK, diffuse=WHITE, specular=(0.5, 0.5, 0.5, 1.0), shininess=1.0)
    model = DARK.replace(separate_specular=True)
    # Normal +Z, light +Z, viewer +Z: n.l = n.h = 1, so c_pri = 0.25 and c_sec = 0.5.
    single_pass = mesa.feedback_colors(
        np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]), [light], [material], [material], model,
        False, np.zeros(1, dtype=int), None, "triangles",
    )
    np.testing.assert_allclose(single_pass[0], [0.25, 0.25, 0.25, 1.0], atol=1e-6)
    split = mesa.mesa_shade_split(np.zeros((1, 3)), [[0.0, 0.0, 1.0]], [light], material, model)
    np.testing.assert_allclose(split.secondary[0], [0.5, 0.5, 0.5, 1.0], atol=1e-6)
    np.testing.assert_allclose(split.color[0], [0.75, 0.75, 0.75, 1.0], atol=1e-6)


def test_batched_feedback_equals_one_batch(mesa, monkeypatch):
    """Large inputs go through the feedback buffer in batches; batch edges change nothing."""
    config = random_config(5, vertices=50)
    arguments = (config.positions, config.normals, config.lights, config.material, config.model)
    whole = [mesa.mesa_shade(*arguments, back=back, back_material=config.back_material) for back in (False, True)]
    monkeypatch.setattr(mesa, "BATCH_VERTICES", 7)  # points: batches of 7; triangles: of 2
    batched = [mesa.mesa_shade(*arguments, back=back, back_material=config.back_material) for back in (False, True)]
    for one, many in zip(whole, batched):
        np.testing.assert_array_equal(many, one)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"lights": [wl.Light()] * 9}, "lights"),
        ({"lights": [wl.Light(spot_cutoff=120.0)]}, "spot_cutoff"),
        ({"lights": [wl.Light(spot_exponent=200.0)]}, "spot_exponent"),
        ({"material": wl.Material(shininess=129.0)}, "shininess"),
        ({"model": wl.LightModel(viewer_position=(0.0, 0.0, 5.0))}, "viewer"),
    ],
)
def test_oracle_refuses_what_gl_cannot_express(mesa, change, message):
    arguments = {"lights": [wl.Light()], "material": wl.Material(), "model": wl.LightModel()} | change
    with pytest.raises(ValueError, match=message):
        mesa.mesa_shade(np.zeros((1, 3)), [[0.0, 0.0, 1.0]], **arguments)


# ---------------------------------------------------------------------------------------------
# The engine against Mesa


_mesa_results: dict = {}


def _mesa_split_cached(mesa, seed: int, back: bool):
    """Mesa's colours for random configuration ``seed``, computed once for all precisions."""
    if (seed, back) not in _mesa_results:
        config = random_config(seed)
        _mesa_results[seed, back] = mesa.mesa_shade_split(
            config.positions, config.normals, config.lights, config.material, config.model,
            back=back, back_material=config.back_material,
        )
    return _mesa_results[seed, back]


@pytest.mark.parametrize("precision", ["fp64", "fp32", "fp16"])
@pytest.mark.parametrize("seed", range(0, 40, 5))
def test_engine_matches_mesa(mesa, engine_shade, seed, precision):
    shade, shade_split = engine_shade
    config = random_config(seed)
    arguments = (config.positions, config.normals, config.lights, config.material, config.model)
    tolerance = ENGINE_TOLERANCE[precision]
    for back in (False, True):
        expected = _mesa_split_cached(mesa, seed, back)
        colors = shade(*arguments, back=back, back_material=config.back_material, precision=precision)
        assert colors.shape == (config.positions.shape[0], 4)
        what = f"{precision} seed {seed} back={back} ({config.describe()})"
        _assert_close(colors, expected.color, tolerance, f"colour, {what}")
        parts = shade_split(*arguments, back=back, back_material=config.back_material, precision=precision)
        _assert_close(parts.primary, expected.primary, tolerance, f"primary, {what}")
        _assert_close(parts.secondary, expected.secondary, tolerance, f"secondary, {what}")


@pytest.mark.parametrize("precision", ["fp64", "fp32", "fp16"])
def test_engine_returns_float32_in_every_precision(engine_shade, precision):
    """The API contract (docs/architecture.md): shade returns an (N, 4) float32 array."""
    shade, _ = engine_shade
    colors = shade(np.zeros((2, 3)), np.array([[0.0, 0.0, 1.0]] * 2), [wl.Light()], precision=precision)
    assert colors.dtype == np.float32 and colors.shape == (2, 4)
    np.testing.assert_allclose(colors, [[0.84, 0.84, 0.84, 1.0]] * 2, atol=ENGINE_TOLERANCE[precision])


# ---------------------------------------------------------------------------------------------
# Named departures: Mesa's value, and the spec's value (reference and engine)


def _three_ways(mesa, request, positions, normals, lights, material, model=DARK):
    """(Mesa's colours, the reference's, the engine's in every precision) for one case."""
    positions = np.asarray(positions, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    mesa_colors = mesa.mesa_shade(positions, normals, lights, material, model)
    reference_colors = wl.shade_reference(positions, normals, lights, material, model).color
    try:
        shade, _ = request.getfixturevalue("engine_shade")
    except pytest.skip.Exception:
        engine_colors = None  # Mesa and the reference are still checked; the engine part skips below
    else:
        engine_colors = {p: shade(positions, normals, lights, material, model, precision=p) for p in ENGINE_TOLERANCE}
    return mesa_colors, reference_colors, engine_colors


def _assert_engine_follows_spec(engine_colors, spec_value):
    if engine_colors is None:
        pytest.skip("warp_light.shade is not available yet (Mesa's and the reference's values were checked)")
    for precision, colors in engine_colors.items():
        _assert_close(colors, spec_value, ENGINE_TOLERANCE[precision], f"engine {precision}")


def test_spot_cutoff_boundary_mesa_strict_less_spec_greater_or_equal(mesa, request):
    """Departure: ffvertex_prog tests the spot cone with SLT (cos c < dot, strict); the spec
    includes the boundary (dot >= cos c). A cutoff-0 spot with the vertex on its axis:
    dot = cos 0 = 1 exactly. Mesa: outside, 0. Spec: inside, 1^0 = 1."""
    light = wl.Light(position=(0.0, 0.0, 0.0, 1.0), ambient=WHITE, diffuse=BLACK, specular=BLACK, spot_cutoff=0.0)
    mesa_colors, reference_colors, engine_colors = _three_ways(
        mesa, request, [[0.0, 0.0, -3.0]], [[0.0, 0.0, 1.0]], [light], wl.Material(ambient=WHITE)
    )
    np.testing.assert_array_equal(mesa_colors, [[0.0, 0.0, 0.0, 1.0]])
    np.testing.assert_array_equal(reference_colors, [[1.0, 1.0, 1.0, 1.0]])
    _assert_engine_follows_spec(engine_colors, reference_colors)


def test_spot_cutoff_90_behind_the_light_mesa_dark_spec_lit_by_zero_to_the_zero(mesa, request):
    """Departure: with cutoff 90 the spec's clamped dot (0 behind the light) always passes
    dot >= cos 90 = 0, and exponent 0 gives 0^0 = 1: the spec lights the half-space behind the
    spotlight. Mesa uses the unclamped dot (negative behind) and the strict test: 0."""
    light = wl.Light(position=(0.0, 0.0, 0.0, 1.0), ambient=WHITE, diffuse=BLACK, specular=BLACK, spot_cutoff=90.0)
    mesa_colors, reference_colors, engine_colors = _three_ways(
        mesa, request, [[0.0, 0.0, 3.0], [2.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]] * 2, [light], wl.Material(ambient=WHITE)
    )
    np.testing.assert_array_equal(mesa_colors, [[0.0, 0.0, 0.0, 1.0]] * 2)
    np.testing.assert_array_equal(reference_colors, [[1.0, 1.0, 1.0, 1.0]] * 2)
    _assert_engine_follows_spec(engine_colors, reference_colors)


def test_vertex_at_a_spotlight_mesa_nan_spot_gives_zero_project_defines_one(mesa, request):
    """Departure: at d = 0 the spec's VP_pli is undefined. Mesa normalizes with RSQ(0) = inf,
    VP_pli = 0 * inf = NaN, and the NaN fails the spot test: the light (ambient included) is
    off. The project defines spot = 1 and VP_pli = 0 there (reference.py): ambient only,
    a_cm * a_cli = 0.2 * 0.25 = 0.05."""
    light = wl.Light(
        position=(1.0, 2.0, -3.0, 1.0), ambient=(0.25, 0.25, 0.25, 1.0), spot_cutoff=30.0, spot_exponent=2.0
    )
    material = wl.Material(specular=WHITE, shininess=10.0)
    mesa_colors, reference_colors, engine_colors = _three_ways(
        mesa, request, [[1.0, 2.0, -3.0]], [[0.0, 0.0, 1.0]], [light], material
    )
    np.testing.assert_array_equal(mesa_colors, [[0.0, 0.0, 0.0, 1.0]])
    np.testing.assert_allclose(reference_colors, [[0.05, 0.05, 0.05, 1.0]], atol=1e-12)
    _assert_engine_follows_spec(engine_colors, reference_colors)


def test_vertex_at_a_point_light_mesa_agrees_ambient_only(mesa, request):
    """Not a departure on llvmpipe: at a (non-spot) light's position Mesa's NaN VP_pli drops
    diffuse and specular (the NaN fails LIT's comparisons) and keeps the ambient term, which
    is the project's choice too. (Mesa's tnl path, with d <= 1e-6 left unnormalized, is not run
    by llvmpipe.) Also k0 = 0 there: both saturate (att = 1/0 -> inf; the project: 1/2^-126)."""
    material = wl.Material(specular=WHITE, shininess=10.0)
    for attenuation, expected in (((1.0, 0.0, 0.0), 0.05), ((0.0, 1.0, 0.0), 1.0), ((0.0, 0.0, 1.0), 1.0)):
        light = wl.Light(position=(1.0, 2.0, -3.0, 1.0), ambient=(0.25, 0.25, 0.25, 1.0), attenuation=attenuation)
        mesa_colors, reference_colors, engine_colors = _three_ways(
            mesa, request, [[1.0, 2.0, -3.0]], [[0.0, 0.0, 1.0]], [light], material
        )
        np.testing.assert_allclose(mesa_colors, [[expected] * 3 + [1.0]], atol=1e-7)
        np.testing.assert_allclose(reference_colors, [[expected] * 3 + [1.0]], atol=1e-12)
        _assert_engine_follows_spec(engine_colors, reference_colors)


def test_vertex_at_the_local_viewer_mesa_drops_specular_project_uses_the_light_vector(mesa, request):
    """Departure: with a local viewer, a vertex at the eye has no VP_e (undefined in the spec).
    Mesa's NaN half vector drops the specular. The project takes VP_e = 0, so h = VP_pli:
    n.h = 1 here and the specular s_cm * s_cli = 0.25 is added to the diffuse 0.5."""
    light = wl.Light(position=(0.0, 0.0, -3.0, 1.0))
    material = wl.Material(ambient=BLACK, diffuse=(0.5, 0.5, 0.5, 1.0), specular=(0.25, 0.25, 0.25, 1.0), shininess=10.0)
    mesa_colors, reference_colors, engine_colors = _three_ways(
        mesa, request, [[0.0, 0.0, 0.0]], [[0.0, 0.0, -1.0]], [light], material, DARK.replace(local_viewer=True)
    )
    np.testing.assert_allclose(mesa_colors, [[0.5, 0.5, 0.5, 1.0]], atol=1e-7)
    np.testing.assert_allclose(reference_colors, [[0.75, 0.75, 0.75, 1.0]], atol=1e-12)
    _assert_engine_follows_spec(engine_colors, reference_colors)


@pytest.mark.parametrize("separate_specular", [False, True])
def test_shininess_zero_with_n_dot_h_zero_mesa_agrees_zero_to_the_zero_is_one(mesa, request, separate_specular):
    """Not a departure on llvmpipe: Mesa's tnl path reads specular from a table that gives 0
    where n.h = 0 with shininess 0, but ffvertex_prog (llvmpipe) emits a 'degenerate LIT' for
    shininess 0 that gives 1 whenever n.VP > 0, as the spec's 0^0 = 1 does. Light along +X,
    viewer +Z, so h ~ (1, 0, 1); normal (1, 0, -1): n.l > 0 and n.h = 0 exactly, and
    normal (1, 0, -1.2): n.h < 0, clamped to 0."""
    light = wl.Light(position=(1.0, 0.0, 0.0, 0.0))
    material = wl.Material(ambient=BLACK, diffuse=BLACK, specular=WHITE, shininess=0.0)
    model = DARK.replace(separate_specular=separate_specular)
    normals = [[1.0, 0.0, -1.0], [1.0, 0.0, -1.2], [-1.0, 0.0, 0.0]]  # the last: unlit side, f_i = 0
    mesa_colors, reference_colors, engine_colors = _three_ways(mesa, request, [[0.0, 0.0, 0.0]] * 3, normals, [light], material, model)
    expected = [[1.0, 1.0, 1.0, 1.0], [1.0, 1.0, 1.0, 1.0], [0.0, 0.0, 0.0, 1.0]]
    np.testing.assert_allclose(mesa_colors, expected, atol=1e-7)
    np.testing.assert_array_equal(reference_colors, expected)
    _assert_engine_follows_spec(engine_colors, reference_colors)


def test_attenuation_below_one_thousandth_mesa_llvmpipe_does_not_cut_off(mesa, request):
    """Not a departure on llvmpipe: Mesa's tnl path skips a light whose attenuation is below
    1e-3 (ambient included); ffvertex_prog computes it. k0 = 5000: att = 2e-4, and the
    ambient plus diffuse 1 * 1 * 2e-4 * 2 = 4e-4 is what all three give."""
    light = wl.Light(position=(0.0, 0.0, 0.0, 1.0), ambient=WHITE, diffuse=WHITE, attenuation=(5000.0, 0.0, 0.0))
    material = wl.Material(ambient=WHITE, diffuse=WHITE)
    mesa_colors, reference_colors, engine_colors = _three_ways(
        mesa, request, [[0.0, 0.0, -1.0]], [[0.0, 0.0, 1.0]], [light], material
    )
    np.testing.assert_allclose(mesa_colors, [[4e-4, 4e-4, 4e-4, 1.0]], rtol=1e-6)
    np.testing.assert_allclose(reference_colors, [[4e-4, 4e-4, 4e-4, 1.0]], rtol=1e-12)
    _assert_engine_follows_spec(engine_colors, reference_colors)
