"""tools/bench_pipeline.py at small sizes: the report's tables are written, the floor writes what it
claims (one colour primvar per mesh, in the input's format), and the numbers are consistent."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom

from tools import bench_pipeline


def test_the_floor_writes_one_colour_per_point_of_every_mesh_in_the_same_format(tmp_path):
    source = bench_pipeline.make_grid_scene(tmp_path / "grid.usdc", 3, 5)
    bench_pipeline.floor(str(source), str(tmp_path / "floor.usdc"))
    layer = Sdf.Layer.FindOrOpen(str(tmp_path / "floor.usdc"))
    assert open(tmp_path / "floor.usdc", "rb").read(8) == b"PXR-USDC"
    for number, side in enumerate(bench_pipeline.mesh_sides(3, 5)):
        values = layer.GetAttributeAtPath(f"/World/Mesh{number}.primvars:displayColor").default
        assert len(values) == side * side
    stage = Usd.Stage.Open(str(source))
    assert sum(1 for prim in stage.Traverse() if prim.IsA(UsdGeom.Mesh)) == 3


def test_animated_scenes_vary_what_they_say(tmp_path):
    points = Usd.Stage.Open(str(bench_pipeline.make_grid_scene(tmp_path / "p.usdc", 1, 4, frames=3, animate="points")))
    attribute = UsdGeom.Mesh(points.GetPrimAtPath("/World/Mesh0")).GetPointsAttr()
    assert attribute.GetTimeSamples() == [1.0, 2.0, 3.0]
    assert not np.array_equal(np.array(attribute.Get(1.0)), np.array(attribute.Get(3.0)))
    light = Usd.Stage.Open(str(bench_pipeline.make_grid_scene(tmp_path / "l.usdc", 1, 4, frames=3, animate="light")))
    assert light.GetPrimAtPath("/World/Light0").GetAttribute("xformOp:translate").GetTimeSamples() == [1.0, 2.0, 3.0]


def test_quick_run_writes_the_report(tmp_path):
    out = tmp_path / "pipeline.md"
    assert bench_pipeline.main(["--quick", "--out", str(out), "--no-readme"]) == 0
    text = out.read_text()
    for heading in ("## One time", "### Per stage", "## Frames", "## Output format", "## Peak memory", "Quick run"):
        assert heading in text
    rows = [line for line in text.splitlines() if line.startswith("| 16 meshes, ")]
    assert len(rows) == 2  # the ratio table and the stage table
    cells = [cell.strip() for cell in rows[0].strip("|").split("|")]
    shade, floor, engine, textures, ratio = (float(cells[k].replace(",", "").strip("*")) for k in (6, 7, 8, 9, 10))
    # the cells are rounded to 0.1 ms: the ratio recomputed from them is off by that rounding at most
    work = floor + engine + textures
    rounding = ratio * (0.05 / shade + 0.15 / work)
    assert textures == 0.0  # the grid scene has no texture
    assert shade > 0 and floor > 0 and abs(ratio - shade / work) <= rounding + 0.01 * ratio + 0.01
    issue_ratio = float(cells[11])  # textures not counted apart: shade / (floor + engine)
    assert abs(issue_ratio - shade / (floor + engine)) <= rounding + 0.01 * issue_ratio + 0.01
    if bench_pipeline.ASSET_ROOTS:  # shared/assets beside the clone: the quick run's asset has textures
        first = Path(bench_pipeline.ASSET_ROOTS[0]).stem
        asset = [cell.strip() for cell in next(line for line in text.splitlines() if line.startswith(f"| {first} |")).strip("|").split("|")]
        assert first == "AlphaBlendSortTest" and float(asset[9].replace(",", "")) > 0.0  # its two PNG textures, decoded


def test_the_assets_are_every_usd_file_of_shared_assets():
    if not bench_pipeline.ASSETS.is_dir():
        pytest.skip("shared/assets is beside the clone (CI); absent here")
    files = sorted(str(path.relative_to(bench_pipeline.ASSETS)) for path in bench_pipeline.ASSETS.rglob("*")
                   if path.suffix in (".usd", ".usda", ".usdc", ".usdz"))
    assert sorted(bench_pipeline.ASSET_ROOTS) == files and len(files) >= 50


def test_the_fair_floor_writes_as_many_colours_as_shade_file_with_its_interpolation(tmp_path):
    """A doubleSided mesh is lit per face corner (faceVarying): the floor then writes a colour per
    corner too, not one per point."""
    import warp_light as wl

    source = bench_pipeline.make_grid_scene(tmp_path / "grid.usdc", 2, 4)
    stage = Usd.Stage.Open(str(source))
    UsdGeom.Mesh(stage.GetPrimAtPath("/World/Mesh1")).GetDoubleSidedAttr().Set(True)
    stage.GetRootLayer().Save()
    wl.shade_file(str(source), str(tmp_path / "lit.usdc"), warn=lambda message: None)
    shapes = bench_pipeline.written_shapes(str(tmp_path / "lit.usdc"))
    sides = bench_pipeline.mesh_sides(2, 4)
    corners = 4 * (sides[1] - 1) ** 2
    assert shapes == {"/World/Mesh0": (sides[0] ** 2, "vertex"), "/World/Mesh1": (corners, "faceVarying")}
    colours = bench_pipeline.floor_colours(str(source), None, shapes)
    interpolations = bench_pipeline.floor_interpolations(str(source), shapes)
    bench_pipeline.floor(str(source), str(tmp_path / "floor.usdc"), colours=colours, interpolations=interpolations)
    layer = Sdf.Layer.FindOrOpen(str(tmp_path / "floor.usdc"))
    written = layer.GetAttributeAtPath("/World/Mesh1.primvars:displayColor")
    assert (len(written.default), written.GetInfo("interpolation")) == (corners, "faceVarying")
    assert len(layer.GetAttributeAtPath("/World/Mesh0.primvars:displayColor").default) == sides[0] ** 2


def test_the_engine_column_comes_from_the_serial_runs_when_there_are_some(tmp_path, monkeypatch):
    """With a serial variant (ShadeOptions.overlap=False once the pipeline overlaps; here any
    option stands in for it), the engine's time is the median of those runs' engine seconds, not
    of the default runs', and shade_file ms is still the default runs'."""
    import warp_light as wl

    calls = []
    original = wl.shade_file

    def recording(*args, **kwargs):
        summary = original(*args, **kwargs)
        calls.append(("serial" if "specialize" in kwargs else "default", summary.statistics.engine_seconds))
        return summary

    monkeypatch.setattr(bench_pipeline, "serial_options", lambda: {"specialize": False})
    monkeypatch.setattr(wl, "shade_file", recording)
    source = bench_pipeline.make_grid_scene(tmp_path / "grid.usdc", 2, 6)
    row = bench_pipeline.measure("grid", "scene", source, tmp_path, rounds=3)
    assert row.error is None
    serial = [seconds for kind, seconds in calls if kind == "serial"][1:]  # the first one warms up
    assert len(serial) == 3 and len([kind for kind, _ in calls if kind == "default"]) == 4
    assert row.engine == float(np.median(serial))
    assert (tmp_path / "grid.serial.usdc").is_file() and row.shade_file > 0
