"""Mesa's llvmpipe as an independent oracle of GL's fixed-function lighting.

It needs PyOpenGL and Mesa's off-screen library libOSMesa (Debian: ``libosmesa6``). Only tests
and tools import it, as ``tools.support.mesa_oracle``: it is not part of the installed package
(importing it sets ``PYOPENGL_PLATFORM``, which a library must not do to its users).

How a colour is obtained: an OSMesa context, an identity modelview (so eye coordinates are
the coordinates we pass, and light positions and spot directions, which GL transforms by the
modelview current when they are specified, stay as given), an orthographic projection that
keeps every vertex inside the clip volume (the projection is the only matrix we may change:
a local viewer sits at the origin of eye space, which only the modelview could move),
``GL_NORMALIZE`` and ``GL_LIGHTING`` on, the lights and material set from
``warp_light.Light`` / ``warp_light.Material`` /
``warp_light.LightModel``, and the vertices drawn in ``glRenderMode(GL_FEEDBACK)``
with ``GL_3D_COLOR``: GL then returns each vertex's lit, clamped colour as floats
(token, x, y, z, r, g, b, a per point) instead of rasterizing it. PyOpenGL 3.1's wrapper of
``glRenderMode`` fails, so the raw entry points of ``OpenGL.raw.GL.VERSION.GL_1_0`` are used.

Back colours (``back=True``): GL uses the back colour for back-facing *polygons* only; points
are always front-facing. So the back colour is read from tiny back-facing triangles (clockwise
in window space) with ``GL_LIGHT_MODEL_TWO_SIDE`` on, the first vertex of each at the vertex
to shade: this runs Mesa's own two-sided machinery (back material, negated normal, colour
selection). ``two_sided="negate"`` instead draws points with negated normals and the back
material as the front one, which section 2.14.1 makes equivalent (the back colour *is* the
front equation evaluated with the back material and -n); the tests check that Mesa agrees.

Separate specular: feedback returns one colour per vertex, and with
``GL_SEPARATE_SPECULAR_COLOR`` Mesa 22 (llvmpipe) returns the primary colour only (measured:
it matches c_pri to 1e-6 and misses the specular). :func:`mesa_shade_split` therefore gets the
secondary colour from a second Mesa pass (see there) and :func:`mesa_shade` returns GL's
colour sum of the two, like ``warp_light.shade``.

GL's limits apply: at most ``GL_MAX_LIGHTS`` (8) lights per call, spot cutoff in [0, 90] or
180, spot exponent and shininess in [0, 128]; the viewer must be GL's (origin / +Z). A request
outside them raises ValueError naming the parameter.
"""

from __future__ import annotations

import os
import threading
from typing import Sequence

os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
if os.environ["PYOPENGL_PLATFORM"] != "osmesa":  # OpenGL picks its platform once, at import
    raise ImportError(f"tools.support.mesa_oracle needs PYOPENGL_PLATFORM=osmesa, got {os.environ['PYOPENGL_PLATFORM']!r}")

import ctypes

import numpy as np
from OpenGL import GL, arrays, osmesa, platform

if "OSMesa" not in type(platform.PLATFORM).__name__:  # OpenGL was imported before, for another platform
    raise ImportError(f"tools.support.mesa_oracle needs PyOpenGL's OSMesa platform, got {type(platform.PLATFORM).__name__}")
from OpenGL.raw.GL.VERSION import GL_1_0 as gl_raw

from warp_light import Light, LightModel, Material, Shaded

__all__ = [
    "MAX_LIGHTS",
    "MesaContext",
    "MesaUnavailable",
    "bind_arrays",
    "current_context",
    "feedback_colors",
    "mesa_available",
    "mesa_shade",
    "mesa_shade_split",
    "mesa_version",
    "set_light_model",
    "set_lights",
    "set_material",
]

#: GL_MAX_LIGHTS of Mesa (and the minimum the spec allows).
MAX_LIGHTS = 8
#: Vertices per feedback batch: 8 floats each, so 4 MiB of feedback buffer.
BATCH_VERTICES = 131072
#: Floats per vertex in GL_3D_COLOR feedback: x, y, z, r, g, b, a.
_VERTEX_FLOATS = 7


