"""The engine's chunk pool in a forked child: the parent's pool threads do not exist there, so
the child makes its own pool (else its first parallel call would wait forever)."""

import numpy as np

import warp_light as wl
from tools.support.forked import run_forked
from warp_light import engine


def _inputs(count):
    rows = np.arange(count, dtype=np.float64)
    positions = np.stack([np.cos(rows * 0.01), np.sin(rows * 0.013), -2.0 - 0.001 * rows], axis=1)
    normals = np.stack([np.sin(rows * 0.007), np.cos(rows * 0.011), np.ones(count)], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    light = wl.Light(position=(1.0, 2.0, 3.0, 1.0), diffuse=(0.8, 0.7, 0.6, 1.0), specular=(1.0, 1.0, 1.0, 1.0))
    return positions, normals, [light]


def _shade_in_child(count, path):
    positions, normals, lights = _inputs(count)
    np.save(path, wl.shade(positions, normals, lights))


def test_a_forked_child_shades_on_its_own_pool(tmp_path):
    count = 4 * engine._settings.parallel_threshold  # parallel: the chunks go to the pool
    previous = engine.configure(workers=2)
    try:
        positions, normals, lights = _inputs(count)
        parent = wl.shade(positions, normals, lights)
        assert engine._pool is not None
        assert run_forked(_shade_in_child, (count, tmp_path / "child.npy")) == (False, 0)
        colours = np.load(tmp_path / "child.npy")
        assert colours.shape == (count, 4) and colours.tobytes() == parent.tobytes()
        np.testing.assert_allclose(colours, wl.shade_reference(positions, normals, lights).color, atol=5e-6)
    finally:
        engine.configure(workers=previous.workers)
