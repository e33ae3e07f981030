"""Exact light culling (warp_light/culling.py): each reason on hand-built cases, and colours
bit-identical with and without culling, at the cone's edge, with lights on the bounding box,
and on random scenes (hypothesis)."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import warp_light as wl
from warp_light.culling import MeshBounds, cull_lights

GREY = wl.Material()  # ambient 0.2, diffuse 0.8, no specular
SHINY = wl.Material(specular=(0.5, 0.5, 0.5, 1), shininess=10.0)


def plane(size=1.0, count=11, height=0.0, normal=(0.0, 0.0, 1.0)):
    """A count x count grid of points in z = height with one normal."""
    xs = np.linspace(-size, size, count)
    x, y = np.meshgrid(xs, xs)
    points = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, height)])
    return points, np.tile(np.asarray(normal, float), (points.shape[0], 1))


def reasons(result):
    return dict(result.dropped)


def assert_culling_exact(points, normals, lights, material=GREY, precision="fp32", back_facing=None, **cull_options):
    """Shade with every (linked) light and with the kept ones: the colours must be identical bit for bit."""
    bounds = MeshBounds.from_arrays(points, normals, back_facing)
    result = cull_lights(bounds, lights, material, precision=precision, **cull_options)
    reaches = cull_options.get("reaches") or [True] * len(lights)
    lights = [light for light, reach in zip(lights, reaches) if reach]  # linking is semantics, not culling
    sides = [(False, slice(None))] if back_facing is None else [(False, ~back_facing), (True, back_facing)]
    for back, rows in sides:
        full = wl.shade(points[rows], normals[rows], lights, material, back=back, precision=precision)
        culled = wl.shade(points[rows], normals[rows], list(result.kept), material, back=back, precision=precision)
        np.testing.assert_array_equal(culled, full)
    return result


def spot(apex, direction, cutoff, exponent=0.0, **extra):
    return wl.Light(position=(*apex, 1.0), spot_direction=direction, spot_cutoff=cutoff, spot_exponent=exponent, **extra)


# --------------------------------------------------------------------------------------
# Each reason


def test_light_linking_and_black_lights_are_dropped_with_their_reason():
    points, normals = plane()
    lights = [
        wl.Light(position=(0, 0, 5, 1)),
        wl.Light(position=(0, 0, 5, 1)),  # linked away
        wl.Light(position=(0, 0, 1, 0), ambient=(0, 0, 0), diffuse=(0, 0, 0), specular=(1, 1, 1)),  # black on GREY (no specular)
    ]
    result = assert_culling_exact(points, normals, lights, reaches=[True, False, True])
    assert result.kept_indices == (0,)
    assert reasons(result) == {1: "light-linking", 2: "black"}
    # the same light is not black on a material with specular, and it does light it
    shiny = cull_lights(MeshBounds.from_arrays(points, normals), lights[2:], SHINY)
    assert shiny.kept_indices == (0,)


def test_black_after_material_products_only():
    points, normals = plane()
    red_light = wl.Light(position=(0, 0, 1, 0), diffuse=(1, 0, 0), specular=(0, 0, 0))
    green_material = wl.Material(ambient=(0, 1, 0), diffuse=(0, 1, 0))
    assert reasons(cull_lights(MeshBounds.from_arrays(points, normals), [red_light], green_material)) == {0: "black"}
    # with vertex colours the material's ambient and diffuse do not count: not black
    result = cull_lights(MeshBounds.from_arrays(points, normals), [red_light], green_material, has_vertex_color=True)
    assert result.kept_indices == (0,)


def test_spotlight_whose_cone_misses_the_mesh_is_dropped():
    points, normals = plane()
    lights = [
        spot((0, 0, 3), (0, 0, -1), 30),  # straight down: hits
        spot((10, 0, 3), (0, 0, -1), 30),  # beside the plane, cone misses it
        spot((0, 0, 3), (0, 0, 1), 45),  # pointing away
        spot((0, 0, 3), (0, 0, 1), 90),  # pointing away but 90 degrees: max(dot, 0) = 0 >= cos 90, lit
        spot((10, 0, 3), (0, 0, -1), 30, ambient=(1, 1, 1)),  # spot 0 kills the ambient term too
    ]
    result = assert_culling_exact(points, normals, lights)
    assert result.kept_indices == (0, 3)
    assert reasons(result) == {1: "outside-spot-cone", 2: "outside-spot-cone", 4: "outside-spot-cone"}
    # the 90-degree spot pointing away really lights the plane (exponent 0: spot = 0^0 = 1)
    alone = wl.shade_reference(points, normals, [lights[3]]).color
    ambient_only = wl.shade_reference(points, normals, []).color
    assert (alone[:, :3] > ambient_only[:, :3] + 0.5).all()


def test_directional_spot_outside_its_cone_is_dropped():
    points, normals = plane()
    inside = wl.Light(position=(0, 0, 1, 0), spot_direction=(0, 0, -1), spot_cutoff=10)
    outside = wl.Light(position=(0, 0, 1, 0), spot_direction=(1, 0, 0), spot_cutoff=10)
    result = assert_culling_exact(points, normals, [inside, outside])
    assert reasons(result) == {1: "outside-spot-cone"}


def test_lights_behind_every_face_are_dropped_only_without_ambient():
    points, normals = plane(normal=(0, 0, 1))
    lights = [
        wl.Light(position=(0, 0, -1, 0)),  # directional from below
        wl.Light(position=(0.3, 0.2, -2, 1)),  # positional below the plane
        wl.Light(position=(0.3, 0.2, -2, 1), ambient=(0.3, 0.3, 0.3)),  # below but with ambient: kept
        wl.Light(position=(0.3, 0.2, 2, 1)),  # above: kept
    ]
    result = assert_culling_exact(points, normals, lights)
    assert result.kept_indices == (2, 3)
    assert reasons(result) == {0: "behind-every-face", 1: "behind-every-face"}
    # the kept light below contributes its ambient term: the reference shows it
    with_ambient = wl.shade_reference(points, normals, [lights[2]]).color
    without = wl.shade_reference(points, normals, [lights[1]]).color
    assert (with_ambient[:, :3] > without[:, :3] + 0.05).all()


def test_curved_mesh_uses_the_normal_cone():
    # a cap of a sphere: normals within 40 degrees of +Z, points on the cap
    angles = np.radians(np.linspace(0, 40, 9))
    azimuths = np.radians(np.arange(0, 360, 30))
    normals = np.array([(math.sin(a) * math.cos(b), math.sin(a) * math.sin(b), math.cos(a)) for a in angles for b in azimuths])
    points = normals.copy()
    below = wl.Light(position=(0.2, 0.1, -1, 0))  # ~169 degrees from +Z: behind every normal
    grazing = wl.Light(position=(1, 0, -0.3, 0))  # ~107 degrees: the 40-degree cone reaches it
    result = assert_culling_exact(points, normals, [below, grazing])
    assert reasons(result) == {0: "behind-every-face"}


def test_two_sided_mesh_is_lit_on_its_back_side():
    points, normals = plane(normal=(0, 0, 1))
    below = wl.Light(position=(0, 0, -1, 0))
    back_facing = np.zeros(points.shape[0], dtype=bool)
    back_facing[::2] = True  # half the vertices are shaded with the negated normal
    result = assert_culling_exact(points, normals, [below], back_facing=back_facing)
    assert result.kept_indices == (0,)
    all_back = np.ones(points.shape[0], dtype=bool)
    assert assert_culling_exact(points, normals, [below], back_facing=all_back).kept_indices == (0,)
    none_back = np.zeros(points.shape[0], dtype=bool)
    assert reasons(assert_culling_exact(points, normals, [below], back_facing=none_back)) == {0: "behind-every-face"}


def test_zero_normals_light_nothing_but_ambient():
    points, _ = plane()
    normals = np.zeros_like(points)
    result = assert_culling_exact(points, normals, [wl.Light(position=(0, 0, 3, 1)), wl.Light(position=(0, 0, 3, 1), ambient=(1, 1, 1))])
    assert reasons(result) == {0: "behind-every-face"}


# --------------------------------------------------------------------------------------
# Boundaries: the cone's edge, lights on the bounding box


@pytest.mark.parametrize("precision", ["fp16", "fp32", "fp64"])
@pytest.mark.parametrize("cutoff", [20.0, 45.0, 60.0, 89.0])
def test_mesh_at_the_cone_edge_is_never_culled_wrongly(precision, cutoff):
    # points on the circle where the cone meets z = 0, and a ring just inside and just outside
    height = 2.0
    radius = height * math.tan(math.radians(cutoff))
    points = []
    for scale in (1.0 - 1e-6, 1.0, 1.0 + 1e-6, 1.0 + 1e-3):
        for azimuth in np.radians(np.arange(0, 360, 15)):
            points.append((radius * scale * math.cos(azimuth), radius * scale * math.sin(azimuth), 0.0))
    points = np.array(points)
    normals = np.tile([0.0, 0.0, 1.0], (points.shape[0], 1))
    light = spot((0, 0, height), (0, 0, -1), cutoff, exponent=2.0)
    result = assert_culling_exact(points, normals, [light], precision=precision)
    assert result.kept_indices == (0,)  # the edge points are in the cone: must be kept
    # a small patch 5 % outside the edge: culled, and exactly so
    rng = np.random.default_rng(7)
    outer = (radius * 1.05, 0.0, 0.0) + rng.uniform(-1e-3, 1e-3, (24, 3)) * (1, 1, 0)
    far = assert_culling_exact(outer, normals[-24:], [light], precision=precision)
    assert reasons(far) == {0: "outside-spot-cone"}
    # just outside the edge (1e-6 relative): kept or dropped, the colours must not change
    assert_culling_exact(points[48:72], normals[48:72], [light], precision=precision)


@pytest.mark.parametrize("precision", ["fp16", "fp32", "fp64"])
def test_lights_exactly_on_the_bounding_box(precision):
    points, normals = plane(size=1.0, count=5)
    corner = tuple(points[0])  # a vertex of the mesh, a corner of its box
    on_face = (0.5, 0.5, 0.0)  # on the (flat) box, between vertices
    lights = [
        spot(corner, (0, 0, 1), 30),  # apex at a vertex, pointing away: that vertex has spot 1
        spot(on_face, (0, 0, 1), 30),  # apex on the box, pointing away from it
        spot(corner, (-1, -1, 0), 10),  # apex at a corner, pointing outwards
        wl.Light(position=(*corner, 1.0)),  # positional at a vertex: n . VP = 0 there
        wl.Light(position=(1.0, 0.0, 0.0, 1.0)),  # on the box's edge
    ]
    result = assert_culling_exact(points, normals, lights, precision=precision)
    assert 0 in result.kept_indices  # spot 1 at the vertex under the light
    # the vertex at the light is lit by the first spot's ambient-free term? it gets spot 1 but
    # n . VP = 0 there, so only an ambient light shows it: check with ambient on
    lit = spot(corner, (0, 0, 1), 30, ambient=(1, 1, 1))
    colors = wl.shade(points, normals, [lit], precision=precision)
    assert colors[0, 0] > colors[1, 0]  # the vertex at the apex gets the ambient term
    assert_culling_exact(points, normals, [lit], precision=precision)


def test_spot_cone_just_touching_the_box_is_kept():
    points, normals = plane(size=1.0, count=3)
    # cone of 45 degrees from (2, 0, 1) pointing along -x, tilted so that its edge passes
    # exactly through the vertex (1, 0, 0)
    light = spot((2, 0, 1), (-1, 0, 0), 45)
    result = assert_culling_exact(points, normals, [light])
    assert result.kept_indices == (0,)


# --------------------------------------------------------------------------------------
# Random scenes


def random_light(draw):
    kind = draw(st.sampled_from(["directional", "positional", "spot"]))
    vector = st.tuples(*[st.floats(-4, 4, allow_nan=False)] * 3).filter(lambda v: sum(c * c for c in v) > 1e-2)
    point = draw(vector)
    ambient = draw(st.sampled_from([(0, 0, 0), (0.2, 0.1, 0.0)]))
    if kind == "directional":
        return wl.Light(position=(*point, 0.0), ambient=ambient)
    attenuation = draw(st.sampled_from([(1, 0, 0), (1, 0.2, 0.1)]))
    if kind == "positional":
        return wl.Light(position=(*point, 1.0), ambient=ambient, attenuation=attenuation)
    return wl.Light(
        position=(*point, 1.0), ambient=ambient, attenuation=attenuation, spot_direction=draw(vector),
        spot_cutoff=draw(st.floats(1, 120)), spot_exponent=draw(st.sampled_from([0.0, 1.0, 8.0])),
    )


@st.composite
def scenes(draw):
    seed = draw(st.integers(0, 2**31))
    rng = np.random.default_rng(seed)
    count = 40
    centre = rng.uniform(-1, 1, 3)
    points = centre + rng.normal(size=(count, 3)) * draw(st.sampled_from([0.01, 0.3, 1.0]))
    axis = rng.normal(size=3)
    spread = draw(st.sampled_from([0.0, 0.2, 1.0, 3.0]))
    normals = axis + rng.normal(size=(count, 3)) * spread
    lights = [random_light(draw) for _ in range(draw(st.integers(1, 6)))]
    material = draw(st.sampled_from([GREY, SHINY, wl.Material(ambient=(0, 0, 0), diffuse=(0.5, 0.5, 0.5))]))
    back_facing = rng.random(count) < 0.5 if draw(st.booleans()) else None
    return points, normals, lights, material, back_facing


BLACK_AMBIENT = wl.LightModel(ambient=(0, 0, 0, 1))


def assert_dropped_lights_add_nothing(points, normals, lights, material, precision, back_facing, unit_normals=False):
    """Every dropped light, shaded alone with no scene ambient, gives exactly the colour of no
    light at all: its contribution is zero at every vertex (the everything-enabled kernel, so
    that all cases share a handful of compiled kernels)."""
    bounds = MeshBounds.from_arrays(points, normals, back_facing, unit_normals=unit_normals)
    result = cull_lights(bounds, lights, material, precision=precision)
    sides = [(False, slice(None))] if back_facing is None else [(False, ~back_facing), (True, back_facing)]
    for back, rows in sides:
        options = dict(back=back, precision=precision, specialize=False)
        dark = wl.shade(points[rows], normals[rows], [], material, BLACK_AMBIENT, **options)
        for index, _ in result.dropped:
            alone = wl.shade(points[rows], normals[rows], [lights[index]], material, BLACK_AMBIENT, **options)
            np.testing.assert_array_equal(alone, dark, err_msg=f"light {index}: {lights[index]}")
    return result


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes(), st.sampled_from(["fp16", "fp32", "fp64"]))
def test_dropped_lights_contribute_exactly_nothing(scene, precision):
    points, normals, lights, material, back_facing = scene
    assert_dropped_lights_add_nothing(points, normals, lights, material, precision, back_facing)


def unit_rows(normals, rng, zero_fraction):
    """The rows made unit (as usd.mesh_inputs hands them over), a fraction of them zero."""
    units = normals / np.linalg.norm(normals, axis=1)[:, None]
    units[rng.random(units.shape[0]) < zero_fraction] = 0.0
    return units


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes(), st.sampled_from(["fp16", "fp32", "fp64"]), st.sampled_from([0.0, 0.1, 1.0]), st.integers(0, 2**31))
def test_unit_normals_bounds_drop_only_lights_that_add_nothing(scene, precision, zero_fraction, seed):
    """from_arrays(unit_normals=True) (the pipeline's: no normalized copy) culls exactly too,
    zero rows included (they send it to the general path)."""
    points, normals, lights, material, back_facing = scene
    normals = unit_rows(normals, np.random.default_rng(seed), zero_fraction)
    assert_dropped_lights_add_nothing(points, normals, lights, material, precision, back_facing, unit_normals=True)


@pytest.mark.parametrize("zero_fraction", [0.0, 0.2])
@pytest.mark.parametrize("spread", [0.05, 0.5, 3.0])
def test_unit_normals_bounds_are_the_general_ones(zero_fraction, spread):
    """The unit-rows path gives the general path's bounds within float64 rounding (its rows are
    not normalized again), so both cull the same lights."""
    rng = np.random.default_rng(7)
    points = rng.normal(size=(1000, 3))
    normals = unit_rows(np.array([0.3, -0.2, 1.0]) + rng.normal(size=(1000, 3)) * spread, rng, zero_fraction)
    back_facing = rng.random(1000) < 0.3
    for facing in (None, back_facing):
        general = MeshBounds.from_arrays(points, normals, facing)
        unit = MeshBounds.from_arrays(points, normals, facing, unit_normals=True)
        assert (unit.low, unit.high, unit.center, unit.radius) == (general.low, general.high, general.center, general.radius)
        np.testing.assert_allclose(unit.normal_low, general.normal_low, rtol=0, atol=1e-15)
        np.testing.assert_allclose(unit.normal_high, general.normal_high, rtol=0, atol=1e-15)
        np.testing.assert_allclose(unit.normal_axis, general.normal_axis, rtol=0, atol=1e-15)
        assert unit.normal_angle == pytest.approx(general.normal_angle, abs=1e-14)
        assert unit.has_normals == general.has_normals


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes())
def test_culling_never_changes_a_colour(scene):
    points, normals, lights, material, back_facing = scene
    assert_culling_exact(points, normals, lights, material, precision="fp32", back_facing=back_facing)


def test_random_scenes_do_cull():
    """The random scenes above exercise every geometric reason (else the tests prove little)."""
    rng = np.random.default_rng(3)
    seen = set()
    for _ in range(300):
        points = rng.uniform(-1, 1, 3) + rng.normal(size=(40, 3)) * 0.3
        normals = rng.normal(size=3) + rng.normal(size=(40, 3)) * 0.2
        position = rng.uniform(-4, 4, 3)
        light = wl.Light(position=(*position, 1.0), spot_direction=rng.normal(size=3), spot_cutoff=float(rng.uniform(1, 120)))
        seen.update(reason for _, reason in cull_lights(MeshBounds.from_arrays(points, normals), [light, light.replace(spot_cutoff=180.0)], GREY).dropped)
    assert seen == {"outside-spot-cone", "behind-every-face"}


def test_cone_edge_with_approximate_normalization():
    """With the rsqrt approximation a direction's length errs by RSQRT_RELATIVE_ERROR: the spot
    test allows for it (length_error), and culling stays exact for that kernel too."""
    from warp_light.approx import RSQRT_RELATIVE_ERROR

    height, cutoff = 2.0, 30.0
    radius = height * math.tan(math.radians(cutoff))
    azimuths = np.radians(np.arange(0, 360, 30))
    for scale in (1.0, 1.0 + 2e-6, 1.0 + 1e-5, 1.05):
        points = np.column_stack([radius * scale * np.cos(azimuths[:1]), radius * scale * np.sin(azimuths[:1]), [0.0]])
        normals = np.tile([0.0, 0.0, 1.0], (points.shape[0], 1))
        light = spot((0, 0, height), (0, 0, -1), cutoff, exponent=2.0)
        result = cull_lights(MeshBounds.from_arrays(points, normals), [light], GREY, length_error=4 * RSQRT_RELATIVE_ERROR)
        full = wl.shade(points, normals, [light], GREY, approx="rsqrt")
        culled = wl.shade(points, normals, list(result.kept), GREY, approx="rsqrt")
        np.testing.assert_array_equal(culled, full)
        if scale == 1.05:
            assert reasons(result) == {0: "outside-spot-cone"}


def test_unit_normal_bounds_are_kept_for_their_array_only():
    """The same normals array (a static mesh's, over frames) is bounded once; another array,
    or the same one facing back, is bounded afresh; an entry goes with its array."""
    from warp_light import bounds

    rng = np.random.default_rng(11)
    points = rng.normal(size=(200, 3))
    normals = unit_rows(np.array([0.0, 0.0, 1.0]) + rng.normal(size=(200, 3)) * 0.3, rng, 0.0)
    first = MeshBounds.from_arrays(points, normals, unit_normals=True)
    assert id(normals) in bounds._UNIT_ROWS_BOUNDS
    moved = MeshBounds.from_arrays(points + 1.0, normals, unit_normals=True)  # points animated: new box, same normal bounds
    np.testing.assert_allclose(moved.low, np.array(first.low) + 1.0, rtol=0, atol=1e-15)
    assert (moved.normal_low, moved.normal_high, moved.normal_axis, moved.normal_angle) == (
        first.normal_low, first.normal_high, first.normal_axis, first.normal_angle)
    other = -normals
    assert MeshBounds.from_arrays(points, other, unit_normals=True).normal_axis == pytest.approx(tuple(-np.array(first.normal_axis)), abs=1e-15)
    facing = np.ones(200, dtype=bool)
    assert MeshBounds.from_arrays(points, normals, facing, unit_normals=True).normal_axis == pytest.approx(tuple(-np.array(first.normal_axis)), abs=1e-15)
    key = id(normals)
    del normals, other
    assert key not in bounds._UNIT_ROWS_BOUNDS


# --------------------------------------------------------------------------------------
# Deferred bounds (the pipeline's): the same lights dropped, fewer parts computed


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes(), st.sampled_from(["fp16", "fp32", "fp64"]), st.booleans(), st.integers(0, 2**31))
def test_deferred_bounds_drop_the_same_lights(scene, precision, unit_normals, seed):
    """DeferredBounds (witnesses on every mesh size here) culls exactly as MeshBounds does: a
    witness only ever keeps a light the bounds could not have culled."""
    from warp_light import culling

    points, normals, lights, material, back_facing = scene
    if unit_normals:
        normals = unit_rows(normals, np.random.default_rng(seed), 0.1)
    eager = cull_lights(MeshBounds.from_arrays(points, normals, back_facing, unit_normals=unit_normals), lights, material, precision=precision)
    limit = culling.WITNESS_VERTICES
    culling.WITNESS_VERTICES = 1
    try:
        deferred = culling.DeferredBounds(points, normals, back_facing, unit_normals=unit_normals)
        assert cull_lights(deferred, lights, material, precision=precision) == eager
        assert cull_lights(deferred, lights, material, precision=precision) == eager  # its cached reasons
    finally:
        culling.WITNESS_VERTICES = limit
    assert deferred.bounds() == MeshBounds.from_arrays(points, normals, back_facing, unit_normals=unit_normals)


def test_deferred_bounds_compute_only_what_the_lights_need():
    """A light that lights a big mesh is settled by a witness (no normal bounds); a spot that
    misses it needs the box only; a light no geometric test applies to needs nothing."""
    from warp_light.culling import DeferredBounds

    points, normals = plane(size=10.0, count=101)  # 10,201 vertices facing +Z
    lit = wl.Light(position=(0, 0, 5, 1))
    missing = spot((50, 0, 5), (0, 0, -1), 10)
    ambient_everywhere = wl.Light(position=(0, 0, -1, 0), ambient=(0.2, 0.2, 0.2))  # directional, from behind
    untouched = DeferredBounds(points, normals)
    assert cull_lights(untouched, [ambient_everywhere], GREY).kept_indices == (0,)
    assert not {"low", "normal_low"} & set(vars(untouched))
    bounds = DeferredBounds(points, normals)
    result = cull_lights(bounds, [lit, missing], GREY, position_error=0.0)
    assert result.kept_indices == (0,) and reasons(result) == {1: "outside-spot-cone"}
    assert "low" in vars(bounds) and "normal_low" not in vars(bounds)
    behind = wl.Light(position=(0, 0, -5, 1))
    assert reasons(cull_lights(DeferredBounds(points, normals), [behind], GREY)) == {0: "behind-every-face"}
