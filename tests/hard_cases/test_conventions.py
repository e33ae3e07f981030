"""Hard cases of the spec's conventions: 0^0, a vertex at a light, zero half vectors, the spot cone.

Each case: the hand-derived value (from the spec, section 2.14.1, or the project's documented
choice in warp_light/reference.py), asserted for the reference and for the engine in every
precision; the geometric ones also through the USD path (stages built here); Mesa (llvmpipe)
where it follows the spec. docs/hard-cases.md lists the cases and their measured errors.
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
    add_camera,
    add_light,
    add_mesh,
    assert_close,
    check_case,
    new_stage,
    rgba,
    shade_usd,
)

# --------------------------------------------------------------------------------------
# 0^0 = 1 (section 2.1.1)

#: Light along +X, infinite viewer +Z: h ~ (1, 0, 1). Normal (1, 0, -1): n.VP > 0 (f_i = 1) and
#: n.h = 0 exactly, so the specular is s_cm s_cli 0^0 = s_cm s_cli. Normal (0, 1, 0): n.VP = 0,
#: f_i = 0, no specular whatever the power.
SHININESS_ZERO = dict(
    positions=[[0.0, 0.0, 0.0]] * 2,
    normals=[[1.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
    lights=[wl.Light(position=(1.0, 0.0, 0.0, 0.0), diffuse=BLACK)],
    material=wl.Material(ambient=BLACK, diffuse=BLACK, specular=rgba(0.5), shininess=0.0),
    model=DARK,
)
SHININESS_ZERO_VALUE = [rgba(0.5), rgba(0.0)]


@pytest.mark.parametrize("precision", PRECISIONS)
def test_shininess_zero_gives_full_specular_where_the_light_faces(precision):
    check_case(**SHININESS_ZERO, precision=precision, expected=SHININESS_ZERO_VALUE)


def test_shininess_zero_mesa_agrees(mesa):
    """llvmpipe's 'degenerate LIT' for shininess 0 follows the spec (its tnl path would not)."""
    colours = mesa.mesa_shade(*(SHININESS_ZERO[k] for k in ("positions", "normals", "lights", "material", "model")))
    assert_close(colours, SHININESS_ZERO_VALUE, 1e-6, "Mesa")


#: A spotlight at the origin along -Z, cutoff 90, exponent 0, ambient only. The clamped dot is
#: 0 for a vertex beside the light (dot exactly 0) and behind it (dot < 0, clamped), and
#: 0 >= cos 90 = 0 passes the spec's test: spot = 0^0 = 1 for all three vertices below.
SPOT_EXPONENT_ZERO = dict(
    positions=[[2.0, 0.0, 0.0], [0.0, 0.0, 3.0], [0.0, 0.0, -3.0], [3.0, -4.0, 0.0]],
    normals=[[0.0, 0.0, 1.0]] * 4,
    lights=[wl.Light(position=(0.0, 0.0, 0.0, 1.0), ambient=WHITE, diffuse=BLACK, specular=BLACK, spot_cutoff=90.0)],
    material=wl.Material(ambient=rgba(0.5), diffuse=BLACK),
    model=DARK,
)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_spot_exponent_zero_at_cutoff_90_lights_a_clamped_dot_of_zero(precision):
    check_case(**SPOT_EXPONENT_ZERO, precision=precision, expected=[rgba(0.5)] * 4)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_spot_exponent_one_at_cutoff_90_gives_zero_to_the_one(precision):
    """The contrast: with exponent 1 the same clamped dot of 0 gives 0^1 = 0; on the axis 1^1 = 1."""
    case = dict(SPOT_EXPONENT_ZERO, lights=[SPOT_EXPONENT_ZERO["lights"][0].replace(spot_exponent=1.0)])
    check_case(**case, precision=precision, expected=[rgba(0.0), rgba(0.0), rgba(0.5), rgba(0.0)])


