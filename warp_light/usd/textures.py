"""UsdUVTexture sampled per vertex: what a vertex-colour baker does with a texture (no Warp).

A ``UsdUVTexture`` node (UsdPreviewSurface spec) is read into a :class:`UVTexture`; its
image is decoded by Pillow through USD's asset resolver (so files inside .usdz packages
work), once per file and run (:class:`ImageStore`: nothing decoded outlives a
``shade_file`` call), and :meth:`UVTexture.sample` evaluates the node at texture
coordinates ``st``. The rules follow Storm (hdSt) where the spec is
silent; docs/usd-to-gl.md ("Textures") states them:

* Coordinates: ``st = (0, 0)`` is the image's lower-left corner (GL's convention; image rows
  are stored top first, so t is flipped). Texel centres sit at ``(i + 0.5) / width``.
* Filtering: bilinear between the four nearest texels (GL_LINEAR, level 0: a vertex has no
  footprint, so no mipmap level is chosen).
* Wrap modes ``black`` (GL_CLAMP_TO_BORDER with transparent black), ``clamp``
  (GL_CLAMP_TO_EDGE), ``repeat``, ``mirror`` (GL_MIRRORED_REPEAT). ``useMetadata`` (the
  fallback) takes the file's own wrap opinion; JPEG, PNG and the other formats Pillow reads
  carry none, so it is ``black``, as in Storm (hdSt/samplerObject.cpp resolves a missing
  opinion to HdWrapNoOpinion, which maps to a black border).
* ``sourceColorSpace``: ``sRGB`` decodes the colour channels with the sRGB transfer function
  (alpha stays linear); ``raw`` takes the values as they are; ``auto`` (the fallback) is sRGB
  for 8-bit images with three or four channels and raw otherwise (HioImage's rule).
* Values: ``texel * scale + bias`` per channel, from 8- or 16-bit (or float) channels in
  [0, 1]; a grey image gives r = g = b, and a missing alpha is 1.
* A file that cannot be resolved, read or decoded (e.g. EXR, which Pillow does not read) gives
  the node's ``fallback`` everywhere, and a warning naming the file once.
* Constant st: where no primvar gives st (no reader, or a reader without a primvar, and no
  authored wrap mode), the texture is one colour over the mesh, and it is taken as the texel at
  that st with clamp-to-edge. Storm today samples such a node at (0, 0) against the black border
  of ``useMetadata`` and shows a quarter of the texel (hdSt/samplerObject.cpp), but the asset
  libraries that author solid-colour textures this way (the usd-wg Vehicles kit) were made and
  shown in full colour (their usdview screenshots); a baker keeps the colour they mean.
  Authored wrap modes are always honoured.
* ``st`` comes from a connected ``UsdPrimvarReader_float2`` (its ``varname`` primvar on the
  mesh, else its ``fallback``), possibly through a ``UsdTransform2d`` (scale, rotation,
  translation), else from the node's own ``inputs:st`` value (default (0, 0): the texture is
  then constant over the mesh, sampled at the lower-left corner as Storm does). Inputs
  connected to a Material's interface (e.g. varname from ``inputs:frame:stPrimvarName``) take
  the interface's value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from pxr import Sdf, UsdShade

from .images import DecodedImage, ImageStore, decode_image, decoded_file, image_store, srgb_to_linear, texture_seconds
from .primvars import MeshTopology

__all__ = [
    "UVTexture",
    "WRAP_MODES",
    "COLOR_SPACES",
    "OUTPUT_CHANNELS",
    "read_uv_texture",
    "decode_image",
    "decoded_file",
    "ImageStore",
    "image_store",
    "texture_seconds",
    "sample_bilinear",
    "srgb_to_linear",
]

#: The wrap modes UsdUVTexture defines (useMetadata resolved as described above).
WRAP_MODES = ("black", "clamp", "repeat", "mirror", "useMetadata")
COLOR_SPACES = ("auto", "raw", "sRGB")
#: Output name -> the channels of the RGBA texel it carries.
OUTPUT_CHANNELS = {"rgb": (0, 1, 2), "rgba": (0, 1, 2, 3), "r": (0,), "g": (1,), "b": (2,), "a": (3,)}

_DEFAULT_FALLBACK = (0.0, 0.0, 0.0, 1.0)
_UNIT_SCALE = (1.0, 1.0, 1.0, 1.0)
_NO_BIAS = (0.0, 0.0, 0.0, 0.0)
_NO_ASSET = Sdf.AssetPath("")


def _wrapped_index(index: np.ndarray, size: int, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """(texel index in [0, size), inside) for integer texel coordinates under a wrap mode;
    ``inside`` is False where the black border is sampled."""
    if mode == "repeat":
        return np.mod(index, size), np.ones(index.shape, dtype=bool)
    if mode == "mirror":
        period = np.mod(index, 2 * size)
        return np.where(period < size, period, 2 * size - 1 - period), np.ones(index.shape, dtype=bool)
    if mode == "clamp":
        return np.minimum(np.maximum(index, 0), size - 1), np.ones(index.shape, dtype=bool)
    inside = (index >= 0) & (index < size)  # black
    return np.minimum(np.maximum(index, 0), size - 1), inside  # np.clip's wrapper costs more than the work here


def sample_bilinear(texels: np.ndarray, st: np.ndarray, wrap_s: str = "black", wrap_t: str = "black") -> np.ndarray:
    """Bilinear texture lookup, as GL_LINEAR at mipmap level 0.

    Args:
        texels: (height, width, C) values, row 0 at t = 0.
        st: (N, 2) texture coordinates (finite).
        wrap_s, wrap_t: "black", "clamp", "repeat" or "mirror".

    Returns:
        (N, C) float64 samples; the black border is 0 in every channel.
    """
    height, width, channels = texels.shape[:3]
    return _bilinear(lambda rows, columns: texels[rows, columns], height, width, channels, st, wrap_s, wrap_t)


def _bilinear(lookup, height: int, width: int, channels: int, st: np.ndarray, wrap_s: str, wrap_t: str) -> np.ndarray:
    """``sample_bilinear`` on texels given by ``lookup(rows, columns)`` -> (N, channels) float64
    (called once, for the four taps of every point together)."""
    st = np.asarray(st, dtype=np.float64).reshape(-1, 2)
    count = st.shape[0]
    # texel space: centres at integers; far coordinates are folded first (repeat/mirror) or
    # clipped (clamp/black) so that floor() stays exact and int64 cannot overflow
    x = _fold(st[:, 0], width, wrap_s) * width - 0.5
    y = _fold(st[:, 1], height, wrap_t) * height - 0.5
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = (x - x0)[:, None]
    fy = (y - y0)[:, None]
    x0 = x0.astype(np.int64)
    y0 = y0.astype(np.int64)
    taps = []  # (rows, columns, inside, wx, wy) in the order the weighted texels are summed
    columns = [_wrapped_index(x0 + dx, width, wrap_s) for dx in (0, 1)]  # the same for both rows
    bordered = "black" in (wrap_s, wrap_t)  # else every tap is inside the image
    for dy, wy in ((0, 1.0 - fy), (1, fy)):
        rows, rows_inside = _wrapped_index(y0 + dy, height, wrap_t)
        for dx, wx in ((0, 1.0 - fx), (1, fx)):
            column, columns_inside = columns[dx]
            taps.append((rows, column, (rows_inside & columns_inside)[:, None] if bordered else None, wx, wy))
    texels = lookup(np.concatenate([tap[0] for tap in taps]), np.concatenate([tap[1] for tap in taps]))
    result = np.zeros((count, channels), dtype=np.float64)
    for number, (_, _, inside, wx, wy) in enumerate(taps):
        weighted = wx * wy * texels[number * count:(number + 1) * count]
        result += weighted if inside is None else np.where(inside, weighted, 0.0)  # where(True, w, 0) is w
    return result


def _fold(coordinate: np.ndarray, size: int, mode: str) -> np.ndarray:
    """Coordinates brought near [0, 1] without changing what the wrap mode samples."""
    if mode == "repeat":
        return coordinate - np.floor(coordinate)
    if mode == "mirror":
        return coordinate - 2.0 * np.floor(coordinate / 2.0)  # period 2 in st
    return np.minimum(np.maximum(coordinate, -1.0), 2.0)  # clamp / black: past one texel outside, all alike


def _fold_one(coordinate: float, mode: str) -> float:
    """``_fold`` of one coordinate (a zero's sign may differ: the next step, ``* size - 0.5``,
    gives the same number for both)."""
    if mode == "repeat":
        return coordinate - math.floor(coordinate)
    if mode == "mirror":
        return coordinate - 2.0 * math.floor(coordinate / 2.0)
    return min(max(coordinate, -1.0), 2.0)


def _wrapped_one(index: int, size: int, mode: str) -> tuple[int, bool]:
    """``_wrapped_index`` of one integer texel coordinate."""
    if mode == "repeat":
        return index % size, True
    if mode == "mirror":
        period = index % (2 * size)
        return (period if period < size else 2 * size - 1 - period), True
    if mode == "clamp":
        return min(max(index, 0), size - 1), True
    return min(max(index, 0), size - 1), 0 <= index < size


@dataclass(frozen=True)
class UVTexture:
    """One UsdUVTexture node, read.

    Attributes:
        node: the shader's prim path (for messages).
        file: the authored asset path; resolved: its resolved path ("" if unresolved).
        wrap_s, wrap_t: the resolved wrap modes ("black", "clamp", "repeat", "mirror").
        scale, bias, fallback: float4 each.
        color_space: "auto", "raw" or "sRGB".
        st_primvar: the primvar a connected UsdPrimvarReader_float2 reads, or None.
        st_value: the st used where there is no primvar (the reader's fallback, else the
            node's own inputs:st, default (0, 0)), before ``st_transform``.
        st_transform: ((scale s, t), rotation in degrees, (translation s, t)) of a
            UsdTransform2d between the reader and the node, applied to every st; or None.
    """

    node: str
    file: str
    resolved: str
    wrap_s: str
    wrap_t: str
    scale: tuple[float, float, float, float]
    bias: tuple[float, float, float, float]
    fallback: tuple[float, float, float, float]
    color_space: str
    st_primvar: str | None
    st_value: tuple[float, float]
    st_transform: tuple | None = None
    #: where its image is decoded: the run's (``image_store``), else its own
    images: ImageStore = field(default_factory=ImageStore, compare=False, repr=False)
    _warned: set = field(default_factory=set, compare=False, repr=False)
    _constant: list = field(default_factory=list, compare=False, repr=False)  # its (1, 4) sample at st_value

    def image(self, warn: Callable[[str], None] | None = None) -> DecodedImage | None:
        """The decoded image, or None (and one warning per file) when it cannot be read."""
        problem = None
        if not self.resolved:
            problem = "cannot be resolved"
        else:
            try:
                return self.images.get(self.resolved, self.color_space)
            except ValueError as error:
                problem = str(error)
        if warn is not None:
            self._warn_once(warn, f"{self.node}: texture {self.file!r} {problem}; using its fallback {list(self.fallback)}")
        return None

    def _warn_once(self, warn: Callable[[str], None], message: str) -> None:
        """Each message once per node read (the caller's warn dedups across reads)."""
        if message not in self._warned:
            self._warned.add(message)
            warn(message)

    def sample(self, st: np.ndarray | None, count: int, warn: Callable[[str], None] | None = None) -> np.ndarray:
        """RGBA values of the node at ``count`` points.

        Args:
            st: (count, 2) texture coordinates, or None to use ``st_value`` everywhere.
            count: the number of points.
            warn: where a warning about an unreadable file goes.

        Returns:
            (count, 4) float64: ``texel * scale + bias``, or the fallback where the image
            cannot be read.
        """
        image = self.image(warn)
        if image is None:
            return np.broadcast_to(np.asarray(self.fallback, dtype=np.float64), (count, 4)).copy()
        if st is None:  # one value everywhere: sampled once per node (every step is elementwise)
            if not self._constant:
                key = (self.resolved, self.color_space, self.st_value, self.st_transform, self.wrap_s, self.wrap_t, self.scale,
                       self.bias, self.fallback)
                self._constant.append(self.images.constant_sample(key, lambda: self._sample_one(image)))
            return np.repeat(self._constant[0], count, axis=0)
        return self._sample(image, np.asarray(st, dtype=np.float64).reshape(-1, 2))

    def _sample_one(self, image: DecodedImage) -> np.ndarray:
        """``_sample`` at ``st_value`` alone, (1, 4): the same IEEE double operations in the same
        order on Python floats (numpy's are elementwise, none fused), instead of some forty numpy
        calls on one-element arrays; the four texels are read by ``image.texel``."""
        s, t = self.st_value
        if self.st_transform is not None:  # apply_transform2d on one point
            (scale_s, scale_t), rotation, (move_s, move_t) = self.st_transform
            s, t = s * scale_s, t * scale_t
            angle = math.radians(rotation)
            cos, sin = math.cos(angle), math.sin(angle)
            s, t = cos * s - sin * t + move_s, sin * s + cos * t + move_t
        if not (math.isfinite(s) and math.isfinite(t)):  # no coordinate, no texel
            return np.asarray([self.fallback], dtype=np.float64)
        height, width = image.height, image.width
        x = _fold_one(s, self.wrap_s) * width - 0.5
        y = _fold_one(t, self.wrap_t) * height - 0.5
        x0, y0 = math.floor(x), math.floor(y)
        fx, fy = x - x0, y - y0
        taps = []  # (row, column, inside, wx, wy) in _bilinear's order
        for dy, wy in ((0, 1.0 - fy), (1, fy)):
            row, row_inside = _wrapped_one(y0 + dy, height, self.wrap_t)
            for dx, wx in ((0, 1.0 - fx), (1, fx)):
                column, column_inside = _wrapped_one(x0 + dx, width, self.wrap_s)
                taps.append((row, column, row_inside and column_inside, wx, wy))
        texels = [image.texel(row, column) for row, column, _, _, _ in taps]
        result = [0.0, 0.0, 0.0, 0.0]
        for number, (_, _, inside, wx, wy) in enumerate(taps):
            weight = wx * wy
            for channel in range(4):
                result[channel] += weight * texels[number][channel] if inside else 0.0
        values = [value * scale + bias for value, scale, bias in zip(result, self.scale, self.bias)]
        return np.asarray([values], dtype=np.float64)

    def _sample(self, image: DecodedImage, st: np.ndarray) -> np.ndarray:
        st = apply_transform2d(st, self.st_transform)
        finite = np.isfinite(st).all(axis=1)
        everywhere = bool(finite.all())  # the usual case: no where() needed (where(True, v, _) is v)
        texels = _bilinear(image.at, image.height, image.width, 4, st if everywhere else np.where(finite[:, None], st, 0.0),
                           self.wrap_s, self.wrap_t)
        values = texels * np.asarray(self.scale) + np.asarray(self.bias)
        return values if everywhere else np.where(finite[:, None], values, np.asarray(self.fallback))  # no coordinate, no texel


def shader_inputs(shader: UsdShade.Shader) -> dict[str, UsdShade.Input]:
    """The shader's inputs by base name: those ``GetInput(name)`` finds (authored or built in),
    in one call instead of one per name."""
    return {shader_input.GetBaseName(): shader_input for shader_input in shader.GetInputs(onlyAuthored=False)}


def is_connected(shader_input: UsdShade.Input) -> bool:
    """``HasConnectedSource``, asked only when a connection is authored (none authored: none)."""
    return shader_input.GetAttr().HasAuthoredConnections() and shader_input.HasConnectedSource()


def _input_value(shader: UsdShade.Shader, name: str, default, inputs: dict | None = None):
    """An input's value: its own, or that of the Material/NodeGraph interface input it is
    connected to (e.g. a primvar reader's varname from ``inputs:frame:stPrimvarName``).
    ``inputs``: ``shader_inputs(shader)``, when known."""
    shader_input = (shader_inputs(shader) if inputs is None else inputs).get(name)
    if shader_input is None:
        return default
    if is_connected(shader_input):
        for attr in shader_input.GetValueProducingAttributes(shaderOutputsOnly=False):
            if UsdShade.Utils.GetType(attr.GetName()) != UsdShade.AttributeType.Output:
                value = attr.Get()
                if value is not None:
                    return value
    value = shader_input.Get()
    return default if value is None else value


def _connected_shader(shader_input) -> UsdShade.Shader | None:
    """The shader whose output drives ``shader_input`` (through node graphs), or None."""
    if not shader_input or not is_connected(shader_input):
        return None
    for attr in shader_input.GetValueProducingAttributes(shaderOutputsOnly=True):
        return UsdShade.Shader(attr.GetPrim())
    return None


def _float2(value, default: tuple[float, float]) -> tuple[float, float]:
    try:
        numbers = tuple(float(c) for c in value)
    except TypeError:
        return default
    return numbers if len(numbers) == 2 and all(math.isfinite(c) for c in numbers) else default  # type: ignore[return-value]


def _float4(value, default, node: str, name: str, problems: list[str]) -> tuple[float, float, float, float]:
    if value is default:  # not authored: the (valid) default itself
        return default
    try:
        values = tuple(float(c) for c in value)
    except TypeError:
        values = ()
    if len(values) != 4 or not all(math.isfinite(c) for c in values):
        problems.append(f"{node}: inputs:{name} = {value!r} is not four finite numbers; using {list(default)}")
        return default
    return values  # type: ignore[return-value]


def _wrap(value, node: str, name: str, problems: list[str]) -> str:
    mode = str(value)
    if mode not in WRAP_MODES:
        problems.append(f"{node}: inputs:{name} = {mode!r} is not one of {', '.join(WRAP_MODES)}; using 'black'")
        return "black"
    return "black" if mode == "useMetadata" else mode  # no format Pillow reads carries a wrap opinion


def _st_source(
    shader: UsdShade.Shader, node: str, problems: list[str], inputs: dict
) -> tuple[str | None, tuple[float, float], tuple[tuple[float, float], float, tuple[float, float]] | None]:
    """(primvar name, st where there is none, UsdTransform2d (scale, rotation, translation) or
    None) from the node's inputs:st (``inputs``: ``shader_inputs(shader)``)."""
    st_input = inputs.get("st")
    default = (0.0, 0.0)
    if st_input is None:
        return None, default, None
    source = _connected_shader(st_input)
    if source is None:
        return None, _float2(_input_value(shader, "st", default, inputs), default), None
    transform = None
    if str(source.GetShaderId() or "") == "UsdTransform2d":
        # UsdPreviewSurface spec: result = in x scale, rotated by rotation degrees
        # counter-clockwise about the origin, then translated
        transform_inputs = shader_inputs(source)
        transform = (
            _float2(_input_value(source, "scale", (1.0, 1.0), transform_inputs), (1.0, 1.0)),
            float(_input_value(source, "rotation", 0.0, transform_inputs)),
            _float2(_input_value(source, "translation", default, transform_inputs), default),
        )
        if not math.isfinite(transform[1]):
            transform = (transform[0], 0.0, transform[2])
        inner = _connected_shader(transform_inputs.get("in"))
        if inner is None:
            return None, _float2(_input_value(source, "in", default, transform_inputs), default), transform
        source = inner
    reader_id = str(source.GetShaderId() or "")
    if not reader_id.startswith("UsdPrimvarReader_float2"):
        problems.append(f"{node}: inputs:st is driven by {source.GetPath()} ({reader_id or 'no info:id'}), "
                        "not a UsdPrimvarReader_float2 (or a UsdTransform2d of one); sampling at (0, 0)")
        return None, default, None
    reader_inputs = shader_inputs(source)
    varname = _input_value(source, "varname", "", reader_inputs)
    fallback = _float2(_input_value(source, "fallback", default, reader_inputs), default)
    return (str(varname) or None), fallback, transform


def apply_transform2d(st: np.ndarray, transform) -> np.ndarray:
    """UsdTransform2d on (N, 2) st: scale, then rotation (degrees, counter-clockwise), then translation."""
    if transform is None:
        return st
    (scale_s, scale_t), rotation, (move_s, move_t) = transform
    s, t = st[:, 0] * scale_s, st[:, 1] * scale_t
    angle = math.radians(rotation)
    cos, sin = math.cos(angle), math.sin(angle)
    return np.stack([cos * s - sin * t + move_s, sin * s + cos * t + move_t], axis=1)


def read_uv_texture(shader: UsdShade.Shader, warn: Callable[[str], None] | None = None, images: ImageStore | None = None) -> UVTexture:
    """Read a UsdUVTexture shader node (inputs at their default time: textures do not animate here).

    Args:
        shader: a shader whose info:id is UsdUVTexture.
        warn: where repaired inputs are reported (one line each, naming the node and input).
        images: where its image is decoded (the run's ``image_store``, shared by every node
            of the run); None: the node's own.
    """
    node = str(shader.GetPath())
    problems: list[str] = []
    inputs = shader_inputs(shader)
    asset = _input_value(shader, "file", _NO_ASSET, inputs)
    file = asset.path if isinstance(asset, Sdf.AssetPath) else str(asset)
    resolved = asset.resolvedPath if isinstance(asset, Sdf.AssetPath) else ""
    color_space = str(_input_value(shader, "sourceColorSpace", "auto", inputs))
    if color_space not in COLOR_SPACES:
        problems.append(f"{node}: inputs:sourceColorSpace = {color_space!r} is not one of {', '.join(COLOR_SPACES)}; using 'auto'")
        color_space = "auto"
    st_primvar, st_value, st_transform = _st_source(shader, node, problems, inputs)
    authored_s, authored_t = (_input_value(shader, name, "useMetadata", inputs) for name in ("wrapS", "wrapT"))
    wrap_s, wrap_t = _wrap(authored_s, node, "wrapS", problems), _wrap(authored_t, node, "wrapT", problems)
    if st_primvar is None and str(authored_s) == str(authored_t) == "useMetadata":
        # A texture read at one constant st is one colour over the mesh: its texel there,
        # not a blend with a black border (see the module docstring, "constant st").
        wrap_s = wrap_t = "clamp"
    texture = UVTexture(
        node=node,
        file=file,
        resolved=resolved or "",
        wrap_s=wrap_s,
        wrap_t=wrap_t,
        scale=_float4(_input_value(shader, "scale", _UNIT_SCALE, inputs), _UNIT_SCALE, node, "scale", problems),
        bias=_float4(_input_value(shader, "bias", _NO_BIAS, inputs), _NO_BIAS, node, "bias", problems),
        fallback=_float4(_input_value(shader, "fallback", _DEFAULT_FALLBACK, inputs), _DEFAULT_FALLBACK, node, "fallback", problems),
        color_space=color_space,
        st_primvar=st_primvar,
        st_value=st_value,
        st_transform=st_transform,
        **({} if images is None else {"images": images}),
    )
    if warn is not None:
        for problem in problems:
            warn(problem)
    return texture


# ---------------------------------------------------------------------------------------------
# Per mesh: primvars at the mesh's elements, textures sampled there


def texture_mean(texture: UVTexture, warn: Callable[[str], None] | None = None, channels: tuple[int, ...] = (0, 1, 2, 3)) -> np.ndarray:
    """The node's RGBA averaged over its image, ``mean(texel) * scale + bias`` (float64 (4,)).

    What a texture contributes where one value must stand for the whole mesh (an input the
    engine cannot take per vertex). The fallback when the image cannot be read. Only the
    RGBA ``channels`` asked for are averaged (a channel's mean costs a pass over the image);
    the others are 0.
    """
    image = texture.image(warn)
    if image is None:
        return np.asarray(texture.fallback, dtype=np.float64)
    mean = np.zeros(4, dtype=np.float64)
    for channel in channels:
        mean[channel] = image.channel_mean(channel)
    return mean * np.asarray(texture.scale) + np.asarray(texture.bias)


#: The element domains per-element values are computed on.
DOMAINS = ("constant", "vertex", "faceVarying")


def domain_of(interpolation: str) -> str:
    """The smallest domain holding a primvar of ``interpolation``: uniform needs face corners."""
    if interpolation == "constant":
        return "constant"
    return "vertex" if interpolation in ("vertex", "varying") else "faceVarying"


def to_domain(values: np.ndarray, interpolation: str, domain: str, topology: MeshTopology) -> np.ndarray:
    """Per-element ``values`` of ``interpolation`` at every element of ``domain`` (rows)."""
    values = np.asarray(values)
    if interpolation == "constant":
        return np.repeat(values[:1], 1 if domain == "constant" else topology.count(domain), axis=0)
    if domain == "vertex":
        if interpolation not in ("vertex", "varying"):
            raise ValueError(f"{interpolation} values cannot be placed per vertex")
        return values
    if interpolation == "uniform":
        return np.repeat(values, topology.face_vertex_counts, axis=0)
    if interpolation in ("vertex", "varying"):
        return values[topology.face_vertex_indices]
    return values


def read_mesh_primvar(mesh_prim, name: str, time, width: int, topology: MeshTopology) -> tuple[np.ndarray, str] | None:
    """(flattened values (n, width) float64, interpolation) of ``primvars:<name>``, or None.

    None when the mesh has no such primvar with a value (the reader's fallback applies).

    Raises:
        ValueError: values of another width, non-finite values, or a count that does not
            match the interpolation; the message names the mesh and the primvar.
    """
    from pxr import UsdGeom

    primvar = UsdGeom.PrimvarsAPI(mesh_prim).GetPrimvar(name)
    if not primvar or not primvar.HasValue():
        return None
    values = primvar.ComputeFlattened(time)
    if values is None:
        return None
    where = f"{mesh_prim.GetPath()}: {primvar.GetName()}"
    interpolation = str(primvar.GetInterpolation())
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{where} does not hold numbers") from None
    if array.size % width or (array.ndim > 1 and array.shape[-1] != width):
        raise ValueError(f"{where} must hold {width}-component values for its primvar reader")
    array = array.reshape(-1, width)
    if not np.isfinite(array).all():
        raise ValueError(f"{where} holds non-finite values")
    if interpolation not in ("constant", "uniform", "vertex", "varying", "faceVarying"):
        raise ValueError(f"{where} has unknown interpolation {interpolation!r}")
    expected = topology.count(interpolation)
    if len(array) != expected:
        raise ValueError(f"{where} has {len(array)} values; {interpolation} interpolation needs {expected}")
    return array, interpolation


def collapse_to_vertex(values: np.ndarray, topology: MeshTopology) -> np.ndarray | None:
    """Per-corner ``values`` (C, k) as per-point values (P, k) when every corner of each point
    holds the same value (the UVs have no seam there), else None. Unused points get 0."""
    indices = topology.face_vertex_indices
    per_point = np.zeros((topology.point_count, values.shape[1]), dtype=values.dtype)
    per_point[indices] = values  # some corner's value, per point
    if not np.array_equal(per_point[indices], values):
        return None
    return per_point
