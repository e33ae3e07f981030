"""Benchmark: what specialization buys (issue 6), the specialized path against everything enabled.

The specialized path is warp-light's default: exact light culling per mesh, a kernel with only
the terms each mesh needs, meshes sharing a kernel and lights batched into one engine call,
and over frames unchanged meshes shaded once. The comparison path is the same engine with
everything enabled (``specialize=False``): every term compiled in, every light evaluated at
every vertex, one engine call per mesh side, every frame recomputed. Both give the same
colours (within 1e-6; tests/test_specialize.py).

Workloads: each sample scene (scenes/*.usda, one time), and synthetic scenes: one distant
light on a 1M-vertex mesh (array API); 8 spotlights of which 7 miss a 250k-vertex grid (USD);
1000 small meshes (64 vertices) with 10 materials and 2 lights (USD); 100 frames of 10 meshes
of which only one spotlight moves, and reaches one mesh (USD, ``shade_file``).

Timing: each workload once per round in each mode, the modes alternating and the rounds
interleaved across workloads so that the machine's noise falls on all alike; medians. The
compile cost is measured in subprocesses: "cold" with a fresh, empty Warp kernel cache
(``wp.config.kernel_cache_dir`` set to a temporary directory), "cached" with that directory
filled by the cold run; each is the first run of a workload in the process minus its second.
Workloads run in order in one process, so a kernel an earlier workload compiled is reused.

    python tools/bench_specialize.py                       # full sizes (minutes), writes docs/specialization.md
    python tools/bench_specialize.py --quick --out /tmp/s.md   # small sizes, seconds
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(REPO))

import warp_light as wl  # noqa: E402
from tools.support import bench  # noqa: E402
from warp_light.pipeline import ShadeStatistics  # noqa: E402
from warp_light.usd import author  # noqa: E402

SCENES = REPO / "scenes"


def _quiet(_message: str) -> None:
    pass


# --------------------------------------------------------------------------------------
# Workloads


@dataclass
class Workload:
    """One thing to time in both modes.

    Attributes:
        name: the row's name.
        description: what it is, for the table.
        vertices: vertices shaded per run (all frames together).
        run: run(specialize) shades it once; returns the USD path's engine calls (its
            ShadeStatistics), or None for the array API.
    """

    name: str
    description: str
    vertices: int
    run: Callable[[bool], int | None]


def _array_api(_colours) -> None:
    """What an array-API run returns: no USD engine calls to count (the colours are dropped)."""
    return None


def _shade_stage(stage, specialize: bool) -> int:
    """shade_stage once; the number of engine calls it made."""
    statistics = ShadeStatistics()
    wl.shade_stage(stage, specialize=specialize, warn=_quiet, statistics=statistics)
    return statistics.engine_calls


def _grid_mesh(stage, path: str, size: int, origin=(0.0, 0.0, 0.0), spacing: float = 1.0, material=None):
    """A size x size grid of points in z = origin z, quads, +Z vertex normals (subdivisionScheme not authored)."""
    grid = author.grid_xy(size, size, spacing, origin)
    mesh = author.define_mesh(stage, path, grid.points, grid.face_vertex_counts, grid.face_vertex_indices, subdivision_scheme=None)
    author.set_normals(mesh, grid.normals, "vertex")
    if material is not None:
        author.bind_material(mesh, material)
    return mesh


def _material(stage, path: str, diffuse, specular=(0.3, 0.3, 0.3), shininess=24.0):
    material = author.define_preview_material(stage, path, {"diffuseColor": diffuse})
    author.set_gl_material(material, specular=specular, shininess=shininess)
    return material


def _spot(stage, path: str, position, rotate_x: float, cone: float):
    light = author.define_light(stage, path, "SphereLight")
    author.add_transform_ops(light, translate=position, rotate_xyz=(rotate_x, 0.0, 0.0))
    author.apply_shaping(light, cone_angle=cone, focus=4.0)
    return light


def _camera(stage, position):
    author.add_transform_ops(author.define_camera(stage, "/Camera"), translate=position)


def distant_on_big_mesh(quick: bool) -> Workload:
    count = 20_000 if quick else 1_000_000
    rng = np.random.default_rng(1)
    positions = rng.uniform(-5.0, 5.0, (count, 3))
    normals = rng.normal(size=(count, 3))
    lights = [wl.Light(position=(0.3, 0.5, 1.0, 0.0), diffuse=(0.9, 0.9, 0.9), specular=(0.0, 0.0, 0.0))]
    material = wl.Material(ambient=(0.2, 0.2, 0.2), diffuse=(0.8, 0.6, 0.4))
    return Workload(
        "distant light, big mesh", f"1 distant light (diffuse only) on {count:,} vertices, array API (wl.shade)", count,
        lambda specialize: _array_api(wl.shade(positions, normals, lights, material, specialize=specialize)),
    )


def spots_that_miss(quick: bool) -> Workload:
    from pxr import Usd

    size = 60 if quick else 500
    stage = Usd.Stage.CreateInMemory()
    _camera(stage, (size / 2, size / 2, size))
    _grid_mesh(stage, "/Grid", size, spacing=1.0, material=_material(stage, "/Look", (0.7, 0.7, 0.7)))
    centre = size / 2
    _spot(stage, "/Spot0", (centre, centre, size / 4), 0.0, 30.0)  # points down (-Z) at the grid
    for index in range(1, 8):  # beside the grid or pointing away: their cones miss it
        if index % 2:
            _spot(stage, f"/Spot{index}", (centre + (index + 1) * size, centre, size / 4), 0.0, 20.0)
        else:
            _spot(stage, f"/Spot{index}", (centre + index, centre, size / 4), 180.0, 40.0)
    return Workload(
        "8 spots, 7 miss", f"8 spotlights, 7 of whose cones miss a {size * size:,}-vertex grid (USD)", size * size,
        lambda specialize: _shade_stage(stage, specialize),
    )


def spots_that_miss_engine(quick: bool) -> Workload:
    """The same 8 spots on the same grid through the array API: culling + the kept light's kernel
    against every light evaluated (no USD reading in the time)."""
    from warp_light.culling import DeferredBounds, cull_lights

    size = 60 if quick else 500
    xs = np.arange(size, dtype=np.float64)
    x, y = np.meshgrid(xs, xs)
    positions = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    normals = np.tile([0.0, 0.0, 1.0], (positions.shape[0], 1))
    centre = size / 2
    down, up = (0.0, 0.0, -1.0), (0.0, 0.0, 1.0)

    def spot(position, direction, cone):
        return wl.Light(position=(*position, 1.0), spot_direction=direction, spot_cutoff=cone, spot_exponent=4.0)

    lights = [spot((centre, centre, size / 4), down, 30.0)]
    for index in range(1, 8):
        if index % 2:
            lights.append(spot((centre + (index + 1) * size, centre, size / 4), down, 20.0))
        else:
            lights.append(spot((centre + index, centre, size / 4), up, 40.0))
    material = wl.Material(specular=(0.3, 0.3, 0.3), shininess=24.0)

    def run(specialize: bool) -> None:
        if not specialize:
            return _array_api(wl.shade(positions, normals, lights, material, specialize=False))
        kept = cull_lights(DeferredBounds(positions, normals), lights, material).kept  # as the pipeline culls
        return _array_api(wl.shade(positions, normals, list(kept), material))

    return Workload(
        "8 spots, 7 miss (engine)", f"the same 8 spotlights on the {size * size:,}-vertex grid, array API: "
        "culling (bounds included in the time) + wl.shade against every light evaluated", size * size, run,
    )


def many_small_meshes_engine(quick: bool) -> Workload:
    """1000 meshes of 64 vertices with 10 materials through the array API: one call over the
    concatenated meshes with a material index (what batching does) against one call per mesh."""
    count = 100 if quick else 1000
    rng = np.random.default_rng(2)
    materials = [wl.Material(ambient=tuple(c), diffuse=tuple(c), specular=(0.3, 0.3, 0.3), shininess=24.0)
                 for c in rng.uniform(0.2, 0.9, (10, 3))]
    grid = np.stack(np.meshgrid(np.arange(8.0), np.arange(8.0)), axis=-1).reshape(-1, 2)
    meshes = [np.column_stack([grid + (10.0 * (i % 32), 10.0 * (i // 32)), np.zeros(64)]) for i in range(count)]
    normals = np.tile([0.0, 0.0, 1.0], (64, 1))
    lights = [wl.Light(position=(0.0, 0.34, 0.94, 0.0), diffuse=(0.8,) * 3, specular=(0.8,) * 3),
              wl.Light(position=(40.0, 40.0, 30.0, 1.0), diffuse=(0.5,) * 3, specular=(0.5,) * 3)]

    def run(specialize: bool) -> None:
        if not specialize:
            return _array_api([wl.shade(points, normals, lights, materials[i % 10], specialize=False) for i, points in enumerate(meshes)])
        index = np.repeat(np.arange(count) % 10, 64)
        return _array_api(wl.shade(np.concatenate(meshes), np.tile(normals, (count, 1)), lights, materials, material_index=index))

    return Workload(
        f"{count} small meshes (engine)", f"{count} meshes of 64 vertices, 10 materials, array API: one batched call "
        "(concatenated, material index) against one call per mesh", count * 64, run,
    )


def many_small_meshes(quick: bool) -> Workload:
    from pxr import Usd

    count = 100 if quick else 1000
    stage = Usd.Stage.CreateInMemory()
    _camera(stage, (50, 50, 200))
    rng = np.random.default_rng(2)
    materials = [_material(stage, f"/Looks/M{i}", tuple(rng.uniform(0.2, 0.9, 3))) for i in range(10)]
    columns = int(np.ceil(np.sqrt(count)))
    for index in range(count):
        origin = (10.0 * (index % columns), 10.0 * (index // columns), 0.0)
        _grid_mesh(stage, f"/Meshes/M{index}", 8, origin=origin, spacing=1.0, material=materials[index % 10])
    author.add_transform_ops(author.define_light(stage, "/Sun", "DistantLight", intensity=0.8), rotate_xyz=(-20.0, 0.0, 0.0))
    author.add_transform_ops(author.define_light(stage, "/Lamp", "SphereLight", intensity=0.5), translate=(40, 40, 30))
    return Workload(
        "1000 small meshes" if not quick else f"{count} small meshes",
        f"{count} meshes of 64 vertices, 10 materials, a distant and a point light (USD)", count * 64,
        lambda specialize: _shade_stage(stage, specialize),
    )


def frames_one_light_moves(quick: bool, directory: Path) -> Workload:
    from pxr import Gf, Usd, UsdGeom

    frames, meshes, size = (4, 3, 20) if quick else (100, 10, 40)
    path = directory / "frames.usda"
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(frames)
    _camera(stage, (meshes * size / 2, size / 2, 100))
    look = _material(stage, "/Look", (0.6, 0.6, 0.6))
    for index in range(meshes):
        _grid_mesh(stage, f"/Meshes/M{index}", size, origin=(index * (size + 5.0), 0.0, 0.0), material=look)
    author.define_light(stage, "/Sun", "DistantLight", intensity=0.6)
    author.add_transform_ops(author.define_light(stage, "/Lamp", "SphereLight", intensity=0.4), translate=(meshes * size / 2, size / 2, 20))
    moving = _spot(stage, "/Moving", (size / 2, size / 2, size / 2), 0.0, 25.0)  # over the first mesh only
    translate = UsdGeom.Xformable(moving).GetOrderedXformOps()[0]
    for frame in range(1, frames + 1):
        translate.Set(Gf.Vec3d(size / 2 + 0.1 * frame, size / 2, size / 2), frame)
    stage.GetRootLayer().Save()
    output = directory / "frames.lit.usda"
    return Workload(
        f"{frames} frames, one light moves",
        f"{frames} frames of {meshes} meshes ({size * size} vertices each); only a spotlight over one mesh moves (shade_file)",
        frames * meshes * size * size,
        lambda specialize: wl.shade_file(path, output, frames=f"1:{frames}", specialize=specialize, warn=_quiet).engine_calls,
    )


def sample_scene(path: Path) -> Workload:
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(path))
    vertices = sum(len(UsdGeom.Mesh(prim).GetPointsAttr().Get() or ()) for prim in stage.Traverse() if prim.IsA(UsdGeom.Mesh))
    return Workload(
        path.name, f"sample scene {path.name}, one time (USD)", vertices,
        lambda specialize: _shade_stage(stage, specialize),
    )


def workloads(quick: bool, directory: Path) -> list[Workload]:
    scenes = sorted(path for path in SCENES.glob("*.usda") if ".lit." not in path.name)
    return [sample_scene(path) for path in scenes] + [
        distant_on_big_mesh(quick),
        spots_that_miss(quick),
        spots_that_miss_engine(quick),
        many_small_meshes(quick),
        many_small_meshes_engine(quick),
        frames_one_light_moves(quick, directory),
    ]


# --------------------------------------------------------------------------------------
# Timing


@dataclass
class Row:
    """The measurements of one workload (seconds; None where not measured)."""

    name: str
    description: str
    vertices: int
    specialized: float = 0.0
    everything: float = 0.0
    calls_specialized: int = 0
    calls_everything: int = 0
    compile_cold: dict = field(default_factory=dict)  # mode -> seconds
    compile_cached: dict = field(default_factory=dict)

    @property
    def speedup(self) -> float:
        return self.everything / self.specialized


def time_workloads(items: list[Workload], rounds: int) -> list[Row]:
    rows = [Row(item.name, item.description, item.vertices) for item in items]
    for item, row in zip(items, rows):  # warm up (compile) and count engine calls
        for specialize in (True, False):
            calls = item.run(specialize)
            calls = 0 if calls is None else calls  # None: the array API
            if specialize:
                row.calls_specialized = calls
            else:
                row.calls_everything = calls
    runs = {(item.name, specialize): (lambda item=item, specialize=specialize: item.run(specialize))
            for item in items for specialize in (True, False)}
    times = bench.medians(bench.interleaved_rounds(runs, rounds, order="alternate"))
    for row in rows:
        row.specialized = times[(row.name, True)]
        row.everything = times[(row.name, False)]
    return rows


#: --quick measures the compile cost of this workload only (a cold compile takes seconds per kernel).
QUICK_COMPILE_WORKLOAD = "distant light, big mesh"


def _warm_up_cache() -> None:
    """Compile and run a trivial kernel, so that later first runs time only their own kernels."""
    import warp as wp

    @wp.kernel(module="unique")
    def warm_up(values: wp.array(dtype=float)):
        values[wp.tid()] = values[wp.tid()] + 1.0

    wp.launch(warm_up, dim=1, inputs=[wp.zeros(1, dtype=float, device="cpu")], device="cpu")


def compile_child(mode: str, cache_dir: str, quick: bool) -> dict:
    """In a subprocess: first and second run of each workload with Warp's cache at ``cache_dir``."""
    import warp as wp

    wp.config.kernel_cache_dir = cache_dir
    wp.init()  # Warp's own start-up is not the kernels' compile cost,
    _warm_up_cache()  # nor is its one-time setup of a new cache directory
    specialize = mode == "specialized"
    with tempfile.TemporaryDirectory() as directory:
        items = workloads(quick, Path(directory))
        result = {}
        for item in items:
            if quick and item.name != QUICK_COMPILE_WORKLOAD:
                continue
            first = bench.seconds(lambda: item.run(specialize))
            second = bench.seconds(lambda: item.run(specialize))
            result[item.name] = max(first - second, 0.0)
    return result