@pytest.mark.parametrize("precision", PRECISIONS)
def test_usd_shaping_fallbacks_are_cutoff_90_exponent_0_and_light_behind_the_light(precision):
    """ShapingAPI applied with nothing authored: cone angle 90, focus 0 (the schema's fallbacks).
    A quad 3 units behind the light (on its +Z side) is lit by 0^0 = 1: ambient + diffuse."""
    stage = new_stage()
    points = [[-1.0, -1.0, 3.0], [1.0, -1.0, 3.0], [1.0, 1.0, 3.0], [-1.0, 1.0, 3.0]]
    add_mesh(stage, "/Quad", points, [4], [0, 1, 2, 3], normals=[[0.0, 0.0, -1.0]] * 4)
    add_light(stage, "/Light", ambient=(0.25, 0.25, 0.25), cone_angle=90.0)
    colours, _, interpolation = shade_usd(stage, "/Quad", precision)
    assert interpolation == "vertex"
    light = wl.Light(position=(0, 0, 0, 1), ambient=rgba(0.25), spot_cutoff=90.0, spot_exponent=0.0)
    expected = wl.shade_reference(points, [[0.0, 0.0, -1.0]] * 4, [light], wl.Material(), DARK).color
    diffuse_at_corner = 0.8 * 3.0 / np.sqrt(11.0)  # n.VP = 3 / sqrt(1 + 1 + 9)
    assert_close(expected[:, :3], 0.2 * 0.25 + diffuse_at_corner, 1e-12, "reference (hand value)")
    assert_close(colours, expected[:, :3], USD_TOLERANCE[precision], f"USD {precision}")


# --------------------------------------------------------------------------------------
# A vertex exactly at a positional light (VP = 0)

#: The project's choice (reference.py): VP_pli has no direction, so n.VP = 0 (no diffuse,
#: f_i = 0: no specular), spot = 1, attenuation 1 / max(k0, 2^-126), ambient kept.
AT_LIGHT_POINT = (1.0, 2.0, 3.0)
AT_LIGHT_MATERIAL = wl.Material(ambient=rgba(0.5), diffuse=WHITE, specular=WHITE, shininess=0.0)
AT_LIGHT_CASES = {
    # attenuation -> the colour: a_cm a_cli / k0 (light ambient (0.4, 0.2, 0))
    "k0=2": ((2.0, 1.0, 1.0), (0.1, 0.05, 0.0, 1.0)),
    "k0=0": ((0.0, 1.0, 1.0), (1.0, 1.0, 0.0, 1.0)),  # 2^126 x ambient saturates; a zero term stays 0
}


@pytest.mark.parametrize("spot", [False, True], ids=["point", "spot"])
@pytest.mark.parametrize("case", AT_LIGHT_CASES)
@pytest.mark.parametrize("precision", PRECISIONS)
def test_vertex_at_a_positional_light_keeps_ambient_only(precision, case, spot):
    attenuation, value = AT_LIGHT_CASES[case]
    light = wl.Light(position=AT_LIGHT_POINT + (1.0,), ambient=(0.4, 0.2, 0.0, 1.0), attenuation=attenuation)
    if spot:  # spot_i = 1 at the light, even for a cone pointing elsewhere
        light = light.replace(spot_cutoff=30.0, spot_exponent=2.0, spot_direction=(1.0, 0.0, 0.0))
    check_case([AT_LIGHT_POINT], [[0.0, 0.0, 1.0]], [light], AT_LIGHT_MATERIAL, DARK, precision=precision, expected=[value])


def test_vertex_at_a_point_light_mesa_agrees_without_attenuation_saturates_with_it(mesa):
    """llvmpipe's NaN VP (rsq of 0) fails LIT's comparisons: without attenuation it keeps the
    ambient only, as the project defines (a_cm a_cli = 0.2, 0.1, 0). Departure: with attenuation
    (2, 1, 1) its distance d = d^2 * rsq(d^2) = 0 * inf is NaN too, and the NaN colour is clamped
    to 1 where the project's att = 1/k0 gives (0.1, 0.05, 0). (Shininess 10: with shininess 0
    its degenerate LIT would also add the specular at a NaN VP.)"""
    material = AT_LIGHT_MATERIAL.replace(shininess=10.0)
    light = wl.Light(position=AT_LIGHT_POINT + (1.0,), ambient=(0.4, 0.2, 0.0, 1.0))
    colours = mesa.mesa_shade([AT_LIGHT_POINT], [[0.0, 0.0, 1.0]], [light], material, DARK)
    assert_close(colours, [(0.2, 0.1, 0.0, 1.0)], 1e-7, "Mesa without attenuation")
    assert_close(wl.shade_reference([AT_LIGHT_POINT], [[0.0, 0.0, 1.0]], [light], material, DARK).color,
                 [(0.2, 0.1, 0.0, 1.0)], 1e-12, "reference without attenuation")
    attenuated = light.replace(attenuation=(2.0, 1.0, 1.0))
    colours = mesa.mesa_shade([AT_LIGHT_POINT], [[0.0, 0.0, 1.0]], [attenuated], material, DARK)
    np.testing.assert_array_equal(colours, [WHITE])


