"""culling.DeferredBounds' witnesses answered for all of a mesh's lights in one pass: each answer
is one light's own test (float64 reference), and cull_lights keeps what full bounds keep."""

import math

import numpy as np
import pytest

import warp_light as wl
from warp_light.culling import WITNESS_SAMPLES, WITNESS_VERTICES, DeferredBounds, MeshBounds, cull_lights

GREY = wl.Material(ambient=(0, 0, 0, 1))  # no ambient: every light meets the facing test


def _mesh(seed: int, rows: int = 2 * WITNESS_VERTICES):
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(rows, 3))
    normals = rng.normal(size=(rows, 3)) * 0.2
    normals[:, 2] = 1.0  # near +Z: the lights below face none
    normals[::7] = 0.0
    return points, normals


def _lights(seed: int) -> list:
    rng = np.random.default_rng(100 + seed)
    lights = [wl.Light(position=(*rng.normal(size=3) * 4.0, 1.0)) for _ in range(5)]
    lights += [wl.Light(position=(*rng.normal(size=3), 0.0)) for _ in range(3)]  # directional
    lights += [wl.Light(position=(0.0, 0.0, -50.0, 1.0)), wl.Light(position=(0.0, 0.0, -1.0, 0.0))]  # behind every +Z face
    return lights


def _faced_reference(points, normals, light) -> bool:
    """Some sampled row's n . VP exceeds 1e-9 |n| |VP|, row by row in Python floats."""
    rows = np.linspace(0, points.shape[0] - 1, WITNESS_SAMPLES).astype(int)
    if light.is_directional:
        length = math.hypot(*light.point)
        direction = [c / length for c in light.point]
    for row in rows:
        n = [float(c) for c in normals[row]]
        towards = direction if light.is_directional else [light.point[k] - float(points[row, k]) for k in range(3)]
        facing = sum(a * b for a, b in zip(n, towards))
        if facing > 1e-9 * math.sqrt(sum(a * a for a in n) * sum(b * b for b in towards)):
            return True
    return False


@pytest.mark.parametrize("seed", range(5))
def test_each_answer_is_the_lights_own_test_in_any_order(seed):
    points, normals = _mesh(seed)
    lights = _lights(seed)
    expected = [_faced_reference(points, normals, light) for light in lights]
    assert any(expected) and not all(expected)  # both answers occur
    for order in (lights, lights[::-1]):
        bounds = DeferredBounds(points, normals)
        bounds.expect(order)
        assert [bounds.faced_by(light) for light in lights] == expected
    alone = DeferredBounds(points, normals)  # nothing expected: one light at a time
    assert [alone.faced_by(light) for light in lights] == expected


@pytest.mark.parametrize("seed", range(5))
def test_cull_lights_keeps_what_the_full_bounds_keep(seed):
    points, normals = _mesh(seed)
    lights = _lights(seed)
    deferred = cull_lights(DeferredBounds(points, normals), lights, GREY)
    full = cull_lights(MeshBounds.from_arrays(points, normals), lights, GREY)
    assert deferred.kept_indices == full.kept_indices and dict(deferred.dropped) == dict(full.dropped)
    assert "behind-every-face" in dict(full.dropped).values()
