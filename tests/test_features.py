"""FeatureKey (warp_light.features): the bits of hand-built configurations, and kernel reuse."""

from __future__ import annotations

import glob
import os

import numpy as np
import pytest

import warp_light as wl
from warp_light import kernels
from warp_light.kernels import kernel as kernel_module
from warp_light import plan as plan_module
from warp_light.features import MAX_UNROLLED_LIGHTS, FeatureKey, LightBits

SHINY = wl.Material(specular=(0.5, 0.5, 0.5), shininess=10.0)


def bits(**on) -> LightBits:
    values = dict(directional=False, positional=False, spot=False, attenuation=False, ambient=False, diffuse=False, specular=False)
    values.update(on)
    return LightBits(**values)


def test_gl_defaults():
    # LIGHT0 (directional, diffuse and specular 1, ambient 0) on the default material (no
    # specular): only the diffuse term is on; a_cm a_cs = 0.04 is non-zero.
    key = wl.feature_key([wl.Light()], wl.Material(), wl.LightModel())
    assert key == FeatureKey(
        precision="fp32",
        emission=False,
        global_ambient=True,
        local_viewer=False,
        separate_specular=False,
        back=False,
        indexed_material=False,
        vertex_color=False,
        split=False,
        light_loop=False,
        lights=(bits(directional=True, diffuse=True),),
    )


def test_light_kinds_spot_and_attenuation():
    lights = [
        wl.Light(position=(1, 2, 3, 1)),  # positional, attenuation (1, 0, 0): constant 1
        wl.Light(position=(1, 2, 3, 1), attenuation=(1, 0.1, 0)),
        wl.Light(position=(0, 0, 1, 0), attenuation=(1, 1, 1)),  # directional: never attenuated
        wl.Light(position=(0, 0, 1, 0), spot_cutoff=45.0),  # a directional spotlight
        wl.Light(position=(0, 0, 1, 2), spot_cutoff=90.0, spot_exponent=3.0, ambient=(0.1, 0, 0)),
    ]
    key = wl.feature_key(lights, wl.Material(), wl.LightModel())
    assert key.lights == (
        bits(positional=True, diffuse=True),
        bits(positional=True, attenuation=True, diffuse=True),
        bits(directional=True, diffuse=True),
        bits(directional=True, spot=True, diffuse=True),
        bits(positional=True, spot=True, ambient=True, diffuse=True),
    )


def test_exactly_zero_products_are_off_and_dead_lights_dropped():
    material = wl.Material(ambient=(0, 0, 0.5), diffuse=(1, 0, 0), specular=(0, 1, 0))
    lights = [
        wl.Light(ambient=(0.5, 0.5, 0), diffuse=(0, 1, 1), specular=(1, 0, 1)),  # every product zero: dropped
        wl.Light(ambient=(0, 0, 1), diffuse=(0, 1, 1), specular=(0, 1e-30, 0)),  # ambient, specular
    ]
    key = wl.feature_key(lights, material, wl.LightModel(ambient=(1, 1, 0)))
    assert key.lights == (bits(directional=True, ambient=True, specular=True),)
    assert not key.global_ambient  # a_cm * a_cs = (0, 0, 0.5) * (1, 1, 0) = 0
    assert not key.emission


def test_viewer_and_separate_specular_only_matter_with_specular():
    model = wl.LightModel(local_viewer=True, separate_specular=True)
    dull = wl.feature_key([wl.Light()], wl.Material(), model)
    assert not dull.local_viewer and not dull.separate_specular
    assert dull == wl.feature_key([wl.Light()], wl.Material(), wl.LightModel())
    shiny = wl.feature_key([wl.Light()], SHINY, model)
    assert shiny.local_viewer and shiny.separate_specular
    assert shiny.lights == (bits(directional=True, diffuse=True, specular=True),)


