"""pipeline.shader's overlap (ShadeOptions.overlap): large meshes shaded in the feeder thread while
the next meshes are read give the serial path's output bytes, statistics, warnings and errors,
in the same order; small files never start the thread."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from warp_light.pipeline import ShadeStatistics, batching, shade_file, shade_stage, shader
from warp_light.usd import author
from warp_light.usd.stage import UsdInputError

#: a grid side with side^2 >= batching.STREAM_VERTICES: a mesh that is streamed
LARGE = int(np.ceil(np.sqrt(batching.STREAM_VERTICES)))


def _grid(stage, path, side, x, *, double_sided=None):
    arrays = author.grid_xy(side, side, spacing=1.0 / (side - 1), origin=(x, 0.0, 0.0))
    mesh = author.define_mesh(stage, path, arrays.points, arrays.face_vertex_counts, arrays.face_vertex_indices,
                              double_sided=double_sided)
    author.set_normals(mesh, arrays.normals, UsdGeom.Tokens.vertex)
    return mesh


def make_scene(path, *, bad_last=False, empty_mesh=True):
    """Large grids (streamed) between small ones, a two-sided sphere whose both sides are large
    (two streamed jobs), a bright light saturating one grid (a clamp warning), a mesh without
    faces (a read warning) after the streamed ones; ``bad_last``: a last mesh with an index out
    of range (a read error after the streamed meshes)."""
    stage = author.create_stage(str(path))
    _grid(stage, "/World/Large0", LARGE, 0.0)
    _grid(stage, "/World/Small0", 4, 2.0)
    sphere = author.uv_sphere(1.0, 256, 160, center=(6.0, 0.5, 0.0))
    mesh = author.define_mesh(stage, "/World/Sphere", sphere.points, sphere.face_vertex_counts, sphere.face_vertex_indices,
                              double_sided=True)
    author.set_normals(mesh, sphere.normals, UsdGeom.Tokens.vertex)
    _grid(stage, "/World/Bright", LARGE + 3, 10.0)
    _grid(stage, "/World/Small1", 5, 12.0)
    if empty_mesh:
        author.define_mesh(stage, "/World/NoFaces", [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [], [])
    _grid(stage, "/World/Large1", LARGE + 1, 14.0)
    if bad_last:
        author.define_mesh(stage, "/World/Bad", [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [3], [0, 1, 7])
    light = author.define_light(stage, "/World/Light", "SphereLight", intensity=1.0)
    author.add_transform_ops(light, translate=(7.0, 0.5, 3.0))
    bright = author.define_light(stage, "/World/BrightLight", "SphereLight", intensity=400.0)
    author.add_transform_ops(bright, translate=(10.5, 0.5, 0.2))
    camera = author.define_camera(stage, "/World/Camera")
    author.add_transform_ops(camera, translate=(8.0, 0.5, 30.0))
    stage.GetRootLayer().Save()
    return path


@pytest.fixture
def fed(monkeypatch):
    """The names of the threads that ran the streamed calls (empty: nothing was streamed)."""
    threads: list[str] = []
    run = batching._timed_run

    def spy(call):
        threads.append(threading.current_thread().name)
        return run(call)

    monkeypatch.setattr(batching, "_timed_run", spy)
    return threads


def _run(input_path, output_path, overlap, **keywords):
    warnings: list[str] = []
    summary = shade_file(input_path, output_path, warn=warnings.append, overlap=overlap, **keywords)
    return summary, warnings


def _records(statistics: ShadeStatistics):
    return [(call.kernel, call.plan, call.vertices) for call in statistics.calls]


@pytest.mark.parametrize("extension", [".usdc", ".usda"])
def test_overlapped_and_serial_paths_write_the_same_bytes(tmp_path, fed, extension):
    scene = make_scene(tmp_path / f"scene{extension}")
    serial, serial_warnings = _run(scene, tmp_path / f"serial{extension}", False)
    assert fed == []
    overlapped, overlapped_warnings = _run(scene, tmp_path / f"overlapped{extension}", True)
    # Large0, the sphere's two sides and Bright ran in the feeder thread; Large1, the last mesh,
    # has nothing to overlap with: it runs where the serial path runs it
    assert len(fed) == 4 and all(name.startswith("warp-light-feeder") for name in fed)
    assert (tmp_path / f"serial{extension}").read_bytes() == (tmp_path / f"overlapped{extension}").read_bytes()
    assert _records(overlapped.statistics) == _records(serial.statistics)
    for name in ("mesh_shadings", "meshes_reused", "mesh_reads"):
        assert getattr(overlapped.statistics, name) == getattr(serial.statistics, name)
    assert overlapped_warnings == serial_warnings
    assert any("NoFaces: skipped" in message for message in serial_warnings)
    assert any("/World/Bright" in message and "satur" in message for message in serial_warnings)
    assert (overlapped.meshes, overlapped.vertices, overlapped.lights) == (serial.meshes, serial.vertices, serial.lights)


def test_the_streamed_colours_are_the_serial_ones_per_mesh(tmp_path, fed):
    stage = Usd.Stage.Open(str(make_scene(tmp_path / "scene.usda")))
    serial = shade_stage(stage, warn=lambda message: None, overlap=False)
    overlapped = shade_stage(stage, warn=lambda message: None, overlap=True)
    assert fed
    assert [result.path for result in overlapped] == [result.path for result in serial]
    for one, other in zip(serial, overlapped):
        np.testing.assert_array_equal(one.colors, other.colors)
        np.testing.assert_array_equal(one.opacity, other.opacity)
        assert (one.interpolation, one.lights, one.two_sided) == (other.interpolation, other.lights, other.two_sided)
    sphere = next(result for result in serial if result.path == "/World/Sphere")
    assert np.ptp(sphere.colors[:, 0]) > 0.1  # lit unevenly: not a comparison of constants


def test_a_read_error_after_streamed_meshes_is_the_serial_one_and_nothing_is_written(tmp_path, fed):
    scene = make_scene(tmp_path / "scene.usda", bad_last=True)
    messages = []
    for overlap in (False, True):
        output = tmp_path / f"out{overlap}.usda"
        with pytest.raises(UsdInputError) as raised:
            shade_file(scene, output, warn=lambda message: None, overlap=overlap)
        assert not output.exists()
        messages.append(str(raised.value))
    assert messages[0] == messages[1] and "/World/Bad" in messages[0] and "\n" not in messages[0]
    assert fed  # the calls before the error ran in the feeder


def test_with_strict_the_first_warning_in_serial_order_is_the_error(tmp_path, fed):
    """The bright grid's clamp warning comes from the feeder's colours before NoFaces is read,
    but serially every read comes first: the error is the skipped mesh's."""
    scene = make_scene(tmp_path / "scene.usda")
    messages = []
    for overlap in (False, True):
        with pytest.raises(UsdInputError) as raised:
            shade_file(scene, tmp_path / "out.usda", strict=True, overlap=overlap)
        messages.append(str(raised.value))
    assert messages[0] == messages[1] and "NoFaces: skipped" in messages[0]
    # without the skipped mesh, a clamp warning is the error: the small grid's, whose batch is
    # the second call serially, although the bright grid's (streamed) colours were made first
    scene = make_scene(tmp_path / "scene2.usda", empty_mesh=False)
    messages = []
    for overlap in (False, True):
        with pytest.raises(UsdInputError) as raised:
            shade_file(scene, tmp_path / "out2.usda", strict=True, overlap=overlap)
        messages.append(str(raised.value))
    assert messages[0] == messages[1] and "/World/Small1: " in messages[0] and "satur" in messages[0]


