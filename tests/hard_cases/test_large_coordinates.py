"""Large coordinates: a scene translated by 1e5, 1e6 and 1e7 keeps, in fp32, its colours at the origin.

The engine rebases positions, lights and the viewer on the centre of the positions' bounding
box in float64 before narrowing (engine.py, kernels.pack_constants), so float32 only ever holds
coordinates of the size of the scene. The USD path keeps world transforms in float64
(UsdGeom.XformCache) until the engine. A naive float32 computation (the same equation on
float32 inputs) loses 1e5 x 2^-24 = 6e-3 units of position at 1e5 and fails the bound.
"""

from __future__ import annotations

import numpy as np
import pytest

import warp_light as wl
from hard_case_support import (
    PRECISIONS,
    TOLERANCE,
    USD_TOLERANCE,
    add_camera,
    add_light,
    add_mesh,
    add_xform,
    assert_close,
    engine_shade,
    max_error,
    new_stage,
    record,
    shade_usd,
)

OFFSETS = (1e5, 1e6, 1e7)
#: The bound of the issue for fp32 at any offset; fp16 and fp64 keep their own tolerances.
#: fp64: float64 itself rounds a coordinate of 1e7 to 1e-9, which moves a colour by ~1e-9.
LARGE_COORDINATE_BOUND = {"fp64": 1e-8, "fp32": 1e-4, "fp16": TOLERANCE["fp16"]}
USD_LARGE_COORDINATE_BOUND = dict(LARGE_COORDINATE_BOUND, fp64=USD_TOLERANCE["fp64"])  # float32 colours
DIRECTION = np.array([1.0, -0.7, 0.3])  # translate along a non-axis direction

RNG = np.random.default_rng(11)
POSITIONS = RNG.uniform(-1.0, 1.0, (200, 3))
NORMALS = RNG.normal(size=(200, 3))
MATERIAL = wl.Material(specular=(0.5, 0.5, 0.5, 1.0), shininess=30.0)


def scene_lights(offset: np.ndarray) -> list[wl.Light]:
    return [
        wl.Light(position=tuple(np.array([2.0, 1.0, 3.0]) + offset) + (1.0,), attenuation=(0.5, 0.2, 0.1)),
        wl.Light(position=tuple(np.array([0.0, 3.0, 1.0]) + offset) + (1.0,), spot_direction=(0.0, -1.0, -0.3),
                 spot_cutoff=50.0, spot_exponent=4.0, diffuse=(0.5, 0.7, 0.2, 1.0)),
        wl.Light(position=(1.0, 1.0, 1.0, 0.0), diffuse=(0.3, 0.3, 0.3, 1.0)),
    ]


def scene_model(offset: np.ndarray, local_viewer: bool) -> wl.LightModel:
    return wl.LightModel(local_viewer=local_viewer, viewer_position=tuple(np.array([0.5, 0.2, 4.0]) + offset))


@pytest.mark.parametrize("local_viewer", [False, True], ids=["infinite-viewer", "local-viewer"])
@pytest.mark.parametrize("offset", OFFSETS, ids=lambda o: f"{o:g}")
@pytest.mark.parametrize("precision", PRECISIONS)
def test_translated_scene_keeps_its_colours(precision, offset, local_viewer):
    at_origin = wl.shade_reference(POSITIONS, NORMALS, scene_lights(np.zeros(3)), MATERIAL, scene_model(np.zeros(3), local_viewer)).color
    shift = offset * DIRECTION
    colours = engine_shade(POSITIONS + shift, NORMALS, scene_lights(shift), MATERIAL, scene_model(shift, local_viewer),
                           precision=precision)
    assert_close(colours, at_origin, LARGE_COORDINATE_BOUND[precision], f"{precision} at {offset:g}")
    engine_at_origin = engine_shade(POSITIONS, NORMALS, scene_lights(np.zeros(3)), MATERIAL,
                                    scene_model(np.zeros(3), local_viewer), precision=precision)
    assert_close(colours, engine_at_origin, LARGE_COORDINATE_BOUND[precision], f"{precision} against itself at the origin")


