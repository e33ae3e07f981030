"""The OpenGL 2.1 lighting equation (section 2.14.1) in numpy: the project's oracle.

A direct transcription, vectorized over vertices and looping over lights, kept as plain
as the equation so that a reader can check it line by line against the spec::

    c_pri = e_cm + a_cm*a_cs
          + sum_i att_i spot_i [a_cm*a_cli + (n . VP_pli) d_cm*d_cli + f_i (n . h_i)^s_rm s_cm*s_cli]

It runs in float64 by default (the reference the engine is tested against) and in any
other numpy float dtype on request (float32 is the "numpy peer" of the benchmarks).

Where the spec leaves a value undefined, this module *defines* it, and the engine follows
(docs/hard-cases.md lists each choice):

* A vector whose squared length is below ``ZERO_LENGTH_SQUARED`` (2^-126) has no direction
  and normalizes to zero: a zero normal gets emission and ambient only; a vertex exactly at
  a positional light gets no diffuse or specular from it; a zero half vector gives no
  specular.
* A vertex at a spotlight's position is inside its cone: spot_i = 1 there.
* 0^0 = 1 (section 2.1.1), for both the specular and the spot power.
* An attenuation denominator below 2^-126 (k0 = 0 at d = 0) is taken as 2^-126, so that
  att_i is huge but finite: terms it multiplies saturate to 1 after clamping, zero terms stay 0.
* Colour products (a_cm a_cli, d_cm d_cli, s_cm s_cli, e_cm + a_cm a_cs) are clipped to
  +-2^64, as the engine packs them: a product past the largest double times an attenuation
  that underflowed to 0 gives 0, not NaN.
* A positional light whose (x, y, z) / w overflows sits on the same ray at 1e300
  (``model.FAR_POINT``): as good as directional, with attenuation by k1 or k2 equal to 0.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from .model import ZERO_LENGTH_SQUARED, Light, LightModel, Material

__all__ = ["Shaded", "combine_colors", "normalize_rows", "shade_reference"]


class Shaded(NamedTuple):
    """Lit colours, each (N, 4), already clamped to [0, 1] as GL clamps after lighting.

    Attributes:
        primary: c_pri (alpha = the diffuse alpha of the material).
        secondary: c_sec (RGB zero unless separate specular is on; alpha 1).
    """

    primary: np.ndarray
    secondary: np.ndarray

    @property
    def color(self) -> np.ndarray:
        """The colour GL shows: the colour sum of primary and secondary, clamped."""
        return combine_colors(self.primary, self.secondary)


def combine_colors(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """GL's colour sum (section 3.9): RGB of primary + secondary clamped to [0, 1]; alpha of primary."""
    color = primary.copy()
    color[:, :3] = np.clip(primary[:, :3] + secondary[:, :3], 0.0, 1.0)
    return color