def test_an_engine_error_in_the_feeder_is_raised_in_the_caller_in_serial_order(tmp_path, monkeypatch):
    """The engine refusing two streamed meshes' calls: the serial path raises the first in call
    order, after every mesh was read; the overlapped path the same, not a read-order other one,
    and no thread is left running."""
    scene = make_scene(tmp_path / "scene.usda", bad_last=False)
    run = batching.EngineCall.run

    def refuse(call):
        if any(job.path in ("/World/Bright", "/World/Large1") for job in call.jobs):
            raise ValueError(f"positions[0] refused for {call.jobs[0].path}")
        return run(call)

    monkeypatch.setattr(batching.EngineCall, "run", refuse)
    messages = []
    for overlap in (False, True):
        with pytest.raises(UsdInputError) as raised:
            shade_file(scene, tmp_path / "out.usda", warn=lambda message: None, overlap=overlap)
        messages.append(str(raised.value))
        assert not (tmp_path / "out.usda").exists()
    assert messages[0] == messages[1] and "/World/Bright" in messages[0]
    # and a read error after the refused call is raised instead (reads come first)
    scene = make_scene(tmp_path / "bad.usda", bad_last=True)
    with pytest.raises(UsdInputError, match="/World/Bad"):
        shade_file(scene, tmp_path / "out.usda", warn=lambda message: None, overlap=True)
    assert batching._feeder is not None and batching._feeder.submit(lambda: 1).result(timeout=10) == 1  # not stuck


