"""warp_light.distributed: chunks on Dask workers give the output of one process.

The reference is always ``shade_file`` in this process. "Identical" is checked two ways: the
output files' bytes (a stitched join writes through the same writer, so the layers are equal
byte for byte), and the composed ``primvars:displayColor`` / ``displayOpacity`` of every mesh
at the default time and at every shaded time code, compared with ``np.array_equal`` on the
float32 arrays (for value clips, whose layer differs by construction, this is the check).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

import warp_light as wl
from warp_light.distributed import shade_files
from warp_light.distributed.chunks import ChunkSpec, plan_chunks
from warp_light.distributed.tasks import chunk_metadata, run_chunk
from warp_light.pipeline import ShadeOptions, UsdInputError
from warp_light.usd import author

distributed = pytest.importorskip("distributed")

FRAMES = "1:12"
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TIMES = [float(t) for t in range(1, 13)]


# ------------------------------------------------------------------------------------------
# Scenes


def _sphere(stage, path, center, radius=0.6, segments=16, rings=8, material=None):
    arrays = author.uv_sphere(radius, segments, rings, center=(0.0, 0.0, 0.0))
    mesh = author.define_mesh(stage, path, arrays.points, arrays.face_vertex_counts, arrays.face_vertex_indices)
    author.set_normals(mesh, arrays.normals, "vertex")
    author.add_transform_ops(mesh, translate=center)
    if material is not None:
        author.bind_material(mesh.GetPrim(), material)
    return mesh


def make_moving_mesh_scene(path, quads=12) -> str:
    """A static light; a static floor and a static shiny sphere; a sphere that holds still over
    frames 1-6 and then moves (static inside a first chunk, varying in the next: a default there
    and samples later would compose wrongly); a mesh whose visibility is time-sampled but never
    changes (its inputs "might vary", its colours do not: one default value in one process)."""
    stage = author.create_stage(str(path), up_axis="Y", default_prim="/World")
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(12)
    floor = author.grid_xz(6.0, 6.0, quads, quads)
    mesh = author.define_mesh(stage, "/World/Floor", floor.points, floor.face_vertex_counts, floor.face_vertex_indices)
    author.set_normals_primvar(mesh, [(0.0, 1.0, 0.0)], "constant")
    shiny = author.define_preview_material(stage, "/World/Looks/Shiny", {"diffuseColor": (0.3, 0.6, 0.4),
                                                                          "specularColor": (0.5, 0.5, 0.5),
                                                                          "useSpecularWorkflow": 1, "roughness": 0.3})
    _sphere(stage, "/World/Still", (-1.5, 0.7, 0.0), material=shiny)
    mover = _sphere(stage, "/World/Mover", (1.5, 0.7, 0.0))
    translate = UsdGeom.Xformable(mover).GetOrderedXformOps()[0]
    for frame in range(1, 13):
        translate.Set(Gf.Vec3d(1.5 + max(0, frame - 6) * 0.2, 0.7, 0.0), frame)
    blinker = _sphere(stage, "/World/Blinker", (0.0, 0.7, 1.5))
    for frame in (1, 12):
        blinker.CreateVisibilityAttr().Set(UsdGeom.Tokens.inherited, frame)
    fader = _sphere(stage, "/World/Fader", (0.0, 0.7, -1.5))  # opaque over frames 1-6, then fading
    author.set_display_color(fader, [(0.8, 0.3, 0.2)], "constant")
    opacity = UsdGeom.PrimvarsAPI(fader).CreatePrimvar("displayOpacity", Sdf.ValueTypeNames.FloatArray, "constant")
    for frame in range(1, 13):
        opacity.Set(Vt.FloatArray([1.0 if frame <= 6 else 1.0 - 0.05 * (frame - 6)]), frame)
    light = author.define_light(stage, "/World/Key", "SphereLight", intensity=1.0)
    author.add_transform_ops(light, translate=(0.0, 3.0, 2.0))
    author.define_camera(stage, "/World/Camera")
    author.add_transform_ops(stage.GetPrimAtPath("/World/Camera"), translate=(0.0, 2.0, 8.0))
    stage.GetRootLayer().Save()
    return str(path)


@pytest.fixture(scope="module")
def scenes(tmp_path_factory) -> dict[str, str]:
    directory = tmp_path_factory.mktemp("distributed_scenes")
    root = os.path.join(os.path.dirname(__file__), os.pardir, "scenes")
    found = {"moving": make_moving_mesh_scene(directory / "moving.usda")}
    for name in ("animated_light", "spotlights", "two_sided", "subsets"):
        shutil.copy(os.path.join(root, f"{name}.usda"), directory / f"{name}.usda")
        found[name] = str(directory / f"{name}.usda")
    return found


@pytest.fixture(scope="module")
def client():
    """Two local worker processes for the module; closed at its end."""
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                       silence_logs=50)
    opened = distributed.Client(cluster)
    yield opened
    opened.close()
    cluster.close()


# ------------------------------------------------------------------------------------------
# Comparisons


def composed_values(path: str, times) -> dict:
    """(mesh, attribute, time or None) -> float32 array of the composed output stage."""
    stage = Usd.Stage.Open(path)
    values = {}
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        for name in ("primvars:displayColor", "primvars:displayOpacity"):
            attribute = prim.GetAttribute(name)
            if not attribute:
                continue
            for time_code in [None, *times]:
                value = attribute.Get() if time_code is None else attribute.Get(time_code)
                values[(str(prim.GetPath()), name, time_code)] = None if value is None else np.array(value, dtype=np.float32)
    return values


def assert_same_composed(expected_path: str, actual_path: str, times, default_time=True) -> None:
    expected, actual = composed_values(expected_path, times), composed_values(actual_path, times)
    assert expected.keys() == actual.keys()
    assert any(value is not None for value in expected.values())
    for key, value in expected.items():
        if key[2] is None and not default_time:
            continue
        if value is None:
            assert actual[key] is None, key
        else:
            assert actual[key] is not None and actual[key].shape == value.shape and np.array_equal(actual[key], value), key


def reference(scene: str, tmp_path, name="reference.lit.usda", **arguments) -> str:
    output = str(tmp_path / name)
    wl.shade_file(scene, output, **arguments)
    return output


def read_bytes(path: str) -> bytes:
    with open(path, "rb") as handle:
        return handle.read()


# ------------------------------------------------------------------------------------------
# Planning


def test_plan_chunks_covers_the_range_in_order():
    runs = plan_chunks(list(range(10)), None, 3, first=2)
    assert runs == [(0, 2), (2, 5), (5, 8), (8, 10)]
    assert plan_chunks(list(range(5)), 2, 4) == [(0, 2), (2, 4), (4, 5)]
    assert plan_chunks(None, None, 4) == [(0, 1)]
    with pytest.raises(ValueError, match="chunk"):
        plan_chunks(list(range(5)), 0, 1)


@pytest.mark.parametrize("frames, workers", [(2100, 2), (5633, 2), (1001, 2), (4000, 3), (999, 1)])
def test_default_chunks_are_at_most_the_maximum_and_a_multiple_of_the_workers(frames, workers):
    """More frames than ``workers`` chunks of DEFAULT_MAX_CHUNK: the fewest equal chunks whose count is a
    multiple of the workers (5 chunks of 500, 500, 500, 500, 100 on 2 workers would leave one waiting)."""
    from warp_light.distributed.chunks import DEFAULT_MAX_CHUNK

    runs = plan_chunks(list(range(frames)), None, workers)
    sizes = [stop - start for start, stop in runs]
    assert runs[0][0] == 0 and runs[-1][1] == frames and all(a[1] == b[0] for a, b in zip(runs, runs[1:]))
    assert max(sizes) <= DEFAULT_MAX_CHUNK and max(sizes) - min(sizes) <= 1
    assert len(runs) % workers == 0 and len(runs) == workers * -(-frames // (workers * DEFAULT_MAX_CHUNK))


def test_import_warp_light_does_not_import_dask():
    code = "import sys, warp_light; warp_light.shade_file; print(any(m == 'dask' or m.startswith(('dask.', 'distributed')) for m in sys.modules))"
    output = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                            env={**os.environ, "PYTHONPATH": REPO}).stdout.strip()
    assert output == "False"


def test_the_distributed_extra_is_what_is_installed():
    """pyproject's ``distributed`` extra names Dask's distributed scheduler, and the version
    installed here (the one tested) satisfies it."""
    from importlib import metadata

    tomllib = pytest.importorskip("tomllib")  # Python 3.11+

    from packaging.requirements import Requirement

    with open(os.path.join(os.path.dirname(__file__), os.pardir, "pyproject.toml"), "rb") as handle:
        extras = tomllib.load(handle)["project"]["optional-dependencies"]
    requirements = [Requirement(text) for text in extras["distributed"]]
    assert [(r.name, sorted(r.extras)) for r in requirements] == [("dask", ["distributed"])]
    for requirement in requirements:
        assert requirement.specifier.contains(metadata.version(requirement.name)), requirement
    assert requirement.specifier.contains(metadata.version("distributed"))


def test_without_dask_one_process_is_unchanged_and_workers_say_how_to_install(scenes, tmp_path):
    code = (
        "import sys; sys.modules['distributed'] = None; sys.modules['dask'] = None\n"
        "import warp_light as wl\n"
        f"print(wl.shade_file({scenes['spotlights']!r}, {str(tmp_path / 'a.lit.usda')!r}).meshes)\n"
        "try:\n"
        f"    wl.shade_file({scenes['spotlights']!r}, {str(tmp_path / 'b.lit.usda')!r}, workers=2)\n"
        "except ValueError as error:\n"
        "    print(error)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ, "PYTHONPATH": REPO})
    lines = result.stdout.strip().splitlines()
    assert result.returncode == 0, result.stderr
    assert int(lines[0]) > 0 and 'pip install "warp-light[distributed]"' in lines[1]
    assert not os.path.exists(tmp_path / "b.lit.usda")


# ------------------------------------------------------------------------------------------
# One result: frames


@pytest.mark.parametrize("scene_name", ["moving", "animated_light"])
@pytest.mark.parametrize("chunk", [None, 1, 5])
def test_frames_on_workers_equal_one_process(scenes, client, tmp_path, scene_name, chunk):
    scene = scenes[scene_name]
    expected = reference(scene, tmp_path, frames=FRAMES)
    output = str(tmp_path / "workers.lit.usda")
    summary = shade_files([scene], output, frames=FRAMES, client=client, chunk=chunk, force_workers=True)
    assert not summary.in_process and summary.workers == 2 and summary.joins == ["stitch"]
    assert read_bytes(output) == read_bytes(expected)
    assert_same_composed(expected, output, TIMES)
    assert not os.path.exists(str(tmp_path / "workers.lit.chunks"))  # a stitched join leaves no chunk files


def test_shade_file_with_a_client_is_the_same_file(scenes, client, tmp_path):
    scene = str(tmp_path / "moving.usda")
    shutil.copy(scenes["moving"], scene)
    expected = read_bytes(reference(scene, tmp_path, frames=FRAMES))
    summary = wl.shade_file(scene, frames=FRAMES, client=client, chunk=3, force_workers=True)  # beside the input
    assert summary.output == str(tmp_path / "moving.lit.usda") and summary.frames == 12 and summary.chunks == 5
    assert read_bytes(summary.output) == expected


def test_the_static_then_moving_mesh_is_samples_and_the_unchanging_one_a_default(scenes, client, tmp_path):
    output = str(tmp_path / "workers.lit.usda")
    shade_files([scenes["moving"]], output, frames=FRAMES, client=client, chunk=4, force_workers=True)
    stage = Usd.Stage.Open(output)
    layer = stage.GetRootLayer()
    mover = layer.GetAttributeAtPath(Sdf.Path("/World/Mover.primvars:displayColor"))
    assert layer.ListTimeSamplesForPath(mover.path) == TIMES and not mover.HasDefaultValue()
    for still in ("/World/Still", "/World/Floor"):
        spec = layer.GetAttributeAtPath(Sdf.Path(f"{still}.primvars:displayColor"))
        assert spec.HasDefaultValue() and not layer.ListTimeSamplesForPath(spec.path), still
    # the blinker's inputs "might vary": one process shades it every frame, batched with the
    # mover from frame 2 on (another rebasing origin than frame 1's batch): whatever that
    # gives, the chunks give the same
    expected_stage = Usd.Stage.Open(reference(scenes["moving"], tmp_path, frames=FRAMES))
    expected = expected_stage.GetRootLayer()
    for name in ("primvars:displayColor", "primvars:displayOpacity"):  # (an opaque mesh gets no opacity)
        spec, expected_spec = (lay.GetAttributeAtPath(Sdf.Path(f"/World/Blinker.{name}")) for lay in (layer, expected))
        assert (spec is None) == (expected_spec is None)
        if spec is not None:
            assert spec.HasDefaultValue() == expected_spec.HasDefaultValue()
            assert layer.ListTimeSamplesForPath(spec.path) == expected.ListTimeSamplesForPath(expected_spec.path)


def test_value_clips_compose_the_same_values(scenes, client, tmp_path):
    scene = scenes["moving"]
    expected = reference(scene, tmp_path, frames=FRAMES)
    output = str(tmp_path / "clips.lit.usda")
    summary = shade_files([scene], output, frames=FRAMES, client=client, chunk=4, join="clips", force_workers=True)
    assert summary.joins == ["clips"]
    chunk_dir = str(tmp_path / "clips.lit.chunks")
    assert sorted(os.listdir(chunk_dir)) == ["chunk_00000.usdc", "chunk_00001.usdc", "chunk_00002.usdc", "chunk_00003.usdc",
                                             "manifest.usda"]
    assert Usd.ClipsAPI(Usd.Stage.Open(output).GetPrimAtPath("/World")).GetClipAssetPaths()
    assert_same_composed(expected, output, TIMES)
    stage = Usd.Stage.Open(output)
    opacity = stage.GetPrimAtPath("/World/Fader").GetAttribute("primvars:displayOpacity")
    assert opacity.Get(1.0)[0] == 1.0 and opacity.Get(12.0)[0] < 1.0  # from the clips: the layer has no value
    assert not stage.GetRootLayer().GetAttributeAtPath(Sdf.Path("/World/Fader.primvars:displayOpacity")).HasDefaultValue()


def test_animated_light_clips_fill_inherited_samples(scenes, client, tmp_path):
    """The light moves: static meshes are reshaded when their lights change, reused otherwise,
    so a chunk may start with colours from the chunk before (filled into its clip)."""
    scene = scenes["animated_light"]
    frames = "1:24"
    expected = reference(scene, tmp_path, frames=frames)
    output = str(tmp_path / "clips.lit.usda")
    shade_files([scene], output, frames=frames, client=client, chunk=5, join="clips", force_workers=True)
    assert_same_composed(expected, output, [float(t) for t in range(1, 25)])


def test_in_process_chunks_equal_one_process(scenes, tmp_path):
    scene = scenes["moving"]
    expected = reference(scene, tmp_path, frames=FRAMES)
    output = str(tmp_path / "here.lit.usda")
    summary = shade_files([scene], output, frames=FRAMES, chunk=3)
    assert summary.in_process and summary.workers == 1
    assert read_bytes(output) == read_bytes(expected)


@pytest.mark.parametrize("arguments", [{"flatten": True}, {"preview_material": True}, {"time": 7.0, "frames": None},
                                       {"frames": "2:11:3", "primvar": "litColor"}, {"specialize": False}])
def test_in_process_chunks_equal_one_process_with_other_arguments(scenes, tmp_path, arguments):
    scene = scenes["moving"]
    arguments = {"frames": FRAMES, **arguments}
    expected = reference(scene, tmp_path, **arguments)
    output = str(tmp_path / "here.lit.usda")
    shade_files([scene], output, chunk=2, **arguments)
    assert read_bytes(output) == read_bytes(expected)


@pytest.mark.parametrize("frames", ["1:3", "1:600"])
def test_a_small_job_with_local_workers_never_starts_them(scenes, tmp_path, frames):
    """A 3-frame job (its probe too short to start anything) or 600 cheap frames (the probe's
    first steady frames show they cannot gain): no cluster is started."""
    messages = []
    output = str(tmp_path / "small.lit.usda")
    summary = shade_files([scenes["moving"]], output, frames=frames, workers=2, warn=messages.append)
    assert summary.in_process and summary.cluster is None
    assert any("too small to gain" in message for message in messages)
    assert read_bytes(output) == read_bytes(reference(scenes["moving"], tmp_path, frames=frames))


def test_the_steady_frame_is_measured_while_no_cluster_starts():
    """The probe's frames run while the workers start and import share the cores: one
    process's estimate takes the frames that ran alone (when two or more did)."""
    from warp_light.distributed.job import _alone_seconds, _steady_frame

    record = {"frame_seconds": [0.5, 0.010, 0.012, 0.011, 0.030, 0.031, 0.029, 0.030], "open_seconds": 0.1,
              "quiet_frames": [True, True, True, True, False, False, False, False], "shade_seconds": 0.8, "seconds": 0.8}
    assert _steady_frame(record) == 0.011
    assert _alone_seconds(record) == pytest.approx(0.1 + 0.5 + 7 * 0.011)
    assert _steady_frame({**record, "quiet_frames": [True, True] + [False] * 6}) == 0.029  # one calm frame: the median of all 7
    assert _steady_frame({**record, "quiet_frames": None}) == 0.029 and _alone_seconds({**record, "quiet_frames": None}) == 0.8


