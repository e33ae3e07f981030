"""The measured-error table of docs/hard-cases.md, from a run of the hard-case suite.

    HARD_CASES_REPORT=/tmp/hard-cases.json python -m pytest tests/hard_cases
    python tests/hard_cases/error_table.py /tmp/hard-cases.json [docs/hard-cases.md]

Each row is one test function; each cell the largest difference the engine showed in that
precision over the test's parameters and comparisons (against the float64 reference, a
hand-derived value, or the same scene elsewhere: the test's docstring says which), with the
bound the test asserts. With a second argument the table replaces the text between the
``<!-- errors:begin -->`` and ``<!-- errors:end -->`` markers of that file.
"""

from __future__ import annotations

import datetime
import json
import platform
import re
import sys
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:  # run as a script: the benchmark kit's README-marker rewriting
    sys.path.insert(0, str(REPO))

from tools.support import bench  # noqa: E402

PRECISIONS = ("fp64", "fp32", "fp16")
#: The section of docs/hard-cases.md between <!-- errors:begin --> and <!-- errors:end -->.
SECTION = "errors"


def _precision(test_id: str, what: str) -> str | None:
    params = test_id.partition("[")[2]
    for text in (params, what):
        for precision in PRECISIONS:
            if re.search(rf"\b{precision}\b", text):
                return precision
    return None


def table(records: list[dict]) -> str:
    cells: dict[tuple[str, str], dict[str, tuple[float, float]]] = defaultdict(dict)
    order: list[tuple[str, str]] = []
    for entry in records:
        what = entry["what"]
        if what.startswith(("the float64 reference", "reference")) or "must exceed" in what or " / " in what:
            continue  # the reference against its hand value, the naive computations and ratios are not errors
        precision = _precision(entry["test"], what)
        if precision is None:
            continue
        module, _, name = entry["test"].partition("::")
        row = (module.rsplit("/", 1)[-1].removesuffix(".py"), name.partition("[")[0])
        if row not in cells:
            order.append(row)
        error, tolerance = cells[row].get(precision, (0.0, 0.0))
        cells[row][precision] = (max(error, entry["error"]), max(tolerance, entry["tolerance"]))
    lines = [
        f"Measured on {platform.machine()} {platform.system()}, Python {platform.python_version()}, "
        f"{datetime.date.today().isoformat()}: largest |difference| (bound asserted).",
        "",
        "| module | test | fp64 | fp32 | fp16 |",
        "|---|---|---|---|---|",
    ]
    for module, name in order:
        row = cells[(module, name)]
        values = [f"{row[p][0]:.2g} ({row[p][1]:.2g})" if p in row else "" for p in PRECISIONS]
        lines.append(f"| {module.removeprefix('test_')} | `{name.removeprefix('test_')}` | " + " | ".join(values) + " |")
    naive = [entry for entry in records if "must exceed" in entry["what"]]
    if naive:
        lines += ["", "Naive computations that must fail the 1e-4 bound (test_large_coordinates):", ""]
        lines += [f"* {entry['what'].replace(' (must exceed the bound)', '')}: {entry['error']:.2g}" for entry in naive]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    with open(argv[1]) as report:
        text = table(json.load(report))
    if len(argv) < 3:
        print(text)
        return 0
    if not bench.rewrite_marked_section(Path(argv[2]), SECTION, text):
        raise SystemExit(f"{argv[2]}: no {bench.begin_marker(SECTION)} ... {bench.end_marker(SECTION)} markers")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
