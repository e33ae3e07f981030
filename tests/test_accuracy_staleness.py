"""docs/accuracy.md describes the engine as it is: its fp32 time is within 2x of the engine's now.

tools/accuracy_cost.py writes, beside the table, docs/accuracy.json: fp32's ns per vertex-light
on the many-light random mesh and its ratio to a calibration timed in the same rounds (numpy's
float32 reference on the first vertices of the same mesh, which does not depend on the
engine). This test times the same two on the same workload, interleaved, and compares the
ratios: the machine's speed and load cancel out (both run in this process, in the same
rounds), a change of the engine's speed does not. A factor of 2 either way fails: rerun
`python tools/accuracy_cost.py` (and regenerate the README's table, which it rewrites).
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
RECORD = REPO / "docs" / "accuracy.json"
#: How far the engine's time may drift from the published one (either way) before the table is stale.
TOLERANCE = 2.0


def _tool():
    spec = importlib.util.spec_from_file_location("accuracy_cost", REPO / "tools" / "accuracy_cost.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_the_published_fp32_time_is_within_2x_of_the_engine_now():
    if not RECORD.exists():
        pytest.fail(f"{RECORD.relative_to(REPO)} is missing: docs/accuracy.md was written before the staleness record; "
                    "rerun python tools/accuracy_cost.py")
    record = json.loads(RECORD.read_text())
    assert not record["quick"], "docs/accuracy.md was written by a --quick run"
    tool = _tool()
    workload = tool.random_workload(record["vertices"], record["lights"])
    assert workload.name == record["workload"]
    from tools.support import bench

    fp32 = tool.Mode("fp32", "fp32", "exact")
    runs = {"fp32": lambda: tool._run(workload, fp32), "calibration": tool.calibration_run(workload)}
    for run in runs.values():
        run()  # warm-up: compiles or loads the kernel
    medians = bench.medians(bench.interleaved_rounds(runs, 5, order="alternate"))
    fp32_ns = medians["fp32"] / workload.vertex_lights * 1e9
    calibration_ns = medians["calibration"] / (tool.CALIBRATION_VERTICES * record["lights"]) * 1e9
    now = fp32_ns / calibration_ns
    drift = now / record["ratio"]
    assert 1.0 / TOLERANCE <= drift <= TOLERANCE, (
        f"docs/accuracy.md is stale: it publishes fp32 at {record['fp32_ns_per_vertex_light']:.2f} ns per vertex-light "
        f"({record['ratio']:.4f} of the calibration's time), the engine now takes {now:.4f} of it ({fp32_ns:.2f} ns here): "
        f"{drift:.2f}x; rerun python tools/accuracy_cost.py")
