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
* Any finite input (the whole double range, subnormals, signed zeros) gives valid colours or a
  TypeError/ValueError naming the argument, and no numpy warning, through shade, shade_split
  and shade_reference.

CI runs a few derandomized examples of each; tools/fuzz.py runs thousands of random ones
(WARP_LIGHT_FUZZ_EXAMPLES).

The spec's equation is discontinuous at the f_i gate (n.VP = 0), at the spot cone's edge and
where the half vector vanishes; vertices within DISCONTINUITY_MARGIN of one (in float64) are
left out of the invariance comparisons, since there a last-place rounding may rightly flip
a term. Every scene has the same light structure (a directional spotlight, an attenuated
positional spotlight, an attenuated point light) with non-zero colours, so that the feature key,
hence the compiled kernel, depends only on the precision and the local viewer (6 kernels).
"""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import warp_light as wl
from warp_light import engine
from hard_case_support import PRECISIONS, TOLERANCE, assert_valid_colours, record

VERTICES = 12
#: Set by tools/fuzz.py: examples per property for a long, random search (not CI).
FUZZ_EXAMPLES = int(os.environ.get("WARP_LIGHT_FUZZ_EXAMPLES") or 0)


def property_settings(ci_examples: int) -> settings:
    """CI's settings, or, under WARP_LIGHT_FUZZ_EXAMPLES=N, N random examples per property.

    CI is reproducible on any machine: derandomize fixes the seed, the example database is
    off, and the test extra bounds hypothesis to the releases this suite was run with
    (pyproject.toml). Every failure a search found is pinned below as an @example, so a new
    release that generates other examples still runs them. The long search is tools/fuzz.py
    (its seed is hypothesis's, set there).
    """
    if FUZZ_EXAMPLES:
        return settings(max_examples=FUZZ_EXAMPLES, deadline=None, derandomize=False, database=None,
                        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    return settings(max_examples=ci_examples, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])


SETTINGS = property_settings(15)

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


@property_settings(20)
@given(scene=scenes(), approx=st.sampled_from(APPROXIMATIONS), precision=st.sampled_from(PRECISIONS))
@example(scene=_found_subnormal_extent_scene(), approx="pow-table,cutoff=1e-3,rsqrt", precision="fp16")
def test_approximations_keep_colours_finite_and_in_the_unit_interval(scene, approx, precision):
    """warp_light.approx's modes trade accuracy, never validity: the adversarial scenes above
    stay finite and in [0, 1] under each (the bit-trick rsqrt, power tables, Schlick, cutoff)."""
    positions, normals, lights, material, model = scene
    colours = wl.shade(positions, normals, lights, material, model, precision=precision, approx=approx)
    assert_valid_colours(colours, f"{precision} approx={approx}")


# --------------------------------------------------------------------------------------
# Any finite input (issue 11): a wider search than the scenes above, over the whole double
# range, through every entry point.

#: Doubles at the ends of the range: signed zeros, the smallest subnormal, other subnormals,
#: the smallest normal, +-1e300 and the largest double.
EXTREME_DOUBLES = (0.0, -0.0, 5e-324, -5e-324, 1.1e-313, -2.2250738585072e-313, 2.2250738585072014e-308,
                   1e-300, -1e-300, 1e300, -1e300, 1.7976931348623157e308, -1.7976931348623157e308)


def _scaled_by_power_of_ten(sign: float, mantissa: float, power: int) -> float:
    return sign * mantissa * 10.0**power


#: Any finite double, weighted towards the extremes: the values above, a mantissa times
#: 10^-300 ... 10^300, subnormals, ordinary numbers and hypothesis's own mix of floats.
any_finite = st.one_of(
    st.sampled_from(EXTREME_DOUBLES),
    st.builds(_scaled_by_power_of_ten, st.sampled_from((1.0, -1.0)), st.floats(1.0, 10.0, exclude_max=True),
              st.integers(-300, 300)),
    st.floats(-2.2250738585072014e-308, 2.2250738585072014e-308),
    st.floats(-10.0, 10.0),
    st.floats(allow_nan=False, allow_infinity=False),
)
#: Mostly in the domain of a coefficient or exponent (>= 0), sometimes any finite (negative: refused).
mostly_non_negative = st.one_of(any_finite.map(abs), any_finite.map(abs), any_finite)
any_colour = st.tuples(any_finite, any_finite, any_finite, any_finite)
any_vector = st.tuples(any_finite, any_finite, any_finite)
any_cutoff = st.one_of(st.sampled_from((0.0, 90.0, 180.0)), st.floats(0.0, 180.0), any_finite.map(abs), any_finite)
any_attenuation = st.one_of(st.tuples(*[any_finite.map(abs)] * 3), st.tuples(*[mostly_non_negative] * 3))


@st.composite
def any_rows(draw, count=VERTICES):
    """(count, 3) finite float64: every entry any finite double, or a pattern in the unit box
    scaled by one such double and moved by a point of three (a far, tiny or huge scene)."""
    if draw(st.booleans()):
        return draw(arrays(np.float64, (count, 3), elements=any_finite))
    pattern = draw(arrays(np.float64, (count, 3), elements=st.floats(-1.0, 1.0)))
    scale, centre = draw(any_finite), np.array(draw(any_vector))
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        rows = centre + pattern * scale
    assume(np.isfinite(rows).all())
    return rows


@st.composite
def any_finite_inputs(draw):
    """(positions, normals, light fields, material fields, model fields): every value any
    finite double; the fields are keyword arguments of Light, Material and LightModel (which
    refuse some of them). Three lights: a directional spotlight, a spotlight with any w (0 makes
    it directional), a point light."""
    lights = []
    for kind in ("directional spot", "spot", "point"):
        position = draw(any_vector) + ((0.0,) if kind == "directional spot" else (draw(any_finite),))
        fields = dict(position=position, ambient=draw(any_colour), diffuse=draw(any_colour), specular=draw(any_colour))
        if kind != "point":
            fields.update(spot_direction=draw(any_vector), spot_cutoff=draw(any_cutoff), spot_exponent=draw(mostly_non_negative))
        if kind != "directional spot":
            fields.update(attenuation=draw(any_attenuation))
        lights.append(fields)
    material = dict(ambient=draw(any_colour), diffuse=draw(any_colour), specular=draw(any_colour),
                    emission=draw(any_colour), shininess=draw(mostly_non_negative))
    model = dict(ambient=draw(any_colour), local_viewer=draw(st.booleans()), separate_specular=draw(st.booleans()),
                 viewer_position=draw(any_vector), viewer_direction=draw(any_vector))
    return draw(any_rows()), draw(any_rows()), lights, material, model


#: What an error must name: an argument of shade, or the field of a model object.
ARGUMENT_NAMES = ("positions", "normals", "lights", "material", "model", "Light.", "Material.", "LightModel.")


def _where(warning: warnings.WarningMessage) -> str:
    return f"{os.path.basename(warning.filename)}:{warning.lineno}: {warning.message}"


def assert_names_an_argument(error: Exception) -> None:
    assert any(name in str(error) for name in ARGUMENT_NAMES), f"{type(error).__name__} names no argument: {error}"


def _found_unclipped_packing(scene_ambient=0.2, directional_k2=0.0):
    """tools/fuzz.py, 2026-12-15: fp32 and fp16 narrowed the scene ambient and a directional
    light's (unused) attenuation unclipped, so 1e300 there made numpy warn "overflow encountered
    in cast" (colours right). Fixed on main before the finding was routed (packing clips every
    value it narrows); test_magnitudes.py has the plain cases."""
    lights = [dict(position=(0.0, 0.0, 1.0, 0.0), spot_direction=(0.0, 0.0, -1.0), spot_cutoff=30.0),
              dict(position=(0.0, 1.0, 1.0, 0.0), attenuation=(1.0, 0.0, directional_k2)),
              dict(position=(0.0, 0.0, 2.0, 1.0), attenuation=(1.0, 0.5, 0.25))]
    positions = np.linspace(-1.0, 1.0, VERTICES * 3).reshape(VERTICES, 3)
    normals = np.tile([0.0, 0.0, 1.0], (VERTICES, 1))
    return positions, normals, lights, {}, dict(ambient=(scene_ambient, scene_ambient, scene_ambient, 1.0))


def _found_overflowing_light_point(attenuation=(1.0, 0.0, 0.0)):
    """tools/fuzz.py F2, 2026-12-15: a light at (0, 0, 1, 5e-324), whose x/w overflows, was
    dropped by the engine and gave NaN in the reference with attenuation; it now sits on its ray
    at model.FAR_POINT (tests/hard_cases/test_far_lights_and_huge_products.py)."""
    lights = [dict(position=(0.0, 0.0, 1.0, 0.0)),
              dict(position=(0.0, 0.0, 1.0, 5e-324), attenuation=attenuation),
              dict(position=(0.0, 1.0, 1.0, 1e-310))]
    positions = np.zeros((VERTICES, 3))
    normals = np.tile([0.0, 0.0, 1.0], (VERTICES, 1))
    return positions, normals, lights, {}, {}


def _found_huge_colour_products():
    """tools/fuzz.py F3, 2026-12-15: a_cm a_cli = 1e300 x 1e300 overflowed in the reference,
    then Inf x an attenuation of 0 made NaN; products are clipped to 2^64 there as in the engine."""
    lights = [dict(position=(0.0, 0.0, 1.0, 0.0)),
              dict(position=(0.0, 0.0, 0.0, 1.0), ambient=(0.0, 1e300, 0.0, 0.0), diffuse=(0.0, 0.0, 0.0, 0.0),
                   specular=(0.0, 0.0, 0.0, 0.0), attenuation=(0.0, 0.0, 1.0)),
              dict(position=(0.0, 0.0, 2.0, 1.0))]
    positions = np.tile([0.0, 0.0, 1e300], (VERTICES, 1))
    normals = np.tile([0.0, 0.0, 1.0], (VERTICES, 1))
    return positions, normals, lights, dict(ambient=(0.0, 1e300, 0.0, 0.0), diffuse=(0.0, 0.0, 0.0, 1.0)), \
        dict(ambient=(0.0, 0.0, 0.0, 0.0))


@pytest.mark.parametrize("precision", PRECISIONS)
@SETTINGS
@given(inputs=any_finite_inputs())
@example(inputs=_found_overflowing_light_point())
@example(inputs=_found_overflowing_light_point(attenuation=(0.0, 0.0, 1.0)))
@example(inputs=_found_huge_colour_products())
@example(inputs=_found_unclipped_packing(scene_ambient=1e300))
@example(inputs=_found_unclipped_packing(directional_k2=1e300))
def test_any_finite_input_gives_valid_colours_or_an_error_naming_the_argument(precision, inputs):
    """wl.shade, wl.shade_split and wl.shade_reference, given any finite values: finite colours
    in [0, 1], or a TypeError/ValueError naming the argument; never another exception, a numpy
    floating-point error or a warning. The model objects may refuse a value (a negative
    exponent, a cutoff beyond 180): then their error names the field. The colours are checked
    before the warnings, so that a wrong colour and a mere warning are told apart.

    The engine runs its everything-enabled kernel (``specialize=False``): any values would
    otherwise select any of thousands of specialized kernels (a colour product that underflows
    to 0 drops its term), each compiled for 2.5 s; this one takes the same host-side path
    (validation, rebasing, scaling, packing), and tests/test_specialize.py holds the
    specialized kernels to its colours."""
    positions, normals, light_fields, material_fields, model_fields = inputs
    try:
        lights = [wl.Light(**fields) for fields in light_fields]
        material = wl.Material(**material_fields)
        model = wl.LightModel(**model_fields)
    except (TypeError, ValueError) as error:
        assert_names_an_argument(error)
        return
    out_dtype = np.float64 if precision == "fp64" else np.float32
    calls = {
        "shade": lambda: [wl.shade(positions, normals, lights, material, model, precision=precision, out_dtype=out_dtype,
                                   specialize=False)],
        "shade_split": lambda: wl.shade_split(positions, normals, lights, material, model, precision=precision,
                                              out_dtype=out_dtype, specialize=False),
        "shade_reference": lambda: wl.shade_reference(positions, normals, lights, material, model),
    }
    for name, call in calls.items():
        engine._constants.cache_clear()  # packing warns, and the engine caches it per inputs: every call packs
        # numpy's floating-point errors as warnings, recorded: first the colours, then the noise
        with warnings.catch_warnings(record=True) as caught, np.errstate(all="warn", under="ignore"):
            warnings.simplefilter("always")
            try:
                results = call()
            except (TypeError, ValueError) as error:
                assert_names_an_argument(error)
                continue
        for colours in results:
            assert_valid_colours(colours, f"{name} {precision}")
        assert not caught, f"{name} {precision} warned: {sorted({_where(w) for w in caught})}"
