"""Benchmark: warp-light's per-vertex lighting throughput against its CPU peers, side by side.

Workloads (issue 7): the main one is 1,000,000 vertices (random positions in [-5, 5]^3, random
unit normals) x 8 positional spotlights (attenuation 1, 0.05, 0.01; cutoff 45, exponent 2),
material ambient 0.2, diffuse 0.8, specular 0.5, shininess 32, light ambient 0.05, local
viewer, fp32. Variants: one distant light; 64 lights (on 250,000 vertices); 100 vertices with one light; a scene of
1000 meshes of 1000 vertices (one call per mesh, a material per mesh); with ``--large`` a
10M-vertex mesh with 4 lights.

Implementations, each run once per round, the rounds interleaved so that the machine's noise
falls on all alike: warp-light (``wl.shade``), numpy float32 (``shade_reference(...,
dtype=np.float32)``), numba (parallel, fastmath, 2 threads; when importable), and Mesa's
llvmpipe through OSMesa (when available): a GLSL vertex shader reading the fixed-function
state (gl_LightSource, gl_FrontLightProduct...) with the light loop unrolled at compile time,
captured with transform feedback, in one context and in two contexts on two threads; GL's
fixed-function lighting captured in feedback mode (tools/support/mesa_oracle.py); and, for scale
only, fixed-function lighting with nothing captured (rasterizer discard: no colours come back).

Reported per workload: min and median seconds, vertex-lights per second (from the minimum),
the time relative to warp-light's, the max abs error against the float64 reference (on up to
``ERROR_SAMPLE`` vertices), and the peak memory of one call in a fresh subprocess (ru_maxrss).
Writes a Markdown table (``--out``, default docs/performance.md) and the same numbers as JSON
next to it.

    python tools/bench_peers.py                 # the full run (minutes)
    python tools/bench_peers.py --quick --out /tmp/perf.md   # small sizes, seconds
"""

from __future__ import annotations

import argparse
import ctypes
import glob
import json
import os
import shutil
import statistics
import subprocess
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")  # PyOpenGL picks its platform at first import

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(REPO))

import warp_light as wl  # noqa: E402
from tools.support import bench  # noqa: E402

#: Vertices per Mesa draw call. llvmpipe ran one 1M-vertex draw per context no faster with two
#: contexts than with one; draws of about 10k vertices let two contexts run 1.9x faster.
MESA_DRAW_CHUNK = 16384
#: The prefix of the workload name on which fp64 runs beside fp32 (besides the main one).
FP64_WORKLOAD = "fp32 against fp64: "
#: The accuracy column compares with the float64 reference on at most this many vertices.
ERROR_SAMPLE = 100_000


# ---------------------------------------------------------------------------------------------
# Workloads


@dataclass
class Workload:
    """Vertex arrays and GL state; ``meshes`` equal slices are shaded one call per mesh."""

    name: str
    positions: np.ndarray
    normals: np.ndarray
    lights: list
    material: wl.Material
    model: wl.LightModel
    meshes: int = 1
    mesh_materials: list = field(default_factory=list)
    calls_per_sample: int = 1  # tiny workloads: one timed sample is this many calls

    @property
    def vertices(self) -> int:
        return self.positions.shape[0]

    @property
    def vertex_lights(self) -> int:
        return self.vertices * len(self.lights)

    def mesh_slices(self):
        """(slice, material) of each mesh."""
        size = self.vertices // self.meshes
        for index in range(self.meshes):
            material = self.mesh_materials[index] if self.mesh_materials else self.material
            yield slice(index * size, (index + 1) * size), material


