"""Regenerate every docs image with one command: ``python tools/make_docs.py``.

Parts (``--only`` picks some, comma-separated; default all):

* ``scenes``: each sample scene shaded with the defaults and rendered by the preview renderer
  to ``scenes/images/NAME.png`` (the table in scenes/README.md; what
  ``tools/make_scenes.py --images`` writes).
* ``contact-sheet``: the captioned grid of those renders, ``scenes/images/contact_sheet.png``
  (the picture at the top of the README).
* ``compare``: ``docs/images/fp16_vs_fp64.png``, the same scene shaded in fp16 and in fp64
  side by side with their amplified difference (``warp_light.render.compare``, what
  ``warp-light render --compare`` draws).
* ``accuracy``: the accuracy images of ``tools/accuracy_cost.py``, when that tool is present
  and offers ``make_images(output_root: Path, quick: bool) -> list[Path]``.
* ``gallery``: ``docs/gallery.md`` and ``docs/images/gallery/*.png``, real assets shaded with
  the default options beside their own reference images (``tools/make_gallery.py``; needs
  ../shared/assets beside the clone).

Every path written is printed, one per line. ``--out DIR`` writes the same tree under DIR
instead of the repository (the test uses it with a small ``--size``); ``--dry-run`` prints
what would be written without shading anything.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parent.parent
TOOLS = ROOT / "tools"
sys.path.insert(0, str(ROOT))  # warp_light from the checkout, without installing it

PARTS = ("scenes", "contact-sheet", "compare", "accuracy", "gallery")

#: The scene shaded in fp16 and fp64 for the difference image: smooth gradients and a highlight.
COMPARE_SCENE = "distant_sphere"

#: Columns of the contact sheet (as make_scenes.py: 7 scenes in two rows).
SHEET_COLUMNS = 4


def scene_names() -> list[str]:
    """The sample scenes, in make_scenes.py's order."""
    spec = importlib.util.spec_from_file_location("make_scenes", TOOLS / "make_scenes.py")
    make_scenes = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_scenes)
    return [make.__name__ for make in make_scenes.ALL]


def _parse_size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size must be WIDTHxHEIGHT, e.g. 320x320, got {text!r}") from None
    if width < 8 or height < 8:
        raise argparse.ArgumentTypeError(f"--size must be at least 8x8, got {text!r}")
    return width, height


def _parse_parts(text: str) -> list[str]:
    parts = [part.strip() for part in text.split(",") if part.strip()]
    unknown = [part for part in parts if part not in PARTS]
    if unknown or not parts:
        raise argparse.ArgumentTypeError(f"--only: choose from {', '.join(PARTS)}, got {text!r}")
    return parts


def shade_and_render(scene: Path, directory: Path, size: tuple[int, int], **shade_options):
    """Shade ``scene`` into ``directory`` with shade_file and render it: a (H, W, 3) image."""
    from warp_light.render import render_file
    from warp_light import shade_file

    suffix = "-".join(f"{key}_{value}" for key, value in sorted(shade_options.items()))
    shaded = directory / f"{scene.stem}{'.' + suffix if suffix else ''}.lit.usda"
    shade_file(scene, shaded, warn=lambda message: print(f"warning: {scene.name}: {message}", file=sys.stderr), **shade_options)
    return render_file(shaded, width=size[0], height=size[1])


def make_scene_images(names, size, out: Path, work: Path, *, save_each: bool, sheet: bool) -> list[Path]:
    """Per-scene images and/or the contact sheet; the paths written."""
    from warp_light.render import contact_sheet, save_png

    images = out / "scenes" / "images"
    images.mkdir(parents=True, exist_ok=True)
    written, rendered = [], []
    for name in names:
        image = shade_and_render(ROOT / "scenes" / f"{name}.usda", work, size)
        rendered.append((image, name))
        if save_each:
            written.append(save_png(image, images / f"{name}.png"))
    if sheet:
        written.append(save_png(contact_sheet(rendered, columns=min(SHEET_COLUMNS, len(rendered))), images / "contact_sheet.png"))
    return written


