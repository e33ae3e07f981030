"""Exact light culling per mesh: which lights can be left out of a mesh's kernel.

Before any kernel runs, each light of a mesh is tested against the mesh's bounds; a light is
dropped only when its contribution is *provably exactly zero at every vertex as the kernel
computes it*, so colours are identical with and without culling (the kernel then adds one
``+0`` less per vertex, which changes no bit). The reasons, in the order they are tested:

* ``"light-linking"``: the USD layer says the light does not reach the mesh
  (``usd.lights.light_reaches``; passed in as ``reaches``).
* ``"black"``: a_cm*a_cli, d_cm*d_cli and s_cm*s_cli are zero (RGB) for every material of
  the mesh (with vertex colours: a_cli and d_cli themselves): ``features.light_bits`` is None.
* ``"outside-spot-cone"``: a spotlight with cutoff < 90 degrees whose cone cannot reach the
  mesh's bounding volume (sphere and box). Then spot_i = 0 at every vertex, so
  att_i * spot_i = 0 multiplies every term, ambient included. A cutoff >= 90 never culls:
  cos(cutoff) <= 0 and GL's clamped max(dot, 0) >= cos(cutoff) always holds. A light inside
  the (expanded) box is never culled: a vertex at the light has spot_i = 1 (reference.py).
* ``"behind-every-face"``: n . VP_pli <= 0 at every vertex, provable from the normals' bounds
  (a normal cone and per-axis bounds) and the mesh's bounding volume; then the diffuse term
  and f_i (so specular) are zero. The light's ambient term a_cm*a_cli*att_i*spot_i does not
  depend on the facing, so only a light whose ambient product is zero is dropped for this.
  Two-sided meshes pass the normals each vertex is really shaded with (negated on back
  faces), so both sides are covered.

Exactness under rounding. The tests are decided in float64 with margins that cover the
kernel's rounding: rebased positions are stored in the kernel's scalar type (an absolute
error ``position_error``, see :func:`position_error`), light points in its wide type, and the
kernel's normalizations and dot products err by a few units of the wide type's epsilon.
The bounding box is expanded by those position errors, and a cosine must clear the
threshold by ``32 * eps_wide`` (spot) or ``4 * eps_scalar + 16 * eps_wide`` (facing, the
normals being rounded to the scalar type); with approximate normalizations (``length_error``,
warp_light.approx's rsqrt) the spot threshold is also divided by (1 + length_error)^2, while
the facing test needs nothing more (scaling a direction keeps its sign). A light whose point is far enough to be pulled
in by the kernel's packing (precision.point_limit: 1e18 for float32, 1e150 for float64) is not culled
for geometric reasons (precision.point_limit). Within those margins nothing is dropped that the kernel would light,
so colours with and without culling are bit-identical (tests/test_culling.py asserts
equality). Threshold-based culling (dropping lights that contribute *little*) is an
approximation and is not done here.

Pure numpy and model objects: no Warp, no USD.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .bounds import _angle, _box_of_range, _box_part, _float_rows, _normal_part
from .features import light_bits
from .model import Light, Material, unit_vector
from .precision import epsilons, point_limit, wide_dtype

__all__ = [
    "REASONS",
    "MeshBounds",
    "DeferredBounds",
    "CullResult",
    "cull_lights",
    "position_error",
    "precision_epsilons",
]

#: The reasons a light is dropped, as reported by ``warp-light inspect``.
REASONS = ("light-linking", "black", "outside-spot-cone", "behind-every-face")

#: sqrt(2^-126): a vertex this close to a positional light counts as at the light (spot_i = 1).
_AT_LIGHT_DISTANCE = 2.0**-63


def precision_epsilons(precision: str) -> tuple[float, float]:
    """(epsilon of the scalar type, epsilon of the wide type) of a precision's kernels."""
    return epsilons(precision)


def position_error(precision: str, extent: float) -> float:
    """Absolute error (world units) of rebased positions stored in the kernel's scalar type.

    Args:
        precision: "fp16", "fp32" or "fp64".
        extent: the largest distance of a vertex from the local origin of the engine call it
            is shaded in (an upper bound: e.g. the diagonal of the box of everything batched).
    """
    scalar_epsilon, _ = precision_epsilons(precision)
    return float(extent) * scalar_epsilon * math.sqrt(3.0)


