"""Shared helpers of the hard-case suite: tolerances, comparisons, and USD stages built in memory.

Tolerances are absolute, per channel, on colours in [0, 1], against the float64 reference
(warp_light.reference) or a hand-derived value:

* fp64: 1e-12 through the array API, asked for float64 colours (``out_dtype``); 1e-7 through
  USD, whose colours are float32 (rounding 2^-25 = 3e-8 on [0.5, 1]): USD_TOLERANCE;
* fp32: 1e-5 (the spec's "about 1 part in 10^5", section 2.1.1);
* fp16: 2e-3 for the single-light cases of this suite (vertex data and the colour sum are
  half: 11 significant bits, 2^-11 = 4.9e-4 per rounding, a few roundings per colour).
  Cases that sum many lights state their own bound.

Every stage here is in memory, authored with warp_light.usd.author; ``shade_usd`` runs it through
``warp_light.shade_stage`` and returns the colours of one mesh, as RGB plus the opacity.
"""

from __future__ import annotations

import os
from typing import Sequence

import numpy as np
from pxr import Usd

import warp_light as wl
from warp_light.usd import author

PRECISIONS = ("fp64", "fp32", "fp16")
TOLERANCE = {"fp64": 1e-12, "fp32": 1e-5, "fp16": 2e-3}
USD_TOLERANCE = dict(TOLERANCE, fp64=1e-7)

BLACK = (0.0, 0.0, 0.0, 1.0)
WHITE = (1.0, 1.0, 1.0, 1.0)
#: No scene ambient: only the lights under test contribute.
DARK = wl.LightModel(ambient=BLACK)


#: Every comparison of the run: (test id, what, largest difference, tolerance). conftest.py
#: writes them to $HARD_CASES_REPORT (JSON) at the end of the session; error_table.py turns
#: that file into the table of docs/hard-cases.md.
RECORDS: list[tuple[str, str, float, float]] = []


def record(what: str, error: float, tolerance: float) -> None:
    """Note a measured difference (assert_close notes its own) for the error table."""
    test = os.environ.get("PYTEST_CURRENT_TEST", "").rsplit(" ", 1)[0]
    RECORDS.append((test, what, error, tolerance))


def max_error(actual, expected) -> float:
    return float(np.max(np.abs(np.asarray(actual, dtype=np.float64) - np.asarray(expected, dtype=np.float64))))


def assert_close(actual, expected, tolerance: float, what: str) -> float:
    """Assert |actual - expected| <= tolerance everywhere; returns the largest difference."""
    actual = np.asarray(actual, dtype=np.float64)
    expected = np.broadcast_to(np.asarray(expected, dtype=np.float64), actual.shape)
    assert np.isfinite(actual).all(), f"{what}: non-finite output {actual[~np.isfinite(actual)][:4]}"
    difference = np.abs(actual - expected)
    worst = np.unravel_index(np.argmax(difference), difference.shape)
    record(what, float(difference.max()), tolerance)
    assert difference.max() <= tolerance, (
        f"{what}: max |difference| {difference.max():.3g} > {tolerance:g} at {tuple(int(i) for i in worst)}:"
        f" {actual[worst]!r} vs {expected[worst]!r}"
    )
    return float(difference.max())


def assert_valid_colours(colours, what: str) -> None:
    """Finite and in [0, 1], as every colour leaving the engine must be."""
    colours = np.asarray(colours)
    assert np.isfinite(colours).all(), f"{what}: non-finite colours"
    assert colours.min() >= 0.0 and colours.max() <= 1.0, f"{what}: colours outside [0, 1]: [{colours.min()}, {colours.max()}]"


def engine_shade(*arguments, precision, **options) -> np.ndarray:
    """wl.shade, with float64 colours for fp64 (so that its own accuracy is measured)."""
    if precision == "fp64":
        options.setdefault("out_dtype", np.float64)
    return wl.shade(*arguments, precision=precision, **options)


def check_case(positions, normals, lights, material=wl.Material(), model=wl.LightModel(), *, precision, expected=None,
               tolerance=None, **options) -> np.ndarray:
    """Shade in ``precision``; assert valid colours, the reference's value and ``expected`` (if given).

    Returns the engine's colours.
    """
    tolerance = TOLERANCE[precision] if tolerance is None else tolerance
    colours = engine_shade(positions, normals, lights, material, model, precision=precision, **options)
    assert_valid_colours(colours, precision)
    reference = wl.shade_reference(positions, normals, lights, material, model, **options).color
    if expected is not None:
        assert_close(reference, expected, 1e-12, "the float64 reference against the hand-derived value")
        assert_close(colours, expected, tolerance, f"{precision} against the hand-derived value")
    assert_close(colours, reference, tolerance, f"{precision} against the float64 reference")
    return colours


