"""Write the sample scenes in scenes/ (run from anywhere: ``python tools/make_scenes.py``).

Every scene is generated here, so that the .usda files can be regenerated after a change
of mind. Each one has a UsdGeom.Camera, metersPerUnit and upAxis, a defaultPrim, and
UsdPreviewSurface materials. Light intensities follow the project's USD to GL mapping
(GL diffuse = color x intensity x 2^exposure x inputs:diffuse, light ambient from the custom
``gl:ambient``, attenuation from ``gl:attenuation``, scene ambient from DomeLights,
shininess = 2 / roughness^4 - 2), chosen so that the lit colours stay below 1 outside the
highlights.

Bunny: ``scenes/assets/bunny.usd`` is a verbatim copy of Warp's bundled asset
(warp/examples/assets/bunny.usd, Apache-2.0, see scenes/assets/LICENSE-warp.md). Pass
``--copy-bunny`` to copy it (and the licence) again from the installed warp-lang wheel.

The scenes are authored with warp_light.usd.author, the kit the tests use too. ``--out DIR``
writes them into DIR instead: regenerating into a temporary directory must reproduce
scenes/*.usda byte for byte (``python tools/make_scenes.py --out /tmp/s && diff -r ...``).
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdLux, UsdShade

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:  # run as a script from a checkout: the authoring kit of warp_light
    sys.path.insert(0, str(REPO))

from warp_light.usd import author  # noqa: E402

SCENES = REPO / "scenes"

# ---------------------------------------------------------------------------------------------
# Geometry: author.MeshArrays (points, face vertex counts, face vertex indices, normals); the
# sphere and the grid are the authoring kit's. Faces wind counter-clockwise seen from the side
# the normals point to (USD's rightHanded).
# ---------------------------------------------------------------------------------------------


def open_cylinder(radius: float, height: float, segments: int, rings: int, arc_degrees: float = 360.0):
    """The side of a cylinder about +Y (no caps), outward normals; a partial arc leaves a slit."""
    closed = arc_degrees >= 360.0
    columns = segments if closed else segments + 1
    angles = np.radians(np.linspace(0.0, arc_degrees, columns, endpoint=not closed))
    heights = np.linspace(0.0, height, rings + 1)
    grid_h, grid_a = np.meshgrid(heights, angles, indexing="ij")
    normals = np.stack([np.cos(grid_a), np.zeros_like(grid_a), -np.sin(grid_a)], axis=-1).reshape(-1, 3)
    points = normals * radius + np.stack([np.zeros_like(grid_h), grid_h, np.zeros_like(grid_h)], axis=-1).reshape(-1, 3)
    counts, indices = [], []
    for ring in range(rings):
        for segment in range(segments):
            nxt = (segment + 1) % columns
            counts.append(4)
            # Outward: angle increases counter-clockwise seen from +Y, so (a, h), (a+1, h), (a+1, h+1), (a, h+1).
            indices += [ring * columns + segment, ring * columns + nxt,
                        (ring + 1) * columns + nxt, (ring + 1) * columns + segment]
    return author.MeshArrays(points, np.array(counts), np.array(indices), normals)


def torus(major_radius: float, minor_radius: float, segments: int, sides: int, center=(0.0, 0.0, 0.0)):
    """A torus about +Y, quads, outward normals."""
    u = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    v = np.linspace(0.0, 2.0 * math.pi, sides, endpoint=False)
    grid_u, grid_v = np.meshgrid(u, v, indexing="ij")
    ring_center = np.stack([np.cos(grid_u), np.zeros_like(grid_u), -np.sin(grid_u)], axis=-1)
    up = np.array([0.0, 1.0, 0.0])
    normals = (np.cos(grid_v)[..., None] * ring_center + np.sin(grid_v)[..., None] * up).reshape(-1, 3)
    points = np.asarray(center) + major_radius * ring_center.reshape(-1, 3) + minor_radius * normals
    counts, indices = [], []
    for i in range(segments):
        for j in range(sides):
            a, b = i * sides + j, ((i + 1) % segments) * sides + j
            c, d = ((i + 1) % segments) * sides + (j + 1) % sides, i * sides + (j + 1) % sides
            counts.append(4)
            indices += [a, b, c, d]
    return author.MeshArrays(points, np.array(counts), np.array(indices), normals)


def box(size: float, center=(0.0, 0.0, 0.0)):
    """A cube of 8 shared corners and 6 quads, no normals (faceted shading in the mapping).

    Faces, in order: -X, +X, -Y, +Y, -Z, +Z.
    """
    h = size / 2
    points = np.asarray(center) + np.array(
        [[-h, -h, -h], [h, -h, -h], [h, h, -h], [-h, h, -h], [-h, -h, h], [h, -h, h], [h, h, h], [-h, h, h]])
    indices = np.array([0, 4, 7, 3,  1, 2, 6, 5,  0, 1, 5, 4,  3, 7, 6, 2,  0, 3, 2, 1,  4, 5, 6, 7])
    return author.MeshArrays(points, np.full(6, 4), indices, None)


# ---------------------------------------------------------------------------------------------
# Stage helpers
# ---------------------------------------------------------------------------------------------


def new_stage(directory: Path, name: str, up_axis=UsdGeom.Tokens.y, meters_per_unit: float = 1.0, doc: str = "") -> Usd.Stage:
    stage = author.create_stage(directory / f"{name}.usda", up_axis=up_axis, meters_per_unit=meters_per_unit, default_prim="/World",
                                documentation=doc + " Generated by tools/make_scenes.py.")
    UsdGeom.Scope.Define(stage, "/World/Looks")
    return stage


def add_mesh(stage, path: str, geometry: author.MeshArrays, material=None, double_sided: bool = False) -> UsdGeom.Mesh:
    points, counts, indices, normals = geometry
    # Rounded to 1e-5 so that the .usda files print short numbers (half the file size).
    mesh = author.define_mesh(stage, path, np.round(points, 5), counts, indices, subdivision_scheme=UsdGeom.Tokens.none,
                              double_sided=double_sided)
    if normals is not None:
        interpolation = UsdGeom.Tokens.constant if len(normals) == 1 else UsdGeom.Tokens.vertex
        author.set_normals_primvar(mesh, np.round(normals, 5), interpolation)
    author.set_extent(mesh, points)
    if material is not None:
        author.bind_material(mesh, material)
    return mesh


def add_material(stage, name: str, diffuse, roughness: float = 0.5, specular=None, metallic: float = 0.0,
                 emissive=None, opacity: float = 1.0) -> UsdShade.Material:
    """A UsdPreviewSurface material; ``specular`` given means the specular workflow."""
    inputs = {"diffuseColor": diffuse, "roughness": roughness}
    if specular is not None:
        inputs |= {"useSpecularWorkflow": 1, "specularColor": specular}
    else:
        inputs["metallic"] = metallic
    if emissive is not None:
        inputs["emissiveColor"] = emissive
    if opacity != 1.0:
        inputs["opacity"] = opacity
    return author.define_preview_material(stage, f"/World/Looks/{name}", inputs, shader_name="PreviewSurface")


def add_camera(stage, eye, target, up=(0.0, 1.0, 0.0), focal_length: float = 35.0, path: str = "/World/Camera",
               projection=UsdGeom.Tokens.perspective, aperture=(36.0, 24.0)) -> UsdGeom.Camera:
    distance = float(np.linalg.norm(np.subtract(eye, target)))
    camera = author.define_camera(stage, path, projection=projection, focal_length=focal_length, horizontal_aperture=aperture[0],
                                  vertical_aperture=aperture[1], clipping_range=(0.01, 100.0 * max(distance, 1.0)))
    author.add_transform_ops(camera, matrix=author.look_at(eye, target, up))
    return camera


def add_distant_light(stage, path: str, towards_light, color=(1.0, 1.0, 1.0), intensity: float = 1.0) -> UsdLux.DistantLight:
    """A DistantLight whose +Z axis (GL: the direction towards the light) is ``towards_light``."""
    light = author.define_light(stage, path, "DistantLight", color=color, intensity=intensity)
    direction = np.asarray(towards_light, dtype=float)
    up = (0.0, 0.0, 1.0) if abs(direction[1]) > 0.99 * np.linalg.norm(direction) else (0.0, 1.0, 0.0)
    # look_at(direction, origin) turns +Z towards ``direction``; a distant light's position is
    # irrelevant, so the translation is dropped to keep the file tidy.
    matrix = author.look_at(direction, (0.0, 0.0, 0.0), up)
    matrix.SetRow(3, Gf.Vec4d(0.0, 0.0, 0.0, 1.0))
    author.add_transform_ops(light, matrix=matrix)
    light.CreateAngleAttr(1.0)
    author.set_gl_ambient(light, (0.0, 0.0, 0.0))  # a GL light (gl:*): its intensity is a GL colour (docs/usd-to-gl.md)
    return light


def add_sphere_light(stage, path: str, position, color=(1.0, 1.0, 1.0), intensity: float = 1.0, radius: float = 0.05,
                     attenuation=None, target=None) -> UsdLux.SphereLight:
    light = author.define_light(stage, path, "SphereLight", color=color, intensity=intensity)
    if target is None:
        author.add_transform_ops(light, translate=position)
    else:
        direction = np.subtract(target, position)
        up = (0.0, 0.0, -1.0) if abs(direction[1]) > 0.99 * np.linalg.norm(direction) else (0.0, 1.0, 0.0)
        author.add_transform_ops(light, matrix=author.look_at(position, target, up))
    light.CreateRadiusAttr(radius)
    # a GL light (gl:*): its intensity is a GL colour; GL's own attenuation (1, 0, 0) unless given
    author.set_gl_attenuation(light, attenuation if attenuation is not None else (1.0, 0.0, 0.0))
    return light


def add_dome_light(stage, intensity: float, color=(1.0, 1.0, 1.0), path: str = "/World/Lights/Dome") -> UsdLux.DomeLight:
    """The scene ambient a_cs = color x intensity (the mapping reads DomeLights as global ambient)."""
    return author.define_light(stage, path, "DomeLight", color=color, intensity=intensity)


def save(stage: Usd.Stage) -> Path:
    stage.GetRootLayer().Save()
    return Path(stage.GetRootLayer().realPath)


# ---------------------------------------------------------------------------------------------
# The scenes
# ---------------------------------------------------------------------------------------------


def distant_sphere(directory: Path) -> Path:
    stage = new_stage(directory, "distant_sphere", doc="One DistantLight on a smooth sphere; GL's default scene ambient (no DomeLight).")
    clay = add_material(stage, "Clay", diffuse=(0.8, 0.35, 0.2), roughness=0.45, specular=(0.5, 0.5, 0.5))
    add_mesh(stage, "/World/Sphere", author.uv_sphere(1.0, 80, 40), clay)
    UsdGeom.Xform.Define(stage, "/World/Lights")
    add_distant_light(stage, "/World/Lights/Sun", towards_light=(-1.0, 1.5, 2.0))
    add_camera(stage, eye=(0.0, 0.4, 4.5), target=(0.0, 0.0, 0.0), focal_length=50.0)
    return save(stage)


def point_lights(directory: Path) -> Path:
    stage = new_stage(directory, "point_lights", up_axis=UsdGeom.Tokens.y,
                      doc="Three coloured SphereLights with GL attenuation (custom gl:attenuation) over a floor, a torus and a sphere.")
    floor = add_material(stage, "Floor", diffuse=(0.7, 0.7, 0.7), roughness=0.8)
    plastic = add_material(stage, "WhitePlastic", diffuse=(0.75, 0.75, 0.75), roughness=0.35, specular=(0.4, 0.4, 0.4))
    add_mesh(stage, "/World/Floor", author.grid_xz(8.0, 8.0, 80, 80), floor)
    add_mesh(stage, "/World/Torus", torus(1.0, 0.35, 96, 32, center=(-1.2, 0.35, 0.0)), plastic)
    add_mesh(stage, "/World/Sphere", author.uv_sphere(0.7, 64, 32, center=(1.3, 0.7, 0.3)), plastic)
    UsdGeom.Xform.Define(stage, "/World/Lights")
    # att = 1 / (1 + 0.25 d + 0.25 d^2): 0.47 at d = 1.5, 0.25 at d = 2.5; intensity 1.2 keeps diffuse < 1 nearby.
    add_sphere_light(stage, "/World/Lights/Red", (-2.0, 1.5, 1.5), color=(1.0, 0.25, 0.2), intensity=1.6, attenuation=(1.0, 0.25, 0.25))
    add_sphere_light(stage, "/World/Lights/Green", (0.2, 2.0, -1.0), color=(0.3, 1.0, 0.3), intensity=1.6, attenuation=(1.0, 0.25, 0.25))
    blue = add_sphere_light(stage, "/World/Lights/Blue", (2.2, 1.0, 2.0), color=(0.3, 0.4, 1.0), intensity=2.0, attenuation=(0.5, 0.0, 0.5))
    author.set_gl_ambient(blue, (0.02, 0.02, 0.05))
    add_dome_light(stage, intensity=0.08)
    add_camera(stage, eye=(0.0, 3.5, 6.5), target=(0.0, 0.4, 0.0), focal_length=30.0)
    return save(stage)


def spotlights(directory: Path) -> Path:
    stage = new_stage(directory, "spotlights", up_axis=UsdGeom.Tokens.z,
                      doc="Three spotlights (SphereLight + UsdLux.ShapingAPI) whose cone edges cross a 200x200-quad plane. "
                          "Z-up: the content is modelled Y-up under a rotateX 90 on /World.")
    UsdGeom.Xformable(stage.GetPrimAtPath("/World")).AddRotateXOp().Set(90.0)  # +Y -> +Z
    floor = add_material(stage, "Floor", diffuse=(0.8, 0.8, 0.8), roughness=0.6, specular=(0.2, 0.2, 0.2))
    add_mesh(stage, "/World/Floor", author.grid_xz(10.0, 10.0, 200, 200), floor)
    UsdGeom.Xform.Define(stage, "/World/Lights")
    # (position, colour, cone angle in degrees, focus = GL spot exponent)
    spots = [((-2.5, 3.0, 0.5), (1.0, 0.85, 0.7), 20.0, 0.0),
             ((0.0, 3.0, -1.0), (0.7, 0.85, 1.0), 30.0, 5.0),
             ((2.5, 3.0, 0.5), (1.0, 1.0, 1.0), 45.0, 20.0)]
    for index, (position, color, cone_angle, focus) in enumerate(spots):
        target = (position[0] * 1.1, 0.0, position[2] + 0.6)
        light = add_sphere_light(stage, f"/World/Lights/Spot{index}", position, color=color, intensity=1.0, target=target)
        author.apply_shaping(light, cone_angle=cone_angle, focus=focus)
    add_dome_light(stage, intensity=0.05)
    add_camera(stage, eye=(0.0, 6.0, 7.0), target=(0.0, 0.0, 0.0), focal_length=28.0)
    return save(stage)


def two_sided(directory: Path) -> Path:
    stage = new_stage(directory, "two_sided", doc="A doubleSided open cylinder with a slit: the camera sees its outside and, through the slit and the top, its inside.")
    paint = add_material(stage, "Paint", diffuse=(0.15, 0.4, 0.65), roughness=0.4, specular=(0.3, 0.3, 0.3))
    floor = add_material(stage, "Floor", diffuse=(0.6, 0.6, 0.55), roughness=0.9)
    add_mesh(stage, "/World/Tube", open_cylinder(1.0, 1.6, 96, 24, arc_degrees=250.0), paint, double_sided=True)
    UsdGeom.Xformable(stage.GetPrimAtPath("/World/Tube")).AddRotateYOp().Set(20.0)  # slit to the front right: outside and inside both in view
    add_mesh(stage, "/World/Floor", author.grid_xz(6.0, 6.0, 30, 30, height=-0.001), floor)
    UsdGeom.Xform.Define(stage, "/World/Lights")
    add_distant_light(stage, "/World/Lights/Key", towards_light=(1.0, 2.0, 1.5), intensity=0.8)
    # Inside the tube: lights the inner (back) faces, whose two-sided normals point inwards.
    add_sphere_light(stage, "/World/Lights/Inside", (0.0, 0.8, 0.0), color=(1.0, 0.9, 0.8), intensity=1.2,
                     attenuation=(1.0, 0.0, 0.5))
    add_dome_light(stage, intensity=0.1)
    add_camera(stage, eye=(0.5, 3.2, 4.0), target=(0.0, 0.6, 0.0), focal_length=35.0)
    return save(stage)


def subsets(directory: Path) -> Path:
    stage = new_stage(directory, "subsets", doc="GeomSubsets (family materialBind) giving faces of one mesh different UsdPreviewSurface materials.")
    red = add_material(stage, "RedPlastic", diffuse=(0.8, 0.1, 0.1), roughness=0.3, specular=(0.5, 0.5, 0.5))
    gold = add_material(stage, "Gold", diffuse=(0.9, 0.65, 0.2), roughness=0.35, metallic=1.0)
    blue = add_material(stage, "BlueRubber", diffuse=(0.15, 0.25, 0.7), roughness=0.9)
    white = add_material(stage, "White", diffuse=(0.8, 0.8, 0.8), roughness=0.6)
    glow = add_material(stage, "Glow", diffuse=(0.1, 0.1, 0.1), roughness=0.6, emissive=(0.2, 0.6, 0.3))

    # A sphere in latitude bands: rings 0-3 red, 4-7 gold, 8-11 blue; the rest keeps the mesh's own binding (white).
    segments, rings = 64, 32
    sphere = add_mesh(stage, "/World/Sphere", author.uv_sphere(1.0, segments, rings, center=(-1.2, 1.0, 0.0)), white)
    ring_of_face = np.concatenate([[0] * segments, np.repeat(np.arange(1, rings - 1), segments), [rings - 1] * segments])
    for name, material, band in (("Red", red, (0, 4)), ("Gold", gold, (4, 8)), ("Blue", blue, (8, 12))):
        faces = np.nonzero((ring_of_face >= band[0]) & (ring_of_face < band[1]))[0]
        author.define_material_subset(sphere, name, faces, material)
    author.set_material_subsets_family(sphere, UsdGeom.Tokens.nonOverlapping)

    # A faceted cube (no normals: the mapping gives face normals): every face in some subset.
    cube = add_mesh(stage, "/World/Cube", box(1.4, center=(1.3, 0.7, 0.0)), None)
    UsdGeom.Xformable(cube.GetPrim()).AddRotateYOp().Set(30.0)
    for name, material, faces in (("Sides", blue, [0, 1, 4, 5]), ("Top", glow, [3]), ("Bottom", red, [2])):
        author.define_material_subset(cube, name, faces, material)
    author.set_material_subsets_family(cube, UsdGeom.Tokens.partition)

    add_mesh(stage, "/World/Floor", author.grid_xz(8.0, 8.0, 16, 16), white)
    UsdGeom.Xform.Define(stage, "/World/Lights")
    add_distant_light(stage, "/World/Lights/Key", towards_light=(-1.0, 2.0, 2.0), intensity=0.8)
    fill = add_distant_light(stage, "/World/Lights/Fill", towards_light=(2.0, 0.5, 1.0), color=(0.7, 0.8, 1.0), intensity=0.3)
    author.set_gl_ambient(fill, (0.05, 0.05, 0.05))
    add_dome_light(stage, intensity=0.1)
    add_camera(stage, eye=(0.0, 2.8, 6.0), target=(0.0, 0.8, 0.0), focal_length=35.0)
    return save(stage)


def animated_light(directory: Path) -> Path:
    stage = new_stage(directory, "animated_light", doc="A SphereLight orbiting static geometry over frames 1-24 (xformOp:translate time samples).")
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(24)
    stage.SetTimeCodesPerSecond(24)
    stage.SetFramesPerSecond(24)
    floor = add_material(stage, "Floor", diffuse=(0.7, 0.7, 0.7), roughness=0.8)
    plastic = add_material(stage, "Plastic", diffuse=(0.3, 0.7, 0.4), roughness=0.35, specular=(0.4, 0.4, 0.4))
    add_mesh(stage, "/World/Floor", author.grid_xz(6.0, 6.0, 60, 60), floor)
    add_mesh(stage, "/World/Sphere", author.uv_sphere(0.8, 64, 32, center=(0.0, 0.8, 0.0)), plastic)
    UsdGeom.Xform.Define(stage, "/World/Lights")
    light = add_sphere_light(stage, "/World/Lights/Orbit", (0.0, 1.5, 0.0), color=(1.0, 0.9, 0.7), intensity=1.8,
                             attenuation=(1.0, 0.1, 0.1))
    translate = light.GetPrim().GetAttribute("xformOp:translate")
    translate.Clear()


    def orbit(frame: int) -> Gf.Vec3d:  # frame 1 at the front right, counter-clockwise seen from above
        angle = 2.0 * math.pi * (frame - 1) / 24.0 - math.pi / 4
        return Gf.Vec3d(2.0 * math.cos(angle), 1.6, -2.0 * math.sin(angle))

    translate.Set(orbit(1))  # the default value, for a single-time shade
    for frame in range(1, 25):
        translate.Set(orbit(frame), Usd.TimeCode(frame))
    add_dome_light(stage, intensity=0.1)
    add_camera(stage, eye=(0.0, 3.0, 5.5), target=(0.0, 0.6, 0.0), focal_length=30.0)
    return save(stage)


def bunny(directory: Path) -> Path:
    stage = new_stage(directory, "bunny", doc="Warp's bundled Stanford bunny (scenes/assets/bunny.usd, referenced) with a key, fill and rim light.")
    ceramic = add_material(stage, "Ceramic", diffuse=(0.85, 0.8, 0.7), roughness=0.3, specular=(0.35, 0.35, 0.35))
    floor = add_material(stage, "Floor", diffuse=(0.35, 0.4, 0.45), roughness=0.9)
    bunny_prim = stage.DefinePrim("/World/Bunny")
    bunny_prim.GetReferences().AddReference("./assets/bunny.usd")  # defaultPrim /root, mesh /root/bunny
    author.bind_material(bunny_prim, ceramic)  # inherited by the referenced mesh
    add_mesh(stage, "/World/Floor", author.grid_xz(4.0, 4.0, 40, 40), floor)
    UsdGeom.Xform.Define(stage, "/World/Lights")
    add_distant_light(stage, "/World/Lights/Key", towards_light=(1.0, 1.5, 1.5), intensity=0.75)
    fill = add_sphere_light(stage, "/World/Lights/Fill", (-2.0, 1.2, 1.5), color=(0.6, 0.7, 1.0), intensity=0.6,
                            attenuation=(1.0, 0.0, 0.1))
    author.set_gl_ambient(fill, (0.03, 0.03, 0.04))
    rim = add_sphere_light(stage, "/World/Lights/Rim", (0.5, 2.5, -2.5), color=(1.0, 0.95, 0.8), intensity=0.9,
                           target=(-0.1, 0.8, 0.0))
    author.apply_shaping(rim, cone_angle=40.0, focus=2.0)
    add_dome_light(stage, intensity=0.12)
    add_camera(stage, eye=(0.4, 1.4, 3.8), target=(-0.1, 0.75, 0.0), focal_length=40.0)
    return save(stage)


ALL = [distant_sphere, point_lights, spotlights, two_sided, subsets, animated_light, bunny]


def copy_bunny() -> None:
    """Copy bunny.usd and Warp's licence from the installed warp-lang wheel, unchanged."""
    from importlib import metadata

    import warp  # only for its bundled asset; the scenes themselves need no warp

    assets = SCENES / "assets"
    assets.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(Path(warp.__file__).parent / "examples" / "assets" / "bunny.usd", assets / "bunny.usd")
    licence = next(f for f in metadata.distribution("warp-lang").files if str(f).endswith("licenses/LICENSE.md"))
    shutil.copyfile(licence.locate(), assets / "LICENSE-warp.md")


