"""docs/gallery.md: real assets shaded with warp-light's default options, beside their own reference images.

Each asset of ../shared/assets (the USD Working Group's assets: the Vehicles kit, the Teapot,
RoughnessTest, AlphaBlendSortTest) and of Warp's wheel (warp/examples/assets) is shaded with
``warp_light.shade_file`` and no option at all, then drawn with the preview renderer
(``warp_light.render``: GL's framebuffer values, no transfer function) from a three-quarter
view. Where the asset ships a reference image (usd-wg screenshots and thumbnails), a
downscaled copy is shown beside it. Only these small PNGs are written (docs/images/gallery/);
the assets stay in shared/.

    python tools/make_gallery.py            # writes docs/gallery.md and docs/images/gallery/*.png
    python tools/make_gallery.py --out DIR  # somewhere else (DIR/gallery.md, DIR/images/gallery/)

``make_gallery(out_dir)`` is the function tools/make_docs.py can call.
"""

from __future__ import annotations

import argparse
import datetime
import math
import platform
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"
#: shared/ sits beside the clone (in CI too); /work/shared in this workplace.
ASSETS = next((c for c in (REPO.parent / "shared" / "assets", Path("/work/shared/assets")) if c.is_dir()),
              REPO.parent / "shared" / "assets")
IMAGE_SIZE = 320


@dataclass(frozen=True)
class GalleryEntry:
    """One asset of the gallery.

    Attributes:
        slug: the image file stem.
        title: the caption.
        source: "usd-wg" (a path under shared/assets/usd-wg) or "warp" (under warp/examples/assets).
        path: the USD file, relative to its source.
        licence: the asset's licence, as its own files state it.
        reference: the reference image shipped with the asset (relative to its source), or "".
        reference_caption: what the reference image is.
        eye: the direction from the asset's centre towards the render's eye, world space.
        note: what to look for, one sentence.
    """

    slug: str
    title: str
    source: str
    path: str
    licence: str
    reference: str = ""
    reference_caption: str = ""
    eye: tuple[float, float, float] = (0.5, 0.35, 1.0)
    note: str = ""


_KIT_NOTE = ("Colours from the kit's UsdUVTexture JPEGs (solid colours). No primvar reader feeds their st, so each "
             "is one colour over its mesh: its texel, sRGB-decoded (docs/usd-to-gl.md, constant st; Storm today would "
             "blend a quarter of it with useMetadata's black border); faces turned away from the headlight (+Z) get "
             "the ambient only.")

VEHICLES = "Vehicles/USD_Mini_Car_Kit/assets/vehicles"
ENTRIES = [
    GalleryEntry("tractor", "USD Mini Car Kit: tractor", "usd-wg", f"{VEHICLES}/tractor/asset/tractorFullAsset.usda",
                 "CC0 (Vehicles/readme.md)", "Vehicles/Screenshots/TractorUSDView.png", "usdview (the kit's screenshot)",
                 eye=(0.45, 0.35, 1.0), note=_KIT_NOTE),
    GalleryEntry("formula", "USD Mini Car Kit: formula", "usd-wg", f"{VEHICLES}/formula/asset/formulaFullAsset.usda",
                 "CC0 (Vehicles/readme.md)", "Vehicles/Screenshots/FormulaUSDView-Normal.png", "usdview (the kit's screenshot)",
                 eye=(0.45, 0.35, 1.0), note=_KIT_NOTE),
    GalleryEntry("van", "USD Mini Car Kit: van", "usd-wg", f"{VEHICLES}/van/asset/vanFullAsset.usda",
                 "CC0 (Vehicles/readme.md)", "Vehicles/Screenshots/VanTractorUSDView.png", "usdview, van and tractor (the kit's screenshot)",
                 eye=(0.45, 0.35, 1.0), note=_KIT_NOTE),
    GalleryEntry("teapot", "Teapot (Utah, CeramicLimeGreen)", "usd-wg", "Teapot/Teapot.usd", "CC0 (Teapot/README.md)",
                 "Teapot/thumbnails/Teapot.png", "the asset's thumbnail",
                 note="Its default variants (Utah, CeramicLimeGreen): a constant lime-green UsdPreviewSurface, lit by "
                      "the headlight without saturation."),
    GalleryEntry("fancy_teapot", "Teapot: FancyTeapot geometry", "usd-wg", "Teapot/geo/FancyTeapot.usd", "CC0 (Teapot/README.md)",
                 "Teapot/screenshots/FancyTeapot.png", "the asset's screenshot (its shading variants)",
                 note="The geometry layer alone: its porcelain materials' textures drive roughness (their mean, warned) "
                      "and the diffuse colour."),
    GalleryEntry("roughness", "RoughnessTest (usdz)", "usd-wg", "RoughnessTest/RoughnessTest.usdz",
                 "Apache-2.0 (usd-wg/LICENSE)", eye=(0.0, -0.8, 1.0),
                 note="Z-up; metallic 0.6 over the fallback diffuse 0.18: little diffuse left (Storm's metallic "
                      "workflow), and GL has no environment to reflect; the roughness textures can only give their mean."),
    GalleryEntry("alpha_blend", "AlphaBlendSortTest", "usd-wg", "AlphaBlendSortTest/AlphaBlendSortTest.usda",
                 "Apache-2.0 (usd-wg/LICENSE)", eye=(0.2, 1.0, 0.6),
                 note="Three horizontal shadow quads seen from above: the headlight (+Z) grazes them, so only the "
                      "ambient term lights them; their opacity textures give the alpha per vertex."),
    GalleryEntry("bunny", "Warp: bunny", "warp", "bunny.usd", "Apache-2.0 (warp-lang's wheel)"),
    GalleryEntry("bear", "Warp: bear", "warp", "bear.usd", "Apache-2.0 (warp-lang's wheel)"),
    GalleryEntry("rocks", "Warp: rocks", "warp", "rocks.usd", "Apache-2.0 (warp-lang's wheel)"),
]


