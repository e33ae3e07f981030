"""The Warp code: a call plan -> a Warp kernel of the GL lighting equation, generated with ``wp.static``.

Modules, each importing only those above it: ``layout`` (the packed constants' named
offsets, pure Python), ``packing`` (the host side: pack_constants, pack_points64; numpy),
``lanes`` (types, names, Warp functions on lanes), ``inputs`` (the kernel's loads of the caller's (N, 3)
positions and normals: rebase in float64, one rounding, the normals' range flag), ``powers`` (x^e),
``light_term`` (one light's term), ``kernel`` (the kernel, cached by CallPlan.kernel_name), ``launch``
(recorded launches), ``extent`` (a large call's position bounds in one pass). The Warp modules do
without ``from __future__ import annotations``: Warp evaluates its functions' annotations.

Lanes: each thread shades W consecutive vertices (precision.lane_width: 16 for fp32 and fp16, 8
for fp64; a code-generation parameter), held in fixed-length Warp vectors
(``wp.types.vector(W, ...)``) on structure-of-arrays inputs, so that clang vectorizes across
vertices. Per-lane operations that Warp has no vector form for (sqrt, division, selects) are
small functions looping over the lanes (clang unrolls them). Built with ``-march=native`` at ``-O3``
(kernel.MODULE_OPTIONS; Warp 1.19's default CPU flags limit the SLP vectorizer's depth and it
compiles at -O2, which kept the lanes scalar). Measured levers: docs/performance-levers.md.

Lights: consecutive lights with equal bits (and equal baked exponents) form a run, and each
run is a *dynamic* loop over the light array: clang vectorizes a short loop body well, and
eight unrolled copies of it not (1M vertices x 8 lights without specular, one thread:
about 2x faster). Above ``MAX_UNROLLED_LIGHTS`` lights the key holds the union of the bits
and one loop runs them all.

Exponents: integer shininess and spot exponents in [0, BAKED_EXPONENT_LIMIT] (GL's range) are
baked into the kernel as squaring chains (exact up to rounding, at most
approx.SQUARING_RELATIVE_ULPS ulps; 0^0 = 1): decided, because a uniform exponent read at run
time costs a squaring loop that clang does not vectorize (62 ms against 34 ms, 1M x 8, one
thread). The price is one kernel per distinct exponent set (``plan.baked_exponents``, part of
the CallPlan beside the key); plan_call bakes them only for calls of at least
plan.BAKE_THRESHOLD vertices, the results being bit-identical either way. Other exponents
(fractions, above 128, per-lane shininess of indexed materials) use run-time squaring for
integers up to 2^20, else pow. In float32 arithmetic a squaring chain flushes its base to 0
where x^e < 2^-62 (powers.FLUSH_THRESHOLDS), so that no product is subnormal: each one cost
a microcode assist, a third of the fp32 kernel's time on the peers workload.
warp_light.approx's power modes other than squaring are applied lane by lane.

Precision: the key's "fp64" / "fp32" / "fp16" picks the *scalar* type, in which the
vertex data (positions, normals, vertex colours) are stored and to which the lit colours
are rounded once, before GL's clamp. Everything in between (directions, normalization, dot
products, distances, attenuation, both powers, each light's contribution and the colour
sums) runs in the *wide* type:

* fp64: float64 throughout.
* fp32: float32 throughout, except the half vector where it is ill-conditioned.
  h = VP_pli + VP_e loses digits where the light is nearly behind the vertex as seen from
  the eye (|h| -> 0): in float32 alone it reached 7.2e-4 against the reference on float32-
  rounded inputs in an adversarial scene (vertices between the eye and a light on one line,
  shininess 128). fp32 kernels compute h in float32 and redo n . h in float64, from the
  (exact) float32 position and float64 copies of the light points and viewer
  (pack_points64), for the lanes where |h|^2 < HALF_VECTOR_REDO_SQUARED (1/16): 1.25e-5
  there (the former everywhere-float64 kernel: 1.8e-5), and 2.4e-6 on 1M random vertices x
  8 spotlights as before. The redo is not in the light loop: the loop's term leaves the
  specular of those lanes out and sets bit i mod 32 of the lane's flags for light i; after
  the loop, only a lane group with a flag runs each flagged light's term again with the
  float64 n . h (light_term_function's ``redo``) and adds it for the flagged lanes. In the
  loop the redo's code cost more than its work (docs/performance-levers.md). The peers
  workload redoes 0.33% of its vertex-lights (5% of the lane-group x light pairs).
* fp16: half vertex data, float32 arithmetic. Half overflows at 65504 and cannot hold the
  2^-126 zero-length threshold, so distances, squared distances, attenuation and powers
  could not be half anyway; summed in half, many small contributions drift (1000 lights of
  ~5e-4 were off by 1.5e-2; tests/hard_cases), in float32 they do not. The engine
  normalizes normals on the host (float64) before storing them in half, and scales rebased
  positions by a power of two to an extent of about 1 (position_scale), so that any scene
  gets half's 2^-11 relative to its size.

Per-call constants are packed on the host by :func:`pack_constants` into one flat array of
the wide type (per-light products, cos of the cutoff, unit spot axes and the base colour are
computed there once per call), in the layout that kernels/layout.py names; the packer and
the kernel both read those names, and the kernel takes the blocks' offsets as launch
arguments.
"""

from .kernel import MODULE_OPTIONS, kernel_for
from .launch import launch_state
from .lanes import HALF_VECTOR_REDO_SQUARED, lane_types, output_type, scalar_types
from .layout import GLOBAL_SIZE, LIGHT_SIZE, MATERIAL_SIZE, PRODUCT_SIZE, ConstantLayout
from .packing import pack_constants, pack_points64

__all__ = [
    "GLOBAL_SIZE",
    "HALF_VECTOR_REDO_SQUARED",
    "LIGHT_SIZE",
    "MATERIAL_SIZE",
    "MODULE_OPTIONS",
    "PRODUCT_SIZE",
    "ConstantLayout",
    "kernel_for",
    "launch_state",
    "lane_types",
    "output_type",
    "pack_constants",
    "pack_points64",
    "scalar_types",
]