def _random_vertices(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions uniform in [-5, 5]^3 and unit normals, float32, without float64 temporaries."""
    rng = np.random.default_rng(seed)
    positions = rng.random((count, 3), dtype=np.float32)
    positions *= 10.0
    positions -= 5.0
    normals = rng.standard_normal((count, 3), dtype=np.float32)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return positions, normals


def spotlights(count: int, seed: int = 1) -> list:
    """Positional spotlights around the cloud, aimed at it (attenuation 1, 0.05, 0.01; 45 deg; exponent 2)."""
    rng = np.random.default_rng(seed)
    lights = []
    for _ in range(count):
        position = rng.uniform(-8.0, 8.0, 3)
        aim = -position + rng.normal(scale=1.0, size=3)
        lights.append(
            wl.Light(
                position=tuple(float(c) for c in position) + (1.0,),
                ambient=(0.05, 0.05, 0.05, 1.0),
                diffuse=tuple(float(c) for c in rng.uniform(0.5, 1.0, 3)) + (1.0,),
                specular=(1.0, 1.0, 1.0, 1.0),
                spot_direction=tuple(float(c) for c in aim),
                spot_exponent=2.0,
                spot_cutoff=45.0,
                attenuation=(1.0, 0.05, 0.01),
            )
        )
    return lights


MATERIAL = wl.Material(
    ambient=(0.2, 0.2, 0.2, 1.0), diffuse=(0.8, 0.8, 0.8, 1.0), specular=(0.5, 0.5, 0.5, 1.0), shininess=32.0
)
MODEL = wl.LightModel(local_viewer=True)


def build_workloads(quick: bool, large: bool) -> list[Workload]:
    """The issue's workloads; ``quick`` shrinks every size for a smoke test."""
    main_count = 20_000 if quick else 1_000_000
    workloads = []
    positions, normals = _random_vertices(main_count, seed=0)
    workloads.append(Workload(f"{main_count:,} vertices x 8 spotlights (main)", positions, normals, spotlights(8), MATERIAL, MODEL))
    distant = wl.Light(position=(0.3, 0.5, 1.0, 0.0), ambient=(0.05, 0.05, 0.05, 1.0))
    workloads.append(Workload(f"{main_count:,} vertices x 1 distant light", positions, normals, [distant], MATERIAL, MODEL))
    # 64 lights on a quarter of the vertices: the numpy reference would take 30 s a round on 1M.
    many_count = main_count // 4
    workloads.append(Workload(f"{many_count:,} vertices x 64 spotlights", positions[:many_count], normals[:many_count],
                              spotlights(64, seed=2), MATERIAL, MODEL))
    fp64_count = 4_000 if quick else 200_000
    workloads.append(Workload(f"{FP64_WORKLOAD}{fp64_count:,} vertices x 8 spotlights", positions[:fp64_count],
                              normals[:fp64_count], spotlights(8), MATERIAL, MODEL))
    small_positions, small_normals = _random_vertices(100, seed=3)
    workloads.append(
        Workload("100 vertices x 1 spotlight (per call)", small_positions, small_normals, spotlights(1), MATERIAL, MODEL,
                 calls_per_sample=20 if quick else 200)
    )
    meshes, per_mesh = (20, 1000) if quick else (1000, 1000)
    scene_positions, scene_normals = _random_vertices(meshes * per_mesh, seed=4)
    rng = np.random.default_rng(5)
    materials = [MATERIAL.replace(diffuse=tuple(float(c) for c in rng.uniform(0.2, 0.9, 3)) + (1.0,)) for _ in range(meshes)]
    workloads.append(
        Workload(f"{meshes} meshes x {per_mesh} vertices x 8 spotlights", scene_positions, scene_normals, spotlights(8),
                 MATERIAL, MODEL, meshes=meshes, mesh_materials=materials)
    )
    if large:
        big_count = 200_000 if quick else 10_000_000
        big_positions, big_normals = _random_vertices(big_count, seed=6)
        workloads.append(Workload(f"{big_count:,} vertices x 4 spotlights", big_positions, big_normals, spotlights(4, seed=7), MATERIAL, MODEL))
    return workloads


# ---------------------------------------------------------------------------------------------
# Implementations


class Peer:
    """One implementation. ``run`` returns (N, 3 or 4) float colours of the whole workload."""

    name = "?"
    threads = 1

    def available(self) -> tuple[bool, str]:
        return True, ""

    def supports(self, workload: Workload) -> tuple[bool, str]:
        return True, ""

    def prepare(self, workload: Workload) -> None:
        """Untimed set-up: compile kernels or shaders for this workload."""
        self.run(workload)

    def output(self, workload: Workload) -> np.ndarray | None:
        """The colours of one run, for the error column (None: nothing comes back)."""
        return self.run(workload)

    def run(self, workload: Workload) -> np.ndarray:
        if workload.meshes == 1:  # no copy into a shared output
            return self.shade(workload.positions, workload.normals, workload.lights, workload.material, workload.model)
        output = np.empty((workload.vertices, 4), dtype=np.float32)
        for part, material in workload.mesh_slices():
            output[part] = self.shade(workload.positions[part], workload.normals[part], workload.lights, material, workload.model)
        return output

    def shade(self, positions, normals, lights, material, model) -> np.ndarray:
        raise NotImplementedError


class WarpLight(Peer):
    name = "warp-light (wl.shade, fp32)"
    threads = os.cpu_count() or 1

    def shade(self, positions, normals, lights, material, model):
        return wl.shade(positions, normals, lights, material, model, precision="fp32")


class WarpLightFp64(Peer):
    """fp64 beside fp32, on the workloads where the issue compares them (the main one, 200k)."""

    name = "warp-light (wl.shade, fp64)"
    threads = os.cpu_count() or 1

    def supports(self, workload):
        return ("(main)" in workload.name or workload.name.startswith(FP64_WORKLOAD),
                "fp64 beside fp32 on the 8-spotlight workloads only")

    def shade(self, positions, normals, lights, material, model):
        return wl.shade(positions, normals, lights, material, model, precision="fp64")


class WarpLightOneCall(Peer):
    """The scene as one call: concatenated arrays, materials selected per vertex."""

    name = "warp-light, one call with material_index"
    threads = os.cpu_count() or 1

    def supports(self, workload):
        return (workload.meshes > 1, "only for the many-meshes scene")

    def prepare(self, workload):
        size = workload.vertices // workload.meshes
        self._index = np.repeat(np.arange(workload.meshes), size)
        self.run(workload)

    def run(self, workload):
        return wl.shade(workload.positions, workload.normals, workload.lights, workload.mesh_materials, workload.model,
                        material_index=self._index, precision="fp32")


class NumpyReference(Peer):
    name = "numpy float32 (shade_reference)"

    def shade(self, positions, normals, lights, material, model):
        return wl.shade_reference(positions, normals, lights, material, model, dtype=np.float32).color


class Numba(Peer):
    """A direct numba transcription of the equation, parallel over vertices, fastmath."""

    name = "numba parallel fastmath"
    threads = min(2, os.cpu_count() or 1)

    def available(self):
        try:
            import numba  # noqa: F401
        except ImportError as error:
            return False, f"numba not importable: {error}"
        return True, ""

    def prepare(self, workload):
        import numba

        numba.set_num_threads(self.threads)
        self._kernel = _numba_kernel()
        self.run(workload)

    def shade(self, positions, normals, lights, material, model):
        constants = _light_table(lights, material, model)
        output = np.empty((positions.shape[0], 4), dtype=np.float32)
        self._kernel(positions, normals, output, *constants)
        return output


def _light_table(lights, material, model):
    """Per-light host-side constants, float32: products, unit spot axes, cos cutoffs."""
    f32 = np.float32
    point = np.array([light.point for light in lights], dtype=f32).reshape(-1, 3)
    directional = np.array([light.is_directional for light in lights], dtype=np.bool_)
    point[directional] /= np.linalg.norm(point[directional], axis=1, keepdims=True)
    products = np.array(
        [[np.multiply(light.ambient, material.ambient)[:3], np.multiply(light.diffuse, material.diffuse)[:3],
          np.multiply(light.specular, material.specular)[:3]] for light in lights], dtype=f32).reshape(-1, 3, 3)
    axis = np.array([light.spot_direction for light in lights], dtype=f32).reshape(-1, 3)
    axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), f32(1e-30))
    spot = np.array([[light.is_spot, light.spot_cos_cutoff, light.spot_exponent] for light in lights], dtype=f32).reshape(-1, 3)
    attenuation = np.array([light.attenuation for light in lights], dtype=f32).reshape(-1, 3)
    base = (np.asarray(material.emission[:3]) + np.multiply(material.ambient, model.ambient)[:3]).astype(f32)
    return (point, directional, products, axis, spot, attenuation, base, f32(material.shininess),
            f32(material.diffuse[3]), bool(model.local_viewer))


_NUMBA_KERNEL = None


