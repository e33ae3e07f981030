"""warp_light.pipeline: options, statistics, the engine calls, inspect against what runs, laziness.

The colours themselves are tested against the float64 reference in test_shading.py and
test_specialize.py; here: that the pipeline's public hooks report what actually happens.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade

import warp_light as wl
from warp_light import engine
from warp_light.pipeline import ShadeOptions, ShadeStatistics, inspect_stage, shade_file, shade_stage, stage_engine_calls
from warp_light.reference import shade_reference
from warp_light.usd import author
from warp_light.usd.author import define_preview_material

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def quiet(message: str) -> None:
    pass


def grid(stage, path, size, *, x=0.0, z=0.0, material=None):
    """A size x size grid of points in the plane z, a unit square from (x, 0) (quads, +Z
    vertex normals; subdivisionScheme unauthored): size^2 vertices."""
    arrays = author.grid_xy(size, size, spacing=1.0 / max(size - 1, 1), origin=(x, 0.0, z))
    mesh = author.define_mesh(stage, path, arrays.points, arrays.face_vertex_counts, arrays.face_vertex_indices,
                              subdivision_scheme=None)
    author.set_normals(mesh, arrays.normals, UsdGeom.Tokens.vertex)
    if material is not None:
        UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)
    return mesh, arrays.points


def preview(stage, path, diffuse):
    return define_preview_material(stage, path, {"diffuseColor": diffuse})


def three_grids():
    """Three grids of 4, 9 and 16 vertices, two materials, one point light over them."""
    stage = Usd.Stage.CreateInMemory()
    red, blue = preview(stage, "/Red", (0.8, 0.1, 0.1)), preview(stage, "/Blue", (0.1, 0.1, 0.8))
    grid(stage, "/A", 2, material=red)
    grid(stage, "/B", 3, x=2.0, material=blue)
    grid(stage, "/C", 4, x=4.0, material=red)
    light = UsdLux.SphereLight.Define(stage, "/Light")
    light.AddTranslateOp().Set(Gf.Vec3d(3.0, 0.5, 2.0))
    light.GetPrim().CreateAttribute("gl:attenuation", Sdf.ValueTypeNames.Float3, custom=True).Set(Gf.Vec3f(1, 0, 0.1))
    return stage


# --------------------------------------------------------------------------------------
# ShadeOptions


def test_options_are_checked_once_and_keywords_replace_an_options_value():
    with pytest.raises(TypeError, match="unknown option.*: colour"):
        ShadeOptions.from_keywords(colour=1)
    with pytest.raises(ValueError, match="precision must be one of fp16, fp32, fp64, got 'fp8'"):
        ShadeOptions(precision="fp8")
    with pytest.raises(ValueError, match="falloff"):
        ShadeOptions(falloff="linear")
    with pytest.raises(TypeError, match="warn must be callable"):
        ShadeOptions(warn="stderr")
    base = ShadeOptions(precision="fp64", strict=True)
    changed = ShadeOptions.from_keywords(base, precision="fp16")
    assert (changed.precision, changed.strict, base.precision) == ("fp16", True, "fp64")
    with pytest.raises(AttributeError):
        base.precision = "fp32"  # frozen
    assert ShadeOptions(approx="half-storage").engine_precision == "fp16" and not ShadeOptions(approx="half-storage").batching


def test_strict_makes_the_first_warning_an_error_and_the_sink_receives_the_others():
    stage = Usd.Stage.CreateInMemory()
    grid(stage, "/A", 2)  # no light: a default headlight, with a warning
    seen = []
    shade_stage(stage, options=ShadeOptions(warn=seen.append))
    assert len(seen) == 1 and "no lights" in seen[0]
    with pytest.raises(wl.UsdInputError, match="no lights.*an error with --strict"):
        shade_stage(stage, strict=True)


# --------------------------------------------------------------------------------------
# Statistics and the engine calls


def test_statistics_count_the_engine_calls_and_their_vertices():
    stage = three_grids()
    batched, separate = ShadeStatistics(), ShadeStatistics()
    shade_stage(stage, statistics=batched)
    shade_stage(stage, statistics=separate, batch=False)
    # one kernel, one light: the three grids are one call of 4 + 9 + 16 vertices, or three calls
    assert [call.vertices for call in batched.calls] == [29]
    assert sorted(call.vertices for call in separate.calls) == [4, 9, 16]
    assert batched.engine_calls == 1 and separate.engine_vertices == 29 and batched.mesh_shadings == 3
    assert all(np.isfinite(call.seconds) and call.seconds >= 0.0 for call in batched.calls + separate.calls)
    # the merged call selects two materials per vertex; each separate call has one
    assert "indexed_material" in batched.calls[0].plan
    assert not any("indexed_material" in call.plan for call in separate.calls)


def test_shade_file_returns_the_statistics(tmp_path):
    path = str(tmp_path / "grids.usda")
    three_grids().Export(path)
    summary = shade_file(path, str(tmp_path / "out.usda"), warn=quiet)
    assert summary.engine_calls == summary.statistics.engine_calls == 1
    assert summary.statistics.engine_vertices == 29 and summary.mesh_shadings == 3


def test_the_engine_calls_are_the_ones_shade_stage_makes_and_give_its_colours():
    stage = three_grids()
    calls = stage_engine_calls(stage, batch=False)
    assert sorted(call.vertex_count for call in calls) == [4, 9, 16]
    results = {r.path: r for r in shade_stage(stage, batch=False)}
    for call in calls:
        (job,) = call.jobs
        np.testing.assert_array_equal(call.run()[:, :3], results[job.path].colors)
        np.testing.assert_array_equal(wl.shade(*call.args, **call.kwargs), call.run())
    # and they are GL's: the float64 reference on hand-derived world-space arrays and GL parameters
    # (UsdPreviewSurface: ambient = diffuse = diffuseColor, specular F0 = 0.04 at ior 1.5,
    # shininess 2 / 0.5^4 - 2 = 30 at the fallback roughness 0.5; GL's default light model)
    light = wl.Light(position=(3.0, 0.5, 2.0, 1.0), attenuation=(1, 0, 0.1))
    red = wl.Material(ambient=(0.8, 0.1, 0.1, 1), diffuse=(0.8, 0.1, 0.1, 1), specular=(0.04, 0.04, 0.04, 1), shininess=30.0)
    points = np.array([(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)], dtype=np.float64)
    reference = shade_reference(points, np.tile([0.0, 0.0, 1.0], (4, 1)), [light], red).color
    np.testing.assert_allclose(results["/A"].colors, reference[:, :3], atol=2e-6)


# --------------------------------------------------------------------------------------
# inspect against what runs


def _spot_missing_the_floor(stage):
    grid(stage, "/Floor", 6)
    spot = UsdLux.SphereLight.Define(stage, "/Miss")
    spot.AddTranslateOp().Set(Gf.Vec3d(20, 0, 2))  # its -Z cone of 20 degrees misses the floor
    UsdLux.ShapingAPI.Apply(spot.GetPrim()).CreateShapingConeAngleAttr(20.0)
    spot.GetPrim().CreateAttribute("gl:attenuation", Sdf.ValueTypeNames.Float3, custom=True).Set(Gf.Vec3f(1, 0.5, 0))
    UsdLux.DistantLight.Define(stage, "/Sun").GetIntensityAttr().Set(1.0)


def test_effects_are_those_of_the_lights_kept_after_culling():
    stage = Usd.Stage.CreateInMemory()
    _spot_missing_the_floor(stage)
    (floor,) = inspect_stage(stage, warn=quiet)["meshes"]
    assert floor["specialization"]["lights_dropped"] == [{"path": "/Miss", "reason": "outside-spot-cone"}]
    assert floor["lights"] == ["/Miss", "/Sun"]  # light linking lets both reach it
    assert "spot" not in floor["effects"] and "attenuation" not in floor["effects"]
    assert floor["effects"] == ["scene ambient", "diffuse"]


def _record_launched_kernels(monkeypatch) -> list:
    """Wrap the engine's entry point: the kernel it launches for each call (and the call's vertices)."""
    launched = []
    original = engine.run_plan

    def recording(plan, positions, normals, **kwargs):
        launched.append((np.asarray(positions).shape[0], plan.kernel_name))
        return original(plan, positions, normals, **kwargs)

    monkeypatch.setattr(engine, "run_plan", recording)
    return launched


@pytest.mark.parametrize("batch", [True, False])
def test_inspect_names_the_kernel_each_mesh_launches(monkeypatch, batch):
    stage = three_grids()
    _spot_missing_the_floor(stage)
    double = grid(stage, "/Double", 5, x=-3.0)[0]
    double.GetDoubleSidedAttr().Set(True)  # a front and a back side
    report = inspect_stage(stage, warn=quiet, batch=batch)
    launched = _record_launched_kernels(monkeypatch)
    shade_stage(stage, warn=quiet, batch=batch)
    assert sorted(tag for _, tag in launched) == sorted(
        kernel["kernel"] for kernel in report["kernels"]["list"] for _ in range(kernel["engine_calls"])
    )
    per_mesh = {mesh["path"]: {entry["kernel"] for entry in mesh["specialization"]["feature_keys"]} for mesh in report["meshes"]}
    assert set().union(*per_mesh.values()) == {tag for _, tag in launched}
    if not batch:  # one call per mesh side, told apart by their vertex counts (faceVarying for /Double)
        counts = {"/A": 4, "/B": 9, "/C": 16, "/Floor": 36}
        for path, count in counts.items():
            assert per_mesh[path] == {tag for vertices, tag in launched if vertices == count}, path


# --------------------------------------------------------------------------------------
# What is read, and what is imported


def test_materials_take_the_mesh_topology_and_the_progress_bar_reads_no_points(tmp_path, monkeypatch):
    from warp_light.usd import materials, stage as usd_stage

    stage = three_grids()
    painted = grid(stage, "/Painted", 2, x=8.0)[0]
    painted.GetDisplayColorPrimvar().Set([(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1)])
    painted.GetDisplayColorPrimvar().SetInterpolation(UsdGeom.Tokens.vertex)
    path = str(tmp_path / "scene.usda")
    stage.Export(path)

    def no_reread(*args, **kwargs):
        raise AssertionError("usd.materials re-read a mesh's topology")

    monkeypatch.setattr(materials, "read_topology", no_reread)
    reads = []
    original = usd_stage._read_array

    def counting(stage, attribute, *args):
        reads.append(str(attribute.GetPath()))
        return original(stage, attribute, *args)

    monkeypatch.setattr(usd_stage, "_read_array", counting)
    shade_file(path, str(tmp_path / "out.usda"), progress=True, warn=quiet)
    points = [read for read in reads if read.endswith(".points")]
    assert sorted(points) == ["/A.points", "/B.points", "/C.points", "/Painted.points"]  # once each


def test_building_the_parser_imports_neither_warp_nor_pxr_nor_the_renderer():
    code = (
        "import sys, warp_light\n"
        "before = set(sys.modules)\n"
        "from warp_light import cli\n"
        "cli.build_parser()\n"
        "new = set(sys.modules) - before\n"
        "print(sorted(m for m in new if m.split('.')[0] in ('warp', 'pxr', 'PIL', 'tqdm') or m == 'warp_light.render'))\n"
    )
    environment = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environment, timeout=120, check=True)
    assert done.stdout.strip() == "[]"


def test_the_shading_module_is_an_alias_of_the_pipeline():
    from warp_light import pipeline, shading

    assert shading.shade_stage is pipeline.shade_stage and shading.shade_file is wl.shade_file
    assert set(shading.__all__) == set(pipeline.__all__)
    # the USD API at the top level, loaded on first use
    for name in ("shade_stage", "shade_file", "inspect_stage", "parse_frames", "default_output_path", "MeshShading",
                 "ShadeSummary", "WarpLightWarning", "ShadeOptions", "ShadeStatistics", "stage_engine_calls", "UsdInputError"):
        assert getattr(wl, name) is getattr(pipeline, name), name


def test_inspect_looks_up_the_kernel_cache_only_when_asked(capsys):
    """``warp-light inspect`` imports no Warp (beyond what ``import warp_light`` loads): the
    kernels it reports come from the call plans; ``--kernel-cache`` adds their cache status."""
    scene = os.path.join(REPO, "scenes", "subsets.usda")
    code = (
        "import sys, warp_light\n"
        "before = set(sys.modules)\n"
        "from warp_light.cli import main\n"
        f"main(['inspect', {scene!r}, '--json'])\n"
        "new = set(sys.modules) - before\n"
        "print(sorted(m for m in new if m.split('.')[0] == 'warp' or m in ('warp_light.kernel_cache', 'warp_light.render')))\n"
    )
    environment = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environment, timeout=120, check=True)
    report_text, imported = done.stdout.strip().rsplit("\n", 1)
    assert imported == "[]"
    import json

    kernels = json.loads(report_text)["kernels"]
    assert kernels["count"] == 2 and kernels["cached"] is None and all(k["cached"] is None for k in kernels["list"])
    from warp_light.cli import main

    assert main(["inspect", scene, "--json", "--kernel-cache"]) == 0
    looked_up = json.loads(capsys.readouterr().out)["kernels"]
    assert isinstance(looked_up["cached"], int) and all(isinstance(k["cached"], bool) for k in looked_up["list"])
    assert [k["key"] for k in looked_up["list"]] == [k["key"] for k in kernels["list"]]


def test_inspect_reports_the_baked_kernel_of_a_large_call(monkeypatch):
    """A call of 65,536 vertices or more runs a kernel with its exponents baked in: inspect names
    that kernel (and its cache status), not the small calls' one."""
    stage = Usd.Stage.CreateInMemory()
    grid(stage, "/Big", 256, material=preview(stage, "/Shiny", (0.5, 0.5, 0.5)))  # 65,536 vertices, shininess 30
    UsdLux.DistantLight.Define(stage, "/Sun").GetIntensityAttr().Set(1.0)
    report = inspect_stage(stage, warn=quiet)
    ((entry,),) = [mesh["specialization"]["feature_keys"] for mesh in report["meshes"]]
    assert entry["key"].endswith("exponents=(30, (None,))"), entry["key"]
    launched = _record_launched_kernels(monkeypatch)
    shade_stage(stage, warn=quiet)
    assert launched == [(65536, entry["kernel"])]
    assert [kernel["kernel"] for kernel in report["kernels"]["list"]] == [entry["kernel"]]
    # compiled by that run: now in the cache, looked up as the baked kernel it is
    assert inspect_stage(stage, warn=quiet)["meshes"][0]["specialization"]["feature_keys"][0]["cached"] is True