@pytest.mark.parametrize("precision", PRECISIONS)
def test_usd_vertex_at_a_sphere_light(precision):
    """A triangle with a corner exactly at a SphereLight: that corner gets a_cm a_cli / k0 only."""
    stage = new_stage()
    points = [AT_LIGHT_POINT, (2.0, 2.0, 2.0), (1.0, 3.0, 2.0)]
    add_mesh(stage, "/Triangle", points, [3], [0, 1, 2])
    add_light(stage, "/Light", ambient=(0.4, 0.2, 0.0), attenuation=(2.0, 1.0, 1.0), translate=AT_LIGHT_POINT)
    colours, _, interpolation = shade_usd(stage, "/Triangle", precision)
    assert interpolation == "faceVarying"  # faceted normals
    normal = np.cross(np.subtract(points[1], points[0]), np.subtract(points[2], points[0]))
    light = wl.Light(position=AT_LIGHT_POINT + (1.0,), ambient=(0.4, 0.2, 0.0, 1.0), attenuation=(2.0, 1.0, 1.0))
    expected = wl.shade_reference(points, [normal] * 3, [light], wl.Material(), DARK).color
    assert_close(expected[0], (0.2 * 0.4 / 2, 0.2 * 0.2 / 2, 0.0, 1.0), 1e-12, "reference at the light (hand value)")
    assert_close(colours, expected[:, :3], USD_TOLERANCE[precision], f"USD {precision}")


# --------------------------------------------------------------------------------------
# A zero half vector: specular 0 (h has no direction), even with shininess 0

SPECULAR_ZERO_TO_THE_ZERO = wl.Material(ambient=BLACK, diffuse=rgba(0.5), specular=WHITE, shininess=0.0)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_zero_half_vector_with_a_local_viewer(precision):
    """Eye at the origin, vertex (0, 0, 1), light (0, 0, 2): VP = (0, 0, 1) = -VP_e, h = 0.
    Diffuse 0.5 only; a direction made up for h would add 0^0 = 1 of specular."""
    check_case(
        [[0.0, 0.0, 1.0]], [[0.0, 0.0, 1.0]], [wl.Light(position=(0.0, 0.0, 2.0, 1.0))], SPECULAR_ZERO_TO_THE_ZERO,
        DARK.replace(local_viewer=True), precision=precision, expected=[rgba(0.5)],
    )


@pytest.mark.parametrize("light_position", [(0.0, 0.0, -1.0, 0.0), (0.0, 0.0, -4.0, 1.0)], ids=["directional", "positional"])
@pytest.mark.parametrize("precision", PRECISIONS)
def test_zero_half_vector_with_the_infinite_viewer(precision, light_position):
    """VP = (0, 0, -1) = -(0, 0, 1): h = 0. The normal faces the light: diffuse 0.5 only."""
    check_case(
        [[0.0, 0.0, 1.0]], [[0.0, 0.0, -1.0]], [wl.Light(position=light_position)], SPECULAR_ZERO_TO_THE_ZERO, DARK,
        precision=precision, expected=[rgba(0.5)],
    )


@pytest.mark.parametrize("precision", PRECISIONS)
def test_usd_zero_half_vector_local_viewer_and_mirrored_distant_light(precision):
    """Through USD: a camera at the origin (local viewer) with a SphereLight behind the vertex,
    and a DistantLight mirrored to -Z by scale (1, 1, -1) (exact, where a 180-degree rotation
    leaves sin(pi) = 1.2e-16 in the direction and therefore a half vector with a direction)."""
    material = SPECULAR_ZERO_TO_THE_ZERO
    for local_viewer, light_kind, light_transform, normal in (
        (True, "SphereLight", dict(translate=(0.0, 0.0, 2.0)), (0.0, 0.0, 1.0)),
        (False, "DistantLight", dict(scale=(1.0, 1.0, -1.0)), (0.0, 0.0, -1.0)),
    ):
        stage = new_stage(local_viewer=local_viewer)
        add_camera(stage, "/Camera")  # at the origin, looking down -Z; infinite viewer +Z
        points = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0]]
        add_mesh(stage, "/Triangle", points, [3], [0, 1, 2], normals=[normal] * 3, material=material)
        add_light(stage, "/Light", light_kind, **light_transform)
        colours, _, _ = shade_usd(stage, "/Triangle", precision, falloff="gl")  # intensity 1 as GL's white
        assert_close(colours[0], (0.5, 0.5, 0.5), USD_TOLERANCE[precision], f"USD {light_kind} {precision}")
        if light_kind == "DistantLight":  # the other corners have the same h = 0: diffuse only
            assert_close(colours, 0.5, USD_TOLERANCE[precision], f"USD {light_kind} {precision}")


