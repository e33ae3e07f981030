"""Property-based hard cases (hypothesis): random and adversarial scenes.

* Every colour is finite and in [0, 1], in every precision, whatever the scene (zero, tiny
  and huge normals, exact-zero coordinates, huge and tiny attenuation, spot cutoffs 0 and 90,
  exponents 0 and 128, colours of 1000).
* Rigid motions of the whole scene (positions, normals, light positions and directions, spot
  directions, viewer position and direction) leave the colours unchanged within ROTATION_TOLERANCE.
* Translating the scene by up to 1e7 leaves them unchanged within TRANSLATION_TOLERANCE
  (fp32: the issue's 1e-4).
* Continuity: a perturbation of 1e-6 (positions, light positions) changes the engine's colours
  as it changes the reference's, within 2x the precision's tolerance.

The spec's equation is discontinuous at the f_i gate (n.VP = 0), at the spot cone's edge and
where the half vector vanishes; vertices within DISCONTINUITY_MARGIN of one (in float64) are
left out of the invariance comparisons, since there a last-place rounding may rightly flip
a term. Every scene has the same light structure (a directional spotlight, an attenuated
positional spotlight, an attenuated point light) with non-zero colours, so that the feature key,
hence the compiled kernel, depends only on the precision and the local viewer (6 kernels).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import warp_light as wl
from hard_case_support import PRECISIONS, TOLERANCE, assert_valid_colours, record

VERTICES = 12
#: Reproducible on any machine: derandomize fixes the seed (and turns the example database
#: off), and the test extra bounds hypothesis to the releases this suite was run with
#: (pyproject.toml). Every failure a search found is pinned below as an @example, so a new
#: release that generates other examples still runs them. The long search is tools/fuzz.py.
SETTINGS = settings(max_examples=15, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])

#: Invariance tolerances per precision: the two shadings each carry the precision's error.
ROTATION_TOLERANCE = {"fp64": 2e-7, "fp32": 3e-5, "fp16": 6e-3}
TRANSLATION_TOLERANCE = {"fp64": 2e-7, "fp32": 1e-4, "fp16": 6e-3}
#: How close (cosine / length units, float64) to a discontinuity a vertex may be and still be compared.
DISCONTINUITY_MARGIN = {"fp64": 1e-6, "fp32": 1e-3, "fp16": 3e-2}

coordinate = st.floats(-2.0, 2.0, allow_nan=False, width=64)
unit_interval = st.floats(0.01, 1.0)


def vectors(count):
    return arrays(np.float64, (count, 3), elements=coordinate)


def nonzero_direction():
    return st.tuples(coordinate, coordinate, coordinate).filter(lambda v: np.dot(v, v) > 1e-2)


def colour(high=1.0):
    return st.tuples(st.floats(0.01, high), st.floats(0.01, high), st.floats(0.01, high), st.floats(0.1, 1.0))


cutoffs = st.one_of(st.sampled_from([0.0, 30.0, 89.0, 90.0, 120.0]), st.floats(1.0, 179.0))
exponents = st.one_of(st.sampled_from([0.0, 1.0, 7.5, 128.0]), st.floats(0.0, 128.0))
attenuations = st.tuples(
    st.sampled_from([0.0, 0.5, 1.0, 1e-30, 1e30]), st.sampled_from([0.0, 0.3, 1e20]), st.sampled_from([0.0, 0.1, 1e-30, 2.0])
).map(lambda k: k if k != (1.0, 0.0, 0.0) and any(k) else (0.5, 0.3, 0.1))


@st.composite
def scenes(draw, adversarial=True):
    """(positions, normals, lights, material, model) with the fixed light structure above."""
    positions = draw(vectors(VERTICES))
    normals = draw(vectors(VERTICES))
    if adversarial:
        normals = normals * draw(st.sampled_from([1.0, 0.0, 1e-30, 1e-19, 1e30, 1e300]))
    brightness = draw(st.sampled_from([1.0, 1000.0])) if adversarial else 1.0
    lights = [
        wl.Light(position=draw(nonzero_direction()) + (0.0,), ambient=draw(colour()), diffuse=draw(colour(brightness)),
                 specular=draw(colour()), spot_direction=draw(nonzero_direction()), spot_cutoff=draw(cutoffs),
                 spot_exponent=draw(exponents)),
        wl.Light(position=tuple(np.array(draw(nonzero_direction())) * 2.0) + (1.0,), ambient=draw(colour()),
                 diffuse=draw(colour(brightness)), specular=draw(colour()), spot_direction=draw(nonzero_direction()),
                 spot_cutoff=draw(cutoffs), spot_exponent=draw(exponents),
                 attenuation=draw(attenuations) if adversarial else (0.5, 0.3, 0.1)),
        wl.Light(position=draw(nonzero_direction()) + (draw(st.sampled_from([1.0, 2.0, 0.5])),), ambient=draw(colour()),
                 diffuse=draw(colour()), specular=draw(colour(brightness)),
                 attenuation=draw(attenuations) if adversarial else (1.0, 0.2, 0.05)),
    ]
    material = wl.Material(ambient=draw(colour()), diffuse=draw(colour()), specular=draw(colour()),
                           emission=draw(colour(0.2)), shininess=draw(exponents))
    model = wl.LightModel(ambient=draw(colour(0.3)), local_viewer=draw(st.booleans()),
                          viewer_position=tuple(np.array(draw(nonzero_direction())) * 3.0),
                          viewer_direction=draw(nonzero_direction()))
    return positions, normals, lights, material, model


def _unit(vectors):
    length = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return np.divide(vectors, length, out=np.zeros_like(vectors), where=length > 1e-150)


def distance_to_discontinuity(positions, normals, lights, model, shininess=1.0) -> np.ndarray:
    """Per vertex, in float64: the smallest of |n.VP| (the f_i gate), |spot dot - cos cutoff|
    (the cone's edge), |h| (a vanishing half vector) and |VP| (a vertex at a light), over lights.
    Also the base of a power whose exponent is below 1: x^e has an infinite slope at x = 0
    (a rounding of 4e-16 in the spot dot gives 1.45e-4 at e = 0.25), so such bases near 0
    are as ill-conditioned as a discontinuity."""
    n = _unit(normals.astype(np.float64) / np.maximum(np.abs(normals).max(axis=1, keepdims=True), 1e-300))
    if model.local_viewer:
        to_eye = _unit(np.asarray(model.viewer_position) - positions)
    else:
        to_eye = np.broadcast_to(model.viewer_direction, positions.shape)
    nearest = np.full(positions.shape[0], np.inf)
    for light in lights:
        if light.is_directional:
            to_light = np.broadcast_to(_unit(np.asarray(light.point)), positions.shape)
        else:
            offset = np.asarray(light.point) - positions
            nearest = np.minimum(nearest, np.linalg.norm(offset, axis=1))
            to_light = _unit(offset)
        nearest = np.minimum(nearest, np.abs(np.einsum("ij,ij->i", n, to_light)))
        half = to_light + to_eye
        nearest = np.minimum(nearest, np.linalg.norm(half, axis=1))
        if shininess < 1.0:
            nearest = np.minimum(nearest, np.abs(np.einsum("ij,ij->i", n, _unit(half))))
        if light.is_spot:
            spot_dot = np.maximum(-to_light @ _unit(np.asarray(light.spot_direction)), 0.0)
            nearest = np.minimum(nearest, np.abs(spot_dot - light.spot_cos_cutoff))
            if light.spot_exponent < 1.0:
                nearest = np.minimum(nearest, spot_dot)
    return nearest


@st.composite
def rigid_motions(draw):
    """(rotation (3, 3), translation (3,)): a rotation from a random unit quaternion."""
    quaternion = np.array(draw(st.tuples(*[st.floats(-1.0, 1.0)] * 4).filter(lambda q: np.dot(q, q) > 0.1)))
    w, x, y, z = quaternion / np.linalg.norm(quaternion)
    rotation = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    translation = np.array(draw(st.tuples(*[st.floats(-10.0, 10.0)] * 3)))
    return rotation, translation


def move_scene(scene, rotation, translation):
    """The whole scene under x -> R x + t (column vectors): points, directions, the viewer."""
    positions, normals, lights, material, model = scene

    def point(p):
        return tuple(rotation @ np.asarray(p) + translation)

    def direction(d):
        return tuple(rotation @ np.asarray(d))

    moved_lights = []
    for light in lights:
        if light.is_directional:
            position = direction(light.position[:3]) + (0.0,)
        else:
            position = tuple(np.array(point(light.point)) * light.position[3]) + (light.position[3],)
        moved_lights.append(light.replace(position=position, spot_direction=direction(light.spot_direction)))
    moved_model = model.replace(viewer_position=point(model.viewer_position), viewer_direction=direction(model.viewer_direction))
    return positions @ rotation.T + translation, normals @ rotation.T, moved_lights, material, moved_model


def shade(scene, precision):
    positions, normals, lights, material, model = scene
    return wl.shade(positions, normals, lights, material, model, precision=precision, out_dtype=np.float64)


def compared(scene, precision):
    positions, normals, lights, material, model = scene
    distance = distance_to_discontinuity(positions, normals, lights, model, material.shininess)
    return distance > DISCONTINUITY_MARGIN[precision]


# --------------------------------------------------------------------------------------
# Failures a search found, pinned (tools/fuzz.py; docs/hard-cases.md)


def _found_subnormal_extent_scene():
    """hypothesis 6.173 (CI, 2026-12): one vertex at x = 2.2e-313, the others at 0, zero normals:
    fp16's position_scale took 2^-frexp(extent) of a subnormal extent and overflowed."""
    positions = np.zeros((VERTICES, 3))
    positions[0, 0] = 2.22507386e-313
    white = (1.0, 1.0, 1.0, 1.0)
    lights = [
        wl.Light(position=(0.0, 0.0, 1.0, 0.0), ambient=white, diffuse=white, specular=white,
                 spot_direction=(0.0, 0.0, 1.0), spot_exponent=0.0, spot_cutoff=0.0),
        wl.Light(position=(0.0, 0.0, 2.0, 1.0), ambient=white, diffuse=white, specular=white,
                 spot_direction=(0.0, 0.0, 1.0), spot_exponent=0.0, spot_cutoff=0.0, attenuation=(0.5, 0.3, 0.1)),
        wl.Light(position=(0.0, 0.0, 1.0, 1.0), ambient=white, diffuse=white, specular=white,
                 spot_direction=(0.0, 0.0, -1.0), attenuation=(1.0, 0.2, 0.05)),
    ]
    material = wl.Material(ambient=white, diffuse=white, specular=white, emission=(0.125, 0.125, 0.125, 1.0),
                           shininess=0.0)
    model = wl.LightModel(ambient=(0.25, 0.25, 0.25, 1.0), viewer_position=(0.0, 0.0, 3.0))
    return positions, np.zeros((VERTICES, 3)), lights, material, model


HALF_TURN_ABOUT_Z = (np.diag([-1.0, -1.0, 1.0]), np.zeros(3))

# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("precision", PRECISIONS)
@SETTINGS
@given(scene=scenes())
@example(scene=_found_subnormal_extent_scene())
def test_colours_are_always_finite_and_in_the_unit_interval(precision, scene):
    colours = shade(scene, precision)
    assert_valid_colours(colours, precision)
    assert_valid_colours(wl.shade_reference(*scene).color, "reference")


@pytest.mark.parametrize("precision", PRECISIONS)
@SETTINGS
@given(scene=scenes(adversarial=False), motion=rigid_motions())
@example(scene=_found_subnormal_extent_scene(), motion=HALF_TURN_ABOUT_Z)
def test_rigid_motions_of_the_whole_scene_leave_the_colours(precision, scene, motion):
    moved = move_scene(scene, *motion)
    keep = compared(scene, precision) & compared(moved, precision)
    difference = np.abs(shade(scene, precision) - shade(moved, precision))[keep]
    record(f"{precision} rigid motion", float(difference.max(initial=0.0)), ROTATION_TOLERANCE[precision])
    assert difference.max(initial=0.0) <= ROTATION_TOLERANCE[precision]


@pytest.mark.parametrize("precision", PRECISIONS)
@SETTINGS
@given(scene=scenes(adversarial=False), offset=st.floats(1e3, 1e7), direction=nonzero_direction())
@example(scene=_found_subnormal_extent_scene(), offset=1e7, direction=(0.0, 0.0, 1.0))
def test_translation_to_large_offsets_leaves_the_colours(precision, scene, offset, direction):
    translation = np.asarray(direction) / np.linalg.norm(direction) * offset
    moved = move_scene(scene, np.eye(3), translation)
    keep = compared(scene, precision)
    difference = np.abs(shade(scene, precision) - shade(moved, precision))[keep]
    record(f"{precision} translation by {offset:.3g}", float(difference.max(initial=0.0)), TRANSLATION_TOLERANCE[precision])
    assert difference.max(initial=0.0) <= TRANSLATION_TOLERANCE[precision]


@pytest.mark.parametrize("precision", PRECISIONS)
@SETTINGS
@given(scene=scenes(adversarial=False), nudge=vectors(VERTICES))
@example(scene=_found_subnormal_extent_scene(), nudge=np.ones((VERTICES, 3)))
def test_a_tiny_input_change_changes_the_colours_as_the_reference(precision, scene, nudge):
    positions, normals, lights, material, model = scene
    nudged = (positions + 1e-6 * nudge, normals, lights, material, model)
    keep = compared(scene, precision) & compared(nudged, precision)
    engine_change = shade(nudged, precision) - shade(scene, precision)
    reference_change = wl.shade_reference(*nudged).color - wl.shade_reference(*scene).color
    assert np.abs(reference_change[keep]).max(initial=0.0) < 1e-3  # bounded: the equation is smooth there
    change_error = float(np.abs(engine_change - reference_change)[keep].max(initial=0.0))
    record(f"{precision} change under a 1e-6 nudge vs the reference's", change_error, 2.0 * TOLERANCE[precision])
    assert change_error <= 2.0 * TOLERANCE[precision]


APPROXIMATIONS = ["rsqrt", "pow-squaring", "pow-table", "pow-schlick", "cutoff", "infinite-viewer", "pow-table,cutoff=1e-3,rsqrt"]


@settings(max_examples=20, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(scene=scenes(), approx=st.sampled_from(APPROXIMATIONS), precision=st.sampled_from(PRECISIONS))
@example(scene=_found_subnormal_extent_scene(), approx="pow-table,cutoff=1e-3,rsqrt", precision="fp16")
def test_approximations_keep_colours_finite_and_in_the_unit_interval(scene, approx, precision):
    """warp_light.approx's modes trade accuracy, never validity: the adversarial scenes above
    stay finite and in [0, 1] under each (the bit-trick rsqrt, power tables, Schlick, cutoff)."""
    positions, normals, lights, material, model = scene
    colours = wl.shade(positions, normals, lights, material, model, precision=precision, approx=approx)
    assert_valid_colours(colours, f"{precision} approx={approx}")
