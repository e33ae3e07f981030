"""What accuracy costs in time: every precision and approximation, measured on this machine.

Modes: the precisions fp64, fp32 and fp16 exact, each approximation of warp_light.approx in
each precision, and named combinations (COMBINATIONS). Workloads:

* ``random``: a large random mesh (positions in a box, random normals) under many lights
  (positional, spot and directional, attenuated, a local viewer): the timing workload;
* each sample scene (scenes/*.usda), as the engine calls ``shade_stage`` makes
  (``warp_light.pipeline.stage_engine_calls``: culled lights, batched mesh sides);
* ``hard cases``: small inputs from the hard-case catalogue (docs/hard-cases.md): exponent 128
  near n.h = 1, grazing light, 1000 small lights, far from the origin, strong attenuation near
  the light, the spot cone's edge, intensities in the thousands, zero and tiny normals.

For each mode and workload: time per vertex-light (the median of repeated runs after a
warm-up, every mode once per round in a shuffled order so that the machine's noise falls on
all alike; all cores, the engine's default thread pool), the first call's extra time (kernel
compile or Warp cache load) separately, and the error against the float64 reference
(warp_light.reference): maximum and 99.9th-percentile absolute error per channel (R, G, B;
alpha is the material's and never differs), and the fraction of vertices whose 8-bit
quantized colour (round(255 c)) differs from the reference's.

    python tools/accuracy_cost.py                 # full sizes (tens of minutes cold, minutes cached)
    python tools/accuracy_cost.py --quick --out /tmp/acc   # small sizes
    warp-light bench accuracy --quick --out /tmp/acc

Writes OUT/docs/accuracy.md (the tables) and OUT/docs/images/accuracy_cost.png (error against
time, log-log, the Pareto front marked), OUT being the repository by default, and the short
table in OUT/README.md between its accuracy_cost markers when it has them.
"""

import argparse
import math
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(REPO))

import warp_light as wl  # noqa: E402
from tools.support import bench  # noqa: E402

SCENES = REPO / "scenes"

PRECISIONS = ("fp64", "fp32", "fp16")

#: One approximation alone, in each precision (half-storage is the fp16 precision itself).
SINGLE_APPROXIMATIONS = ("pow-squaring", "pow-table", "pow-schlick", "cutoff", "infinite-viewer", "rsqrt")

#: Named combinations: name -> (precision, approx).
COMBINATIONS = {
    "mesa-like": ("fp32", "pow-table,cutoff"),
    "fast": ("fp32", "pow-table,cutoff,rsqrt,infinite-viewer"),
    "fast-half": ("fp32", "half-storage,pow-table,cutoff,rsqrt,infinite-viewer"),
}

#: The 8-bit quantization step and the spec's accuracy, drawn on the plot.
EIGHT_BIT_STEP = 1.0 / 255.0
SPEC_ACCURACY = 1.0e-5


class Mode(NamedTuple):
    """One point on the curve: a precision and the approximations it runs with."""

    name: str
    precision: str
    approx: str  # warp_light.approx text ("exact" for none)


def all_modes() -> list[Mode]:
    """Every mode the tool measures, in table order."""
    modes = [Mode(precision, precision, "exact") for precision in PRECISIONS]
    for approx in SINGLE_APPROXIMATIONS:
        modes += [Mode(f"{precision} {approx}", precision, approx) for precision in PRECISIONS]
    modes += [Mode(f"{name} ({precision} {approx})", precision, approx) for name, (precision, approx) in COMBINATIONS.items()]
    return modes


def select_modes(names: str | None) -> list[Mode]:
    """The modes named in a comma-separated list (of Mode.name, or a combination's short name); all when None."""
    modes = all_modes()
    if not names:
        return modes
    by_name = {mode.name: mode for mode in modes}
    by_name.update({mode.name.split(" (")[0]: mode for mode in modes})
    chosen = []
    for name in (part.strip() for part in names.split(";" if ";" in names else ",")):
        if name not in by_name:
            raise SystemExit(f"accuracy_cost: unknown mode {name!r}; known: {', '.join(m.name for m in modes)}")
        chosen.append(by_name[name])
    return chosen