# --------------------------------------------------------------------------------------
# The spot cone's boundary: the spec's >= test, decided alike in every precision


@pytest.mark.parametrize("precision", PRECISIONS)
def test_spot_cutoff_zero_includes_its_axis(precision):
    """Cutoff 0 (cos 0 = 1): a vertex on the (normalized) axis has dot exactly 1 >= 1: inside,
    1^2 = 1. One 1e-3 off the axis is outside (dot < 1) in every precision."""
    light = wl.Light(
        position=(0.0, 0.0, 0.0, 1.0), ambient=WHITE, diffuse=BLACK, specular=BLACK,
        spot_cutoff=0.0, spot_exponent=2.0, spot_direction=(0.0, 0.0, -2.0),
    )
    check_case(
        [[0.0, 0.0, -7.0], [1e-3, 0.0, -1.0]], [[0.0, 0.0, 1.0]] * 2, [light], wl.Material(ambient=WHITE), DARK,
        precision=precision, expected=[rgba(1.0), rgba(0.0)],
    )


@pytest.mark.parametrize("precision", PRECISIONS)
def test_spot_cutoff_90_boundary_with_an_oblique_axis_is_exact(precision):
    """Axis (1, 1, 0)/sqrt 2 (its two components round alike), vertices with x = -y: the dot is
    a x - a x = 0 exactly in every precision, on the boundary of a 90-degree cone, so inside:
    exponent 0 gives 1 and exponent 3 gives 0, the same decision in fp64, fp32 and fp16."""
    positions = [[1.0, -1.0, 5.0], [0.3, -0.3, -2.0], [-7.0, 7.0, 0.1]]
    for exponent, value in ((0.0, 1.0), (3.0, 0.0)):
        light = wl.Light(
            position=(0.0, 0.0, 0.0, 1.0), ambient=WHITE, diffuse=BLACK, specular=BLACK,
            spot_cutoff=90.0, spot_exponent=exponent, spot_direction=(1.0, 1.0, 0.0),
        )
        check_case(positions, [[0.0, 0.0, 1.0]] * 3, [light], wl.Material(ambient=WHITE), DARK,
                   precision=precision, expected=[rgba(value)] * 3)


def test_spot_decisions_agree_between_fp64_and_fp32_away_from_the_boundary():
    """Cutoffs whose cosine is not representable (45, 30, 89): the cone decision of fp32 equals
    fp64's for every vertex whose dot is farther than 1e-6 from cos(cutoff) (the fp32 rounding
    of a unit dot product is below 2e-7); the vertices within it are few."""
    rng = np.random.default_rng(5)
    directions = rng.normal(size=(4000, 3))
    positions = directions / np.linalg.norm(directions, axis=1)[:, None] * rng.uniform(0.5, 4.0, (4000, 1))
    normals = np.tile([0.0, 0.0, 1.0], (4000, 1))
    axis = np.array([0.3, -0.2, -1.0]) / np.linalg.norm([0.3, -0.2, -1.0])
    for cutoff in (45.0, 30.0, 89.0):
        light = wl.Light(position=(0.0, 0.0, 0.0, 1.0), ambient=WHITE, diffuse=BLACK, specular=BLACK,
                         spot_cutoff=cutoff, spot_direction=tuple(axis))
        inside = {p: wl.shade(positions, normals, [light], wl.Material(ambient=WHITE), DARK, precision=p)[:, 0] > 0.5
                  for p in ("fp64", "fp32")}
        dots = (positions / np.linalg.norm(positions, axis=1)[:, None]) @ axis
        far = np.abs(dots - np.cos(np.radians(cutoff))) > 1e-6
        assert far.sum() > 3990
        np.testing.assert_array_equal(inside["fp32"][far], inside["fp64"][far])
        np.testing.assert_array_equal(inside["fp64"], dots >= wl.model.cos_degrees(cutoff))


