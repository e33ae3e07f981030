"""The small-call paths (warp_light.host_call, kernels.launch, plan_call's cache) against the
general ones: the same colours bit for bit, the same errors, from several threads.

The fast paths are exact by construction (float64 copies of float16/32/64 are exact; n - 0 = n;
the kernel's entry point called with the structure Warp's invoke builds), so every comparison
here is array_equal, not a tolerance.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

import warp_light as wl
from warp_light import host_call
from warp_light.kernels import launch

LIGHTS = [
    wl.Light(position=(2.0, 3.0, 4.0, 1.0), diffuse=(0.9, 0.7, 0.5, 1.0), specular=(1.0, 1.0, 1.0, 1.0),
             spot_direction=(-0.4, -0.6, -0.8), spot_cutoff=50.0, spot_exponent=3.0, attenuation=(1.0, 0.05, 0.01)),
    wl.Light(position=(-0.3, 0.5, 1.0, 0.0), ambient=(0.05, 0.05, 0.05, 1.0)),
]
MATERIALS = [wl.Material(specular=(0.5, 0.5, 0.5, 1.0), shininess=32.0), wl.Material(diffuse=(0.2, 0.9, 0.3, 0.5), shininess=5.5)]
MODEL = wl.LightModel(local_viewer=True, separate_specular=True)


def vertices(count: int, seed: int = 0, offset: float = 0.0):
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-5.0, 5.0, (count, 3)) + offset
    normals = rng.normal(size=(count, 3)) * rng.uniform(0.1, 3.0, (count, 1))
    return positions, normals


def calls(count: int):
    """Keyword arguments of shade_split calls exercising each argument of the kernel."""
    positions, normals = vertices(count, seed=count)
    rng = np.random.default_rng(count + 1)
    index = rng.integers(0, 2, count)
    colours = rng.uniform(0.0, 1.0, (count, 4))
    for precision in ("fp32", "fp64", "fp16"):
        yield dict(positions=positions, normals=normals, lights=LIGHTS, material=MATERIALS[0], model=MODEL, precision=precision)
    yield dict(positions=positions.astype(np.float32), normals=normals.astype(np.float32), lights=LIGHTS, material=MATERIALS,
               model=MODEL, material_index=index)
    yield dict(positions=positions.astype(np.float16), normals=normals.astype(np.float16), lights=LIGHTS[:1],
               material=MATERIALS[1], model=MODEL, vertex_color=colours, back=True)
    yield dict(positions=positions + 1e6, normals=normals * 1e30, lights=LIGHTS, material=MATERIALS[0], model=MODEL)  # normalized on the host
    yield dict(positions=np.rint(positions).astype(np.int32), normals=np.rint(normals).astype(np.int64), lights=LIGHTS,
               material=MATERIALS[0], model=MODEL)


def shade_all(count: int) -> list:
    results = []
    for call in calls(count):
        shaded = wl.shade_split(call.pop("positions"), call.pop("normals"), call.pop("lights"), call.pop("material"),
                                call.pop("model"), **call)
        results.append((shaded.primary, shaded.secondary))
    return results


def assert_same(first: list, second: list) -> None:
    assert len(first) == len(second)
    for number, ((primary, secondary), (primary2, secondary2)) in enumerate(zip(first, second)):
        np.testing.assert_array_equal(primary, primary2, err_msg=f"call {number}")
        np.testing.assert_array_equal(secondary, secondary2, err_msg=f"call {number}")


@pytest.fixture
def fresh_launch_states():
    """This thread's recorded launches dropped before and after (they are made per thread)."""
    launch._launches.__dict__.clear()
    yield
    launch._launches.__dict__.clear()


COUNTS = (1, 16, 17, 100, 1000)


@pytest.mark.parametrize("count", COUNTS)
def test_direct_entry_point_calls_match_launch_launch(count, fresh_launch_states, monkeypatch):
    direct = shade_all(count)
    assert all(state.direct == launch.direct_calls() for state in launch._launches.by_kernel.values())
    launch._launches.__dict__.clear()
    monkeypatch.setattr(launch, "_DIRECT", False)
    through_warp = shade_all(count)
    assert not any(state.direct for state in launch._launches.by_kernel.values())
    assert_same(direct, through_warp)


