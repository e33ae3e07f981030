"""Fixtures of the hard-case suite (helpers are in hard_case_support.py)."""

from __future__ import annotations

import os

import pytest

# OpenGL chooses its platform once, when it is first imported: before any test imports it.
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")


@pytest.fixture(scope="session")
def mesa():
    """warp_light.mesa_oracle with a working OSMesa context, for the cases where Mesa follows the spec.

    Skips when Mesa is unavailable (tests/conformance fails instead under CI=true).
    """
    try:
        from warp_light import mesa_oracle
    except Exception as error:  # ImportError, or OSMesa's library failing to load
        pytest.skip(f"warp_light.mesa_oracle unavailable: {type(error).__name__}: {error}")
    available, detail = mesa_oracle.mesa_available()
    if not available:
        pytest.skip(f"no OSMesa context: {detail}")
    return mesa_oracle