_default_position_error = position_error


@dataclass(frozen=True)
class MeshBounds:
    """What culling knows about a mesh: its bounding volume and its normals' bounds.

    Attributes:
        low, high: world-space box of the positions (3 floats each).
        center, radius: a bounding sphere (the box centre and the farthest position from it).
        normal_low, normal_high: per-axis bounds of the unit normals the vertices are
            shaded with (zero normals left out: they light nothing).
        normal_axis, normal_angle: a normal cone containing those unit normals (radians;
            pi when no cone is narrower than the whole sphere).
        has_normals: some vertex has a non-zero normal.
    """

    low: tuple[float, float, float]
    high: tuple[float, float, float]
    center: tuple[float, float, float]
    radius: float
    normal_low: tuple[float, float, float]
    normal_high: tuple[float, float, float]
    normal_axis: tuple[float, float, float]
    normal_angle: float
    has_normals: bool

    @classmethod
    def from_arrays(cls, positions, normals, back_facing=None, *, unit_normals: bool = False) -> "MeshBounds":
        """Bounds of (N, 3) positions and normals; ``back_facing`` (N,) negates those normals.

        Normals are normalized without the zero-length threshold (any non-zero normal keeps
        its direction), so that a normal the kernel still normalizes is inside the bounds.
        ``unit_normals=True`` says every row is already unit (within float64 rounding) or zero,
        as ``usd.mesh_inputs.MeshInputs.normals`` are: the bounds are then taken from the rows
        as they are, without a normalized copy, unless some row may be zero (then as above);
        and that a float64 (N, 3) array is never written afterwards: its normal bounds are kept
        for it (weakly) and reused when the same array comes again (over frames).
        """
        positions = _float_rows(positions)
        if positions.shape[0] == 0:
            raise ValueError("positions: culling needs at least one vertex")
        return cls(*_box_part(positions), *_normal_part(normals, back_facing, unit_normals))


#: Meshes with at least this many vertices look for a witness (a sampled vertex a light
#: provably reaches) before bounding: a witness settles a light without any pass over the
#: mesh; below this size the bounds cost about what the samples' tests do (measured: the
#: plans of the sample scenes and the car kit are fastest from 256 on, against 1024 and 4096).
WITNESS_VERTICES = 256

#: Vertices sampled (evenly over the rows) for the witnesses.
WITNESS_SAMPLES = 32

#: A witness must clear its test by this much (a cosine; float64 errs by ~1e-15 here), so that
#: the bounds, which contain the witness, could not have culled the light either.
_WITNESS_MARGIN = 1e-9


