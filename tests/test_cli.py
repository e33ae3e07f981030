"""The warp-light command: shade and inspect, exit statuses, one-line errors, nothing written on failure."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

from warp_light.cli import EXIT_BAD_INPUT, build_parser, main
from warp_light.model import Light
from warp_light.reference import shade_reference
from warp_light.usd.author import define_material_subset, define_preview_material

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def make_scene(path, *, bad=None, with_light=True, empty_mesh=False):
    """A quad lit by a point light; ``bad`` breaks one attribute."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    mesh = UsdGeom.Mesh.Define(stage, "/World/Quad")
    mesh.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
    mesh.GetFaceVertexCountsAttr().Set([4])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3])
    mesh.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)  # authored normals are used only then (as usdview)
    mesh.GetNormalsAttr().Set([(0, 0, 1)] * 4)
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    if with_light:
        light = UsdLux.SphereLight.Define(stage, "/World/Light")
        light.AddTranslateOp().Set(Gf.Vec3d(0.5, 0.5, 2.0))
        light.GetPrim().CreateAttribute("gl:attenuation", Sdf.ValueTypeNames.Float3, custom=True).Set(Gf.Vec3f(0, 0, 1))
        if bad == "light":
            light.GetIntensityAttr().Set(-1.0)
    if empty_mesh:
        UsdGeom.Mesh.Define(stage, "/World/Empty")
    if bad == "indices":
        mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 9])
    elif bad == "counts":
        mesh.GetFaceVertexCountsAttr().Set([3])
    elif bad == "points":
        mesh.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (1, float("inf"), 0), (0, 1, 0)])
    elif bad == "normals":
        mesh.GetNormalsAttr().Set([(0, 0, 1), (0, 0, float("nan")), (0, 0, 1), (0, 0, 1)])
    stage.GetRootLayer().Save()
    return path


def expected_quad_colors(height=2.0):
    light = Light(position=(0.5, 0.5, height, 1.0), attenuation=(0, 0, 1))
    points = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], dtype=float)
    return shade_reference(points, np.tile([0, 0, 1.0], (4, 1)), [light]).color


def test_shade_writes_beside_the_input_and_prints_a_summary(tmp_path, capsys):
    source = make_scene(tmp_path / "scene.usda")
    assert main(["shade", str(source)]) == 0
    output = tmp_path / "scene.lit.usda"
    summary = capsys.readouterr().out.strip()
    assert summary == f"{output}: 1 meshes, 4 vertices, 1 lights, 1 frame, " + summary.split(", ")[-1]
    assert summary.endswith(" s")
    lit = Usd.Stage.Open(str(output))
    colors = lit.GetPrimAtPath("/World/Quad").GetAttribute("primvars:displayColor").Get()
    np.testing.assert_allclose(np.array(colors), expected_quad_colors()[:, :3], atol=2e-6)


def test_shade_options_reach_the_api(tmp_path, capsys):
    source = make_scene(tmp_path / "scene.usda")
    output = tmp_path / "custom.usdc"
    status = main(["shade", str(source), "-o", str(output), "--frames", "1:3:2", "--primvar", "lit", "--precision", "fp64",
                   "--local-viewer", "--flatten"])
    assert status == 0 and "2 frames" in capsys.readouterr().out
    layer = Sdf.Layer.FindOrOpen(str(output))
    assert not layer.subLayerPaths  # flattened
    attribute = layer.GetAttributeAtPath("/World/Quad.primvars:lit")
    assert attribute.default is not None and layer.GetNumTimeSamplesForPath(attribute.path) == 0  # nothing moves
    assert layer.GetAttributeAtPath("/World/Quad.primvars:litOpacity") is None  # opaque: no opacity is written
    np.testing.assert_allclose(np.array(attribute.default), expected_quad_colors()[:, :3], atol=1e-12)


