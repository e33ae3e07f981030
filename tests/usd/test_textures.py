"""warp_light.usd.textures: UsdUVTexture decoded and sampled per vertex, against hand-derived texels.

Every expected value below is computed by hand from the texels written into the test image:
the sRGB decode from IEC 61966-2-1's formula, bilinear weights from GL's GL_LINEAR rule
(texel centres at (i + 0.5) / size, st = (0, 0) at the image's lower-left corner).
"""

from __future__ import annotations

import io
import os

import numpy as np
import pytest
from PIL import Image
from pxr import Sdf, Usd, UsdShade, UsdUtils

from warp_light.usd import textures

ASSETS = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "assets", "usd-wg")


def _srgb(value: float) -> float:
    return value / 12.92 if value <= 0.04045 else ((value + 0.055) / 1.055) ** 2.4


# A 2 x 2 RGB image, file rows top first: top row (t = 1) red, green; bottom row (t = 0) blue, white.
TOP_LEFT, TOP_RIGHT, BOTTOM_LEFT, BOTTOM_RIGHT = (200, 0, 0), (0, 100, 0), (0, 0, 50), (255, 255, 255)


def _png(pixels, sixteen_bit: bool = False) -> bytes:
    image = Image.fromarray(np.asarray(pixels, dtype=np.uint16 if sixteen_bit else np.uint8))
    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    return buffer.getvalue()


TWO_BY_TWO = [[TOP_LEFT, TOP_RIGHT], [BOTTOM_LEFT, BOTTOM_RIGHT]]


def test_srgb_to_linear_is_the_iec_formula():
    values = np.array([0.0, 0.04045, 0.5, 184 / 255, 1.0])
    np.testing.assert_allclose(textures.srgb_to_linear(values), [_srgb(v) for v in values], rtol=0, atol=1e-15)
    assert textures.srgb_to_linear(np.array([1.0]))[0] == pytest.approx(1.0, abs=1e-15)


def test_decode_flips_rows_and_decodes_srgb_for_8_bit_rgb_in_auto():
    image = textures.decode_image(_png(TWO_BY_TWO), "auto")
    assert image.srgb and image.texels.shape == (2, 2, 4)
    # row 0 is t = 0: the file's bottom row
    np.testing.assert_allclose(image.texels[0, 0], [_srgb(0), _srgb(0), _srgb(50 / 255), 1.0], atol=1e-15)
    np.testing.assert_allclose(image.texels[1, 0], [_srgb(200 / 255), 0.0, 0.0, 1.0], atol=1e-15)
    raw = textures.decode_image(_png(TWO_BY_TWO), "raw")
    assert not raw.srgb
    np.testing.assert_allclose(raw.texels[1, 1], [0.0, 100 / 255, 0.0, 1.0], atol=1e-15)


def test_auto_keeps_grey_and_16_bit_images_raw_and_srgb_forces_the_decode():
    grey = textures.decode_image(_png([[10, 20], [30, 40]]), "auto")
    assert not grey.srgb
    np.testing.assert_allclose(grey.texels[0, 1], [40 / 255] * 3 + [1.0], atol=1e-15)  # bottom right
    forced = textures.decode_image(_png([[10, 20], [30, 40]]), "sRGB")
    np.testing.assert_allclose(forced.texels[0, 1], [_srgb(40 / 255)] * 3 + [1.0], atol=1e-15)
    deep = textures.decode_image(_png([[0, 65535], [32768, 1000]], sixteen_bit=True), "auto")
    assert not deep.srgb
    np.testing.assert_allclose(deep.texels[1, 1, 0], 65535 / 65535, atol=1e-15)
    np.testing.assert_allclose(deep.texels[0, 0, 0], 32768 / 65535, atol=1e-15)


def test_rgba_alpha_stays_linear():
    image = textures.decode_image(_png([[(255, 128, 0, 128)]]), "auto")
    np.testing.assert_allclose(image.texels[0, 0], [1.0, _srgb(128 / 255), 0.0, 128 / 255], atol=1e-15)


def test_an_undecodable_file_is_a_value_error():
    with pytest.raises(ValueError, match="cannot decode"):
        textures.decode_image(b"v/1 not an image", "auto")


