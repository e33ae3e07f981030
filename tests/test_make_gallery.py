"""tools/make_gallery.py: the gallery's images and markdown, and what issue 13 asks them to show:
the Vehicles kit in its texture colours (not the 0.18 fallback grey), the Teapot lit without
saturation, with the default options. Skipped only without shared/assets beside the clone."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from tools import make_gallery

pytestmark = pytest.mark.skipif(not make_gallery.ASSETS.is_dir(), reason="shared/assets is beside the clone (CI); absent here")

ENTRIES = {entry.slug: entry for entry in make_gallery.ENTRIES}


def test_make_gallery_writes_the_images_and_the_table(tmp_path):
    markdown = make_gallery.make_gallery(tmp_path, entries=[ENTRIES["tractor"], ENTRIES["bunny"]], size=48)
    text = markdown.read_text()
    for name in ("tractor.png", "tractor_reference.png", "bunny.png"):
        image = tmp_path / "images" / "gallery" / name
        assert image.is_file() and f"images/gallery/{name}" in text
        assert Image.open(image).width == 48
    assert "CC0 (Vehicles/readme.md)" in text and "Apache-2.0 (warp-lang's wheel)" in text
    assert "| **Warp: bunny**" in text and "none ships with the asset" in text


def test_the_tractor_shows_its_texture_colours(tmp_path):
    result = make_gallery.render_entry(ENTRIES["tractor"], tmp_path, size=96)
    pixels = np.asarray(Image.open(tmp_path / result.image), dtype=np.float64)
    red = (pixels[..., 0] > 2.0 * pixels[..., 1] + 10) & (pixels[..., 0] > 2.0 * pixels[..., 2] + 10)
    assert red.sum() > 50  # the red body, not the uniform 0.18 grey of unread textures
    assert result.saturated == 0.0


def test_the_teapot_is_lit_without_saturation(tmp_path):
    result = make_gallery.render_entry(ENTRIES["teapot"], tmp_path, size=64)
    assert result.saturated < 0.01  # a specular highlight at most (the teapot was mostly white)
    pixels = np.asarray(Image.open(tmp_path / result.image), dtype=np.float64)
    assert pixels[..., 1].max() > 150  # lit: its lime green is bright where it faces the headlight
