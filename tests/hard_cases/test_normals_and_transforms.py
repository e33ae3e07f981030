"""Hard cases of normals and transforms: zero, denormal and unnormalized normals; degenerate
triangles; non-uniform, mirroring and singular transforms of meshes and lights.

The rules (reference.py, usd/stage.py, docs/usd-to-gl.md; docs/hard-cases.md restates them):

* A normal whose squared length is below 2^-126 has no direction: the vertex gets emission and
  ambient only (zero normals, float32/float64 denormals, |n| < 1.08e-19). Any longer normal is
  normalized, however long or short (GL_NORMALIZE), without overflow or underflow.
* USD faceted normals come from the face's area vector: a zero-area face has a zero normal.
  Smooth normals sum the area vectors of a point's faces: a point on zero-area faces only has
  a zero normal.
* Normals go to world space by sign(det) x cofactor(M) (= |det| M^-T): a non-uniform scale
  tilts them as the surface tilts; a mirror mirrors them with the surface (outward stays
  outward); a singular M keeps the normals of surfaces it does not collapse and zeroes the
  others (their points collapse onto a line or point).
* A DistantLight's direction (and a spot's axis) is its +Z (-Z) axis carried by M as a
  direction, normalized: a non-uniform scale tilts it, a mirror can flip it; a transform that
  collapses it is an error naming the prim; a positional light without a spot only needs M's
  translation, so a zero scale is accepted.
"""

from __future__ import annotations

import numpy as np
import pytest

import warp_light as wl
from hard_case_support import (
    PRECISIONS,
    USD_TOLERANCE,
    WHITE,
    add_light,
    add_mesh,
    add_xform,
    assert_close,
    check_case,
    new_stage,
    rgba,
    shade_usd,
)

EMISSIVE = wl.Material(emission=(0.1, 0.0, 0.0, 1.0), ambient=rgba(0.2), diffuse=rgba(0.8), specular=WHITE, shininess=10.0)
#: A directional light from +X+Z with ambient 0.25: a vertex without a normal gets
#: e + a_cm (a_cs + a_cli) = (0.1, 0, 0) + 0.2 x (0.2 + 0.25).
NO_NORMAL_VALUE = (0.1 + 0.09, 0.09, 0.09, 1.0)
LIGHT = wl.Light(position=(1.0, 0.0, 1.0, 0.0), ambient=rgba(0.25))


@pytest.mark.parametrize(
    "normal",
    [(0.0, 0.0, 0.0), (5e-324, 0.0, 0.0), (1e-40, -1e-40, 1e-40), (1e-20, 1e-20, 0.0), (1.0e-19, 0.0, 0.0)],
    ids=["zero", "double-denormal", "single-denormal", "1e-20", "1e-19"],
)
@pytest.mark.parametrize("precision", PRECISIONS)
def test_normals_without_direction_get_emission_and_ambient_only(precision, normal):
    check_case([[0.0, 0.0, 0.0]], [normal], [LIGHT], EMISSIVE, precision=precision, expected=[NO_NORMAL_VALUE])


@pytest.mark.parametrize("precision", PRECISIONS)
def test_float32_denormal_normals_as_input(precision):
    normals = np.array([[1e-40, 0.0, 0.0], [0.0, -3e-39, 1e-45]], dtype=np.float32)
    check_case(np.zeros((2, 3), dtype=np.float32), normals, [LIGHT], EMISSIVE, precision=precision,
               expected=[NO_NORMAL_VALUE] * 2)


@pytest.mark.parametrize(
    "scale", [2e-19, 1e-15, 1e-5, 1.0, 1e5, 1e30, 1e200, 1e300], ids=lambda s: f"x{s:g}"
)
@pytest.mark.parametrize("precision", PRECISIONS)
def test_unnormalized_normals_shade_as_their_direction(precision, scale):
    """GL_NORMALIZE: the same colours for n and for n scaled by anything that leaves it a
    direction (2e-19: squared 4e-38 >= 2^-126), without overflow at 1e300 (squares 1e600)."""
    directions = np.array([[1.0, 0.0, 1.0], [0.6, 0.8, 0.0], [-0.3, 0.1, 0.9], [0.0, 0.0, -1.0]])
    unit = directions / np.linalg.norm(directions, axis=1)[:, None]
    positions = np.zeros((4, 3))
    expected = wl.shade_reference(positions, unit, [LIGHT], EMISSIVE).color
    check_case(positions, directions * scale, [LIGHT], EMISSIVE, precision=precision, expected=expected)


# --------------------------------------------------------------------------------------
# Through USD: degenerate faces and authored zeros


