"""Fixtures of the hard-case suite (helpers are in hard_case_support.py)."""

from __future__ import annotations

import json
import os

import pytest

# OpenGL chooses its platform once, when it is first imported: before any test imports it.
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")


@pytest.fixture(scope="session")
def mesa():
    """tools.support.mesa_oracle with a working OSMesa context, for the cases where Mesa follows the spec.

    Skips when Mesa is unavailable (tests/conformance fails instead under CI=true).
    """
    try:
        from tools.support import mesa_oracle
    except Exception as error:  # ImportError, or OSMesa's library failing to load
        pytest.skip(f"tools.support.mesa_oracle unavailable: {type(error).__name__}: {error}")
    available, detail = mesa_oracle.mesa_available()
    if not available:
        pytest.skip(f"no OSMesa context: {detail}")
    return mesa_oracle


def pytest_sessionfinish(session):
    """With HARD_CASES_REPORT=path, write every measured difference of the run there (JSON)."""
    path = os.environ.get("HARD_CASES_REPORT")
    if path:
        from hard_case_support import RECORDS

        with open(path, "w") as report:
            json.dump([dict(test=t, what=w, error=e, tolerance=tol) for t, w, e, tol in RECORDS], report, indent=0)
