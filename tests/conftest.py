"""Suite-wide setup: both cores when pytest-xdist is installed, one process when it is not.

Most of a cold run is compiling Warp kernels (one per feature key, 1-3 s each, single-threaded),
so ``python -m pytest`` runs on every core (``-n auto``) when pytest-xdist is importable. Without
it, the same command runs the suite in one process: xdist is not required. ``-n 0`` (or any
``-n``) given on the command line wins, and so does ``-p no:xdist``.
"""

from __future__ import annotations

import pytest


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config: pytest.Config) -> None:
    # Runs before xdist's own (tryfirst) hook, which turns "auto" into the core count; xdist
    # workers (config.workerinput) and runs without the plugin keep what they have.
    if hasattr(config, "workerinput") or not config.pluginmanager.hasplugin("xdist"):
        return
    if getattr(config.option, "numprocesses", 0) is None:  # no -n given (xdist turns auto into 0 under --pdb)
        config.option.numprocesses = "auto"