class MesaUnavailable(RuntimeError):
    """OSMesa could not create or bind a context (libOSMesa missing or broken)."""


class MesaContext:
    """An OSMesa RGBA context with a tiny colour buffer, bound to the calling thread on use.

    Args:
        width, height: size in pixels of the (unused) colour buffer.
    """

    def __init__(self, width: int = 4, height: int = 4) -> None:
        self.width, self.height = width, height
        self._handle = osmesa.OSMesaCreateContextExt(osmesa.OSMESA_RGBA, 24, 0, 0, None)
        if not self._handle:
            raise MesaUnavailable("OSMesaCreateContextExt returned no context")
        self._buffer = arrays.GLubyteArray.zeros((height, width, 4))
        self.make_current()

    def make_current(self) -> None:
        """Bind this context to the calling thread."""
        if not osmesa.OSMesaMakeCurrent(self._handle, self._buffer, GL.GL_UNSIGNED_BYTE, self.width, self.height):
            raise MesaUnavailable("OSMesaMakeCurrent failed")

    def destroy(self) -> None:
        if self._handle:
            osmesa.OSMesaDestroyContext(self._handle)
            self._handle = None


_thread_contexts = threading.local()


def current_context() -> MesaContext:
    """This thread's default context (created on first use), bound to the thread."""
    context = getattr(_thread_contexts, "context", None)
    if context is None:
        context = MesaContext()
        _thread_contexts.context = context
    context.make_current()
    return context


def mesa_available() -> tuple[bool, str]:
    """Whether an OSMesa context can be made here, and if not, why (one line)."""
    try:
        current_context()
        return True, mesa_version()
    except Exception as error:  # any failure means: no oracle here
        return False, f"{type(error).__name__}: {error}"


def mesa_version() -> str:
    """GL_VERSION and GL_RENDERER of the current context, e.g. '4.5 (Compatibility Profile) Mesa 22.3.6 / llvmpipe'."""
    current_context()
    return f"{GL.glGetString(GL.GL_VERSION).decode()} / {GL.glGetString(GL.GL_RENDERER).decode()}"


# ---------------------------------------------------------------------------------------------
# GL state from the model objects


def _check_gl_ranges(lights: Sequence[Light], materials: Sequence[Material], model: LightModel) -> None:
    """Raise ValueError for anything GL's API cannot express (it would set GL_INVALID_VALUE)."""
    if len(lights) > MAX_LIGHTS:
        raise ValueError(f"lights: GL (Mesa) has {MAX_LIGHTS} lights, got {len(lights)}")
    for index, light in enumerate(lights):
        if not (0.0 <= light.spot_cutoff <= 90.0 or light.spot_cutoff == 180.0):
            raise ValueError(f"lights[{index}].spot_cutoff: GL accepts [0, 90] or 180, got {light.spot_cutoff}")
        if light.spot_exponent > 128.0:
            raise ValueError(f"lights[{index}].spot_exponent: GL accepts [0, 128], got {light.spot_exponent}")
    for material in materials:
        if material.shininess > 128.0:
            raise ValueError(f"material.shininess: GL accepts [0, 128], got {material.shininess}")
    if tuple(model.viewer_position) != (0.0, 0.0, 0.0) or tuple(model.viewer_direction) != (0.0, 0.0, 1.0):
        raise ValueError(
            f"model: GL's viewer is at the origin looking down -Z, got viewer_position {model.viewer_position}"
            f" and viewer_direction {model.viewer_direction}"
        )


def _floats(values) -> "ctypes.Array":
    return (GL.GLfloat * len(values))(*values)