def test_material_modes_and_back():
    front = [wl.Material(), SHINY.replace(emission=(0.1, 0, 0))]
    key = wl.feature_key([wl.Light()], front, has_material_index=True)
    assert key.indexed_material and not key.vertex_color
    assert key.emission  # some material emits
    assert key.lights == (bits(directional=True, diffuse=True, specular=True),)  # union over materials

    # back=True takes the back material's bits.
    back = wl.feature_key([wl.Light()], front, back=True, back_material=wl.Material(diffuse=(0, 0, 0)), has_material_index=True)
    assert back.back and not back.indexed_material and back.lights == ()

    # Vertex colours replace a_cm and d_cm: the light's own ambient/diffuse decide.
    material = wl.Material(ambient=(0, 0, 0), diffuse=(0, 0, 0))
    coloured = wl.feature_key([wl.Light(ambient=(0.2, 0.2, 0.2))], material, has_vertex_color=True)
    assert coloured.vertex_color and coloured.global_ambient
    assert coloured.lights == (bits(directional=True, ambient=True, diffuse=True),)

    with pytest.raises(ValueError, match="material_index .* is required"):
        wl.feature_key([wl.Light()], front)


def test_many_lights_loop_over_the_union():
    lights = [wl.Light(position=(i, 0, 1, 1)) for i in range(MAX_UNROLLED_LIGHTS)]
    assert not wl.feature_key(lights).light_loop
    lights = lights + [wl.Light(position=(0, 0, 1, 0), spot_cutoff=30.0, specular=(0, 0, 0))] * 4
    key = wl.feature_key(lights, SHINY)
    assert key.light_loop
    assert key.lights == (bits(directional=True, positional=True, spot=True, diffuse=True, specular=True),)
    assert "light_loop" in key.tag and "DP-spot-DS" in key.tag


def test_precision_and_split():
    key = wl.feature_key([wl.Light()], precision="fp16", split=True)
    assert key.precision == "fp16" and key.split
    with pytest.raises(ValueError, match="precision must be one of fp16, fp32, fp64"):
        wl.feature_key([wl.Light()], precision="half")


def test_key_is_frozen_hashable_and_printable():
    key = wl.feature_key([wl.Light(spot_cutoff=20)], SHINY)
    same = wl.feature_key([wl.Light(spot_cutoff=20)], SHINY)
    assert key == same and hash(key) == hash(same) and len({key, same}) == 1
    with pytest.raises(AttributeError):
        key.back = True  # type: ignore[misc]
    assert repr(key).startswith("FeatureKey(precision='fp32'")
    assert key.tag == "fp32[global_ambient](D-spot-DS)"


def small_plan(lights, material=wl.Material(), model=wl.LightModel(), **options):
    return wl.plan_call(lights, material, model, vertex_count=4, **options)


def test_equal_keys_share_one_kernel(monkeypatch):
    # Different colours, positions and cutoffs, the same terms: one kernel.
    first = small_plan([wl.Light(position=(1, 2, 3, 1), diffuse=(0.3, 0.1, 0.2), spot_cutoff=30.0)])
    second = small_plan([wl.Light(position=(-4, 0, 1, 2), diffuse=(1, 1, 1), spot_cutoff=75.0)])
    assert first.key == second.key and first.kernel_name == second.kernel_name
    assert kernels.kernel_for(first) is kernels.kernel_for(second)
    other = small_plan([wl.Light(position=(1, 2, 3, 1), diffuse=(0.3, 0.1, 0.2))])
    assert other.kernel_name != first.kernel_name
    assert kernels.kernel_for(other) is not kernels.kernel_for(first)

    # The engine runs the plan's cached kernel: a second call with an equal key generates nothing.
    positions, normals = np.zeros((4, 3)), np.tile([0.0, 0.0, 1.0], (4, 1))
    wl.shade(positions, normals, [wl.Light(position=(1, 2, 3, 1), spot_cutoff=30.0)])
    generated = []
    monkeypatch.setattr(kernel_module, "_generate", lambda *arguments: generated.append(arguments))
    wl.shade(positions + 1.0, normals, [wl.Light(position=(7, 2, 3, 1), spot_cutoff=50.0, diffuse=(0.5, 0.5, 0.5))])
    assert generated == []


