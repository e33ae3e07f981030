"""The lanes kernel of a call plan: generation, the use of the plan's baked exponents, the cache.

One kernel source (:func:`_generate`), specialised at code generation by the plan's key and
exponents: every ``if wp.static(...)`` is decided when the kernel is built, so a term the key
switches off is not in the compiled code. Kernels are cached by CallPlan.kernel_name, which
is also their Warp name, and each lives in its own Warp module (``module="unique"``), so that
Warp's kernel cache on disk serves later processes (kernel_cache.kernel_status finds it).
"""


import warp as wp

from ..features import FeatureKey
from ..plan import CallPlan
from ..precision import lane_width, precise_half_vector
from . import layout as L
from .lanes import HALF_VECTOR_REDO_SQUARED, constant_loader, lane_helpers, lane_types, output_type, scalar_types
from .light_term import light_term_function

from .inputs import vertex_loaders

__all__ = ["MODULE_OPTIONS", "kernel_for"]


#: Module options of every kernel: -march=native and -O3 let clang vectorize the lanes; Warp
#: 1.19's default CPU flags (-mllvm=-slp-recursion-max-depth=4, -O2) keep them scalar.
#: max_unroll 1: Warp writes the per-lane loops (``for j in range(wp.static(width))``) as C++
#: loops instead of W copies of their body; clang unrolls and vectorizes them itself into the
#: same machine code (objdump), from half the C++ (fp32: 4217 -> 2070 lines), in less time
#: (docs/performance-levers.md, issue 15).
MODULE_OPTIONS = {
    "cpu_compiler_flags": "-march=native -mllvm=-inline-threshold=9000 -mllvm=-inline-cold-callsite-threshold=3000",
    "optimization_level": 3,
    "max_unroll": 1,
}

#: The kernels generated in this process, by CallPlan.kernel_name.
_kernels: dict[str, wp.Kernel] = {}


def kernel_for(plan: CallPlan) -> wp.Kernel:
    """The Warp kernel a plan runs (generated once per kernel name, then reused).

    Its Warp name is ``plan.kernel_name``; plans of equal keys and baked exponents share it.
    """
    kernel = _kernels.get(plan.kernel_name)
    if kernel is None:
        kernel = _kernels[plan.kernel_name] = _generate(plan.key, plan.exponents, plan.kernel_name)
    return kernel


