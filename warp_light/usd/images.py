"""Texture images: each file read through USD's asset resolver and decoded by Pillow once per run.

An 8-bit image (the JPEG, PNG and TGA textures assets ship) is kept as its codes, one byte per
channel, with a table per RGBA channel of what each code means (k / 255, sRGB-decoded or not):
a texel's value is its code's entry, the same float64 number the decode of every texel gives,
without an (H, W, 4) float64 copy of the image (a 2k JPEG: 134 MB and seconds of ``**2.4``).
16-bit and float images keep float64 texels. A channel's mean is summed texel by texel in
numpy's own order over the (H x W, 4) texels, so it is the same number too.

An :class:`ImageStore` holds the images of one run (``usd.textures.UVTexture`` nodes decode
through it; ``image_store`` finds the run's in its material cache): every node, material and
mesh of the run that reads a file shares one decode; nothing outlives the run, so a file that
changes between runs is read again, and a benchmark round is a first call's cost.
``usd.textures`` states the colour-space rules.
"""

from __future__ import annotations

import io
import time
from typing import Callable

import numpy as np
from pxr import Ar

__all__ = [
    "DecodedImage",
    "ImageStore",
    "decode_image",
    "decoded_file",
    "image_store",
    "srgb_to_linear",
    "texture_seconds",
]


def srgb_to_linear(values: np.ndarray) -> np.ndarray:
    """The sRGB electro-optical transfer function (IEC 61966-2-1), elementwise on [0, 1]."""
    values = np.asarray(values, dtype=np.float64)
    return np.where(values <= 0.04045, values / 12.92, ((values + 0.055) / 1.055) ** 2.4)


#: 8-bit codes as values: k / 255, and their sRGB decode (the same float64 numbers as
#: decoding every texel of an image: the decode is elementwise).
_RAW_TABLE = np.arange(256, dtype=np.float64) / 255.0
_SRGB_TABLE = srgb_to_linear(_RAW_TABLE)
_SRGB_TABLE.setflags(write=False)
_RAW_TABLE.setflags(write=False)

#: Texels per step of the sequential channel sums (``DecodedImage.channel_mean``).
_MEAN_STEP = 1 << 16