# --------------------------------------------------------------------------------------
# Workloads: lists of engine calls (keyword arguments of wl.shade)


class Workload(NamedTuple):
    name: str
    calls: list  # dicts of wl.shade arguments
    timed: bool  # timed (else error only)

    @property
    def vertex_lights(self) -> int:
        return sum(len(call["positions"]) * max(len(call["lights"]), 1) for call in self.calls)

    @property
    def vertices(self) -> int:
        return sum(len(call["positions"]) for call in self.calls)


def _call(positions, normals, lights, material=wl.Material(), model=wl.LightModel(), **extra) -> dict:
    return dict(positions=np.asarray(positions, dtype=np.float64), normals=np.asarray(normals, dtype=np.float64),
                lights=list(lights), material=material, model=model, **extra)


def random_workload(vertices: int, lights: int, seed: int = 11) -> Workload:
    """A random mesh in [-1, 1]^3 under ``lights`` lights of every kind, with a local viewer."""
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-1.0, 1.0, (vertices, 3))
    normals = rng.normal(size=(vertices, 3))
    light_list = []
    for index in range(lights):
        kind = index % 3
        colour = tuple(rng.uniform(0.05, 0.4, 3))
        if kind == 0:  # directional
            light_list.append(wl.Light(position=(*rng.normal(size=3), 0.0), diffuse=colour, specular=colour))
        else:
            point = rng.uniform(-3.0, 3.0, 3)
            spot = {}
            if kind == 2:
                spot = dict(spot_direction=tuple(-point), spot_cutoff=float(rng.uniform(20, 80)), spot_exponent=float(rng.uniform(0, 20)))
            light_list.append(
                wl.Light(position=(*point, 1.0), diffuse=colour, specular=colour, ambient=tuple(c * 0.1 for c in colour),
                         attenuation=(0.5, 0.3, float(rng.uniform(0.05, 0.5))), **spot)
            )
    material = wl.Material(ambient=(0.2, 0.2, 0.2), diffuse=(0.7, 0.6, 0.5), specular=(0.8, 0.8, 0.8), shininess=24.0)
    model = wl.LightModel(local_viewer=True, viewer_position=(0.0, 0.0, 5.0), ambient=(0.1, 0.1, 0.1))
    return Workload(f"random ({vertices:,} vertices x {lights} lights)", [_call(positions, normals, light_list, material, model)], True)


def scene_workload(path: Path) -> Workload:
    """A sample scene as the engine calls shade_stage makes (culled lights, batched), from
    warp_light.pipeline.stage_engine_calls."""
    from pxr import Usd

    from warp_light.pipeline import stage_engine_calls

    calls = [_call(call.positions, call.normals, call.lights, call.material, call.model, back=call.back,
                   material_index=call.material_index, vertex_color=call.vertex_color)
             for call in stage_engine_calls(Usd.Stage.Open(str(path)), warn=lambda message: None) if call.vertex_count]
    return Workload(f"scene {path.stem}", calls, True)


def _sphere(count: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(count, 3))
    return points / np.linalg.norm(points, axis=1, keepdims=True)


