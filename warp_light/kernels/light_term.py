"""One light's term of the lighting equation on lanes, generated for its LightBits.

att_i spot_i [a_cm*a_cli + (n . VP_pli) d_cm*d_cli + f_i (n . h_i)^s_rm s_cm*s_cli], with
every ``if wp.static(...)`` decided at code generation: a term the light's bits switch off
is not compiled. The light's block of the packed constants is read through kernels.layout's
names.
"""


import functools

import warp as wp

from ..features import LightBits
from ..model import ZERO_LENGTH_SQUARED
from ..precision import precise_half_vector
from . import layout as L
from .lanes import HALF_VECTOR_REDO_SQUARED, constant_loader, lane_helpers, lane_types, scalar_types, warp_function
from .powers import lane_power, lane_power_baked

__all__ = ["light_term_function"]


@functools.cache
def _colour_product(key_part: tuple, width: int):
    """The wp.func ``colour_product(constants, rows, offset, rr, rg, rb) -> r, g, b`` of a key part.

    A light's colour product with the material (r, g, b at ``offset`` of its block; per lane
    for indexed materials), times the vertex colour (rr, rg, rb) when the key has one.
    """
    precision, _, vertex_color, indexed, approx = key_part
    _, wide, _, _ = scalar_types(precision)
    _, lanes, int_lanes = lane_types(precision, width)
    gather = lane_helpers(precision, width, approx.rsqrt)["gather"]
    load = constant_loader(precision)
    rows_type = int_lanes if indexed else int

    def colour_product(constants: wp.array(dtype=wide), rows: rows_type, offset: int, rr: lanes, rg: lanes, rb: lanes):
        if wp.static(indexed):
            r = gather(constants, rows, offset)
            g = gather(constants, rows, offset + 1)
            b = gather(constants, rows, offset + 2)
        else:
            r = lanes(load(constants, rows + offset))
            g = lanes(load(constants, rows + offset + 1))
            b = lanes(load(constants, rows + offset + 2))
        if wp.static(vertex_color):
            r = wp.cw_mul(rr, r)
            g = wp.cw_mul(rg, g)
            b = wp.cw_mul(rb, b)
        return r, g, b

    return warp_function(colour_product, cache_key=("colour product", key_part, width))


