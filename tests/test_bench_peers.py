"""tools/bench_peers.py in --quick mode: every implementation gets a row of finite numbers.

Speed is not asserted here (benchmarks measure it, tests do not); what is checked is that the
benchmark runs, that each implementation either ran or says why it did not, and that those
that ran agree with the float64 reference as well as they should.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import sys
from pathlib import Path

import pytest

os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")  # before anything imports OpenGL

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow  # every test reads one quick run of the benchmark (about a minute)


def _load_bench():
    spec = importlib.util.spec_from_file_location("bench_peers", REPO / "tools" / "bench_peers.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    bench = _load_bench()
    out = tmp_path_factory.mktemp("bench") / "performance.md"
    assert bench.main(["--quick", "--rounds", "1", "--out", str(out)]) == 0
    return bench, out.read_text(), json.loads(out.with_suffix(".json").read_text())


def _table_rows(markdown: str, heading: str) -> dict[str, list[str]]:
    """The rows of the table under ``## heading``: implementation -> its cells."""
    section = markdown.split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        if line.startswith("| ") and not line.startswith("| implementation") and not line.startswith("|---"):
            cells = [cell.strip() for cell in line.strip("|").split("|")]
            rows[cells[0]] = cells
    return rows


def test_every_implementation_has_a_row_in_every_workload(quick_report):
    bench, markdown, _ = quick_report
    names = [peer.name for peer in bench.all_peers()]
    workloads = [workload.name for workload in bench.build_workloads(quick=True, large=False)]
    assert len(workloads) == 6
    for workload in workloads:
        rows = _table_rows(markdown, workload)
        assert sorted(rows) == sorted(names), workload


def test_rows_that_ran_hold_finite_numbers(quick_report):
    _, _, data = quick_report
    ran = [r for r in data["results"] if r["status"] == "ok"]
    assert ran, "nothing ran"
    for record in ran:
        for key in ("seconds_min", "seconds_median", "throughput"):
            assert math.isfinite(record[key]) and record[key] > 0, (record["peer"], key, record[key])
        assert record["seconds_min"] <= record["seconds_median"]
        assert record["vertex_lights"] > 0
    # warp-light and the numpy reference always run: they are the package itself.
    by_peer = {(r["workload"], r["peer"]) for r in ran}
    assert any("warp-light (wl.shade" in peer for _, peer in by_peer)
    assert any("numpy" in peer for _, peer in by_peer)


def test_colours_agree_with_the_float64_reference(quick_report):
    """fp32 implementations of the equation stay within the spec's 1e-5 of the reference."""
    _, _, data = quick_report
    for record in data["results"]:
        if record["status"] == "ok" and record["max_error"] is not None:
            assert 0.0 <= record["max_error"] <= 1e-5, (record["workload"], record["peer"], record["max_error"])


def test_rows_that_did_not_run_say_why(quick_report):
    _, markdown, data = quick_report
    for record in data["results"]:
        if record["status"] != "ok":
            assert record["status"] and record["status"] in markdown


def test_main_workload_memory_is_measured(quick_report):
    _, _, data = quick_report
    main = [r for r in data["results"] if "(main)" in r["workload"] and r["status"] == "ok"]
    for record in main:
        assert record["peak_rss_mib"] is not None and record["peak_rss_mib"] > 1.0, record["peer"]
        assert 0.0 <= record["extra_rss_mib"] <= record["peak_rss_mib"]


def test_report_names_the_machine_and_date(quick_report):
    _, markdown, data = quick_report
    assert data["machine"]["cores"] >= 1
    assert data["machine"]["date"][:4].isdigit()
    assert data["machine"]["cpu"] in markdown and data["machine"]["date"] in markdown


def test_the_headline_names_each_comparison(quick_report):
    """Mesa's arithmetic (resident buffers, draw only) and what a caller pays are separate lines."""
    _, markdown, data = quick_report
    headline = markdown.split("## Headline", 1)[1].split("\n## ", 1)[0]
    resident = [r for r in data["results"] if "resident buffers" in r["peer"]]
    assert resident and all("(draw only)" in r["peer"] for r in resident)
    if any(r["status"] == "ok" for r in resident):
        assert "Mesa's arithmetic (resident buffers, draw only)" in headline
        assert "Mesa as a caller pays it (upload + readback)" in headline
    assert "fp32 is" in headline and "fp64's throughput" in headline
    assert "100 vertices x 1 spotlight (per call): warp-light" in headline