@pytest.mark.parametrize("precision", PRECISIONS)
def test_usd_zero_area_faces_have_no_normal(precision):
    """Faceted normals: a triangle with a repeated point and one with collinear points have zero
    area vectors, so their corners get emission and ambient only; the good triangle is lit."""
    stage = new_stage(ambient=(0.2, 0.2, 0.2))
    points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0]]
    add_mesh(stage, "/Mesh", points, [3, 3, 3], [0, 1, 2, 1, 1, 2, 0, 3, 4], material=EMISSIVE)
    add_light(stage, "/Sun", "DistantLight", ambient=(0.25, 0.25, 0.25), rotate_xyz=(0.0, 45.0, 0.0))
    colours, _, interpolation = shade_usd(stage, "/Mesh", precision)
    assert interpolation == "faceVarying"
    assert_close(colours[3:], NO_NORMAL_VALUE[:3], USD_TOLERANCE[precision], "degenerate faces")
    light = wl.Light(position=(np.sin(np.radians(45.0)), 0.0, np.cos(np.radians(45.0)), 0.0), ambient=rgba(0.25))
    expected = wl.shade_reference(np.array(points)[[0, 1, 2]], [[0.0, 0.0, 1.0]] * 3, [light], EMISSIVE).color
    assert_close(colours[:3], expected[:, :3], USD_TOLERANCE[precision], "the good triangle")
    assert expected[0, 1] > NO_NORMAL_VALUE[1] + 0.1  # lit: the comparison above is not vacuous


@pytest.mark.parametrize("precision", PRECISIONS)
def test_usd_smooth_normals_of_points_on_degenerate_faces_only(precision):
    """Smooth (subdivided) mesh: points 3 and 4 belong only to a zero-area face: zero normals."""
    stage = new_stage(ambient=(0.2, 0.2, 0.2))
    points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0]]
    mesh = add_mesh(stage, "/Mesh", points, [3, 3], [0, 1, 2, 0, 3, 4], material=EMISSIVE)
    mesh.GetAttribute("subdivisionScheme").Set("catmullClark")
    add_light(stage, "/Sun", "DistantLight", ambient=(0.25, 0.25, 0.25))
    colours, _, interpolation = shade_usd(stage, "/Mesh", precision)
    assert interpolation == "vertex"
    assert_close(colours[3:], NO_NORMAL_VALUE[:3], USD_TOLERANCE[precision], "points of the degenerate face")
    expected = wl.shade_reference(points[:3], [[0.0, 0.0, 1.0]] * 3, [wl.Light(ambient=rgba(0.25))], EMISSIVE).color
    assert_close(colours[:3], expected[:, :3], USD_TOLERANCE[precision], "points of the good face")


@pytest.mark.parametrize("precision", PRECISIONS)
def test_usd_authored_zero_and_denormal_normals(precision):
    stage = new_stage(ambient=(0.2, 0.2, 0.2))
    points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]
    normals = [[0.0, 0.0, 0.0], [1e-40, 0.0, 0.0], [0.0, 0.0, 1e-30], [0.0, 0.0, 1e-15]]
    add_mesh(stage, "/Quad", points, [4], [0, 1, 2, 3], normals=normals, material=EMISSIVE)
    add_light(stage, "/Sun", "DistantLight", ambient=(0.25, 0.25, 0.25))
    colours, _, _ = shade_usd(stage, "/Quad", precision)
    assert_close(colours[:3], NO_NORMAL_VALUE[:3], USD_TOLERANCE[precision], "zero, denormal and 1e-30 normals")
    expected = wl.shade_reference([points[3]], [[0.0, 0.0, 1.0]], [wl.Light(ambient=rgba(0.25))], EMISSIVE).color
    assert_close(colours[3], expected[0, :3], USD_TOLERANCE[precision], "a 1e-15 normal is a direction")


# --------------------------------------------------------------------------------------
# Through USD: transforms of meshes

#: A quad in the local XY plane (normal +Z) and one in the XZ plane (normal -Y by its winding).
QUAD_XY = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]
QUAD_XZ = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 1.0], [0.0, 0.0, 1.0]]
OBLIQUE_LIGHT = dict(kind="DistantLight", ambient=(0.25, 0.25, 0.25), rotate_xyz=(-30.0, 20.0, 0.0))


def oblique_light() -> wl.Light:
    """OBLIQUE_LIGHT's GL light: +Z rotated by X (-30 degrees) then Y (20): rotateXYZ = Rx then Ry."""
    ax, ay = np.radians(-30.0), np.radians(20.0)
    z_after_x = np.array([0.0, -np.sin(ax), np.cos(ax)])  # row-vector (0, 0, 1) @ Rx
    rotate_y = np.array([[np.cos(ay), 0.0, -np.sin(ay)], [0.0, 1.0, 0.0], [np.sin(ay), 0.0, np.cos(ay)]])
    return wl.Light(position=tuple(z_after_x @ rotate_y) + (0.0,), ambient=rgba(0.25))