def test_small_files_and_small_meshes_start_no_thread(tmp_path, fed):
    stage = author.create_stage(str(tmp_path / "small.usda"))
    for number in range(6):
        _grid(stage, f"/World/G{number}", 40, 2.0 * number)  # 1,600 vertices each
    light = author.define_light(stage, "/World/Light", "SphereLight", intensity=1.0)
    author.add_transform_ops(light, translate=(5.0, 0.5, 3.0))
    stage.GetRootLayer().Save()
    shade_file(tmp_path / "small.usda", tmp_path / "out.usda", warn=lambda message: None)
    assert fed == []


def test_without_batching_large_meshes_stream_and_small_ones_do_not(tmp_path, fed):
    scene = make_scene(tmp_path / "scene.usdc")
    serial, serial_warnings = _run(scene, tmp_path / "a.usdc", False, batch=False)
    overlapped, overlapped_warnings = _run(scene, tmp_path / "b.usdc", True, batch=False)
    assert len(fed) == 4
    assert _records(overlapped.statistics) == _records(serial.statistics)
    assert overlapped_warnings == serial_warnings
    assert (tmp_path / "a.usdc").read_bytes() == (tmp_path / "b.usdc").read_bytes()


# --------------------------------------------------------------------------------------
# Frames: the next time is read while the engine shades this one (shader.OVERLAP_FRAMES, off by
# default: these tests turn it on)


def make_frames(path, *, bad_frame=None):
    """Four frames: a grid whose points move, a static grid, a light that moves close to the
    static grid from frame 2 (clamp warnings then), a mesh whose points are empty at frame 3 (a
    read warning); ``bad_frame``: the moving grid's indices go out of range at that frame."""
    stage = author.create_stage(str(path))
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(4)
    arrays = author.grid_xy(30, 30, spacing=1.0 / 29, origin=(0.0, 0.0, 0.0))
    moving = author.define_mesh(stage, "/World/Moving", arrays.points, arrays.face_vertex_counts, arrays.face_vertex_indices)
    author.set_normals(moving, arrays.normals, UsdGeom.Tokens.vertex)
    for frame in range(1, 5):
        points = arrays.points.copy()
        points[:, 2] = 0.1 * frame * np.sin(3.0 * points[:, 0])
        moving.GetPointsAttr().Set(points.astype(np.float32).tolist(), frame)
    if bad_frame is not None:
        indices = np.array(arrays.face_vertex_indices)
        moving.GetFaceVertexIndicesAttr().Set(indices.tolist(), 1)
        indices[5] = 10_000
        moving.GetFaceVertexIndicesAttr().Set(indices.tolist(), bad_frame)
    _grid(stage, "/World/Static", 20, 2.0)
    vanishing = author.define_mesh(stage, "/World/Vanishing", [[5.0, 0.0, 0.0], [6.0, 0.0, 0.0], [5.0, 1.0, 0.0]], [3], [0, 1, 2])
    for frame in range(1, 5):
        vanishing.GetPointsAttr().Set([] if frame == 3 else [(5.0, 0.0, 0.0), (6.0, 0.0, 0.0), (5.0, 1.0, 0.0)], frame)
    light = author.define_light(stage, "/World/Light", "SphereLight", intensity=1.0)
    author.add_transform_ops(light, translate=(0.5, 0.5, 3.0))
    bright = author.define_light(stage, "/World/Bright", "SphereLight", intensity=300.0)
    translate = UsdGeom.Xformable(bright).AddTranslateOp()
    for frame in range(1, 5):
        translate.Set((2.5, 0.5, 20.0 if frame == 1 else 0.3), frame)
    stage.GetRootLayer().Save()
    return path


