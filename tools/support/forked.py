"""Run a function in a forked child process, for tests of fork safety (tests and tools only)."""

from __future__ import annotations

import multiprocessing


def run_forked(target, args=(), timeout: float = 30.0) -> tuple[bool, int | None]:
    """Run ``target(*args)`` in a child made by fork; (stuck, exit code).

    A child still running after ``timeout`` seconds is killed and reported stuck (a thread
    pool inherited from the parent without its threads waits forever).
    """
    child = multiprocessing.get_context("fork").Process(target=target, args=args)
    child.start()
    child.join(timeout=timeout)
    stuck = child.is_alive()
    if stuck:
        child.kill()
        child.join()
    return stuck, child.exitcode
