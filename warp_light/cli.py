"""The ``warp-light`` command: argument parsing and printing only (the logic is in the API).

Subcommands (shade, inspect, warmup, render, bench) register themselves in ``SUBCOMMANDS``: each entry
is a function that adds its parser to the subparsers and sets ``handler`` (a function of the
parsed arguments that returns the exit status); shared flags come from the ``add_*_arguments``
helpers. Building the parser imports neither Warp nor pxr: each handler imports what it runs
(``--help`` and argument errors stay fast).

Exit status: 0 on success, 2 for bad input or bad arguments (one line on stderr naming the
file, prim and attribute; nothing written), 1 for anything unexpected.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Callable, Sequence

from . import __version__
from .render_arguments import add_render_arguments

__all__ = ["main", "build_parser", "SUBCOMMANDS", "EXIT_OK", "EXIT_BAD_INPUT"]

EXIT_OK = 0
EXIT_BAD_INPUT = 2

PROGRAM = "warp-light"


def _print_warning(message: str) -> None:
    print(f"{PROGRAM}: warning: {message}", file=sys.stderr)


# --------------------------------------------------------------------------------------
# Shared arguments (for shade, inspect and later render / bench)


def add_time_arguments(parser: argparse.ArgumentParser, *, frames: bool) -> None:
    """--time T, and --frames START:END[:STEP] (exclusive with --time) when ``frames``."""
    group = parser.add_mutually_exclusive_group() if frames else parser
    group.add_argument("--time", type=float, metavar="T", help="the time code to shade (default: the default time)")
    if frames:
        group.add_argument("--frames", metavar="START:END[:STEP]", help="shade every STEP-th time code from START to END (time samples)")


def add_viewer_arguments(parser: argparse.ArgumentParser) -> None:
    """--camera, --local-viewer / --infinite-viewer."""
    parser.add_argument("--camera", metavar="PRIM", help="the viewer camera's prim path (default: the stage's first camera, else GL's default eye)")
    viewer = parser.add_mutually_exclusive_group()
    viewer.add_argument("--local-viewer", dest="local_viewer", action="store_const", const=True, default=None,
                        help="GL_LIGHT_MODEL_LOCAL_VIEWER on: specular towards the camera position")
    viewer.add_argument("--infinite-viewer", dest="local_viewer", action="store_const", const=False,
                        help="the infinite viewer along the camera's +Z (GL's default)")


def add_light_arguments(parser: argparse.ArgumentParser) -> None:
    """--falloff, --purposes, --no-textures, --no-default-light, --strict."""
    parser.add_argument("--falloff", choices=("gl", "physical"), default=None,
                        help="force one falloff for every light: gl (the intensity as a GL colour, gl:attenuation) or physical "
                        "(Storm's inverse square times the emitter's area); default: per light, gl for lights with gl:* "
                        "attributes, physical for the others (docs/usd-to-gl.md)")
    parser.add_argument("--purposes", metavar="P[,P]", default=None,
                        help="the UsdGeom purposes to shade, of default, render, proxy, guide (default: usdview's, default,proxy)")
    parser.add_argument("--no-textures", dest="textures", action="store_false",
                        help="do not sample UsdUVTexture nodes per vertex (their inputs take the authored or fallback value)")
    parser.add_argument("--no-default-light", dest="default_light", action="store_false",
                        help="do not add a headlight to a stage without lights")
    parser.add_argument("--strict", action="store_true", help="treat warnings (skipped meshes, default light...) as errors")


def add_precision_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--precision", choices=("fp16", "fp32", "fp64"), default="fp32", help="the engine's arithmetic (default fp32)")


def add_approx_argument(parser: argparse.ArgumentParser) -> None:
    from .approx import NAMES

    parser.add_argument("--approx", metavar="NAME[,NAME]", default=None,
                        help="trade accuracy for speed (default: exact; docs/accuracy.md measures each): " + "; ".join(
                            f"{name}: {summary}" for name, summary in NAMES.items() if name != "exact"))


def _stage_options(arguments: argparse.Namespace):
    """The ``ShadeOptions`` given on the command line."""
    from .pipeline import ShadeOptions

    return ShadeOptions(
        camera=arguments.camera,
        local_viewer=arguments.local_viewer,
        falloff=arguments.falloff,
        textures=getattr(arguments, "textures", True),
        purposes=getattr(arguments, "purposes", None),  # None: usdview's defaults
        default_light=arguments.default_light,
        strict=arguments.strict,
        warn=_print_warning,
        precision=getattr(arguments, "precision", "fp32"),
        approx=getattr(arguments, "approx", None),
    )


# --------------------------------------------------------------------------------------
# shade


def add_shade_parser(subparsers) -> None:
    parser = subparsers.add_parser("shade", help="light every mesh and write the colours as primvars into a new layer",
                                   description="Light every visible mesh of INPUT with GL's fixed-function equation and write "
                                   "primvars:displayColor / displayOpacity as overs in a new layer that sublayers INPUT.")
    parser.add_argument("input", metavar="INPUT", nargs="+", help="the USD file(s) to shade (never modified)")
    parser.add_argument("-o", "--output", metavar="OUTPUT", help="the file to write (default: beside INPUT, its stem + .lit.usda); "
                        "with several INPUTs, a directory for the outputs")
    add_time_arguments(parser, frames=True)
    add_distributed_arguments(parser)
    add_viewer_arguments(parser)
    add_precision_argument(parser)
    add_approx_argument(parser)
    parser.add_argument("--primvar", default="displayColor", metavar="NAME", help="write primvars:NAME instead of primvars:displayColor")
    parser.add_argument("--flatten", action="store_true", help="write a self-contained stage instead of a layer over INPUT")
    parser.add_argument("--preview-material", action="store_true",
                        help="also bind an unlit material that shows the colours as computed in usdview (docs/usdview.md)")
    add_light_arguments(parser)
    parser.set_defaults(handler=run_shade)


def add_distributed_arguments(parser: argparse.ArgumentParser) -> None:
    """--workers N | --scheduler ADDRESS, --chunk FRAMES, --join, --force-workers (docs/distributed.md)."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N", help="shade in chunks on a local Dask cluster of N worker processes")
    where.add_argument("--scheduler", metavar="ADDRESS", help="shade in chunks on a running Dask scheduler (tcp://host:8786 or a scheduler file)")
    parser.add_argument("--chunk", type=int, metavar="FRAMES", help="frames per chunk (default: an equal share per worker)")
    parser.add_argument("--join", choices=("auto", "stitch", "clips"), default="auto",
                        help="join the chunks into one layer (stitch) or as USD value clips (default auto: clips above 1 GiB)")
    parser.add_argument("--force-workers", action="store_true", help="use the workers even when the job is estimated too small to gain")