def test_local_workers_start_while_the_probe_runs(scenes, tmp_path):
    """``workers=N`` (what ``--workers N`` runs): the cluster is started (and its workers warmed)
    in the background, used, closed; the output is one process's."""
    output = str(tmp_path / "local.lit.usda")
    summary = shade_files([scenes["moving"]], output, frames=FRAMES, workers=1, chunk=4, force_workers=True)
    assert not summary.in_process and summary.workers == 1 and summary.chunks == 4
    assert summary.cluster["start"] > 0 and summary.cluster["warm"] > 0 and summary.cluster["waited"] >= 0
    assert read_bytes(output) == read_bytes(reference(scenes["moving"], tmp_path, frames=FRAMES))


def test_a_small_job_says_so_and_runs_in_process(scenes, client, tmp_path):
    messages = []
    output = str(tmp_path / "small.lit.usda")
    summary = shade_files([scenes["moving"]], output, frames="1:3", client=client, warn=messages.append)
    assert summary.in_process
    assert any("too small to gain" in message for message in messages)
    assert read_bytes(output) == read_bytes(reference(scenes["moving"], tmp_path, frames="1:3"))


# ------------------------------------------------------------------------------------------
# One result: files


def test_files_on_workers_equal_one_process(scenes, client, tmp_path):
    names = ["spotlights", "two_sided", "subsets", "moving"]
    inputs = [scenes[name] for name in names]
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    summary = shade_files(inputs, str(out_dir), client=client, force_workers=True)
    assert summary.files == 4 and summary.chunks == 4 and not summary.in_process
    for name, scene in zip(names, inputs):
        expected = reference(scene, tmp_path, name=f"{name}.expected.usda")
        actual = str(out_dir / f"{name}.lit.usda")
        # the layers differ only in the sublayer's relative path (the outputs are in another directory)
        assert_same_composed(expected, actual, [])


