"""The arguments of ``warp-light render`` (no Warp, no Pillow: ``--help`` stays light).

Shared by the command (``warp_light.cli``) and ``python -m warp_light.render`` (``render.main``).
"""

from __future__ import annotations

import argparse

__all__ = ["add_render_arguments"]


def _parse_size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size must be WIDTHxHEIGHT, e.g. 512x512, got {text!r}") from None
    if width < 1 or height < 1 or width * height > 2**26:
        raise argparse.ArgumentTypeError(f"--size must be at least 1x1 and at most 2^26 pixels, got {text!r}")
    return width, height


def add_render_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The arguments of ``warp-light render`` (the subcommand's parser is passed in)."""
    parser.add_argument("inputs", nargs="*", metavar="INPUT",
                        help="USD file(s) with per-vertex colours (or, with --shade, to shade first); "
                             "several with --contact-sheet (default there: scenes/*.usda)")
    parser.add_argument("-o", "--output", help="PNG to write (default: beside INPUT, its stem + .png; "
                                               "contact_sheet.png / compare.png in the current directory)")
    parser.add_argument("--camera", metavar="PRIM", help="UsdGeom.Camera prim path (default: the stage's first camera, "
                                                         "else a view that frames the stage)")
    parser.add_argument("--size", type=_parse_size, default=(512, 512), metavar="WxH", help="image size in pixels (default 512x512)")
    parser.add_argument("--time", type=float, default=None, metavar="T",
                        help="time code (default: the earliest time sample, else the default values)")
    parser.add_argument("--primvar", default="displayColor", metavar="NAME",
                        help="colour primvar to show, without the primvars: prefix (default displayColor)")
    parser.add_argument("--shade", action="store_true", help="shade the input(s) first (warp-light shade defaults), then render")
    parser.add_argument("--contact-sheet", action="store_true", help="render every INPUT into one captioned grid")
    parser.add_argument("--compare", nargs=2, metavar=("A", "B"),
                        help="two shaded USD files (or PNGs) side by side with their amplified difference")
    parser.add_argument("--gain", type=float, default=None,
                        help="with --compare: difference amplification (default: the largest difference shows white)")
    return parser