def run_shade(arguments: argparse.Namespace) -> int:
    from .pipeline import shade_file

    distributed = (arguments.workers, arguments.scheduler, arguments.chunk) != (None, None, None) or arguments.join != "auto" \
        or arguments.force_workers
    if len(arguments.input) > 1 or distributed:
        from .distributed import shade_files

        summary = shade_files(
            arguments.input, arguments.output, time=arguments.time, frames=arguments.frames, primvar=arguments.primvar,
            flatten=arguments.flatten, preview_material=arguments.preview_material, progress=True,
            options=_stage_options(arguments), workers=arguments.workers, scheduler=arguments.scheduler,
            chunk=arguments.chunk, join=arguments.join, force_workers=arguments.force_workers,
        )
        print(summary.line())
        return EXIT_OK
    summary = shade_file(
        arguments.input[0],
        arguments.output,
        time=arguments.time,
        frames=arguments.frames,
        primvar=arguments.primvar,
        flatten=arguments.flatten,
        preview_material=arguments.preview_material,
        progress=True,
        options=_stage_options(arguments),
    )
    print(summary.line())
    return EXIT_OK


# --------------------------------------------------------------------------------------
# inspect


def add_inspect_parser(subparsers) -> None:
    parser = subparsers.add_parser("inspect", help="show the meshes, lights, materials and viewer as GL parameters",
                                   description="Print what warp-light would light in INPUT, in world space, as GL parameters.")
    parser.add_argument("input", metavar="INPUT", help="the USD file to inspect")
    add_time_arguments(parser, frames=False)
    parser.add_argument("--json", action="store_true", help="print the stable machine-readable JSON (docs/usd-to-gl.md)")
    add_viewer_arguments(parser)
    add_light_arguments(parser)
    add_precision_argument(parser)  # the precision of the kernels reported (feature keys, cache)
    parser.add_argument("--kernel-cache", action="store_true",
                        help="also say whether each kernel is compiled in Warp's kernel cache already (imports Warp)")
    parser.set_defaults(handler=run_inspect)


def _numbers(values) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in values) + ")"


