"""Fixtures of the Mesa conformance suite.

Mesa's llvmpipe (through OSMesa and PyOpenGL) is the independent oracle here. Without it the
tests skip and say why; with CI=true a missing OSMesa fails them instead, so that CI cannot
pass without running the comparison.
"""

from __future__ import annotations

import os

import pytest

# OpenGL chooses its platform once, when it is first imported: before any test imports it.
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

IN_CI = os.environ.get("CI", "").lower() == "true"


def _missing(reason: str):
    if IN_CI:
        pytest.fail(f"CI=true and the Mesa oracle is unavailable: {reason}", pytrace=False)
    pytest.skip(reason)


@pytest.fixture(scope="session")
def mesa():
    """The tools.support.mesa_oracle module, with a working OSMesa context on this thread."""
    try:
        from tools.support import mesa_oracle
    except Exception as error:  # ImportError, or OSMesa's library failing to load
        _missing(f"tools.support.mesa_oracle cannot be imported (PyOpenGL + libOSMesa needed): {type(error).__name__}: {error}")
    available, detail = mesa_oracle.mesa_available()
    if not available:
        _missing(f"no OSMesa context: {detail}")
    return mesa_oracle


@pytest.fixture(scope="session")
def engine_shade():
    """warp_light.shade and warp_light.shade_split (the engine under test)."""
    import warp_light

    if not hasattr(warp_light, "shade"):
        _missing("warp_light.shade is not available yet")
    return warp_light.shade, warp_light.shade_split