def _generate(key: FeatureKey, exponents, name: str) -> wp.Kernel:
    """The Warp kernel of a feature key and baked exponents, named ``name``.

    ``exponents``: from plan.baked_exponents, or None (every exponent read at run time).

    Each thread shades ``lane_width(key.precision)`` consecutive vertices. Launch
    arguments, in order: ``lanes_in``, a (rows, N / W) 2-D array of stored-type lanes with
    rows x, y, z of the rebased positions, x, y, z of the normals (fp16 only), then r, g, b,
    a of the vertex colours when the key has them (or None); material_index, (N / W) int32
    lanes or None; constants (wide, from pack_constants); light_count, light_base,
    product_base (ints, from the ConstantLayout); points64 (float64, from pack_points64, or
    None); then either color, None, None or None, primary, secondary, depending on
    ``key.split``: (N / W * W) vec4 of the output type (float64 for fp64, else float32;
    whole lane groups are written). fp32 and fp64 then read the vertices themselves
    (kernels.inputs): count (the launch's vertices, N); the C-contiguous (N, 3) positions
    and normals as flat float32 and float64 arrays (the one of each that is not used: None);
    wide_inputs (inputs.POSITIONS_WIDE | inputs.NORMALS_WIDE: which are float64); the local
    origin's x, y, z (float64); flags, one int32 set to 1 when a normal needs the host's
    check. fp16 kernels take those arguments and ignore them.
    """
    width = lane_width(key.precision)
    _, wide, _, _ = scalar_types(key.precision)
    output = output_type(key.precision)
    vec4o = wp.types.vector(4, output)
    stored, lanes, int_lanes = lane_types(key.precision, width)
    h = lane_helpers(key.precision, width, key.approx.rsqrt)
    widen, normalize3, gather, finish = h["widen"], h["normalize3"], h["gather"], h["finish"]
    load = constant_loader(key.precision)  # constants[offset] without Warp's index arithmetic
    # fp16 reads lanes the host rebased, scaled and (always) normalized; fp32 and fp64 read the
    # caller's arrays (kernels.inputs)
    host_lanes = key.precision == "fp16"
    inputs = vertex_loaders(key.precision, width)
    indexed = key.indexed_material
    key_part = (key.precision, key.local_viewer, key.vertex_color, indexed, key.approx)
    shininess_exponent, spot_exponents = exponents if exponents is not None else (None, (None,) * len(key.lights))
    light_terms = [
        light_term_function(bits, key_part, width, spot, shininess_exponent) for bits, spot in zip(key.lights, spot_exponents)
    ]
    # runs of consecutive lights with equal bits: (first light, count, light function, specular,
    # whether the run's half vectors are redone after the loop, its redo function)
    runs: list[list] = []
    for index, (bits, spot, term) in enumerate(zip(key.lights, spot_exponents, light_terms)):
        if runs and runs[-1][2] is term:
            runs[-1][1] += 1
        else:
            redone = precise_half_vector(key.precision) and bits.specular and (key.local_viewer or bits.positional)
            redo_term = light_term_function(bits, key_part, width, spot, shininess_exponent, redo=True) if redone else None
            runs.append([index, 1, term, bits.specular, redone, redo_term])
    any_specular = key.any_specular
    any_redone = any(run[4] for run in runs)
    redo_squared = wide(HALF_VECTOR_REDO_SQUARED)
    base_colour = key.emission or key.global_ambient

    def shade(
        lanes_in: wp.array2d(dtype=stored),
        material_index: wp.array(dtype=int_lanes),
        constants: wp.array(dtype=wide),
        light_count: int,
        light_base: int,
        product_base: int,
        points64: wp.array(dtype=wp.float64),
        color_out: wp.array(dtype=vec4o),
        primary_out: wp.array(dtype=vec4o),
        secondary_out: wp.array(dtype=vec4o),
        count: int,
        positions32: wp.array(dtype=wp.float32),
        positions64: wp.array(dtype=wp.float64),
        normals32: wp.array(dtype=wp.float32),
        normals64: wp.array(dtype=wp.float64),
        wide_inputs: int,
        origin_x: wp.float64,
        origin_y: wp.float64,
        origin_z: wp.float64,
        flags: wp.array(dtype=wp.int32),
    ):
        group = wp.tid()
        if wp.static(host_lanes):
            px = widen(lanes_in[0, group])
            py = widen(lanes_in[1, group])
            pz = widen(lanes_in[2, group])
            nx, ny, nz = normalize3(widen(lanes_in[3, group]), widen(lanes_in[4, group]), widen(lanes_in[5, group]))
        else:  # the caller's (N, 3) arrays, rebased and narrowed here (kernels.inputs)
            first_row = group * wp.static(width)
            px = wp.static(inputs["positions"])(positions32, positions64, wide_inputs, first_row, count, 0, origin_x)
            py = wp.static(inputs["positions"])(positions32, positions64, wide_inputs, first_row, count, 1, origin_y)
            pz = wp.static(inputs["positions"])(positions32, positions64, wide_inputs, first_row, count, 2, origin_z)
            if wp.static(inputs["check_normals"])(normals32, normals64, wide_inputs, first_row, count, flags) != 0:
                return  # a normal the host must check (its colours are not used): nothing computed from it
            nx, ny, nz = normalize3(
                wp.static(inputs["normals"])(normals32, normals64, wide_inputs, first_row, count, 0),
                wp.static(inputs["normals"])(normals32, normals64, wide_inputs, first_row, count, 1),
                wp.static(inputs["normals"])(normals32, normals64, wide_inputs, first_row, count, 2),
            )
        if wp.static(key.back):
            nx = -nx
            ny = -ny
            nz = -nz

        # materials: one for the call, or one per lane (indexed)
        material_offset = int(wp.static(L.GLOBAL_SIZE))  # the first material's block
        material_rows = int_lanes()
        product_rows = int_lanes()
        if wp.static(indexed):
            indices = material_index[group]
            for j in range(wp.static(width)):
                material_rows[j] = wp.static(L.GLOBAL_SIZE) + indices[j] * wp.static(L.MATERIAL_SIZE)
                product_rows[j] = product_base + indices[j] * light_count * wp.static(L.PRODUCT_SIZE)
            shininess = gather(constants, material_rows, wp.static(L.SHININESS))
            uniform_shininess = wp.static(h["all_equal"])(shininess)
            rows = product_rows
        else:
            shininess = load(constants, material_offset + wp.static(L.SHININESS))
            uniform_shininess = True
            rows = product_base

        rr = lanes()  # the vertex colour's RGB (ambient and diffuse)
        rg = lanes()
        rb = lanes()
        if wp.static(key.vertex_color):
            rr = widen(lanes_in[6, group])
            rg = widen(lanes_in[7, group])
            rb = widen(lanes_in[8, group])
            alpha = widen(lanes_in[9, group])
        else:
            if wp.static(indexed):
                alpha = gather(constants, material_rows, wp.static(L.ALPHA))
            else:
                alpha = lanes(load(constants, material_offset + wp.static(L.ALPHA)))

        # e_cm + a_cm * a_cs; colour sums are accumulated in the wide type (see the module docstring)
        red = lanes()
        green = lanes()
        blue = lanes()
        if wp.static(base_colour):
            # The packed base is e_cm + a_cm*a_cs, or e_cm alone with vertex colours (whose
            # a_cm*a_cs is added per vertex below).
            if wp.static(not key.vertex_color or key.emission):
                if wp.static(indexed):
                    red = gather(constants, material_rows, wp.static(L.BASE))
                    green = gather(constants, material_rows, wp.static(L.BASE) + 1)
                    blue = gather(constants, material_rows, wp.static(L.BASE) + 2)
                else:
                    red = lanes(load(constants, material_offset + wp.static(L.BASE)))
                    green = lanes(load(constants, material_offset + wp.static(L.BASE) + 1))
                    blue = lanes(load(constants, material_offset + wp.static(L.BASE) + 2))
            if wp.static(key.vertex_color and key.global_ambient):
                red = red + rr * load(constants, wp.static(L.SCENE_AMBIENT))
                green = green + rg * load(constants, wp.static(L.SCENE_AMBIENT) + 1)
                blue = blue + rb * load(constants, wp.static(L.SCENE_AMBIENT) + 2)

        ex = lanes(load(constants, wp.static(L.VIEWER)))  # the infinite viewer's direction
        ey = lanes(load(constants, wp.static(L.VIEWER) + 1))
        ez = lanes(load(constants, wp.static(L.VIEWER) + 2))
        if wp.static(key.local_viewer):
            ex, ey, ez = normalize3(ex - px, ey - py, ez - pz)

        specular_red = lanes()
        specular_green = lanes()
        specular_blue = lanes()
        redo_flags = int_lanes()  # bit i mod 32: light i's specular left out of the loop (lights 32 apart share one)
        for run in range(wp.static(len(runs))):
            # a dynamic loop over each run of lights with equal bits (bounds that are not
            # compile-time constants, else Warp unrolls it): clang vectorizes the short body
            # of a loop, not eight unrolled copies of it
            run_start = light_count * 0 + wp.static(runs[run][0])
            run_stop = run_start + wp.static(runs[run][1])
            if wp.static(key.light_loop):
                run_stop = light_count
            for i in range(run_start, run_stop):
                ar, ag, ab, sr, sg, sb, squared = wp.static(runs[run][2])(
                    constants, light_base + i * wp.static(L.LIGHT_SIZE), rows, i * wp.static(L.PRODUCT_SIZE),
                    px, py, pz, nx, ny, nz, ex, ey, ez, shininess, uniform_shininess, rr, rg, rb, points64,
                    wp.static(L.LIGHTS64) + i * wp.static(L.POINT64_SIZE),
                )
                red = red + ar
                green = green + ag
                blue = blue + ab
                if wp.static(runs[run][3]):
                    if wp.static(key.separate_specular):
                        specular_red = specular_red + sr
                        specular_green = specular_green + sg
                        specular_blue = specular_blue + sb
                    else:  # one colour sum: three accumulators fewer in the loop
                        red = red + sr
                        green = green + sg
                        blue = blue + sb
                if wp.static(runs[run][4]):  # lanes whose specular the loop left out (light_term_function)
                    redo_flags = wp.static(h["flag_below"])(redo_flags, squared, wp.static(redo_squared), 1 << (i & 31))

        if wp.static(any_redone):
            # fp32's ill-conditioned half vectors, after the loop and only in the lane groups
            # that have one: light i's specular redone where its bit is set and its |h|^2 is small (the bit is shared)
            if wp.static(h["any_flag"])(redo_flags, -1):
                for run in range(wp.static(len(runs))):
                    if wp.static(runs[run][4]):
                        run_start = light_count * 0 + wp.static(runs[run][0])
                        run_stop = run_start + wp.static(runs[run][1])
                        if wp.static(key.light_loop):
                            run_stop = light_count
                        for i in range(run_start, run_stop):
                            bit = 1 << (i & 31)
                            if wp.static(h["any_flag"])(redo_flags, bit):
                                unused_r, unused_g, unused_b, sr, sg, sb, squared = wp.static(runs[run][5])(
                                    constants, light_base + i * wp.static(L.LIGHT_SIZE), rows, i * wp.static(L.PRODUCT_SIZE),
                                    px, py, pz, nx, ny, nz, ex, ey, ez, shininess, uniform_shininess, rr, rg, rb, points64,
                                    wp.static(L.LIGHTS64) + i * wp.static(L.POINT64_SIZE),
                                )
                                redone = wp.static(h["select_flagged_below"])
                                sr = redone(redo_flags, bit, squared, wp.static(redo_squared), sr)
                                sg = redone(redo_flags, bit, squared, wp.static(redo_squared), sg)
                                sb = redone(redo_flags, bit, squared, wp.static(redo_squared), sb)
                                if wp.static(key.separate_specular):
                                    specular_red = specular_red + sr
                                    specular_green = specular_green + sg
                                    specular_blue = specular_blue + sb
                                else:
                                    red = red + sr
                                    green = green + sg
                                    blue = blue + sb

        second_red = lanes()
        second_green = lanes()
        second_blue = lanes()
        if wp.static(any_specular and key.separate_specular):
            second_red = finish(specular_red)
            second_green = finish(specular_green)
            second_blue = finish(specular_blue)
        red = finish(red)
        green = finish(green)
        blue = finish(blue)
        alpha = finish(alpha)

        first = group * wp.static(width)
        if wp.static(key.split):
            for j in range(wp.static(width)):
                primary_out[first + j] = vec4o(output(red[j]), output(green[j]), output(blue[j]), output(alpha[j]))
                secondary_out[first + j] = vec4o(output(second_red[j]), output(second_green[j]), output(second_blue[j]), output(1.0))
        else:
            if wp.static(key.separate_specular):
                red = wp.static(h["clamp_sum"])(red, second_red)  # GL's colour sum
                green = wp.static(h["clamp_sum"])(green, second_green)
                blue = wp.static(h["clamp_sum"])(blue, second_blue)
            for j in range(wp.static(width)):
                color_out[first + j] = vec4o(output(red[j]), output(green[j]), output(blue[j]), output(alpha[j]))

    shade.__name__ = shade.__qualname__ = name
    return wp.kernel(shade, module="unique", enable_backward=False, module_options=MODULE_OPTIONS)
