"""tools/make_docs.py in a small run: the files it says it wrote, with the layout they must have.

Sizes are derived by hand from the contact-sheet layout (8 px padding around and between cells,
28 px caption strip under each image); the fp16/fp64 bound is the engine's documented fp16
tolerance (tests/test_engine.py, 5e-3).
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from warp_light.render import render_file
from warp_light import shade_file

ROOT = Path(__file__).resolve().parent.parent
WIDTH, HEIGHT = 40, 32
PADDING, CAPTION = 8, 28


def load_tool():
    spec = importlib.util.spec_from_file_location("make_docs", ROOT / "tools" / "make_docs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow  # shades and renders a scene three times (compiling kernels when the cache is cold)
def test_contact_sheet_and_compare_are_written_where_printed(tmp_path, capsys):
    tool = load_tool()
    argv = ["--out", str(tmp_path), "--size", f"{WIDTH}x{HEIGHT}", "--only", "contact-sheet,compare", "--scenes", "distant_sphere"]
    assert tool.main(argv) == 0
    printed = capsys.readouterr().out.splitlines()
    sheet = tmp_path / "scenes" / "images" / "contact_sheet.png"
    difference = tmp_path / "docs" / "images" / "fp16_vs_fp64.png"
    assert [line for line in printed if not line.startswith("#")] == [str(sheet), str(difference)]
    assert not (tmp_path / "scenes" / "images" / "distant_sphere.png").exists()  # "scenes" was not asked for

    with Image.open(sheet) as opened:
        assert opened.size == (PADDING + WIDTH + PADDING, PADDING + HEIGHT + CAPTION + PADDING)
        tile = np.asarray(opened.convert("RGB"))[PADDING:PADDING + HEIGHT, PADDING:PADDING + WIDTH]
    shade_file(ROOT / "scenes" / "distant_sphere.usda", tmp_path / "direct.lit.usda", warn=lambda message: None)
    direct = render_file(tmp_path / "direct.lit.usda", width=WIDTH, height=HEIGHT)
    np.testing.assert_array_equal(tile, np.round(np.clip(direct, 0, 1) * 255).astype(np.uint8))

    with Image.open(difference) as opened:  # three panels: fp16 | fp64 | difference
        assert opened.size == (PADDING + 3 * (WIDTH + PADDING), PADDING + HEIGHT + CAPTION + PADDING)
    largest = float(re.search(r"max \|fp16 - fp64\| = (\S+)", "\n".join(printed)).group(1))
    assert 0.0 < largest < 5e-3


def test_dry_run_lists_every_image_and_writes_nothing(tmp_path, capsys):
    tool = load_tool()
    assert tool.main(["--out", str(tmp_path), "--dry-run"]) == 0
    printed = capsys.readouterr().out.splitlines()
    images = tmp_path / "scenes" / "images"
    scenes = sorted(path.stem for path in (ROOT / "scenes").glob("*.usda") if not path.name.endswith(".lit.usda"))
    assert sorted(Path(line).stem for line in printed if Path(line).parent == images and Path(line).stem != "contact_sheet") == scenes
    assert str(images / "contact_sheet.png") in printed and str(tmp_path / "docs" / "images" / "fp16_vs_fp64.png") in printed
    assert not any(tmp_path.iterdir())