def test_files_beside_their_inputs_are_byte_identical(scenes, client, tmp_path):
    inputs = []
    for name in ("spotlights", "two_sided"):
        shutil.copy(scenes[name], tmp_path / f"{name}.usda")
        inputs.append(str(tmp_path / f"{name}.usda"))
    expected = {path: read_bytes(reference(path, tmp_path, name=os.path.basename(path) + ".ref.usda")) for path in inputs}
    shade_files(inputs, client=client, force_workers=True)
    for path in inputs:
        assert read_bytes(path[: -len(".usda")] + ".lit.usda") == expected[path]


# ------------------------------------------------------------------------------------------
# Faults and reruns


def _corrupt_frame(scene: str, target: str, frame: float) -> None:
    """A copy of the scene whose mover has a NaN point at one time code."""
    shutil.copy(scene, target)
    stage = Usd.Stage.Open(target)
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Mover"))
    points = np.array(mesh.GetPointsAttr().Get(), dtype=np.float32)
    bad = points.copy()
    bad[3] = np.nan
    for time_code in range(1, 13):
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(bad if time_code == frame else points), float(time_code))
    stage.GetRootLayer().Save()


def test_bad_input_fails_the_job_naming_file_and_frame_and_a_rerun_reuses_chunks(scenes, client, tmp_path):
    scene = str(tmp_path / "bad.usda")
    _corrupt_frame(scenes["moving"], scene, 11.0)
    output = str(tmp_path / "bad.lit.usda")
    with pytest.raises(UsdInputError) as raised:
        shade_files([scene], output, frames=FRAMES, client=client, chunk=4, force_workers=True)
    message = str(raised.value)
    assert "\n" not in message and scene in message and "/World/Mover" in message and "time 11" in message
    assert not os.path.exists(output)
    assert sorted(os.listdir(tmp_path)) == ["bad.lit.chunks", "bad.usda"]  # no output, no temporary file
    chunk_dir = tmp_path / "bad.lit.chunks"
    done = {name: os.stat(chunk_dir / name) for name in os.listdir(chunk_dir)}
    assert "chunk_00000.usdc" in done and "chunk_00003.usdc" not in done  # frames 9-12 failed
    assert sorted(done) == sorted(name for stem in {n.split(".")[0] for n in done} for name in (f"{stem}.usdc", f"{stem}.colors.npy"))
    with pytest.raises(UsdInputError):
        shade_files([scene], output, frames=FRAMES, client=client, chunk=4, force_workers=True)
    for name, status in done.items():  # reused, not rewritten (a rewrite is a new file: os.replace)
        again = os.stat(chunk_dir / name)
        assert (again.st_ino, again.st_mtime_ns) == (status.st_ino, status.st_mtime_ns), name
    assert not os.path.exists(output)


