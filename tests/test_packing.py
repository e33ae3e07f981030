"""kernels.packing's batched rebasing of light points gives _rebased_point's bits, and the
per-key template of origin-free constants gives what packing every slot per call gives."""

import itertools
import math

import numpy as np
import pytest

import warp_light as wl
from warp_light.kernels import packing
from warp_light.plan import plan_call
from warp_light.kernels.layout import POINT
from warp_light.precision import point_limit, wide_dtype

EXTREMES = [0.0, -0.0, 5e-324, 1e-313, 2.0**-1021, 1e-300, 1e-10, 0.75, 3.0, 1e18, 1e30, 1e150, 1e300, 1.7e308]


def _bits(results):
    return [(tuple(float(c).hex() for c in point), float(pulled).hex()) for point, pulled in results]


@pytest.mark.parametrize("limit", [point_limit(np.float32), point_limit(np.float64)])
@pytest.mark.parametrize("scale", [1.0, 2.0**-12, 2.0**9])
def test_batched_rebasing_is_rebased_point_bit_for_bit(limit, scale):
    rng = np.random.default_rng(11)
    for _ in range(400):
        def component():
            if rng.random() < 0.5:
                return float(rng.choice(EXTREMES)) * float(rng.choice([1.0, -1.0]))
            return float(rng.normal() * 10.0 ** int(rng.integers(-6, 7)))
        points = [(component(), component(), component(), 1.0) for _ in range(int(rng.integers(1, 6)))]
        origin = (component(), component(), component())
        expected = [packing._rebased_point(point, origin, scale, limit) for point in points]
        assert _bits(packing._rebased_points(points, origin, scale, limit)) == _bits(expected)


def test_ordinary_points_take_the_one_numpy_pass(monkeypatch):
    """The batched pass is used for a scene's ordinary lights (else it buys nothing)."""
    def refuse(*_):
        raise AssertionError("fell back to the per-point rebasing")
    points = [(float(x), 2.5, -3.0, 1.0) for x in range(8)]
    expected = [packing._rebased_point(point, (0.1, 0.2, 0.3), 1.0, 1e18) for point in points]
    monkeypatch.setattr(packing, "_rebased_point", refuse)
    assert _bits(packing._rebased_points(points, (0.1, 0.2, 0.3), 1.0, 1e18)) == _bits(expected)


@pytest.mark.parametrize("precision", ["fp16", "fp32", "fp64"])
def test_template_constants_equal_a_fresh_packing(precision):
    """The same key packed at many origins (the template copied, the points rebased) equals
    packing with the template cache emptied before each call."""
    lights = [wl.Light(position=(1.0, 2.0, 3.0, 1.0), spot_direction=(0, 0, -1), spot_cutoff=40.0, attenuation=(1.0, 0.1, 0.01),
                       specular=(0.5, 0.5, 0.5, 1.0)),
              wl.Light(position=(0.0, 1.0, 1.0, 0.0), diffuse=(0.3, 0.4, 0.5, 1.0)),
              wl.Light(position=(1e300, 0.0, 0.0, 1.0), attenuation=(0.0, 0.0, 1e-9))]
    material = wl.Material(specular=(0.4, 0.4, 0.4, 1.0), shininess=20.0, emission=(0.1, 0.0, 0.0, 1.0))
    for local_viewer in (False, True):
        plan = plan_call(lights, material, wl.LightModel(local_viewer=local_viewer, ambient=(0.2, 0.2, 0.2, 1.0)),
                         vertex_count=10, precision=precision)
        for origin, scale in itertools.product([(0.0, 0.0, 0.0), (5.0, -2.0, 1e7), (1e-300, 3.0, -math.pi)], [1.0, 2.0**-4]):
            cached, layout = packing.pack_constants(plan.key, plan.lights, plan.materials, plan.model, origin, scale)
            packing._origin_free_constants.cache_clear()
            fresh, _ = packing.pack_constants(plan.key, plan.lights, plan.materials, plan.model, origin, scale)
            assert cached.dtype == fresh.dtype and cached.tobytes() == fresh.tobytes()
            assert np.isfinite(cached).all()
            # the origin-dependent slots follow the origin: the first light's point is (P - origin) x scale
            offset = (np.array([1.0, 2.0, 3.0]) - np.array(origin)) * scale
            if precision == "fp16":  # rounded to half as the positions are, within half's range
                offset = np.where(np.abs(offset) <= 65504.0, offset.astype(np.float16).astype(np.float64), offset)
            start = layout.light(0) + POINT
            assert cached[start : start + 3].tobytes() == offset.astype(wide_dtype(precision)).tobytes()
