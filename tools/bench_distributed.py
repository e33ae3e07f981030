"""Benchmark warp_light.distributed: frames and files on 1, 2 and 4 local Dask workers.

Writes the measured section of docs/distributed.md (between its ``bench`` markers; machine,
date, tables). Run: ``python tools/bench_distributed.py`` (about 5 minutes on 2 quiet cores;
``--quick`` is a smoke test of a few seconds per step that writes to --output only when given).

* **Animation**: a moving 4,902-vertex shiny sphere over a static floor under 64 point lights
  (the lights make a frame's cost shading rather than the output's size), as many frames as make
  one process take ``--seconds`` (default 70, so that it is at least 60 with margin: the cost of
  a frame is the slope between a short and a longer run, and when the measured one process is
  short of 0.9 x the target the scene is scaled and measured again), as .usdc.
* **Asset folder**: static files of an 80k-vertex sphere and a floor under 16 lights, as many
  as make one process take a quarter of ``--seconds`` (or ``--files``), one frame each.

Each is run in one process (``shade_file`` / a loop of it), then with ``shade_files(workers=W)``
for W = 1, 2, 4 local worker processes (forced: the small-job check is off), as
``warp-light shade --workers W`` runs it: the job starts its cluster while the driver runs the
probe chunk. Reported: wall time (everything, the cluster's start included), speedup and
efficiency (one process's time / (W x the workers' time)), the cluster's start and its
workers' warm-up (imports; both overlap the probe) and how long the driver still waited for
them, each chunk's fixed cost (stage open, priming, the first frame's static meshes) and the
join (reading the chunks, writing the output).
The projection for N machines uses those measured costs and is labelled as one.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from pxr import Gf, UsdGeom  # noqa: E402

import warp_light as wl  # noqa: E402
import warp_light.pipeline  # noqa: E402,F401
from tools.support import bench  # noqa: E402
from warp_light.distributed import shade_files  # noqa: E402
from warp_light.usd import author  # noqa: E402

WRITER = "tools/bench_distributed.py"
SECTION = "bench"


def say(message: str) -> None:
    print(f"[bench distributed {time.strftime('%H:%M:%S')}] {message}", flush=True)


def build_animation(path: str, frames: int, segments: int, rings: int, lights: int = 64) -> str:
    """The animation scene (see the module docstring) with ``frames`` time codes."""
    stage = author.create_stage(path, up_axis="Y", default_prim="/World")
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(frames)
    floor = author.grid_xz(8.0, 8.0, 40, 40)
    mesh = author.define_mesh(stage, "/World/Floor", floor.points, floor.face_vertex_counts, floor.face_vertex_indices)
    author.set_normals_primvar(mesh, [(0.0, 1.0, 0.0)], "constant")
    sphere = author.uv_sphere(1.0, segments, rings)
    mover = author.define_mesh(stage, "/World/Mover", sphere.points, sphere.face_vertex_counts, sphere.face_vertex_indices)
    author.set_normals(mover, sphere.normals, "vertex")
    material = author.define_preview_material(stage, "/World/Looks/Shiny", {
        "diffuseColor": (0.4, 0.5, 0.7), "specularColor": (0.6, 0.6, 0.6), "useSpecularWorkflow": 1, "roughness": 0.3})
    author.bind_material(mover.GetPrim(), material)
    author.add_transform_ops(mover, translate=(0.0, 1.2, 0.0))
    translate = UsdGeom.Xformable(mover).GetOrderedXformOps()[0]
    for frame in range(1, frames + 1):
        angle = 2.0 * math.pi * frame / max(frames, 1)
        translate.Set(Gf.Vec3d(2.0 * math.cos(angle), 1.2, 2.0 * math.sin(angle)), frame)
    for index in range(lights):
        angle = 2.0 * math.pi * index / lights
        light = author.define_light(stage, f"/World/Light{index}", "SphereLight", intensity=0.05)
        author.add_transform_ops(light, translate=(4.0 * math.cos(angle), 3.0, 4.0 * math.sin(angle)))
    camera = author.define_camera(stage, "/World/Camera")
    author.add_transform_ops(camera, translate=(0.0, 3.0, 9.0))
    stage.GetRootLayer().Save()
    return path


def build_asset(path: str, index: int, segments: int, rings: int, lights: int = 16) -> str:
    """One static asset file: a sphere and a floor under ``lights`` lights (each file a little different)."""
    stage = author.create_stage(path, up_axis="Y", default_prim="/World")
    sphere = author.uv_sphere(1.0 + 0.01 * index, segments, rings)
    mesh = author.define_mesh(stage, "/World/Asset", sphere.points, sphere.face_vertex_counts, sphere.face_vertex_indices)
    author.set_normals(mesh, sphere.normals, "vertex")
    floor = author.grid_xz(6.0, 6.0, 30, 30)
    author.define_mesh(stage, "/World/Floor", floor.points, floor.face_vertex_counts, floor.face_vertex_indices)
    for light_index in range(lights):
        angle = 2.0 * math.pi * (light_index + 0.1 * index) / lights
        light = author.define_light(stage, f"/World/Light{light_index}", "SphereLight", intensity=0.1)
        author.add_transform_ops(light, translate=(3.0 * math.cos(angle), 2.5, 3.0 * math.sin(angle)))
    stage.GetRootLayer().Save()
    return path


def calibrated_animation(directory: str, target: float, segments: int, rings: int) -> tuple[int, float, str]:
    """(frames, one process's seconds, scene) for an animation whose one-process run takes about
    ``target`` seconds, and at least 0.9 x ``target``.

    A frame's cost is the slope between a short and a five times longer run (their difference
    leaves out the stage open, the first frame's static meshes and the kernels' loading, which
    a few frames' mean would spread over every frame: 8 frames overestimated it by a third);
    a measured one process short of 0.9 x the target scales the frames and is measured again.
    """
    short, long = (8, 40) if target < 10 else (40, 200)
    seconds = {}
    for count in (short, long):
        scene = build_animation(os.path.join(directory, f"calibrate{count}.usdc"), count, segments, rings)
        output = os.path.join(directory, f"calibrate{count}.lit.usdc")
        wl.shade_file(scene, output, frames=f"1:{count}")  # compiles or loads the kernels
        seconds[count] = bench.seconds(lambda: wl.shade_file(scene, output, frames=f"1:{count}"))
    per_frame = max((seconds[long] - seconds[short]) / (long - short), seconds[long] / long / 4, 1e-5)
    fixed = max(0.0, seconds[short] - per_frame * short)
    frames = max(24, min(40000, math.ceil((target - fixed) / per_frame)))
    for attempt in range(3):
        say(f"animation: {frames} frames of {segments * (rings - 1) + 2} + 1681 vertices (a frame {per_frame * 1e3:.2f} ms, "
            f"{fixed:.2f} s besides)")
        scene = build_animation(os.path.join(directory, f"animation{attempt}.usdc"), frames, segments, rings)
        output = os.path.join(directory, "animation.lit.usdc")
        one_process = bench.seconds(lambda: wl.shade_file(scene, output, frames=f"1:{frames}"))
        say(f"animation: one process {one_process:.1f} s")
        if one_process >= 0.9 * target or frames == 40000:
            return frames, one_process, scene
        frames = min(40000, math.ceil(frames * target / one_process))
    return frames, one_process, scene


def ratio(value: float) -> str:
    """A speedup or efficiency: two decimals, two significant digits below 0.1 (a quick run's
    tiny asset files on workers give 0.004, which two decimals would show as 0.00)."""
    return f"{value:.2f}" if value >= 0.1 else f"{value:.2g}"


def chunk_costs(summary) -> tuple[float, float]:
    """(median fixed seconds per chunk, median seconds per steady frame) from the chunk records."""
    fixed, steady = [], []
    for record in summary.chunk_records:
        frame_seconds = record.get("frame_seconds") or []
        total = record.get("shade_seconds", record["seconds"])
        if len(frame_seconds) > 1:
            per_frame = statistics.median(frame_seconds[1:])
            steady.append(per_frame)
            fixed.append(max(0.0, total - per_frame * (len(frame_seconds) - 1)))
        else:
            fixed.append(total)
    return (statistics.median(fixed) if fixed else 0.0, statistics.median(steady) if steady else 0.0)


def _fresh_output(output: str, workers: int) -> str:
    """An output of its own per worker count: the chunk files a run keeps beside its output
    (for a rerun to skip them) must not be reused by the next worker count's run (with equal
    chunk plans, it would only check them)."""
    if os.path.isdir(output):
        target = os.path.join(output, f"workers{workers}")
        os.makedirs(target, exist_ok=True)
        return target
    stem, extension = os.path.splitext(output)
    return f"{stem}{workers}{extension}"


def run_case(name: str, inputs: list[str], output, frames: str | None, one_process: float, worker_counts, results: list) -> None:
    for workers in worker_counts:
        say(f"{name}: {workers} worker(s)")
        target = _fresh_output(output, workers)
        started = time.perf_counter()
        summary = shade_files(inputs, target, frames=frames, workers=workers, force_workers=True)
        wall = time.perf_counter() - started
        if summary.chunks_reused:
            raise SystemExit(f"{name}, {workers} worker(s): {summary.chunks_reused} chunks reused from an earlier run: not a measurement")
        fixed, steady = chunk_costs(summary)
        cluster = summary.cluster or {}
        probe = summary.chunk_records[0]
        results.append({
            "case": name, "workers": workers, "wall": wall, "start": cluster.get("start") or 0.0,
            "warm": cluster.get("warm") or 0.0, "waited": cluster.get("waited") or 0.0,
            "probe": probe.get("shade_seconds", probe["seconds"]), "probe_frames": len(probe.get("frame_seconds") or [1]),
            "speedup": one_process / wall, "efficiency": one_process / (workers * wall), "chunks": summary.chunks,
            "chunk_fixed": fixed, "steady_frame": steady, "join": summary.join_seconds, "frames": summary.frames,
            "join_write": sum((record.get("steps") or {}).get("write", 0.0) for record in summary.join_records),
        })
        steps = ", ".join(f"{key} {value:.2f} s" for key, value in (summary.join_records[0].get("steps") or {}).items())
        say(f"{name}: {workers} worker(s): {wall:.1f} s (one process {one_process:.1f} s), cluster start {results[-1]['start']:.1f} s "
            f"+ warm {results[-1]['warm']:.1f} s (waited {results[-1]['waited']:.1f} s after the probe), "
            f"join {summary.join_seconds:.2f} s ({steps or 'one step'}; CPU "
            f"{sum(record.get('cpu_seconds', 0.0) for record in summary.join_records):.2f} s), chunks' CPU / wall "
            f"{sum(r.get('cpu_seconds', 0.0) for r in summary.chunk_records):.1f} / {sum(r['seconds'] for r in summary.chunk_records):.1f} s")


def projection(result: dict, frames: int, probe_frames: int, probe_seconds: float, cores: int) -> list[tuple[int, int, float]]:
    """(machines, workers, projected seconds) from one measured run's costs (see the docs)."""
    rows = []
    for machines in (1, 2, 4, 8, 16, 32):
        workers = machines * cores
        seconds = (probe_seconds + result["waited"] + result["chunk_fixed"]
                   + result["steady_frame"] * (frames - probe_frames) / workers + result["join"])
        rows.append((machines, workers, seconds))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a few seconds per step (a smoke test)")
    parser.add_argument("--seconds", type=float, default=None, help="one process's target time on the animation (default 70, quick 3)")
    parser.add_argument("--files", type=int, default=None, help="asset files (default: one process takes a quarter of --seconds)")
    parser.add_argument("--workers", default="1,2,4", help="worker counts (default 1,2,4)")
    parser.add_argument("--output", default=None, help="the report (default docs/distributed.md; quick: none unless given)")
    args = parser.parse_args(argv)
    target = args.seconds or (3.0 if args.quick else 70.0)
    worker_counts = [int(w) for w in args.workers.split(",")]
    segments, rings = (40, 20) if args.quick else (100, 50)
    asset_segments, asset_rings = (60, 30) if args.quick else (400, 200)
    output = args.output or (None if args.quick else str(ROOT / "docs" / "distributed.md"))
    machine = bench.machine_description(("numpy", "warp", "dask"))
    results: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="bench_distributed_") as directory:
        frames, one_process, scene = calibrated_animation(directory, target, segments, rings)
        run_case("animation", [scene], os.path.join(directory, "workers.lit.usdc"), f"1:{frames}", one_process, worker_counts,
                 results)

        asset_dir = os.path.join(directory, "assets")
        out_dir = os.path.join(directory, "assets_out")
        os.makedirs(asset_dir)
        os.makedirs(out_dir)
        probe_asset = build_asset(os.path.join(directory, "calibrate_asset.usdc"), 0, asset_segments, asset_rings)
        wl.shade_file(probe_asset, os.path.join(directory, "calibrate_asset.lit.usda"))
        per_file = bench.seconds(lambda: wl.shade_file(probe_asset, os.path.join(directory, "calibrate_asset.lit.usda")))
        file_count = args.files or max(4, min(400, math.ceil(target / 4 / max(per_file, 1e-3))))
        assets = [build_asset(os.path.join(asset_dir, f"asset_{i:03d}.usdc"), i, asset_segments, asset_rings)
                  for i in range(file_count)]
        say(f"assets: {file_count} files, one process")
        one_dir = os.path.join(directory, "assets_one_process")
        os.makedirs(one_dir)
        files_one_process = bench.seconds(lambda: [  # the same outputs (.lit.usda) as shade_files writes
            wl.shade_file(path, os.path.join(one_dir, os.path.basename(wl.pipeline.default_output_path(path)))) for path in assets])
        say(f"assets: one process {files_one_process:.1f} s")
        run_case("assets", assets, out_dir, None, files_one_process, worker_counts, results)

    animation = [r for r in results if r["case"] == "animation"]
    reference_run = max(animation, key=lambda r: r["workers"] if r["workers"] <= (machine["cores"] or 1) else 0)
    lines = [
        f"Measured by `python {' '.join([WRITER, *(argv if argv is not None else sys.argv[1:])])}` on {bench.machine_line(machine)}.",
        "",
        f"Animation: {frames} frames of {segments * (rings - 1) + 2 + 1681} vertices under 64 lights, one process "
        f"{one_process:.1f} s. Asset folder: {file_count} files of {asset_segments * (asset_rings - 1) + 2 + 961} vertices "
        f"under 16 lights, one process "
        f"{files_one_process:.1f} s. Wall times are the whole `shade_files(workers=W)` call, as `warp-light shade --workers W` "
        "runs it: the probe chunk run by the driver, the cluster's start and its workers' warm-up (both while the probe runs; "
        "*waited*: how long the driver still waited for them after it), the chunks and the join (*of which write*: "
        "`usd.write.write_output`, the write one process makes too). Efficiency = one process / (workers x wall).",
        "",
        "| case | workers | chunks | wall (s) | speedup | efficiency | probe (s) | cluster start (s) | warm-up (s) | waited (s) "
        "| fixed per chunk (s) | join (s) | of which write (s) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        lines.append(f"| {r['case']} | {r['workers']} | {r['chunks']} | {r['wall']:.1f} | {ratio(r['speedup'])}x | {ratio(r['efficiency'])} | "
                     f"{r['probe']:.2f} | {r['start']:.2f} | {r['warm']:.2f} | {r['waited']:.2f} | {r['chunk_fixed']:.2f} | "
                     f"{r['join']:.2f} | {r['join_write']:.2f} |")
    cores = machine["cores"] or 1
    probe_seconds, probe_frames = reference_run["probe"], reference_run["probe_frames"]
    lines += [
        "",
        f"Fixed costs: per worker, the cluster start ({statistics.median(r['start'] for r in results):.2f} s median) and its "
        f"imports ({statistics.median(r['warm'] for r in results):.2f} s), overlapping the probe; per chunk, the stage "
        f"open, the priming frame and its first frame's static meshes ({statistics.median(r['chunk_fixed'] for r in animation):.2f} s "
        f"on the animation); a steady frame {reference_run['steady_frame'] * 1e3:.1f} ms on {reference_run['workers']} worker(s).",
        "",
        "A call of fewer than 20,000 vertices runs in its calling thread (the engine's pool takes bigger ones, "
        "`engine.Parallelism`): the animation's frames use one core in one process, the assets' spheres all of them.",
        "",
        f"**Projection, not a measurement**: N machines of {cores} cores, one worker per core, one chunk per worker, from the "
        f"{reference_run['workers']}-worker run's measured costs: probe ({probe_seconds:.1f} s, {probe_frames} frames) + "
        "the wait for the workers after it + fixed per chunk + steady frame x frames / workers + join. It assumes the input and output on a shared file system "
        "as fast as the local disk, and a join that does not grow with the machines (the stitched join writes the whole "
        "output in one process: it is the floor).",
        "",
        "| machines | workers | projected wall (s) | projected speedup |",
        "|---:|---:|---:|---:|",
    ]
    for machines, workers, seconds in projection(reference_run, frames, probe_frames, probe_seconds, cores):
        lines.append(f"| {machines} | {workers} | {seconds:.1f} | {one_process / seconds:.2f}x |")
    body = "\n".join(lines)
    print(body)
    if output:
        if not bench.rewrite_marked_section(Path(output), SECTION, body, WRITER):
            raise SystemExit(f"{output}: no <!-- {SECTION}:begin --> / <!-- {SECTION}:end --> markers")
        say(f"wrote {output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