def generated_source(plan) -> str:
    """The C++ Warp generated for a plan's kernel (from Warp's kernel cache)."""
    import warp as wp

    kernel = kernels.kernel_for(plan)
    wp.load_module(kernel.module, device="cpu")
    files = glob.glob(os.path.join(wp.config.kernel_cache_dir, f"wp_{kernel.module.name}_*", "*.cpp"))
    if not files:
        pytest.skip(f"Warp {wp.__version__} keeps no generated source in {wp.config.kernel_cache_dir}")
    with open(files[0]) as source:
        return source.read()


def test_switched_off_terms_are_not_compiled():
    # Powers appear only for the spot exponent and the specular term that are on.
    plain = small_plan([wl.Light(position=(1, 2, 3, 1))])
    spot = small_plan([wl.Light(position=(1, 2, 3, 1), spot_cutoff=30.0)])
    spot_specular = small_plan([wl.Light(position=(1, 2, 3, 1), spot_cutoff=30.0)], SHINY)
    # (one wp::pow per power: Warp writes the kernel's per-lane loops as C++ loops, not one
    # copy per lane; kernels.MODULE_OPTIONS' max_unroll)
    counts = [generated_source(plan).count("wp::pow(") for plan in (plain, spot, spot_specular)]
    assert counts == [0, 1, 2]


# --------------------------------------------------------------------------------------
# Call plans (warp_light.plan)

SPOT = wl.Light(position=(2, 3, 4, 1), spot_cutoff=60.0, spot_exponent=3.0, specular=(0.7, 0.7, 0.7))


def test_str_of_a_key_is_its_tag():
    key = wl.feature_key([wl.Light(spot_cutoff=20)], SHINY, approx="pow-table")
    assert str(key) == key.tag == "fp32[global_ambient](D-spot-DS)~pow-table"
    assert str(small_plan([wl.Light(spot_cutoff=20)], SHINY, approx="pow-table")) == key.tag


def test_feature_key_is_the_plans_key():
    lights = [SPOT, wl.Light(diffuse=(0, 0, 0), specular=(0, 0, 0)), wl.Light(position=(0, 1, 0, 0))]
    materials = [SHINY, wl.Material(emission=(0.1, 0, 0))]
    for options in (
        {},
        {"back": True, "back_material": wl.Material(specular=(1, 1, 1), shininess=5)},
        {"has_vertex_color": True, "precision": "fp64", "split": True},
        {"specialize": False, "approx": "pow-squaring,infinite-viewer"},
        {"approx": "half-storage"},
    ):
        plan = wl.plan_call(lights, materials, wl.LightModel(local_viewer=True), vertex_count=10, has_material_index=True, **options)
        assert wl.feature_key(lights, materials, wl.LightModel(local_viewer=True), has_material_index=True, **options) == plan.key
    assert plan.key.precision == "fp16" and plan.lane_width == 16
    infinite = wl.plan_call(lights, SHINY, wl.LightModel(local_viewer=True), vertex_count=1, approx="infinite-viewer")
    assert not infinite.model.local_viewer and not infinite.key.local_viewer  # the model in effect
    assert infinite.lights == (SPOT, lights[2])  # the black light is dropped