def _numba_kernel():
    global _NUMBA_KERNEL
    if _NUMBA_KERNEL is not None:
        return _NUMBA_KERNEL
    import numba

    @numba.njit(parallel=True, fastmath=True, cache=False)
    def shade_kernel(positions, normals, output, point, directional, products, axis, spot, attenuation, base,
                     shininess, alpha, local_viewer):
        for vertex in numba.prange(positions.shape[0]):
            px, py, pz = positions[vertex, 0], positions[vertex, 1], positions[vertex, 2]
            nx, ny, nz = normals[vertex, 0], normals[vertex, 1], normals[vertex, 2]
            inverse = 1.0 / np.sqrt(max(nx * nx + ny * ny + nz * nz, np.float32(1e-38)))
            nx, ny, nz = nx * inverse, ny * inverse, nz * inverse
            if local_viewer:
                inverse = 1.0 / np.sqrt(max(px * px + py * py + pz * pz, np.float32(1e-38)))
                ex, ey, ez = -px * inverse, -py * inverse, -pz * inverse
            else:
                ex, ey, ez = np.float32(0.0), np.float32(0.0), np.float32(1.0)
            red, green, blue = base[0], base[1], base[2]
            for light in range(point.shape[0]):
                if directional[light]:
                    lx, ly, lz = point[light, 0], point[light, 1], point[light, 2]
                    scale = np.float32(1.0)
                else:
                    lx, ly, lz = point[light, 0] - px, point[light, 1] - py, point[light, 2] - pz
                    distance_squared = lx * lx + ly * ly + lz * lz
                    distance = np.sqrt(distance_squared)
                    inverse = 1.0 / max(distance, np.float32(1e-30))
                    lx, ly, lz = lx * inverse, ly * inverse, lz * inverse
                    scale = 1.0 / (attenuation[light, 0] + attenuation[light, 1] * distance
                                   + attenuation[light, 2] * distance_squared)
                if spot[light, 0] > 0.0:
                    spot_dot = max(-(lx * axis[light, 0] + ly * axis[light, 1] + lz * axis[light, 2]), np.float32(0.0))
                    scale *= spot_dot ** spot[light, 2] if spot_dot >= spot[light, 1] else np.float32(0.0)
                n_dot_l = max(nx * lx + ny * ly + nz * lz, np.float32(0.0))
                hx, hy, hz = lx + ex, ly + ey, lz + ez
                inverse = 1.0 / np.sqrt(max(hx * hx + hy * hy + hz * hz, np.float32(1e-38)))
                n_dot_h = max((nx * hx + ny * hy + nz * hz) * inverse, np.float32(0.0))
                specular = n_dot_h ** shininess if n_dot_l > 0.0 else np.float32(0.0)
                red += scale * (products[light, 0, 0] + n_dot_l * products[light, 1, 0] + specular * products[light, 2, 0])
                green += scale * (products[light, 0, 1] + n_dot_l * products[light, 1, 1] + specular * products[light, 2, 1])
                blue += scale * (products[light, 0, 2] + n_dot_l * products[light, 1, 2] + specular * products[light, 2, 2])
            output[vertex, 0] = min(max(red, np.float32(0.0)), np.float32(1.0))
            output[vertex, 1] = min(max(green, np.float32(0.0)), np.float32(1.0))
            output[vertex, 2] = min(max(blue, np.float32(0.0)), np.float32(1.0))
            output[vertex, 3] = alpha

    _NUMBA_KERNEL = shade_kernel
    return shade_kernel


# --- Mesa ------------------------------------------------------------------------------------


def _mesa():
    """tools.support.mesa_oracle, or raise with the reason it is unavailable."""
    from tools.support import mesa_oracle

    ok, detail = mesa_oracle.mesa_available()
    if not ok:
        raise RuntimeError(detail)
    return mesa_oracle


def _mesa_available() -> tuple[bool, str]:
    try:
        _mesa()
    except Exception as error:
        return False, f"Mesa/OSMesa unavailable: {type(error).__name__}: {error}"
    return True, ""


def _glsl_source(lights, model) -> str:
    """A vertex shader of the equation that reads GL's fixed-function state.

    Like Mesa's ffvertex_prog, the code is generated per configuration: the light count and
    each light's kind (directional or positional, spot or not, attenuated or not) are baked
    in and the loop is unrolled; the parameter values come from gl_LightSource[i] and the
    pre-multiplied gl_FrontLightProduct[i]. pow(0, 0) is not guarded (GLSL leaves it
    undefined): the workloads' exponents are positive.
    """
    lines = [
        "#version 130",
        "in vec3 position;",
        "in vec3 normal;",
        "out vec4 lit_color;",
        "void main() {",
        "    vec3 n = normalize(normal);",
        "    vec3 to_eye = " + ("normalize(-position);" if model.local_viewer else "vec3(0.0, 0.0, 1.0);"),
        "    vec3 color = gl_FrontLightModelProduct.sceneColor.rgb;",
        "    vec3 l; float att; float d2; float d; float n_dot_l; float spec; float spot_dot;",
    ]
    for i, light in enumerate(lights):
        source = f"gl_LightSource[{i}]"
        if light.is_directional:
            lines.append(f"    l = normalize({source}.position.xyz); att = 1.0;")
        else:
            lines.append(f"    l = {source}.position.xyz / {source}.position.w - position; d2 = dot(l, l); d = sqrt(d2); l /= d;")
            if light.has_attenuation:
                lines.append(f"    att = 1.0 / ({source}.constantAttenuation + {source}.linearAttenuation * d"
                             f" + {source}.quadraticAttenuation * d2);")
            else:
                lines.append("    att = 1.0;")
        if light.is_spot:
            lines.append(f"    spot_dot = max(dot(-l, normalize({source}.spotDirection)), 0.0);")
            lines.append(f"    att *= spot_dot >= {source}.spotCosCutoff ? pow(spot_dot, {source}.spotExponent) : 0.0;")
        lines.append("    n_dot_l = max(dot(n, l), 0.0);")
        lines.append("    spec = n_dot_l > 0.0 ? pow(max(dot(n, normalize(l + to_eye)), 0.0), gl_FrontMaterial.shininess) : 0.0;")
        lines.append(f"    color += att * (gl_FrontLightProduct[{i}].ambient.rgb + n_dot_l * gl_FrontLightProduct[{i}].diffuse.rgb"
                     f" + spec * gl_FrontLightProduct[{i}].specular.rgb);")
    lines += [
        "    lit_color = vec4(clamp(color, 0.0, 1.0), gl_FrontMaterial.diffuse.a);",
        "    gl_Position = vec4(0.0, 0.0, 0.0, 1.0);",
        "}",
    ]
    return "\n".join(lines)