def set_lights(lights: Sequence[Light]) -> None:
    """GL_LIGHTi from Light objects. Must run while the modelview is the identity."""
    for index in range(MAX_LIGHTS):
        gl_light = GL.GL_LIGHT0 + index
        if index >= len(lights):
            GL.glDisable(gl_light)
            continue
        light = lights[index]
        GL.glEnable(gl_light)
        GL.glLightfv(gl_light, GL.GL_AMBIENT, _floats(light.ambient))
        GL.glLightfv(gl_light, GL.GL_DIFFUSE, _floats(light.diffuse))
        GL.glLightfv(gl_light, GL.GL_SPECULAR, _floats(light.specular))
        GL.glLightfv(gl_light, GL.GL_POSITION, _floats(light.position))
        GL.glLightfv(gl_light, GL.GL_SPOT_DIRECTION, _floats(light.spot_direction))
        GL.glLightf(gl_light, GL.GL_SPOT_EXPONENT, light.spot_exponent)
        GL.glLightf(gl_light, GL.GL_SPOT_CUTOFF, light.spot_cutoff)
        k0, k1, k2 = light.attenuation
        GL.glLightf(gl_light, GL.GL_CONSTANT_ATTENUATION, k0)
        GL.glLightf(gl_light, GL.GL_LINEAR_ATTENUATION, k1)
        GL.glLightf(gl_light, GL.GL_QUADRATIC_ATTENUATION, k2)


def set_material(face: int, material: Material) -> None:
    GL.glMaterialfv(face, GL.GL_AMBIENT, _floats(material.ambient))
    GL.glMaterialfv(face, GL.GL_DIFFUSE, _floats(material.diffuse))
    GL.glMaterialfv(face, GL.GL_SPECULAR, _floats(material.specular))
    GL.glMaterialfv(face, GL.GL_EMISSION, _floats(material.emission))
    GL.glMaterialf(face, GL.GL_SHININESS, material.shininess)


def set_light_model(model: LightModel, two_side: bool) -> None:
    GL.glLightModelfv(GL.GL_LIGHT_MODEL_AMBIENT, _floats(model.ambient))
    GL.glLightModeli(GL.GL_LIGHT_MODEL_LOCAL_VIEWER, int(model.local_viewer))
    GL.glLightModeli(GL.GL_LIGHT_MODEL_TWO_SIDE, int(two_side))
    control = GL.GL_SEPARATE_SPECULAR_COLOR if model.separate_specular else GL.GL_SINGLE_COLOR
    GL.glLightModeli(GL.GL_LIGHT_MODEL_COLOR_CONTROL, control)


def _set_projection(points: np.ndarray) -> None:
    """Identity modelview; an orthographic projection whose box holds every point with margin."""
    low = points.min(axis=0)
    high = points.max(axis=0)
    margin = 0.25 * (high - low) + 1.0
    low, high = low - margin, high + margin
    GL.glViewport(0, 0, 4, 4)
    GL.glMatrixMode(GL.GL_PROJECTION)
    GL.glLoadIdentity()
    # Eye-space z in [-far, -near] is inside: near = -max z, far = -min z.
    GL.glOrtho(float(low[0]), float(high[0]), float(low[1]), float(high[1]), float(-high[2]), float(-low[2]))
    GL.glMatrixMode(GL.GL_MODELVIEW)
    GL.glLoadIdentity()


def _raise_gl_error(where: str) -> None:
    error = GL.glGetError()
    if error != GL.GL_NO_ERROR:
        raise RuntimeError(f"GL error 0x{error:04x} after {where}")


# ---------------------------------------------------------------------------------------------
# Drawing and reading feedback