def quad_stage(points, normals=None, **transform):
    stage = new_stage(ambient=(0.2, 0.2, 0.2))
    add_mesh(stage, "/Quad", points, [4], [0, 1, 2, 3], normals=normals, material=EMISSIVE, **transform)
    kind = OBLIQUE_LIGHT["kind"]
    add_light(stage, "/Sun", kind, ambient=OBLIQUE_LIGHT["ambient"], rotate_xyz=OBLIQUE_LIGHT["rotate_xyz"])
    return stage


@pytest.mark.parametrize(
    "scale, authored",
    [((2.0, 0.5, 3.0), True), ((2.0, 0.5, 3.0), False), ((-1.0, 1.0, 1.0), True), ((-1.0, 1.0, 1.0), False),
     ((1.0, -2.0, 0.5), False)],
    ids=["non-uniform-authored", "non-uniform-faceted", "mirror-authored", "mirror-faceted", "mirror-non-uniform"],
)
@pytest.mark.parametrize("precision", PRECISIONS)
def test_usd_non_uniform_and_mirroring_mesh_transforms(precision, scale, authored):
    """A tilted quad (normal (1, 1, 1)/sqrt 3 before the transform) under scale S: points x S,
    the normal ~ n / S (inverse transpose), the same for authored and faceted normals (a mirror
    reverses the winding and flips the cofactor's sign: outward stays outward)."""
    local = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.5, 0.5], [0.5, 0.0, 0.5]])  # in the plane x + y + z = 1
    normal = np.array([1.0, 1.0, 1.0]) / np.sqrt(3.0)
    stage = quad_stage(local, normals=[normal] * 4 if authored else None, scale=scale)
    colours, _, _ = shade_usd(stage, "/Quad", precision)
    world_points = local * np.asarray(scale)
    world_normal = normal / np.asarray(scale)
    expected = wl.shade_reference(world_points, [world_normal] * 4, [oblique_light()], EMISSIVE).color
    assert_close(colours, expected[:, :3], USD_TOLERANCE[precision], f"scale {scale}")
    assert expected[:, 1].max() > NO_NORMAL_VALUE[1] + 0.05  # lit: not vacuous


@pytest.mark.parametrize("precision", PRECISIONS)
def test_usd_singular_mesh_transform(precision):
    """Scale (1, 1, 0): the XY quad (normal +Z) stays a quad and keeps its normal; the XZ quad
    collapses onto a segment and gets no normal: emission and ambient only."""
    for points, normal in ((QUAD_XY, (0.0, 0.0, 1.0)), (QUAD_XZ, None)):
        stage = quad_stage(points, scale=(1.0, 1.0, 0.0))
        colours, _, _ = shade_usd(stage, "/Quad", precision)
        if normal is None:
            assert_close(colours, NO_NORMAL_VALUE[:3], USD_TOLERANCE[precision], "collapsed quad")
        else:
            world = np.asarray(points) * [1.0, 1.0, 0.0]
            expected = wl.shade_reference(world, [normal] * 4, [oblique_light()], EMISSIVE).color
            assert_close(colours, expected[:, :3], USD_TOLERANCE[precision], "flattened XY quad")
    stage = quad_stage(QUAD_XY, scale=(0.0, 0.0, 0.0))  # everything at one point
    colours, _, _ = shade_usd(stage, "/Quad", precision)
    assert_close(colours, NO_NORMAL_VALUE[:3], USD_TOLERANCE[precision], "zero scale")


# --------------------------------------------------------------------------------------
# Through USD: transforms of lights


