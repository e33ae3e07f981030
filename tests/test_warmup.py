"""warmup: the kernels of call plans compiled ahead of time, then reported cached.

``kernel_cache.warmup`` (``warp_light.warmup``) and ``warp-light warmup SCENE``: each distinct
kernel (CallPlan.kernel_name) once, and afterwards Warp's kernel cache holds it
(kernel_status, which inspect --kernel-cache reports), and a shade call launches that kernel.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import warp_light as wl
from warp_light import cli, kernel_cache

REPO = Path(__file__).resolve().parents[1]

LIGHT = wl.Light(position=(1.0, 2.0, 3.0, 1.0), diffuse=(0.9, 0.8, 0.7, 1.0), specular=(0.5, 0.5, 0.5, 1.0))
MATERIAL = wl.Material(shininess=12.0)
MODEL = wl.LightModel()


def test_warmup_makes_each_distinct_kernel_once_and_reports_it_cached():
    plans = [wl.plan_call([LIGHT], MATERIAL, MODEL, vertex_count=count) for count in (10, 300, 1000)]
    assert len({plan.kernel_name for plan in plans}) == 1  # small calls share the key's kernel
    warmed = wl.warmup(plans)
    assert [w.kernel for w in warmed] == [plans[0].kernel_name]
    assert warmed[0].key == str(plans[0]) and warmed[0].seconds >= 0.0
    assert kernel_cache.kernel_status(plans[0]).cached
    again = wl.warmup(plans[:1])
    assert again[0].was_cached
    positions = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, -1.0]])
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    np.testing.assert_allclose(wl.shade(positions, normals, [LIGHT], MATERIAL, MODEL),
                               wl.shade_reference(positions, normals, [LIGHT], MATERIAL, MODEL).color, atol=1e-5)


def test_warmup_rejects_what_is_not_a_plan():
    with pytest.raises(TypeError, match=r"plans\[1\] must be a CallPlan"):
        wl.warmup([wl.plan_call([LIGHT], MATERIAL, MODEL, vertex_count=1), "plan"])


def test_the_warmup_command_compiles_the_kernels_shade_launches(capsys):
    from warp_light.pipeline import stage_engine_calls
    from warp_light.usd.stage import open_stage

    scene = REPO / "scenes" / "distant_sphere.usda"
    assert cli.main(["warmup", str(scene)]) == 0
    printed = capsys.readouterr().out.splitlines()
    plans = {call.plan.kernel_name: call.plan for call in stage_engine_calls(open_stage(str(scene)), None)}
    assert len(printed) == len(plans) >= 1
    for name, plan in plans.items():
        assert any(f"({name}):" in line for line in printed)
        assert kernel_cache.kernel_status(plan).cached