def _feedback_points(positions: np.ndarray, normals: np.ndarray, colors: np.ndarray | None) -> np.ndarray:
    """Draw GL_POINTS in feedback mode; (N, 4) colours in draw order."""
    count = positions.shape[0]
    result = np.empty((count, 4), dtype=np.float64)
    floats_per_point = 1 + _VERTEX_FLOATS
    feedback = np.zeros(BATCH_VERTICES * floats_per_point, dtype=np.float32)
    for start in range(0, count, BATCH_VERTICES):
        stop = min(start + BATCH_VERTICES, count)
        batch = stop - start
        kept = bind_arrays(positions[start:stop], normals[start:stop], None if colors is None else colors[start:stop])
        gl_raw.glFeedbackBuffer(feedback.size, GL.GL_3D_COLOR, feedback.ctypes.data_as(ctypes.POINTER(GL.GLfloat)))
        gl_raw.glRenderMode(GL.GL_FEEDBACK)
        GL.glDrawArrays(GL.GL_POINTS, 0, batch)
        written = gl_raw.glRenderMode(GL.GL_RENDER)
        del kept  # GL has read the arrays
        if written != batch * floats_per_point:
            raise RuntimeError(f"Mesa fed back {written} floats for {batch} points (a point was clipped or dropped)")
        records = feedback[: written].reshape(batch, floats_per_point)
        if not np.all(records[:, 0] == GL.GL_POINT_TOKEN):
            raise RuntimeError("Mesa's feedback holds a token other than GL_POINT_TOKEN")
        result[start:stop] = records[:, 4:8]
    _raise_gl_error("drawing points in feedback mode")
    return result


def _back_facing_triangles(positions: np.ndarray, normals: np.ndarray, colors: np.ndarray | None, step: float):
    """Each vertex V becomes the triangle (V, V + step*y, V + step*x): clockwise in window space."""
    count = positions.shape[0]
    corners = np.repeat(positions[:, None, :], 3, axis=1)
    corners[:, 1, 1] += step
    corners[:, 2, 0] += step
    corner_normals = np.repeat(normals[:, None, :], 3, axis=1)
    corner_colors = None if colors is None else np.repeat(colors[:, None, :], 3, axis=1).reshape(3 * count, -1)
    return corners.reshape(3 * count, 3), corner_normals.reshape(3 * count, 3), corner_colors


def _feedback_back_colors(positions: np.ndarray, normals: np.ndarray, colors: np.ndarray | None, step: float) -> np.ndarray:
    """Back colours of two-sided lighting from tiny back-facing triangles, one per vertex."""
    count = positions.shape[0]
    result = np.empty((count, 4), dtype=np.float64)
    floats_per_triangle = 2 + 3 * _VERTEX_FLOATS  # GL_POLYGON_TOKEN, vertex count, 3 vertices
    batch_triangles = BATCH_VERTICES // 3
    feedback = np.zeros(batch_triangles * floats_per_triangle, dtype=np.float32)
    GL.glDisable(GL.GL_CULL_FACE)
    GL.glPolygonMode(GL.GL_FRONT_AND_BACK, GL.GL_FILL)
    GL.glShadeModel(GL.GL_SMOOTH)
    for start in range(0, count, batch_triangles):
        stop = min(start + batch_triangles, count)
        batch = stop - start
        corners, corner_normals, corner_colors = _back_facing_triangles(
            positions[start:stop], normals[start:stop], None if colors is None else colors[start:stop], step
        )
        kept = bind_arrays(corners, corner_normals, corner_colors)
        gl_raw.glFeedbackBuffer(feedback.size, GL.GL_3D_COLOR, feedback.ctypes.data_as(ctypes.POINTER(GL.GLfloat)))
        gl_raw.glRenderMode(GL.GL_FEEDBACK)
        GL.glDrawArrays(GL.GL_TRIANGLES, 0, 3 * batch)
        written = gl_raw.glRenderMode(GL.GL_RENDER)
        del kept  # GL has read the arrays
        if written != batch * floats_per_triangle:
            raise RuntimeError(f"Mesa fed back {written} floats for {batch} triangles (one was clipped or culled)")
        records = feedback[:written].reshape(batch, floats_per_triangle)
        if not (np.all(records[:, 0] == GL.GL_POLYGON_TOKEN) and np.all(records[:, 1] == 3)):
            raise RuntimeError("Mesa's feedback does not hold one 3-vertex polygon per triangle")
        result[start:stop] = records[:, 2 + 3 : 2 + 7]  # the first vertex: the one at V
    _raise_gl_error("drawing back-facing triangles in feedback mode")
    return result