def _source_root(source: str) -> Path:
    if source == "warp":
        import warp

        return Path(warp.__file__).parent / "examples" / "assets"
    return ASSETS / "usd-wg"


def view_camera(points: np.ndarray, eye: tuple[float, float, float], vertical_fov_degrees: float = 35.0):
    """A perspective camera looking at the bounds' centre from ``eye`` (a direction), fitting the bounding sphere."""
    from warp_light.usd.render_input import RenderCamera

    low, high = (points.min(axis=0), points.max(axis=0)) if points.shape[0] else (np.full(3, -1.0), np.full(3, 1.0))
    center = (low + high) / 2
    radius = max(float(np.linalg.norm(high - low)) / 2, 1e-6)
    back = np.asarray(eye, dtype=np.float64)
    back = back / np.linalg.norm(back)
    world_up = np.array([0.0, 1.0, 0.0]) if abs(back[1]) < 0.95 else np.array([0.0, 0.0, -1.0])
    right = np.cross(world_up, back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    half_angle = math.radians(vertical_fov_degrees) / 2
    distance = radius / math.sin(half_angle)
    tangent = math.tan(half_angle)
    return RenderCamera(position=tuple(center + distance * back), axes=np.array([right, up, back]), projection="perspective",
                        window=(-tangent, tangent, -tangent, tangent), near=max(distance - radius, 0.0) * 0.5)


def _z_up_eye(stage, eye):
    """The entry's eye direction as given for a Y-up stage, turned for a Z-up stage (Y up -> Z up)."""
    from pxr import UsdGeom

    if str(UsdGeom.GetStageUpAxis(stage)) == "Z" and eye[2] > 0 and eye[1] >= 0:
        return (eye[0], -eye[2], eye[1])
    return eye


def _downscaled(source: Path, target: Path, width: int) -> None:
    from PIL import Image

    with Image.open(source) as image:
        image = image.convert("RGB")
        height = max(1, round(image.height * width / image.width))
        image.resize((width, height), Image.LANCZOS).save(target, optimize=True)


@dataclass
class GalleryResult:
    entry: GalleryEntry
    image: str
    reference: str
    meshes: int
    vertices: int
    saturated: float  # share of lit colours with a channel at 1
    warnings: list


def render_entry(entry: GalleryEntry, images: Path, size: int = IMAGE_SIZE) -> GalleryResult:
    """Shade one asset with the default options, render it and copy its reference image."""
    from pxr import Usd, UsdGeom

    import warp_light as wl
    from warp_light.render import render, save_png
    from warp_light.usd.render_input import read_render_input

    source = _source_root(entry.source) / entry.path
    messages: list[str] = []
    with tempfile.TemporaryDirectory() as scratch:
        lit_path = Path(scratch) / f"{entry.slug}.lit.usda"
        summary = wl.shade_file(source, lit_path, warn=messages.append)
        lit = Usd.Stage.Open(str(lit_path))
        colours = [np.asarray(UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor").Get(), dtype=np.float64)
                   for prim in lit.Traverse() if lit.GetRootLayer().GetAttributeAtPath(f"{prim.GetPath()}.primvars:displayColor")]
        rows = np.concatenate(colours) if colours else np.zeros((0, 3))
        saturated = float(np.mean((rows >= 1.0).any(axis=1))) if rows.shape[0] else 0.0
        scene = read_render_input(lit)
        scene = replace(scene, camera=view_camera(scene.points, _z_up_eye(lit, entry.eye)))
        image = render(scene, size, size)
    image_name = f"{entry.slug}.png"
    save_png(image, images / image_name)
    reference_name = ""
    if entry.reference:
        reference_name = f"{entry.slug}_reference.png"
        _downscaled(_source_root(entry.source) / entry.reference, images / reference_name, size)
    return GalleryResult(entry, image_name, reference_name, summary.meshes, summary.vertices, saturated, messages)


def _kinds(messages: list[str]) -> list[str]:
    """The distinct kinds of warnings (the text after the prim path), most frequent first."""
    kinds: dict[str, int] = {}
    for message in messages:
        text = message.split(": ", 2)[-1] if message.startswith("/") else message.split(": ", 1)[-1]
        text = text.split(" (")[0]
        kinds[text] = kinds.get(text, 0) + 1
    return [f"{text}{f' (x{count})' if count > 1 else ''}" for text, count in sorted(kinds.items(), key=lambda kv: -kv[1])]


def write_markdown(results: list[GalleryResult], path: Path) -> None:
    lines = [
        "# Gallery: real assets with the default options",
        "",
        "Generated by `python tools/make_gallery.py` (`make_gallery`) on "
        f"{datetime.date.today().isoformat()} ({platform.machine()}); do not edit by hand.",
        "",
        "Each asset is shaded by `warp-light shade ASSET` with no option (falloff per light, textures",
        "per vertex, usdview's purposes, GL's default eye and headlight: none of these assets has a light",
        "or a camera) and drawn by `warp-light render`'s renderer: GL's framebuffer values, Gouraud-",
        "interpolated, no transfer function, from a three-quarter view. The reference images ship with",
        "the assets (usd-wg screenshots and thumbnails, downscaled): usdview/Storm renders of the assets'",
        "own materials under usdview's lights, encoded for display by Hydra's sRGB pass. warp-light's",
        "pixels are GL's: 8-bit textures are decoded from sRGB (UsdUVTexture's `auto`), lit linearly and",
        "shown without re-encoding, so textured colours look darker here than in usdview",
        "(`--preview-material` makes usdview show exactly these values; docs/usdview.md).",
        "",
        "Licences: the Vehicles kit and the Teapot are CC0 (their own readme files); RoughnessTest and",
        "AlphaBlendSortTest are under usd-wg/assets' Apache License 2.0; Warp's assets ship in the",
        "warp-lang wheel (Apache License 2.0). Only these downscaled images are committed; the assets stay",
        "in shared/.",
        "",
        "| asset | warp-light, default options | reference |",
        "|---|---|---|",
    ]
    for result in results:
        entry = result.entry
        reference = (f"![{entry.title} reference](images/gallery/{result.reference})<br>{entry.reference_caption}"
                     if result.reference else "none ships with the asset")
        details = (f"**{entry.title}**<br>`{entry.path}`<br>{entry.licence}<br>{result.meshes} meshes, {result.vertices} vertices, "
                   f"{100 * result.saturated:.1f}% of lit colours saturated" + (f"<br>{entry.note}" if entry.note else ""))
        lines.append(f"| {details} | ![{entry.title}](images/gallery/{result.image}) | {reference} |")
    lines += ["", "## Warnings per asset", ""]
    for result in results:
        kinds = _kinds(result.warnings)
        lines.append(f"* **{result.entry.title}**: " + ("; ".join(kinds[:6]) if kinds else "none") + ("; ..." if len(kinds) > 6 else ""))
    path.write_text("\n".join(lines) + "\n")


def make_gallery(out_dir: Path = DOCS, entries=ENTRIES, size: int = IMAGE_SIZE) -> Path:
    """Shade and render every entry whose asset is present; write ``out_dir``/gallery.md and
    ``out_dir``/images/gallery/*.png. Returns the markdown file's path.

    Raises:
        FileNotFoundError: shared/assets is absent (and so are the usd-wg entries).
    """
    images = Path(out_dir) / "images" / "gallery"
    images.mkdir(parents=True, exist_ok=True)
    present = [entry for entry in entries if (_source_root(entry.source) / entry.path).is_file()]
    if not any(entry.source == "usd-wg" for entry in present):
        raise FileNotFoundError(f"no usd-wg asset under {ASSETS} (shared/ belongs beside the clone)")
    results = [render_entry(entry, images, size) for entry in present]
    markdown = Path(out_dir) / "gallery.md"
    write_markdown(results, markdown)
    return markdown


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DOCS, help="the docs directory (default: docs/)")
    parser.add_argument("--size", type=int, default=IMAGE_SIZE, help="image width and height in pixels")
    arguments = parser.parse_args()
    print(make_gallery(arguments.out, size=arguments.size))


if __name__ == "__main__":
    main()