TEXELS = np.array([[[0.0], [1.0]], [[2.0], [3.0]]])  # row 0 (t = 0): 0, 1; row 1 (t = 1): 2, 3


@pytest.mark.parametrize("wrap", ["black", "clamp", "repeat", "mirror"])
def test_texel_centres_return_the_texel_in_every_wrap_mode(wrap):
    centres = np.array([[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75]])
    np.testing.assert_allclose(textures.sample_bilinear(TEXELS, centres, wrap, wrap)[:, 0], [0, 1, 2, 3], atol=1e-15)


def test_bilinear_weights_between_centres():
    # (0.5, 0.5): the mean of all four; (0.5, 0.25): halfway along the bottom row
    samples = textures.sample_bilinear(TEXELS, np.array([[0.5, 0.5], [0.5, 0.25], [0.375, 0.625]]), "clamp", "clamp")
    np.testing.assert_allclose(samples[:, 0], [1.5, 0.5, 0.25 * (0.75 * 0 + 0.25 * 1) + 0.75 * (0.75 * 2 + 0.25 * 3)], atol=1e-15)


def test_the_lower_left_corner_under_each_wrap_mode():
    """st = (0, 0), what an unconnected st samples (Storm): with a black border, a quarter of
    texel (0, 0); clamped, texel (0, 0); repeated, the mean of the four corner texels;
    mirrored, texel (0, 0) again (its mirror image is itself)."""
    corner = np.array([[0.0, 0.0]])
    assert textures.sample_bilinear(TEXELS + 4.0, corner, "black", "black")[0, 0] == pytest.approx(0.25 * 4.0, abs=1e-15)
    assert textures.sample_bilinear(TEXELS + 4.0, corner, "clamp", "clamp")[0, 0] == pytest.approx(4.0, abs=1e-15)
    assert textures.sample_bilinear(TEXELS, corner, "repeat", "repeat")[0, 0] == pytest.approx(1.5, abs=1e-15)
    assert textures.sample_bilinear(TEXELS + 4.0, corner, "mirror", "mirror")[0, 0] == pytest.approx(4.0, abs=1e-15)


def test_repeat_and_mirror_far_from_the_unit_square():
    st = np.array([[5.25, -2.75], [1e12 + 0.25, 0.25]])
    np.testing.assert_allclose(textures.sample_bilinear(TEXELS, st, "repeat", "repeat")[:, 0], [0.0, 0.0], atol=1e-12)
    # mirror: s = 1.25 is the mirror image of 0.75 (texel 1); t = 0.25 texel row 0
    np.testing.assert_allclose(textures.sample_bilinear(TEXELS, np.array([[1.25, 0.25]]), "mirror", "clamp")[:, 0], [1.0], atol=1e-15)
    np.testing.assert_allclose(textures.sample_bilinear(TEXELS, np.array([[-3.0, 9.0]]), "black", "black")[:, 0], [0.0], atol=0)


def _texture_stage(tmp_path, file: str, name: str = "scene", **inputs):
    stage = Usd.Stage.CreateNew(str(tmp_path / f"{name}.usda"))
    material = UsdShade.Material.Define(stage, "/Material")
    node = UsdShade.Shader.Define(stage, "/Material/Texture")
    node.CreateIdAttr("UsdUVTexture")
    node.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(file)
    for name, (value_type, value) in inputs.items():
        node.CreateInput(name, value_type).Set(value)
    stage.Save()
    return stage, material, node