# --------------------------------------------------------------------------------------
# Directional spotlights (the spec applies spot_i whatever w): piglit's infinite-spot-light

#: piglit tests/general/infinite-spot-light.c: light position (0, 0, -1, 0) (directional),
#: spot direction (0.866025404, 0, 0.5), cutoff 89, exponent 1, light ambient (1, 0, 0),
#: material ambient 1, diffuse and specular 0, no scene ambient. The light-to-vertex
#: direction is -VP = (0, 0, 1): dot 0.5 >= cos 89, spot = 0.5^1: the colour (0.5, 0, 0, 1).
PIGLIT_INFINITE_SPOT = dict(
    positions=[[0.5, 0.5, 0.0]],
    normals=[[0.0, 0.0, 1.0]],
    lights=[wl.Light(position=(0.0, 0.0, -1.0, 0.0), ambient=(1.0, 0.0, 0.0, 1.0), spot_direction=(0.866025404, 0.0, 0.5),
                     spot_cutoff=89.0, spot_exponent=1.0)],
    material=wl.Material(ambient=WHITE, diffuse=BLACK, specular=BLACK),
    model=DARK,
)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_directional_spotlight_piglit_infinite_spot_light_gives_one_half(precision):
    spot = 0.5 / np.hypot(0.866025404, 0.5)  # piglit's direction is unit to 9 digits: 0.5 - 9.3e-11
    check_case(**PIGLIT_INFINITE_SPOT, precision=precision, expected=[(spot, 0.0, 0.0, 1.0)])
    assert abs(spot - 0.5) < 1e-9


def test_directional_spotlight_mesa_agrees(mesa):
    colours = mesa.mesa_shade(*(PIGLIT_INFINITE_SPOT[k] for k in ("positions", "normals", "lights", "material", "model")))
    assert_close(colours, [(0.5, 0.0, 0.0, 1.0)], 1e-6, "Mesa")


@pytest.mark.parametrize("precision", PRECISIONS)
def test_directional_spotlight_outside_its_cone_is_dark(precision):
    """The same light with its spot axis turned away (dot -0.5 -> clamped 0 < cos 89): 0."""
    light = PIGLIT_INFINITE_SPOT["lights"][0].replace(spot_direction=(0.866025404, 0.0, -0.5))
    check_case(**dict(PIGLIT_INFINITE_SPOT, lights=[light]), precision=precision, expected=[(0.0, 0.0, 0.0, 1.0)])


@pytest.mark.parametrize("offset", [0.0, 1e7], ids=["near", "at-1e7"])
@pytest.mark.parametrize("precision", PRECISIONS)
def test_vertex_at_a_light_with_coordinates_no_precision_holds_exactly(precision, offset):
    """A vertex at a light (and one at the local viewer) among other vertices, at coordinates
    like 1/3 that neither half nor float32 represent, near the origin and at 1e7: still exactly
    at the light in every precision. (fp16 rounded the rebased position to half but not the
    light: in half of 200 random cases the vertex sat 2^-11 of the scene away, with a made-up
    direction; kernels._stored_like_positions now rounds the light as the positions.)"""
    rng = np.random.default_rng(4)
    eye = np.array([-1.0 / 7.0, 2.0 / 3.0, 1.3]) + offset
    for trial in range(20):
        at = rng.uniform(-3.0, 3.0, 3) + offset
        positions = np.vstack([at, eye, rng.uniform(-3.0, 3.0, (2, 3)) + offset])
        normals = np.vstack([rng.normal(size=3)] * 4)
        light = wl.Light(position=tuple(at) + (1.0,), ambient=(0.4, 0.2, 0.0, 1.0), attenuation=(2.0, 1.0, 1.0),
                         spot_cutoff=30.0, spot_direction=tuple(rng.normal(size=3)))
        model = DARK.replace(local_viewer=True, viewer_position=tuple(eye))
        colours = check_case(positions, normals, [light], AT_LIGHT_MATERIAL, model, precision=precision)
        assert_close(colours[0], AT_LIGHT_CASES["k0=2"][1], TOLERANCE[precision], f"trial {trial}: at the light")