def test_a_rerun_skips_chunks_whose_provenance_matches(scenes, client, tmp_path):
    scene = str(tmp_path / "moving.usda")
    shutil.copy(scenes["moving"], scene)
    output = str(tmp_path / "moving.lit.usda")
    first = shade_files([scene], output, frames=FRAMES, client=client, chunk=4, join="clips", force_workers=True)
    assert first.chunks_reused == 0
    again = shade_files([scene], output, frames=FRAMES, client=client, chunk=4, join="clips", force_workers=True)
    assert again.chunks_reused == again.chunks == 4
    changed = shade_files([scene], output, frames=FRAMES, client=client, chunk=4, join="clips", force_workers=True,
                          precision="fp64")
    assert changed.chunks_reused == 0
    os.utime(scene, ns=(time.time_ns(), time.time_ns() + 10**9))  # the input changed (its modification time)
    touched = shade_files([scene], output, frames=FRAMES, client=client, chunk=4, join="clips", force_workers=True,
                          precision="fp64")
    assert touched.chunks_reused == 0


def test_run_chunk_records_provenance_and_reuses_its_file(scenes, tmp_path):
    spec = ChunkSpec(input=os.path.abspath(scenes["moving"]), path=str(tmp_path / "c" / "chunk_00001.usdc"), index=1,
                     times=(5.0, 6.0, 7.0), prime=4.0, range_frames=12, options=ShadeOptions())
    first = run_chunk(spec)
    assert not first["reused"] and [e["path"] for e in first["meshes"]][:1] == ["/World/Floor"]
    inherited = {e["path"]: e["inherited"] for e in first["meshes"]}
    assert inherited["/World/Floor"] == [5.0, 6.0, 7.0] and inherited["/World/Mover"] == []  # static: shaded in chunk 0
    status = os.stat(spec.path)
    assert run_chunk(spec)["reused"]
    assert os.stat(spec.path).st_mtime_ns == status.st_mtime_ns
    assert chunk_metadata(spec.path)["digest"] != ""
    other = ChunkSpec(**{**spec.__dict__, "options": ShadeOptions(precision="fp64")})
    assert not run_chunk(other)["reused"]


