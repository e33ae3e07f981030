"""Preview renderer: ray cast per-vertex colours to an image in Warp on the CPU.

One Warp thread per pixel casts a ray into a ``wp.Mesh`` (Warp's BVH) with
``wp.mesh_query_ray`` and interpolates the colours of the hit triangle's three corners with
the barycentric weights of the hit point: Gouraud shading, as GL draws per-vertex lit colours
(GL interpolates in window space with perspective correction, which is exactly barycentric
interpolation on the triangle). Pixels that hit nothing get the plain background.

This module holds no USD code (it never imports pxr at module level): the stage is read into
arrays by :mod:`warp_light.usd.render_input`, imported only by the functions that open files.
Images are (height, width, 3) float32 arrays in [0, 1], the values shown as they are (GL's
framebuffer values; no transfer function is applied), written as 8-bit PNGs with Pillow.

Also: :func:`contact_sheet` (a captioned grid) and :func:`compare` (two images side by side
with their amplified difference), and the ``warp-light render`` command
(:func:`add_render_arguments`, :func:`render_command`).
"""

from __future__ import annotations

import argparse
import glob
import math
import os
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np
import warp as wp
from PIL import Image, ImageDraw, ImageFont

from .render_arguments import add_render_arguments  # (no Warp there: the command's --help stays light)

if TYPE_CHECKING:  # the USD reader, for type hints only
    from .usd.render_input import RenderInput

__all__ = [
    "DEFAULT_BACKGROUND",
    "cast_rays",
    "render",
    "render_file",
    "to_pil",
    "save_png",
    "load_png",
    "contact_sheet",
    "Comparison",
    "compare",
    "add_render_arguments",
    "render_command",
]

#: The plain background: a dark neutral grey, distinct from black (unlit) and from white.
DEFAULT_BACKGROUND = (0.18, 0.18, 0.2)

#: Pixels per kernel launch: the image is cut into chunks launched from a thread pool (a Warp
#: CPU launch runs on one thread and releases the GIL, so chunks use all cores).
_CHUNK_PIXELS = 32768


@wp.kernel
def _gouraud_rays(
    mesh: wp.uint64,
    origins: wp.array(dtype=wp.vec3),
    directions: wp.array(dtype=wp.vec3),
    corner_colors: wp.array(dtype=wp.vec3, ndim=2),
    background: wp.vec3,
    max_distance: float,
    image: wp.array(dtype=wp.vec3),
):
    pixel = wp.tid()
    hit = wp.mesh_query_ray(mesh, origins[pixel], directions[pixel], max_distance)
    color = background
    if hit.result:
        # The hit point is u * p0 + v * p1 + (1 - u - v) * p2 (Warp's convention).
        face = hit.face
        color = (hit.u * corner_colors[face, 0] + hit.v * corner_colors[face, 1]
                 + (1.0 - hit.u - hit.v) * corner_colors[face, 2])
    image[pixel] = color


