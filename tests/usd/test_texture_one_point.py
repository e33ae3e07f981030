"""UVTexture's one-point sample (a texture at a constant st) is bit for bit the array path's.

``_sample_one`` redoes ``_sample``'s arithmetic on Python floats; each case compares the bytes
of both results (signs of zero included) over wrap modes, image sizes and channel layouts, st
values on and between texel centres, far outside the image, and through a UsdTransform2d.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from warp_light.usd import images, textures

MODES = ("black", "clamp", "repeat", "mirror")
ST_VALUES = (0.0, -0.0, 0.5, 0.25, 1.0, 0.999999, -0.125, -1.0, -3.75, 2.5, 7.0 / 3.0, 1e-300, 123456.789, -1e9, 1e300)


def _texture(**fields):
    base = dict(node="/T", file="t.png", resolved="t.png", wrap_s="black", wrap_t="black", scale=(1.0, 1.0, 1.0, 1.0),
                bias=(0.0, 0.0, 0.0, 0.0), fallback=(0.0, 0.0, 0.0, 1.0), color_space="auto", st_primvar=None,
                st_value=(0.0, 0.0), st_transform=None)
    base.update(fields)
    return textures.UVTexture(**base)


def _images():
    generator = np.random.default_rng(7)
    found = []
    for height, width, channels in ((1, 1, 3), (1, 3, 4), (5, 2, 1), (3, 4, 2), (4, 4, 3)):
        codes = generator.integers(0, 256, (height, width, channels), dtype=np.uint8)
        found.append(images._as_decoded(codes, 8, "auto"))
    found.append(images._as_decoded(generator.random((3, 5, 1)), 16, "raw"))  # float texels
    return found


@pytest.mark.parametrize("image_number", range(6))
def test_one_point_is_the_array_path(image_number):
    image = _images()[image_number]
    for wrap_s, wrap_t in itertools.product(MODES, MODES):
        for s, t in itertools.product(ST_VALUES, ST_VALUES[::3]):
            texture = _texture(wrap_s=wrap_s, wrap_t=wrap_t, st_value=(s, t), scale=(0.5, 2.0, 1.0, 0.25), bias=(0.1, -0.2, 0.0, 0.3))
            expected = texture._sample(image, np.asarray([[s, t]], dtype=np.float64))
            found = texture._sample_one(image)
            assert found.shape == (1, 4) and found.dtype == np.float64
            assert found.tobytes() == expected.tobytes(), (wrap_s, wrap_t, s, t)


@pytest.mark.parametrize("transform", [((2.0, 0.5), 30.0, (0.1, -0.3)), ((1.0, 1.0), 90.0, (0.0, 0.0)), ((1e300, 1e300), 45.0, (0.0, 0.0)),
                                       ((-1.0, 3.0), -400.0, (5.5, 0.25))])
def test_one_point_through_a_transform2d(transform):
    image = _images()[4]
    for mode in MODES:
        for s, t in itertools.product(ST_VALUES[:9], repeat=2):
            texture = _texture(wrap_s=mode, wrap_t=mode, st_value=(s, t), st_transform=transform, fallback=(0.25, 0.5, 0.75, 1.0))
            expected = texture._sample(image, np.asarray([[s, t]], dtype=np.float64))
            assert texture._sample_one(image).tobytes() == expected.tobytes(), (mode, s, t)