def test_a_node_read_resolves_its_file_and_applies_scale_and_bias(tmp_path):
    (tmp_path / "textures").mkdir()
    (tmp_path / "textures" / "colours.png").write_bytes(_png(TWO_BY_TWO))
    stage, _, node = _texture_stage(
        tmp_path, "textures/colours.png",
        scale=(Sdf.ValueTypeNames.Float4, (2.0, 1.0, 1.0, 1.0)), bias=(Sdf.ValueTypeNames.Float4, (0.0, 0.5, 0.0, 0.0)),
        wrapS=(Sdf.ValueTypeNames.Token, "clamp"), wrapT=(Sdf.ValueTypeNames.Token, "clamp"),
        sourceColorSpace=(Sdf.ValueTypeNames.Token, "raw"),
    )
    texture = textures.read_uv_texture(node)
    assert texture.resolved.endswith(os.path.join("textures", "colours.png"))
    values = texture.sample(np.array([[0.25, 0.75], [0.0, 0.0]]), 2)
    np.testing.assert_allclose(values[0], [2 * 200 / 255, 0.5, 0.0, 1.0], atol=1e-15)  # top left: red
    np.testing.assert_allclose(values[1], [0.0, 0.5, 50 / 255, 1.0], atol=1e-15)  # clamped to bottom left: blue


def test_an_unreadable_file_gives_the_fallback_and_one_warning(tmp_path):
    (tmp_path / "broken.png").write_bytes(b"not a png")
    warnings: list[str] = []
    stage, _, node = _texture_stage(tmp_path, "broken.png", fallback=(Sdf.ValueTypeNames.Float4, (0.1, 0.2, 0.3, 1.0)))
    texture = textures.read_uv_texture(node)
    for _ in range(3):
        values = texture.sample(None, 4, warnings.append)
        np.testing.assert_array_equal(values, np.tile(np.float32([0.1, 0.2, 0.3, 1.0]), (4, 1)))  # float4: float32 values
    assert len(warnings) == 1 and "broken.png" in warnings[0] and "/Material/Texture" in warnings[0]
    missing_stage, _, missing_node = _texture_stage(tmp_path, "nowhere.png", name="missing")
    missing = textures.read_uv_texture(missing_node)
    assert missing.resolved == ""
    np.testing.assert_array_equal(missing.sample(None, 1), [[0.0, 0.0, 0.0, 1.0]])  # the spec's default fallback


def test_junk_inputs_are_repaired_with_a_warning(tmp_path):
    (tmp_path / "t.png").write_bytes(_png(TWO_BY_TWO))
    warnings: list[str] = []
    stage, _, node = _texture_stage(tmp_path, "t.png", wrapS=(Sdf.ValueTypeNames.Token, "spiral"),
                                scale=(Sdf.ValueTypeNames.Float4, (float("nan"), 1.0, 1.0, 1.0)))
    texture = textures.read_uv_texture(node, warnings.append)
    assert texture.wrap_s == "black" and texture.scale == (1.0, 1.0, 1.0, 1.0)
    assert any("inputs:wrapS" in w for w in warnings) and any("inputs:scale" in w for w in warnings)


def test_st_from_a_primvar_reader_and_its_fallback(tmp_path):
    (tmp_path / "t.png").write_bytes(_png(TWO_BY_TWO))
    stage, material, node = _texture_stage(tmp_path, "t.png")
    reader = UsdShade.Shader.Define(stage, "/Material/Reader")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("st")
    reader.CreateInput("fallback", Sdf.ValueTypeNames.Float2).Set((0.75, 0.25))
    node.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
    texture = textures.read_uv_texture(node)
    assert texture.st_primvar == "st" and texture.st_value == (0.75, 0.25)
    # no per-vertex st: the reader's fallback, bottom right = white
    np.testing.assert_allclose(texture.sample(None, 1)[0], [1.0, 1.0, 1.0, 1.0], atol=1e-12)


def test_textures_inside_a_usdz_package_are_read_through_the_resolver(tmp_path):
    (tmp_path / "t.png").write_bytes(_png(TWO_BY_TWO))
    stage, _, node = _texture_stage(tmp_path, "t.png", sourceColorSpace=(Sdf.ValueTypeNames.Token, "raw"))
    package = str(tmp_path / "package.usdz")
    assert UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(tmp_path / "scene.usda")), package)
    (tmp_path / "t.png").unlink()  # only the packaged copy is left
    packaged = Usd.Stage.Open(package)
    texture = textures.read_uv_texture(UsdShade.Shader(packaged.GetPrimAtPath("/Material/Texture")))
    assert "package.usdz[" in texture.resolved
    np.testing.assert_allclose(texture.sample(np.array([[0.75, 0.75]]), 1)[0], [0.0, 100 / 255, 0.0, 1.0], atol=1e-15)