def make_compare_image(size, out: Path, work: Path, scene_name: str = COMPARE_SCENE) -> list[Path]:
    """fp16 | fp64 | amplified difference of one scene; the path written."""
    from warp_light.render import compare, save_png

    scene = ROOT / "scenes" / f"{scene_name}.usda"
    half = shade_and_render(scene, work, size, precision="fp16")
    double = shade_and_render(scene, work, size, precision="fp64")
    result = compare(half, double, captions=("fp16", "fp64"))  # short: the third caption repeats them
    (out / "docs" / "images").mkdir(parents=True, exist_ok=True)
    path = save_png(result.image, out / "docs" / "images" / "fp16_vs_fp64.png")
    print(f"# {path.name}: max |fp16 - fp64| = {result.max_difference:.3g} per pixel channel, shown x {result.gain:.3g}")
    return [path]


def make_accuracy_images(out: Path, quick: bool) -> list[Path]:
    """The accuracy tool's images, when tools/accuracy_cost.py exists and offers make_images."""
    path = TOOLS / "accuracy_cost.py"
    if not path.exists():
        print("# accuracy: skipped, tools/accuracy_cost.py is not there yet")
        return []
    spec = importlib.util.spec_from_file_location("accuracy_cost", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    make_images: Callable | None = getattr(module, "make_images", None)
    if make_images is None:
        print("# accuracy: skipped, tools/accuracy_cost.py has no make_images(output_root, quick)")
        return []
    return [Path(written) for written in make_images(out, quick)]


def make_gallery_page(out: Path) -> list[Path]:
    """docs/gallery.md and its images (tools/make_gallery.py), when ../shared/assets is there."""
    from tools import make_gallery

    if not make_gallery.ASSETS.is_dir():
        print(f"# gallery: skipped, no assets at {make_gallery.ASSETS}")
        return []
    return [make_gallery.make_gallery(out / "docs")]


def planned(parts, names, out: Path) -> list[Path]:
    """What a run of ``parts`` writes (for --dry-run)."""
    images = out / "scenes" / "images"
    paths = []
    if "scenes" in parts:
        paths += [images / f"{name}.png" for name in names]
    if "contact-sheet" in parts:
        paths.append(images / "contact_sheet.png")
    if "compare" in parts:
        paths.append(out / "docs" / "images" / "fp16_vs_fp64.png")
    if "accuracy" in parts:
        paths.append(out / "docs" / "images" / "(accuracy_cost.make_images)")
    if "gallery" in parts:
        paths.append(out / "docs" / "gallery.md")
    return paths


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", type=_parse_parts, default=list(PARTS), metavar="PARTS",
                        help=f"comma-separated parts to make: {', '.join(PARTS)} (default: all)")
    parser.add_argument("--size", type=_parse_size, default=(320, 320), metavar="WxH",
                        help="size of each scene render in pixels (default 320x320, as in scenes/README.md)")
    parser.add_argument("--scenes", nargs="+", metavar="NAME", help="scenes for the per-scene images and the contact sheet (default: all)")
    parser.add_argument("--out", type=Path, default=ROOT, help="root of the tree written (default: the repository)")
    parser.add_argument("--quick", action="store_true", help="ask the accuracy tool for its quick mode")
    parser.add_argument("--dry-run", action="store_true", help="print what would be written and stop")
    args = parser.parse_args(argv)
    names = scene_names()
    if args.scenes:
        unknown = sorted(set(args.scenes) - set(names))
        if unknown:
            parser.error(f"--scenes: unknown scene(s) {', '.join(unknown)}; the scenes are {', '.join(names)}")
        names = [name for name in names if name in args.scenes]
    out = args.out.resolve()
    if args.dry_run:
        for path in planned(args.only, names, out):
            print(path)
        return 0
    written: list[Path] = []
    with tempfile.TemporaryDirectory(prefix="warp-light-docs-") as scratch:
        work = Path(scratch)
        if "scenes" in args.only or "contact-sheet" in args.only:
            written += make_scene_images(names, args.size, out, work, save_each="scenes" in args.only,
                                         sheet="contact-sheet" in args.only)
        if "compare" in args.only:
            written += make_compare_image(args.size, out, work)
        if "accuracy" in args.only:
            written += make_accuracy_images(out, args.quick)
        if "gallery" in args.only:
            written += make_gallery_page(out)
    for path in written:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