def measure_compile(quick: bool) -> dict:
    """{(state, mode): {workload: seconds}} for state cold/cached, mode specialized/everything."""
    measured = {}
    for mode in ("specialized", "everything"):
        with tempfile.TemporaryDirectory(prefix="warp-cache-") as cache_dir:
            for state in ("cold", "cached"):  # the cold run fills the cache the cached run reads
                command = [sys.executable, str(Path(__file__).resolve()), "--compile-child", mode, cache_dir]
                if quick:
                    command.append("--quick")
                done = subprocess.run(command, capture_output=True, text=True, check=True)
                measured[(state, mode)] = json.loads(done.stdout.strip().splitlines()[-1])
    return measured


# --------------------------------------------------------------------------------------
# Report


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.1f}" if seconds < 10 else f"{seconds * 1e3:.0f}"


def _s(seconds) -> str:
    return "–" if seconds is None else f"{seconds:.2f}"


def table(rows: list[Row]) -> list[str]:
    lines = [
        "| workload | vertices | specialized (ms) | everything enabled (ms) | speedup | engine calls (spec. / all) "
        "| compile cold, s (spec. / all) | compile cached, s (spec. / all) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        lines.append(
            f"| {row.name} | {row.vertices:,} | {_ms(row.specialized)} | {_ms(row.everything)} | {row.speedup:.2f}x "
            + (f"| {row.calls_specialized} / {row.calls_everything} " if row.calls_everything else "| – (array API) ")
            + f"| {_s(row.compile_cold.get('specialized'))} / {_s(row.compile_cold.get('everything'))} "
            f"| {_s(row.compile_cached.get('specialized'))} / {_s(row.compile_cached.get('everything'))} |"
        )
    return lines


