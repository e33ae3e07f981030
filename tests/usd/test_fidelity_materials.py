"""Production UsdPreviewSurface networks come out as usdview shows them (issue 13): the metallic
workflow, primvar-driven colour, textures sampled per vertex.

Expected numbers are derived by hand from the authored values, texels and Storm's source, cited
per case (OpenUSD pxr/usdImaging/plugin/usdShaders/shaders/previewSurface.glslfx, the
UsdPreviewSurface specification), never by running the mapping.
"""

from __future__ import annotations

import pytest
from pxr import Usd

from warp_light.usd.materials import material_from_usd

approx = pytest.approx
DEFAULT = Usd.TimeCode.Default()


def mapped(stage, build, **inputs):
    return material_from_usd(build.preview_material(stage, "/M", **inputs), DEFAULT)


# --- B: the metallic workflow ----------------------------------------------------------------


def test_a_metal_has_no_diffuse_and_its_specular_is_its_colour(stage, build):
    """previewSurface.glslfx evaluateLight: "pure metals have no diffuse", d *= 1 - metallic;
    F0 = mix(R^2 c, c, 1) = c = mix(1, diffuseColor, 1) = diffuseColor."""
    gold = mapped(stage, build, diffuseColor=(1.0, 0.766, 0.336), metallic=1.0, roughness=0.5)
    assert gold.diffuse == approx((0.0, 0.0, 0.0, 1.0))
    assert gold.ambient == approx((0.0, 0.0, 0.0, 1.0))
    assert gold.specular == approx((1.0, 0.766, 0.336, 1.0))


def test_partly_metallic_diffuse_ambient_and_f0(stage, build):
    # metallic 0.25, ior 2: R = -1/3, R^2 = 1/9; c = 0.75 + 0.25 d; F0 = c (0.75 / 9 + 0.25)
    diffuse = (0.8, 0.4, 0.2)
    material = mapped(stage, build, diffuseColor=diffuse, metallic=0.25, ior=2.0, opacity=0.5)
    assert material.diffuse == approx((0.6, 0.3, 0.15, 0.5))
    assert material.ambient == approx((0.6, 0.3, 0.15, 1.0))
    expected = tuple((0.75 + 0.25 * d) * (0.75 / 9.0 + 0.25) for d in diffuse)
    assert material.specular[:3] == approx(expected)


def test_dielectric_f0_is_r_squared_grey(stage, build):
    # metallic 0: c = 1, F0 = R^2 = ((1 - 1.5) / 2.5)^2 = 0.04, diffuse untouched
    material = mapped(stage, build, diffuseColor=(0.5, 0.25, 0.125))
    assert material.specular == approx((0.04, 0.04, 0.04, 1.0))
    assert material.diffuse == approx((0.5, 0.25, 0.125, 1.0))


def test_the_specular_workflow_ignores_metallic(stage, build):
    # useSpecularWorkflow = 1: F0 = specularColor and no (1 - metallic) on the diffuse (Storm skips both)
    material = mapped(stage, build, useSpecularWorkflow=1, diffuseColor=(0.5, 0.5, 0.5), specularColor=(0.25, 0.5, 0.75), metallic=1.0)
    assert material.diffuse == approx((0.5, 0.5, 0.5, 1.0))
    assert material.ambient == approx((0.5, 0.5, 0.5, 1.0))
    assert material.specular == approx((0.25, 0.5, 0.75, 1.0))