class _GlslContext:
    """One OSMesa context with the shader program and buffers of one workload."""

    def __init__(self, workload: Workload):
        mesa = _mesa()  # first: it imports OpenGL for OSMesa
        from OpenGL import GL

        self.GL = GL
        self.context = mesa.MesaContext()
        self.context.make_current()
        shader = GL.glCreateShader(GL.GL_VERTEX_SHADER)
        GL.glShaderSource(shader, _glsl_source(workload.lights, workload.model))
        GL.glCompileShader(shader)
        if not GL.glGetShaderiv(shader, GL.GL_COMPILE_STATUS):
            raise RuntimeError(f"GLSL compile failed: {GL.glGetShaderInfoLog(shader)}")
        self.program = GL.glCreateProgram()
        GL.glAttachShader(self.program, shader)
        names = (ctypes.c_char_p * 1)(b"lit_color")
        GL.glTransformFeedbackVaryings(self.program, 1, ctypes.cast(names, ctypes.POINTER(ctypes.POINTER(GL.GLchar))),
                                       GL.GL_INTERLEAVED_ATTRIBS)
        GL.glBindAttribLocation(self.program, 0, "position")
        GL.glBindAttribLocation(self.program, 1, "normal")
        GL.glLinkProgram(self.program)
        if not GL.glGetProgramiv(self.program, GL.GL_LINK_STATUS):
            raise RuntimeError(f"GLSL link failed: {GL.glGetProgramInfoLog(self.program)}")
        GL.glMatrixMode(GL.GL_MODELVIEW)
        GL.glLoadIdentity()
        mesa.set_lights(workload.lights)  # modelview identity: positions stay in eye space
        mesa.set_light_model(workload.model, two_side=False)
        mesa.set_material(GL.GL_FRONT_AND_BACK, workload.material)
        self.vertex_array = GL.glGenVertexArrays(1)
        self.buffers = GL.glGenBuffers(3)
        self.capacity = 0  # vertices the buffers hold
        self.mesa = mesa

    def shade(self, workload: Workload, part: slice, output: np.ndarray) -> None:
        """Upload the part's vertices, draw it mesh by mesh with transform feedback, read back."""
        self.upload(workload, part)
        self.draw(workload, part)
        self.read_back(part, output)

    def upload(self, workload: Workload, part: slice) -> None:
        """Copy the part's vertices into the context's buffers (allocated once, grown as needed)."""
        GL = self.GL
        self.context.make_current()
        positions = workload.positions[part]
        normals = workload.normals[part]
        count = positions.shape[0]
        GL.glUseProgram(self.program)
        GL.glBindVertexArray(self.vertex_array)
        if count > self.capacity:
            # Buffers are allocated once (reallocating 10+ MB per call costs page faults that
            # serialize threads); each call then copies its vertices in and its colours out.
            for location, buffer in enumerate(self.buffers[:2]):
                GL.glBindBuffer(GL.GL_ARRAY_BUFFER, buffer)
                GL.glBufferData(GL.GL_ARRAY_BUFFER, count * 12, None, GL.GL_STREAM_DRAW)
                GL.glVertexAttribPointer(location, 3, GL.GL_FLOAT, False, 0, ctypes.c_void_p(0))
                GL.glEnableVertexAttribArray(location)
            GL.glBindBuffer(GL.GL_TRANSFORM_FEEDBACK_BUFFER, self.buffers[2])
            GL.glBufferData(GL.GL_TRANSFORM_FEEDBACK_BUFFER, count * 16, None, GL.GL_STREAM_READ)
            self.capacity = count
        for buffer, array in zip(self.buffers[:2], (positions, normals)):
            GL.glBindBuffer(GL.GL_ARRAY_BUFFER, buffer)
            GL.glBufferSubData(GL.GL_ARRAY_BUFFER, 0, array.nbytes, array.ctypes.data_as(ctypes.c_void_p))

    def draw(self, workload: Workload, part: slice, finish: bool = False) -> None:
        """Light the uploaded part mesh by mesh, capturing the colours in the feedback buffer;
        ``finish``: wait until llvmpipe has run every draw (glFinish)."""
        GL = self.GL
        self.context.make_current()
        GL.glUseProgram(self.program)
        GL.glBindVertexArray(self.vertex_array)
        start = part.start or 0
        count = (part.stop or workload.vertices) - start
        GL.glEnable(GL.GL_RASTERIZER_DISCARD)
        for mesh_part, material in workload.mesh_slices():
            first, last = max(mesh_part.start, start), min(mesh_part.stop, start + count)
            if first >= last:
                continue
            if workload.meshes > 1:
                self.mesa.set_material(GL.GL_FRONT_AND_BACK, material)
            for chunk in range(first, last, MESA_DRAW_CHUNK):
                size = min(MESA_DRAW_CHUNK, last - chunk)
                GL.glBindBufferRange(GL.GL_TRANSFORM_FEEDBACK_BUFFER, 0, self.buffers[2], (chunk - start) * 16, size * 16)
                GL.glBeginTransformFeedback(GL.GL_POINTS)
                GL.glDrawArrays(GL.GL_POINTS, chunk - start, size)
                GL.glEndTransformFeedback()
        GL.glDisable(GL.GL_RASTERIZER_DISCARD)
        if finish:
            GL.glFinish()

    def read_back(self, part: slice, output: np.ndarray) -> None:
        """Copy the part's captured colours into ``output[part]``."""
        GL = self.GL
        GL.glBindBuffer(GL.GL_TRANSFORM_FEEDBACK_BUFFER, self.buffers[2])
        count = output[part].shape[0]
        GL.glGetBufferSubData(GL.GL_TRANSFORM_FEEDBACK_BUFFER, 0, count * 16, output[part].ctypes.data_as(ctypes.c_void_p))


class MesaGlsl(Peer):
    """llvmpipe running a generated GLSL shader on the fixed-function state, transform feedback."""

    def __init__(self, contexts: int = 1):
        self.contexts = contexts
        self.threads = contexts
        self.name = f"Mesa llvmpipe, GLSL + transform feedback, {contexts} context{'s' if contexts > 1 else ''}"
        self._prepared = {}

    def available(self):
        return _mesa_available()

    def supports(self, workload):
        return (len(workload.lights) <= 8, "GL has 8 lights")

    def prepare(self, workload):
        # One thread per context for the whole run: an OSMesa context is bound to one thread.
        self._workers = [_ContextThread(lambda: _GlslContext(workload)) for _ in range(self.contexts)]
        self.run(workload)

    def run(self, workload):
        output = np.empty((workload.vertices, 4), dtype=np.float32)
        # Split on mesh boundaries, so that each context draws whole meshes.
        per_mesh = workload.vertices // workload.meshes
        bounds = np.linspace(0, workload.meshes, self.contexts + 1).round().astype(int) * per_mesh
        parts = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        jobs = [worker.submit(lambda state, part=part: state.shade(workload, part, output)) for worker, part in zip(self._workers, parts)]
        for job in jobs:
            job.result()
        return output

    def close(self):
        for worker in getattr(self, "_workers", []):
            worker.stop()
        self._workers = []