def write_report(rows: list[Row], machine: dict, rounds: int, path: Path, quick: bool) -> None:
    lines = [
        "# Specialization: what it buys",
        "",
        "Written by `python tools/bench_specialize.py" + (" --quick" if quick else "") + "` (also `warp-light bench specialize`; do not edit by hand).",
        "",
        "The specialized path (the default) culls lights exactly per mesh, compiles only the terms each",
        "mesh needs, shades meshes that share a kernel and lights in one engine call, and over frames",
        "shades a mesh again only when its inputs changed. The comparison is the same engine with",
        "everything enabled (`specialize=False`): every term compiled in, every light evaluated at every",
        "vertex, one engine call per mesh side, every frame recomputed. Colours agree bit for bit except",
        "where meshes are batched: a batch rebases its positions on its own centre, so float32 positions",
        "round differently (at most 5.1e-6 measured, bunny.usda's specular; asserted within 1e-5, the",
        "engine's fp32 tolerance against the float64 reference; tests/test_specialize.py).",
        "",
        f"- Machine: {machine['cpu']}, {machine['cores']} cores; shared and noisy, so read the ratios.",
        f"- Date: {machine['date']}; Python {machine['python']}, Warp {machine['versions'].get('warp')};"
        f" load average at the end {machine['load_average'][0]}.",
        f"- Times: medians of {rounds} interleaved rounds (both modes each round, alternating which goes first), after a warm-up run.",
        "- Compile: the first run of a workload in a fresh process minus its second run, with an empty",
        "  Warp kernel cache (cold) and with the cache the cold run filled (cached). Workloads run in the",
        "  order of the table in one process, so a kernel compiled for an earlier row is not counted again."
        + (f" (--quick: only for \"{QUICK_COMPILE_WORKLOAD}\".)" if quick else ""),
        "",
        *table(rows),
        "",
        "## Reading the numbers",
        "",
        "- The array-API rows isolate the engine: the kernel with only the needed terms (one distant",
        "  light: no spot, attenuation, local viewer or specular code), the culled lights left out, and",
        "  one call over concatenated meshes instead of one per mesh (the per-call overhead dominates",
        "  64-vertex meshes).",
        "- The USD rows include reading the stage (points, topology, face and vertex normals, materials),",
        "  which the two modes share and which dominates the sample scenes (2k-40k vertices) and the",
        "  250k-vertex grid; there the bounds, culling and planning of the specialized path (a profile",
        "  of animated_light.usda: about 0.2 ms per mesh) roughly cancel what they save.",
        "- Over frames, a mesh whose inputs do not change is read and shaded once: the gain grows with",
        "  the number of frames and of static meshes.",
        "",
        "## Workloads",
        "",
        *[f"- **{row.name}**: {row.description}." for row in rows],
        "",
        "## How exact culling works",
        "",
        "See warp_light/culling.py: a light is dropped from a mesh only when its contribution is exactly",
        "zero at every vertex as the kernel computes it (light linking, black products, a spot cone that",
        "cannot reach the mesh's bounding sphere or box, or n . VP <= 0 provable from the normals' cone",
        "and per-axis bounds for a light with zero ambient), with margins for the kernel's rounding.",
        "",
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    path.with_suffix(".json").write_text(
        json.dumps({"machine": machine, "rounds": rounds, "quick": quick, "rows": [asdict(row) | {"speedup": row.speedup} for row in rows]}, indent=2)
    )


README = REPO / "README.md"
#: The README's section between <!-- bench_specialize:begin ... --> and <!-- bench_specialize:end -->.
README_SECTION = "bench_specialize"


def readme_section(rows: list[Row], machine: dict) -> str:
    """The README's table (time columns only; the report has the rest)."""
    return "\n".join([
        f"Specialized path against everything enabled ({machine['cpu']}, {machine['cores']} cores, {machine['date']}; "
        "details in [docs/specialization.md](docs/specialization.md)):",
        "",
        "| workload | specialized (ms) | everything enabled (ms) | speedup |",
        "|---|---:|---:|---:|",
        *[f"| {row.name} | {_ms(row.specialized)} | {_ms(row.everything)} | {row.speedup:.2f}x |" for row in rows],
    ])


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bench_specialize", description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (a smoke test of seconds)")
    parser.add_argument("--rounds", type=int, default=None, help="interleaved rounds (default 5, quick 1)")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "specialization.md", help="the Markdown report (JSON beside it)")
    parser.add_argument("--no-compile", dest="compile", action="store_false", help="skip the compile-time subprocesses")
    parser.add_argument("--readme", action=argparse.BooleanOptionalAction, default=None,
                        help="put the table into README.md (default: on for a full run to docs/specialization.md)")
    parser.add_argument("--compile-child", nargs=2, metavar=("MODE", "CACHE_DIR"), help=argparse.SUPPRESS)
    return parser


