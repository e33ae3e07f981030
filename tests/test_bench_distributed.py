"""tools/bench_distributed.py in --quick mode, through ``warp-light bench distributed``: it runs,
reports a row per case and worker count with finite positive numbers, and writes its marked
section into the report given (speed is not asserted: the benchmark measures it)."""

from __future__ import annotations

import math
import re
import pytest

from warp_light.cli import main

pytest.importorskip("distributed")


@pytest.mark.slow  # starts local clusters: tens of seconds
def test_quick_benchmark_writes_its_section(tmp_path):
    report = tmp_path / "distributed.md"
    report.write_text("# head\n\n<!-- bench:begin -->\nSTALE-SECTION\n<!-- bench:end -->\ntail\n")
    assert main(["bench", "distributed", "--quick", "--workers", "1,2", "--files", "2", "--output", str(report)]) == 0
    text = report.read_text()
    assert text.startswith("# head") and text.rstrip().endswith("tail") and "STALE-SECTION" not in text
    rows = re.findall(r"^\| (animation|assets) \| (\d) \| (\d+) \| ([\d.]+) \| ([\d.]+)x \| ([\d.]+) \|", text, re.M)
    assert [(case, workers) for case, workers, *_ in rows] == [("animation", "1"), ("animation", "2"), ("assets", "1"),
                                                              ("assets", "2")]
    for _, _, chunks, wall, speedup, efficiency in rows:
        assert int(chunks) >= 1 and all(math.isfinite(float(v)) and float(v) > 0 for v in (wall, speedup, efficiency))
    assert "Projection, not a measurement" in text
    projected = re.findall(r"^\| (\d+) \| (\d+) \| ([\d.]+) \| ([\d.]+)x \|$", text, re.M)
    assert [int(machines) for machines, *_ in projected] == [1, 2, 4, 8, 16, 32]