@functools.cache
def light_term_function(bits: LightBits, key_part: tuple, width: int, spot_exponent=None, shininess_exponent=None, redo=False):
    """The Warp function of one light's contribution on lanes, generated for ``bits``.

    ``key_part`` is (precision, local_viewer, vertex_color, indexed_material, approx);
    ``spot_exponent`` and ``shininess_exponent`` are baked exponents (ints) or None (read
    from the constants at run time).
    Returns seven lanes: ambient + diffuse (r, g, b) and specular (r, g, b), both already
    multiplied by att_i * spot_i, in the wide type, and |h|^2 before normalization (1 where
    the half vector is constant).

    fp32 (precision.precise_half_vector): lanes where |h|^2 < HALF_VECTOR_REDO_SQUARED have an
    ill-conditioned float32 half vector. The light loop's term (``redo`` False) returns no
    specular for them (zero); the kernel adds it after the loop from the ``redo`` term, which
    redoes their n . h in float64. The redo's code in the light loop cost a quarter of the
    kernel at 32 lanes (docs/performance-levers.md), after it only the lane groups that need it.
    """
    precision, local_viewer, vertex_color, indexed, approx = key_part
    _, wide, _, _ = scalar_types(precision)
    _, lanes, int_lanes = lane_types(precision, width)
    h = lane_helpers(precision, width, approx.rsqrt)
    normalize3, dot3, gather = h["normalize3"], h["dot3"], h["gather"]
    load = constant_loader(precision)  # constants[offset] without Warp's index arithmetic
    spot_power, _ = lane_power(precision, width, approx.power, "spot")
    specular_power, specular_power_per_lane = lane_power(precision, width, approx.power, "specular")
    cutoff = approx.cutoff is not None  # skip a light where att * spot < the threshold
    cutoff_threshold = wide(approx.cutoff or 0.0)
    precise_half = precise_half_vector(precision)
    tiny = wide(ZERO_LENGTH_SQUARED)
    only_directional = bits.directional and not bits.positional
    mixed = bits.directional and bits.positional
    shininess_type = lanes if indexed else wide
    baked_spot = spot_exponent is not None and bits.spot and approx.power in ("exact", "squaring")
    baked_shininess = shininess_exponent is not None and bits.specular and not indexed and approx.power in ("exact", "squaring")
    spot_baked = lane_power_baked(precision, width, spot_exponent) if baked_spot else None
    shininess_baked = lane_power_baked(precision, width, shininess_exponent) if baked_shininess else None
    rows_type = int_lanes if indexed else int
    colour_product = _colour_product(key_part, width)

    def light_term(
        constants: wp.array(dtype=wide),
        geometry: int,
        rows: rows_type,
        products: int,
        px: lanes, py: lanes, pz: lanes,
        nx: lanes, ny: lanes, nz: lanes,
        ex: lanes, ey: lanes, ez: lanes,
        shininess: shininess_type,
        uniform_shininess: bool,
        rr: lanes, rg: lanes, rb: lanes,
        points64: wp.array(dtype=wp.float64),
        point64: int,
    ):
        zero = lanes(wide(0.0))
        # VP_pli, att_i and "the vertex is at the light" (which makes spot_i = 1).
        lx = lanes(load(constants, geometry + wp.static(L.POINT)))
        ly = lanes(load(constants, geometry + wp.static(L.POINT) + 1))
        lz = lanes(load(constants, geometry + wp.static(L.POINT) + 2))
        attenuation = lanes(wide(1.0))
        distance_squared = lanes(wide(1.0))
        is_positional = wp.static(not only_directional)
        if wp.static(mixed):
            is_positional = load(constants, geometry + wp.static(L.IS_DIRECTIONAL)) == wide(0.0)
        if wp.static(bits.positional):
            if is_positional:
                dx = lx - px
                dy = ly - py
                dz = lz - pz
                distance_squared = dot3(dx, dy, dz, dx, dy, dz)
                lx, ly, lz = normalize3(dx, dy, dz)
                if wp.static(bits.attenuation):
                    distance = wp.static(h["sqrt"])(distance_squared)
                    k0 = load(constants, geometry + wp.static(L.ATTENUATION))
                    k1 = load(constants, geometry + wp.static(L.ATTENUATION) + 1)
                    k2 = load(constants, geometry + wp.static(L.ATTENUATION) + 2)
                    attenuation = wp.static(h["reciprocal_floored"])(lanes(k0) + k1 * distance + k2 * distance_squared)

        spot = lanes(wide(1.0))
        if wp.static(bits.spot):
            ax = load(constants, geometry + wp.static(L.SPOT_AXIS))
            ay = load(constants, geometry + wp.static(L.SPOT_AXIS) + 1)
            az = load(constants, geometry + wp.static(L.SPOT_AXIS) + 2)
            spot_dot = wp.max(-(lx * ax + ly * ay + lz * az), zero)
            if wp.static(baked_spot):
                powered = wp.static(spot_baked)(spot_dot)
            else:
                powered = wp.static(spot_power)(constants, spot_dot, load(constants, geometry + wp.static(L.SPOT_EXPONENT)))
            spot = wp.static(h["select_at_least"])(spot_dot, load(constants, geometry + wp.static(L.COS_CUTOFF)), powered)
            if is_positional:  # at the light: spot_i = 1
                spot = wp.static(h["select_below"])(distance_squared, wp.static(tiny), lanes(wide(1.0)), spot)
        scale = wp.cw_mul(attenuation, spot)

        n_dot_l = wp.max(dot3(nx, ny, nz, lx, ly, lz), zero)
        ar = zero
        ag = zero
        ab = zero
        # the redo's term is only its specular (the kernel adds nothing else of it)
        if wp.static(bits.ambient and not redo):
            ar, ag, ab = colour_product(constants, rows, products + wp.static(L.AMBIENT_PRODUCT), rr, rg, rb)
        if wp.static(bits.diffuse and not redo):
            dr, dg, db = colour_product(constants, rows, products + wp.static(L.DIFFUSE_PRODUCT), rr, rg, rb)
            ar = ar + wp.cw_mul(n_dot_l, dr)
            ag = ag + wp.cw_mul(n_dot_l, dg)
            ab = ab + wp.cw_mul(n_dot_l, db)

        sr = zero
        sg = zero
        sb = zero
        squared = lanes(wide(1.0))
        if wp.static(bits.specular):
            # A directional light with the infinite viewer has a constant (unit) half vector.
            hx = load(constants, geometry + wp.static(L.HALF))
            hy = load(constants, geometry + wp.static(L.HALF) + 1)
            hz = load(constants, geometry + wp.static(L.HALF) + 2)
            n_dot_h = wp.max(nx * hx + ny * hy + nz * hz, zero)
            half_length = lanes(hx * hx + hy * hy + hz * hz)  # > 0: the half vector has a direction
            if wp.static(local_viewer) or is_positional:
                sx = lx + ex
                sy = ly + ey
                sz = lz + ez
                squared = dot3(sx, sy, sz, sx, sy, sz)
                if wp.static(approx.rsqrt):
                    ux, uy, uz = normalize3(sx, sy, sz)
                    n_dot_h = wp.max(dot3(nx, ny, nz, ux, uy, uz), zero)
                    half_length = dot3(ux, uy, uz, ux, uy, uz)
                else:
                    # n . (s / |s|) as (n . s) / |s|: three multiplications fewer
                    half_length = wp.static(h["inverse_length"])(squared)
                    n_dot_h = wp.cw_mul(wp.max(dot3(nx, ny, nz, sx, sy, sz), zero), half_length)
                if wp.static(precise_half and redo):
                    # fp32: h is ill-conditioned where VP_pli ~ -VP_e; those lanes are redone
                    # in float64 from the exact float32 position and float64 points.
                    if wp.static(h["any_below"])(squared, wp.static(wide(HALF_VECTOR_REDO_SQUARED))):
                        n_dot_h, half_length = wp.static(h["redo_half_vector"])(
                            squared, n_dot_h, half_length, px, py, pz, nx, ny, nz, points64, point64, is_positional, wp.static(local_viewer)
                        )
            if wp.static(indexed):
                if uniform_shininess:
                    powered = wp.static(specular_power)(constants, n_dot_h, shininess[0])
                else:
                    powered = wp.static(specular_power_per_lane)(constants, n_dot_h, shininess)
            else:
                if wp.static(baked_shininess):
                    powered = wp.static(shininess_baked)(n_dot_h)
                else:
                    powered = wp.static(specular_power)(constants, n_dot_h, shininess)
            weight = wp.static(h["specular_gate"])(n_dot_l, half_length, wp.cw_mul(scale, powered))
            if wp.static(precise_half and not redo):  # the kernel adds these lanes' redone term later
                weight = wp.static(h["select_below"])(squared, wp.static(wide(HALF_VECTOR_REDO_SQUARED)), zero, weight)
            if wp.static(indexed):
                sr = wp.cw_mul(weight, gather(constants, rows, products + wp.static(L.SPECULAR_PRODUCT)))
                sg = wp.cw_mul(weight, gather(constants, rows, products + wp.static(L.SPECULAR_PRODUCT) + 1))
                sb = wp.cw_mul(weight, gather(constants, rows, products + wp.static(L.SPECULAR_PRODUCT) + 2))
            else:
                sr = weight * load(constants, rows + products + wp.static(L.SPECULAR_PRODUCT))
                sg = weight * load(constants, rows + products + wp.static(L.SPECULAR_PRODUCT) + 1)
                sb = weight * load(constants, rows + products + wp.static(L.SPECULAR_PRODUCT) + 2)
        ar = wp.cw_mul(scale, ar)
        ag = wp.cw_mul(scale, ag)
        ab = wp.cw_mul(scale, ab)
        if wp.static(cutoff):
            cut = wp.static(h["select_below"])
            threshold = wp.static(cutoff_threshold)
            ar = cut(scale, threshold, zero, ar)
            ag = cut(scale, threshold, zero, ag)
            ab = cut(scale, threshold, zero, ab)
            sr = cut(scale, threshold, zero, sr)
            sg = cut(scale, threshold, zero, sg)
            sb = cut(scale, threshold, zero, sb)
        return ar, ag, ab, sr, sg, sb, squared

    return warp_function(light_term, cache_key=("light term", bits, key_part, width, spot_exponent, shininess_exponent, redo))