def cast_rays(
    points: np.ndarray,
    triangles: np.ndarray,
    corner_colors: np.ndarray,
    origins: np.ndarray,
    directions: np.ndarray,
    background: Sequence[float] = DEFAULT_BACKGROUND,
    threads: int | None = None,
) -> np.ndarray:
    """The Gouraud-interpolated colour seen along each ray.

    Args:
        points: (P, 3) world positions, any float dtype.
        triangles: (T, 3) indices into ``points``.
        corner_colors: (T, 3, 3) colour at each triangle corner.
        origins, directions: (R, 3) rays (directions need not be unit length; t is in their units).
        background: RGB where a ray hits nothing.
        threads: launches in flight at once (default: the CPU count).

    Returns:
        (R, 3) float32 colours.

    Raises:
        ValueError: shapes that do not fit together, indices out of range, non-finite input.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    triangles = np.asarray(triangles).reshape(-1, 3)
    corner_colors = np.asarray(corner_colors, dtype=np.float32).reshape(-1, 3, 3)
    origins = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    if corner_colors.shape[0] != triangles.shape[0]:
        raise ValueError(f"corner_colors has {corner_colors.shape[0]} triangles, triangles has {triangles.shape[0]}")
    if origins.shape != directions.shape:
        raise ValueError(f"origins {origins.shape} and directions {directions.shape} differ in shape")
    if triangles.size and (triangles.min() < 0 or triangles.max() >= points.shape[0]):
        raise ValueError(f"triangles: indices must be in [0, {points.shape[0]})")
    for name, array in (("points", points), ("corner_colors", corner_colors), ("origins", origins), ("directions", directions)):
        if not np.isfinite(array).all():
            raise ValueError(f"{name} must be finite")
    background = np.asarray(background, dtype=np.float32).reshape(3)
    result = np.empty((origins.shape[0], 3), dtype=np.float32)
    result[:] = background
    if triangles.shape[0] == 0 or origins.shape[0] == 0:
        return result

    # Rebase on the scene's centre in float64 before narrowing to Warp's float32, so that a
    # scene far from the origin keeps its precision.
    center = (points.min(axis=0) + points.max(axis=0)) / 2
    extent = float(np.abs(points - center).max()) + float(np.abs(origins - center).max())
    device = "cpu"
    mesh = wp.Mesh(
        points=wp.array((points - center).astype(np.float32), dtype=wp.vec3, device=device),
        indices=wp.array(triangles.astype(np.int32).reshape(-1), dtype=wp.int32, device=device),
    )
    ray_origins = wp.array((origins - center).astype(np.float32), dtype=wp.vec3, device=device)
    ray_directions = wp.array(directions.astype(np.float32), dtype=wp.vec3, device=device)
    colors = wp.array(corner_colors, dtype=wp.vec3, device=device)
    image = wp.empty(origins.shape[0], dtype=wp.vec3, device=device)
    shortest = float(np.linalg.norm(directions, axis=1).min())
    max_distance = 4.0 * max(extent, 1.0) / max(shortest, 1e-30)  # past everything, still finite in float32
    max_distance = min(max_distance, 1e30)

    def launch(start: int) -> None:
        stop = min(start + _CHUNK_PIXELS, origins.shape[0])
        wp.launch(
            _gouraud_rays,
            dim=stop - start,
            inputs=[mesh.id, ray_origins[start:stop], ray_directions[start:stop], colors,
                    wp.vec3(*background.tolist()), max_distance],
            outputs=[image[start:stop]],
            device=device,
        )

    starts = list(range(0, origins.shape[0], _CHUNK_PIXELS))
    launch(starts[0])  # the first launch compiles or loads the kernel, before threads could race to
    with ThreadPoolExecutor(max_workers=threads or os.cpu_count() or 1) as pool:
        list(pool.map(launch, starts[1:]))
    wp.synchronize_device(device)
    result[:] = image.numpy()
    return result


def render(scene: "RenderInput", width: int = 512, height: int = 512,
           background: Sequence[float] = DEFAULT_BACKGROUND) -> np.ndarray:
    """Render a :class:`~warp_light.usd.render_input.RenderInput` through its camera.

    Returns:
        (height, width, 3) float32 image, row 0 at the top.
    """
    if width < 1 or height < 1:
        raise ValueError(f"size must be at least 1x1, got {width}x{height}")
    origins, directions = scene.camera.rays(width, height)
    colors = cast_rays(scene.points, scene.triangles, scene.corner_colors, origins, directions, background)
    return colors.reshape(height, width, 3)


def render_file(path: str | os.PathLike, *, width: int = 512, height: int = 512, time=None, camera: str | None = None,
                primvar: str = "displayColor", background: Sequence[float] = DEFAULT_BACKGROUND,
                warn=None) -> np.ndarray:
    """Open a USD file and render its per-vertex colours (see :func:`render`)."""
    from .usd.render_input import read_render_input
    from .usd.stage import open_stage

    stage = open_stage(path)
    scene = read_render_input(stage, time=time, camera=camera, primvar=primvar, warn=warn)
    return render(scene, width, height, background)


# ----------------------------------------------------------------------------------------------
# Images


def to_pil(image) -> Image.Image:
    """A PIL RGB image from a float array in [0, 1] (clipped, rounded to 8 bits) or a PIL image."""
    if isinstance(image, Image.Image):
        return image.convert("RGB")
    array = np.asarray(image, dtype=np.float64)
    if array.ndim != 3 or array.shape[2] not in (3, 4):
        raise ValueError(f"an image must be (height, width, 3), got shape {array.shape}")
    array = np.nan_to_num(array[..., :3], nan=0.0, posinf=1.0, neginf=0.0)
    return Image.fromarray(np.round(np.clip(array, 0.0, 1.0) * 255.0).astype(np.uint8), "RGB")


def save_png(image, path: str | os.PathLike) -> Path:
    """Write ``image`` (float array in [0, 1] or PIL image) as an 8-bit RGB PNG."""
    path = Path(path)
    if path.parent and not path.parent.exists():
        raise FileNotFoundError(f"{path}: the output directory {path.parent} does not exist")
    to_pil(image).save(path, format="PNG")
    return path


def load_png(path: str | os.PathLike) -> np.ndarray:
    """An image file as a (height, width, 3) float32 array in [0, 1]."""
    with Image.open(path) as opened:
        return np.asarray(opened.convert("RGB"), dtype=np.float32) / 255.0


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has one bitmap size
        return ImageFont.load_default()


def contact_sheet(items: Sequence[tuple[object, str]], columns: int | None = None, *, caption_height: int = 28,
                  padding: int = 8, background=(1.0, 1.0, 1.0), text_color=(0, 0, 0)) -> Image.Image:
    """A grid of images, each with its caption underneath.

    Args:
        items: (image, caption) pairs; images are float arrays in [0, 1] or PIL images, of any sizes
            (each cell is as large as the largest image).
        columns: images per row (default: about the square root of the count).
        caption_height: pixels below each image for its caption.
        padding: pixels between and around cells.

    Returns:
        An RGB PIL image.
    """
    if not items:
        raise ValueError("contact_sheet: no images given")
    tiles = [(to_pil(image), str(caption)) for image, caption in items]
    columns = columns or math.ceil(math.sqrt(len(tiles)))
    rows = math.ceil(len(tiles) / columns)
    cell_width = max(tile.width for tile, _ in tiles)
    cell_height = max(tile.height for tile, _ in tiles) + caption_height
    sheet = Image.new("RGB", (padding + columns * (cell_width + padding), padding + rows * (cell_height + padding)),
                      tuple(int(round(255 * c)) for c in background))
    draw = ImageDraw.Draw(sheet)
    font = _font(max(10, caption_height - 12))
    for index, (tile, caption) in enumerate(tiles):
        row, column = divmod(index, columns)
        left = padding + column * (cell_width + padding)
        top = padding + row * (cell_height + padding)
        sheet.paste(tile, (left + (cell_width - tile.width) // 2, top))
        text_width = draw.textlength(caption, font=font)
        draw.text((left + (cell_width - text_width) / 2, top + tile.height + 4), caption, fill=text_color, font=font)
    return sheet


@dataclass
class Comparison:
    """Two images side by side with their amplified difference.

    Attributes:
        image: the PIL image: A | B | |A - B| x gain, captioned.
        difference: (height, width, 3) float32 |A - B| per channel, not amplified.
        gain: the factor the difference panel is multiplied by.
        max_difference: the largest channel difference.
    """

    image: Image.Image
    difference: np.ndarray
    gain: float
    max_difference: float


def compare(a, b, gain: float | None = None, captions: tuple[str, str] = ("A", "B")) -> Comparison:
    """Side by side images with an amplified absolute difference.

    Args:
        a, b: float arrays in [0, 1] (or PIL images) of the same size.
        gain: the difference panel shows min(1, |a - b| x gain); None picks the gain that maps
            the largest difference to full brightness (1 when the images are equal), at most 10^4.
        captions: the captions of the first two panels.
    """
    first = np.asarray(a, dtype=np.float32) if not isinstance(a, Image.Image) else np.asarray(a.convert("RGB"), np.float32) / 255
    second = np.asarray(b, dtype=np.float32) if not isinstance(b, Image.Image) else np.asarray(b.convert("RGB"), np.float32) / 255
    first, second = first[..., :3], second[..., :3]
    if first.shape != second.shape:
        raise ValueError(f"compare: the images differ in size, {first.shape[1]}x{first.shape[0]} and {second.shape[1]}x{second.shape[0]}")
    difference = np.abs(first - second)
    largest = float(difference.max()) if difference.size else 0.0
    if gain is None:
        gain = min(1.0 / largest, 1e4) if largest > 0.0 else 1.0
    if not (math.isfinite(gain) and gain > 0.0):
        raise ValueError(f"compare: gain must be a positive number, got {gain!r}")
    amplified = np.clip(difference * gain, 0.0, 1.0)
    label = f"|{captions[0]} - {captions[1]}| x {gain:.3g} (max {largest:.3g})"
    image = contact_sheet([(first, captions[0]), (second, captions[1]), (amplified, label)], columns=3)
    return Comparison(image=image, difference=difference, gain=float(gain), max_difference=largest)


# ----------------------------------------------------------------------------------------------
# The command line: warp-light render


def _shade_to_temp(path: str, directory: str, primvar: str, time, camera: str | None) -> str:
    """Shade ``path`` with pipeline.shade_file into ``directory`` (lit as seen from ``camera``); the shaded file's path."""
    from .pipeline import shade_file

    output = os.path.join(directory, Path(path).stem + ".lit.usda")
    options = {"camera": camera} if camera else {}
    if primvar != "displayColor":
        options["primvar"] = primvar
    if time is not None:
        options["time"] = time
    shade_file(path, output, **options)
    return output


