"""shade_file's opacity primvar over frames: written where some frame's alpha is below 1, not where every frame is opaque
(the shader's one-pass opacity check, carried to the writer as MeshColors.opaque)."""

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdLux, Vt

from warp_light.pipeline.shade import _both, shade_file


def _scene(path, opacities: dict | None):
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(3)
    for name, animated in (("Opaque", None), ("Fading", opacities)):
        mesh = UsdGeom.Mesh.Define(stage, f"/World/{name}")
        mesh.CreatePointsAttr(Vt.Vec3fArray([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]))
        mesh.CreateFaceVertexCountsAttr([4])
        mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
        mesh.CreateNormalsAttr(Vt.Vec3fArray([(0, 0, 1)] * 4))
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        if animated is not None:
            primvar = mesh.CreateDisplayOpacityPrimvar(UsdGeom.Tokens.constant)
            for time, value in animated.items():
                primvar.Set(Vt.FloatArray([value]), time)
    light = UsdLux.SphereLight.Define(stage, "/World/Light")
    light.AddTranslateOp().Set((0.5, 0.5, 3.0))
    stage.GetRootLayer().Save()
    return str(path)


def _opacity_samples(output: str, mesh: str):
    layer = Sdf.Layer.FindOrOpen(output)
    spec = layer.GetAttributeAtPath(f"/World/{mesh}.primvars:displayOpacity")
    if spec is None:
        return None
    times = layer.ListTimeSamplesForPath(spec.path)
    if not times:
        return {None: np.asarray(spec.default).tolist()}
    return {time: np.asarray(layer.QueryTimeSample(spec.path, time)).tolist() for time in times}


@pytest.mark.parametrize("extension", [".usda", ".usdc"])
def test_an_alpha_below_one_in_one_frame_writes_every_frame_and_an_opaque_mesh_none(tmp_path, extension):
    scene = _scene(tmp_path / f"in{extension}", {1: 1.0, 2: 0.5, 3: 1.0})
    output = str(tmp_path / f"out{extension}")
    shade_file(scene, output, frames="1:3")
    assert _opacity_samples(output, "Opaque") is None
    # GL's alpha is the diffuse alpha: the displayOpacity of that frame, per vertex
    assert _opacity_samples(output, "Fading") == {1.0: [1.0] * 4, 2.0: [0.5] * 4, 3.0: [1.0] * 4}


def test_opaque_in_every_frame_writes_one_constant_and_an_alpha_below_one_its_values(tmp_path):
    scene = _scene(tmp_path / "in.usda", {1: 1.0, 3: 1.0})
    # opaque: one constant 1 over the input's opacity (usd.write._author_opaque), no per-vertex values
    shade_file(scene, str(tmp_path / "opaque.usda"), frames="1:3")
    assert _opacity_samples(str(tmp_path / "opaque.usda"), "Fading") == {None: [1.0]}
    shade_file(scene, str(tmp_path / "one.usda"), time=2)  # one time: the same check
    assert _opacity_samples(str(tmp_path / "one.usda"), "Fading") == {None: [1.0]}
    low = _scene(tmp_path / "low.usda", {1: 0.25})
    shade_file(low, str(tmp_path / "low_out.usda"), time=1)
    assert _opacity_samples(str(tmp_path / "low_out.usda"), "Fading") == {None: [0.25] * 4}


def test_both_checks_known_or_not():
    assert _both(True, True) is True
    assert _both(True, False) is False and _both(None, False) is False and _both(False, None) is False
    assert _both(True, None) is None and _both(None, None) is None
