"""A long, random search of the hypothesis properties of tests/hard_cases/test_properties.py.

CI runs each property on a few derandomized examples (the same on every machine). This tool
runs them with thousands of random examples per property and precision, under a seed of its
own (printed, so that a run can be repeated), including the widest one: any finite input
(1e-300 ... 1e300, subnormals, signed zeros, the largest doubles) for positions, normals, light
points, the viewer, attenuation, colours and exponents. It is not part of CI.

For each property (and precision) it prints and writes to a JSON report: the examples tried,
the test calls spent shrinking a failure, the time, and each failure with hypothesis's minimal
falsifying example. A failure goes into the suite as an explicit ``@example`` (or a plain test)
and into docs/hard-cases.md.

Usage (from the repository root)::

    python tools/fuzz.py                                   # every property, 3000 examples each
    python tools/fuzz.py --examples 200 --properties any_finite,rigid --precisions fp16
    python tools/fuzz.py --seed 12345 --report fuzz.json     # repeat a run (its seed is printed)
    python tools/fuzz.py --examples 2000 --docs docs/hard-cases.md   # and write its figures there
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import inspect
import json
import os
import platform
import secrets
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PROPERTIES_DIRECTORY = ROOT / "tests" / "hard_cases"
PRECISIONS = ("fp64", "fp32", "fp16")
#: Outside the work tree: a report is a run's record, not a source file.
DEFAULT_REPORT = os.path.join(tempfile.gettempdir(), "warp-light-fuzz.json")


def parse_arguments(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--examples", type=int, default=3000, help="random examples per property and precision (default 3000)")
    parser.add_argument("--properties", default="", help="comma-separated parts of property names to run (default: all)")
    parser.add_argument("--precisions", default=",".join(PRECISIONS), help="comma-separated precisions (default: all)")
    parser.add_argument("--seed", type=int, default=None, help="base seed (default: a random one, printed)")
    parser.add_argument("--report", default=DEFAULT_REPORT, help=f"JSON report path (default: {DEFAULT_REPORT})")
    parser.add_argument("--docs", default=None, help="also write the run's figures into this Markdown file, between "
                        "<!-- fuzz:begin --> and <!-- fuzz:end --> (docs/hard-cases.md)")
    parser.add_argument("--docs-only", action="store_true", help="run nothing: write the figures of --report into --docs")
    arguments = parser.parse_args(argv)
    if arguments.docs_only and not arguments.docs:
        parser.error("--docs-only needs --docs")
    if arguments.examples < 1:
        parser.error("--examples must be at least 1")
    unknown = set(arguments.precisions.split(",")) - set(PRECISIONS)
    if unknown:
        parser.error(f"unknown precision(s) {sorted(unknown)}; choose from {PRECISIONS}")
    return arguments


def load_properties(examples: int):
    """The module test_properties, imported under WARP_LIGHT_FUZZ_EXAMPLES (random examples)."""
    os.environ["WARP_LIGHT_FUZZ_EXAMPLES"] = str(examples)
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    sys.path[:0] = [str(ROOT), str(PROPERTIES_DIRECTORY)]
    import test_properties

    return test_properties


def properties_of(module, wanted: list[str]):
    """(name, test function) of every hypothesis property whose name contains a wanted part."""
    found = []
    for name, function in inspect.getmembers(module, inspect.isfunction):
        if name.startswith("test_") and hasattr(function, "hypothesis") and (not wanted or any(w in name for w in wanted)):
            found.append((name, function))
    return found


def _failure_record(error: BaseException, group: str = "", group_notes: tuple = ()) -> list[dict]:
    """One record per distinct failure: hypothesis raises a group when it finds several, and a
    FlakyFailure group when a failure does not reproduce (its notes hold the example)."""
    members = getattr(error, "exceptions", None)
    notes = [*group_notes, *(note for note in getattr(error, "__notes__", []) if note.strip())]
    if members:
        name = f"{group}{type(error).__name__}: " if type(error).__name__ != "ExceptionGroup" else group
        return [record for member in members for record in _failure_record(member, name, tuple(notes))]
    frames = traceback.extract_tb(error.__traceback__)
    where = next((f"{Path(f.filename).name}:{f.lineno}" for f in reversed(frames) if "hypothesis" not in f.filename), "")
    return [dict(exception=group + type(error).__name__, message=str(error).strip()[:2000], raised_at=where, reproducer="\n".join(notes))]


def run_property(function, precision: str | None, seed: int) -> dict:
    """Run one property (one precision) with hypothesis's seed ``seed``; count its test calls."""
    from hypothesis import seed as hypothesis_seed

    state = dict(calls=0, first_failure=None)
    original = function.hypothesis.inner_test

    def counted(*args, **kwargs):
        state["calls"] += 1
        try:
            return original(*args, **kwargs)
        except BaseException:
            if state["first_failure"] is None:
                state["first_failure"] = state["calls"]
            raise

    function.hypothesis.inner_test = counted  # hypothesis's documented hook for wrapping the inner test
    hypothesis_seed(seed)(function)
    started = time.perf_counter()
    failures: list[dict] = []
    try:
        with _quiet_hypothesis():
            if precision is None:
                function()
            else:
                function(precision=precision)
    except Exception as error:  # a property's failure (or a health check): reported, not fatal
        failures = _failure_record(error)
    finally:
        function.hypothesis.inner_test = original
    calls, first = state["calls"], state["first_failure"]
    return dict(
        examples=first if first is not None else calls,
        shrink_calls=calls - first if first is not None else 0,
        seconds=round(time.perf_counter() - started, 1),
        failures=failures,
    )