class DeferredBounds:
    """A mesh's ``MeshBounds``, computed only as far as culling needs them.

    ``cull_lights`` accepts it in place of a ``MeshBounds`` and drops exactly the same lights.
    The box (``low``, ``high``, ``center``, ``radius``) is computed on first access and the
    normal bounds on theirs; a light that is black, linked away or that no geometric test
    applies to (a cutoff of 180 degrees with a non-zero ambient product, a directional light
    with one) reads neither. For a mesh of at least ``WITNESS_VERTICES`` vertices, a light
    that lights a sampled vertex (inside its cone, or in front of its normal) is settled by
    that witness: the bounds contain the vertex, so they could not have culled the light,
    and a light that lights the mesh needs no normal bounds at all.

    Args:
        positions, normals, back_facing, unit_normals: as ``MeshBounds.from_arrays``; the
            arrays are read, never written, and must not change while the bounds live.
        box: the positions' per-column (low, high), when the caller knows them exactly
            (``usd.stage.MeshGeometry.world_box``): the box then takes no pass over them.
    """

    _BOX = ("low", "high", "center", "radius")
    _NORMALS = ("normal_low", "normal_high", "normal_axis", "normal_angle", "has_normals")

    def __init__(self, positions, normals, back_facing=None, *, unit_normals: bool = False, box=None):
        self._positions = _float_rows(positions)
        if self._positions.shape[0] == 0:
            raise ValueError("positions: culling needs at least one vertex")
        self._normals, self._back_facing, self._unit_normals = normals, back_facing, unit_normals
        if box is not None:
            self.__dict__.update(zip(DeferredBounds._BOX, _box_of_range(*box)))
        self._samples = None
        #: _reason's results for these bounds (a light meets the same mesh again over frames)
        self.reasons: dict = {}
        self._faced: dict = {}  # a light's position -> faced_by's answer
        self._expected: tuple = ()  # the lights cull_lights is about to test (``expect``)

    def __getattr__(self, name):  # only for attributes not yet set: the parts, on first access
        if name in DeferredBounds._BOX:
            self.__dict__.update(zip(DeferredBounds._BOX, _box_part(self._positions)))
        elif name in DeferredBounds._NORMALS:
            self.__dict__.update(zip(DeferredBounds._NORMALS, _normal_part(self._normals, self._back_facing, self._unit_normals)))
        else:
            raise AttributeError(name)
        return self.__dict__[name]

    def bounds(self) -> MeshBounds:
        """The complete ``MeshBounds``."""
        return MeshBounds(*(getattr(self, name) for name in DeferredBounds._BOX + DeferredBounds._NORMALS))

    def _sampled(self):
        """(points, normals) of the sampled vertices, float64 (k, 3), normals as shaded; None for a small mesh."""
        if self._samples is None:
            count = self._positions.shape[0]
            if count < WITNESS_VERTICES:
                self._samples = ()
            else:
                rows = _sample_rows(count)
                normals = np.asarray(_float_rows(self._normals)[rows], dtype=np.float64)
                if self._back_facing is not None:
                    normals = np.where(np.asarray(self._back_facing, dtype=bool)[rows, None], -normals, normals)
                # the normals' squared lengths once: faced_by meets every light with them
                self._samples = (np.asarray(self._positions[rows], dtype=np.float64), normals, np.einsum("ij,ij->i", normals, normals))
        return self._samples or None

    def in_spot_cone(self, light: Light, axis) -> bool:
        """Some sampled vertex is inside a positional spotlight's cone (spot_dot >= cos(cutoff) + margin)."""
        samples = self._sampled()
        if samples is None:
            return False
        with np.errstate(all="ignore"):  # NaN or overflow: no witness, the bounds decide
            offsets = samples[0] - np.asarray(light.point[:3], dtype=np.float64)
            # row dot products by einsum (half the time of (a * b).sum(axis=1) on 256 rows): a
            # witness only keeps a light the bounds could not cull, and its margin absorbs rounding
            lengths = np.sqrt(np.einsum("ij,ij->i", offsets, offsets))
            along = offsets @ np.asarray(axis, dtype=np.float64)
            return bool((along > (light.spot_cos_cutoff + _WITNESS_MARGIN) * lengths).any())

    def expect(self, lights) -> None:
        """The lights ``cull_lights`` is about to test: a first ``faced_by`` answers them all at once."""
        self._expected = tuple(lights)

    def faced_by(self, light: Light) -> bool:
        """Some sampled vertex faces the light (n . VP > margin x |n| |VP|).

        Answered for every light ``expect``-ed and not answered yet in one pass over the
        samples (about the cost of one light's: numpy's per-call overhead dominates 32 rows;
        4 lights over 100 frames of 16 animated meshes: 6,400 tests). The rows' sums may round
        otherwise than one light's alone; the margin absorbs that (see ``_WITNESS_MARGIN``)."""
        samples = self._sampled()
        if samples is None:
            return False
        answer = self._faced.get(light.position)  # the position decides the test (its point, directional or not)
        if answer is None:
            lights = {light.position: light}
            if self._expected:  # answered with this one, once
                for other in self._expected:
                    if other.position not in self._faced:
                        lights.setdefault(other.position, other)
                self._expected = ()
            self._faced.update(zip(lights, _faced_by(samples, list(lights.values()))))
            answer = self._faced[light.position]
        return answer


@functools.lru_cache(maxsize=256)
def _sample_rows(count: int) -> np.ndarray:
    """The sampled rows of a mesh of ``count`` vertices (evenly spread; read-only: shared)."""
    rows = np.linspace(0, count - 1, WITNESS_SAMPLES).astype(np.intp)
    rows.flags.writeable = False
    return rows


