"""World transforms in float64 without overflow: points, normals, axes, and the range accepted.

USD's row-vector convention: a point p (a row) goes to world space as ``p @ M[:3, :3] + M[3, :3]``.

Range: a world transform (of a mesh, a light or a camera) is accepted when its entries are
finite and its 3x3 cofactors and determinant, in float64 as written, are finite: a linear scale
up to about 1e102 along every axis (the determinant is a product of three entries). Beyond it
the normal transform (the cofactor matrix) does not exist in float64, and the stage is bad
input (``overflow_reason``). Within it, the computations here scale by powers of two first, so
that nothing overflows or underflows and numpy never warns.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from pxr import Usd, UsdGeom

from ..model import ZERO_LENGTH_SQUARED

__all__ = [
    "world_matrix",
    "world_normals",
    "authored_world_normals",
    "normalize_rows",
    "world_point_box",
    "overflow_reason",
    "normal_matrix",
    "determinant_sign",
    "transform_points",
    "may_overflow",
    "unit_axis",
    "transform_source",
]


def world_matrix(xform_cache: UsdGeom.XformCache, prim: Usd.Prim) -> np.ndarray:
    """The prim's local-to-world matrix as a (4, 4) float64 array (USD's row-vector convention)."""
    return np.array(xform_cache.GetLocalToWorldTransform(prim), dtype=np.float64).reshape(4, 4)


@functools.lru_cache(maxsize=4096)
def _linear_part(rows: tuple[float, ...]) -> tuple[bool, np.ndarray, float]:
    """(cofactors and determinant finite as written, the scaled normal matrix, sign of det) of
    the row-major 3x3 ``rows``; cached, since most meshes share a few transforms.

    Plain Python floats: a product that overflows is Inf (then NaN), never a warning.
    """
    largest = max(abs(v) for v in rows)
    in_range = _cofactor_and_determinant(rows)[1]
    exponent = math.frexp(largest)[1] if largest > 0.0 else 0
    scaled = tuple(math.ldexp(v, -exponent) for v in rows)  # largest entry in [0.5, 1): exact, no overflow
    cofactor, _, determinant = _cofactor_and_determinant(scaled)
    # cofactor / det = inverse(M3)^T, and inverse(M3)^T is what carries a row normal n as n @ it.
    matrix = np.array(cofactor if determinant >= 0.0 else [[-v for v in row] for row in cofactor], dtype=np.float64)
    matrix.flags.writeable = False
    return in_range, matrix, float(np.sign(determinant))


def _cofactor_and_determinant(rows: tuple[float, ...]):
    """(cofactor rows, all finite, determinant) of a row-major 3x3: the cofactor rows are
    row1 x row2, row2 x row0 and row0 x row1."""
    a, b, c, d, e, f, g, h, i = rows
    cofactor = ((e * i - f * h, f * g - d * i, d * h - e * g),
                (h * c - i * b, i * a - g * c, g * b - h * a),
                (b * f - c * e, c * d - a * f, a * e - b * d))
    determinant = a * cofactor[0][0] + b * cofactor[0][1] + c * cofactor[0][2]
    finite = all(math.isfinite(v) for row in cofactor for v in row) and math.isfinite(determinant)
    return cofactor, finite, determinant


def _rows(matrix: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in matrix[:3, :3].ravel())


def overflow_reason(matrix: np.ndarray) -> str | None:
    """Why a (4, 4) world matrix is outside the accepted range (module docstring), or None."""
    if not np.isfinite(matrix).all():
        return "the world transform is not finite"
    if not _linear_part(_rows(matrix))[0]:
        return "the world transform overflows float64 (its normal transform's cofactors or determinant are not finite)"
    return None


def normal_matrix(matrix: np.ndarray) -> np.ndarray:
    """The (3, 3) matrix that carries row normals to world space: n_world ∝ n @ normal_matrix.

    ``inverse(M3)^T`` up to a positive factor, computed as ``sign(det) * cofactor(M3)`` so that
    a singular M3 still gives a finite matrix (normals it cannot carry come out zero). M3 is
    scaled by a power of two first (a positive factor of the result): the entries returned are
    at most 2 in magnitude whatever the scale of M. Read-only (shared between meshes).
    """
    return _linear_part(_rows(matrix))[1]


def determinant_sign(matrix: np.ndarray) -> float:
    """The sign (-1, 0 or 1) of det(M3): negative for a mirroring transform."""
    return _linear_part(_rows(matrix))[2]


def transform_points(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """(N, 3) float64 row points in world space; rows beyond float64's range come out Inf (no warning).

    A translation alone (the common case) is a widening copy and an add, without the product.
    The translation is added column by column: an (N, 3) + (3,) broadcast runs row by row, two
    to three times slower (the same sums)."""
    with np.errstate(over="ignore", invalid="ignore"):
        if (matrix[:3, :3] == _IDENTITY3).all():
            out = points.astype(np.float64)  # a copy even of float64 points: the caller owns it
        else:
            out = np.matmul(points, matrix[:3, :3])
        for column in range(3):
            out[:, column] += matrix[3, column]
        return out


_IDENTITY3 = np.eye(3)


def normalize_rows(vectors: np.ndarray) -> np.ndarray:
    """Unit rows, in place; rows too short to have a direction (squared length below 2^-126,
    warp_light.model's threshold) become zero (no NaN)."""
    length_squared = np.einsum("ij,ij->i", vectors, vectors)
    has_direction = length_squared >= ZERO_LENGTH_SQUARED
    np.sqrt(length_squared, out=length_squared)
    if has_direction.all():  # the common case: no masked passes
        np.divide(1.0, length_squared, out=length_squared)
    else:
        np.divide(1.0, length_squared, out=length_squared, where=has_direction)
        length_squared[~has_direction] = 0.0
    for column in range(vectors.shape[1]):  # by columns: an (N, 3) * (N, 1) broadcast runs row by row
        vectors[:, column] *= length_squared
    return vectors


def world_normals(local: np.ndarray, to_world_normal: np.ndarray) -> np.ndarray:
    """Unit world normals of (N, 3) local ones (a new float64 array; ``local`` is not changed).

    Args:
        to_world_normal: ``normal_matrix`` of the world transform.
    """
    if _is_positive_scalar(to_world_normal):  # translations, rotations-free uniform scales: no product needed
        return normalize_rows(np.array(local, dtype=np.float64))
    return normalize_rows(np.matmul(local, to_world_normal))  # float32 rows widen inside the product


def authored_world_normals(values: np.ndarray, to_world_normal: np.ndarray) -> tuple[np.ndarray, bool]:
    """(world normals, unit) of authored (N, 3) normals.

    Under a translation or a uniform scale (a positive scalar normal matrix) the world normals
    have the authored directions: the authored array is returned as stored (float32, read-only;
    no copy), not normalized (unit False). The engine normalizes every normal (GL_NORMALIZE,
    with the zero-length rule of ``normalize_rows``), so the colours are those of the
    normalized rows; normalizing here in float64 first only cost a float64 copy and three
    passes over the mesh. Other transforms: the normals are carried and normalized (unit True).
    """
    if values.dtype.kind == "f" and _is_positive_scalar(to_world_normal):
        return values, False
    return world_normals(values, to_world_normal), True


def _is_positive_scalar(matrix3: np.ndarray) -> bool:
    diagonal = matrix3[0, 0]
    return bool(diagonal > 0.0 and (matrix3 == np.diag(np.full(3, diagonal))).all())


def world_point_box(point_range: tuple | None, matrix: np.ndarray) -> tuple[tuple, tuple] | None:
    """(low, high) per-column extremes (Python floats: float64) of ``transform_points(points,
    matrix)``, from the stored points' per-column extremes ``point_range`` (3 numbers each), when
    the transform has no linear part (a translation or none): rounding to nearest is monotonic,
    so fl(min p + t) is exactly the minimum of the fl(p + t) (a sum beyond float64 is Inf in
    both). None for other transforms (culling then reduces the world points)."""
    if point_range is None or not (matrix[:3, :3] == _IDENTITY3).all():
        return None
    translation = matrix[3, :3].tolist()
    low, high = point_range
    return (tuple(float(v) + t for v, t in zip(low, translation)), tuple(float(v) + t for v, t in zip(high, translation)))


def may_overflow(points: np.ndarray, matrix: np.ndarray) -> bool:
    """False when no transformed point can leave float64's range (so nothing need be checked):
    |p @ M3 + t| <= max|p| * max column sum of |M3| + max|t| per coordinate."""
    if points.shape[0] == 0:
        return False
    gain, shift = _gain_and_shift(matrix.tobytes())
    if points.dtype.kind == "f" and points.dtype.itemsize < 8:  # float32 (USD's points): bounded by the type
        if _TYPE_MAXIMUM[points.dtype.itemsize] * gain + shift < 1e300:
            return False  # no pass over the points
    largest = float(max(abs(float(points.max())), abs(float(points.min()))))
    return not largest * gain + shift < 1e300


#: The largest finite value of float16 and float32 (by item size).
_TYPE_MAXIMUM = {2: float(np.finfo(np.float16).max), 4: float(np.finfo(np.float32).max)}


@functools.lru_cache(maxsize=4096)
def _gain_and_shift(matrix_bytes: bytes) -> tuple[float, float]:
    """(max column sum of |M3|, max |t|) of a (4, 4) float64 matrix given as bytes (cached: over
    frames a mesh meets the same transform again)."""
    matrix = np.frombuffer(matrix_bytes, dtype=np.float64).reshape(4, 4)
    return float(np.abs(matrix[:3, :3]).sum(axis=0).max()), float(np.abs(matrix[3, :3]).max())


def unit_axis(matrix: np.ndarray, axis: int, sign: float = 1.0) -> tuple[float, float, float] | None:
    """The unit world direction of the local axis ``axis`` (0, 1, 2 = X, Y, Z) times ``sign``,
    or None when the transform collapses it (its world length squared is below 2^-126, the
    zero-length threshold of warp_light.model: no direction). Scaled by a power of two first,
    so that no square overflows."""
    row = sign * matrix[axis, :3]
    largest = float(np.abs(row).max())
    if not largest > 0.0:
        return None
    exponent = math.frexp(largest)[1]
    scaled = np.ldexp(row, -exponent)
    length = math.sqrt(float(np.dot(scaled, scaled)))  # in [0.5, 2): the true length is length * 2^exponent
    if exponent <= -60 and math.ldexp(length, exponent) ** 2 < ZERO_LENGTH_SQUARED:
        return None
    return tuple(float(c) for c in scaled / length)  # type: ignore[return-value]


def transform_source(prim: Usd.Prim) -> tuple[Usd.Prim, str]:
    """(prim, attribute) to name for a prim's world transform: its own op when it has one,
    ``xformOpOrder`` when it has several, else the nearest ancestor's (the transform is theirs)."""
    current = prim
    while current and not current.IsPseudoRoot():
        ops = UsdGeom.Xformable(current).GetOrderedXformOps() if current.IsA(UsdGeom.Xformable) else []
        if ops:
            return current, ops[0].GetOpName() if len(ops) == 1 else str(UsdGeom.Tokens.xformOpOrder)
        current = current.GetParent()
    return prim, str(UsdGeom.Tokens.xformOpOrder)