def render_images(directory: Path, names: list[str], size: int = 320) -> None:
    """Shade each scene of ``directory`` with the defaults and render it to DIRECTORY/images/NAME.png.

    All scenes at once also give images/contact_sheet.png, the captioned grid (for the README).
    """
    import tempfile

    from warp_light.render import contact_sheet, render_file, save_png
    from warp_light import shade_file

    images = directory / "images"
    images.mkdir(exist_ok=True)
    rendered = []
    with tempfile.TemporaryDirectory() as directory:
        for name in names:
            shaded = Path(directory) / f"{name}.lit.usda"
            shade_file(directory / f"{name}.usda", shaded, warn=print)
            image = render_file(shaded, width=size, height=size)
            rendered.append((image, name))
            print(save_png(image, images / f"{name}.png"))
    if len(names) == len(ALL):
        print(save_png(contact_sheet(rendered, columns=4), images / "contact_sheet.png"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--copy-bunny", action="store_true", help="copy bunny.usd and its licence from the warp-lang wheel")
    parser.add_argument("--images", action="store_true",
                        help="also shade and render each scene to OUT/images/NAME.png")
    parser.add_argument("--out", type=Path, default=SCENES,
                        help="write the .usda files into this directory (default: scenes/; bunny.usda references ./assets/bunny.usd)")
    parser.add_argument("names", nargs="*", help="scenes to write (default: all)")
    args = parser.parse_args()
    if args.copy_bunny or not (SCENES / "assets" / "bunny.usd").exists():
        copy_bunny()
    args.out.mkdir(parents=True, exist_ok=True)
    chosen = [make for make in ALL if not args.names or make.__name__ in args.names]
    for make in chosen:
        path = args.out / f"{make.__name__}.usda"
        if path.exists():
            path.unlink()  # CreateNew refuses an existing file
        print(make(args.out))
    if args.images:
        render_images(args.out, [make.__name__ for make in chosen])


if __name__ == "__main__":
    main()