@contextlib.contextmanager
def _quiet_hypothesis():
    """Hypothesis prints each falsifying example as it reports it; the report holds them."""
    try:
        from hypothesis.reporting import with_reporter
    except ImportError:  # pragma: no cover - an older layout: let it print
        yield
        return
    with with_reporter(lambda _text: None):
        yield


def machine() -> str:
    model = ""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    load = ""
    with contextlib.suppress(OSError, AttributeError):
        load = ", load %.1f" % os.getloadavg()[0]
    return f"{platform.machine()} {platform.system()}, {os.cpu_count()} cores{', ' + model if model else ''}{load}"


def figures_markdown(report: dict) -> str:
    """The report as the Markdown block of docs/hard-cases.md: one row per property."""
    rows: dict[str, dict[str, dict]] = {}
    for result in report["properties"]:
        rows.setdefault(result["property"], {})[result["precision"]] = result
    columns = [c for c in (*PRECISIONS, "drawn") if any(c in row for row in rows.values())]
    examples = sum(r["examples"] for r in report["properties"])
    failures = sum(len(r["failures"]) for r in report["properties"])
    lines = [
        f"Last run: {report['date']}, `{report['command']}` (seed {report['seed']}), hypothesis {report['hypothesis']},"
        f" warp-lang {report['warp']}, numpy {report['numpy']}, Python {report['python']}; {report['machine']}."
        f" {examples} examples, {failures} failure(s), {report.get('seconds', '?')} s.",
        "",
        "Examples tried per property and precision (failures found; `drawn`: the precision is drawn per example):",
        "",
        "| property | " + " | ".join(columns) + " |",
        "|---|" + "---|" * len(columns),
    ]
    for name, row in rows.items():
        cells = []
        for column in columns:
            result = row.get(column)
            cells.append("" if result is None else f"{result['examples']} ({len(result['failures'])})")
        lines.append(f"| `{name.removeprefix('test_')}` | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_docs(path: str, report: dict) -> None:
    text = Path(path).read_text()
    begin, end = "<!-- fuzz:begin -->", "<!-- fuzz:end -->"
    if begin not in text or end not in text:
        raise SystemExit(f"{path} has no {begin} ... {end} block")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    Path(path).write_text(f"{head}{begin}\n{figures_markdown(report)}\n{end}{tail}")


def main(argv=None) -> int:
    arguments = parse_arguments(argv)
    if arguments.docs_only:
        write_docs(arguments.docs, json.loads(Path(arguments.report).read_text()))
        return 0
    base_seed = arguments.seed if arguments.seed is not None else secrets.randbelow(2**32)
    module = load_properties(arguments.examples)
    import hypothesis
    import numpy
    import warp

    wanted = [part for part in arguments.properties.split(",") if part]
    precisions = arguments.precisions.split(",")
    selected = properties_of(module, wanted)
    if not selected:
        print(f"no property matches {wanted}", file=sys.stderr)
        return 2
    report = dict(
        date=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        hypothesis=hypothesis.__version__,
        warp=warp.__version__,
        numpy=numpy.__version__,
        python=platform.python_version(),
        machine=machine(),
        seed=base_seed,
        examples_per_property=arguments.examples,
        command=" ".join(["python tools/fuzz.py", *(argv if argv is not None else sys.argv[1:])]),
        properties=[],
    )
    print(f"seed {base_seed}, {arguments.examples} examples per property, hypothesis {hypothesis.__version__}, {report['machine']}")
    started = time.perf_counter()
    for index, (name, function) in enumerate(selected):
        parametrized = "precision" in inspect.signature(function).parameters
        for offset, precision in enumerate(precisions if parametrized else [None]):
            seed = (base_seed + 1000 * index + offset) % 2**32
            result = dict(property=name, precision=precision or "drawn", seed=seed, **run_property(function, precision, seed))
            report["properties"].append(result)
            status = f"{len(result['failures'])} FAILURE(S)" if result["failures"] else "ok"
            print(f"{name}[{result['precision']}]: {result['examples']} examples, {result['seconds']} s: {status}", flush=True)
            for failure in result["failures"]:
                print(f"  {failure['exception']} at {failure['raised_at']}: {failure['message'].splitlines()[0] if failure['message'] else ''}")
                print("  " + failure["reproducer"].replace("\n", "\n  "))
            Path(arguments.report).write_text(json.dumps(report, indent=1) + "\n")  # kept current: a long run may be cut
    report["seconds"] = round(time.perf_counter() - started, 1)
    Path(arguments.report).write_text(json.dumps(report, indent=1) + "\n")
    if arguments.docs:
        write_docs(arguments.docs, report)
    total = sum(len(result["failures"]) for result in report["properties"])
    print(f"{sum(r['examples'] for r in report['properties'])} examples, {total} failure(s), {report['seconds']} s; report: {arguments.report}")
    return 1 if total else 0


if __name__ == "__main__":
    sys.exit(main())