def test_the_sidecar_holds_the_chunk_files_values_and_a_damaged_one_is_not_used(scenes, tmp_path):
    """The stitched join reads a chunk's values from its memory-mapped sidecar: the same arrays,
    bit for bit, as the chunk file's samples; a reused chunk whose sidecar does not match its
    record loses it and is read from the chunk file."""
    from warp_light.distributed.tasks import read_chunk_values, sidecar_path

    spec = ChunkSpec(input=os.path.abspath(scenes["moving"]), path=str(tmp_path / "c" / "chunk_00001.usdc"), index=1,
                     times=(5.0, 6.0, 7.0, 8.0), prime=4.0, range_frames=12, options=ShadeOptions())
    record = run_chunk(spec)
    mapped = read_chunk_values(spec.path, record, "displayColor")
    assert {mesh: list(samples) for mesh, samples in mapped.items()} == {
        entry["path"]: entry["times"] for entry in record["meshes"] if entry["times"]}
    assert "/World/Mover" in mapped and all(not colors.flags.owndata and not colors.flags.writeable
                                            for colors, _ in mapped["/World/Mover"].values())
    from_layer = read_chunk_values(spec.path, {"meshes": record["meshes"]}, "displayColor")  # no sidecar named: the .usdc
    for mesh, samples in from_layer.items():
        for time_code, (colors, opacity) in samples.items():
            expected_colors, expected_opacity = mapped[mesh][time_code]
            assert colors.dtype == expected_colors.dtype and np.array_equal(colors, expected_colors), (mesh, time_code)
            assert colors.tobytes() == expected_colors.tobytes() and opacity.tobytes() == expected_opacity.tobytes()
    del mapped
    with open(sidecar_path(spec.path), "r+b") as handle:  # one value changed, the size kept
        handle.seek(-4, os.SEEK_END)
        handle.write(np.float32(0.125).tobytes())
    again = run_chunk(spec)
    assert again["reused"] and not os.path.exists(sidecar_path(spec.path))
    values = read_chunk_values(spec.path, again, "displayColor")
    assert all(np.array_equal(values[mesh][t][0], from_layer[mesh][t][0]) for mesh in from_layer for t in from_layer[mesh])