class MesaGlslResident(MesaGlsl):
    """MesaGlsl with the vertices uploaded once, when prepared, and only the draws timed:
    no upload, no readback (glFinish waits for the draws). Mesa's lighting arithmetic, the
    anchor for the engine's throughput; the caller-pays rows above add the copies."""

    def __init__(self, contexts: int = 1):
        super().__init__(contexts)
        self.name = f"Mesa llvmpipe, GLSL + transform feedback, resident buffers, {contexts} context{'s' if contexts > 1 else ''} (draw only)"

    def prepare(self, workload):
        self._workers = [_ContextThread(lambda: _GlslContext(workload)) for _ in range(self.contexts)]
        self._parts = self._split(workload)
        jobs = [worker.submit(lambda state, part=part: state.upload(workload, part)) for worker, part in zip(self._workers, self._parts)]
        for job in jobs:
            job.result()
        self.run(workload)

    def _split(self, workload):
        per_mesh = workload.vertices // workload.meshes
        bounds = np.linspace(0, workload.meshes, self.contexts + 1).round().astype(int) * per_mesh
        return [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]

    def run(self, workload):
        jobs = [worker.submit(lambda state, part=part: state.draw(workload, part, finish=True))
                for worker, part in zip(self._workers, self._parts)]
        for job in jobs:
            job.result()
        return None  # the colours stay in GL: output() reads them for the error column

    def output(self, workload):
        colours = np.empty((workload.vertices, 4), dtype=np.float32)
        self.run(workload)
        jobs = [worker.submit(lambda state, part=part: state.read_back(part, colours)) for worker, part in zip(self._workers, self._parts)]
        for job in jobs:
            job.result()
        return colours


class _ContextThread:
    """A thread that owns one GL context and runs submitted functions on it."""

    def __init__(self, make_state: Callable):
        import concurrent.futures
        import queue

        self._queue: queue.Queue = queue.Queue()
        self._futures = concurrent.futures
        ready = concurrent.futures.Future()

        def loop():
            try:
                state = make_state()
            except BaseException as error:
                ready.set_exception(error)
                return
            ready.set_result(True)
            while True:
                item = self._queue.get()
                if item is None:
                    return
                function, future = item
                try:
                    future.set_result(function(state))
                except BaseException as error:
                    future.set_exception(error)

        self._thread = threading.Thread(target=loop, daemon=True)
        self._thread.start()
        ready.result()

    def submit(self, function):
        future = self._futures.Future()
        self._queue.put((function, future))
        return future

    def stop(self):
        self._queue.put(None)
        self._thread.join()


class MesaFixedFunctionFeedback(Peer):
    """GL's own fixed-function lighting, colours read back in feedback mode (mesa_oracle)."""

    name = "Mesa llvmpipe, fixed-function + feedback mode"

    def available(self):
        return _mesa_available()

    def supports(self, workload):
        return (len(workload.lights) <= 8, "GL has 8 lights")

    def shade(self, positions, normals, lights, material, model):
        return _mesa().mesa_shade(positions, normals, lights, material, model).astype(np.float32)


class MesaFixedFunctionDiscard(Peer):
    """Fixed-function lighting with nothing captured: a compute-only bound, not a usable peer."""

    def __init__(self, contexts: int = 1):
        self.contexts = contexts
        self.threads = contexts
        self.name = f"Mesa llvmpipe, fixed-function, nothing captured, {contexts} context{'s' if contexts > 1 else ''}"

    def available(self):
        return _mesa_available()

    def supports(self, workload):
        return (len(workload.lights) <= 8, "GL has 8 lights")

    def prepare(self, workload):
        def make_state():
            mesa = _mesa()  # first: it imports OpenGL for OSMesa
            from OpenGL import GL

            context = mesa.MesaContext()  # bound to this worker thread from now on
            GL.glEnable(GL.GL_LIGHTING)
            GL.glEnable(GL.GL_NORMALIZE)
            GL.glMatrixMode(GL.GL_MODELVIEW)
            GL.glLoadIdentity()
            mesa.set_lights(workload.lights)
            mesa.set_light_model(workload.model, two_side=False)
            mesa.set_material(GL.GL_FRONT_AND_BACK, workload.material)
            return mesa, context

        self._workers = [_ContextThread(make_state) for _ in range(self.contexts)]
        self.run(workload)

    def run(self, workload):
        bounds = np.linspace(0, workload.vertices, self.contexts + 1).round().astype(int)
        jobs = [worker.submit(lambda state, a=int(a), b=int(b): self._draw(state, workload, a, b))
                for worker, a, b in zip(self._workers, bounds[:-1], bounds[1:])]
        for job in jobs:
            job.result()
        return None  # nothing comes back

    @staticmethod
    def _draw(state, workload, first, last):
        from OpenGL import GL

        mesa, context = state
        context.make_current()
        kept = mesa.bind_arrays(workload.positions[first:last], workload.normals[first:last], None)
        # Rasterizer discard: the lighting still runs (its time grows with the light count),
        # but no fragment is drawn and nothing is read back.
        GL.glEnable(GL.GL_RASTERIZER_DISCARD)
        for part, material in workload.mesh_slices():
            a, b = max(part.start, first), min(part.stop, last)
            if a < b:
                if workload.meshes > 1:
                    mesa.set_material(GL.GL_FRONT_AND_BACK, material)
                for chunk in range(a, b, MESA_DRAW_CHUNK):
                    GL.glDrawArrays(GL.GL_POINTS, chunk - first, min(MESA_DRAW_CHUNK, b - chunk))
        GL.glDisable(GL.GL_RASTERIZER_DISCARD)
        GL.glFinish()
        del kept  # GL has read the arrays

    def close(self):
        for worker in getattr(self, "_workers", []):
            worker.stop()
        self._workers = []


