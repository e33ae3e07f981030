"""Benchmark: the USD path against usd-core's own read and write (issue 14) -> docs/pipeline.md.

``shade_file`` (kernels warm, the same format in and out) is timed against the *usd-core floor*
measured in the same run: open the stage, read each mesh's points, topology and normals into
numpy, compute world transforms, write one colour primvar per mesh as overs into a new layer
of the same format, with as many colours as shade_file writes for that mesh and its
interpolation (``written_shapes`` of shade_file's output: faceVarying meshes get a colour per
face corner). The engine's own time (``ShadeStatistics.engine_seconds`` of the same runs, or
of serial ``overlap=False`` runs in the same rounds when the pipeline overlaps reading with
shading: ``serial_options``) is counted apart, because shading is the work itself, and so are the textures (the
``timings["textures"]`` of the same runs: decoding each texture file, once per run, and
averaging its images, which the floor does not do): the figure of merit is

    ratio = shade_file / (floor + engine + textures)        (issue 14's goal: at most 1.5)

Nothing is cached across shade_file calls (texture images live in one call's material cache),
so every round is as cold as a first call, apart from compiled kernels and usd-core's layer
registry of files it has opened.

Per stage (``ShadeSummary.timings``): open, scene (viewer, lights), read (geometry, materials,
engine inputs; "normals" is the part of it that normals take, measured by reading every mesh
with and without them), plan (culling and jobs), batch (engine calls made), shade (the engine),
assemble, write.

Workloads: a synthetic 16-mesh 1M-vertex .usdc scene (authored normals, 4 sphere lights), the
sample scenes (scenes/*.usda), every USD file of the assets in ../shared/assets, 100-frame
animations (one light moving; points animated: the floor then reads what varies only), and a
10M-vertex .usdc scene whose peak memory (ru_maxrss, in a child process) is set against its
input and output sizes.

Timing: ``shade_file`` and the floor alternate within each round (``tools/support/bench``'s
interleaved rounds), medians of the rounds; the machine line says how loaded it was.

    python tools/bench_pipeline.py                          # full run (a few minutes), writes docs/pipeline.md
    python tools/bench_pipeline.py --quick --out /tmp/p.md  # small sizes, seconds
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(REPO))

from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, Vt  # noqa: E402

import warp_light as wl  # noqa: E402
from tools.support import bench  # noqa: E402
from warp_light.usd import stage as usd_stage  # noqa: E402

SCENES = REPO / "scenes"
ASSETS = REPO.parent / "shared" / "assets"
#: Every USD file of the assets (relative to ASSETS), as tests/usd/test_real_assets.py lists them:
#: the root files and the ones they reference, payload or choose by variant (each one a stage of its own).
ASSET_ROOTS = tuple(
    str(path.relative_to(ASSETS)) for path in sorted(ASSETS.rglob("*.usd*")) if path.suffix in (".usd", ".usda", ".usdc", ".usdz")
) if ASSETS.is_dir() else ()
README = REPO / "README.md"
README_SECTION = "bench_pipeline"
GOAL = 1.5


def _quiet(_message: str) -> None:
    pass


# --------------------------------------------------------------------------------------
# Synthetic scenes


def _grid(side: int, wave: float = 0.0):
    xs = np.linspace(-1.0, 1.0, side)
    x, y = np.meshgrid(xs, xs)
    z = 0.1 * np.sin(3.0 * x + wave) * np.cos(3.0 * y)
    points = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1).astype(np.float32)
    index = np.arange(side * side, dtype=np.int32).reshape(side, side)
    corners = np.stack([index[:-1, :-1], index[:-1, 1:], index[1:, 1:], index[1:, :-1]], axis=-1).reshape(-1)
    return points, np.full((side - 1) ** 2, 4, dtype=np.int32), corners


def mesh_sides(meshes: int, side: int) -> list[int]:
    """Each grid's side: ``side`` - meshes/2 + its number, so that no two meshes share an array
    (.usdc stores equal arrays once: equal meshes would make the input unrealistically small)."""
    return [max(2, side - meshes // 2 + number) for number in range(meshes)]


def make_grid_scene(path: Path, meshes: int, side: int, *, frames: int = 0, animate: str | None = None) -> Path:
    """``meshes`` grids of about ``side`` x ``side`` points (``mesh_sides``; quads, authored
    +Z-ish vertex normals, subdivisionScheme none) in a 4-wide array, 4 sphere lights and a
    camera; ``animate`` "light" moves the first light over ``frames`` time codes, "points"
    animates the points."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    if animate:
        stage.SetStartTimeCode(1)
        stage.SetEndTimeCode(frames)
    for number, mesh_side in enumerate(mesh_sides(meshes, side)):
        points, counts, indices = _grid(mesh_side)
        normals = np.tile(np.array([0.001 * number, 0.0, 1.0], dtype=np.float32), (mesh_side * mesh_side, 1))
        mesh = UsdGeom.Mesh.Define(stage, f"/World/Mesh{number}")
        if animate == "points":
            attribute = mesh.CreatePointsAttr()
            for frame in range(1, frames + 1):
                attribute.Set(Vt.Vec3fArray.FromNumpy(_grid(mesh_side, wave=0.1 * frame)[0]), frame)
        else:
            mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(counts))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(indices))
        mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(normals))
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.AddTranslateOp().Set(Gf.Vec3d(3.0 * (number % 4), 3.0 * (number // 4), 0.0))
    for number in range(4):
        light = UsdLux.SphereLight.Define(stage, f"/World/Light{number}")
        light.CreateIntensityAttr(1.0)
        translate = light.AddTranslateOp()
        if animate == "light" and number == 0:
            for frame in range(1, frames + 1):
                translate.Set(Gf.Vec3d(0.1 * frame, 3.0, 3.0), frame)
        else:
            translate.Set(Gf.Vec3d(3.0 * number, 3.0 * number, 3.0))
    camera = UsdGeom.Camera.Define(stage, "/World/Camera")
    camera.AddTranslateOp().Set(Gf.Vec3d(5.0, 5.0, 20.0))
    stage.GetRootLayer().Save()
    return path


# --------------------------------------------------------------------------------------
# The usd-core floor


def _mesh_prims(stage: Usd.Stage):
    predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    return [prim for prim in Usd.PrimRange(stage.GetPseudoRoot(), predicate) if prim.IsA(UsdGeom.Mesh)]


def written_shapes(output_path: str, primvar: str = "primvars:displayColor") -> dict[str, tuple[int, str]]:
    """Per mesh path, (element count, interpolation) of the colour primvar a shade_file output
    holds (its default value, else its first time sample): what a fair floor writes."""
    layer = Sdf.Layer.FindOrOpen(output_path)
    layer.Reload()  # the file is rewritten each round: not the registry's older copy
    shapes = {}

    def visit(path):
        if not path.IsPropertyPath() or path.name != primvar:
            return
        spec = layer.GetAttributeAtPath(path)
        value = spec.default if spec.HasDefaultValue() else None
        if value is None:
            samples = layer.ListTimeSamplesForPath(path)
            value = layer.QueryTimeSample(path, samples[0]) if samples else None
        if value is not None:
            shapes[str(path.GetPrimPath())] = (len(value), str(spec.GetInfo("interpolation") or "vertex"))

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    return shapes


def floor_colours(input_path: str, times=None, shapes: dict | None = None) -> list[list[np.ndarray]]:
    """The values the floor writes, made before it is timed (numpy's random numbers are not
    usd-core's work): per mesh, one (N, 3) float32 array per time written (one for a single
    time), every array distinct, as shade_file's colours are when they change every frame (a
    crate file stores equal arrays once: the same array at every time would be a far smaller
    write than shade_file's).

    Args:
        shapes: ``written_shapes`` of shade_file's output for the same input: N is then the
            element count shade_file writes for the mesh (a face corner each when faceVarying,
            e.g. the bunny's 36,600 corners against its 7,783 points); else (or for a mesh it
            does not write) one colour per point.
    """
    stage = Usd.Stage.Open(input_path, Usd.Stage.LoadAll)
    default = Usd.TimeCode.Default() if not times else Usd.TimeCode(times[0])
    generator = np.random.default_rng(0)
    values = []
    for prim in _mesh_prims(stage):
        shape = (shapes or {}).get(str(prim.GetPath()))
        if shape is not None:
            count = shape[0]
        else:
            points = UsdGeom.Mesh(prim).GetPointsAttr().Get(default)
            count = 0 if points is None else len(points)
        values.append([generator.random((count, 3), dtype=np.float32) for _ in range(len(times) if times else 1)])
    return values


def floor_interpolations(input_path: str, shapes: dict | None) -> list[str | None]:
    """Per mesh of ``_mesh_prims`` (the floor's order), the interpolation shade_file writes, or None."""
    stage = Usd.Stage.Open(input_path, Usd.Stage.LoadAll)
    return [(shapes or {}).get(str(prim.GetPath()), (0, None))[1] for prim in _mesh_prims(stage)]


def floor(input_path: str, output_path: str, times=None, varying: str | None = None, colours=None,
          interpolations=None) -> None:
    """What usd-core alone needs (module docstring); over ``times``, only what varies is read
    again per time (``varying`` "points": the points; "light": the lights' transforms).

    Args:
        colours: ``floor_colours(input_path, times)``, made before the timing (made here when None).
        interpolations: per mesh, the interpolation to author on its primvar (``floor_interpolations``:
            shade_file's), or None (none authored).
    """
    if colours is None:
        colours = floor_colours(input_path, times)
    stage = Usd.Stage.Open(input_path, Usd.Stage.LoadAll)
    layer = Sdf.Layer.CreateNew(output_path)
    meshes = []
    default = Usd.TimeCode.Default() if not times else Usd.TimeCode(times[0])
    cache = UsdGeom.XformCache(default)
    for prim in _mesh_prims(stage):
        mesh = UsdGeom.Mesh(prim)
        points = mesh.GetPointsAttr().Get(default)
        np.asarray(mesh.GetFaceVertexCountsAttr().Get(default))
        np.asarray(mesh.GetFaceVertexIndicesAttr().Get(default))
        normals = mesh.GetNormalsAttr().Get(default)
        if normals is not None:
            np.asarray(normals)
        np.asarray(cache.GetLocalToWorldTransform(prim))
        meshes.append((prim.GetPath(), mesh, 0 if points is None else len(points)))
    with Sdf.ChangeBlock():
        specs = []
        for path, _, count in meshes:
            spec = Sdf.CreatePrimInLayer(layer, path)
            spec.specifier = Sdf.SpecifierOver
            specs.append(Sdf.AttributeSpec(spec, "primvars:displayColor", Sdf.ValueTypeNames.Color3fArray))
        for attribute, interpolation in zip(specs, interpolations or ()):
            if interpolation is not None:  # as shade_file's primvar: a faceVarying one must say so
                attribute.SetInfo(UsdGeom.Tokens.interpolation, interpolation)
        if not times:
            for attribute, values in zip(specs, colours):
                attribute.default = Vt.Vec3fArray.FromNumpy(values[0])
        else:
            lights = [prim for prim in stage.Traverse() if prim.HasAPI(UsdLux.LightAPI)]
            for frame, time_code in enumerate(times):
                if varying == "points":
                    for _, mesh, _ in meshes:
                        np.asarray(mesh.GetPointsAttr().Get(time_code))
                elif varying == "light":
                    frame_cache = UsdGeom.XformCache(time_code)
                    for light in lights:
                        np.asarray(frame_cache.GetLocalToWorldTransform(light))
                for attribute, values in zip(specs, colours):
                    layer.SetTimeSample(attribute.path, float(time_code), Vt.Vec3fArray.FromNumpy(values[frame]))
    layer.Save()


# --------------------------------------------------------------------------------------
# Measurements


@dataclass
class Row:
    name: str
    kind: str  # "scene", "sample", "asset", "frames"
    input_format: str
    meshes: int = 0
    vertices: int = 0
    lights: int = 0
    frames: int = 1
    shade_file: float = 0.0
    floor: float = 0.0
    engine: float = 0.0
    textures: float = 0.0
    normals: float = 0.0
    timings: dict = field(default_factory=dict)
    input_bytes: int = 0
    output_bytes: int = 0
    error: str | None = None

    @property
    def ratio(self) -> float:
        """shade_file / (floor + engine + textures): the textures' decode and means are counted apart, as the engine is."""
        work = self.floor + self.engine + self.textures
        return self.shade_file / work if work > 0 else float("nan")

    @property
    def issue_ratio(self) -> float:
        """shade_file / (floor + engine): issue 14's own figure, the textures' decode included in shade_file."""
        work = self.floor + self.engine
        return self.shade_file / work if work > 0 else float("nan")


def _output_extension(path: Path) -> str:
    """The same format out as in: .usda for text, .usdc for binary (a .usdz package writes .usdc)."""
    extension = path.suffix.lower()
    if extension in (".usda", ".usdc"):
        return extension
    if extension == ".usd":
        with open(path, "rb") as handle:
            return ".usd" if handle.read(8) == b"PXR-USDC" else ".usda"
    return ".usdc"


def normals_seconds(path: str, time=None) -> float:
    """Seconds that normals add to reading every mesh: read_mesh with them minus without."""
    stage = usd_stage.open_stage(path)
    time_code = Usd.TimeCode.Default() if time is None else Usd.TimeCode(time)
    cache = UsdGeom.XformCache(time_code)
    prims = list(usd_stage.iter_mesh_prims(stage, time_code))
    totals = []
    for with_normals in (True, False, True, False):
        started = time_module()
        for prim in prims:
            usd_stage.read_mesh(stage, prim, time_code, cache, warn=_quiet, normals=with_normals)
        totals.append(time_module() - started)
    return max(0.0, min(totals[0], totals[2]) - min(totals[1], totals[3]))


time_module = time.perf_counter


def serial_options() -> dict:
    """The shade_file keywords of the serial pipeline (``ShadeOptions.overlap`` False: no engine
    call shares the cores with reading or writing), or {} when the pipeline has no such option."""
    return {"overlap": False} if "overlap" in {field.name for field in dataclasses.fields(wl.ShadeOptions)} else {}


def measure(name: str, kind: str, path: Path, work: Path, rounds: int, frames=None, varying=None) -> Row:
    """shade_file and the floor on one input, interleaved rounds; medians.

    The engine's time is taken from serial runs (``serial_options``) in the same rounds, when the
    pipeline overlaps: an overlapped run's engine calls share the cores with reading, and their
    wall time is not the engine's own (it grows, and would flatter the ratio)."""
    extension = _output_extension(path)
    row = Row(name, kind, path.suffix.lstrip("."), input_bytes=_layer_stack_bytes(path))
    output, floor_output = work / f"{name}.lit{extension}", work / f"{name}.floor{extension}"
    serial_output = work / f"{name}.serial{extension}"
    times = None if frames is None else [float(t) for t in range(1, frames + 1)]
    summaries, serial_summaries = [], []
    serial = serial_options()

    def shade():
        summaries.append(wl.shade_file(str(path), str(output), frames=times, warn=_quiet))

    def shade_serial():
        serial_summaries.append(wl.shade_file(str(path), str(serial_output), frames=times, warn=_quiet, **serial))

    try:
        shade()  # warm: kernels compiled, files cached
        runs = {"shade_file": shade}
        if serial:
            shade_serial()
            runs["serial"] = shade_serial
        # a fair floor: per mesh as many colours as shade_file writes, with its interpolation
        shapes = written_shapes(str(output))
        colours, interpolations = floor_colours(str(path), times, shapes), floor_interpolations(str(path), shapes)
        runs["floor"] = lambda: floor(str(path), str(floor_output), times, varying, colours, interpolations)
        samples = bench.interleaved_rounds(runs, rounds)
    except Exception as error:  # an asset warp-light refuses is reported, not fatal
        row.error = " ".join(str(error).split())[:160]
        return row
    medians = bench.medians(samples)
    row.shade_file, row.floor = medians["shade_file"], medians["floor"]
    timed = summaries[1:]
    engine_runs = serial_summaries[1:] if serial else timed
    row.engine = float(np.median([summary.statistics.engine_seconds for summary in engine_runs]))
    row.textures = float(np.median([summary.timings.get("textures", 0.0) for summary in timed]))
    row.timings = {stage: float(np.median([summary.timings.get(stage, 0.0) for summary in timed])) for stage in timed[0].timings}
    row.meshes, row.vertices, row.lights, row.frames = timed[0].meshes, timed[0].vertices, timed[0].lights, timed[0].frames
    row.output_bytes = output.stat().st_size
    if frames is None:
        row.normals = normals_seconds(str(path))
    return row


def _layer_stack_bytes(path: Path) -> int:
    """The size of every layer file the stage opens (sublayers, references, payloads), or the file's."""
    try:
        stage = Usd.Stage.Open(str(path), Usd.Stage.LoadAll)
        files = {layer.realPath for layer in stage.GetUsedLayers() if layer.realPath}
        return sum(os.path.getsize(file) for file in files if os.path.isfile(file)) or path.stat().st_size
    except Exception:
        return path.stat().st_size


# --------------------------------------------------------------------------------------
# Peak memory (a child process per measurement: ru_maxrss is a process's peak)


def memory_child(mode: str, input_path: str, output_path: str) -> dict:
    """Peak RSS of one shade_file (or floor) after a warm-up, and the RSS it started from (bytes).

    The peak is reset after the warm-up (its kernel compilation's own peak is not the run's);
    where the OS cannot reset it, ``ru_maxrss`` of the whole process is reported."""
    options = {"batch": False} if mode == "shade_file, batch=False" else {}
    with tempfile.TemporaryDirectory() as directory:
        small = make_grid_scene(Path(directory) / "warm.usdc", 2, 8)
        if mode.startswith("shade_file"):
            wl.shade_file(str(small), str(Path(directory) / "warm.lit.usdc"), warn=_quiet, **options)
        else:
            floor(str(small), str(Path(directory) / "warm.floor.usdc"))
    colours = None if mode.startswith("shade_file") else floor_colours(input_path)  # made before the peak is reset
    resettable = bench.reset_peak_rss()
    baseline = bench.status_kib("VmRSS") * 1024 if resettable else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    started = time.perf_counter()
    if mode.startswith("shade_file"):
        wl.shade_file(input_path, output_path, warn=_quiet, **options)
    else:
        floor(input_path, output_path, colours=colours)
    seconds = time.perf_counter() - started
    peak = bench.status_kib("VmHWM") * 1024 if resettable else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return {"baseline": baseline, "peak": peak, "seconds": seconds, "output_bytes": os.path.getsize(output_path)}


#: The memory runs: the floor, shade_file, and shade_file without batching (no concatenated batch arrays).
MEMORY_MODES = ("floor", "shade_file", "shade_file, batch=False")


def measure_memory(path: Path, work: Path) -> dict:
    results = {}
    for number, mode in enumerate(MEMORY_MODES):
        output = work / f"memory.{number}.usdc"
        command = [sys.executable, str(Path(__file__).resolve()), "--memory-child", mode, str(path), str(output)]
        completed = subprocess.run(command, capture_output=True, text=True, check=True, env={**os.environ, "PYTHONPATH": str(REPO)})
        results[mode] = json.loads(completed.stdout.strip().splitlines()[-1])
    results["input_bytes"] = path.stat().st_size
    return results


# --------------------------------------------------------------------------------------
# Output format: what the default-format rule (usd.write.default_output_extension) weighs


def format_costs(vertex_counts: list[int], work: Path, rounds: int) -> list[tuple[int, str, float, int]]:
    """(vertices, extension, seconds, bytes) of exporting one colour primvar per mesh (16 meshes)
    as overs, in text and in crate."""
    results = []
    for vertices in vertex_counts:
        layer = Sdf.Layer.CreateAnonymous(".usda")
        generator = np.random.default_rng(0)
        with Sdf.ChangeBlock():
            for number in range(16):  # an array per mesh: crate stores equal arrays once
                spec = Sdf.CreatePrimInLayer(layer, f"/World/Mesh{number}")
                spec.specifier = Sdf.SpecifierOver
                colours = Vt.Vec3fArray.FromNumpy(generator.random((max(1, vertices // 16), 3), dtype=np.float32))
                Sdf.AttributeSpec(spec, "primvars:displayColor", Sdf.ValueTypeNames.Color3fArray).default = colours
        for extension in (".usda", ".usdc"):
            target = work / f"format{vertices}{extension}"
            seconds = bench.median_seconds(lambda target=target: layer.Export(str(target)), rounds)
            results.append((vertices, extension, seconds, target.stat().st_size))
    return results


def format_lines(costs) -> list[str]:
    lines = ["| vertices | .usda ms | .usda size | .usdc ms | .usdc size | text / crate time |", "|---:|---:|---:|---:|---:|---:|"]
    by_count: dict = {}
    for vertices, extension, seconds, size in costs:
        by_count.setdefault(vertices, {})[extension] = (seconds, size)
    for vertices, entry in by_count.items():
        (text_s, text_b), (crate_s, crate_b) = entry[".usda"], entry[".usdc"]
        lines.append(f"| {vertices:,} | {_ms(text_s)} | {_size(text_b)} | {_ms(crate_s)} | {_size(crate_b)} | {text_s / crate_s:.1f}x |")
    return lines


# --------------------------------------------------------------------------------------
# The report

STAGES = ("open", "scene", "read", "plan", "batch", "shade", "assemble", "write")


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:,.1f}"


def _size(count: int) -> str:
    return f"{count / 2**20:,.1f} MiB"


def table(rows: list[Row]) -> list[str]:
    lines = [
        "| workload | in | meshes | vertices | lights | frames | shade_file ms | floor ms | engine ms | textures ms | ratio |"
        " ratio, textures not counted apart |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        if row.error:
            lines.append(f"| {row.name} | .{row.input_format} | | | | | refused: {row.error} | | | | | |")
            continue
        lines.append(
            f"| {row.name} | .{row.input_format} | {row.meshes} | {row.vertices:,} | {row.lights} | {row.frames} | "
            f"{_ms(row.shade_file)} | {_ms(row.floor)} | {_ms(row.engine)} | {_ms(row.textures)} | **{row.ratio:.2f}** |"
            f" {row.issue_ratio:.2f} |"
        )
    return lines


def stage_table(rows: list[Row]) -> list[str]:
    lines = ["| workload | " + " | ".join(STAGES) + " | of read: normals | of read: textures |", "|---|" + "---:|" * (len(STAGES) + 2)]
    for row in rows:
        if row.error or not row.timings:
            continue
        lines.append(f"| {row.name} | " + " | ".join(_ms(row.timings.get(stage, 0.0)) for stage in STAGES)
                     + f" | {_ms(row.normals) if row.frames == 1 else '—'} | {_ms(row.textures)} |")
    return lines


def memory_lines(memory: dict, vertices: int) -> list[str]:
    inputs = memory["input_bytes"]
    lines = ["| run | seconds | peak RSS | peak above the run's start | output | (peak above start) / (input + output) |",
             "|---|---:|---:|---:|---:|---:|"]
    for mode in MEMORY_MODES:
        result = memory[mode]
        above = result["peak"] - result["baseline"]
        lines.append(f"| {mode} | {result['seconds']:.2f} | {_size(result['peak'])} | {_size(above)} | "
                     f"{_size(result['output_bytes'])} | {above / (inputs + result['output_bytes']):.2f} |")
    lines.append("")
    lines.append(f"{vertices:,} vertices; input {_size(inputs)} (.usdc). Each run is a child process that has imported "
                 "everything and shaded a small scene first (kernels compiled); its peak RSS (VmHWM) is reset then, and "
                 "the run's start is its RSS at that moment. Peak RSS counts the input file's pages usd-core maps and touches.")
    return lines


def write_report(rows: list[Row], memory: dict | None, memory_vertices: int, machine: dict, rounds: int, out: Path, quick: bool,
                 formats=None) -> None:
    scenes = [row for row in rows if row.kind != "frames"]
    frames = [row for row in rows if row.kind == "frames"]
    lines = [
        "# The USD path against usd-core's own read and write",
        "",
        "Written by `tools/bench_pipeline.py` (`warp-light bench pipeline`); do not edit by hand."
        + (" **Quick run (small sizes): not for publication.**" if quick else ""),
        "",
        f"Machine: {bench.machine_line(machine)}. Medians of {rounds} interleaved rounds, kernels warm. The machine "
        "may be shared: the load average above says how much; the ratios are measured side by side, in the same rounds.",
        "",
        "**ratio = shade_file / (usd-core floor + engine + textures)**, issue 14's figure (goal: at most "
        f"{GOAL}). The floor opens the stage, reads each mesh's points, topology and normals into numpy, computes "
        "world transforms and writes one colour primvar per mesh as overs into a new layer of the same format (as many "
        "colours as shade_file writes for the mesh, with its interpolation: a face corner each where shade_file's are "
        "faceVarying); the "
        + ("engine's time is the `ShadeStatistics.engine_seconds` of serial shade_file runs (`overlap=False`, "
           "interleaved in the same rounds: an overlapped run's engine calls share the cores with reading, so their "
           "wall time is not the engine's own), while shade_file ms is the default, overlapped run; textures is the "
           "default runs' " if serial_options() else
           "engine's time is the `ShadeStatistics.engine_seconds` of the same shade_file runs; textures is their ") +
        "`timings[\"textures\"]`: decoding each texture file (Pillow, once per call) and averaging its images, shading "
        "work the floor does not do, counted apart like the engine's. The last column is the issue's own formula, "
        "shade_file / (floor + engine), with the textures' decode inside shade_file (it differs only for textured "
        "assets). Nothing is cached across calls: each round "
        "decodes its textures again. Same format in and out (a .usdz package writes .usdc).",
        "",
        "## One time",
        "",
        *table(scenes),
        "",
        "### Per stage (ms; `ShadeSummary.timings`)",
        "",
        "open: the stage; scene: viewer and lights; read: every mesh's geometry, materials and engine inputs "
        "(normals, textures: the parts of read that normals and textures take); plan: culling and jobs; batch: engine calls made; shade: "
        "the engine; assemble: colours per mesh; write: the output layer.",
        "",
        *stage_table(scenes),
        "",
        "## Frames",
        "",
        "Over the frame range, the floor reads what varies only (points, or the lights' transforms) and writes "
        "one colour time sample per mesh and frame, each a distinct array as shade_file's are (crate stores equal "
        "arrays once); shade_file reuses what does not vary (pipeline/frames.py). The floor's values are made "
        "before it is timed: it pays usd-core's conversions (`Vt.Vec3fArray.FromNumpy`) and writes only.",
        "",
        *table(frames),
        "",
        *stage_table(frames),
        "",
    ]
    if formats:
        lines += ["## Output format", "",
                  "The default output (`usd.write.default_output_extension`) is text only for a text input of at most "
                  "4 MiB (about 50,000 vertices of mesh data), binary otherwise: the cost of exporting one colour "
                  "primvar per mesh (16 meshes) as overs in each format:", "", *format_lines(formats), ""]
    if memory is not None:
        lines += ["## Peak memory", "", *memory_lines(memory, memory_vertices), ""]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines))


def readme_section(rows: list[Row], machine: dict) -> str:
    headline = next((row for row in rows if row.kind == "scene" and not row.error), None)
    if headline is None:
        return ""
    return (f"`shade_file` on {headline.vertices:,} vertices in {headline.meshes} meshes (.usdc, {headline.lights} lights): "
            f"{_ms(headline.shade_file)} ms against usd-core's own read and write {_ms(headline.floor)} ms plus the engine's "
            f"{_ms(headline.engine)} ms: **{headline.ratio:.2f}x** (goal {GOAL}x; {machine['date']}, docs/pipeline.md).")


# --------------------------------------------------------------------------------------


#: The workloads ``--only`` chooses from: the 1M-vertex scene, the sample scenes, the assets, the two
#: 100-frame animations, the 10M-vertex peak memory and the output-format costs.
WORKLOADS = ("scene", "samples", "assets", "light", "points", "memory", "formats")


def _workloads(text: str) -> frozenset:
    names = frozenset(name.strip() for name in text.split(",") if name.strip())
    unknown = sorted(names - set(WORKLOADS))
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"unknown workload(s) {', '.join(unknown) or text!r}; choose from {', '.join(WORKLOADS)}")
    return names


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bench_pipeline", description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (seconds): for checking the tool, not for numbers")
    parser.add_argument("--rounds", type=int, default=None, help="timing rounds (default 5, quick 1)")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "pipeline.md", help="the report (default docs/pipeline.md)")
    parser.add_argument("--no-memory", action="store_true", help="skip the 10M-vertex peak-memory run")
    parser.add_argument("--only", type=_workloads, default=None, metavar="NAME[,NAME]",
                        help=f"run only these workloads, of {', '.join(WORKLOADS)} (for A/B timings; the report then "
                             "holds only them)")
    parser.add_argument("--readme", action=argparse.BooleanOptionalAction, default=None,
                        help="put the headline into README.md (default: on for a full run to docs/pipeline.md)")
    parser.add_argument("--memory-child", nargs=3, metavar=("MODE", "INPUT", "OUTPUT"), help=argparse.SUPPRESS)
    return parser


def main(argv: list[str] | None = None) -> int:
    arguments = build_parser().parse_args(argv)
    if arguments.memory_child:
        print(json.dumps(memory_child(*arguments.memory_child)))
        return 0
    quick = arguments.quick
    rounds = arguments.rounds or (1 if quick else 5)
    rows: list[Row] = []
    memory, memory_vertices = None, 0
    with tempfile.TemporaryDirectory() as directory:
        work = Path(directory)
        wanted = arguments.only or frozenset(WORKLOADS)
        if arguments.no_memory:
            wanted = wanted - {"memory"}
        side = 20 if quick else 250  # 16 meshes of 242^2 ... 257^2: 996,344 vertices
        if "scene" in wanted:
            big = make_grid_scene(work / "grid16.usdc", 16, side)
            rows.append(measure(f"16 meshes, {sum(s * s for s in mesh_sides(16, side)):,} vertices", "scene", big, work, rounds))
        if "samples" in wanted:
            for scene in sorted(SCENES.glob("*.usda")) if not quick else sorted(SCENES.glob("*.usda"))[:1]:
                if not scene.name.endswith(".lit.usda"):
                    rows.append(measure(scene.stem, "sample", scene, work, rounds))
        if "assets" in wanted:
            for asset in ASSET_ROOTS[: 1 if quick else None]:
                if (ASSETS / asset).is_file():
                    rows.append(measure(Path(asset).stem, "asset", ASSETS / asset, work, rounds))
        frame_count, frame_side = (4, 8) if quick else (100, 64)
        for varying in ("light", "points"):
            if varying not in wanted:
                continue
            scene = make_grid_scene(work / f"frames_{varying}.usdc", 16, frame_side, frames=frame_count, animate=varying)
            label = "one light moves" if varying == "light" else "points animated"
            rows.append(measure(f"{label}, {sum(s * s for s in mesh_sides(16, frame_side)):,} vertices", "frames", scene, work, max(1, rounds // 2),
                                frames=frame_count, varying=varying))
        if "memory" in wanted:
            memory_side = 30 if quick else 791  # 16 meshes of 783^2 ... 798^2: 10,003,000 vertices
            memory_vertices = sum(s * s for s in mesh_sides(16, memory_side))
            large = make_grid_scene(work / "grid16_large.usdc", 16, memory_side)
            memory = measure_memory(large, work)
        formats = None
        if "formats" in wanted:
            formats = format_costs([1_000, 10_000] if quick else [10_000, 100_000, 1_000_000], work, rounds)
    machine = bench.machine_description(("numpy", "warp", "pxr"))
    write_report(rows, memory, memory_vertices, machine, rounds, arguments.out, quick, formats)
    default_out = arguments.out.resolve() == (REPO / "docs" / "pipeline.md").resolve()
    if arguments.readme or (arguments.readme is None and default_out and not quick and arguments.only is None):
        if not bench.rewrite_marked_section(README, README_SECTION, readme_section(rows, machine), "tools/bench_pipeline.py"):
            print(f"README.md has no {README_SECTION} markers: not updated", file=sys.stderr)
    print("\n".join(table(rows)))
    print(f"written: {arguments.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
