"""The benchmark kit of tools/: what machine the numbers belong to, timing rounds, README sections.

Every benchmark stamps its report with :func:`machine_description` (CPU model, cores, load
average, UTC date, versions), times with :func:`seconds`, :func:`median_seconds` or
:func:`interleaved_rounds` (medians, the runs of a round interleaved so that the shared
machine's noise falls on all of them alike), and puts its summary into the README between
``<!-- NAME:begin ... -->`` and ``<!-- NAME:end -->`` with :func:`rewrite_marked_section`.
"""

from __future__ import annotations

import datetime
import os
import platform
import re
import statistics
import subprocess
import time
from collections.abc import Callable, Hashable, Iterable, Mapping
from pathlib import Path

import numpy as np

# ---------------------------------------------------------------------------------------------
# The machine


def _lscpu() -> dict[str, str]:
    try:
        output = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
    except OSError:
        return {}
    return {key.strip(): value.strip() for key, value in (line.split(":", 1) for line in output.splitlines() if ":" in line)}


def _version(module: str) -> str | None:
    try:
        return str(__import__(module).__version__)
    except Exception:  # not installed, or broken: the report says nothing of it
        return None


def load_average() -> list[float]:
    """The 1, 5 and 15-minute load averages, rounded to 0.01 ([] where the OS has none)."""
    return [round(load, 2) for load in os.getloadavg()] if hasattr(os, "getloadavg") else []


def utc_now() -> str:
    """The date and time in UTC, e.g. '2026-12-15 08:14 UTC'."""
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def machine_description(modules: Iterable[str] = ("numpy", "warp")) -> dict:
    """What the numbers were measured on, for a report's header and its JSON.

    Args:
        modules: modules whose ``__version__`` goes into ``versions`` (the ones not importable
            are left out).

    Returns:
        ``{"cpu": lscpu's model name, "cores": os.cpu_count(), "simd": "AVX-512", "AVX2" or "",
        "python": version, "versions": {module: version}, "load_average": [1, 5, 15 minutes],
        "date": "YYYY-MM-DD HH:MM UTC"}``.
    """
    fields = _lscpu()
    flags = fields.get("Flags", "").split()
    simd = "AVX-512" if "avx512f" in flags else ("AVX2" if "avx2" in flags else "")
    versions = {module: version for module in modules if (version := _version(module)) is not None}
    return {
        "cpu": fields.get("Model name") or platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "simd": simd,
        "python": platform.python_version(),
        "versions": versions,
        "load_average": load_average(),
        "date": utc_now(),
    }


def machine_line(machine: Mapping) -> str:
    """One line for a report: 'CPU, N cores (SIMD); Python x, numpy y, warp z; load average a b c; DATE'."""
    cores = f"{machine['cpu']}, {machine['cores']} cores" + (f" ({machine['simd']})" if machine.get("simd") else "")
    versions = ", ".join([f"Python {machine['python']}"] + [f"{name} {version}" for name, version in machine["versions"].items()])
    load = " ".join(f"{value:.2f}" for value in machine["load_average"]) or "n/a"
    return f"{cores}; {versions}; load average {load}; {machine['date']}"


# ---------------------------------------------------------------------------------------------
# Timing


def status_kib(field_name: str) -> int:
    """A memory figure of this process from /proc/self/status (VmRSS, VmHWM...), in KiB."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith(field_name + ":"):
                return int(line.split()[1])
    raise KeyError(field_name)


def reset_peak_rss() -> bool:
    """Reset the kernel's resident-set high-water mark (VmHWM) to the current RSS (Linux:
    /proc/self/clear_refs 5); False where that is unsupported."""
    try:
        with open("/proc/self/clear_refs", "w") as clear_refs:
            clear_refs.write("5")
        return True
    except OSError:
        return False


def seconds(function: Callable[[], object]) -> float:
    """Wall-clock seconds of one call of ``function`` (time.perf_counter)."""
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def median_seconds(function: Callable[[], object], rounds: int) -> float:
    """The median of ``rounds`` timed calls of ``function`` in a row."""
    if rounds < 1:
        raise ValueError(f"rounds must be >= 1, got {rounds}")
    return statistics.median(seconds(function) for _ in range(rounds))


def interleaved_rounds(runs: Mapping[Hashable, Callable[[], object]], rounds: int, *, order: str = "alternate", seed: int = 0,
                       progress: Callable[[int, int, dict], None] | None = None) -> dict[Hashable, list[float]]:
    """Time every run once per round, for ``rounds`` rounds: a burst of load on the shared machine
    then hits every run alike instead of all rounds of one.

    Args:
        runs: key -> a call to time (warm it up before: the first call compiles).
        rounds: how many times each run is timed.
        order: "alternate" (the given order, reversed every second round, so that no run is
            always first) or "shuffle" (a new random order each round, from ``seed``).
        progress: called as progress(round, rounds, samples) after each round (round from 1;
            samples as returned, so far).

    Returns:
        key -> its ``rounds`` times in seconds, in round order.
    """
    if rounds < 1:
        raise ValueError(f"rounds must be >= 1, got {rounds}")
    if order not in ("alternate", "shuffle"):
        raise ValueError(f"order must be 'alternate' or 'shuffle', got {order!r}")
    keys = list(runs)
    generator = np.random.default_rng(seed)
    samples: dict[Hashable, list[float]] = {key: [] for key in keys}
    for round_index in range(rounds):
        if order == "shuffle":
            this_round = [keys[index] for index in generator.permutation(len(keys))]
        else:
            this_round = keys if round_index % 2 == 0 else keys[::-1]
        for key in this_round:
            samples[key].append(seconds(runs[key]))
        if progress is not None:
            progress(round_index + 1, rounds, samples)
    return samples


def medians(samples: Mapping[Hashable, list[float]]) -> dict[Hashable, float]:
    """key -> the median of its times."""
    return {key: statistics.median(times) for key, times in samples.items()}


# ---------------------------------------------------------------------------------------------
# README sections between markers


def begin_marker(name: str, writer: str | None = None) -> str:
    """``<!-- NAME:begin -->``, or ``<!-- NAME:begin (written by WRITER) -->``."""
    return f"<!-- {name}:begin (written by {writer}) -->" if writer else f"<!-- {name}:begin -->"


def end_marker(name: str) -> str:
    return f"<!-- {name}:end -->"


def replace_marked_section(text: str, name: str, body: str, writer: str | None = None) -> str | None:
    """``text`` with what stands between NAME's begin and end markers replaced by ``body``.

    The begin marker is found with or without a ``(written by ...)`` note and is written back
    with ``writer``'s. Returns None when ``text`` lacks either marker.
    """
    begin = re.search(rf"<!-- {re.escape(name)}:begin(?: \([^)]*\))? -->", text)
    end = text.find(end_marker(name), begin.end()) if begin else -1
    if begin is None or end < 0:
        return None
    return f"{text[:begin.start()]}{begin_marker(name, writer)}\n{body.strip(chr(10))}\n{text[end:]}"


def rewrite_marked_section(path: Path, name: str, body: str, writer: str | None = None) -> bool:
    """Replace the marked section NAME of the file at ``path`` (see replace_marked_section).

    Returns False, and leaves the file alone, when the file or a marker is missing.
    """
    path = Path(path)
    if not path.is_file():
        return False
    text = replace_marked_section(path.read_text(), name, body, writer)
    if text is None:
        return False
    path.write_text(text)
    return True