def all_peers() -> list[Peer]:
    return [
        WarpLight(),
        WarpLightFp64(),
        WarpLightOneCall(),
        NumpyReference(),
        Numba(),
        MesaGlsl(contexts=1),
        MesaGlsl(contexts=2),
        MesaGlslResident(contexts=1),
        MesaGlslResident(contexts=2),
        MesaFixedFunctionFeedback(),
        MesaFixedFunctionDiscard(contexts=1),
        MesaFixedFunctionDiscard(contexts=2),
    ]


# ---------------------------------------------------------------------------------------------
# Measuring


@dataclass
class Result:
    workload: str
    peer: str
    threads: int
    status: str = "ok"  # or why it did not run
    times: list = field(default_factory=list)
    vertex_lights: int = 0
    vertices: int = 0
    calls_per_sample: int = 1
    max_error: float | None = None
    peak_rss_mib: float | None = None
    extra_rss_mib: float | None = None

    @property
    def seconds_min(self) -> float:
        return min(self.times) / self.calls_per_sample

    @property
    def seconds_median(self) -> float:
        return statistics.median(self.times) / self.calls_per_sample

    @property
    def throughput(self) -> float:
        return self.vertex_lights / self.seconds_min


def _max_error(workload: Workload, colors: np.ndarray | None) -> float | None:
    if colors is None:
        return None
    sample = slice(0, min(workload.vertices, ERROR_SAMPLE))
    reference = np.empty((sample.stop, 4))
    for part, material in workload.mesh_slices():
        if part.start >= sample.stop:
            break
        part = slice(part.start, min(part.stop, sample.stop))
        reference[part] = wl.shade_reference(workload.positions[part], workload.normals[part], workload.lights,
                                             material, workload.model).color
    return float(np.abs(np.asarray(colors[sample], dtype=np.float64) - reference).max())


def run_benchmark(workloads: list[Workload], peers: list[Peer], rounds: int, log=print) -> list[Result]:
    results = []
    for workload in workloads:
        log(f"workload: {workload.name}")
        active = []
        for peer in peers:
            result = Result(workload.name, peer.name, peer.threads, vertex_lights=workload.vertex_lights,
                            vertices=workload.vertices, calls_per_sample=workload.calls_per_sample)
            ok, why = peer.available()
            if ok:
                ok, why = peer.supports(workload)
            if not ok:
                result.status = why
                results.append(result)
                continue
            try:
                peer.prepare(workload)
                result.max_error = _max_error(workload, peer.output(workload))
            except Exception as error:  # a peer that fails is reported, not fatal
                result.status = f"failed: {type(error).__name__}: {error}"
                results.append(result)
                continue
            active.append((peer, result))
            results.append(result)
        def calls(peer):
            for _ in range(workload.calls_per_sample):
                peer.run(workload)

        def report(round_number, rounds, samples):
            log(f"  round {round_number}/{rounds}: " + " | ".join(f"{name}: {times[-1]:.3g} s" for name, times in samples.items()))

        if active:
            runs = {result.peer: (lambda peer=peer: calls(peer)) for peer, result in active}
            samples = bench.interleaved_rounds(runs, rounds, order="alternate", progress=report)
            for _, result in active:
                result.times = samples[result.peer]
        for peer, _ in active:
            if hasattr(peer, "close"):
                peer.close()
    return results


def memory_child(peer_name: str, workload_index: int, quick: bool, large: bool) -> dict:
    """In a fresh process: the resident-set peak during one call (after an untimed warm-up).

    The high-water mark is reset just before the call (/proc/self/clear_refs), so that
    imports and the workload's construction do not count; ``peak`` is then the peak resident
    set during the call (libraries, inputs and all), ``extra`` its growth over the resident
    set before the call.
    """
    workload = build_workloads(quick, large)[workload_index]
    peer = next(p for p in all_peers() if p.name == peer_name)
    peer.prepare(workload)  # compiles, creates contexts and buffers, runs once
    base_kib = bench.status_kib("VmRSS")
    if not bench.reset_peak_rss():
        raise RuntimeError("cannot reset the peak RSS (/proc/self/clear_refs)")
    peer.run(workload)
    peak_kib = bench.status_kib("VmHWM")
    return {"peak_rss_mib": peak_kib / 1024, "extra_rss_mib": max(0, peak_kib - base_kib) / 1024}


def measure_memory(results: list[Result], workloads: list[Workload], which: set[int], quick: bool, large: bool, log=print):
    for index, workload in enumerate(workloads):
        if index not in which:
            continue
        for result in results:
            if result.workload != workload.name or result.status != "ok":
                continue
            command = [sys.executable, __file__, "--memory-child", result.peer, str(index)]
            command += ["--quick"] if quick else []
            command += ["--large"] if large else []
            completed = subprocess.run(command, capture_output=True, text=True)
            if completed.returncode != 0:
                log(f"  memory of {result.peer}: child failed: {completed.stderr.strip().splitlines()[-1:]}")
                continue
            numbers = json.loads(completed.stdout.strip().splitlines()[-1])
            result.peak_rss_mib = numbers["peak_rss_mib"]
            result.extra_rss_mib = numbers["extra_rss_mib"]
            log(f"  memory of {result.peer}: peak {result.peak_rss_mib:.0f} MiB, call {result.extra_rss_mib:.0f} MiB")


# ---------------------------------------------------------------------------------------------
# Report


def machine_description() -> dict:
    """The benchmark kit's description, with the Mesa version (or "unavailable")."""
    ok, _ = _mesa_available()
    mesa = _mesa().mesa_version() if ok else "unavailable"
    return bench.machine_description(("numpy", "warp", "numba", "OpenGL")) | {"mesa": mesa}


def _format_seconds(seconds: float) -> str:
    return f"{seconds * 1e6:.0f} µs" if seconds < 1e-3 else f"{seconds:.4f} s" if seconds < 1 else f"{seconds:.2f} s"