def rgba(value: float, alpha: float = 1.0):
    return (value, value, value, alpha)


# --------------------------------------------------------------------------------------
# USD stages in memory


def new_stage(*, ambient=(0.0, 0.0, 0.0), local_viewer: bool | None = None) -> Usd.Stage:
    """An in-memory stage with the light-model settings in customLayerData["warpLight"]."""
    stage = author.create_stage(None)
    author.set_light_model_settings(stage, ambient=ambient, local_viewer=local_viewer)
    return stage


def add_xform(stage: Usd.Stage, path: str, **transform) -> Usd.Prim:
    xform = author.define_xform(stage, path)
    author.add_transform_ops(xform, **transform)
    return xform.GetPrim()


def add_mesh(
    stage: Usd.Stage,
    path: str,
    points,
    counts: Sequence[int],
    indices: Sequence[int],
    *,
    normals=None,
    interpolation: str = "vertex",
    material: wl.Material | None = None,
    **transform,
) -> Usd.Prim:
    """A polygonal mesh (subdivisionScheme none: faceted normals unless ``normals`` are authored).

    ``material`` binds a Material prim whose gl:* attributes give exactly that GL material
    (it has no surface shader, which the reader reports with a warning).
    """
    mesh = author.define_mesh(stage, path, np.asarray(points, dtype=np.float64), counts, indices, subdivision_scheme="none")
    if normals is not None:
        author.set_normals(mesh, np.asarray(normals, dtype=np.float64), interpolation)
    author.add_transform_ops(mesh, **transform)
    if material is not None:
        bind_gl_material(stage, mesh.GetPrim(), material)
    return mesh.GetPrim()


def bind_gl_material(stage: Usd.Stage, prim: Usd.Prim, material: wl.Material) -> None:
    gl_material = author.define_gl_material(stage, str(prim.GetPath()) + "_Material", ambient=material.ambient,
                                            diffuse=material.diffuse, specular=material.specular, emission=material.emission,
                                            shininess=material.shininess)
    author.bind_material(prim, gl_material)


def add_light(
    stage: Usd.Stage,
    path: str,
    kind: str = "SphereLight",
    *,
    color=(1.0, 1.0, 1.0),
    intensity: float = 1.0,
    ambient=None,
    attenuation=None,
    cone_angle: float | None = None,
    focus: float | None = None,
    **transform,
) -> Usd.Prim:
    """A UsdLux light: GL diffuse = specular = color x intensity; gl:ambient, gl:attenuation if given."""
    light = author.define_light(stage, path, kind, color=color, intensity=intensity)
    if ambient is not None:
        author.set_gl_ambient(light, ambient)
    if attenuation is not None:
        author.set_gl_attenuation(light, attenuation)
    if cone_angle is not None or focus is not None:
        author.apply_shaping(light, cone_angle=cone_angle, focus=focus)
    author.add_transform_ops(light, **transform)
    return light.GetPrim()


def add_camera(stage: Usd.Stage, path: str, *, projection: str = "perspective", **transform) -> Usd.Prim:
    camera = author.define_camera(stage, path, projection=projection)
    author.add_transform_ops(camera, **transform)
    return camera.GetPrim()


def shade_usd(stage: Usd.Stage, mesh_path: str, precision: str, **options):
    """(colours (N, 3) float32, opacity (N,), interpolation) of one mesh through shade_stage."""
    options.setdefault("warn", lambda message: None)  # the gl:* materials have no surface shader
    results = {result.path: result for result in wl.shade_stage(stage, precision=precision, **options)}
    result = results[mesh_path]
    assert_valid_colours(result.colors, f"{mesh_path} ({precision})")
    return result.colors, result.opacity, result.interpolation


def corner_arrays(points, counts, indices, normals=None, interpolation="vertex"):
    """Positions and normals per face corner, as the USD reader gives them for faceVarying output."""
    points = np.asarray(points, dtype=np.float64)
    indices = np.asarray(indices)
    positions = points[indices]
    if normals is None:
        return positions, None
    normals = np.asarray(normals, dtype=np.float64)
    return positions, normals[indices] if interpolation == "vertex" else normals
