"""The lanes kernel (W vertices per thread, warp_light/kernels.py) against the float64 reference.

Counts that are not multiples of the lane width (the engine pads the last lane group),
results that do not depend on the chunking (chunks start at multiples of W), materials
selected per lane, and the exponent paths (baked integer, run-time integer, non-integer).
Few keys on purpose: each compiles a kernel (about 3 s cold).
"""

import numpy as np
import pytest

import warp_light as wl
from warp_light import engine, kernel_cache
from warp_light import plan as plan_module
from warp_light.kernels import extent

LIGHTS = [
    wl.Light(position=(2.0, 3.0, 4.0, 1.0), spot_cutoff=60.0, spot_exponent=3.0, spot_direction=(-0.4, -0.6, -0.8),
             attenuation=(1.0, 0.05, 0.01), specular=(0.7, 0.7, 0.7)),
    wl.Light(position=(-1.0, 0.5, 1.0, 0.0), diffuse=(0.3, 0.5, 0.2), specular=(0.4, 0.4, 0.4)),
]
MATERIAL = wl.Material(ambient=(0.2, 0.1, 0.3), diffuse=(0.8, 0.6, 0.4), specular=(0.5, 0.5, 0.5), shininess=20.0)
MODEL = wl.LightModel(local_viewer=True)
TOLERANCE = {"fp32": 1e-5, "fp64": 1e-12}


def mesh(count: int, seed: int = 7):
    rng = np.random.default_rng(seed)
    return rng.uniform(-3.0, 3.0, (count, 3)), rng.normal(size=(count, 3))


@pytest.fixture
def restore_parallelism():
    previous = engine.configure()
    yield
    engine.configure(workers=previous.workers, parallel_threshold=previous.parallel_threshold, chunk_size=previous.chunk_size)


@pytest.mark.parametrize("precision", ["fp32", "fp64"])
@pytest.mark.parametrize("count", [1, 15, 17])
def test_counts_that_are_not_multiples_of_the_lane_width(precision, count):
    positions, normals = mesh(count)
    out = wl.shade(positions, normals, LIGHTS, MATERIAL, MODEL, precision=precision, out_dtype=np.float64)
    reference = wl.shade_reference(positions, normals, LIGHTS, MATERIAL, MODEL).color
    assert out.shape == (count, 4)
    np.testing.assert_allclose(out, reference, rtol=0, atol=TOLERANCE[precision])


def test_a_million_and_three_vertices():
    count = 1_000_003  # 62,500 lane groups and 3 vertices
    positions, normals = mesh(count, seed=3)
    out = wl.shade(positions, normals, LIGHTS, MATERIAL, MODEL)
    reference = wl.shade_reference(positions, normals, LIGHTS, MATERIAL, MODEL).color
    assert out.shape == (count, 4)
    assert np.abs(out - reference).max() < TOLERANCE["fp32"]
    # the last, partial lane group is computed as any other
    np.testing.assert_allclose(out[-3:], reference[-3:], rtol=0, atol=TOLERANCE["fp32"])


def test_chunk_bounds_start_on_lane_groups():
    settings = engine.Parallelism(workers=2, parallel_threshold=0, chunk_size=37)
    bounds = engine._chunk_bounds(1000, settings, 16)
    assert all(start % 16 == 0 for start, _ in bounds)
    assert bounds[0] == (0, 48) and bounds[-1][1] == 1000
    assert sum(stop - start for start, stop in bounds) == 1000


def test_bit_identical_whatever_the_chunking_with_a_partial_lane_group(restore_parallelism):
    positions, normals = mesh(1003, seed=11)
    engine.configure(workers=1, parallel_threshold=10**9, chunk_size=None)
    single = wl.shade_split(positions, normals, LIGHTS, MATERIAL, MODEL)
    for workers, chunk_size in ((2, None), (2, 1), (2, 40), (3, 500)):
        engine.configure(workers=workers, parallel_threshold=0, chunk_size=chunk_size)
        chunked = wl.shade_split(positions, normals, LIGHTS, MATERIAL, MODEL)
        np.testing.assert_array_equal(chunked.primary, single.primary, err_msg=f"{workers} workers, chunks {chunk_size}")
        np.testing.assert_array_equal(chunked.secondary, single.secondary)


@pytest.mark.parametrize("shininess", [(20.0, 20.0, 20.0), (0.0, 7.0, 64.5)], ids=["same", "per-lane"])
def test_indexed_materials_per_lane(shininess):
    # Every lane of a group takes another material; with one shininess for all the kernel
    # takes the uniform exponent path, with three (one non-integer) the per-lane one.
    materials = [
        wl.Material(ambient=(0.2, 0.1, 0.3), diffuse=(0.8, 0.6, 0.4), specular=(0.5, 0.5, 0.5), shininess=shininess[0]),
        wl.Material(emission=(0.1, 0.0, 0.0), diffuse=(0.1, 0.9, 0.2, 0.5), specular=(1.0, 0.2, 0.2), shininess=shininess[1]),
        wl.Material(ambient=(0.5, 0.5, 0.5), diffuse=(0.0, 0.3, 0.9, 0.25), specular=(0.2, 0.9, 0.3), shininess=shininess[2]),
    ]
    positions, normals = mesh(101, seed=5)
    index = np.arange(101) % 3
    out = wl.shade(positions, normals, LIGHTS, materials, MODEL, material_index=index)
    reference = np.empty((101, 4))
    for m in range(3):
        rows = index == m
        reference[rows] = wl.shade_reference(positions[rows], normals[rows], LIGHTS, materials[m], MODEL).color
    np.testing.assert_allclose(out, reference, rtol=0, atol=TOLERANCE["fp32"])