def write_report(results: list[Result], machine: dict, rounds: int, path: Path, cold: list[dict] | None = None) -> None:
    lines = [
        "# Performance: warp-light against its CPU peers",
        "",
        "Written by `" + " ".join(["python tools/bench_peers.py", machine.get("arguments", "")]).strip() + "` (do not edit by hand).",
        "",
        f"- Machine: {machine['cpu']}, {machine['cores']} cores {machine['simd']}; shared and noisy, so compare ratios.",
        f"- Date: {machine['date']}. Rounds: {rounds}, every implementation once per round, interleaved."
        f" Load average at the start: {machine['load_average_start'][0]}, at the end: {machine['load_average'][0]}"
        f" (other work on the {machine['cores']} cores slows every row, two-thread rows most).",
        "- Versions: " + ", ".join(([f"Python {machine['python']}"] if "python" in machine else [])  # (older JSON: in versions)
                                   + [f"{k} {v}" for k, v in machine["versions"].items()]) + f"; Mesa: {machine['mesa']}.",
        "- Throughput = vertex-lights / minimum time. `x warp-light` = this row's minimum time / warp-light's"
        " (above 1: slower than warp-light).",
        f"- Max error: max abs difference per channel from the float64 reference on the first {ERROR_SAMPLE:,} vertices.",
        "- Peak memory: in a fresh process that builds the workload and runs the implementation once (compiling,"
        " creating contexts), the resident-set high-water mark is reset (/proc/self/clear_refs) and one more call"
        " made: `peak` is VmHWM during that call (libraries and inputs included), `call` its growth over the"
        " resident set before it. Mesa's rows allocate their GL buffers (copies of the inputs, room for the"
        " outputs) when prepared, so their `call` is 0: compare their `peak`.",
        "- Timings include everything a caller pays: Mesa's rows upload the vertices and read the colours back,"
        " except the `resident buffers` rows: the vertices were uploaded when prepared and the colours stay in"
        " GL, only the draws are timed (glFinish). They are Mesa's lighting arithmetic, the anchor for the"
        " engine's throughput; the caller-pays rows are what using Mesa as a library costs.",
        "  The `nothing captured` rows read nothing back: fixed-function lighting with rasterizer discard, not a usable peer.",
        "",
    ]
    lines += headline(results)
    by_workload: dict[str, list[Result]] = {}
    for result in results:
        by_workload.setdefault(result.workload, []).append(result)
    for workload, rows in by_workload.items():
        warp = next((r for r in rows if r.peer == WarpLight.name and r.status == "ok"), None)
        lines += [f"## {workload}", ""]
        if any(r.peak_rss_mib is not None for r in rows):
            vertices = rows[0].vertices
            array_mib = vertices * (3 + 3 + 4) * 4 / 2**20
            lines += [f"Input and output arrays (float32 positions and normals, (N, 4) float32 colours):"
                      f" {array_mib:.0f} MiB; `call` is the memory a call adds on top of them.", ""]
        lines += ["| implementation | threads | min | median | vertex-lights/s | x warp-light | max error | peak memory |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in rows:
            if r.status != "ok":
                lines.append(f"| {r.peer} | {r.threads} | – | – | – | – | – | {r.status} |")
                continue
            ratio = f"{r.seconds_min / warp.seconds_min:.2f}" if warp else "–"
            error = f"{r.max_error:.1e}" if r.max_error is not None else "–"
            memory = f"{r.peak_rss_mib:.0f} MiB (call {r.extra_rss_mib:.0f})" if r.peak_rss_mib is not None else "–"
            lines.append(f"| {r.peer} | {r.threads} | {_format_seconds(r.seconds_min)} | {_format_seconds(r.seconds_median)}"
                         f" | {r.throughput:.2e} | {ratio} | {error} | {memory} |")
        lines.append("")
    lines += cold_start_lines(cold or [])
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    records = [dict(r.__dict__, seconds_min=r.seconds_min if r.times else None,
                    seconds_median=r.seconds_median if r.times else None,
                    throughput=r.throughput if r.times else None) for r in results]
    path.with_suffix(".json").write_text(json.dumps({"machine": machine, "rounds": rounds, "results": records, "cold_start": cold or []},
                                                    indent=1))


def cold_start(scenes: list[Path], log=print) -> list[dict]:
    """Each sample scene's first ``warp-light shade`` on an empty kernel cache, then a second one.

    Every run is a fresh process (imports, Warp's initialization, the stage, compiling or
    loading kernels, writing the layer) with its own temporary Warp kernel cache
    (WARP_CACHE_PATH); ``kernels`` is the number of distinct kernels it needed (``warmup``).
    """
    import tempfile
    import time

    rows = []
    for scene in scenes:
        with tempfile.TemporaryDirectory(prefix="warp-light-cold-") as directory:
            environment = dict(os.environ, WARP_CACHE_PATH=str(Path(directory) / "cache"), PYTHONPATH=str(REPO))
            command = [sys.executable, "-m", "warp_light", "shade", str(scene), "-o", str(Path(directory) / "out.usda")]
            seconds = []
            # empty cache; then the cache the first run filled; then its kernels removed but Warp's
            # precompiled headers kept (warp_light.header_cache): a machine that compiled before
            for run in range(3):
                if run == 2:
                    for module in glob.glob(str(Path(directory) / "cache" / "**" / "wp_*"), recursive=True):
                        shutil.rmtree(module, ignore_errors=True)
                start = time.perf_counter()
                completed = subprocess.run(command, capture_output=True, text=True, env=environment)
                seconds.append(time.perf_counter() - start)
                if completed.returncode != 0:
                    raise RuntimeError(f"{scene.name}: {completed.stderr.strip().splitlines()[-1:]}")
            listed = subprocess.run([sys.executable, "-m", "warp_light", "warmup", str(scene)], capture_output=True, text=True,
                                    env=environment)
            kernels = sum(1 for line in listed.stdout.splitlines() if line.strip())
        rows.append({"scene": scene.name, "kernels": kernels, "first_seconds": seconds[0], "second_seconds": seconds[1],
                     "headers_kept_seconds": seconds[2]})
        log(f"  cold start {scene.name}: {kernels} kernel(s), first run {seconds[0]:.2f} s, second {seconds[1]:.2f} s, "
            f"new kernels with headers kept {seconds[2]:.2f} s")
    return rows


def cold_start_lines(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    lines = ["## First run of each sample scene on an empty kernel cache", "",
             "`warp-light shade SCENE` in a fresh process with an empty temporary Warp kernel cache (WARP_CACHE_PATH),"
             " then again with the cache it filled, then once more with its kernels removed but Warp's precompiled"
             " headers kept (`warp_light.header_cache`: what a scene's new kernels cost on a machine that compiled any"
             " warp-light kernel before; the headers are built once per machine and Warp version)."
             " `warp-light warmup SCENE` compiles the same kernels ahead of time.", "",
             "| scene | distinct kernels | first run (empty cache) | second run (cached) | compile per kernel, empty cache |"
             " new kernels, headers kept | compile per kernel, headers kept |", "|---|---:|---:|---:|---:|---:|---:|"]
    for row in rows:
        count = max(row["kernels"], 1)
        per_kernel = (row["first_seconds"] - row["second_seconds"]) / count
        kept = row.get("headers_kept_seconds")
        kept_cells = "– | –" if kept is None else f"{kept:.2f} s | {(kept - row['second_seconds']) / count:.2f} s"
        lines.append(f"| {row['scene']} | {row['kernels']} | {row['first_seconds']:.2f} s | {row['second_seconds']:.2f} s |"
                     f" {per_kernel:.2f} s | {kept_cells} |")
    return lines + [""]


def _ok(results: list[Result], workload_prefix: str, peer_prefix: str) -> list[Result]:
    return [r for r in results if r.workload.startswith(workload_prefix) and r.peer.startswith(peer_prefix) and r.status == "ok"]


def headline(results: list[Result]) -> list[str]:
    """The issue's comparisons in one list, each naming what it compares (medians)."""
    lines = ["## Headline (medians, this run)", ""]
    main = next((r.workload for r in results if "(main)" in r.workload), None)
    warp = _ok(results, main or "?", WarpLight.name)
    if warp:
        warp_time = warp[0].seconds_median
        for label, prefix in (("Mesa's arithmetic (resident buffers, draw only)", "Mesa llvmpipe, GLSL + transform feedback, resident"),
                              ("Mesa as a caller pays it (upload + readback)", "Mesa llvmpipe, GLSL + transform feedback, 1 context"),
                              ("Mesa as a caller pays it, 2 contexts", "Mesa llvmpipe, GLSL + transform feedback, 2 contexts")):
            rows = _ok(results, main, prefix)
            if rows:
                best = min(rows, key=lambda r: r.seconds_median)
                lines.append(f"- {main}: warp-light {warp[0].vertex_lights / warp_time:.2e} vertex-lights/s,"
                             f" {best.seconds_median / warp_time:.2f}x {label} ({best.peer}).")
    for workload in sorted({r.workload for r in results if r.workload == main or r.workload.startswith(FP64_WORKLOAD)}):
        fp32, fp64 = _ok(results, workload, WarpLight.name), _ok(results, workload, WarpLightFp64.name)
        if fp32 and fp64:
            lines.append(f"- {workload}: fp32 is {fp64[0].seconds_median / fp32[0].seconds_median:.2f}x fp64's throughput.")
    small = next((r.workload for r in results if "(per call)" in r.workload), None)
    if small:
        fp32 = _ok(results, small, WarpLight.name)
        numba = _ok(results, small, Numba.name)
        numpy = _ok(results, small, NumpyReference.name)
        if fp32:
            text = f"- {small}: warp-light {_format_seconds(fp32[0].seconds_median)} a call"
            for name, rows in (("numba", numba), ("numpy", numpy)):
                if rows:
                    text += (f", {name} {_format_seconds(rows[0].seconds_median)} (warp-light takes"
                             f" {fp32[0].seconds_median / rows[0].seconds_median:.2f}x its time)")
            lines.append(text + ".")
    return lines + [""] if len(lines) > 2 else []


# ---------------------------------------------------------------------------------------------
# Command line


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bench_peers", description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (a smoke test of seconds)")
    parser.add_argument("--large", action="store_true", help="add the 10M-vertex x 4-light workload (slow)")
    parser.add_argument("--rounds", type=int, default=None, help="interleaved rounds (default 5, quick 2)")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "performance.md", help="the Markdown report (JSON beside it)")
    parser.add_argument("--memory", choices=("main", "all", "none"), default="main",
                        help="peak memory in subprocesses: for the main (and 10M) workload, every workload, or none")
    parser.add_argument("--only", metavar="TEXT", action="append", default=[],
                        help="run only the implementations whose name contains TEXT (repeatable)")
    parser.add_argument("--cold-start", choices=("all", "one", "none"), default=None,
                        help="first-run times of the sample scenes on an empty kernel cache (default: all; quick: one)")
    parser.add_argument("--render", type=Path, metavar="JSON",
                        help="only rewrite the Markdown report (--out) from a JSON file an earlier run wrote")
    parser.add_argument("--memory-child", nargs=2, metavar=("PEER", "WORKLOAD"), help=argparse.SUPPRESS)
    return parser