class DecodedImage:
    """An image as linear RGBA texels.

    An 8-bit image keeps its codes (one byte per channel) and a table per RGBA channel (the
    code's value, sRGB-decoded or not): a texel's value is its code's entry, the same float64
    number the decode of every texel gives, without an (H, W, 4) float64 copy of the image.
    16-bit and float images keep their float64 texels.

    Attributes:
        srgb: whether the colour channels were sRGB-decoded.
        height, width: the image's size in texels.
        seconds: wall seconds spent on it so far (decoding its file, its means).
    """

    def __init__(self, srgb: bool, *, codes: np.ndarray | None = None, sources: tuple = (), tables: tuple = (),
                 texels: np.ndarray | None = None, seconds: float = 0.0, sums: dict | None = None):
        self.srgb = srgb
        # codes: (H, W, C) uint8 as the file stores them, top row first; _codes is row 0 at the
        # bottom (a view), _file_codes the (H x W, C) rows for ``at``'s flat gather (a view)
        self._codes = None if codes is None else codes[::-1]
        self._file_codes = None if codes is None else codes.reshape(-1, codes.shape[2])
        self._sources = sources  # per RGBA channel: the code channel it reads, or None (1.0)
        self._tables = tables  # per RGBA channel: its (256,) values, or None
        self._texels = texels
        self._means: dict[int, float] = {}
        # (code channel, table) -> mean, shared by the colour spaces of one file (their alpha)
        self._sums: dict = {} if sums is None else sums
        shape = codes.shape if codes is not None else texels.shape  # type: ignore[union-attr]
        self.height, self.width = int(shape[0]), int(shape[1])
        self.seconds = seconds

    @property
    def texels(self) -> np.ndarray:
        """(height, width, 4) float64, row 0 at the *bottom* (t = 0), values in [0, 1] after the
        colour-space decode (made on first use for an 8-bit image; kept)."""
        if self._texels is None:
            texels = np.empty((self.height, self.width, 4), dtype=np.float64)
            for channel in range(4):
                source = self._sources[channel]
                texels[:, :, channel] = 1.0 if source is None else self._tables[channel][self._codes[:, :, source]]
            self._texels = texels
        return self._texels

    def at(self, rows: np.ndarray, columns: np.ndarray) -> np.ndarray:
        """(N, 4) float64 texels at integer (row, column) indices (row 0 at the bottom)."""
        if self._codes is None:
            return self._texels[rows, columns]  # type: ignore[index]
        # one flat gather from the file's own (contiguous) rows: row r is file row height - 1 - r
        # (np.take: several times faster than fancy indexing for scattered texels)
        codes = np.take(self._file_codes, (self.height - 1 - rows) * self.width + columns, axis=0)
        values = np.empty((codes.shape[0], 4), dtype=np.float64)
        for channel in range(4):
            source = self._sources[channel]
            values[:, channel] = 1.0 if source is None else np.take(self._tables[channel], codes[:, source])
        return values

    def texel(self, row: int, column: int) -> tuple[float, float, float, float]:
        """``at`` of one (row, column) as Python floats (the same float64 numbers), without
        the array calls: a constant-st sample reads four texels."""
        if self._codes is None:
            return tuple(float(value) for value in self._texels[row, column])  # type: ignore[index,return-value]
        codes = self._file_codes[(self.height - 1 - row) * self.width + column]
        return tuple(1.0 if source is None else float(self._tables[channel][codes[source]])  # type: ignore[return-value]
                     for channel, source in enumerate(self._sources))

    def channel_mean(self, channel: int) -> float:
        """The mean of one RGBA channel over the image (cached).

        Summed texel by texel in row order, bottom row first, as numpy's sum over the rows of
        the (H x W, 4) texels does, so that it is the same number as that sum over ``texels``.
        """
        if channel in self._means:
            return self._means[channel]
        started = time.perf_counter()
        if self._codes is None:
            for index, value in enumerate(self.texels.reshape(-1, 4).mean(axis=0)):
                self._means[index] = float(value)
        elif self._sources[channel] is None:
            self._means[channel] = 1.0  # a sum of ones is exact
        elif (self._sources[channel], id(self._tables[channel])) in self._sums:
            self._means[channel] = self._sums[(self._sources[channel], id(self._tables[channel]))]
        else:
            codes = self._codes[:, :, self._sources[channel]]  # a view: texel rows, bottom first
            table = self._tables[channel]
            rows = max(1, _MEAN_STEP // self.width)
            total, buffer = None, np.empty(rows * self.width + 1, dtype=np.float64)
            for begin in range(0, self.height, rows):
                step = codes[begin:begin + rows]
                size = step.shape[0] * self.width
                if total is None:
                    values = buffer[:size]
                    np.take(table, step, out=values.reshape(step.shape))
                else:  # the running sum first: accumulate continues the same sequence of additions
                    values = buffer[: size + 1]
                    values[0] = total
                    np.take(table, step, out=values[1:].reshape(step.shape))
                total = np.add.accumulate(values)[-1]
            self._means[channel] = float("nan") if total is None else float(np.float64(total) / (self.height * self.width))  # no texel: numpy's mean
            self._sums[(self._sources[channel], id(table))] = self._means[channel]
        self.seconds += time.perf_counter() - started
        return self._means[channel]

    @property
    def mean(self) -> np.ndarray:
        """(4,) float64 mean texel (``channel_mean`` of each channel)."""
        return np.array([self.channel_mean(channel) for channel in range(4)], dtype=np.float64)


def _pillow_image(data: bytes):
    """(array, bits per channel) of an encoded image: (H, W, C) uint8 codes for 8-bit images
    (L, LA, RGB, RGBA; other 8-bit modes converted to RGB(A)), (H, W, 1) float64 in [0, 1] for
    16-bit and float ones.

    Raises:
        ValueError: Pillow cannot decode it.
    """
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(data)) as image:
            image.load()
            mode = image.mode
            if mode in ("I;16", "I;16B", "I;16L", "I"):
                return np.clip(np.asarray(image, dtype=np.float64) / 65535.0, 0.0, 1.0)[:, :, None], 16
            if mode == "F":
                return np.asarray(image, dtype=np.float64)[:, :, None], 32
            if mode not in ("L", "LA", "RGB", "RGBA"):
                image = image.convert("RGBA" if "A" in mode or "transparency" in image.info else "RGB")
            codes = np.asarray(image, dtype=np.uint8)
    except UnidentifiedImageError:  # its message holds the buffer's address: not the same twice
        raise ValueError("cannot decode the image (Pillow cannot identify its format)") from None
    except (OSError, SyntaxError, ValueError) as error:
        raise ValueError(f"cannot decode the image ({type(error).__name__}: {error})") from None
    return np.ascontiguousarray(codes if codes.ndim == 3 else codes[:, :, None]), 8