def _faced_by(samples, lights: list) -> list[bool]:
    """Per light, whether some sample faces it (``DeferredBounds.faced_by``)."""
    points, normals, normal_squares = samples
    with np.errstate(all="ignore"):
        if len(lights) == 1:  # one light (a frame where it alone moved): row dot products by einsum, as in_spot_cone
            light = lights[0]
            if light.is_directional:
                direction = np.asarray(unit_vector(light.point, 0.0), dtype=np.float64)
                facing = normals @ direction
                lengths = np.sqrt(normal_squares * float(direction @ direction))
            else:
                towards = np.asarray(light.point[:3], dtype=np.float64) - points
                facing = np.einsum("ij,ij->i", normals, towards)
                lengths = np.sqrt(normal_squares * np.einsum("ij,ij->i", towards, towards))
            return [bool((facing > _WITNESS_MARGIN * lengths).any())]
        # towards each light from each sample: its direction (directional; unit, as from its point) or P - x
        positional = [index for index, light in enumerate(lights) if not light.is_directional]
        if len(positional) == len(lights):  # the common case: no directional light, no scatter
            towards = np.array([light.point[:3] for light in lights], dtype=np.float64)[:, None, :] - points
        else:
            towards = np.empty((len(lights), points.shape[0], 3))
            for index, light in enumerate(lights):
                if light.is_directional:
                    towards[index] = unit_vector(light.point, 0.0)
            if positional:
                towards[positional] = np.array([lights[index].point[:3] for index in positional], dtype=np.float64)[:, None, :] - points
        facing = np.einsum("kj,lkj->lk", normals, towards)
        lengths = np.sqrt(normal_squares * np.einsum("lkj,lkj->lk", towards, towards))
        return (facing > _WITNESS_MARGIN * lengths).any(axis=1).tolist()


@dataclass(frozen=True)
class CullResult:
    """The lights a mesh keeps, and why each other one was dropped.

    Attributes:
        kept: the kept lights, in their original order.
        kept_indices: their indices in the input list.
        dropped: (index, reason) per dropped light, reason one of ``REASONS``.
    """

    kept: tuple[Light, ...]
    kept_indices: tuple[int, ...]
    dropped: tuple[tuple[int, str], ...]


# Per-light tests: plain Python floats on 3-tuples (numpy's per-call overhead on 3-vectors
# cost more than the tests themselves; a scene of 1000 small meshes runs them 1000 times).


def _sub(a, b) -> tuple[float, float, float]:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _norm(a) -> float:
    return math.hypot(a[0], a[1], a[2])


def _interval_product_max(a_low, a_high, b_low, b_high) -> float:
    """Upper bound of sum_k a_k b_k over a_k in [a_low, a_high], b_k in [b_low, b_high]."""
    return sum(
        max(a_low[k] * b_low[k], a_low[k] * b_high[k], a_high[k] * b_low[k], a_high[k] * b_high[k]) for k in range(3)
    )


def _cosine_bound(upper: float, nearest: float, farthest: float) -> float:
    """An upper bound of u . v / |v| given u . v <= upper and nearest <= |v| <= farthest."""
    if upper > 0.0:
        return math.inf if nearest == 0.0 else upper / nearest
    return upper / farthest if farthest > 0.0 else 0.0


class _Geometry:
    """A mesh's bounds with the rounding margins of one light applied."""

    def __init__(self, bounds: MeshBounds, point, precision: str, position_error: float | None):
        _, wide_epsilon = precision_epsilons(precision)
        if position_error is None:  # cull_lights' default, for deferred bounds
            position_error = _default_position_error(precision, 2.0 * bounds.radius)
        scene_size = _norm(_sub(point, bounds.center)) + bounds.radius
        # positions err by position_error, the light's rebased point by its size x eps_wide
        margin = position_error + 4.0 * wide_epsilon * scene_size + _AT_LIGHT_DISTANCE
        self.low = tuple(c - margin for c in bounds.low)
        self.high = tuple(c + margin for c in bounds.high)
        self.center = bounds.center
        self.radius = bounds.radius + margin
        self.contains_light = all(lo <= p <= hi for lo, p, hi in zip(self.low, point, self.high))
        nearest = [max(lo - p, p - hi, 0.0) for lo, p, hi in zip(self.low, point, self.high)]
        farthest = [max(abs(p - lo), abs(p - hi)) for lo, p, hi in zip(self.low, point, self.high)]
        self.nearest, self.farthest = _norm(nearest), _norm(farthest)
        # the kernels' packing pulls points beyond point_limit in along their ray: such lights are not culled geometrically
        self.too_far = scene_size > 0.5 * point_limit(wide_dtype(precision))