@pytest.mark.skipif(not os.path.isdir(ASSETS), reason="shared/assets is beside the clone in CI")
def test_the_vehicle_kits_red_texture_decodes_to_its_srgb_value():
    stage = Usd.Stage.Open(os.path.join(ASSETS, "Vehicles", "USD_Mini_Car_Kit", "materials", "red.usda"))
    texture = textures.read_uv_texture(UsdShade.Shader(stage.GetPrimAtPath("/materials/redMaterial/redTexture")))
    # no st source and no authored wrap: constant over the mesh, its texel (clamp), not a
    # quarter of it against useMetadata's black border
    assert texture.st_primvar is None and texture.wrap_s == texture.wrap_t == "clamp"
    np.testing.assert_allclose(texture.sample(None, 2)[:, :3], [[_srgb(184 / 255), _srgb(55 / 255), _srgb(59 / 255)]] * 2,
                               atol=2e-3)  # JPEG: a uniform block may round by one level
    image = texture.image()
    assert image is not None and image.srgb
    # a uniform 32 x 32 JPEG of (184, 55, 59): clamped sampling anywhere gives its decode
    np.testing.assert_allclose(textures.sample_bilinear(image.texels, np.array([[0.5, 0.5]]), "clamp", "clamp")[0, :3],
                               [_srgb(184 / 255), _srgb(55 / 255), _srgb(59 / 255)], atol=1e-12)


@pytest.mark.parametrize("mode, color_space", [("RGBA", "auto"), ("RGB", "sRGB"), ("LA", "auto"), ("L", "raw")])
def test_an_8_bit_image_kept_as_codes_gives_the_per_texel_decode_and_its_mean(mode, color_space):
    # 300 x 301 texels: more than one step of the sequential channel sums
    codes = np.random.default_rng(7).integers(0, 256, (301, 300, len(mode)), dtype=np.uint8)
    image = Image.fromarray(codes[:, :, 0] if mode == "L" else codes, mode=mode)
    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    decoded = textures.decode_image(buffer.getvalue(), color_space)
    # the decode of every texel, written out: file rows top first, so texel row 0 is the last file row
    values = codes[::-1].astype(np.float64) / 255.0
    colours = values[:, :, :1] if mode in ("L", "LA") else values[:, :, :3]
    if decoded.srgb:
        colours = textures.srgb_to_linear(colours)
    rgb = np.repeat(colours, 3, axis=2) if colours.shape[2] == 1 else colours
    alpha = values[:, :, -1:] if mode in ("LA", "RGBA") else np.ones(values.shape[:2] + (1,))
    expected = np.concatenate([rgb, alpha], axis=2)
    assert decoded.srgb == (color_space == "sRGB" or (color_space == "auto" and mode in ("RGB", "RGBA")))
    np.testing.assert_array_equal(decoded.texels, expected)
    np.testing.assert_array_equal(decoded.mean, expected.reshape(-1, 4).mean(axis=0))  # the same sums, bit for bit
    rows, columns = np.array([0, 300, 17]), np.array([0, 299, 123])
    np.testing.assert_array_equal(decoded.at(rows, columns), expected[rows, columns])


def test_a_run_decodes_a_file_once_and_the_next_run_reads_it_again(tmp_path):
    path = tmp_path / "t.png"
    path.write_bytes(_png(TWO_BY_TWO))
    store = textures.ImageStore()
    srgb, raw = store.get(str(path), "sRGB"), store.get(str(path), "raw")
    assert store.get(str(path), "sRGB") is srgb and srgb.srgb and not raw.srgb
    assert raw.texels[1, 0, 0] == 200 / 255  # top left, red
    path.write_bytes(_png([[(10, 0, 0), TOP_RIGHT], [BOTTOM_LEFT, BOTTOM_RIGHT]]))
    assert store.get(str(path), "raw").texels[1, 0, 0] == 200 / 255  # one run: decoded once
    assert textures.ImageStore().get(str(path), "raw").texels[1, 0, 0] == 10 / 255  # a new run: read again
