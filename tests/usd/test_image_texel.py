"""DecodedImage.texel (one texel as Python floats) holds the same numbers as ``at``'s row.

``at`` gathers with numpy (the array path); ``texel`` reads one code per channel from the
tables. Every texel of images of each channel layout (grey, grey + alpha, RGB, RGBA; sRGB and
raw; 16-bit float texels) is compared by its float64 bytes.
"""

from __future__ import annotations

import numpy as np
import pytest

from warp_light.usd import images

LAYOUTS = [(8, 1, "auto"), (8, 2, "auto"), (8, 3, "auto"), (8, 4, "auto"), (8, 3, "raw"), (8, 4, "sRGB"), (16, 1, "raw"), (16, 1, "sRGB")]


@pytest.mark.parametrize("bits, channels, color_space", LAYOUTS)
def test_texel_is_ats_row(bits, channels, color_space):
    generator = np.random.default_rng(bits * 10 + channels)
    height, width = 3, 5
    if bits == 8:
        data = generator.integers(0, 256, (height, width, channels), dtype=np.uint8)
    else:
        data = generator.random((height, width, 1))
    image = images._as_decoded(data, bits, color_space)
    rows, columns = np.meshgrid(np.arange(height), np.arange(width), indexing="ij")
    gathered = image.at(rows.ravel(), columns.ravel())
    for number, (row, column) in enumerate(zip(rows.ravel().tolist(), columns.ravel().tolist())):
        one = image.texel(row, column)
        assert all(isinstance(value, float) for value in one)
        assert np.asarray(one, dtype=np.float64).tobytes() == gathered[number].tobytes(), (row, column)
    # the bottom-left texel (row 0) is the file's last row: a value that differs between rows
    if bits == 8 and channels >= 3:
        assert image.texel(0, 0)[0] == (images._SRGB_TABLE if image.srgb else images._RAW_TABLE)[int(data[-1, 0, 0])]
