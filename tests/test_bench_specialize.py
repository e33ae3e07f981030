"""tools/bench_specialize.py in --quick mode, through ``warp-light bench specialize``: a row of
finite numbers per workload, engine-call counts that follow from the workloads.

Speed is not asserted (the benchmark measures it, docs/specialization.md); what is checked is
that it runs, reports every workload, and that the counts show what specialization does.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from warp_light.cli import main

REPO = Path(__file__).resolve().parents[1]
SAMPLE_SCENES = sorted(path.name for path in (REPO / "scenes").glob("*.usda") if ".lit." not in path.name)


@pytest.mark.slow  # a quick run of the benchmark: tens of seconds
def test_quick_benchmark_reports_every_workload(tmp_path):
    out = tmp_path / "specialization.md"
    assert main(["bench", "specialize", "--quick", "--no-compile", "--out", str(out)]) == 0
    report = json.loads(out.with_suffix(".json").read_text())
    rows = {row["name"]: row for row in report["rows"]}
    synthetic = [
        "distant light, big mesh", "8 spots, 7 miss", "8 spots, 7 miss (engine)", "100 small meshes",
        "100 small meshes (engine)", "4 frames, one light moves",
    ]
    assert list(rows) == SAMPLE_SCENES + synthetic
    for row in rows.values():
        for column in ("specialized", "everything", "speedup"):
            assert math.isfinite(row[column]) and row[column] > 0, (row["name"], column)
        assert row["vertices"] > 0
    # batching: 100 meshes sharing 10 materials and the lights are one engine call, not 100
    assert (rows["100 small meshes"]["calls_specialized"], rows["100 small meshes"]["calls_everything"]) == (1, 100)
    # frames: 3 meshes x 4 frames everything enabled; specialized: frame 1 one batch of the two
    # meshes the moving spot misses plus the one it lights, then that one only
    assert (rows["4 frames, one light moves"]["calls_specialized"], rows["4 frames, one light moves"]["calls_everything"]) == (5, 12)
    text = out.read_text()
    assert "| 8 spots, 7 miss |" in text and "Machine:" in text and "Date:" in text
