"""tools/support/bench.py, the benchmark kit: the order runs are timed in, medians, README sections.

No time is asserted (tests do not time things); what is checked is which run goes when, that
each run's times are its own, and that a README section is replaced exactly between its markers.
"""

from __future__ import annotations

import re

import pytest

from tools.support import bench


def recording_runs(keys, calls):
    return {key: (lambda key=key: calls.append(key)) for key in keys}


def test_alternate_order_reverses_every_second_round():
    calls = []
    samples = bench.interleaved_rounds(recording_runs("abc", calls), 3, order="alternate")
    assert "".join(calls) == "abc" + "cba" + "abc"
    assert sorted(samples) == ["a", "b", "c"] and all(len(times) == 3 and min(times) >= 0.0 for times in samples.values())


def test_shuffled_rounds_run_everything_once_per_round_and_report_progress():
    calls, reported = [], []
    bench.interleaved_rounds(recording_runs(range(6), calls), 4, order="shuffle", seed=3,
                             progress=lambda done, total, samples: reported.append((done, total, len(samples[0]))))
    rounds = [calls[i:i + 6] for i in range(0, 24, 6)]
    assert all(sorted(round_) == list(range(6)) for round_ in rounds)
    assert len({tuple(round_) for round_ in rounds}) > 1  # the order changes between rounds
    assert reported == [(1, 4, 1), (2, 4, 2), (3, 4, 3), (4, 4, 4)]


def test_bad_rounds_and_orders_are_refused():
    with pytest.raises(ValueError, match="rounds"):
        bench.interleaved_rounds({"a": lambda: None}, 0)
    with pytest.raises(ValueError, match="order"):
        bench.interleaved_rounds({"a": lambda: None}, 1, order="random")


def test_medians_are_per_key():
    assert bench.medians({"a": [3.0, 1.0, 2.0], "b": [4.0, 10.0]}) == {"a": 2.0, "b": 7.0}


def test_marked_section_is_replaced_between_its_markers_only(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# T\n\n<!-- table:begin (written by old.py) -->\nold\nrows\n<!-- table:end -->\ntail\n"
                      "<!-- other:begin -->\nkept\n<!-- other:end -->\n")
    assert bench.rewrite_marked_section(readme, "table", "| a |\n|---|\n", "tools/new.py")
    assert readme.read_text() == ("# T\n\n<!-- table:begin (written by tools/new.py) -->\n| a |\n|---|\n<!-- table:end -->\ntail\n"
                                  "<!-- other:begin -->\nkept\n<!-- other:end -->\n")
    assert bench.replace_marked_section(readme.read_text(), "other", "new").endswith("<!-- other:begin -->\nnew\n<!-- other:end -->\n")


def test_a_missing_marker_or_file_leaves_everything_alone(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("<!-- table:begin -->\nno end\n")
    assert not bench.rewrite_marked_section(readme, "table", "x")
    assert readme.read_text() == "<!-- table:begin -->\nno end\n"
    assert not bench.rewrite_marked_section(tmp_path / "absent.md", "table", "x")
    assert bench.replace_marked_section("<!-- table:end -->\n<!-- table:begin -->\n", "table", "x") is None


def test_machine_description_names_cpu_cores_load_and_utc_date():
    machine = bench.machine_description(("numpy", "no_such_module_here"))
    assert machine["cpu"] and machine["cores"] >= 1 and len(machine["load_average"]) == 3
    assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC", machine["date"])
    assert list(machine["versions"]) == ["numpy"]  # what is not importable is left out
    line = bench.machine_line(machine)
    assert line.startswith(f"{machine['cpu']}, {machine['cores']} cores") and line.endswith(machine["date"])


def test_status_kib_reads_the_resident_set_that_statm_reports():
    """VmRSS (KiB, /proc/self/status) against the resident pages of /proc/self/statm."""
    import resource

    from tools.support import bench as kit

    rss_kib = kit.status_kib("VmRSS")
    with open("/proc/self/statm") as statm:
        resident_pages = int(statm.read().split()[1])
    assert abs(rss_kib - resident_pages * resource.getpagesize() // 1024) < 0.05 * rss_kib + 1024
    assert kit.status_kib("VmHWM") >= rss_kib - 1024
    with pytest.raises(KeyError):
        kit.status_kib("NoSuchField")