@pytest.mark.parametrize(
    "bad, named",
    [
        ("indices", "/World/Quad.faceVertexIndices"),
        ("counts", "/World/Quad.faceVertexCounts"),
        ("points", "/World/Quad.points"),
        ("normals", "/World/Quad.normals"),
        ("light", "/World/Light"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_no_output(tmp_path, capsys, bad, named):
    source = make_scene(tmp_path / "bad.usda", bad=bad)
    assert main(["shade", str(source)]) == EXIT_BAD_INPUT
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and str(source) in error[0] and named in error[0], error
    assert sorted(os.listdir(tmp_path)) == ["bad.usda"]


def test_missing_file_and_not_usd(tmp_path, capsys):
    assert main(["shade", str(tmp_path / "missing.usda")]) == EXIT_BAD_INPUT
    assert "missing.usda: no such file" in capsys.readouterr().err
    garbage = tmp_path / "garbage.usda"
    garbage.write_text("not usd at all {\n")
    assert main(["shade", str(garbage)]) == EXIT_BAD_INPUT
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "garbage.usda: not a readable USD file" in error[0]
    assert sorted(os.listdir(tmp_path)) == ["garbage.usda"]


def test_empty_mesh_warns_and_strict_fails(tmp_path, capsys):
    source = make_scene(tmp_path / "scene.usda", empty_mesh=True)
    assert main(["shade", str(source), "-o", str(tmp_path / "ok.usda")]) == 0
    assert "warning" in capsys.readouterr().err
    assert main(["shade", str(source), "-o", str(tmp_path / "strict.usda"), "--strict"]) == EXIT_BAD_INPUT
    assert "/World/Empty" in capsys.readouterr().err
    assert not (tmp_path / "strict.usda").exists()


def test_time_and_frames_are_exclusive_and_bad_frames_are_refused(tmp_path, capsys):
    source = make_scene(tmp_path / "scene.usda")
    with pytest.raises(SystemExit) as exited:
        build_parser().parse_args(["shade", str(source), "--time", "1", "--frames", "1:2"])
    assert exited.value.code == 2
    assert main(["shade", str(source), "--frames", "5:1"]) == EXIT_BAD_INPUT
    assert "--frames" in capsys.readouterr().err
    assert not (tmp_path / "scene.lit.usda").exists()


def test_inspect_json_is_the_stable_schema(tmp_path, capsys):
    source = make_scene(tmp_path / "scene.usda")
    assert main(["inspect", str(source), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["viewer"] == {"position": [0.0, 0.0, 0.0], "direction": [0.0, 0.0, 1.0], "local_viewer": False, "camera": None}
    assert report["model"] == {"ambient": [0.2, 0.2, 0.2, 1.0], "separate_specular": False}
    (light,) = report["lights"]
    assert light["path"] == "/World/Light" and light["position"] == [0.5, 0.5, 2.0, 1.0] and light["attenuation"] == [0, 0, 1]
    assert set(light) >= {"ambient", "diffuse", "specular", "spot_direction", "spot_exponent", "spot_cutoff"}
    (mesh,) = report["meshes"]
    assert mesh["path"] == "/World/Quad" and mesh["vertices"] == 4 and mesh["interpolation"] == "vertex"
    assert mesh["two_sided"] is False and mesh["lights"] == ["/World/Light"]
    assert mesh["material"]["diffuse"] == [0.8, 0.8, 0.8, 1.0] and mesh["material"]["shininess"] == 0.0
    # GL's default material has no specular and no emission: those terms are not called for
    assert mesh["effects"] == ["scene ambient", "diffuse", "attenuation"]


def test_inspect_text_and_python_dash_m(tmp_path):
    source = make_scene(tmp_path / "scene.usda", with_light=False)
    environment = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    done = subprocess.run([sys.executable, "-m", "warp_light", "inspect", str(source)], capture_output=True, text=True,
                          env=environment, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "/World/Quad: 4 vertices" in done.stdout and "<default headlight>" in done.stdout
    assert "no lights" in done.stderr


def test_bad_camera_and_bad_output_are_exit_2_with_nothing_written(tmp_path, capsys):
    source = make_scene(tmp_path / "scene.usda")
    assert main(["shade", str(source), "--camera", "/World/Quad"]) == EXIT_BAD_INPUT
    assert "/World/Quad: no UsdGeom.Camera" in capsys.readouterr().err
    assert main(["shade", str(source), "-o", str(tmp_path / "out.usdz")]) == EXIT_BAD_INPUT
    assert "extension must be one of" in capsys.readouterr().err
    assert main(["shade", str(source), "-o", str(source)]) == EXIT_BAD_INPUT
    assert "never modified" in capsys.readouterr().err
    assert main(["inspect", str(tmp_path / "nothing.usda")]) == EXIT_BAD_INPUT
    assert sorted(os.listdir(tmp_path)) == ["scene.usda"]


def test_inspect_lists_one_material_per_geom_subset(tmp_path, capsys):
    source = make_scene(tmp_path / "scene.usda")
    stage = Usd.Stage.Open(str(source))
    mesh = stage.GetPrimAtPath("/World/Quad")
    counts = UsdGeom.Mesh(mesh)
    counts.GetFaceVertexCountsAttr().Set([3, 3])
    counts.GetFaceVertexIndicesAttr().Set([0, 1, 2, 0, 2, 3])
    for name, face, color in (("red", 0, (1, 0, 0)), ("green", 1, (0, 1, 0))):
        material = define_preview_material(stage, f"/World/{name}", {"diffuseColor": color})
        define_material_subset(mesh, name, [face], material)
    stage.GetRootLayer().Save()
    assert main(["inspect", str(source), "--json"]) == 0
    (described,) = json.loads(capsys.readouterr().out)["meshes"]
    assert described["interpolation"] == "faceVarying" and "per-face materials" in described["effects"]
    assert [m["path"] for m in described["material"]] == ["/World/red", "/World/green"]
    assert [m["diffuse"] for m in described["material"]] == [[1, 0, 0, 1], [0, 1, 0, 1]]