def _render_one(path: str, args, directory: str) -> np.ndarray:
    if path.lower().endswith((".png", ".jpg", ".jpeg")):
        return load_png(path)
    source = _shade_to_temp(path, directory, args.primvar, args.time, args.camera) if args.shade else path
    width, height = args.size
    return render_file(source, width=width, height=height, time=args.time, camera=args.camera, primvar=args.primvar,
                       warn=lambda message: print(f"warp-light: warning: {message}", file=sys.stderr))


def render_command(args: argparse.Namespace) -> int:
    """Run ``warp-light render`` with parsed arguments; returns the exit status (2 on bad input)."""
    from .usd.stage import UsdInputError

    try:
        with tempfile.TemporaryDirectory(prefix="warp-light-render-") as directory:
            if args.compare:
                first, second = (_render_one(path, args, directory) for path in args.compare)
                captions = tuple(Path(path).name for path in args.compare)
                result = compare(first, second, gain=args.gain, captions=captions)
                output = save_png(result.image, args.output or "compare.png")
                print(f"{output}: max difference {result.max_difference:.6g}, shown x {result.gain:.6g}")
                return 0
            if args.contact_sheet:
                inputs = args.inputs or sorted(glob.glob(os.path.join("scenes", "*.usda")))
                inputs = [path for path in inputs if not path.endswith(".lit.usda")] if not args.inputs else inputs
                if not inputs:
                    raise FileNotFoundError("--contact-sheet: no INPUT given and no scenes/*.usda here")
                items = [(_render_one(path, args, directory), Path(path).stem) for path in inputs]
                output = save_png(contact_sheet(items), args.output or "contact_sheet.png")
                print(f"{output}: {len(items)} images")
                return 0
            if len(args.inputs) != 1:
                raise ValueError(f"render: give exactly one INPUT (or --contact-sheet / --compare), got {len(args.inputs)}")
            path = args.inputs[0]
            image = _render_one(path, args, directory)
            default_output = str(Path(path).with_suffix("")) .removesuffix(".lit") + ".png"
            output = save_png(image, args.output or default_output)
            print(f"{output}: {image.shape[1]}x{image.shape[0]}")
            return 0
    except (UsdInputError, ValueError, FileNotFoundError, OSError) as error:
        print(f"warp-light render: error: {error}", file=sys.stderr)
        return 2


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m warp_light.render`` (the same as ``warp-light render``)."""
    parser = add_render_arguments(argparse.ArgumentParser(prog="warp-light render", description=__doc__.splitlines()[0]))
    return render_command(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