def main(argv: list[str] | None = None) -> int:
    arguments = build_parser().parse_args(argv)
    if arguments.compile_child:
        mode, cache_dir = arguments.compile_child
        print(json.dumps(compile_child(mode, cache_dir, arguments.quick)))
        return 0
    rounds = arguments.rounds or (1 if arguments.quick else 5)
    with tempfile.TemporaryDirectory() as directory:
        items = workloads(arguments.quick, Path(directory))
        rows = time_workloads(items, rounds)
    if arguments.compile:
        measured = measure_compile(arguments.quick)
        for row in rows:
            for mode in ("specialized", "everything"):
                row.compile_cold[mode] = measured[("cold", mode)].get(row.name)
                row.compile_cached[mode] = measured[("cached", mode)].get(row.name)
    machine = bench.machine_description(("numpy", "warp"))
    write_report(rows, machine, rounds, arguments.out, arguments.quick)
    default_out = arguments.out.resolve() == (REPO / "docs" / "specialization.md").resolve()
    if arguments.readme or (arguments.readme is None and default_out and not arguments.quick):
        if not bench.rewrite_marked_section(README, README_SECTION, readme_section(rows, machine), "tools/bench_specialize.py"):
            print(f"README.md has no {README_SECTION} markers: not updated", file=sys.stderr)
    print("\n".join(table(rows)))
    print(f"written: {arguments.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