@pytest.mark.parametrize("precision", PRECISIONS)
def test_usd_distant_light_under_a_non_uniform_parent_scale(precision):
    """Parent scale (1, 2, 1), light rotated -45 degrees about X: +Z -> (0, sin 45, cos 45) ->
    (0, 2 sin 45, cos 45): the direction towards the light is (0, 2, 1)/sqrt 5 (a direction, not
    a normal: the non-uniform scale tilts it towards +Y)."""
    matte = EMISSIVE.replace(specular=(0.0, 0.0, 0.0, 1.0))  # diffuse only: a hand value below
    stage = new_stage(ambient=(0.2, 0.2, 0.2))
    add_mesh(stage, "/Quad", QUAD_XY, [4], [0, 1, 2, 3], normals=[[0.0, 0.6, 0.8]] * 4, material=matte)
    add_xform(stage, "/Rig", scale=(1.0, 2.0, 1.0))
    add_light(stage, "/Rig/Sun", "DistantLight", ambient=(0.25, 0.25, 0.25), rotate_xyz=(-45.0, 0.0, 0.0))
    colours, _, _ = shade_usd(stage, "/Quad", precision)
    light = wl.Light(position=(0.0, 2.0, 1.0, 0.0), ambient=rgba(0.25))
    expected = wl.shade_reference(QUAD_XY, [[0.0, 0.6, 0.8]] * 4, [light], matte).color
    assert_close(expected[0, 1], 0.09 + 0.8 * (1.2 + 0.8) / np.sqrt(5.0), 1e-12, "hand value of n.VP")
    assert_close(colours, expected[:, :3], USD_TOLERANCE[precision], "non-uniformly scaled DistantLight")


@pytest.mark.parametrize("precision", PRECISIONS)
def test_usd_sphere_light_with_zero_scale_is_accepted(precision):
    stage = new_stage(ambient=(0.2, 0.2, 0.2))
    add_mesh(stage, "/Quad", QUAD_XY, [4], [0, 1, 2, 3], normals=[[0.0, 0.0, 1.0]] * 4, material=EMISSIVE)
    add_light(stage, "/Bulb", "SphereLight", ambient=(0.25, 0.25, 0.25), translate=(0.5, 0.5, 2.0), scale=(0.0, 0.0, 0.0))
    colours, _, _ = shade_usd(stage, "/Quad", precision)
    light = wl.Light(position=(0.5, 0.5, 2.0, 1.0), ambient=rgba(0.25))
    expected = wl.shade_reference(QUAD_XY, [[0.0, 0.0, 1.0]] * 4, [light], EMISSIVE).color
    assert_close(colours, expected[:, :3], USD_TOLERANCE[precision], "zero-scale SphereLight")


@pytest.mark.parametrize(
    "kind, shaping", [("DistantLight", False), ("SphereLight", True), ("DiskLight", False)],
    ids=["distant", "spot", "disk"],
)
def test_usd_lights_whose_axis_collapses_are_an_error_naming_the_prim(kind, shaping):
    """A DistantLight needs its +Z axis, a spot (ShapingAPI, or a DiskLight's built-in 90-degree
    cone) its -Z axis: a scale that collapses it is a UsdInputError naming the light."""
    stage = new_stage()
    add_mesh(stage, "/Quad", QUAD_XY, [4], [0, 1, 2, 3], normals=[[0.0, 0.0, 1.0]] * 4)
    add_light(stage, "/Bad_light", kind, cone_angle=45.0 if shaping else None, scale=(1.0, 1.0, 0.0))
    with pytest.raises(wl.UsdInputError, match="/Bad_light"):
        wl.shade_stage(stage, warn=lambda message: None)


@pytest.mark.parametrize("scale", [1e-15, 1.0, 1e200, 1e300], ids=lambda s: f"x{s:g}")
@pytest.mark.parametrize("precision", PRECISIONS)
def test_unnormalized_light_spot_and_viewer_directions(precision, scale):
    """A directional light's direction, a spot axis and the infinite viewer's direction of any
    length are directions (their squares overflow at 1e300). **Fixed**: the host-side unit
    vectors (kernels._unit, LightModel) squared the components: a direction of 1e200 or more
    became 0 (the light went dark, the viewer had no direction)."""
    positions = np.array([[3.0, 0.0, 0.0], [0.0, 3.0, 0.0], [1.0, 1.0, -2.0]])
    normals = np.array([[1.0, 0.3, 0.2], [0.2, 1.0, 0.3], [0.3, 0.2, -1.0]])
    lights = [
        wl.Light(position=(1.0 * scale, 1.0 * scale, 0.0, 0.0), specular=WHITE),
        wl.Light(position=(0.0, 0.0, 0.0, 1.0), spot_cutoff=70.0, spot_exponent=2.0,
                 spot_direction=(1.0 * scale, 1.0 * scale, -0.5 * scale), diffuse=rgba(0.5)),
    ]
    model = wl.LightModel(viewer_direction=(0.2 * scale, 0.1 * scale, 1.0 * scale))
    unit_lights = [
        lights[0].replace(position=(1.0, 1.0, 0.0, 0.0)),
        lights[1].replace(spot_direction=(1.0, 1.0, -0.5)),
    ]
    expected = wl.shade_reference(positions, normals, unit_lights, EMISSIVE, wl.LightModel(viewer_direction=(0.2, 0.1, 1.0))).color
    check_case(positions, normals, lights, EMISSIVE, model, precision=precision, expected=expected)