def format_inspection(report: dict) -> str:
    """The human-readable form of ``inspect_stage``'s report."""
    viewer, model = report["viewer"], report["model"]
    lines = [
        f"viewer: {viewer['camera'] or 'GL default eye'} at {_numbers(viewer['position'])}, "
        f"direction {_numbers(viewer['direction'])}, {'local' if viewer['local_viewer'] else 'infinite'} viewer",
        f"model: ambient {_numbers(model['ambient'])}, separate specular {'on' if model['separate_specular'] else 'off'}",
        f"lights ({len(report['lights'])}):",
    ]
    for light in report["lights"]:
        lines.append(
            f"  {light['path']}: position {_numbers(light['position'])} diffuse {_numbers(light['diffuse'])} "
            f"specular {_numbers(light['specular'])} ambient {_numbers(light['ambient'])} "
            f"spot cutoff {light['spot_cutoff']:g} exponent {light['spot_exponent']:g} "
            f"direction {_numbers(light['spot_direction'])} attenuation {_numbers(light['attenuation'])}"
        )
    lines.append(f"meshes ({len(report['meshes'])}):")
    for mesh in report["meshes"]:
        materials = mesh["material"] if isinstance(mesh["material"], list) else [mesh["material"]]
        lines.append(
            f"  {mesh['path']}: {mesh['vertices']} vertices, {mesh['interpolation']} output, normals {mesh['normals']}, "
            f"effects: {', '.join(mesh['effects']) or 'none'}; lights: {', '.join(mesh['lights']) or 'none'}"
        )
        for material in materials:
            lines.append(
                f"    material {material['path'] or 'GL default'}: ambient {_numbers(material['ambient'])} "
                f"diffuse {_numbers(material['diffuse'])} specular {_numbers(material['specular'])} "
                f"emission {_numbers(material['emission'])} shininess {material['shininess']:g}"
            )
        lines.extend(_format_specialization(mesh.get("specialization")))
    kernels = report.get("kernels")
    if kernels is not None:
        cache = (" (Warp's kernel cache not looked up: --kernel-cache)" if kernels["cached"] is None else
                 f", {kernels['cached']} already in Warp's kernel cache ({kernels['cache_dir']})")
        lines.append(
            f"kernels ({report.get('precision', 'fp32')}): {kernels['count']} distinct{cache}, "
            f"{kernels['engine_calls']} engine call(s) per frame"
        )
        for kernel in kernels["list"]:
            status = "" if kernel["cached"] is None else (
                ("cached" if kernel["cached"] else "not cached (compiles on first use)") + f", module {kernel['module']}, ")
            lines.append(f"  {kernel['key']} ({kernel['kernel']}): {status}{kernel['meshes']} mesh(es)")
    return "\n".join(lines)


def _format_specialization(specialization: dict | None) -> list[str]:
    """The lines of one mesh's feature keys and culled lights."""
    if specialization is None:
        return []
    lines = []
    for entry in specialization["feature_keys"]:
        on = [name for name, value in entry["terms"].items() if value is True]
        off = [name for name, value in entry["terms"].items() if value is False]
        lines.append(
            f"    {entry['side']} kernel {entry['key']}{_launched(entry)}: {entry['light_count']} light(s), "
            f"material {entry['terms']['material']}; "
            f"on: {', '.join(on) or 'none'}; off: {', '.join(off) or 'none'}"
        )
    dropped = ", ".join(f"{light['path']} ({light['reason']})" for light in specialization["lights_dropped"])
    lines.append(f"    lights kept: {', '.join(specialization['lights_kept']) or 'none'}; dropped: {dropped or 'none'}")
    return lines


def _launched(entry: dict) -> str:
    """The plan a side's engine call runs, when its batch's differs from its own."""
    runs_as = entry.get("runs_as")
    return f" (runs as {runs_as})" if runs_as and runs_as != entry["key"] else ""


def run_inspect(arguments: argparse.Namespace) -> int:
    from pxr import Usd

    from .pipeline import inspect_stage
    from .usd.stage import open_stage

    stage = open_stage(arguments.input)
    time = Usd.TimeCode.Default() if arguments.time is None else Usd.TimeCode(arguments.time)
    report = inspect_stage(stage, time, _stage_options(arguments), kernel_cache=arguments.kernel_cache)
    print(json.dumps(report, indent=2) if arguments.json else format_inspection(report))
    return EXIT_OK


# --------------------------------------------------------------------------------------
# warmup


def add_warmup_parser(subparsers) -> None:
    parser = subparsers.add_parser("warmup", help="compile the kernels a scene needs ahead of time (into Warp's kernel cache)",
                                   description="Compile the Warp kernels that `shade` would launch for each SCENE (same options), "
                                   "so that the first shade does not compile; `inspect --kernel-cache` reports them as cached.")
    parser.add_argument("inputs", metavar="SCENE", nargs="+", help="USD files whose kernels to compile")
    parser.add_argument("--time", type=float, metavar="T", help="the time code whose engine calls to compile (default: the default time)")
    add_viewer_arguments(parser)
    add_precision_argument(parser)
    add_approx_argument(parser)
    add_light_arguments(parser)
    parser.set_defaults(handler=run_warmup)