def _outside_spot_cone(light: Light, bounds: MeshBounds, precision: str, position_error: float, length_error: float = 0.0) -> bool:
    cos_cutoff = light.spot_cos_cutoff
    _, wide_epsilon = precision_epsilons(precision)
    # an approximate normalization scales spot_dot by up to (1 + length_error)^2
    threshold = cos_cutoff / (1.0 + length_error) ** 2 - (32.0 * wide_epsilon + 1e-12)
    if not light.is_spot or threshold <= 0.0:
        return False  # cutoff >= 90 (or within rounding of it): max(dot, 0) >= cos(cutoff) always
    axis = unit_vector(light.spot_direction, 0.0)
    if light.is_directional:
        return max(-_dot(unit_vector(light.point, 0.0), axis), 0.0) < threshold
    if isinstance(bounds, DeferredBounds) and bounds.in_spot_cone(light, axis):
        return False  # a vertex is lit: the bounds, which contain it, could not cull the light
    point = light.point
    geometry = _Geometry(bounds, point, precision, position_error)
    if geometry.contains_light or geometry.too_far:
        return False
    # sphere: the cone of directions from the light to the sphere, against the spot axis
    to_center = _sub(geometry.center, point)
    distance = _norm(to_center)
    if distance > geometry.radius:
        gap = _angle(to_center, axis) - math.asin(geometry.radius / distance)
        if gap > 0.0 and math.cos(gap) < threshold:
            return True
    # box: the largest axis . (x - P) over the box, over the distances to it
    upper = sum(max(axis[k] * (geometry.low[k] - point[k]), axis[k] * (geometry.high[k] - point[k])) for k in range(3))
    return _cosine_bound(upper, geometry.nearest, geometry.farthest) < threshold


def _behind_every_face(light: Light, bounds: MeshBounds, precision: str, position_error: float) -> bool:
    if isinstance(bounds, DeferredBounds) and bounds.faced_by(light):
        return False  # a vertex faces the light (so some normal is not zero)
    if not bounds.has_normals:
        return True  # every normal is zero: n . VP = 0 everywhere
    scalar_epsilon, wide_epsilon = precision_epsilons(precision)
    threshold = -(4.0 * scalar_epsilon + 16.0 * wide_epsilon + 1e-12)
    if light.is_directional:
        direction = unit_vector(light.point, 0.0)
        if _interval_product_max(bounds.normal_low, bounds.normal_high, direction, direction) <= threshold:
            return True
        gap = _angle(bounds.normal_axis, direction) - bounds.normal_angle
        return gap > 0.5 * math.pi and math.cos(gap) <= threshold
    point = light.point
    geometry = _Geometry(bounds, point, precision, position_error)
    if geometry.contains_light or geometry.too_far:
        return False
    # per-axis: n . (P - x) with n in the normal box and x in the position box
    upper = _interval_product_max(bounds.normal_low, bounds.normal_high, _sub(point, geometry.high), _sub(point, geometry.low))
    if _cosine_bound(upper, geometry.nearest, geometry.farthest) <= threshold:
        return True
    # cones: the normal cone against the cone of directions from the sphere to the light
    to_light = _sub(point, geometry.center)
    distance = _norm(to_light)
    if distance <= geometry.radius:
        return False
    gap = _angle(bounds.normal_axis, to_light) - bounds.normal_angle - math.asin(geometry.radius / distance)
    return gap > 0.5 * math.pi and math.cos(gap) <= threshold


