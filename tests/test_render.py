"""The preview renderer against hand-computed pixels.

Each expected pixel comes from an independent float64 computation in the test: the pixel's
ray from the camera parameters as written into the stage, a Moller-Trumbore ray/triangle
intersection, and the barycentric blend of the corner colours authored on the stage.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from warp_light import render as wl_render
from warp_light.cli import main as cli_main
from warp_light.usd.render_input import fan_triangles, read_render_input
from warp_light.usd.stage import UsdInputError

WIDTH, HEIGHT = 48, 40
BACKGROUND = (0.25, 0.5, 0.75)
CAMERA_Z = 5.0
FOCAL = 50.0
APERTURE = (20.0, 20.0)  # mm: tan(half angle) = 10 / 50 = 0.2 both ways


# ------------------------------------------------------------------------------------------
# Independent computations


def pixel_ray(row: int, column: int, width=WIDTH, height=HEIGHT, projection="perspective"):
    """The ray through a pixel centre of the test camera, by hand.

    The camera sits at (0, 0, CAMERA_Z) looking down -Z, square aperture: the window is
    enlarged horizontally to the image's aspect ("fit"), so its half height stays
    0.2 (perspective, at unit distance) or 1.0 world units (orthographic, tenths of the 20 mm).
    """
    half_height = 0.2 if projection == "perspective" else 1.0
    half_width = half_height * width / height
    x = -half_width + (column + 0.5) / width * 2 * half_width
    y = half_height - (row + 0.5) / height * 2 * half_height
    if projection == "perspective":
        return np.array([0.0, 0.0, CAMERA_Z]), np.array([x, y, -1.0])
    return np.array([x, y, CAMERA_Z]), np.array([0.0, 0.0, -1.0])


def intersect(origin, direction, a, b, c):
    """Moller-Trumbore: (t, weights of a, b, c) or None; float64."""
    edge1, edge2 = b - a, c - a
    p = np.cross(direction, edge2)
    determinant = edge1 @ p
    if abs(determinant) < 1e-12:
        return None
    s = origin - a
    u = (s @ p) / determinant
    q = np.cross(s, edge1)
    v = (direction @ q) / determinant
    t = (edge2 @ q) / determinant
    if u < 0 or v < 0 or u + v > 1 or t <= 0:
        return None
    return t, np.array([1 - u - v, u, v])


def expected_pixel(row, column, triangles, projection="perspective", **size):
    """The nearest hit among (corners (3, 3), colours (3, 3)) triangles; its blended colour, or None."""
    origin, direction = pixel_ray(row, column, projection=projection, **size)
    best = None
    for corners, colors in triangles:
        hit = intersect(origin, direction, *corners)
        if hit and (best is None or hit[0] < best[0]):
            best = (hit[0], hit[1] @ colors, hit[1])
    return best


# ------------------------------------------------------------------------------------------
# Test stages


def make_stage(points, counts, indices, colors=None, interpolation="vertex", projection="perspective",
               primvar="displayColor", camera=True) -> Usd.Stage:
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    mesh = UsdGeom.Mesh.Define(stage, "/Mesh")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(points, dtype=np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray(list(counts)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray(list(indices)))
    if colors is not None:
        color_primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(primvar, Sdf.ValueTypeNames.Color3fArray, interpolation)
        color_primvar.Set(Vt.Vec3fArray.FromNumpy(np.asarray(colors, dtype=np.float32)))
    if camera:
        cam = UsdGeom.Camera.Define(stage, "/Camera")
        cam.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, CAMERA_Z))
        cam.CreateProjectionAttr(projection)
        cam.CreateFocalLengthAttr(FOCAL)
        cam.CreateHorizontalApertureAttr(APERTURE[0])
        cam.CreateVerticalApertureAttr(APERTURE[1])
        cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 100.0))
    return stage


def render_stage(stage, width=WIDTH, height=HEIGHT, **options):
    scene = read_render_input(stage, **options)
    return wl_render.render(scene, width, height, background=BACKGROUND), scene


# A tilted, non-isoceles triangle (z varies, so a wrong interpolation space would show).
TRIANGLE = np.array([[-0.7, -0.5, 0.3], [0.8, -0.6, -0.4], [0.1, 0.7, 0.0]])
TRIANGLE_COLORS = np.array([[1.0, 0.0, 0.2], [0.1, 0.9, 0.0], [0.0, 0.3, 1.0]])


def covered_pixels(triangles, projection="perspective", width=WIDTH, height=HEIGHT, margin=0.02):
    """Pixels whose centre hits well inside a triangle (barycentric weights all above ``margin``)."""
    found = []
    for row in range(height):
        for column in range(width):
            hit = expected_pixel(row, column, triangles, projection, width=width, height=height)
            if hit is not None and hit[2].min() > margin:
                found.append((row, column, hit[1]))
    return found


# ------------------------------------------------------------------------------------------
# Tests


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_vertex_colours_are_interpolated_barycentrically(projection):
    stage = make_stage(TRIANGLE, [3], [0, 1, 2], TRIANGLE_COLORS, "vertex", projection)
    image, _ = render_stage(stage)
    inside = covered_pixels([(TRIANGLE, TRIANGLE_COLORS)], projection)
    assert len(inside) > 100
    for row, column, expected in inside:
        np.testing.assert_allclose(image[row, column], expected, atol=2e-5, err_msg=f"pixel {row},{column}")
    # A corner pixel misses the triangle: background.
    assert expected_pixel(0, 0, [(TRIANGLE, TRIANGLE_COLORS)], projection) is None
    np.testing.assert_allclose(image[0, 0], BACKGROUND, atol=1e-7)


def test_png_pixel_through_the_command_line(tmp_path):
    path = tmp_path / "triangle.usda"
    stage = make_stage(TRIANGLE, [3], [0, 1, 2], TRIANGLE_COLORS)
    stage.GetRootLayer().Export(str(path))  # keep ``stage`` alive while its layer is used
    output = tmp_path / "triangle.png"
    assert cli_main(["render", str(path), "-o", str(output), "--size", f"{WIDTH}x{HEIGHT}"]) == 0
    with Image.open(output) as png:
        assert png.size == (WIDTH, HEIGHT)
        pixels = np.asarray(png.convert("RGB"), dtype=float)
    row, column = 22, 25  # a pixel well inside the triangle
    hit = expected_pixel(row, column, [(TRIANGLE, TRIANGLE_COLORS)])
    assert hit is not None and hit[2].min() > 0.1
    assert np.all(np.abs(pixels[row, column] - np.round(hit[1] * 255)) <= 1)


def test_polygons_are_fans_and_face_varying_colours_are_per_corner():
    # Two quads sharing an edge (points 1 and 4); each face corner gets its own colour.
    points = np.array([[-1.0, -0.6, 0.0], [0.0, -0.6, 0.2], [0.0, 0.6, 0.2], [-1.0, 0.6, 0.0],
                       [1.0, -0.6, -0.3], [1.0, 0.6, -0.3]])
    indices = [0, 1, 2, 3, 1, 4, 5, 2]
    corner_colors = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0],
                              [0, 1, 1], [1, 0, 1], [0.5, 0.5, 0.5], [0.2, 0.8, 0.4]], dtype=float)
    stage = make_stage(points, [4, 4], indices, corner_colors, "faceVarying")
    image, scene = render_stage(stage)
    # Fans (0, 1, 2), (0, 2, 3) of each face, corner colours by face-vertex index.
    fan = [(0, 1, 2), (0, 2, 3), (4, 5, 6), (4, 6, 7)]
    triangles = [(points[[indices[k] for k in corners]], corner_colors[list(corners)]) for corners in fan]
    np.testing.assert_array_equal(scene.triangle_corners, fan)
    inside = covered_pixels(triangles)
    assert len(inside) > 200
    for row, column, expected in inside:
        np.testing.assert_allclose(image[row, column], expected, atol=2e-5, err_msg=f"pixel {row},{column}")
    # The shared edge has different colours on either side: faceVarying is not averaged.
    left = expected_pixel(20, 23, triangles)
    right = expected_pixel(20, 25, triangles)
    assert left is not None and right is not None and not np.allclose(left[1], right[1], atol=0.05)


def test_uniform_and_constant_colours():
    points = np.array([[-1.0, -0.6, 0.0], [0.0, -0.6, 0.0], [0.0, 0.6, 0.0], [-1.0, 0.6, 0.0],
                       [1.0, -0.6, 0.0], [1.0, 0.6, 0.0]])
    indices = [0, 1, 2, 3, 1, 4, 5, 2]
    face_colors = np.array([[0.9, 0.2, 0.1], [0.1, 0.3, 0.8]])
    image, _ = render_stage(make_stage(points, [4, 4], indices, face_colors, "uniform"))
    faces = [(points[[0, 1, 2]], np.tile(face_colors[0], (3, 1))), (points[[0, 2, 3]], np.tile(face_colors[0], (3, 1))),
             (points[[1, 4, 5]], np.tile(face_colors[1], (3, 1))), (points[[1, 5, 2]], np.tile(face_colors[1], (3, 1)))]
    inside = covered_pixels(faces, margin=0.0)
    assert len(inside) > 200
    for row, column, expected in inside:
        np.testing.assert_allclose(image[row, column], expected, atol=2e-6)

    image, _ = render_stage(make_stage(points, [4, 4], indices, [[0.3, 0.6, 0.9]], "constant"))
    for row, column, _ in inside:
        np.testing.assert_allclose(image[row, column], [0.3, 0.6, 0.9], atol=2e-6)


def test_indexed_colour_primvar_is_flattened():
    stage = make_stage(TRIANGLE, [3], [0, 1, 2], None)
    primvar = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Mesh")).CreatePrimvar(
        "displayColor", Sdf.ValueTypeNames.Color3fArray, UsdGeom.Tokens.vertex)
    primvar.Set(Vt.Vec3fArray.FromNumpy(TRIANGLE_COLORS[::-1].astype(np.float32)))
    primvar.SetIndices(Vt.IntArray([2, 1, 0]))  # reversed values, reversed indices: the authored colours
    image, _ = render_stage(stage)
    row, column, expected = covered_pixels([(TRIANGLE, TRIANGLE_COLORS)])[50]
    np.testing.assert_allclose(image[row, column], expected, atol=2e-5)


def test_named_primvar_and_missing_primvar_warning():
    stage = make_stage(TRIANGLE, [3], [0, 1, 2], TRIANGLE_COLORS, primvar="litColor")
    image, scene = render_stage(stage, primvar="litColor")
    row, column, expected = covered_pixels([(TRIANGLE, TRIANGLE_COLORS)])[10]
    np.testing.assert_allclose(image[row, column], expected, atol=2e-5)
    image, scene = render_stage(stage)  # displayColor is not there: grey, and a warning naming the mesh
    np.testing.assert_allclose(image[row, column], [0.5, 0.5, 0.5], atol=1e-6)
    assert any("/Mesh" in warning and "displayColor" in warning for warning in scene.warnings)


def test_wrong_sized_primvar_is_an_error_naming_prim_and_attribute(tmp_path, capsys):
    stage = make_stage(TRIANGLE, [3], [0, 1, 2], TRIANGLE_COLORS[:2], "vertex")
    with pytest.raises(UsdInputError, match=r"/Mesh\.primvars:displayColor.*2 values.*needs 3"):
        read_render_input(stage)
    path = tmp_path / "bad.usda"
    stage.GetRootLayer().Export(str(path))
    output = tmp_path / "bad.png"
    assert cli_main(["render", str(path), "-o", str(output)]) == 2
    assert not output.exists()
    assert "primvars:displayColor" in capsys.readouterr().err


def test_without_a_camera_the_view_frames_the_stage():
    image, scene = render_stage(make_stage(TRIANGLE, [3], [0, 1, 2], TRIANGLE_COLORS, camera=False), 32, 32)
    assert scene.camera.path is None
    hit = ~np.all(np.isclose(image, BACKGROUND, atol=1e-6), axis=2)
    rows, columns = np.nonzero(hit)
    # The whole triangle is in view (no hit pixel on the border) and fills a fair part of it.
    assert hit.sum() > 0.1 * hit.size
    assert rows.min() > 0 and columns.min() > 0 and rows.max() < 31 and columns.max() < 31


def test_far_from_the_origin_keeps_precision():
    offset = np.array([1.0e5, -2.0e5, 0.0])
    stage = make_stage(TRIANGLE + offset, [3], [0, 1, 2], TRIANGLE_COLORS)
    camera = UsdGeom.Xformable(stage.GetPrimAtPath("/Camera"))
    camera.GetOrderedXformOps()[0].Set(Gf.Vec3d(*(offset + [0.0, 0.0, CAMERA_Z])))
    image, _ = render_stage(stage)
    # The stage holds float32 points (a spacing of 1/64 at 2e5): expect what is stored, rebased in float64.
    stored = np.array(UsdGeom.Mesh(stage.GetPrimAtPath("/Mesh")).GetPointsAttr().Get(), dtype=np.float64) - offset
    inside = covered_pixels([(stored, TRIANGLE_COLORS)], margin=0.05)
    assert len(inside) > 100
    for row, column, expected in inside:
        np.testing.assert_allclose(image[row, column], expected, atol=1e-4)


def test_fan_triangles():
    np.testing.assert_array_equal(fan_triangles(np.array([3, 5, 2, 4])),
                                  [[0, 1, 2], [3, 4, 5], [3, 5, 6], [3, 6, 7], [10, 11, 12], [10, 12, 13]])


def test_compare_identical_images_gives_zero_difference():
    image = np.random.default_rng(1).random((20, 30, 3)).astype(np.float32)
    result = wl_render.compare(image, image.copy())
    assert result.max_difference == 0.0
    assert not result.difference.any()
    sheet = np.asarray(result.image, dtype=float)
    # The third panel (the difference) is black: the sheet's cells are 30 wide, padding 8.
    panel = sheet[8:28, 8 + 2 * (30 + 8):8 + 2 * (30 + 8) + 30]
    assert panel.shape == (20, 30, 3) and not panel.any()


def test_compare_amplifies_the_difference():
    first = np.full((10, 10, 3), 0.5, dtype=np.float32)
    second = first.copy()
    second[2, 3] = [0.5, 0.51, 0.5]
    result = wl_render.compare(first, second)
    assert result.max_difference == pytest.approx(0.01, abs=1e-6)
    assert result.gain == pytest.approx(100.0, rel=1e-4)
    panel = np.asarray(result.image, dtype=float)[8:18, 8 + 2 * 18:8 + 2 * 18 + 10]
    assert panel[2, 3].tolist() == [0.0, 255.0, 0.0] and panel.sum() == 255.0
    with pytest.raises(ValueError, match="differ in size"):
        wl_render.compare(first, np.zeros((10, 11, 3)))


def test_contact_sheet_grid_and_captions():
    tiles = [(np.full((16, 24, 3), value, dtype=np.float32), f"image {index}") for index, value in enumerate((0.0, 0.5, 1.0))]
    sheet = wl_render.contact_sheet(tiles, columns=2, caption_height=20, padding=4)
    assert sheet.size == (4 + 2 * (24 + 4), 4 + 2 * (16 + 20 + 4))
    pixels = np.asarray(sheet, dtype=float)
    assert pixels[4:20, 4:28].max() == 0.0  # the black tile in the first cell
    assert np.all(pixels[4:20, 32:56] == 128.0)  # the grey tile in the second
    caption = pixels[20:40, 4:28]
    assert caption.min() < 128.0  # dark text drawn on the white caption strip


def test_cast_rays_rejects_bad_input():
    points = np.eye(3)
    with pytest.raises(ValueError, match="triangles"):
        wl_render.cast_rays(points, [[0, 1, 3]], np.zeros((1, 3, 3)), np.zeros((1, 3)), np.ones((1, 3)))
    with pytest.raises(ValueError, match="origins"):
        wl_render.cast_rays(points, [[0, 1, 2]], np.zeros((1, 3, 3)), np.full((1, 3), math.nan), np.ones((1, 3)))


def test_cli_contact_sheet_and_compare(tmp_path, capsys):
    paths = []
    for index, colors in enumerate((TRIANGLE_COLORS, TRIANGLE_COLORS[::-1])):
        stage = make_stage(TRIANGLE, [3], [0, 1, 2], colors)
        paths.append(tmp_path / f"t{index}.usda")
        stage.GetRootLayer().Export(str(paths[-1]))
    sheet = tmp_path / "sheet.png"
    assert cli_main(["render", *map(str, paths), "--contact-sheet", "--size", "40x30", "-o", str(sheet)]) == 0
    with Image.open(sheet) as png:
        assert png.size == (8 + 2 * (40 + 8), 8 + 1 * (30 + 28 + 8))
    same = tmp_path / "same.png"
    assert cli_main(["render", "--compare", str(paths[0]), str(paths[0]), "--size", "40x30", "-o", str(same)]) == 0
    assert "max difference 0," in capsys.readouterr().out
    with Image.open(same) as png:
        panel = np.asarray(png.convert("RGB"))[8:38, 8 + 2 * 48:8 + 2 * 48 + 40]
    assert not panel.any()
    different = tmp_path / "different.png"
    assert cli_main(["render", "--compare", *map(str, paths), "--size", "40x30", "-o", str(different)]) == 0
    assert "max difference 0," not in capsys.readouterr().out


def _imported_modules(path) -> set[str]:
    import ast

    tree = ast.parse(open(path).read())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_the_usd_reader_and_the_ray_caster_stay_apart():
    """render_input.py never imports warp, render.py never imports pxr (the architecture's rule)."""
    import warp_light.render
    import warp_light.usd.render_input

    assert "warp" not in _imported_modules(warp_light.usd.render_input.__file__)
    assert "pxr" not in _imported_modules(warp_light.render.__file__)
