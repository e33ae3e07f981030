"""The one USD authoring kit: meshes, UsdPreviewSurface materials, lights with gl:* attributes, cameras.

Used by the product (preview materials), the tests, tools/ and tools/make_scenes.py, so that a
scene is written one way everywhere. In the style of NVIDIA's usd-exchange: one function per
thing authored, named for it, with explicit arguments; a function authors what its arguments
say and nothing else: an argument left ``None`` is not authored (USD's fallback applies), and
the few other defaults are stated in each function (e.g. ``define_mesh``'s subdivisionScheme
"none", what GL draws). It never imports Warp.

Geometry comes first, as numpy arrays (:class:`MeshArrays`); the stage functions follow. Faces
wind counter-clockwise seen from the side their normals point to (USD's ``rightHanded``).
Colours are linear RGB triples; lengths are scene units; angles are degrees.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, Vt

# ---------------------------------------------------------------------------------------------
# Geometry (numpy only)


class MeshArrays(NamedTuple):
    """A polygon mesh as arrays.

    Attributes:
        points: (N, 3) float64 positions.
        face_vertex_counts: (F,) ints, vertices per face.
        face_vertex_indices: (sum of counts,) ints into ``points``.
        normals: (N, 3) per-vertex normals, (1, 3) for one constant normal, or None (faceted).
    """

    points: np.ndarray
    face_vertex_counts: np.ndarray
    face_vertex_indices: np.ndarray
    normals: np.ndarray | None


def quad_xy(origin=(0.0, 0.0, 0.0), size: float = 1.0) -> MeshArrays:
    """One square quad in the plane z = origin z, corner at ``origin``, facing +Z; no normals."""
    x, y, z = (float(value) for value in origin)
    points = np.array([(x, y, z), (x + size, y, z), (x + size, y + size, z), (x, y + size, z)])
    return MeshArrays(points, np.array([4]), np.array([0, 1, 2, 3]), None)


def grid_xy(columns: int, rows: int, spacing: float = 1.0, origin=(0.0, 0.0, 0.0)) -> MeshArrays:
    """A grid of ``columns`` x ``rows`` points in the plane z = origin z, quads facing +Z.

    Points run along +X first: point ``row * columns + column`` is at origin + spacing *
    (column, row, 0). Normals: +Z per vertex.
    """
    xs = np.arange(columns, dtype=np.float64) * spacing + origin[0]
    ys = np.arange(rows, dtype=np.float64) * spacing + origin[1]
    x, y = np.meshgrid(xs, ys)
    points = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, float(origin[2]))])
    corner = (np.arange(rows - 1)[:, None] * columns + np.arange(columns - 1)[None, :]).ravel()
    indices = np.column_stack([corner, corner + 1, corner + columns + 1, corner + columns]).ravel()
    normals = np.tile([0.0, 0.0, 1.0], (points.shape[0], 1))
    return MeshArrays(points, np.full(corner.size, 4), indices, normals)


def grid_xz(size_x: float, size_z: float, quads_x: int, quads_z: int, height: float = 0.0) -> MeshArrays:
    """A flat grid of quads in the plane y = ``height``, centred on the Y axis, facing +Y.

    One constant normal (0, 1, 0).
    """
    xs = np.linspace(-size_x / 2, size_x / 2, quads_x + 1)
    zs = np.linspace(-size_z / 2, size_z / 2, quads_z + 1)
    grid_z, grid_x = np.meshgrid(zs, xs, indexing="ij")  # row = z, column = x
    points = np.stack([grid_x, np.full_like(grid_x, height), grid_z], axis=-1).reshape(-1, 3)
    row = quads_x + 1
    corner = (np.arange(quads_z)[:, None] * row + np.arange(quads_x)[None, :]).reshape(-1)
    # Seen from +Y with +X right and +Z towards the viewer: (x, z), (x, z+1), (x+1, z+1), (x+1, z).
    indices = np.stack([corner, corner + row, corner + row + 1, corner + 1], axis=-1).reshape(-1)
    return MeshArrays(points, np.full(quads_x * quads_z, 4), indices, np.array([[0.0, 1.0, 0.0]]))


def uv_sphere(radius: float, segments: int, rings: int, center=(0.0, 0.0, 0.0)) -> MeshArrays:
    """A UV sphere about +Y: triangle fans at the poles, quads between; outward vertex normals.

    Args:
        radius: the sphere's radius.
        segments: vertices around each ring (longitude).
        rings: bands from pole to pole (latitude), >= 2.
        center: the sphere's centre.
    """
    polar = np.linspace(0.0, math.pi, rings + 1)[1:-1]  # ring latitudes, poles excluded
    azimuth = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    theta, phi = np.meshgrid(polar, azimuth, indexing="ij")
    ring_normals = np.stack([np.sin(theta) * np.cos(phi), np.cos(theta), -np.sin(theta) * np.sin(phi)], axis=-1).reshape(-1, 3)
    normals = np.concatenate([[[0.0, 1.0, 0.0]], ring_normals, [[0.0, -1.0, 0.0]]])
    top, bottom = 0, len(normals) - 1

    def ring_vertex(ring, segment):
        return 1 + ring * segments + segment % segments

    counts, indices = [], []
    for segment in range(segments):  # top cap: seen from above, counter-clockwise
        counts.append(3)
        indices += [top, ring_vertex(0, segment), ring_vertex(0, segment + 1)]
    for ring in range(rings - 2):
        for segment in range(segments):
            counts.append(4)
            indices += [ring_vertex(ring, segment), ring_vertex(ring + 1, segment),
                        ring_vertex(ring + 1, segment + 1), ring_vertex(ring, segment + 1)]
    for segment in range(segments):
        counts.append(3)
        indices += [bottom, ring_vertex(rings - 2, segment + 1), ring_vertex(rings - 2, segment)]
    points = np.asarray(center) + radius * normals
    return MeshArrays(points, np.array(counts), np.array(indices), normals)


# ---------------------------------------------------------------------------------------------
# Stages and transforms


def create_stage(path=None, *, up_axis: str | None = None, meters_per_unit: float | None = None,
                 default_prim: str | None = None, documentation: str | None = None) -> Usd.Stage:
    """A new stage (a new file at ``path``, or in memory when None) with the stage metadata given.

    Args:
        path: the .usda/.usd file to create (it must not exist), or None for an in-memory stage.
        up_axis: "Y" or "Z" (None: not authored).
        meters_per_unit: metres per scene unit (None: not authored).
        default_prim: an Xform defined at this root path and made the default prim (None: none).
        documentation: the root layer's doc string (None: not authored).
    """
    stage = Usd.Stage.CreateInMemory() if path is None else Usd.Stage.CreateNew(str(path))
    if up_axis is not None:
        UsdGeom.SetStageUpAxis(stage, up_axis)
    if meters_per_unit is not None:
        UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    if default_prim is not None:
        stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, default_prim).GetPrim())
    if documentation is not None:
        stage.GetRootLayer().documentation = documentation
    return stage


def set_light_model_settings(stage: Usd.Stage, *, ambient=None, local_viewer: bool | None = None,
                             separate_specular: bool | None = None) -> None:
    """GL's light-model settings, in the root layer's customLayerData["warpLight"] (replaced whole).

    Args:
        ambient: the scene ambient a_cs, RGB (None: not authored, GL's 0.2 grey applies).
        local_viewer: GL_LIGHT_MODEL_LOCAL_VIEWER (None: not authored).
        separate_specular: GL_SEPARATE_SPECULAR_COLOR (None: not authored).
    """
    settings = {}
    if ambient is not None:
        settings["ambient"] = Gf.Vec3f(*map(float, ambient))
    if local_viewer is not None:
        settings["localViewer"] = bool(local_viewer)
    if separate_specular is not None:
        settings["separateSpecular"] = bool(separate_specular)
    layer = stage.GetRootLayer()
    data = dict(layer.customLayerData)
    data["warpLight"] = settings
    layer.customLayerData = data


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> Gf.Matrix4d:
    """The local-to-world matrix of a prim at ``eye`` whose -Z axis points at ``target``.

    USD matrices act on row vectors: rows 0-2 are the local X, Y, Z axes in world space,
    row 3 the translation.
    """
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross(up, back)
    right /= np.linalg.norm(right)
    true_up = np.cross(back, right)
    rows = [list(right) + [0.0], list(true_up) + [0.0], list(back) + [0.0], list(eye) + [1.0]]
    return Gf.Matrix4d(rows)


def add_transform_ops(xformable, *, translate=None, rotate_xyz=None, scale=None, matrix=None) -> None:
    """Append xform ops to a prim: one ``matrix`` op (a 4x4 for row vectors), or translate,
    rotateXYZ (degrees) and scale in that order, each only when given."""
    xformable = UsdGeom.Xformable(xformable.GetPrim())  # a schema or a Usd.Prim
    if matrix is not None:
        value = matrix if isinstance(matrix, Gf.Matrix4d) else Gf.Matrix4d(*np.asarray(matrix, dtype=np.float64).reshape(-1).tolist())
        xformable.AddTransformOp().Set(value)
        return
    if translate is not None:
        xformable.AddTranslateOp().Set(Gf.Vec3d(*map(float, translate)))
    if rotate_xyz is not None:
        xformable.AddRotateXYZOp().Set(Gf.Vec3f(*map(float, rotate_xyz)))
    if scale is not None:
        xformable.AddScaleOp().Set(Gf.Vec3f(*map(float, scale)))


def define_xform(stage: Usd.Stage, path: str) -> UsdGeom.Xform:
    """An Xform prim at ``path`` (its transform: :func:`add_transform_ops`)."""
    return UsdGeom.Xform.Define(stage, path)


# ---------------------------------------------------------------------------------------------
# Meshes


def define_mesh(stage: Usd.Stage, path: str, points, face_vertex_counts, face_vertex_indices, *,
                subdivision_scheme: str | None = UsdGeom.Tokens.none, double_sided: bool | None = None) -> UsdGeom.Mesh:
    """A Mesh prim with its points and topology.

    Args:
        points: (N, 3) positions, authored as float32.
        face_vertex_counts, face_vertex_indices: the topology.
        subdivision_scheme: "none" (polygons, what GL draws), another scheme, or None for
            unauthored (USD's fallback, catmullClark).
        double_sided: the doubleSided attribute (None: not authored, USD's fallback false).
    """
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(np.reshape(points, (-1, 3)), dtype=np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(face_vertex_counts, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(face_vertex_indices, dtype=np.int32)))
    if subdivision_scheme is not None:
        mesh.CreateSubdivisionSchemeAttr(subdivision_scheme)
    if double_sided is not None:
        mesh.CreateDoubleSidedAttr(bool(double_sided))
    return mesh


def _vec3f_array(values) -> Vt.Vec3fArray:
    return Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(np.reshape(values, (-1, 3)), dtype=np.float32))


def set_normals(mesh: UsdGeom.Mesh, normals, interpolation: str) -> None:
    """The mesh's ``normals`` attribute (float32) and its interpolation ("vertex", "faceVarying", ...)."""
    mesh.CreateNormalsAttr(_vec3f_array(normals))
    mesh.SetNormalsInterpolation(interpolation)


def set_normals_primvar(mesh: UsdGeom.Mesh, normals, interpolation: str) -> None:
    """``primvars:normals`` (normal3f[], float32) with ``interpolation``; it wins over ``normals``."""
    primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray, interpolation)
    primvar.Set(_vec3f_array(normals))


def set_display_color(mesh: UsdGeom.Mesh, colors, interpolation: str) -> None:
    """``primvars:displayColor`` (color3f[], float32) with ``interpolation``."""
    primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray, interpolation)
    primvar.Set(_vec3f_array(colors))


def set_extent(mesh: UsdGeom.Mesh, points) -> None:
    """The extent attribute: the per-axis minimum and maximum of ``points`` (float32)."""
    points = np.reshape(np.asarray(points, dtype=np.float64), (-1, 3))
    low, high = points.min(axis=0), points.max(axis=0)
    mesh.CreateExtentAttr([Gf.Vec3f(*map(float, low)), Gf.Vec3f(*map(float, high))])


# ---------------------------------------------------------------------------------------------
# Materials

#: The value type of every UsdPreviewSurface input (UsdPreviewSurface specification 2.5).
PREVIEW_SURFACE_INPUTS = {
    "diffuseColor": Sdf.ValueTypeNames.Color3f,
    "emissiveColor": Sdf.ValueTypeNames.Color3f,
    "useSpecularWorkflow": Sdf.ValueTypeNames.Int,
    "specularColor": Sdf.ValueTypeNames.Color3f,
    "metallic": Sdf.ValueTypeNames.Float,
    "roughness": Sdf.ValueTypeNames.Float,
    "clearcoat": Sdf.ValueTypeNames.Float,
    "clearcoatRoughness": Sdf.ValueTypeNames.Float,
    "opacity": Sdf.ValueTypeNames.Float,
    "opacityMode": Sdf.ValueTypeNames.Token,
    "opacityThreshold": Sdf.ValueTypeNames.Float,
    "ior": Sdf.ValueTypeNames.Float,
    "normal": Sdf.ValueTypeNames.Normal3f,
    "displacement": Sdf.ValueTypeNames.Float,
    "occlusion": Sdf.ValueTypeNames.Float,
}


def _typed(type_name: Sdf.ValueTypeName, value):
    if type_name in (Sdf.ValueTypeNames.Color3f, Sdf.ValueTypeNames.Normal3f, Sdf.ValueTypeNames.Float3):
        return Gf.Vec3f(*map(float, value))
    if type_name == Sdf.ValueTypeNames.Int:
        return int(value)
    if type_name == Sdf.ValueTypeNames.Float:
        return float(value)
    return value


def define_preview_material(stage: Usd.Stage, path: str, inputs: Mapping[str, object], *,
                            shader_name: str = "Surface") -> UsdShade.Material:
    """A Material whose surface output is a UsdPreviewSurface shader at ``path/shader_name``.

    Args:
        inputs: UsdPreviewSurface input name -> value, e.g. ``{"diffuseColor": (0.8, 0.2, 0.1),
            "roughness": 0.5}``; each authored with the specification's type
            (PREVIEW_SURFACE_INPUTS). Inputs not named keep the specification's fallbacks.
        shader_name: the shader prim's name.

    Raises:
        ValueError: an input the specification does not have.
    """
    unknown = sorted(set(inputs) - set(PREVIEW_SURFACE_INPUTS))
    if unknown:
        raise ValueError(f"UsdPreviewSurface has no input {', '.join(unknown)}")
    material = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/{shader_name}")
    shader.CreateIdAttr("UsdPreviewSurface")
    for name, value in inputs.items():
        type_name = PREVIEW_SURFACE_INPUTS[name]
        shader.CreateInput(name, type_name).Set(_typed(type_name, value))
    material.CreateSurfaceOutput().ConnectToSource(shader.CreateOutput("surface", Sdf.ValueTypeNames.Token))
    return material


def preview_surface_shader(material: UsdShade.Material) -> UsdShade.Shader:
    """The shader connected to a material's universal surface output."""
    return material.ComputeSurfaceSource()[0]


def define_primvar_reader(stage: Usd.Stage, path: str, varname: str, value_type: str, fallback) -> UsdShade.Shader:
    """A UsdPrimvarReader_float or _float3 shader reading primvar ``varname``.

    Args:
        value_type: "float" or "float3".
        fallback: the value where the primvar is not authored.
    """
    type_name = {"float": Sdf.ValueTypeNames.Float, "float3": Sdf.ValueTypeNames.Float3}[value_type]
    reader = UsdShade.Shader.Define(stage, path)
    reader.CreateIdAttr(f"UsdPrimvarReader_{value_type}")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set(varname)
    reader.CreateInput("fallback", type_name).Set(_typed(type_name, fallback))
    reader.CreateOutput("result", type_name)
    return reader


def connect_preview_input(surface: UsdShade.Shader, name: str, source: UsdShade.Shader) -> None:
    """Connect the UsdPreviewSurface input ``name`` to the ``result`` output of ``source``."""
    output = source.GetOutput("result")
    surface.CreateInput(name, PREVIEW_SURFACE_INPUTS[name]).ConnectToSource(output)


def set_gl_material(material: UsdShade.Material, *, ambient=None, diffuse=None, specular=None, emission=None,
                    shininess: float | None = None) -> None:
    """warp-light's gl:* overrides on a Material prim: exactly these GL material values.

    Args:
        ambient, diffuse, specular, emission: RGB colours (gl:ambient, ...; None: not authored).
        shininess: GL's specular exponent in [0, 128] (gl:shininess; None: not authored).
    """
    prim = material.GetPrim()
    for name, value in (("ambient", ambient), ("diffuse", diffuse), ("specular", specular), ("emission", emission)):
        if value is not None:
            prim.CreateAttribute(f"gl:{name}", Sdf.ValueTypeNames.Color3f, custom=True).Set(Gf.Vec3f(*map(float, value[:3])))
    if shininess is not None:
        prim.CreateAttribute("gl:shininess", Sdf.ValueTypeNames.Float, custom=True).Set(float(shininess))


def define_gl_material(stage: Usd.Stage, path: str, *, ambient, diffuse, specular, emission, shininess: float) -> UsdShade.Material:
    """A Material with no surface shader, only gl:* values (the reader warns that it has no shader)."""
    material = UsdShade.Material.Define(stage, path)
    set_gl_material(material, ambient=ambient, diffuse=diffuse, specular=specular, emission=emission, shininess=shininess)
    return material


def bind_material(prim, material: UsdShade.Material, *, strength=UsdShade.Tokens.fallbackStrength,
                  purpose=UsdShade.Tokens.allPurpose) -> None:
    """A direct material binding on ``prim`` (a mesh, an ancestor or a GeomSubset)."""
    prim = prim.GetPrim()  # a schema or a Usd.Prim
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(material, strength, purpose)


def define_material_subset(mesh, name: str, face_indices: Sequence[int], material: UsdShade.Material) -> UsdGeom.Subset:
    """A GeomSubset of family materialBind holding ``face_indices``, bound to ``material``."""
    prim = mesh.GetPrim()  # a schema or a Usd.Prim
    indices = Vt.IntArray.FromNumpy(np.ascontiguousarray(face_indices, dtype=np.int32))
    subset = UsdShade.MaterialBindingAPI.Apply(prim).CreateMaterialBindSubset(name, indices, UsdGeom.Tokens.face)
    bind_material(subset.GetPrim(), material)
    return subset


def set_material_subsets_family(mesh, family_type: str) -> None:
    """The materialBind family's type: "nonOverlapping", "partition" or "unrestricted"."""
    prim = mesh.GetPrim()  # a schema or a Usd.Prim
    UsdShade.MaterialBindingAPI(prim).SetMaterialBindSubsetsFamilyType(family_type)


# ---------------------------------------------------------------------------------------------
# Lights and cameras


def define_light(stage: Usd.Stage, path: str, light_type: str, *, color=None, intensity: float | None = None,
                 exposure: float | None = None):
    """A UsdLux light of ``light_type`` ("DistantLight", "SphereLight", "DomeLight", ...).

    GL's diffuse and specular colour is color x intensity x 2^exposure; each is authored only
    when given. Returns the typed schema (e.g. UsdLux.SphereLight).
    """
    light = getattr(UsdLux, light_type).Define(stage, path)
    api = UsdLux.LightAPI(light.GetPrim())
    if color is not None:
        api.CreateColorAttr(Gf.Vec3f(*map(float, color)))
    if intensity is not None:
        api.CreateIntensityAttr(float(intensity))
    if exposure is not None:
        api.CreateExposureAttr(float(exposure))
    return light


def set_gl_ambient(light, ambient) -> None:
    """The light's GL ambient colour a_cli (custom gl:ambient; UsdLux has none)."""
    prim = light.GetPrim()  # a schema or a Usd.Prim
    prim.CreateAttribute("gl:ambient", Sdf.ValueTypeNames.Color3f, custom=True).Set(Gf.Vec3f(*map(float, ambient)))


def set_gl_attenuation(light, attenuation) -> None:
    """GL's attenuation 1 / (k0 + k1 d + k2 d^2): custom gl:attenuation = (k0, k1, k2)."""
    prim = light.GetPrim()  # a schema or a Usd.Prim
    prim.CreateAttribute("gl:attenuation", Sdf.ValueTypeNames.Float3, custom=True).Set(Gf.Vec3f(*map(float, attenuation)))


def apply_shaping(light, *, cone_angle: float | None = None, focus: float | None = None) -> UsdLux.ShapingAPI:
    """UsdLux.ShapingAPI on a light: a spotlight of GL cutoff ``cone_angle`` and exponent ``focus``."""
    prim = light.GetPrim()  # a schema or a Usd.Prim
    shaping = UsdLux.ShapingAPI.Apply(prim)
    if cone_angle is not None:
        shaping.CreateShapingConeAngleAttr(float(cone_angle))
    if focus is not None:
        shaping.CreateShapingFocusAttr(float(focus))
    return shaping


def define_camera(stage: Usd.Stage, path: str, *, projection: str | None = None, focal_length: float | None = None,
                  horizontal_aperture: float | None = None, vertical_aperture: float | None = None,
                  clipping_range=None) -> UsdGeom.Camera:
    """A Camera prim; each attribute authored only when given (its transform: add_transform_ops).

    Args:
        projection: "perspective" or "orthographic".
        focal_length, horizontal_aperture, vertical_aperture: in tenths of a scene unit (USD's).
        clipping_range: (near, far) in scene units.
    """
    camera = UsdGeom.Camera.Define(stage, path)
    if projection is not None:
        camera.CreateProjectionAttr(projection)
    if focal_length is not None:
        camera.CreateFocalLengthAttr(float(focal_length))
    if horizontal_aperture is not None:
        camera.CreateHorizontalApertureAttr(float(horizontal_aperture))
    if vertical_aperture is not None:
        camera.CreateVerticalApertureAttr(float(vertical_aperture))
    if clipping_range is not None:
        camera.CreateClippingRangeAttr(Gf.Vec2f(*map(float, clipping_range)))
    return camera