def run_warmup(arguments: argparse.Namespace) -> int:
    from .kernel_cache import warmup
    from .pipeline import stage_engine_calls
    from .usd.stage import open_stage

    plans = []
    for path in arguments.inputs:
        plans += [call.plan for call in stage_engine_calls(open_stage(path), arguments.time, _stage_options(arguments))]
    for kernel in warmup(plans):
        state = "was cached, loaded" if kernel.was_cached else "compiled"
        print(f"{kernel.key} ({kernel.kernel}): {state} in {kernel.seconds:.2f} s")
    return EXIT_OK


# --------------------------------------------------------------------------------------
# The command

def run_render(arguments: argparse.Namespace) -> int:
    from .render import render_command  # imports Warp and Pillow: only the render command needs them

    return render_command(arguments)


def add_render_parser(subparsers) -> None:
    parser = subparsers.add_parser("render", help="ray cast the per-vertex colours of a shaded stage to a PNG",
                                   description="Render per-vertex colours (Gouraud) to a PNG by ray casting in Warp on the CPU.")
    add_render_arguments(parser)
    parser.set_defaults(handler=run_render)


#: ``warp-light bench NAME [ARGS...]`` runs tools/bench_NAME.py's ``main(ARGS)`` (the benchmarks
#: live in tools/, which imports warp_light, never the reverse: they are loaded by path).
BENCHMARKS = {
    "specialize": "specialized path against everything enabled (tools/bench_specialize.py)",
    "peers": "warp-light against numpy, numba and Mesa (tools/bench_peers.py)",
    "accuracy": "what each precision and approximation costs in time and in error (tools/accuracy_cost.py)",
    "pipeline": "shade_file against usd-core's own read and write (tools/bench_pipeline.py)",
    "distributed": "frames and files on 1, 2 and 4 local Dask workers (tools/bench_distributed.py)",
}

#: Benchmarks whose file is not tools/bench_NAME.py.
BENCHMARK_FILES = {"accuracy": "accuracy_cost.py"}


def _benchmark_file(name: str) -> str:
    return BENCHMARK_FILES.get(name, f"bench_{name}.py")


def _tools_directory():
    from pathlib import Path

    return Path(__file__).resolve().parents[1] / "tools"


def add_bench_parser(subparsers) -> None:
    parser = subparsers.add_parser("bench", help="run a benchmark of tools/ (writes its report into docs/)",
                                   description="Run one of the benchmarks in tools/ (a source checkout is needed). "
                                   "Arguments after NAME go to the benchmark, e.g. warp-light bench specialize --quick.")
    benchmarks = parser.add_subparsers(dest="benchmark", metavar="NAME", required=True)
    for name, summary in BENCHMARKS.items():
        if (_tools_directory() / _benchmark_file(name)).is_file():
            bench = benchmarks.add_parser(name, help=summary, add_help=False)
            bench.add_argument("arguments", nargs=argparse.REMAINDER, help="the benchmark's own arguments (--help lists them)")
            bench.set_defaults(handler=run_bench)


def run_bench(arguments: argparse.Namespace) -> int:
    import importlib.util

    path = _tools_directory() / _benchmark_file(arguments.benchmark)
    spec = importlib.util.spec_from_file_location(f"bench_{arguments.benchmark}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # (dataclasses look their module up there)
    spec.loader.exec_module(module)
    return int(module.main(list(arguments.arguments)) or 0)


SUBCOMMANDS: list[Callable] = [add_shade_parser, add_inspect_parser, add_warmup_parser, add_render_parser, add_bench_parser]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROGRAM, description="OpenGL 2.1 fixed-function per-vertex lighting of USD scenes, in Warp.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for add_parser in SUBCOMMANDS:
        add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit status (2 for bad input, after one line on stderr)."""
    parser = build_parser()
    # exits with status 2 on bad arguments, like argparse does; a benchmark's own options
    # (e.g. --quick, --help) are passed on to it
    arguments, unknown = parser.parse_known_args(argv)
    if unknown and getattr(arguments, "command", None) == "bench":
        arguments.arguments = unknown + list(arguments.arguments)
    elif unknown:
        parser.error(f"unrecognized arguments: {' '.join(unknown)}")
    try:
        return arguments.handler(arguments)
    except ValueError as error:  # UsdInputError is a ValueError; so are the mapping modules' checks
        one_line = " ".join(str(error).split())
        print(f"{PROGRAM}: error: {one_line}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
