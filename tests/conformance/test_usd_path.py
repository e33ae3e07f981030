"""The Mesa comparison run through the USD path.

A stage whose lights and material are written here is shaded by the warp-light command; the
colours read back from its output are compared per vertex with Mesa's llvmpipe given the
same world-space GL parameters, derived by hand from what the stage says. The viewer is GL's
default eye (no camera), which is what Mesa's oracle supports.
"""

from __future__ import annotations

import math

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

from warp_light.cli import main
from warp_light.model import Light, LightModel, Material
from warp_light.usd.author import bind_material, define_preview_material

TOLERANCE = 1e-5 * 64 / 32  # as tests/conformance/test_mesa.py for exponents up to 64


def grid(size: int, z: float) -> tuple[np.ndarray, list[int], list[int]]:
    """A size x size grid of quads in the plane z, spanning [-2, 2]^2."""
    coordinates = np.linspace(-2.0, 2.0, size)
    points = np.array([(x, y, z) for y in coordinates for x in coordinates])
    indices = []
    for row in range(size - 1):
        for column in range(size - 1):
            first = row * size + column
            indices += [first, first + 1, first + size + 1, first + size]
    return points, [4] * ((size - 1) ** 2), indices


def write_stage(path) -> None:
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    stage.GetRootLayer().customLayerData = {"warpLight": {"ambient": Gf.Vec3f(0.1, 0.1, 0.15)}}
    points, counts, indices = grid(9, 0.0)
    mesh = UsdGeom.Mesh.Define(stage, "/World/Plane")
    mesh.AddTranslateOp().Set(Gf.Vec3d(0, 0, -4))
    mesh.GetPointsAttr().Set([Gf.Vec3f(*p) for p in points])
    mesh.GetFaceVertexCountsAttr().Set(counts)
    mesh.GetFaceVertexIndicesAttr().Set(indices)
    # a bumpy normal field, so that diffuse and specular vary over the plane
    normals = np.column_stack([0.4 * np.sin(points[:, 0]), 0.4 * np.cos(points[:, 1]), np.ones(len(points))])
    mesh.GetNormalsAttr().Set([Gf.Vec3f(*n) for n in normals])
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    mesh.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)  # authored normals count only without subdivision (as in usdview)

    material = define_preview_material(stage, "/World/Looks/Paint", {
        "diffuseColor": (0.6, 0.4, 0.2), "emissiveColor": (0.05, 0.0, 0.0), "useSpecularWorkflow": 1,
        "specularColor": (0.5, 0.5, 0.5),
        "roughness": 0.5,  # shininess 2 / 0.5^4 - 2 = 30
    })
    bind_material(mesh, material)

    key = UsdLux.DistantLight.Define(stage, "/World/Key")
    key.GetIntensityAttr().Set(0.6)
    key.AddRotateXYZOp().Set(Gf.Vec3f(-30, 20, 0))
    point = UsdLux.SphereLight.Define(stage, "/World/Point")
    point.GetColorAttr().Set(Gf.Vec3f(1.0, 0.8, 0.6))
    point.AddTranslateOp().Set(Gf.Vec3d(1, 1, -2))
    point.GetPrim().CreateAttribute("gl:attenuation", Sdf.ValueTypeNames.Float3, custom=True).Set(Gf.Vec3f(0.5, 0.2, 0.1))
    spot = UsdLux.SphereLight.Define(stage, "/World/Spot")
    spot.AddTranslateOp().Set(Gf.Vec3d(-1, 0, 0))
    spot.AddRotateXOp().Set(-10.0)  # -Z axis tilted: the cone's edge crosses the plane
    shaping = UsdLux.ShapingAPI.Apply(spot.GetPrim())
    shaping.CreateShapingConeAngleAttr().Set(25.0)
    shaping.CreateShapingFocusAttr().Set(4.0)
    for light in (key, spot):  # GL-authored lights (any gl:* attribute): the intensity is a GL colour
        light.GetPrim().CreateAttribute("gl:ambient", Sdf.ValueTypeNames.Color3f, custom=True).Set(Gf.Vec3f(0, 0, 0))
    stage.GetRootLayer().Save()


def expected_parameters():
    """The GL parameters the stage above maps to, derived by hand."""
    # DistantLight: +Z rotated by RotateXYZ(-30, 20, 0) (X first, then Y, row vectors).
    ax, ay = math.radians(-30), math.radians(20)
    z_after_x = np.array([0.0, -math.sin(ax), math.cos(ax)])
    towards_key = np.array([z_after_x[0] * math.cos(ay) + z_after_x[2] * math.sin(ay), z_after_x[1],
                            -z_after_x[0] * math.sin(ay) + z_after_x[2] * math.cos(ay)])
    key = Light(position=(*towards_key, 0.0), ambient=(0, 0, 0), diffuse=(0.6,) * 3, specular=(0.6,) * 3)
    point = Light(position=(1, 1, -2, 1), ambient=(0, 0, 0), diffuse=(1, 0.8, 0.6), specular=(1, 0.8, 0.6),
                  attenuation=(0.5, 0.2, 0.1))
    tilt = math.radians(-10)
    spot_axis = (0.0, math.sin(tilt), -math.cos(tilt))  # -Z rotated about X: RotateX(t) takes +Z to (0, -sin t, cos t)
    spot = Light(position=(-1, 0, 0, 1), ambient=(0, 0, 0), spot_direction=spot_axis, spot_cutoff=25.0, spot_exponent=4.0)
    material = Material(ambient=(0.6, 0.4, 0.2), diffuse=(0.6, 0.4, 0.2), specular=(0.5, 0.5, 0.5),
                        emission=(0.05, 0.0, 0.0), shininess=30.0)
    return [key, point, spot], material, LightModel(ambient=(0.1, 0.1, 0.15))


def test_cli_output_matches_mesa_per_vertex(tmp_path, mesa):
    source = tmp_path / "scene.usda"
    write_stage(source)
    output = tmp_path / "scene.lit.usda"
    assert main(["shade", str(source), "-o", str(output), "--precision", "fp32"]) == 0
    lit = Usd.Stage.Open(str(output))
    primvar = UsdGeom.Gprim(lit.GetPrimAtPath("/World/Plane")).GetDisplayColorPrimvar()
    assert primvar.GetInterpolation() == "vertex"
    colors = np.array(primvar.Get(), dtype=np.float64)

    points, _, _ = grid(9, 0.0)
    positions = points + (0, 0, -4)  # the mesh's translate
    normals = np.column_stack([0.4 * np.sin(points[:, 0]), 0.4 * np.cos(points[:, 1]), np.ones(len(points))])
    lights, material, model = expected_parameters()
    expected = mesa.mesa_shade(positions, normals, lights, material, model)[:, :3]
    difference = np.abs(colors - expected)
    assert difference.max() <= TOLERANCE, f"max |difference| {difference.max():.3g} at {np.unravel_index(difference.argmax(), difference.shape)}"
    # the scene exercises the terms: the spot's cone edge crosses the plane (some vertices lit by it,
    # some not), and specular is visible (a material without it gives other colours)
    without_spot = mesa.mesa_shade(positions, normals, lights[:2], material, model)[:, :3]
    in_cone = np.abs(expected - without_spot).max(axis=1) > 1e-3
    assert 0 < in_cone.sum() < len(in_cone)
    without_specular = mesa.mesa_shade(positions, normals, lights, material.replace(specular=(0, 0, 0)), model)[:, :3]
    assert np.abs(expected - without_specular).max() > 0.05
