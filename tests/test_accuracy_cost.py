"""tools/accuracy_cost.py in a small configuration: a table row per mode, finite numbers, a PNG.

Run through ``warp-light bench accuracy`` (the CLI's registration is part of what is tested).
The modes are a few of the full list (every kernel of a mode compiles once per machine); the
full list itself is checked against the approximations warp_light.approx offers.
"""

import importlib.util
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from warp_light import approx as approximations
from warp_light import cli

TOOL = Path(__file__).resolve().parents[1] / "tools" / "accuracy_cost.py"


def load_tool():
    spec = importlib.util.spec_from_file_location("accuracy_cost", TOOL)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def table_rows(markdown: str) -> dict[str, list[str]]:
    """The main table's rows: mode name (bold removed) -> cells."""
    main = markdown.split("## Per workload")[0]
    rows = {}
    for line in main.splitlines():
        if line.startswith("| ") and not line.startswith("| mode") and not line.startswith("|---"):
            cells = [cell.strip() for cell in line.strip("|").split("|")]
            rows[cells[0].strip("*")] = cells
    return rows


def numbers(cell: str) -> list[float]:
    return [float(value) for value in re.findall(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?", cell)]


def test_every_precision_and_approximation_is_a_mode():
    tool = load_tool()
    modes = tool.all_modes()
    names = [mode.name for mode in modes]
    assert len(names) == len(set(names))
    offered = {name.split("[")[0] for name in approximations.NAMES} - {"exact", "half-storage"}  # half storage is fp16
    for precision in ("fp64", "fp32", "fp16"):
        assert tool.Mode(precision, precision, "exact") in modes
        for name in offered:
            assert any(mode.precision == precision and mode.approx == name for mode in modes), (precision, name)
    assert any("half-storage" in mode.approx for mode in modes)
    for mode in modes:
        approximations.parse(mode.approx)  # every mode's text is valid


@pytest.mark.slow  # compiles and times five modes: about a minute and a half
def test_small_run_writes_a_row_per_mode_and_the_plot(tmp_path):
    chosen = "fp64,fp32,fp16,fp32 pow-table,mesa-like"
    status = cli.main(["bench", "accuracy", "--quick", "--repeats", "1", "--out", str(tmp_path), "--modes", chosen])
    assert status == 0
    markdown = (tmp_path / "docs" / "accuracy.md").read_text()
    rows = table_rows(markdown)
    tool = load_tool()
    expected = [mode.name for mode in tool.select_modes(chosen)]
    assert sorted(rows) == sorted(expected)
    for name, cells in rows.items():
        measured = [value for cell in cells[3:] for value in numbers(cell)]
        assert len(measured) >= 10 and all(math.isfinite(value) for value in measured), (name, cells)
        assert numbers(cells[3])[0] > 0.0  # ns per vertex-light
    # the reference comparison is real: fp64 is exact to rounding, the table lookup is not
    assert max(numbers(rows["fp64"][8])) < 1e-12
    assert max(numbers(rows["fp32 pow-table"][8])) > 1e-4
    assert re.search(r"Machine: .+, \d+ cores; \d{4}-\d\d-\d\d", markdown)  # stamped
    image = Image.open(tmp_path / "docs" / "images" / "accuracy_cost.png")
    assert image.size[0] > 500 and np.asarray(image).std() > 0