def test_bad_arguments(scenes, tmp_path):
    with pytest.raises(ValueError, match="join"):
        shade_files([scenes["moving"]], str(tmp_path / "x.usda"), join="glue")
    with pytest.raises(ValueError, match="exclusive"):
        shade_files([scenes["moving"]], str(tmp_path / "x.usda"), workers=2, scheduler="tcp://localhost:1")
    with pytest.raises(ValueError, match="directory"):
        shade_files([scenes["moving"], scenes["spotlights"]], str(tmp_path / "x.usda"))


def test_a_scheduler_address_or_file(scenes, client, tmp_path):
    import json

    expected = read_bytes(reference(scenes["moving"], tmp_path, frames=FRAMES))
    address = client.scheduler.address
    scheduler_file = tmp_path / "scheduler.json"
    scheduler_file.write_text(json.dumps({"address": address}))
    for scheduler in (address, str(scheduler_file)):
        output = str(tmp_path / "scheduled.lit.usda")
        summary = shade_files([scenes["moving"]], output, frames=FRAMES, scheduler=scheduler, chunk=6, force_workers=True)
        assert summary.workers == 2 and not summary.in_process
        assert read_bytes(output) == expected
    assert len(client.scheduler_info()["workers"]) == 2  # the scheduler's cluster is left running


