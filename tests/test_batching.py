"""warp_light/pipeline/batching.py: which jobs share an engine call (large meshes alone, batches
capped), and that a capped batch shades what the uncapped one does (the float64 reference)."""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom, UsdLux

from warp_light.pipeline import ShadeStatistics, batching, shade_stage, stage_engine_calls
from warp_light.reference import shade_reference
from warp_light.usd import author



def quiet(message: str) -> None:
    pass


def grid(stage, path, size, x):
    """A size x size grid of points in z = 0, a unit square from (x, 0) (quads, +Z vertex
    normals, subdivisionScheme none): size^2 vertices."""
    arrays = author.grid_xy(size, size, spacing=1.0 / max(size - 1, 1), origin=(x, 0.0, 0.0))
    mesh = author.define_mesh(stage, path, arrays.points, arrays.face_vertex_counts, arrays.face_vertex_indices)
    author.set_normals(mesh, arrays.normals, UsdGeom.Tokens.vertex)
    return arrays.points


def grids(sizes):
    """One grid per size (size^2 vertices, +Z normals) side by side under one point light."""
    stage = Usd.Stage.CreateInMemory()
    points = {}
    for number, size in enumerate(sizes):
        points[f"/G{number}"] = grid(stage, f"/G{number}", size, 2.0 * number)
    light = UsdLux.SphereLight.Define(stage, "/Light")
    light.CreateIntensityAttr(1.0)
    UsdGeom.Xformable(light).AddTranslateOp().Set((1.0, 0.5, 2.0))
    return stage, points


def engine_call_vertices(stage) -> list[int]:
    statistics = ShadeStatistics()
    shade_stage(stage, statistics=statistics, warn=quiet)
    return [call.vertices for call in statistics.calls]


def test_a_mesh_of_the_job_limit_is_a_call_of_its_own():
    side = int(np.ceil(np.sqrt(batching.BATCH_JOB_LIMIT)))  # side^2 >= the limit
    stage, _ = grids([3, side, 4])
    assert engine_call_vertices(stage) == [9 + 16, side * side]  # the batch where its first job was


def test_batches_stop_at_the_vertex_limit(monkeypatch):
    monkeypatch.setattr(batching, "BATCH_VERTEX_LIMIT", 30)
    stage, points = grids([4, 4, 3, 2, 5])  # 16 + 16 > 30: a new batch at the second grid
    assert engine_call_vertices(stage) == [16, 16 + 9 + 4, 25]
    # capped batches shade what the float64 reference does for each mesh's own call
    results = {result.path: result for result in shade_stage(stage, warn=quiet)}
    for call in stage_engine_calls(stage, batch=False):
        (job,) = call.jobs
        expected = shade_reference(*call.args, back=call.back).color
        colors = np.column_stack([results[job.path].colors, results[job.path].opacity])
        assert colors.shape == expected.shape == (points[job.path].shape[0], 4)
        np.testing.assert_allclose(colors, expected, rtol=0, atol=1e-5)
        assert np.ptp(expected[:, 0]) > 1e-4  # lit by the point light: the comparison is not of constants (atol 1e-5)


def test_split_rgba_copies_the_columns():
    colors = np.arange(40, dtype=np.float32).reshape(10, 4)
    for rows in (colors, colors[::2], np.zeros((0, 4), np.float32)):
        rgb, alpha = batching.split_rgba(rows)
        assert rgb.flags.c_contiguous and alpha.flags.c_contiguous and rgb.dtype == alpha.dtype == np.float32
        np.testing.assert_array_equal(rgb, rows[:, :3])
        np.testing.assert_array_equal(alpha, rows[:, 3])
        assert not np.shares_memory(rgb, rows) and not np.shares_memory(alpha, rows)


def test_one_time_releases_each_mesh_once_shaded(monkeypatch):
    """With nothing kept for another time, a mesh's arrays are gone before the next call runs
    (MeshPlan.release, run_calls(on_job=)); the colours are still every mesh's."""
    import weakref

    monkeypatch.setattr(batching, "BATCH_JOB_LIMIT", 1)  # every mesh a call of its own
    stage, points = grids([3, 4, 5])
    seen = []  # per call: whether the earlier calls' positions are still alive
    original = batching.EngineCall.run

    def run(call):
        seen.append([reference() is not None for reference in references])
        references.append(weakref.ref(call.positions))
        return original(call)

    references: list = []
    monkeypatch.setattr(batching.EngineCall, "run", run)
    results = shade_stage(stage, warn=quiet)
    assert seen == [[], [False], [False, False]]
    assert sorted(result.colors.shape[0] for result in results) == [9, 16, 25]