def cull_lights(
    bounds: MeshBounds,
    lights: Sequence[Light],
    materials: Material | Sequence[Material],
    *,
    has_vertex_color: bool = False,
    reaches: Sequence[bool] | None = None,
    precision: str = "fp32",
    position_error: float | None = None,
    length_error: float = 0.0,
) -> CullResult:
    """The lights of a mesh that can change a colour, and the reason for each other one.

    Args:
        bounds: the mesh's bounds (``MeshBounds.from_arrays`` of the engine's positions and
            the normals it shades with), or a ``DeferredBounds`` of them (the same lights
            dropped; only the parts the lights' tests need are computed).
        lights: the candidate lights.
        materials: the mesh's material(s) (every material its vertices may use).
        has_vertex_color: the mesh is shaded with vertex colours (GL_COLOR_MATERIAL).
        reaches: per light, False when light linking excludes the mesh (default: all True).
        precision: the engine precision the mesh is shaded in (sets the rounding margins).
        position_error: absolute error of the kernel's rebased positions, world units
            (default: :func:`position_error` of the mesh's own bounding-sphere diameter,
            right when the mesh is shaded in its own engine call).
        length_error: relative error of the kernel's vector lengths when its normalizations
            are approximate (warp_light.approx's rsqrt: RSQRT_RELATIVE_ERROR); 0 when exact.
            Scaling a direction changes no sign, so only the spot test needs it.

    Returns:
        A ``CullResult``.
    """
    materials = (materials,) if isinstance(materials, Material) else tuple(materials)
    lights = tuple(lights)
    if reaches is not None and len(reaches) != len(lights):
        raise ValueError(f"reaches must have one entry per light ({len(lights)}), got {len(reaches)}")
    deferred = isinstance(bounds, DeferredBounds)
    if position_error is not None:
        position_error = float(position_error)
    elif not deferred:  # (deferred bounds: decided where a geometric test needs it, from the box)
        position_error = _default_position_error(precision, 2.0 * bounds.radius)
    reasons: list = [None] * len(lights)
    pending = []  # (index, light, key) of the lights deferred bounds have not answered yet
    for index, light in enumerate(lights):
        if reaches is not None and not reaches[index]:
            reasons[index] = "light-linking"
        elif deferred:  # its own cache: the global one would keep the mesh's arrays alive
            key = (light, materials, has_vertex_color, precision, position_error, float(length_error))
            reasons[index] = bounds.reasons.get(key, _UNKNOWN)
            if reasons[index] is _UNKNOWN:
                pending.append((index, light, key))
        else:
            reasons[index] = _reason(light, bounds, materials, has_vertex_color, precision, position_error, float(length_error))
    if len(pending) > 1:  # their witnesses in one pass
        bounds.expect([light for _, light, _ in pending])
    for index, light, key in pending:
        reasons[index] = bounds.reasons[key] = _reason.__wrapped__(light, bounds, *key[1:])
    kept, kept_indices, dropped = [], [], []
    for index, (light, reason) in enumerate(zip(lights, reasons)):
        if reason is None:
            kept.append(light)
            kept_indices.append(index)
        else:
            dropped.append((index, reason))
    return CullResult(tuple(kept), tuple(kept_indices), tuple(dropped))


_UNKNOWN = object()


#: features.light_bits of a light and a mesh's materials: meshes sharing materials (a scene of
#: many small meshes and a few looks) meet the same pairs (frozen model objects only).
_light_bits = functools.lru_cache(maxsize=4096)(light_bits)


@functools.lru_cache(maxsize=8192)
def _reason(light: Light, bounds: MeshBounds, materials: tuple[Material, ...], has_vertex_color: bool, precision: str,
            position_error: float, length_error: float) -> str | None:
    """Why one light is dropped (``REASONS`` but light linking), or None: a function of frozen
    model objects and floats only, cached, since over frames a static mesh meets the same lights
    again (100 frames of 16 meshes and 4 lights, one moving: 6,400 tests, 4,800 of them repeats)."""
    bits = _light_bits(light, materials, has_vertex_color)
    if bits is None:
        return "black"
    if _outside_spot_cone(light, bounds, precision, position_error, length_error):
        return "outside-spot-cone"
    if not bits.ambient and _behind_every_face(light, bounds, precision, position_error):
        return "behind-every-face"
    return None