@pytest.mark.parametrize("offset", OFFSETS, ids=lambda o: f"{o:g}")
def test_naive_float32_fails_the_bound(offset):
    """The same equation in float32 on float32 coordinates (shade_reference(dtype=float32)):
    worse than 1e-4 at every offset (measured: 1.2e-3 at 1e5, 1.0e-2 at 1e6, 0.14 at 1e7); so
    is the engine when handed positions already rounded to float32."""
    at_origin = wl.shade_reference(POSITIONS, NORMALS, scene_lights(np.zeros(3)), MATERIAL, scene_model(np.zeros(3), False)).color
    shift = offset * DIRECTION
    lights, model = scene_lights(shift), scene_model(shift, False)
    naive = wl.shade_reference((POSITIONS + shift).astype(np.float32), NORMALS.astype(np.float32), lights, MATERIAL, model,
                               dtype=np.float32).color
    record(f"naive float32 at {offset:g} (must exceed the bound)", max_error(naive, at_origin), 1e-4)
    assert max_error(naive, at_origin) > 1e-4
    rounded_input = wl.shade((POSITIONS + shift).astype(np.float32), NORMALS, lights, MATERIAL, model, precision="fp32")
    record(f"engine on float32-rounded input at {offset:g} (must exceed the bound)", max_error(rounded_input, at_origin), 1e-4)
    assert max_error(rounded_input, at_origin) > 1e-4
    naive_at_origin = wl.shade_reference(POSITIONS.astype(np.float32), NORMALS.astype(np.float32), scene_lights(np.zeros(3)),
                                         MATERIAL, scene_model(np.zeros(3), False), dtype=np.float32).color
    assert max_error(naive_at_origin, at_origin) < 1e-5  # float32 itself is fine at the origin


# --------------------------------------------------------------------------------------
# Through USD: the offset in a float64 transform of the whole rig


def usd_scene(offset: np.ndarray, local_viewer: bool):
    """A faceted, tilted grid with a point light (attenuated), a spot and a sun, plus a camera,
    all under one Xform translated by ``offset`` (a double-precision translate op)."""
    stage = new_stage(ambient=(0.2, 0.2, 0.2), local_viewer=local_viewer)
    add_xform(stage, "/Rig", translate=tuple(offset))
    u, v = np.meshgrid(np.linspace(-1.0, 1.0, 6), np.linspace(-1.0, 1.0, 6))
    points = np.stack([u.ravel(), v.ravel(), 0.3 * np.sin(3.0 * u.ravel()) * v.ravel()], axis=1)
    quads = [(r * 6 + c, r * 6 + c + 1, (r + 1) * 6 + c + 1, (r + 1) * 6 + c) for r in range(5) for c in range(5)]
    add_mesh(stage, "/Rig/Grid", points, [4] * len(quads), [i for quad in quads for i in quad], material=MATERIAL,
             rotate_xyz=(10.0, 20.0, 0.0))
    add_light(stage, "/Rig/Bulb", translate=(2.0, 1.0, 3.0), attenuation=(0.5, 0.2, 0.1))
    add_light(stage, "/Rig/Spot", color=(0.5, 0.7, 0.2), translate=(0.0, 0.5, 3.0), cone_angle=50.0, focus=4.0,
              rotate_xyz=(10.0, 0.0, 0.0))
    add_light(stage, "/Rig/Sun", "DistantLight", intensity=0.3, rotate_xyz=(-30.0, 20.0, 0.0))
    add_camera(stage, "/Rig/Camera", translate=(0.5, 0.2, 4.0))
    return stage


@pytest.mark.parametrize("local_viewer", [False, True], ids=["infinite-viewer", "local-viewer"])
@pytest.mark.parametrize("precision", PRECISIONS)
def test_usd_translated_scene_keeps_its_colours(precision, local_viewer):
    at_origin, _, _ = shade_usd(usd_scene(np.zeros(3), local_viewer), "/Rig/Grid", "fp64")
    assert at_origin.std() > 0.05  # a varied image: the comparison is not vacuous
    for offset in OFFSETS:
        colours, _, _ = shade_usd(usd_scene(offset * DIRECTION, local_viewer), "/Rig/Grid", precision)
        assert_close(colours, at_origin, USD_LARGE_COORDINATE_BOUND[precision], f"USD {precision} at {offset:g}")