@pytest.mark.parametrize("shininess", [300.0, 12.25], ids=["integer-at-run-time", "non-integer"])
def test_exponents_that_are_not_baked(shininess):
    # Above BAKED_EXPONENT_LIMIT an integer exponent is squared at run time; a fraction uses pow.
    assert plan_module.bakeable_exponent(shininess) is None and plan_module.bakeable_exponent(32.0) == 32
    material = wl.Material(diffuse=(0.5, 0.5, 0.5), specular=(1.0, 1.0, 1.0), shininess=shininess)
    positions, normals = mesh(40, seed=9)
    out = wl.shade(positions, normals, LIGHTS, material, MODEL)
    reference = wl.shade_reference(positions, normals, LIGHTS, material, MODEL).color
    np.testing.assert_allclose(out, reference, rtol=0, atol=TOLERANCE["fp32"])


def test_baked_and_run_time_exponents_agree_bit_for_bit(monkeypatch):
    # The same squarings in the same order: a large call's baked kernel and a small call's
    # run-time squaring give identical colours.
    positions, normals = mesh(300, seed=13)
    run_time = wl.shade(positions, normals, LIGHTS, MATERIAL, MODEL)
    monkeypatch.setattr(plan_module, "BAKE_THRESHOLD", 1)
    baked = wl.shade(positions, normals, LIGHTS, MATERIAL, MODEL)
    assert wl.plan_call(LIGHTS, MATERIAL, MODEL, vertex_count=300).exponents == (20, (3, None))
    np.testing.assert_array_equal(baked, run_time)


@pytest.fixture
def launched(monkeypatch):
    """The kernels wp.launch is called with, in order (the engine records one Launch per kernel
    and thread with wp.launch(..., record_cmd=True): this thread's records are dropped first)."""
    import warp as wp

    from warp_light.kernels import launch as launch_module

    monkeypatch.setattr(launch_module._launches, "by_kernel", {}, raising=False)
    kernels_launched = []
    launch = wp.launch

    def recording(kernel, *arguments, **options):
        kernels_launched.append(kernel)
        return launch(kernel, *arguments, **options)

    monkeypatch.setattr(wp, "launch", recording)
    return kernels_launched


@pytest.mark.parametrize("count", [300, plan_module.BAKE_THRESHOLD], ids=["run-time", "baked"])
def test_the_plans_kernel_name_is_the_kernel_launched(count, launched):
    positions, normals = mesh(count, seed=17)
    plan = wl.plan_call(LIGHTS, MATERIAL, MODEL, vertex_count=count)
    assert (plan.exponents is None) == (count < plan_module.BAKE_THRESHOLD)
    out = wl.run_plan(plan, positions, normals)
    np.testing.assert_array_equal(out, wl.shade(positions, normals, LIGHTS, MATERIAL, MODEL))
    shading = [kernel for kernel in launched if kernel.module is not extent._kernel("float32").module
               and kernel.module is not extent._kernel("float64").module]  # (the positions' bounds: kernels.extent)
    assert {kernel.key for kernel in shading} == {plan.kernel_name}
    (module,) = {kernel.module for kernel in shading}
    assert module.name.startswith(plan.kernel_name + "_")
    # kernel_cache reports that very module (baked exponents included), now compiled
    status = kernel_cache.kernel_status(plan)
    assert status.kernel == plan.kernel_name and status.cached
    assert status.module == module.get_module_identifier(block_dim=kernel_cache.CPU_BLOCK_DIM)


def test_kernel_status_of_a_baked_plan_is_not_the_run_time_kernels():
    small = wl.plan_call(LIGHTS, MATERIAL, MODEL, vertex_count=10)
    baked = wl.plan_call(LIGHTS, MATERIAL, MODEL, vertex_count=plan_module.BAKE_THRESHOLD)
    assert baked.exponents is not None
    small_status, baked_status = kernel_cache.kernel_status(small), kernel_cache.kernel_status(baked)
    assert small_status.key == baked_status.key == small.key.tag
    assert baked_status.kernel == baked.kernel_name != small_status.kernel
    assert baked_status.module != small_status.module
    with pytest.raises(TypeError, match="plan must be a CallPlan"):
        kernel_cache.kernel_status(small.key)  # a key does not say which kernel: the exponents are the plan's