def _lengths_and_directions(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row lengths and unit vectors; rows shorter than the zero-length threshold get direction zero.

    Rows are scaled by their largest component first, so that neither squaring a huge
    component (overflow) nor a tiny one (underflow) loses the direction.
    """
    largest = np.max(np.abs(vectors), axis=1)
    safe_largest = np.where(largest > 0.0, largest, 1.0)
    scaled = vectors / safe_largest[:, None]
    scaled_length = np.sqrt(np.einsum("ij,ij->i", scaled, scaled))
    with np.errstate(over="ignore"):
        length = largest * scaled_length
        has_direction = length * length >= ZERO_LENGTH_SQUARED
    directions = np.where(has_direction[:, None], scaled / np.where(has_direction, scaled_length, 1.0)[:, None], 0.0)
    return length, directions


def _offset_lengths_and_directions(to: np.ndarray, origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lengths and unit vectors of ``to - origin`` per row (as _lengths_and_directions).

    Where the difference of two finite points overflows (a light at 1.7e308 seen from a
    vertex at -1.7e308), the row is taken halved (to/2 - origin/2, finite) and its length
    doubled (Inf if it overflows: att = 0 there, as for any far light). Other rows are the
    plain difference, bit for bit.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        offset = to - origin
    overflowed = ~np.isfinite(offset).all(axis=1)
    if not overflowed.any():
        return _lengths_and_directions(offset)
    offset = np.where(overflowed[:, None], np.broadcast_to(to * 0.5, offset.shape) - origin * 0.5, offset)
    length, directions = _lengths_and_directions(offset)
    with np.errstate(over="ignore"):
        length = np.where(overflowed, length * 2.0, length)
    return length, directions


def normalize_rows(vectors: np.ndarray) -> np.ndarray:
    """Unit vectors of the rows of (N, 3) ``vectors``; rows shorter than the zero-length
    threshold become zero (scaled by their largest component first: no overflow).

    The engine normalizes normals on the host with this (fp16, huge normals), so that "no
    direction" means the same on both sides.
    """
    return _lengths_and_directions(vectors)[1]


#: Colour products (and emission + a_cm a_cs) are clipped to +- this, as the engine packs them.
COLOUR_PRODUCT_LIMIT = 2.0**64


def _clipped_product(values: np.ndarray) -> np.ndarray:
    """Colour products within +-COLOUR_PRODUCT_LIMIT (an overflow to +-Inf becomes the limit)."""
    return np.clip(values, -COLOUR_PRODUCT_LIMIT, COLOUR_PRODUCT_LIMIT)


def _power(base: np.ndarray, exponent: float) -> np.ndarray:
    """base^exponent for base >= 0, with 0^0 = 1 (numpy's power already agrees)."""
    return np.power(base, exponent)


def _per_vertex_material(
    count: int,
    material: Material | Sequence[Material],
    material_index: np.ndarray | None,
    vertex_color: np.ndarray | None,
    dtype,
) -> dict[str, np.ndarray]:
    """Each material parameter as an (N, 4) or (N,) array."""
    materials = [material] if isinstance(material, Material) else list(material)
    if material_index is None:
        material_index = np.zeros(count, dtype=np.int64)
    table = {
        name: np.array([getattr(m, name) for m in materials], dtype=dtype)[material_index]
        for name in ("ambient", "diffuse", "specular", "emission", "shininess")
    }
    if vertex_color is not None:
        # GL_COLOR_MATERIAL with GL_AMBIENT_AND_DIFFUSE: the vertex colour replaces both.
        rgba = np.ones((count, 4), dtype=dtype)
        rgba[:, : vertex_color.shape[1]] = vertex_color
        table["ambient"] = rgba
        table["diffuse"] = rgba
    return table


def shade_reference(
    positions: np.ndarray,
    normals: np.ndarray,
    lights: Sequence[Light],
    material: Material | Sequence[Material] = Material(),
    model: LightModel = LightModel(),
    *,
    back: bool = False,
    back_material: Material | Sequence[Material] | None = None,
    material_index: np.ndarray | None = None,
    vertex_color: np.ndarray | None = None,
    dtype=np.float64,
) -> Shaded:
    """Light every vertex by the spec's equation.

    Args:
        positions: (N, 3) vertex positions V in eye coordinates.
        normals: (N, 3) normals in eye coordinates, any length (normalized here, GL_NORMALIZE).
        lights: the enabled lights.
        material: the front material, or a list of materials selected per vertex by
            ``material_index``.
        model: the light model (scene ambient, viewer, separate specular).
        back: shade the back side of two-sided lighting: normals negated, ``back_material``
            (if given) in place of ``material``.
        material_index: (N,) index into ``material`` when it is a list.
        vertex_color: (N, 3|4) GL_COLOR_MATERIAL colours replacing ambient and diffuse.
        dtype: numpy float type of the whole computation.

    Returns:
        Shaded(primary, secondary), each (N, 4) of ``dtype``, clamped to [0, 1].
    """
    positions = np.asarray(positions, dtype=dtype).reshape(-1, 3)
    normals = np.asarray(normals, dtype=dtype).reshape(-1, 3)
    count = positions.shape[0]
    if back:
        normals = -normals
        if back_material is not None:
            material = back_material
    mat = _per_vertex_material(
        count, material, material_index, None if vertex_color is None else np.asarray(vertex_color, dtype=dtype), dtype
    )
    n = normalize_rows(normals)
    scene_ambient = np.asarray(model.ambient, dtype=dtype)

    # Colour products are clipped to +-COLOUR_PRODUCT_LIMIT (2^64), as the engine packs them: a
    # product past the largest double times an attenuation of 0 would be NaN, and anything
    # that large saturates after GL's clamp unless multiplied by ~0, where 0 is the answer.
    with np.errstate(over="ignore", invalid="ignore"):
        primary = _clipped_product(mat["emission"] + mat["ambient"] * scene_ambient)
    specular_sum = np.zeros((count, 4), dtype=dtype)

    viewer_position = np.asarray(model.viewer_position, dtype=dtype)
    viewer_direction = np.asarray(model.viewer_direction, dtype=dtype)
    if model.local_viewer:
        vertex_to_eye = _offset_lengths_and_directions(viewer_position, positions)[1]  # VP_e
    else:
        vertex_to_eye = np.broadcast_to(viewer_direction, (count, 3))

    tiny = dtype(ZERO_LENGTH_SQUARED)
    for light in lights:
        point = np.asarray(light.point, dtype=dtype)
        if light.is_directional:
            vertex_to_light = np.broadcast_to(normalize_rows(point[None, :])[0], (count, 3))  # VP_pli
            attenuation = np.ones(count, dtype=dtype)
            at_light = np.zeros(count, dtype=bool)
        else:
            distance, vertex_to_light = _offset_lengths_and_directions(point, positions)
            with np.errstate(over="ignore"):  # d^2 may overflow to inf: then att = 0, as it should
                distance_squared = distance * distance
            at_light = distance_squared < ZERO_LENGTH_SQUARED
            k0, k1, k2 = (dtype(k) for k in light.attenuation)
            # A zero coefficient contributes nothing, even where d or d^2 is infinite (0*inf).
            denominator = np.full(count, k0, dtype=dtype)
            with np.errstate(over="ignore"):
                if k1 != 0.0:
                    denominator = denominator + k1 * distance
                if k2 != 0.0:
                    denominator = denominator + k2 * distance_squared
            attenuation = 1.0 / np.maximum(denominator, tiny)

        if light.is_spot:
            spot_axis = normalize_rows(np.asarray(light.spot_direction, dtype=dtype)[None, :])[0]
            light_to_vertex = -vertex_to_light
            spot_dot = np.maximum(light_to_vertex @ spot_axis, 0.0)
            inside = spot_dot >= dtype(light.spot_cos_cutoff)
            spot = np.where(inside, _power(spot_dot, dtype(light.spot_exponent)), 0.0)
            spot = np.where(at_light, 1.0, spot)
        else:
            spot = np.ones(count, dtype=dtype)

        n_dot_l = np.maximum(np.einsum("ij,ij->i", n, vertex_to_light), 0.0)
        facing = n_dot_l != 0.0  # f_i
        half = normalize_rows(vertex_to_light + vertex_to_eye)
        n_dot_h = np.maximum(np.einsum("ij,ij->i", n, half), 0.0)
        has_half = np.einsum("ij,ij->i", half, half) > 0.0
        specular_power = np.where(facing & has_half, _power(n_dot_h, mat["shininess"]), 0.0)

        scale = (attenuation * spot)[:, None]
        light_ambient = np.asarray(light.ambient, dtype=dtype)
        light_diffuse = np.asarray(light.diffuse, dtype=dtype)
        light_specular = np.asarray(light.specular, dtype=dtype)
        with np.errstate(over="ignore", invalid="ignore"):
            ambient_product = _clipped_product(mat["ambient"] * light_ambient)
            diffuse_product = _clipped_product(mat["diffuse"] * light_diffuse)
            specular_product = _clipped_product(mat["specular"] * light_specular)
            primary[:, :3] += (scale * (ambient_product + n_dot_l[:, None] * diffuse_product))[:, :3]
            specular_sum[:, :3] += (scale * specular_power[:, None] * specular_product)[:, :3]

    if model.separate_specular:
        secondary = specular_sum
    else:
        primary[:, :3] += specular_sum[:, :3]
        secondary = np.zeros((count, 4), dtype=dtype)
    primary[:, 3] = mat["diffuse"][:, 3]
    secondary[:, 3] = 1.0
    return Shaded(np.clip(primary, 0.0, 1.0), np.clip(secondary, 0.0, 1.0))
