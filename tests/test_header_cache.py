"""warp_light.header_cache: Warp's precompiled headers kept in the kernel cache and reused by a
new process, without changing a colour."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

CHILD = textwrap.dedent("""
    import json, os, sys
    import numpy as np
    import warp_light as wl
    from warp_light import header_cache
    local_viewer = sys.argv[1] == "local"
    lights = [wl.Light(position=(0.3, 0.2, 2.0, 1.0), spot_cutoff=30.0, spot_direction=(0.0, 0.0, -1.0), spot_exponent=3.0)]
    rng = np.random.default_rng(5)
    positions = rng.normal(size=(64, 3)).astype(np.float32)
    normals = np.tile([0.0, 0.0, 1.0], (64, 1)).astype(np.float32)
    import warp as wp
    from warp_light import engine
    engine._init_warp()
    before = sorted(os.listdir(wp._src.context.runtime._get_or_create_pch_dir()))  # this thread's, before any compile
    colours = wl.shade(positions, normals, lights, wl.Material(specular=(0.5, 0.5, 0.5, 1.0), shininess=12.0),
                       wl.LightModel(local_viewer=local_viewer))
    store = header_cache.store_directory()
    print(json.dumps({"colours": colours.tobytes().hex(), "store": sorted(os.listdir(store)) if os.path.isdir(store) else [],
                      "before_compile": before}))
""")


def _run(cache, viewer):
    env = dict(os.environ, WARP_CACHE_PATH=str(cache))
    done = subprocess.run([sys.executable, "-c", CHILD, viewer], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_a_new_process_reuses_the_kept_headers_and_shades_the_same(tmp_path):
    first = _run(tmp_path / "cache", "infinite")
    kept = [name for name in first["store"] if name.endswith(".pch")]
    assert kept, "the first compile left no header in the store"
    # another kernel (a local viewer is another feature key) in a new process: it compiles
    second = _run(tmp_path / "cache", "local")
    assert set(kept) <= set(second["before_compile"])  # its Warp PCH directory was seeded before it compiled
    # the same kernel compiled on a cache that never kept a header gives the same bytes
    fresh = _run(tmp_path / "fresh", "local")
    assert fresh["before_compile"] == []  # nothing kept there: Warp built the header itself
    assert fresh["colours"] == second["colours"]