def bind_arrays(positions: np.ndarray, normals: np.ndarray, colors: np.ndarray | None) -> tuple:
    """Point GL's client arrays at float32 copies (or views) of the arrays.

    Returns the arrays GL reads: the caller must keep them alive until its draw call, since
    GL reads client arrays at draw time.
    """
    kept = (
        np.ascontiguousarray(positions, dtype=np.float32),
        np.ascontiguousarray(normals, dtype=np.float32),
        None if colors is None else np.ascontiguousarray(colors, dtype=np.float32),
    )
    vertex_array, normal_array, color_array = kept
    GL.glEnableClientState(GL.GL_VERTEX_ARRAY)
    GL.glEnableClientState(GL.GL_NORMAL_ARRAY)
    GL.glVertexPointer(3, GL.GL_FLOAT, 0, vertex_array.ctypes.data_as(ctypes.c_void_p))
    GL.glNormalPointer(GL.GL_FLOAT, 0, normal_array.ctypes.data_as(ctypes.c_void_p))
    if color_array is None:
        GL.glDisableClientState(GL.GL_COLOR_ARRAY)
    else:
        GL.glEnableClientState(GL.GL_COLOR_ARRAY)
        GL.glColorPointer(color_array.shape[1], GL.GL_FLOAT, 0, color_array.ctypes.data_as(ctypes.c_void_p))
    return kept


# ---------------------------------------------------------------------------------------------
# The oracle


def mesa_shade(
    positions,
    normals,
    lights: Sequence[Light],
    material: Material | Sequence[Material] = Material(),
    model: LightModel = LightModel(),
    **options,
) -> np.ndarray:
    """The colour GL shows for each vertex under Mesa's lighting: the colour sum, clamped.

    Same arguments as :func:`mesa_shade_split`. Returns an (N, 4) float64 array.
    """
    return mesa_shade_split(positions, normals, lights, material, model, **options).color


def mesa_shade_split(
    positions,
    normals,
    lights: Sequence[Light],
    material: Material | Sequence[Material] = Material(),
    model: LightModel = LightModel(),
    *,
    back: bool = False,
    back_material: Material | Sequence[Material] | None = None,
    material_index=None,
    vertex_color=None,
    two_sided: str = "triangles",
) -> Shaded:
    """Light vertices with Mesa's fixed-function lighting: primary and secondary colours.

    The same arguments and meaning as ``warp_light.shade_split`` (within GL's limits, see
    the module docstring). Positions and normals are passed to GL as float32.

    Feedback returns one colour per vertex: Mesa 22 (llvmpipe) returns the *primary* colour,
    also with GL_SEPARATE_SPECULAR_COLOR (measured: it matches c_pri, not the colour sum).
    So with separate specular on, the secondary colour comes from a second Mesa pass in
    single-colour mode with the material's emission, ambient and diffuse set to zero and no
    scene ambient: by the equation that pass's (clamped) colour is exactly c_sec. Both
    values are Mesa's own arithmetic; only their composition (GL's colour sum) is done here.

    Args:
        positions: (N, 3) vertex positions in eye coordinates.
        normals: (N, 3) normals in eye coordinates (GL_NORMALIZE is on).
        lights: at most 8 lights.
        material: the front material, or a list selected per vertex by ``material_index``.
        model: the light model; the viewer must be GL's (origin, +Z).
        back: return the back colour of two-sided lighting.
        back_material: the back material (default: ``material``).
        material_index: (N,) ints into ``material`` when it is a list.
        vertex_color: (N, 3|4) colours for GL_COLOR_MATERIAL with GL_AMBIENT_AND_DIFFUSE.
        two_sided: how back colours are obtained: "triangles" (Mesa's two-sided lighting on
            tiny back-facing triangles) or "negate" (points with -n and the back material).

    Returns:
        ``warp_light.Shaded(primary, secondary)``, each (N, 4) float64 holding Mesa's float32
        feedback values, clamped to [0, 1]; secondary is (0, 0, 0, 1) without separate specular.
    """
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if normals.shape != positions.shape:
        raise ValueError(f"normals: shape {normals.shape} does not match positions {positions.shape}")
    if two_sided not in ("triangles", "negate"):
        raise ValueError(f"two_sided must be 'triangles' or 'negate', got {two_sided!r}")
    lights = list(lights)
    count = positions.shape[0]
    front_materials = [material] if isinstance(material, Material) else list(material)
    if back_material is None:
        back_materials = front_materials
    else:
        back_materials = [back_material] if isinstance(back_material, Material) else list(back_material)
    _check_gl_ranges(lights, front_materials + back_materials, model)
    if material_index is None:
        material_index = np.zeros(count, dtype=np.int64)
    material_index = np.asarray(material_index).reshape(-1)
    if material_index.shape != (count,):
        raise ValueError(f"material_index: shape {material_index.shape}, expected ({count},)")
    if vertex_color is not None:
        vertex_color = np.asarray(vertex_color, dtype=np.float64).reshape(count, -1)

    secondary = np.zeros((count, 4))
    secondary[:, 3] = 1.0
    if count == 0:
        return Shaded(np.zeros((0, 4)), secondary)
    primary = feedback_colors(
        positions, normals, lights, front_materials, back_materials, model,
        back, material_index, vertex_color, two_sided,
    )
    if model.separate_specular:
        def specular_only(material: Material) -> Material:
            black = (0.0, 0.0, 0.0, material.diffuse[3])
            return material.replace(emission=black, ambient=black, diffuse=black)

        secondary[:, :3] = feedback_colors(
            positions, normals, lights,
            [specular_only(m) for m in front_materials], [specular_only(m) for m in back_materials],
            model.replace(ambient=(0.0, 0.0, 0.0, 1.0), separate_specular=False),
            back, material_index, None, two_sided,  # colour material feeds ambient and diffuse only
        )[:, :3]
    return Shaded(primary, secondary)


