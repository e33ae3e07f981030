"""Non-finite input: a clear error naming what is wrong, never a silent NaN colour.

Array API: ValueError naming the array and its first bad row (engine), or the parameter
(model.py validates Light, Material and LightModel at construction). USD: UsdInputError (a
ValueError) naming the prim and the attribute; the command prints it on one line and exits
with status 2 without writing anything. Finite but extreme values (colours of 1e300,
positions beyond what a precision holds) are defined results or clear errors too.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Gf, Sdf

import warp_light as wl
from hard_case_support import PRECISIONS, TOLERANCE, add_light, add_mesh, add_xform, assert_close, bind_gl_material, engine_shade, assert_valid_colours, new_stage
from warp_light.cli import EXIT_BAD_INPUT, main

NAN, INF = math.nan, math.inf
POSITIONS = np.zeros((3, 3))
NORMALS = np.tile([0.0, 0.0, 1.0], (3, 1))


@pytest.mark.parametrize("value", [NAN, INF, -INF], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("array", ["positions", "normals", "vertex_color"])
@pytest.mark.parametrize("precision", PRECISIONS)
def test_non_finite_arrays_are_named_with_their_row(precision, array, value):
    arrays = {"positions": POSITIONS.copy(), "normals": NORMALS.copy(), "vertex_color": np.full((3, 3), 0.5)}
    arrays[array][2, 1] = value
    with pytest.raises(ValueError, match=rf"^{array}\[2\] is not finite"):
        wl.shade(arrays["positions"], arrays["normals"], [wl.Light()], precision=precision,
                 vertex_color=arrays["vertex_color"])


@pytest.mark.parametrize("dtype", [np.float16, np.float32])
def test_non_finite_narrow_input_dtypes(dtype):
    positions = POSITIONS.astype(dtype)
    positions[1, 0] = INF
    with pytest.raises(ValueError, match=r"^positions\[1\] is not finite"):
        wl.shade(positions, NORMALS.astype(dtype), [wl.Light()])


@pytest.mark.parametrize(
    "build, named",
    [
        (lambda: wl.Light(position=(0.0, NAN, 0.0, 1.0)), "Light.position"),
        (lambda: wl.Light(diffuse=(INF, 0.0, 0.0)), "Light.diffuse"),
        (lambda: wl.Light(ambient=(0.0, NAN, 0.0, 1.0)), "Light.ambient"),
        (lambda: wl.Light(specular=(0.0, 0.0, -INF)), "Light.specular"),
        (lambda: wl.Light(spot_direction=(NAN, 0.0, -1.0), spot_cutoff=30.0), "Light.spot_direction"),
        (lambda: wl.Light(spot_exponent=INF), "Light.spot_exponent"),
        (lambda: wl.Light(spot_cutoff=NAN), "Light.spot_cutoff"),
        (lambda: wl.Light(attenuation=(1.0, INF, 0.0)), "Light.attenuation"),
        (lambda: wl.Material(diffuse=(NAN, 0.0, 0.0)), "Material.diffuse"),
        (lambda: wl.Material(emission=(0.0, INF, 0.0)), "Material.emission"),
        (lambda: wl.Material(shininess=NAN), "Material.shininess"),
        (lambda: wl.LightModel(ambient=(INF, 0.0, 0.0)), "LightModel.ambient"),
        (lambda: wl.LightModel(viewer_position=(0.0, NAN, 0.0)), "LightModel.viewer_position"),
        (lambda: wl.LightModel(viewer_direction=(0.0, 0.0, INF)), "LightModel.viewer_direction"),
    ],
    ids=lambda item: item if isinstance(item, str) else "",
)
def test_non_finite_parameters_are_named(build, named):
    with pytest.raises(ValueError, match=rf"^{named} must be finite"):
        build()


@pytest.mark.parametrize("precision", PRECISIONS)
def test_extreme_finite_colours_saturate_without_nan(precision):
    """Products of 1e300 and -1e300 (-Inf in float32; with a +Inf beside it, NaN): defined and
    finite. Colour products are formed in float64 and clipped to +-2^64 when packed: red (a huge
    negative ambient) and green (a huge negative diffuse) clamp to 0, blue is 0.5 (1 + cos 45)."""
    light = wl.Light(diffuse=(1e300, 1e300, 1.0, 1.0), ambient=(1e300, 0.0, 0.0, 1.0))
    material = wl.Material(diffuse=(1e-300, -1e300, 0.5, 1.0), ambient=(-1e300, 0.0, 0.0, 1.0))
    colours = engine_shade(POSITIONS, NORMALS, [light, light.replace(position=(0.0, 1.0, 1.0, 0.0))], material,
                           precision=precision)
    assert_valid_colours(colours, precision)
    reference = wl.shade_reference(POSITIONS, NORMALS, [light, light.replace(position=(0.0, 1.0, 1.0, 0.0))], material).color
    assert_valid_colours(reference, "reference")
    expected = [(0.0, 0.0, 0.5 * (1.0 + math.sqrt(0.5)), 1.0)] * 3
    assert_close(reference, expected, 1e-12, "reference")
    assert_close(colours, expected, TOLERANCE[precision], precision)


@pytest.mark.parametrize("precision", ["fp32", "fp64"])
def test_positions_beyond_a_precision_are_an_error_naming_it(precision):
    extent = {"fp32": 1e39, "fp64": 1e151}[precision]  # kernels.coordinate_limit: 1e38, 1e150
    with pytest.raises(ValueError, match=rf"positions extend .* precision '{precision}'"):
        wl.shade([[0.0, 0.0, 0.0], [2.0 * extent, 0.0, 0.0]], NORMALS[:2], [wl.Light()], precision=precision)


# --------------------------------------------------------------------------------------
# USD: UsdInputError naming the prim and attribute; the command: one line, exit status 2


def quad_stage():
    stage = new_stage()
    add_xform(stage, "/World")
    points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]
    mesh = add_mesh(stage, "/World/Quad", points, [4], [0, 1, 2, 3], normals=[[0.0, 0.0, 1.0]] * 4)
    light = add_light(stage, "/World/Light", translate=(0.5, 0.5, 2.0))
    return stage, mesh, light


def _break_points(stage, mesh, light):
    mesh.GetAttribute("points").Set([Gf.Vec3f(0, 0, 0), Gf.Vec3f(1, 0, 0), Gf.Vec3f(1, NAN, 0), Gf.Vec3f(0, 1, 0)])


def _break_normals(stage, mesh, light):
    mesh.GetAttribute("normals").Set([Gf.Vec3f(0, 0, 1)] * 3 + [Gf.Vec3f(0, 0, INF)])


def _break_mesh_transform(stage, mesh, light):
    mesh.CreateAttribute("xformOp:translate", Sdf.ValueTypeNames.Double3).Set(Gf.Vec3d(0.0, NAN, 0.0))
    mesh.CreateAttribute("xformOpOrder", Sdf.ValueTypeNames.TokenArray).Set(["xformOp:translate"])


def _break_parent_transform(stage, mesh, light):
    parent = stage.GetPrimAtPath("/World")
    parent.CreateAttribute("xformOp:scale", Sdf.ValueTypeNames.Double3).Set(Gf.Vec3d(1.0, INF, 1.0))
    parent.CreateAttribute("xformOpOrder", Sdf.ValueTypeNames.TokenArray).Set(["xformOp:scale"])


def _break_light_transform(stage, mesh, light):
    light.GetAttribute("xformOp:translate").Set(Gf.Vec3d(0.5, INF, 2.0))


def _break_intensity(stage, mesh, light):
    light.GetAttribute("inputs:intensity").Set(NAN)


def _break_color(stage, mesh, light):
    light.GetAttribute("inputs:color").Set(Gf.Vec3f(1.0, INF, 1.0))


def _break_attenuation(stage, mesh, light):
    light.CreateAttribute("gl:attenuation", Sdf.ValueTypeNames.Float3, custom=True).Set(Gf.Vec3f(1.0, NAN, 0.0))


def _break_display_color(stage, mesh, light):
    mesh.CreateAttribute("primvars:displayColor", Sdf.ValueTypeNames.Color3fArray).Set([Gf.Vec3f(NAN, 0.5, 0.5)])


def _break_material(stage, mesh, light):
    bind_gl_material(stage, mesh, wl.Material())
    stage.GetPrimAtPath("/World/Quad_Material").GetAttribute("gl:diffuse").Set(Gf.Vec3f(NAN, 0.0, 0.0))


def _break_shininess(stage, mesh, light):
    bind_gl_material(stage, mesh, wl.Material())
    stage.GetPrimAtPath("/World/Quad_Material").GetAttribute("gl:shininess").Set(INF)


BREAKS = {
    "points": (_break_points, "/World/Quad", "points"),
    "normals": (_break_normals, "/World/Quad", "normals"),
    "mesh-transform": (_break_mesh_transform, "/World/Quad", "xformOp"),
    "parent-transform": (_break_parent_transform, "/World/", "xformOp"),  # the light under it is read first
    "light-transform": (_break_light_transform, "/World/Light", None),
    "light-intensity": (_break_intensity, "/World/Light", "intensity"),
    "light-color": (_break_color, "/World/Light", "color"),
    "light-attenuation": (_break_attenuation, "/World/Light", "gl:attenuation"),
    "display-color": (_break_display_color, "/World/Quad", "displayColor"),
    "material-diffuse": (_break_material, "/World/Quad_Material", "gl:diffuse"),
    "material-shininess": (_break_shininess, "/World/Quad_Material", "gl:shininess"),
}


@pytest.mark.parametrize("case", BREAKS)
def test_usd_non_finite_values_are_an_error_naming_prim_and_attribute(case):
    breaker, prim, attribute = BREAKS[case]
    stage, mesh, light = quad_stage()
    breaker(stage, mesh, light)
    with pytest.raises(ValueError) as raised:
        wl.shade_stage(stage, warn=lambda message: None)
    message = str(raised.value)
    assert prim in message, message
    if attribute is not None:
        assert attribute in message, message
    assert "\n" not in message.strip()


@pytest.mark.parametrize("case", ["points", "light-intensity", "parent-transform"])
def test_cli_non_finite_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, case):
    stage, mesh, light = quad_stage()
    BREAKS[case][0](stage, mesh, light)
    source = tmp_path / "bad.usda"
    stage.GetRootLayer().Export(str(source))
    output = tmp_path / "out.usda"
    assert main(["shade", str(source), "-o", str(output)]) == EXIT_BAD_INPUT
    error_lines = capsys.readouterr().err.strip().splitlines()
    assert len(error_lines) == 1 and error_lines[0].startswith("warp-light: error:"), error_lines
    assert BREAKS[case][1] in error_lines[0]
    assert not output.exists()


def test_cli_mesh_beyond_fp32_exits_2_with_one_line(tmp_path, capsys):
    """A finite mesh too wide for fp32 (points at 3e19): one line naming the precision to use,
    exit status 2, nothing written. (The engine's message does not name the mesh prim yet.)"""
    stage = new_stage()
    add_mesh(stage, "/Wide", [[0.0, 0.0, 0.0], [3e19, 0.0, 0.0], [0.0, 3e19, 0.0]], [3], [0, 1, 2])
    add_light(stage, "/Light")
    source = tmp_path / "wide.usda"
    stage.GetRootLayer().Export(str(source))
    output = tmp_path / "out.usda"
    assert main(["shade", str(source), "-o", str(output), "--precision", "fp32"]) == EXIT_BAD_INPUT
    error_lines = capsys.readouterr().err.strip().splitlines()
    assert len(error_lines) == 1 and "use precision='fp64'" in error_lines[0], error_lines
    assert not output.exists()
    assert main(["shade", str(source), "-o", str(output), "--precision", "fp64"]) == 0


@pytest.mark.parametrize("precision", PRECISIONS)
def test_extreme_vertex_colours_saturate_without_nan(precision):
    """Vertex colours of +-1e300 (beyond float32 and half): clipped before narrowing, finite."""
    vertex_color = np.array([[1e300, -1e300, 0.5]] * 2)
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    colours = engine_shade(np.zeros((2, 3)), normals, [wl.Light()], precision=precision, vertex_color=vertex_color)
    assert_valid_colours(colours, precision)
    assert_close(colours, [(1.0, 0.0, 0.6, 1.0), (1.0, 0.0, 0.1, 1.0)], TOLERANCE[precision], precision)
