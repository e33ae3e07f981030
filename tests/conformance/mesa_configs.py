"""Seeded random lighting configurations within GL's limits, for the Mesa comparisons.

Every feature of the equation is drawn: directional and positional lights (also with w != 1),
spotlights (directional ones too), attenuation, per-light colours, material emission and
specular, local and infinite viewer, separate specular, and a distinct back material.
Positions and normals are float32, so Mesa (which takes float32) and the float64 reference
see the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import warp_light as wl

#: Largest shininess and spot exponent of the default draw. The error of x^s in float32 grows
#: with s (d(x^s)/x^s = s dx/x): up to 64 it stays within the suite's 1e-5; see
#: test_high_exponents_agree_within_their_conditioning for GL's full range up to 128.
DEFAULT_MAX_EXPONENT = 64.0


@dataclass
class Config:
    positions: np.ndarray
    normals: np.ndarray
    lights: list
    material: wl.Material
    back_material: wl.Material
    model: wl.LightModel

    def describe(self) -> str:
        kinds = [
            ("dir" if light.is_directional else "pos") + ("-spot" if light.is_spot else "") for light in self.lights
        ]
        return (
            f"{len(self.lights)} lights {kinds}, shininess {self.material.shininess:.1f}/"
            f"{self.back_material.shininess:.1f}, local_viewer={self.model.local_viewer}, "
            f"separate_specular={self.model.separate_specular}"
        )


def _color(rng: np.random.Generator, high: float = 1.0) -> tuple:
    return tuple(float(c) for c in rng.uniform(0.0, high, 3)) + (float(rng.uniform(0.1, 1.0)),)


def _spot_axis(rng: np.random.Generator, point: np.ndarray) -> np.ndarray:
    """Roughly from the light towards the vertices (the origin), so that cone edges cross the
    cloud; a random axis would leave most spots, and every directional spot (whose spot factor
    is one constant for all vertices), dark everywhere."""
    towards_origin = -point / np.linalg.norm(point)
    return towards_origin + rng.normal(scale=0.4, size=3)


def random_light(rng: np.random.Generator, max_exponent: float = DEFAULT_MAX_EXPONENT) -> wl.Light:
    directional = rng.random() < 0.3
    point = rng.uniform(-6.0, 6.0, 3)
    w = 0.0 if directional else float(rng.choice([1.0, 0.5, 2.0]))
    spot = rng.random() < 0.6
    cutoff = float(rng.choice([rng.uniform(5.0, 90.0), 90.0])) if spot else 180.0
    exponent = float(rng.choice([0.0, rng.uniform(0.0, max_exponent)]))
    if cutoff == 90.0:
        # A 90-degree cone with exponent 0 lights the half-space behind the light too (the
        # clamped dot 0 passes >= cos 90 = 0, and 0^0 = 1): a named departure of Mesa, tested
        # on its own (test_spot_cutoff_90_behind_the_light_...). Keep random draws generic.
        exponent = float(rng.uniform(0.5, max_exponent))
    return wl.Light(
        position=tuple(float(c) for c in point) + (w,),
        ambient=_color(rng, 0.3),
        diffuse=_color(rng, 1.2),
        specular=_color(rng, 1.2),
        spot_direction=tuple(float(c) for c in _spot_axis(rng, point)),
        spot_exponent=exponent,
        spot_cutoff=cutoff,
        attenuation=(
            float(rng.uniform(0.2, 2.0)),
            float(rng.choice([0.0, rng.uniform(0.0, 0.3)])),
            float(rng.choice([0.0, rng.uniform(0.0, 0.1)])),
        ),
    )


def random_material(rng: np.random.Generator, max_exponent: float = DEFAULT_MAX_EXPONENT) -> wl.Material:
    # Shininess 0 is left out on purpose: with it, n.h <= 0 at a lit vertex gives 0^0, which
    # has its own test (test_shininess_zero_...); random configurations stay generic.
    return wl.Material(
        ambient=_color(rng),
        diffuse=_color(rng),
        specular=_color(rng),
        emission=_color(rng, 0.2),
        shininess=float(rng.uniform(0.5, max_exponent)),
    )


def random_config(seed: int, vertices: int = 300, max_exponent: float = DEFAULT_MAX_EXPONENT) -> Config:
    """Configuration number ``seed``: 1 to 8 lights, ``vertices`` points in [-5, 5]^3."""
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-5.0, 5.0, (vertices, 3)).astype(np.float32)
    normals = rng.normal(size=(vertices, 3)).astype(np.float32)
    lights = [random_light(rng, max_exponent) for _ in range(int(rng.integers(1, 9)))]
    model = wl.LightModel(
        ambient=_color(rng, 0.3),
        local_viewer=bool(rng.random() < 0.5),
        separate_specular=bool(rng.random() < 0.5),
    )
    return Config(
        positions, normals, lights, random_material(rng, max_exponent), random_material(rng, max_exponent), model
    )