def feedback_colors(
    positions, normals, lights, front_materials, back_materials, model, back, material_index, vertex_color, two_sided
) -> np.ndarray:
    """The colour Mesa feeds back for each vertex (the primary colour), (N, 4) float64."""
    count = positions.shape[0]
    current_context()
    GL.glDisable(GL.GL_TEXTURE_2D)
    GL.glDisable(GL.GL_RESCALE_NORMAL)
    GL.glEnable(GL.GL_NORMALIZE)
    GL.glEnable(GL.GL_LIGHTING)
    if vertex_color is not None:
        GL.glColorMaterial(GL.GL_FRONT_AND_BACK, GL.GL_AMBIENT_AND_DIFFUSE)
        GL.glEnable(GL.GL_COLOR_MATERIAL)
    else:
        GL.glDisable(GL.GL_COLOR_MATERIAL)
    corner_step = 1e-4 * float(np.ptp(positions, axis=0).max() + 1.0)
    _set_projection(positions if not back else np.vstack([positions, positions + corner_step]))
    set_lights(lights)  # after _set_projection: the modelview is the identity now
    result = np.empty((count, 4), dtype=np.float64)
    for index in np.unique(material_index):
        selected = np.flatnonzero(material_index == index)
        colors = None if vertex_color is None else vertex_color[selected]
        if not back:
            set_light_model(model, two_side=False)
            set_material(GL.GL_FRONT_AND_BACK, front_materials[index])
            result[selected] = _feedback_points(positions[selected], normals[selected], colors)
        elif two_sided == "negate":
            set_light_model(model, two_side=False)
            set_material(GL.GL_FRONT_AND_BACK, back_materials[index])
            result[selected] = _feedback_points(positions[selected], -normals[selected], colors)
        else:
            set_light_model(model, two_side=True)
            set_material(GL.GL_FRONT, front_materials[index])
            set_material(GL.GL_BACK, back_materials[index])
            result[selected] = _feedback_back_colors(positions[selected], normals[selected], colors, corner_step)
    _raise_gl_error("lighting in feedback mode")
    return result