def test_large_calls_bake_their_exponents():
    small = wl.plan_call([SPOT], SHINY, wl.LightModel(), vertex_count=plan_module.BAKE_THRESHOLD - 1)
    large = wl.plan_call([SPOT], SHINY, wl.LightModel(), vertex_count=plan_module.BAKE_THRESHOLD)
    assert small.exponents is None and large.exponents == (10, (3,))
    assert small.key == large.key and small.batch_key == large.batch_key
    assert small.kernel_name != large.kernel_name
    assert str(large) == f"{large.key.tag} exponents=(10, (3,))"
    # nothing bakeable: the large call shares the small call's kernel
    fraction = wl.plan_call([SPOT.replace(spot_exponent=2.5)], SHINY.replace(shininess=200.0), wl.LightModel(), vertex_count=10**6)
    assert fraction.exponents is None
    table = wl.plan_call([SPOT], SHINY, wl.LightModel(), vertex_count=10**6, approx="pow-table")
    assert table.exponents is None  # a table lookup has no squaring chain


def test_plan_call_names_bad_arguments():
    with pytest.raises(TypeError, match="vertex_count must be an integer"):
        wl.plan_call([SPOT], SHINY, wl.LightModel(), vertex_count=3.0)
    with pytest.raises(ValueError, match="vertex_count must be >= 0"):
        wl.plan_call([SPOT], SHINY, wl.LightModel(), vertex_count=-1)
    with pytest.raises(TypeError, match="back must be a bool"):
        wl.plan_call([SPOT], SHINY, wl.LightModel(), vertex_count=3, back="yes")
    with pytest.raises(TypeError, match=r"lights\[1\] must be a Light"):
        wl.plan_call([SPOT, "sun"], SHINY, wl.LightModel(), vertex_count=3)
    with pytest.raises(TypeError, match="model must be a LightModel"):
        wl.plan_call([SPOT], SHINY, None, vertex_count=3)
    with pytest.raises(TypeError, match=r"back_material\[0\] must be a Material"):
        wl.plan_call([SPOT], SHINY, wl.LightModel(), vertex_count=3, back=True, back_material=["red"])


def test_merge_plans_merges_materials_and_decides_the_exponents_for_the_total():
    red, green = SHINY.replace(diffuse=(1, 0, 0)), SHINY.replace(diffuse=(0, 1, 0))
    half = plan_module.BAKE_THRESHOLD // 2
    first = wl.plan_call([SPOT], red, wl.LightModel(), vertex_count=half)
    second = wl.plan_call([SPOT], [green, red], wl.LightModel(), vertex_count=half, has_material_index=True)
    assert first.batch_key == second.batch_key and first.exponents is None
    merged, maps = wl.merge_plans([first, second])
    assert merged.materials == (red, green) and [m.tolist() for m in maps] == [[0], [1, 0]]
    assert merged == wl.plan_call([SPOT], [red, green], wl.LightModel(), vertex_count=2 * half, has_material_index=True)
    assert merged.exponents == (10, (3,))  # the total reaches BAKE_THRESHOLD
    alone, (identity,) = wl.merge_plans([first])
    assert alone == first and identity.tolist() == [0]
    other = wl.plan_call([SPOT.replace(spot_cutoff=180.0)], red, wl.LightModel(), vertex_count=4)
    with pytest.raises(ValueError, match="batch keys differ"):
        wl.merge_plans([first, other])


def test_two_side_changes_no_plan():
    # The engine shades one side per call (back=True for the back): GL_LIGHT_MODEL_TWO_SIDE
    # is the caller's choice of sides, so it takes no part in the plan, its kernel or batch.
    model = wl.LightModel(local_viewer=True, viewer_direction=(1, 2, 3))
    for back in (False, True):
        one = wl.plan_call([SPOT], SHINY, model, vertex_count=plan_module.BAKE_THRESHOLD, back=back)
        two = wl.plan_call([SPOT], SHINY, model.replace(two_side=True), vertex_count=plan_module.BAKE_THRESHOLD, back=back)
        assert two == one and two.kernel_name == one.kernel_name and two.batch_key == one.batch_key
        assert not two.model.two_side and two.model.viewer_direction == model.viewer_direction  # bit for bit
    assert wl.LightModel(two_side=True).one_sided() == wl.LightModel()