@pytest.mark.parametrize("count", COUNTS)
def test_staged_small_calls_match_the_general_path(count, monkeypatch):
    staged = shade_all(count)
    monkeypatch.setattr(host_call, "SMALL_CALL", 0)
    assert host_call.stage(*vertices(4)) is None
    assert_same(staged, shade_all(count))


def test_staging_takes_only_floats_it_holds_exactly():
    positions, normals = vertices(10)
    assert host_call.stage(positions.astype(np.float16), normals.astype(np.float32)) is not None
    assert host_call.stage(positions.astype(np.int32), normals) is None
    assert host_call.stage(positions, normals.astype(np.int16)) is None
    assert host_call.stage(positions.astype(np.longdouble), normals) is None
    assert host_call.stage(*vertices(host_call.SMALL_CALL)) is None


def test_views_of_a_grown_buffer_are_not_reused():
    first = shade_all(100)
    shade_all(3000)  # grows this thread's scratch buffers
    assert_same(first, shade_all(100))


def test_threads_get_the_colours_of_one_thread():
    expected = {count: shade_all(count) for count in (17, 100, 1000)}
    failures = []

    def work(count):
        try:
            for _ in range(3):
                assert_same(expected[count], shade_all(count))
        except Exception as error:  # reported by the main thread
            failures.append((count, error))

    threads = [threading.Thread(target=work, args=(count,)) for count in (17, 100, 1000, 100, 17, 1000)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not failures, failures


@pytest.mark.parametrize("bad", ["nan", "inf", "huge"])
def test_small_calls_name_the_first_bad_row(bad):
    positions, normals = vertices(50)
    value = {"nan": np.nan, "inf": np.inf, "huge": 1e308}[bad]
    for dtype in (np.float32, np.float64):
        for name in ("positions", "normals"):
            arrays = {"positions": positions.astype(dtype), "normals": normals.astype(dtype)}
            if bad == "huge" and (dtype == np.float32 or name == "normals"):
                continue  # not representable / a huge normal is normalized on the host, not refused
            arrays[name][23, 1] = value
            arrays[name][41, 0] = value
            message = rf"{name}\[23\] is not finite" if bad != "huge" else "positions extend"
            with pytest.raises(ValueError, match=message):
                wl.shade(arrays["positions"], arrays["normals"], LIGHTS)


def test_huge_float32_normals_are_normalized_on_the_host():
    positions, normals = vertices(40)
    normals32 = normals.astype(np.float32)
    normals32[5] = (3e38, -3e38, 1e38)  # squares overflow float32
    colours = wl.shade(positions, normals32, LIGHTS, MATERIALS[0], MODEL)
    # float64 normals take the general check (their squares may overflow float64): the same normalization
    np.testing.assert_array_equal(colours, wl.shade(positions, normals32.astype(np.float64), LIGHTS, MATERIALS[0], MODEL))
    assert np.isfinite(colours).all() and colours[5, 3] == MATERIALS[0].diffuse[3]


def test_a_changed_material_list_gets_a_new_plan():
    positions, normals = vertices(20)
    materials = [MATERIALS[0], MATERIALS[1]]
    index = np.arange(20) % 2
    before = wl.shade(positions, normals, LIGHTS, materials, MODEL, material_index=index)
    materials[1] = wl.Material(diffuse=(1.0, 0.0, 0.0, 1.0))
    after = wl.shade(positions, normals, LIGHTS, materials, MODEL, material_index=index)
    fresh = wl.shade(positions, normals, LIGHTS, list(materials), MODEL, material_index=index)
    np.testing.assert_array_equal(after, fresh)
    assert not np.array_equal(after[1::2], before[1::2])
    np.testing.assert_array_equal(after[0::2], before[0::2])


def test_back_one_is_refused_after_back_true_was_planned():
    positions, normals = vertices(5)
    wl.shade(positions, normals, LIGHTS, back=True)
    with pytest.raises(TypeError, match="back must be a bool"):
        wl.shade(positions, normals, LIGHTS, back=1)