def main(argv: list[str] | None = None) -> int:
    arguments = build_parser().parse_args(argv)
    if arguments.memory_child:
        peer, index = arguments.memory_child
        print(json.dumps(memory_child(peer, int(index), arguments.quick, arguments.large)))
        return 0
    if arguments.render:
        saved = json.loads(arguments.render.read_text())
        fields = set(Result.__dataclass_fields__)
        results = [Result(**{k: v for k, v in record.items() if k in fields}) for record in saved["results"]]
        write_report(results, saved["machine"], saved["rounds"], arguments.out, saved.get("cold_start"))
        print(f"wrote {arguments.out}")
        return 0
    rounds = arguments.rounds or (2 if arguments.quick else 5)
    if rounds < 1:
        print("bench_peers: --rounds must be >= 1", file=sys.stderr)
        return 2
    load_average_start = bench.load_average()
    workloads = build_workloads(arguments.quick, arguments.large)
    peers = [p for p in all_peers() if not arguments.only or any(text in p.name for text in arguments.only)]
    results = run_benchmark(workloads, peers, rounds, log=lambda message: print(message, flush=True))
    if arguments.memory != "none":
        which = set(range(len(workloads))) if arguments.memory == "all" else {0} | ({len(workloads) - 1} if arguments.large else set())
        measure_memory(results, workloads, which, arguments.quick, arguments.large)
    which_scenes = arguments.cold_start or ("one" if arguments.quick else "all")
    scenes = sorted((REPO / "scenes").glob("*.usda"))
    scenes = {"all": scenes, "one": scenes[:1], "none": []}[which_scenes]
    print(f"cold start: {len(scenes)} scene(s)", flush=True)
    cold = cold_start(scenes, log=lambda message: print(message, flush=True))
    command = " ".join(sys.argv[1:] if argv is None else argv)
    machine = machine_description() | {"load_average_start": load_average_start, "arguments": command}
    write_report(results, machine, rounds, arguments.out, cold)
    print(f"wrote {arguments.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