def test_an_unreachable_scheduler_is_one_line(scenes, tmp_path, monkeypatch):
    from warp_light import cli
    from warp_light.distributed import client as client_module

    monkeypatch.setattr(client_module, "CONNECT_SECONDS", 1)
    with pytest.raises(ValueError, match=r"scheduler tcp://127\.0\.0\.1:9: cannot connect"):
        shade_files([scenes["moving"]], str(tmp_path / "x.usda"), frames=FRAMES, scheduler="tcp://127.0.0.1:9")
    assert cli.main(["shade", scenes["moving"], "-o", str(tmp_path / "x.usda"), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert not os.path.exists(tmp_path / "x.usda")


def test_cli_several_inputs_and_workers(scenes, tmp_path, capsys):
    from warp_light import cli

    out_dir = tmp_path / "cli"
    out_dir.mkdir()
    status = cli.main(["shade", scenes["spotlights"], scenes["two_sided"], "-o", str(out_dir)])
    assert status == 0
    assert sorted(os.listdir(out_dir)) == ["spotlights.lit.usda", "two_sided.lit.usda"]
    assert "2 files" in capsys.readouterr().out


@pytest.mark.slow
def test_cli_workers_summary(scenes, tmp_path, capsys):
    from warp_light import cli

    output = str(tmp_path / "cli.lit.usda")
    status = cli.main(["shade", scenes["moving"], "--frames", FRAMES, "--workers", "2", "--force-workers", "-o", output])
    assert status == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert "12 frames" in line and "on 2 workers" in line and "s wall" in line and "over one process" in line
    assert read_bytes(output) == read_bytes(reference(scenes["moving"], tmp_path, frames=FRAMES))


@pytest.mark.slow
def test_a_worker_killed_mid_task_reruns_elsewhere_with_the_same_result(tmp_path):
    scene = make_moving_mesh_scene(tmp_path / "big.usda", quads=200)
    frames = "1:12"
    expected = reference(scene, tmp_path, frames=frames)
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                       silence_logs=50)
    client = distributed.Client(cluster)
    try:
        client.run(lambda: __import__("warp_light.distributed.tasks"))
        outcome = {}

        def job():
            try:
                outcome["summary"] = shade_files([scene], str(tmp_path / "killed.lit.usda"), frames=frames, client=client,
                                                 chunk=2, force_workers=True)
            except BaseException as error:  # reported by the assertion below
                outcome["error"] = error

        thread = threading.Thread(target=job)
        thread.start()
        killed = None
        deadline = time.monotonic() + 120
        while killed is None and thread.is_alive() and time.monotonic() < deadline:
            busy = client.run(lambda dask_worker: (os.getpid(), [str(t.key) for t in dask_worker.state.executing]))
            for pid, keys in busy.values():
                if any("warp-light-chunk" in key for key in keys):
                    os.kill(pid, signal.SIGKILL)
                    killed = pid
                    break
            time.sleep(0.05)
        thread.join(300)
        assert killed is not None, "no chunk seen running"
        assert "error" not in outcome, outcome.get("error")
        pids = set(client.run(os.getpid).values())
        assert killed not in pids
        assert read_bytes(str(tmp_path / "killed.lit.usda")) == read_bytes(expected)
        assert_same_composed(expected, str(tmp_path / "killed.lit.usda"), [float(t) for t in range(1, 13)])
    finally:
        client.close()
        cluster.close()


def _sampled_attributes(path: str) -> int:
    layer = Sdf.Layer.OpenAsAnonymous(path)
    return sum(1 for attribute in _attribute_specs(layer) if layer.ListTimeSamplesForPath(attribute.path) or attribute.HasDefaultValue())


def _attribute_specs(layer):
    found = []
    layer.Traverse(Sdf.Path.absoluteRootPath, lambda path: found.append(layer.GetAttributeAtPath(path)) if path.IsPropertyPath() else None)
    return [attribute for attribute in found if attribute]


def test_a_stitched_jobs_chunks_keep_their_samples_in_the_sidecar_only_and_a_lost_one_is_shaded_again(scenes, client, tmp_path):
    """Once the probe shows the join will be stitched, the other chunk files carry no samples (the
    join reads their sidecars); the output is still one process's bytes, and a rerun whose
    sidecar went missing shades that chunk again instead of reusing an empty file. Value clips
    keep the samples in the chunk files (they are the clips)."""
    from warp_light.distributed.tasks import sidecar_path

    scene = str(tmp_path / "moving.usda")
    shutil.copy(scenes["moving"], scene)
    expected = str(tmp_path / "one.usda")
    wl.shade_file(scene, expected, frames=FRAMES)
    output = str(tmp_path / "moving.lit.usda")
    keep = dict(frames=FRAMES, client=client, chunk=4, force_workers=True)
    # the chunks as the job plans them (a stitched join removes the chunk files afterwards)
    from warp_light.distributed import job as job_module

    jobs = [job_module.file_job(scene, output, [float(t) for t in range(1, 13)], False)]
    job_module._plan(jobs, ShadeOptions(), "displayColor", 4, 2)
    probe = run_chunk(jobs[0].chunks[0])
    job_module._decide_stitched_early(jobs, "auto", False, probe)
    assert jobs[0].join == "stitch"
    later = jobs[0].chunks[1]
    assert jobs[0].chunks[0].layer_samples and not later.layer_samples
    record = run_chunk(later)
    assert record["layer_samples"] is False and _sampled_attributes(later.path) == 0
    assert os.path.isfile(sidecar_path(later.path))
    os.unlink(sidecar_path(later.path))
    again = run_chunk(later)  # the values were only in the sidecar: shaded again, not reused
    assert not again["reused"] and os.path.isfile(sidecar_path(later.path))
    clips = [job_module.file_job(scene, output, [float(t) for t in range(1, 13)], False)]
    job_module._plan(clips, ShadeOptions(), "displayColor", 4, 2)
    job_module._decide_stitched_early(clips, "clips", False, probe)
    assert clips[0].join is None and all(spec.layer_samples for spec in clips[0].chunks)
    shade_files([scene], output, join="auto", **keep)
    with open(output, "rb") as produced, open(expected, "rb") as wanted:
        assert produced.read() == wanted.read()
