"""fp32's ill-conditioned half vectors, redone in float64 after the light loop (kernels/kernel.py).

The adversarial scene of docs/performance-levers.md: vertices scattered near the line from a
local viewer to a light, normals near the float64 half vector, shininess 128, so that
|h|^2 = |VP_pli + VP_e|^2 spans 1e-12..4. In float32 alone the specular there is off by up
to 0.96; redone, the errors against the float64 reference fall with |h|^2 as below. The
redone light sits among others (a run of equal lights; past the 32nd light, where lights 32
apart share a flag bit, alone and with the light sharing its bit) and the redo feeds both
colour sums (separate specular).
"""

import numpy as np
import pytest

import warp_light as wl
from warp_light import plan as plan_module
from warp_light.kernels import HALF_VECTOR_REDO_SQUARED

EYE = np.array([0.25, -0.125, 0.5])
LIGHT_POINT = np.array([1.75, 2.125, -6.0])
#: (|h|^2 band, max fp32 error allowed): measured 3.0e-4, 5.0e-5, 1.9e-5 (2026-12-15), times ~2.
BANDS = [((1e-6, 1e-4), 6e-4), ((1e-4, 1e-2), 1e-4), ((1e-2, 4.1), 4e-5)]


def adversarial(count: int = 3000, seed: int = 5):
    rng = np.random.default_rng(seed)
    t = rng.uniform(0.05, 0.95, count)[:, None]
    offsets = rng.normal(size=(count, 3)) * (10.0 ** rng.uniform(-5, -1, (count, 1)))
    positions = (EYE + t * (LIGHT_POINT - EYE) + offsets).astype(np.float32).astype(np.float64)
    to_light = LIGHT_POINT - positions
    to_light /= np.linalg.norm(to_light, axis=1)[:, None]
    to_eye = EYE - positions
    to_eye /= np.linalg.norm(to_eye, axis=1)[:, None]
    half = to_light + to_eye
    squared = np.sum(half * half, axis=1)
    half /= np.sqrt(squared)[:, None]
    normals = half + rng.normal(size=(count, 3)) * 10.0 ** rng.uniform(-4, -1, (count, 1))
    return positions, normals, squared


def lights_with_the_light_at(indices: tuple[int, ...], count: int):
    dim = wl.Light(position=(0.0, 0.0, 1.0, 0.0), ambient=(0, 0, 0), diffuse=(0.01, 0.01, 0.01), specular=(0, 0, 0))
    bright = wl.Light(position=tuple(LIGHT_POINT) + (1.0,), ambient=(0, 0, 0), diffuse=(0.5, 0.5, 0.5), specular=(1, 1, 1))
    lights = [dim] * count
    for index in indices:
        lights[index] = bright
    return lights


@pytest.mark.parametrize(
    "indices, count, separate",
    [((0,), 1, False), ((5,), 8, False), ((35,), 40, False), ((3, 35), 40, False), ((35,), 40, True)],
    ids=["one light", "among 8", "light 35 of 40", "lights 3 and 35 of 40", "light 35 of 40, separate specular"],
)
def test_redone_half_vectors_are_within_their_bands_of_the_reference(indices, count, separate):
    positions, normals, squared = adversarial()
    lights = lights_with_the_light_at(indices, count)
    material = wl.Material(ambient=(0, 0, 0), diffuse=(0.2, 0.2, 0.2), specular=(1, 1, 1), shininess=128.0)
    model = wl.LightModel(ambient=(0, 0, 0, 1), local_viewer=True, viewer_position=tuple(EYE), separate_specular=separate)
    out = wl.shade(positions, normals, lights, material, model, precision="fp32", out_dtype=np.float64)
    reference = wl.shade_reference(positions, normals, lights, material, model).color
    error = np.abs(out - reference)[:, :3].max(axis=1)
    assert (squared < HALF_VECTOR_REDO_SQUARED).mean() > 0.9  # most vertices are redone
    for (low, high), bound in BANDS:
        band = (squared >= low) & (squared < high)
        assert band.sum() > 50
        assert error[band].max() <= bound * len(indices), (low, high, error[band].max())


def test_the_redo_is_bit_identical_when_baked_and_at_run_time(monkeypatch):
    positions, normals, _ = adversarial(count=900)
    lights = lights_with_the_light_at((5,), 8)
    material = wl.Material(specular=(1, 1, 1), shininess=128.0)
    model = wl.LightModel(local_viewer=True, viewer_position=tuple(EYE))
    run_time = wl.shade(positions, normals, lights, material, model, precision="fp32")
    monkeypatch.setattr(plan_module, "BAKE_THRESHOLD", 1)
    assert wl.plan_call(lights, material, model, vertex_count=900, precision="fp32").exponents is not None
    baked = wl.shade(positions, normals, lights, material, model, precision="fp32")
    np.testing.assert_array_equal(baked, run_time)