def hard_case_workload(size: int) -> Workload:
    """Small inputs of the hard-case catalogue (replicated here: tools never import tests)."""
    shiny = wl.Material(ambient=(0, 0, 0), diffuse=(0.2, 0.2, 0.2), specular=(1, 1, 1), shininess=128.0)
    dark = wl.LightModel(ambient=(0, 0, 0, 1))
    calls = []
    # exponent 128 near n.h = 1: normals within 2 degrees of the (constant) half vector
    angles = np.linspace(0.0, math.radians(2.0), size)
    normals = np.stack([np.sin(angles), np.zeros(size), np.cos(angles)], axis=1)
    calls.append(_call(np.zeros((size, 3)), normals, [wl.Light(position=(0, 0, 1, 0))], shiny, dark))
    # grazing light: n . l within 1e-3 of 0
    grazing = np.linspace(-1e-3, 1e-3, size)
    normals = np.stack([np.sqrt(1 - grazing**2), np.zeros(size), grazing], axis=1)
    calls.append(_call(np.zeros((size, 3)), normals, [wl.Light(position=(0, 0, 1, 0))], wl.Material(shininess=10.0), dark))
    # 1000 small lights of about 5e-4 each
    rng = np.random.default_rng(2)
    small = [wl.Light(position=(*rng.normal(size=3), 0.0), diffuse=(5e-4, 5e-4, 5e-4), specular=(0, 0, 0)) for _ in range(1000)]
    sphere = _sphere(max(size // 4, 16), 3)
    calls.append(_call(sphere, sphere, small, wl.Material(diffuse=(1, 1, 1)), dark))
    # far from the origin: a unit sphere translated by 1e5, lit by a light beside it
    sphere = _sphere(size, 4)
    offset = np.array([1.0e5, -2.0e5, 3.0e5])
    calls.append(_call(sphere + offset, sphere, [wl.Light(position=(*(offset + [2.0, 1.0, 2.0]), 1.0), attenuation=(1, 0.2, 0.1))],
                       shiny, wl.LightModel(local_viewer=True, viewer_position=tuple(offset + [0, 0, 5]))))
    # strong attenuation near the light: k0 = 0, vertices from 1e-3 to 10 away
    distances = np.geomspace(1e-3, 10.0, size)
    positions = np.stack([distances, np.zeros(size), np.zeros(size)], axis=1)
    calls.append(_call(positions, np.tile([-1.0, 0.0, 0.0], (size, 1)), [wl.Light(position=(0, 0, 0, 1), attenuation=(0, 0.5, 2.0))],
                       wl.Material(ambient=(0.3, 0.3, 0.3)), dark))
    # the spot cone's edge, exponent 128: directions within 1 degree of a 30-degree cutoff
    angles = np.radians(np.linspace(29.0, 31.0, size))
    positions = np.stack([np.sin(angles), np.zeros(size), -np.cos(angles)], axis=1)
    spot = wl.Light(position=(0, 0, 0, 1), spot_direction=(0, 0, -1), spot_cutoff=30.0, spot_exponent=128.0, specular=(0, 0, 0))
    calls.append(_call(positions, -positions, [spot], wl.Material(diffuse=(1, 1, 1)), dark))
    # intensities in the thousands (saturate), with a local viewer
    sphere = _sphere(size, 5)
    bright = [wl.Light(position=(2, 2, 2, 1), diffuse=(2000, 1500, 1000), specular=(3000, 3000, 3000), attenuation=(1, 0, 1))]
    calls.append(_call(sphere, sphere, bright, shiny, wl.LightModel(local_viewer=True)))
    # zero and tiny normals (emission and ambient only where there is no direction)
    normals = _sphere(size, 6) * np.geomspace(1e-30, 1.0, size)[:, None]
    normals[::7] = 0.0
    calls.append(_call(_sphere(size, 7), normals, [wl.Light(position=(1, 2, 3, 1))], wl.Material(emission=(0.1, 0, 0))))
    return Workload("hard cases (8 catalogue inputs)", calls, False)


def workloads(quick: bool) -> list[Workload]:
    """The workloads of a run: full sizes, or a small configuration (seconds, for the test)."""
    if quick:
        return [random_workload(4_000, 20), random_workload(4_000, 1), hard_case_workload(64)]
    result = [random_workload(200_000, 32), random_workload(200_000, 1)]
    result += [scene_workload(path) for path in sorted(SCENES.glob("*.usda"))]
    result.append(hard_case_workload(2_000))
    return result


# --------------------------------------------------------------------------------------
# Measurement


class Measured(NamedTuple):
    """One mode on one workload."""

    seconds: float  # median over the repeats
    first_call_extra: float  # the warm-up call's time minus the median (compile or cache load)
    colours: np.ndarray  # (N, 3) float64, every call's rows concatenated


def _run(workload: Workload, mode: Mode) -> list[np.ndarray]:
    return [wl.shade(**call, precision=mode.precision, approx=mode.approx, out_dtype=np.float64) for call in workload.calls]


def _timed(workload: Workload, mode: Mode) -> tuple[float, list[np.ndarray]]:
    outputs = []
    elapsed = bench.seconds(lambda: outputs.extend(_run(workload, mode)))
    return elapsed, outputs


def reference_colours(workload: Workload) -> np.ndarray:
    """The float64 reference's colours (RGB) of every call, concatenated."""
    colours = []
    for call in workload.calls:
        arguments = {key: value for key, value in call.items()}
        colours.append(wl.shade_reference(**arguments).color[:, :3])
    return np.concatenate(colours)


def measure(workloads_: list[Workload], modes: list[Mode], repeats: int, progress=print) -> dict:
    """{(workload name, mode name): Measured}; every round runs every mode, in a shuffled order."""
    first: dict = {}
    colours: dict = {}
    for workload in workloads_:
        for mode in modes:
            seconds, outputs = _timed(workload, mode)
            first[workload.name, mode.name] = seconds
            colours[workload.name, mode.name] = np.concatenate([out[:, :3] for out in outputs])
        progress(f"# warmed up: {workload.name}")
    # Every round runs every mode of every timed workload, in a new shuffled order: a burst of
    # load hits different modes. The error-only workloads run once more (their first call's
    # extra time is still measured).
    runs = {(workload.name, mode.name): (lambda workload=workload, mode=mode: _run(workload, mode))
            for workload in workloads_ for mode in modes}
    timed = {workload.name for workload in workloads_ if workload.timed}
    once = {key: run for key, run in runs.items() if key[0] not in timed}
    repeated = {key: run for key, run in runs.items() if key[0] in timed}
    calibration = calibration_run(workloads_[0])
    calibration()
    repeated[CALIBRATION_KEY] = calibration
    samples = bench.interleaved_rounds(once, 1, order="shuffle", seed=0)
    samples |= bench.interleaved_rounds(repeated, repeats, order="shuffle", seed=0,
                                        progress=lambda done, total, _: progress(f"# round {done}/{total}"))
    results = {}
    for key, median in bench.medians(samples).items():
        if key == CALIBRATION_KEY:
            results[key] = median
            continue
        results[key] = Measured(median, max(first[key] - median, 0.0), colours[key])
    return results


#: The calibration's key among the measurements: numpy's float32 reference on the first
#: CALIBRATION_VERTICES vertices of the many-light random mesh, timed in the same rounds as the
#: modes. It does not depend on the engine, so fp32's time divided by it is a property of the
#: engine that the machine's speed and load change little (tests/test_accuracy_staleness.py).
CALIBRATION_KEY = ("calibration", "numpy float32 reference")
CALIBRATION_VERTICES = 2_000


def calibration_run(workload: Workload):
    """The calibration: shade_reference(..., float32) on the workload's first calibration vertices."""
    call = workload.calls[0]
    part = {key: (value[:CALIBRATION_VERTICES] if key in ("positions", "normals") else value) for key, value in call.items()}
    return lambda: wl.shade_reference(**part, dtype=np.float32)


def staleness_record(rows: list["Row"], results: dict, workloads_: list[Workload]) -> dict | None:
    """What tests/test_accuracy_staleness.py compares with the engine as it is: fp32's published
    ns per vertex-light on the many-light random mesh, and its ratio to the calibration."""
    fp32 = next((row for row in rows if row.mode.name == "fp32"), None)
    if fp32 is None or CALIBRATION_KEY not in results:
        return None
    many = workloads_[0]
    calibration_ns = results[CALIBRATION_KEY] / (CALIBRATION_VERTICES * len(many.calls[0]["lights"])) * 1e9
    return {"workload": many.name, "vertices": many.vertices, "lights": len(many.calls[0]["lights"]),
            "fp32_ns_per_vertex_light": fp32.nanoseconds, "calibration_ns_per_vertex_light": calibration_ns,
            "ratio": fp32.nanoseconds / calibration_ns}


class Errors(NamedTuple):
    max: np.ndarray  # (3,) per channel
    p999: np.ndarray  # (3,)
    eight_bit: float  # fraction of vertices whose 8-bit colour differs

    @property
    def worst(self) -> float:
        return float(self.max.max())


def errors(colours: np.ndarray, reference: np.ndarray) -> Errors:
    difference = np.abs(colours - reference)
    quantized = np.rint(np.clip(colours, 0, 1) * 255.0) != np.rint(np.clip(reference, 0, 1) * 255.0)
    return Errors(difference.max(axis=0), np.percentile(difference, 99.9, axis=0), float(quantized.any(axis=1).mean()))


# --------------------------------------------------------------------------------------
# Report


class Row(NamedTuple):
    mode: Mode
    nanoseconds: float  # per vertex-light on the many-light random mesh (the plot's x)
    one_light: float  # per vertex-light on the one-light random mesh
    first_call: float  # seconds, summed over workloads
    errors: Errors  # every workload's vertices pooled
    per_workload: dict  # workload name -> (ns per vertex-light or None, worst error)


def summarize(workloads_: list[Workload], modes: list[Mode], results: dict) -> list[Row]:
    references = {workload.name: reference_colours(workload) for workload in workloads_}
    many, one = workloads_[0], workloads_[1]  # the main table's times: the random meshes (others per workload)
    rows = []
    for mode in modes:
        pooled = np.concatenate([results[w.name, mode.name].colours for w in workloads_])
        pooled_reference = np.concatenate([references[w.name] for w in workloads_])
        per_workload = {}
        for workload in workloads_:
            measured = results[workload.name, mode.name]
            nanoseconds = measured.seconds / workload.vertex_lights * 1e9 if workload.timed else None
            per_workload[workload.name] = (nanoseconds, errors(measured.colours, references[workload.name]).worst)
        rows.append(Row(mode, per_workload[many.name][0], per_workload[one.name][0], sum(results[w.name, mode.name].first_call_extra for w in workloads_),
                        errors(pooled, pooled_reference), per_workload))
    return rows


def pareto(rows: list[Row]) -> set[str]:
    """Mode names no other mode beats in both time and worst error."""
    front = set()
    for row in rows:
        dominated = any(
            other.nanoseconds <= row.nanoseconds and other.errors.worst <= row.errors.worst
            and (other.nanoseconds < row.nanoseconds or other.errors.worst < row.errors.worst)
            for other in rows
        )
        if not dominated:
            front.add(row.mode.name)
    return front


def _e(value: float) -> str:
    return f"{value:.1e}" if value else "0"


def _channels(values: np.ndarray) -> str:
    return " / ".join(_e(float(v)) for v in values)


def markdown(rows: list[Row], workloads_: list[Workload], machine: dict, quick: bool, repeats: int) -> str:
    baseline = next((row.nanoseconds for row in rows if row.mode.name == "fp32"), rows[0].nanoseconds)
    one_baseline = next((row.one_light for row in rows if row.mode.name == "fp32"), rows[0].one_light)
    front = pareto(rows)
    lines = [
        "# What accuracy costs in time",
        "",
        f"Machine: {machine['cpu']}, {machine['cores']} cores; {machine['date']}; load average"
        f" {' '.join(f'{value:.2f}' for value in machine['load_average']) or 'n/a'}.",
        f"Written by `python tools/accuracy_cost.py{' --quick' if quick else ''}` (also `warp-light bench accuracy`; do not edit by hand).",
        "",
        "Each mode is a precision (`--precision`) and approximations (`--approx`, warp_light/approx.py, which documents",
        "each one's error bound; tests/test_approx.py asserts them). Time: median of "
        f"{repeats} runs after a warm-up, all cores, per vertex-light on the random meshes "
        f"({workloads_[0].name}; {workloads_[1].name}; the scenes' times are in the per-workload table); the first call's extra time (kernel compile, or a Warp kernel cache load) "
        "is summed over all workloads separately. Errors: against the float64 reference (warp_light/reference.py), "
        f"every workload's vertices pooled ({sum(w.vertices for w in workloads_):,}), per channel R / G / B; "
        "\"8-bit\" is the fraction of vertices whose colour quantized to 8 bits (round(255 c)) differs from the reference's. "
        "**Bold**: on the Pareto front (no mode is both faster and more accurate).",
        "",
        "![error against time](images/accuracy_cost.png)",
        "",
        "| mode | precision | approx | ns / vertex-light, many lights | vs fp32 | ns / vertex-light, 1 light | vs fp32 | first call, s "
        "| max abs error (R / G / B) | 99.9% abs error (R / G / B) | 8-bit differs | verdict |",
        "|---|---|---|---:|---:|---:|---:|---:|---|---|---:|---|",
    ]
    for row in rows:
        name = f"**{row.mode.name}**" if row.mode.name in front else row.mode.name
        lines.append(
            f"| {name} | {row.mode.precision} | {row.mode.approx} | {row.nanoseconds:.2f} | {row.nanoseconds / baseline:.2f}x | "
            f"{row.one_light:.2f} | {row.one_light / one_baseline:.2f}x | {row.first_call:.2f} | {_channels(row.errors.max)} | {_channels(row.errors.p999)} | {row.errors.eight_bit:.2%} "
            f"| {verdict(row, rows, front)} |"
        )
    lines += [
        "",
        "## Per workload",
        "",
        "Worst absolute error over the channels; ns per vertex-light for the timed workloads.",
        "",
        "| mode | " + " | ".join(w.name for w in workloads_) + " |",
        "|---|" + "---:|" * len(workloads_),
    ]
    for row in rows:
        cells = []
        for workload in workloads_:
            nanoseconds, worst = row.per_workload[workload.name]
            cells.append(f"{_e(worst)}" + (f" ({nanoseconds:.2f} ns)" if nanoseconds is not None else ""))
        lines.append(f"| {row.mode.name} | " + " | ".join(cells) + " |")
    lines += ["", EXPLANATION]
    return "\n".join(lines) + "\n"


#: An approximation pays when it is on the Pareto front and takes at most this fraction of
#: its exact mode's time on one of the random meshes (differences under about 10-15% are
#: within the noise of a shared machine).
PAYS_BELOW = 0.9


def verdict(row: Row, rows: list[Row], front: set[str]) -> str:
    """Whether a mode is worth its error: approximations against the exact mode of their
    precision (combinations against fp32), precisions against fp32, with the numbers."""
    by_name = {r.mode.name: r for r in rows}
    if row.mode.approx == "exact":
        fp32 = by_name.get("fp32")
        if fp32 is None or row is fp32:
            return "the default"
        return (f"{row.nanoseconds / fp32.nanoseconds:.2f}x fp32's time (many lights), {row.one_light / fp32.one_light:.2f}x"
                f" (1 light); max error {_e(row.errors.worst)}")
    exact = by_name.get(row.mode.precision if " (" not in row.mode.name else "fp32")
    if exact is None:
        return "–"
    many, one = row.nanoseconds / exact.nanoseconds, row.one_light / exact.one_light
    numbers = f"{many:.2f}x / {one:.2f}x {exact.mode.name}'s time (many lights / 1 light), max error {_e(row.errors.worst)}"
    if row.mode.name in front and min(many, one) <= PAYS_BELOW:
        return "pays: " + numbers
    reason = "not on the Pareto front" if row.mode.name not in front else "makes nothing faster"
    return f"not worth it ({reason}): " + numbers


EXPLANATION = """## Reading the table

* **fp16 on the CPU: slower with few lights, less accurate always.** Warp's half type has no
  arithmetic of its own on the CPU: each operator converts its operands to float32, computes,
  and rounds back to half (warp/native/builtin.h; Clang's `_Float16` conversions, F16C
  instructions on this CPU). Half *arithmetic* would therefore only add conversions, so
  warp-light's fp16 is half *storage* (positions, normals and vertex colours in half, every
  operation in float32; `--approx half-storage` names the same kernels). What it adds is host
  work per vertex: normals are normalized in float64 before they are narrowed (half holds
  neither long nor very short normals; 43 ms for 200,000 normals here, more than the one-light
  kernel itself) and positions are scaled to an extent of about 1 in float64. With one light
  that makes fp16 slower than fp32 (the "1 light" column); with many lights the host work is
  shared by all of them, but every operation still pays half's conversions to and from float32
  on loads and stores, and nothing is faster in float32 for being stored in half (the verdict
  column gives fp16's cost against fp32 in this run). Saving memory
  traffic buys little: a vertex is read once for all its lights. Accuracy follows half's 11-bit
  significand: positions are rounded to 2^-11 of the scene's extent and normals to about 5e-4,
  so errors are ~1e-3 where fp32's are ~1e-6 (the 99.9% column). The maxima are larger: on the
  random mesh (0.12; 25 of 200,000 vertices above 0.01) mostly vertices within 1e-4 of a spot
  cone's edge, where the rounding flips the cone test; in the hard cases (1.0, every fp16 row)
  the vertices within about 2.5e-3 of a light with k0 = 0 in a scene 10 wide, whose distance
  to it half's rounding changes by more than itself, and with it their saturated light.
* **fp64** computes everything in float64, in lanes of 8 vertices where fp32's are 16 (AVX-512
  holds 16 float32 or 8 float64); fp32 computes the half vector in float32 and redoes it in
  float64 only for the lanes where it is ill-conditioned. Errors are at the 1e-14 level.
* **pow-squaring** is exact up to rounding; the exact kernels already raise integer exponents
  by squaring (baked into the kernel for large calls, a run-time loop for small ones), so it
  changes only non-integer exponents' treatment: where it is not faster, pow was not what the
  time went to.
* **pow-table** is Mesa's software path: errors up to the table's interpolation bound (0.025
  at exponent 128, 4.5e-4 at 16), visible in 8 bits where highlights are sharp.
* **pow-schlick** is a shape, not a value: about 0.2 absolute error at high exponents.
* **cutoff** (Mesa's 1e-3, here on attenuation x spot) changes a colour by at most 1e-3 times
  the light's colour products per skipped light; it saves time only where many vertex-lights
  fall below it (on the random mesh few do: its lights are near).
* **infinite-viewer** is the spec's own trade for local-viewer scenes; its error is the
  difference between two light models (specular only), not a rounding, and it saves one
  normalization per vertex: little.
* **rsqrt** (bit trick + 2 Newton steps) keeps lengths within 5e-6 (exponent 128 makes that
  up to 3e-3 on a highlight); in the lanes kernel it runs lane by lane (a scalar function per
  lane) where the exact normalization is vectorized (AVX-512's sqrt and division on 16 lanes).
* **Verdict**: an approximation *pays* when it is on the Pareto front and takes at most
  0.9x its exact mode's time on one of the random meshes; otherwise it is *not worth it*, with
  its numbers. Those are kept for comparison (and Mesa's software path, pow-table, for
  fidelity to Mesa), not as speed options.
* The machine is shared and its load changes during a run (the load average is above); every
  round runs every mode in a shuffled order so that the noise falls on all alike, but
  differences under about 15% are within the noise (compare runs before reading them).
* The 8-bit step (1/255) and the spec's 1e-5 are drawn on the plot: a mode below 1e-5 is as
  good as the exact engine; one below 1/255 rarely changes an 8-bit colour by more than a step.
"""


#: The README's section between <!-- accuracy_cost:begin ... --> and <!-- accuracy_cost:end -->.
README_SECTION = "accuracy_cost"


def readme_section(rows: list[Row], machine: dict) -> str:
    """The README's short table (the full one is docs/accuracy.md) and the plot."""
    baseline = next((row.nanoseconds for row in rows if row.mode.name == "fp32"), rows[0].nanoseconds)
    one_baseline = next((row.one_light for row in rows if row.mode.name == "fp32"), rows[0].one_light)
    front = pareto(rows)
    lines = [
        f"Error against the float64 reference and time per vertex-light ({machine['cpu']}, {machine['cores']} cores, "
        f"{machine['date']}; every column and workload in [docs/accuracy.md](docs/accuracy.md); **bold**: the Pareto front):",
        "",
        "| mode | ns / vertex-light, many lights | vs fp32 | 1 light | vs fp32 | max abs error | 8-bit differs |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        name = f"**{row.mode.name}**" if row.mode.name in front else row.mode.name
        lines.append(
            f"| {name} | {row.nanoseconds:.2f} | {row.nanoseconds / baseline:.2f}x | {row.one_light:.2f} | "
            f"{row.one_light / one_baseline:.2f}x | {_e(row.errors.worst)} | {row.errors.eight_bit:.2%} |"
        )
    return "\n".join(lines)


def plot(rows: list[Row], machine: dict, path: Path) -> Path:
    """Error against time, log-log, one point per mode, the Pareto front joined."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    front = pareto(rows)
    floor = 1e-17  # exact zeros on a log axis
    figure, axes = plt.subplots(figsize=(10, 6.5), dpi=110)
    colours = {"fp64": "tab:blue", "fp32": "tab:green", "fp16": "tab:red"}
    for row in rows:
        x, y = row.nanoseconds, max(row.errors.worst, floor)
        on_front = row.mode.name in front
        axes.scatter([x], [y], s=60 if on_front else 30, color=colours[row.mode.precision],
                     edgecolors="black" if on_front else "none", zorder=3,
                     marker="o" if row.mode.approx == "exact" else ("D" if "," in row.mode.approx else "s"))
        axes.annotate(row.mode.name.split(" (")[0], (x, y), textcoords="offset points", xytext=(5, 3), fontsize=7)
    front_rows = sorted((row for row in rows if row.mode.name in front), key=lambda row: row.nanoseconds)
    axes.plot([r.nanoseconds for r in front_rows], [max(r.errors.worst, floor) for r in front_rows], color="black",
              linewidth=1.0, linestyle="--", label="Pareto front", zorder=2)
    axes.axhline(EIGHT_BIT_STEP, color="tab:orange", linewidth=1.0, label="8-bit step 1/255")
    axes.axhline(SPEC_ACCURACY, color="tab:purple", linewidth=1.0, label="spec accuracy 1e-5")
    axes.set_xscale("log")
    axes.set_yscale("log")
    axes.set_xlabel("time per vertex-light on the many-light random mesh (ns, median, all cores)")
    axes.set_ylabel("max absolute error vs float64 reference (any channel)")
    axes.set_title(f"What accuracy costs: {machine['cpu']}, {machine['cores']} cores, {machine['date']}", fontsize=9)
    for precision, colour in colours.items():
        axes.scatter([], [], color=colour, label=precision)
    axes.legend(fontsize=8, loc="center left")
    axes.grid(True, which="both", alpha=0.25)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path)
    plt.close(figure)
    return path


def run(out_root: Path, quick: bool, repeats: int | None = None, modes: list[Mode] | None = None, progress=print) -> list[Path]:
    """Measure, write OUT/docs/accuracy.md and OUT/docs/images/accuracy_cost.png; returns the paths."""
    modes = modes or all_modes()
    repeats = repeats or (2 if quick else 7)
    chosen = workloads(quick)
    results = measure(chosen, modes, repeats, progress)
    rows = summarize(chosen, modes, results)
    machine = bench.machine_description(("numpy", "warp"))
    table = Path(out_root) / "docs" / "accuracy.md"
    table.parent.mkdir(parents=True, exist_ok=True)
    table.write_text(markdown(rows, chosen, machine, quick, repeats))
    record = staleness_record(rows, results, chosen)
    if record is not None:
        import json

        table.with_suffix(".json").write_text(json.dumps(record | {"quick": quick, "date": machine["date"]}, indent=1) + "\n")
    image = plot(rows, machine, Path(out_root) / "docs" / "images" / "accuracy_cost.png")
    written = [table, image]
    readme = Path(out_root) / "README.md"
    if bench.rewrite_marked_section(readme, README_SECTION, readme_section(rows, machine), "tools/accuracy_cost.py"):
        written.append(readme)
    return written


def make_images(out_dir, quick: bool = False) -> list[Path]:
    """For tools/make_docs.py: the table and the plot under ``out_dir`` (the repository root or a copy)."""
    return run(Path(out_dir), quick)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="accuracy_cost", description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small workloads and 2 repeats (seconds once kernels are cached)")
    parser.add_argument("--out", type=Path, default=REPO, help="write OUT/docs/accuracy.md and OUT/docs/images/accuracy_cost.png (default: the repository)")
    parser.add_argument("--repeats", type=int, default=None, help="timed runs per mode (default 7, quick 2)")
    parser.add_argument("--modes", default=None, help="comma-separated mode names (default: all; see the table)")
    arguments = parser.parse_args(argv)
    for path in run(arguments.out, arguments.quick, arguments.repeats, select_modes(arguments.modes)):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