@pytest.mark.parametrize("precision", PRECISIONS)
def test_back_side_of_the_hard_cases(precision):
    """Two-sided lighting's back colour (back=True: -n, the back material) at a zero half vector,
    at a light and with a zero normal: the same rules. Light (0, 0, 2), vertex (0, 0, 1), eye at
    the origin, normal -Z: the front faces away (ambient 0.04 only); the back (+Z) gets the
    diffuse 0.8 but no specular from h = 0, although shininess is 0."""
    material = wl.Material(specular=WHITE, shininess=0.0)
    model = wl.LightModel(local_viewer=True)
    positions = [[0.0, 0.0, 1.0], [0.0, 0.0, 2.0], [0.0, 0.0, 1.0]]
    normals = [[0.0, 0.0, -1.0], [0.0, 0.0, -1.0], [0.0, 0.0, 0.0]]
    light = wl.Light(position=(0.0, 0.0, 2.0, 1.0), ambient=rgba(0.25))
    front = check_case(positions, normals, [light], material, model, precision=precision,
                       expected=[rgba(0.04 + 0.05), rgba(0.04 + 0.05), rgba(0.04 + 0.05)])
    back = check_case(positions, normals, [light], material, model, precision=precision, back=True,
                      back_material=material.replace(ambient=rgba(0.4)),
                      expected=[rgba(0.08 + 0.1 + 0.8), rgba(0.08 + 0.1), rgba(0.08 + 0.1)])
    assert front.shape == back.shape


def _usd_case(case: str):
    """(stage, mesh points, normals, the GL light) of one culling-sensitive USD case."""
    quad = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]
    stage = new_stage()
    if case == "at-a-spot-pointing-away":  # spot = 1 at its own position, whatever the cone
        points = [AT_LIGHT_POINT, (2.0, 2.0, 2.0), (1.0, 3.0, 2.0)]
        add_mesh(stage, "/Mesh", points, [3], [0, 1, 2])
        add_light(stage, "/Light", ambient=(0.4, 0.2, 0.0), attenuation=(2.0, 1.0, 1.0), cone_angle=30.0,
                  translate=AT_LIGHT_POINT, scale=(1.0, 1.0, -1.0))  # the cone's axis -Z mirrored to +Z
        normal = np.cross(np.subtract(points[1], points[0]), np.subtract(points[2], points[0]))
        light = wl.Light(position=AT_LIGHT_POINT + (1.0,), ambient=(0.4, 0.2, 0.0, 1.0), attenuation=(2.0, 1.0, 1.0),
                         spot_cutoff=30.0, spot_direction=(0.0, 0.0, 1.0))
        return stage, points, [normal] * 3, light
    if case == "behind-every-face-ambient":  # n.VP < 0 everywhere, but the ambient term stays
        add_mesh(stage, "/Mesh", quad, [4], [0, 1, 2, 3])
        add_light(stage, "/Light", ambient=(0.5, 0.5, 0.5), translate=(0.5, 0.5, -2.0))
        return stage, quad, [[0.0, 0.0, 1.0]] * 4, wl.Light(position=(0.5, 0.5, -2.0, 1.0), ambient=rgba(0.5))
    if case == "on-the-axis-of-a-zero-cone":  # cutoff 0: the axis itself is inside (>=)
        points = [[0.0, 0.0, -3.0], [1.0, 0.0, -3.0], [0.0, 1.0, -3.0]]
        add_mesh(stage, "/Mesh", points, [3], [0, 1, 2], normals=[[0.0, 0.0, 1.0]] * 3)
        add_light(stage, "/Light", ambient=(0.5, 0.5, 0.5), cone_angle=0.0)
        light = wl.Light(position=(0.0, 0.0, 0.0, 1.0), ambient=rgba(0.5), spot_cutoff=0.0)
        return stage, points, [[0.0, 0.0, 1.0]] * 3, light
    raise ValueError(case)


@pytest.mark.parametrize("case", ["at-a-spot-pointing-away", "behind-every-face-ambient", "on-the-axis-of-a-zero-cone"])
@pytest.mark.parametrize("precision", PRECISIONS)
def test_usd_light_culling_keeps_the_hard_cases(precision, case):
    """The USD path culls lights that cannot reach a mesh (warp_light/culling.py): these lights
    look unreachable (cone pointing away, behind every face, a zero-width cone) but the
    conventions make them contribute, so they must be kept."""
    stage, points, normals, light = _usd_case(case)
    colours, _, _ = shade_usd(stage, "/Mesh", precision)
    expected = wl.shade_reference(points, normals, [light], wl.Material(), DARK).color
    assert expected[:, :3].max() > 0.04  # the light does contribute somewhere
    assert_close(colours, expected[:, :3], USD_TOLERANCE[precision], f"USD {case} {precision}")