@pytest.mark.parametrize("small_frames", [False, True])
def test_frames_overlapped_write_the_serial_bytes_statistics_and_warnings(tmp_path, monkeypatch, small_frames):
    """The next frame is read while the engine shades this one; a frame under
    FRAME_OVERLAP_VERTICES (``small_frames``: this one's 1,303 vertices) starts no thread, its
    next frame still read before this one's results are taken."""
    monkeypatch.setattr(shader, "OVERLAP_FRAMES", True)
    if not small_frames:
        monkeypatch.setattr(shader, "FRAME_OVERLAP_VERTICES", 0)
    threads: list[str] = []
    delivered = batching._delivered

    def spy(calls, options):
        threads.append(threading.current_thread().name)
        return delivered(calls, options)

    monkeypatch.setattr(batching, "_delivered", spy)
    scene = make_frames(tmp_path / "frames.usda")
    serial, serial_warnings = _run(scene, tmp_path / "serial.usdc", False, frames="1:4")
    assert threads == []
    overlapped, overlapped_warnings = _run(scene, tmp_path / "overlapped.usdc", True, frames="1:4")
    if small_frames:
        assert threads == []
    else:  # the last frame: nothing to read meanwhile
        assert len(threads) == 3 and all(name.startswith("warp-light-feeder") for name in threads)
    assert (tmp_path / "serial.usdc").read_bytes() == (tmp_path / "overlapped.usdc").read_bytes()
    assert _records(overlapped.statistics) == _records(serial.statistics)
    for name in ("mesh_shadings", "meshes_reused", "mesh_reads"):
        assert getattr(overlapped.statistics, name) == getattr(serial.statistics, name)
    assert overlapped_warnings == serial_warnings
    # frame 2's clamp warning (assembled after frame 3 was read) comes before frame 3's read warning
    clamp = next(i for i, message in enumerate(serial_warnings) if "/World/Static" in message and "satur" in message)
    skipped = next(i for i, message in enumerate(serial_warnings) if "Vanishing: skipped" in message)
    assert clamp < skipped


def test_frames_with_strict_raise_the_serial_first_warning(tmp_path, monkeypatch):
    monkeypatch.setattr(shader, "OVERLAP_FRAMES", True)
    monkeypatch.setattr(shader, "FRAME_OVERLAP_VERTICES", 0)
    scene = make_frames(tmp_path / "frames.usda")
    messages = []
    for overlap in (False, True):
        with pytest.raises(UsdInputError) as raised:
            shade_file(scene, tmp_path / "out.usdc", frames="1:4", strict=True, overlap=overlap)
        messages.append(str(raised.value))
        assert not (tmp_path / "out.usdc").exists()
    assert messages[0] == messages[1] and "satur" in messages[0]  # frame 2's clamping, before frame 3's read


def test_frames_a_later_frames_read_error_is_raised_once_in_order(tmp_path, monkeypatch):
    monkeypatch.setattr(shader, "OVERLAP_FRAMES", True)
    monkeypatch.setattr(shader, "FRAME_OVERLAP_VERTICES", 0)
    scene = make_frames(tmp_path / "frames.usda", bad_frame=3)
    messages = []
    for overlap in (False, True):
        warnings: list[str] = []
        with pytest.raises(UsdInputError) as raised:
            shade_file(scene, tmp_path / "out.usdc", frames="1:4", warn=warnings.append, overlap=overlap)
        messages.append((str(raised.value), warnings))
        assert not (tmp_path / "out.usdc").exists()
    assert messages[0] == messages[1] and "/World/Moving" in messages[0][0] and "faceVertexIndices" in messages[0][0]
    assert any("satur" in message for message in messages[0][1])  # frame 2's warnings came first


def test_a_forked_child_gets_its_own_feeder_thread(tmp_path):
    """The parent's feeder thread does not survive a fork: a child that streams makes its own
    (else its calls would wait forever in the parent's queue)."""
    from tools.support.forked import run_forked

    scene = make_scene(tmp_path / "scene.usdc")
    shade_file(scene, tmp_path / "parent.usdc", warn=lambda message: None)
    assert batching._feeder is not None
    assert run_forked(_shade_in_child, (scene, tmp_path / "child.usdc")) == (False, 0)
    assert (tmp_path / "child.usdc").read_bytes() == (tmp_path / "parent.usdc").read_bytes()


def _shade_in_child(scene, output):
    shade_file(scene, output, warn=lambda message: None)


def test_frames_by_default_start_no_thread(tmp_path, fed, monkeypatch):
    threads: list[str] = []
    delivered = batching._delivered
    monkeypatch.setattr(batching, "_delivered", lambda calls, options: threads.append("fed") or delivered(calls, options))
    monkeypatch.setattr(shader, "FRAME_OVERLAP_VERTICES", 0)
    shade_file(make_frames(tmp_path / "frames.usda"), tmp_path / "out.usdc", frames="1:4", warn=lambda message: None)
    assert threads == [] and fed == []