def _as_decoded(array: np.ndarray, bits: int, color_space: str, seconds: float = 0.0, sums: dict | None = None) -> DecodedImage:
    """The DecodedImage of ``_pillow_image``'s array in a colour space (see the module docstring)."""
    channels = array.shape[2]
    colour_count = 1 if channels in (1, 2) else 3
    srgb = color_space == "sRGB" or (color_space == "auto" and bits == 8 and channels in (3, 4))
    colour_sources = (0, 0, 0) if colour_count == 1 else (0, 1, 2)
    alpha_source = colour_count if channels in (2, 4) else None
    if bits == 8:
        colour_table = _SRGB_TABLE if srgb else _RAW_TABLE
        tables = (colour_table,) * 3 + (None if alpha_source is None else _RAW_TABLE,)
        return DecodedImage(srgb, codes=array, sources=(*colour_sources, alpha_source), tables=tables, seconds=seconds,
                            sums=sums)
    colours = array[:, :, :colour_count]
    if srgb:
        colours = srgb_to_linear(colours)
    alpha = array[:, :, colour_count] if alpha_source is not None else np.ones(array.shape[:2])
    rgb = np.repeat(colours, 3, axis=2) if colour_count == 1 else colours
    texels = np.concatenate([rgb, alpha[:, :, None]], axis=2)
    return DecodedImage(srgb, texels=np.ascontiguousarray(texels[::-1]), seconds=seconds)


def decode_image(data: bytes, color_space: str) -> DecodedImage:
    """Decode an encoded image (PNG, JPEG, TGA, BMP, TIFF... whatever Pillow reads).

    Args:
        data: the file's bytes.
        color_space: "auto", "raw" or "sRGB" (see the module docstring).

    Raises:
        ValueError: Pillow cannot decode it.
    """
    started = time.perf_counter()
    array, bits = _pillow_image(data)
    return _as_decoded(array, bits, color_space, time.perf_counter() - started)


def _read_asset(resolved_path: str) -> bytes:
    asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved_path))
    if asset is None:
        raise ValueError("the asset resolver cannot open it")
    return bytes(asset.GetBuffer())


class ImageStore:
    """The decoded images of one run: each file is read and decoded once (whatever colour
    spaces read it) and shared by every texture node, material and mesh that samples it.

    A store lives as long as what holds it (``image_store``: the material cache of one
    ``shade_file`` / ``shade_stage`` call); nothing is kept across runs, so a file changed
    between runs is read again.
    """

    def __init__(self) -> None:
        self._files: dict[str, tuple] = {}  # resolved path -> (array, bits, seconds, sums) or (ValueError message, seconds)
        self._images: dict[tuple[str, str], DecodedImage] = {}
        self._constants: dict[tuple, np.ndarray] = {}

    def get(self, resolved_path: str, color_space: str) -> DecodedImage:
        """The decoded image of a resolved asset path (through Ar) in a colour space.

        Raises:
            ValueError: the resolver cannot open it or Pillow cannot decode it.
        """
        key = (resolved_path, color_space)
        image = self._images.get(key)
        if image is not None:
            return image
        read = self._files.get(resolved_path)
        if read is None:
            started = time.perf_counter()
            try:
                array, bits = _pillow_image(_read_asset(resolved_path))
                read = (array, bits, time.perf_counter() - started, {})
            except ValueError as error:
                read = (str(error), time.perf_counter() - started)
            self._files[resolved_path] = read
        if len(read) == 2:
            raise ValueError(read[0])
        array, bits, seconds, sums = read
        self._files[resolved_path] = (array, bits, 0.0, sums)  # the file's decode counted once
        image = self._images[key] = _as_decoded(array, bits, color_space, seconds, sums)
        return image

    def constant_sample(self, key: tuple, sample: Callable[[], np.ndarray]) -> np.ndarray:
        """A texture node's one value where no primvar gives st, ``sample()``, computed once per
        run for every node whose ``key`` (file, colour space, st, wraps, scale, bias, fallback)
        is the same (the vehicle kit's wheels each have their own copies of one material)."""
        value = self._constants.get(key)
        if value is None:
            value = self._constants[key] = sample()
        return value

    @property
    def seconds(self) -> float:
        """Wall seconds spent reading and decoding the files and on the images' means."""
        failed = sum(read[1] for read in self._files.values() if len(read) == 2)
        return failed + sum(image.seconds for image in self._images.values())


#: The key of a run's ImageStore in a material cache (``image_store``).
_IMAGE_STORE = "texture images"


def image_store(cache: dict | None) -> ImageStore | None:
    """The ImageStore of a material cache (``usd.materials.read_mesh_materials``'s ``cache``,
    one per run), made on first use; None without a cache."""
    return None if cache is None else cache.setdefault(_IMAGE_STORE, ImageStore())


def texture_seconds(cache: dict | None) -> float:
    """Wall seconds the run of a material cache spent decoding texture files and averaging
    their images: shading work usd-core itself does not do (0 without textures)."""
    store = None if cache is None else cache.get(_IMAGE_STORE)
    return 0.0 if store is None else store.seconds


def decoded_file(resolved_path: str, color_space: str, store: ImageStore | None = None) -> DecodedImage:
    """The decoded image of a resolved asset path (through Ar), from ``store`` when given.

    Raises:
        ValueError: the resolver cannot open it or Pillow cannot decode it.
    """
    return (store or ImageStore()).get(resolved_path, color_space)
