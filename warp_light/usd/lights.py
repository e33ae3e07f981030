"""UsdLux lights to GL lights (``warp_light.model.Light``), in world space.

The lights half of the "USD to GL" contract (docs/usd-to-gl.md, sections "Lights"); every
UsdLux attribute name the project reads appears in this module or ``usd.light_values``.

* Colour C = color x intensity x 2^exposure (x the blackbody colour of colorTemperature when
  enableColorTemperature is on). GL diffuse = C x diffuse, GL specular = C x specular, GL
  ambient = the custom attribute ``gl:ambient`` (default black).
* DistantLight: directional (w = 0) towards the light's +Z axis in world space.
* SphereLight, DiskLight, RectLight, CylinderLight: positional at the light's world origin.
  DiskLight and RectLight: a one-sided Lambertian emitter, cutoff 90, exponent 1 + focus
  (ShapingAPI's focus multiplies the emitter's cosine), direction the light's -Z axis.
  SphereLight and CylinderLight with ShapingAPI: cutoff ``shaping:cone:angle`` (>= 180: no
  spot; 90 where focus > 0 and the cone is wider: the same light), exponent ``shaping:focus``.
  Negative focus is ignored; softness, focus tint and IES warn (``_spot_shape``).
* Falloff, per light (``light_falloff``): a light that authors any ``gl:*`` attribute is a GL
  light (its colour as it is, ``gl:attenuation`` (k0, k1, k2), default GL's (1, 0, 0)); every
  other light gets Storm's approximation (``_physical_falloff``): 1 / d^2, diffuse colour x
  area / pi (a DistantLight's x its solid angle / pi). ``falloff="gl"`` or ``"physical"``
  forces one mode for every light.
* DomeLight: its colour C x ``inputs:diffuse`` x its texture's mean colour is the scene
  ambient (``read_scene_ambient``).

Attributes are read through the UsdLux getters; an attribute without an authored value falls
back to its pre-21.02 name (without the ``inputs:`` prefix) when that one is authored.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdLux

from ..model import RGBA, Light
from .light_values import (
    custom_triple,
    light_color,
    read_attribute,
    scale,
    schema_number,
)
from .transforms import overflow_reason, transform_source, unit_axis, world_matrix
from .values import exact_bool

__all__ = [
    "SceneLight",
    "read_lights",
    "read_scene_ambient",
    "light_prims",
    "light_reaches",
    "default_headlight",
    "light_falloff",
    "clamp_warning",
    "FALLOFFS",
]

Warn = Callable[[str], None]

#: The ``falloff`` modes: GL's own attenuation (gl:attenuation) or Storm's inverse square.
#: ``None`` (the default) chooses per light (``light_falloff``).
FALLOFFS = ("gl", "physical")

#: The namespace of the custom attributes that make a light a GL light (``light_falloff``).
GL_NAMESPACE = "gl"

# Custom attributes extending UsdLux with the GL parameters it has no equivalent for.
GL_AMBIENT = "gl:ambient"
GL_ATTENUATION = "gl:attenuation"

_DISTANT_KIND = "DistantLight"
_POSITIONAL_KINDS = ("SphereLight", "DiskLight", "RectLight", "CylinderLight")
_ONE_SIDED_KINDS = ("DiskLight", "RectLight")
_DOME_KINDS = ("DomeLight", "DomeLight_1")

#: Cone angles at and above this (degrees) are no spot at all.
_NO_SPOT_CUTOFF = 180.0

_TRAVERSAL = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)

#: Storm's Lambert term is diffuseColor / pi for every direct light, in UsdPreviewSurface
#: (usdShaders/shaders/previewSurface.glslfx, evaluateDirectDiffuse) and in the fallback
#: surface (hdSt/shaders/simpleLighting.glslfx, integrateLightsDefault: light.diffuse / PI).
#: GL's is d_cm d_cli (n.l), so a physical light's diffuse colour carries the 1 / pi: the
#: materials keep their GL meaning. Storm writes PI as 3.1415; math.pi differs by 3e-5.
_LAMBERT = 1.0 / math.pi


@dataclass(frozen=True)
class SceneLight:
    """A UsdLux light as the GL light it maps to, with what light linking needs.

    Attributes:
        path: the light prim's path (an instance proxy path inside instances).
        light: the GL parameters, in world space.
        kind: the prim's type name, e.g. ``"DistantLight"``.
        link: the membership query of the light's ``collection:lightLink``, computed once;
            ``None`` lights every mesh (the default headlight).
    """

    path: str
    light: Light
    kind: str
    link: Usd.UsdCollectionMembershipQuery | None = field(default=None, compare=False, repr=False)


# ---------------------------------------------------------------------------------------------
# Geometry


def _world_matrix(prim: Usd.Prim, xform_cache: UsdGeom.XformCache) -> np.ndarray:
    matrix = world_matrix(xform_cache, prim)
    reason = overflow_reason(matrix)
    if reason is not None:
        raise ValueError(f"{_transform_where(prim)}: {reason}")
    return matrix


def _transform_where(prim: Usd.Prim) -> str:
    """"prim.attribute" of the transform op to blame for a light's world transform."""
    source, attribute = transform_source(prim)
    return f"{source.GetPath()}.{attribute}"


def _world_axis(prim: Usd.Prim, matrix: np.ndarray, sign: float) -> tuple[float, float, float]:
    """The unit world-space direction of the light's local +Z (sign 1) or -Z (sign -1) axis.

    The axis is transformed as a direction by the world matrix (row vectors, as USD and
    Storm do), so a mirroring transform mirrors the light with it. An axis the transform
    collapses to (almost) zero has no direction: an error naming the prim.
    """
    axis = unit_axis(matrix, 2, sign)
    if axis is None:
        raise ValueError(f"{_transform_where(prim)}: the world transform collapses the light's Z axis to zero")
    return axis


def _world_origin(prim: Usd.Prim, matrix: np.ndarray) -> tuple[float, float, float]:
    """The light's local origin in world space (homogeneous: divided by w, as Gf's Transform does)."""
    w = float(matrix[3, 3])
    with np.errstate(over="ignore", invalid="ignore"):
        inverse_w = np.float64(1.0) / w if w != 0.0 else 1.0  # GfProject: no divide by a zero w
        point = tuple(float(c) for c in matrix[3, :3] * inverse_w)
    if not all(math.isfinite(c) for c in point):
        raise ValueError(f"{_transform_where(prim)}: the world transform puts the light at a non-finite position")
    return point  # type: ignore[return-value]


def _spot_shape(prim: Usd.Prim, kind: str, time, warn: Warn) -> tuple[float, float]:
    """(cutoff in degrees, exponent) of a positional light; cutoff 180 is no spot.

    DiskLight and RectLight are one-sided emitters: a cosine (exponent 1) into their -Z
    hemisphere. ShapingAPI's focus multiplies that distribution, cos x cos^focus, so the
    exponent is 1 + focus; an applied ShapingAPI with nothing authored (cone 90, focus 0)
    leaves the light as it was. GL's spot factor max(cos, 0)^e vanishes behind the light
    for e >= 1, so a cone of 90 degrees or more is the same as 90: the emitter never lights
    what is behind it (Storm does, see docs/usd-to-gl.md), and focus survives any cone.
    SphereLight and CylinderLight with ShapingAPI: cutoff = cone, exponent = focus; where
    focus > 0 a cone above 90 equals 90 for the same reason (focus is kept at cone >= 180),
    and a cone >= 180 with focus 0 is no spot. A negative focus is ignored (UsdLux: "values
    < 0 are ignored"; Storm clamps it to 0).
    """
    path = str(prim.GetPath())
    one_sided = kind in _ONE_SIDED_KINDS
    if not prim.HasAPI(UsdLux.ShapingAPI):
        return (90.0, 1.0) if one_sided else (_NO_SPOT_CUTOFF, 0.0)
    shaping = UsdLux.ShapingAPI(prim)
    angle = schema_number(path, shaping.GetShapingConeAngleAttr(), time, minimum=0.0)
    focus = max(0.0, schema_number(path, shaping.GetShapingFocusAttr(), time))
    _warn_ignored_shaping(prim, shaping, time, warn)
    if one_sided:
        return (min(angle, 90.0), 1.0 + focus)
    if focus > 0.0:
        return (min(angle, 90.0), focus)
    return (min(angle, _NO_SPOT_CUTOFF), 0.0)


def _warn_ignored_shaping(prim: Usd.Prim, shaping: UsdLux.ShapingAPI, time, warn: Warn) -> None:
    """One warning per light naming the ShapingAPI inputs GL has no equivalent for, where they
    are authored with an effect: cone softness > 0, a focus tint other than black... any
    value other than the schema's fallback, and any IES profile."""
    ignored = []
    definition = prim.GetPrimDefinition()
    for attr in (shaping.GetShapingConeSoftnessAttr(), shaping.GetShapingFocusTintAttr(), shaping.GetShapingIesFileAttr()):
        name, value = read_attribute(attr, time)
        fallback = definition.GetAttributeFallbackValue(attr.GetName())
        if value is None or value == fallback:
            continue
        if isinstance(value, Sdf.AssetPath) and not value.path:
            continue
        ignored.append(name)
    if ignored:
        warn(f"{prim.GetPath()}: {', '.join(ignored)} ignored (no GL equivalent: GL's spot has a hard cone edge and one colour)")


# ---------------------------------------------------------------------------------------------
# Falloff


def _emitter_area(prim: Usd.Prim, kind: str, time) -> float:
    """The area Storm scales an un-normalized light by (HdStLight::_ApproximateAreaLight).

    "The area of the maximum possible facing profile": pi r^2 for spheres and disks,
    width x height for rects, and length x radius for cylinders (Storm's own product,
    kept so that the result matches usdview). A DistantLight's "area" is the solid angle
    of its cone of apex ``inputs:angle``: 2 pi (1 - cos(angle / 2)) steradians.
    """
    path = str(prim.GetPath())
    if kind == _DISTANT_KIND:
        angle = schema_number(path, UsdLux.DistantLight(prim).GetAngleAttr(), time, minimum=0.0)
        return 2.0 * math.pi * (1.0 - math.cos(math.radians(angle) / 2.0))
    if kind == "SphereLight":
        radius = schema_number(path, UsdLux.SphereLight(prim).GetRadiusAttr(), time, minimum=0.0)
        return math.pi * radius * radius
    if kind == "DiskLight":
        radius = schema_number(path, UsdLux.DiskLight(prim).GetRadiusAttr(), time, minimum=0.0)
        return math.pi * radius * radius
    if kind == "RectLight":
        rect = UsdLux.RectLight(prim)
        width = schema_number(path, rect.GetWidthAttr(), time, minimum=0.0)
        height = schema_number(path, rect.GetHeightAttr(), time, minimum=0.0)
        return width * height
    cylinder = UsdLux.CylinderLight(prim)
    length = schema_number(path, cylinder.GetLengthAttr(), time, minimum=0.0)
    radius = schema_number(path, cylinder.GetRadiusAttr(), time, minimum=0.0)
    return length * radius


def _physical_falloff(prim: Usd.Prim, kind: str, time) -> tuple[tuple[float, float, float], float]:
    """(attenuation, colour scale) of Storm's approximation of a UsdLux light.

    Storm (pxr/imaging/hdSt/light.cpp, HdStLight::_ApproximateAreaLight) lights with a
    GL-style light: attenuation (k0, k1, k2) = (0, 0, 1), i.e. 1 / d^2 (none for distant
    lights), and, unless ``inputs:normalize`` is on, intensity multiplied by the emitter's
    area (a DistantLight's solid angle). The caller divides the diffuse colour by pi
    (``_LAMBERT``).
    """
    path = str(prim.GetPath())
    name, value = read_attribute(UsdLux.LightAPI(prim).GetNormalizeAttr(), time)
    normalize = exact_bool(path, name, value)
    area = 1.0 if normalize else _emitter_area(prim, kind, time)
    return ((0.0, 0.0, 1.0), area)


def _gl_attenuation(prim: Usd.Prim, time) -> tuple[float, float, float]:
    attenuation = custom_triple(prim, GL_ATTENUATION, time, (1.0, 0.0, 0.0))
    if all(k == 0.0 for k in attenuation):
        raise ValueError(f"{prim.GetPath()}: {GL_ATTENUATION} must not be all zero, got {attenuation!r}")
    return attenuation


# ---------------------------------------------------------------------------------------------
# Lights


def _relies_on_sun_fallback(prim: Usd.Prim) -> bool:
    """A DistantLight whose intensity is UsdLux's fallback (50000)."""
    if str(prim.GetTypeName()) != _DISTANT_KIND:
        return False
    attr = UsdLux.LightAPI(prim).GetIntensityAttr()
    legacy = prim.GetAttribute(attr.GetName().removeprefix("inputs:"))
    if attr.HasAuthoredValue() or (legacy and legacy.HasAuthoredValue()):
        return False
    fallback = prim.GetPrimDefinition().GetAttributeFallbackValue(attr.GetName())
    return fallback is not None and float(fallback) > 1.0


def _warn_sun_fallback(prim: Usd.Prim, api: UsdLux.LightAPI, warn: Warn) -> None:
    """UsdLux's fallback DistantLight intensity (50000, a sun meant for Storm's solid-angle
    scaling) saturates GL lighting: say so when a file relies on it."""
    attr = api.GetIntensityAttr()
    if _relies_on_sun_fallback(prim):
        fallback = prim.GetPrimDefinition().GetAttributeFallbackValue(attr.GetName())
        warn(
            f"{prim.GetPath()}: {attr.GetName()} is not authored and UsdLux's fallback for a DistantLight "
            f"is {float(fallback):g}, which saturates GL lighting (author it, or use falloff 'physical')"
        )


def _is_visible(prim: Usd.Prim, time) -> bool:
    return UsdGeom.Imageable(prim).ComputeVisibility(time) != UsdGeom.Tokens.invisible


def light_falloff(prim: Usd.Prim, falloff: str | None = None) -> str:
    """The falloff mode of one light: ``"gl"`` or ``"physical"``.

    Args:
        prim: a UsdLux light prim.
        falloff: ``"gl"`` or ``"physical"`` forces that mode (the ``--falloff`` option, or
            the layer's ``customLayerData["warpLight"]["falloff"]``); ``None`` decides per
            light: a light that authors any ``gl:*`` property (``gl:attenuation``,
            ``gl:ambient``, ...) was written for GL, so its intensity is a GL colour; any
            other light carries UsdLux's physical intensity and gets Storm's approximation.
    """
    if falloff is not None:
        return falloff
    return "gl" if prim.GetAuthoredPropertiesInNamespace(GL_NAMESPACE) else "physical"


def _peak_above_one(light: Light) -> float | None:
    """The largest colour component of a light that reaches lit vertices undiminished by
    distance (directional, or constant attenuation), when it exceeds 1; else None."""
    colours = (*light.ambient[:3], *light.diffuse[:3], *light.specular[:3])
    k0, k1, k2 = light.attenuation
    if light.position[3] != 0.0 and (k1 != 0.0 or k2 != 0.0):
        return None  # depends on the distance: clamp_warning judges the lit colours instead
    peak = max(colours) / (k0 if light.position[3] != 0.0 else 1.0)
    return peak if peak > 1.0 else None


def clamp_warning(colours, mesh_path: str, *, fraction: float = 0.5) -> str | None:
    """The warning for a mesh whose lit colours mostly saturate, or None.

    Args:
        colours: (N, 3) or (N, 4) lit colours as the engine returns them (clamped to [0, 1]).
        mesh_path: the mesh prim's path, for the message.
        fraction: the share of vertices at which the warning starts (more than half).

    Returns:
        One line when more than ``fraction`` of the N elements have an RGB channel clamped
        (>= 1), else None. The caller passes it to its ``warn``.
    """
    import numpy as np  # only here: the rest of the module needs no numpy

    rgb = np.asarray(colours)[:, :3]
    if rgb.shape[0] == 0:
        return None
    # by the largest channel of each row (fmax skips NaN, as any() does): column passes, where
    # any(axis=1) over an (N, 3) view of (N, 4) rows runs row by row (1.4 ms for 62,500 rows)
    clamped = int(np.count_nonzero(np.fmax(np.fmax(rgb[:, 0], rgb[:, 1]), rgb[:, 2]) >= 1.0))
    if clamped <= fraction * rgb.shape[0]:
        return None
    return (
        f"{mesh_path}: {clamped} of {rgb.shape[0]} lit colours saturate (a channel clamped to 1); "
        "the lights are too bright for GL's [0, 1] colours (try falloff 'physical', or lower the intensities)"
    )


def _gl_light(prim: Usd.Prim, kind: str, time, xform_cache: UsdGeom.XformCache, falloff: str, warn: Warn) -> Light:
    """The world-space GL light of one distant or positional UsdLux light (falloff decided)."""
    path = str(prim.GetPath())
    api = UsdLux.LightAPI(prim)
    color = light_color(prim, time, warn)
    diffuse = scale(color, schema_number(path, api.GetDiffuseAttr(), time, minimum=0.0), f"{path}: the light colour x inputs:diffuse")
    specular = scale(color, schema_number(path, api.GetSpecularAttr(), time, minimum=0.0), f"{path}: the light colour x inputs:specular")
    ambient = custom_triple(prim, GL_AMBIENT, time, (0.0, 0.0, 0.0))
    matrix = _world_matrix(prim, xform_cache)
    if kind == _DISTANT_KIND:
        towards_light = _world_axis(prim, matrix, 1.0)
        if falloff == "physical":
            _, solid_angle = _physical_falloff(prim, kind, time)
            what = f"{path}: the light colour x the solid angle of inputs:angle"
            diffuse, specular = scale(diffuse, solid_angle * _LAMBERT, what), scale(specular, solid_angle, what)
        else:
            _warn_sun_fallback(prim, api, warn)
        return Light(position=(*towards_light, 0.0), ambient=ambient, diffuse=diffuse, specular=specular)

    cutoff, exponent = _spot_shape(prim, kind, time, warn)
    if cutoff != _NO_SPOT_CUTOFF:
        spot_direction = _world_axis(prim, matrix, -1.0)
    else:  # no cone: the axis is irrelevant, and a singular transform harmless
        try:
            spot_direction = _world_axis(prim, matrix, -1.0)
        except ValueError:
            spot_direction = (0.0, 0.0, -1.0)
    if falloff == "physical":
        attenuation, area = _physical_falloff(prim, kind, time)
        what = f"{path}: the light colour x the emitter's area (falloff 'physical')"
        diffuse, specular = scale(diffuse, area * _LAMBERT, what), scale(specular, area, what)
    else:
        attenuation = _gl_attenuation(prim, time)
    return Light(
        position=(*_world_origin(prim, matrix), 1.0),
        ambient=ambient,
        diffuse=diffuse,
        specular=specular,
        spot_direction=spot_direction,
        spot_exponent=exponent,
        spot_cutoff=cutoff,
        attenuation=attenuation,
    )


def light_prims(stage: Usd.Stage) -> list[Usd.Prim]:
    """Every active, loaded, defined prim with UsdLux's LightAPI, instance proxies included, in
    traversal order: one traversal that ``read_lights`` and ``read_scene_ambient`` can share.

    A stage without lights is answered by UsdLux's own traversal in C++ (LightListAPI's
    ComputeLightList: prims with LightAPI, and light filters, among the active, defined,
    non-abstract prims, instance proxies included, a superset of these): empty there, none here.
    """
    if not UsdLux.LightListAPI(stage.GetPseudoRoot()).ComputeLightList(UsdLux.LightListAPI.ComputeModeIgnoreCache):
        return []
    return [prim for prim in Usd.PrimRange.Stage(stage, _TRAVERSAL) if prim.HasAPI(UsdLux.LightAPI)]


def read_lights(
    stage: Usd.Stage,
    time,
    xform_cache: UsdGeom.XformCache,
    *,
    falloff: str | None = None,
    warn: Warn = warnings.warn,
    prims: list[Usd.Prim] | None = None,
    previous: Callable[[Usd.Prim], SceneLight | None] | None = None,
) -> list[SceneLight]:
    """The stage's active, visible lights as world-space GL lights (DomeLights excluded).

    Args:
        stage: the composed stage.
        time: a ``Usd.TimeCode`` (or a number of one).
        xform_cache: the caller's ``UsdGeom.XformCache``, set to ``time``.
        falloff: ``None`` (default): per light, see ``light_falloff``; ``"gl"`` forces GL's
            mapping (the colour as it is, ``gl:attenuation``, default (1, 0, 0)) and
            ``"physical"`` Storm's (1/d^2, the colour scaled by the emitter's area, a
            DistantLight's by its solid angle, the diffuse colour divided by pi) for every light.
        warn: called with a one-line message for each light that is skipped, for a
            DistantLight left at UsdLux's fallback intensity (50000) under GL's mapping, and
            once per GL-mapped light whose colour exceeds 1 where distance cannot dim it
            (directional, or constant attenuation: colour / k0 > 1).
        prims: ``light_prims(stage)``, when the caller has it (else traversed here).
        previous: over frames, the light's ``SceneLight`` as read at an earlier time when
            nothing it depends on can vary (it is then taken as is), else None.

    Returns:
        One ``SceneLight`` per light, in stage traversal order.

    Raises:
        ValueError: an invalid or non-finite light value; the message names the prim path
            and the attribute (the caller adds the file name).
    """
    if falloff is not None and falloff not in FALLOFFS:
        raise ValueError(f"falloff must be None or one of {', '.join(FALLOFFS)}, got {falloff!r}")
    lights = []
    for prim in light_prims(stage) if prims is None else prims:
        kind = str(prim.GetTypeName())
        if kind in _DOME_KINDS:
            continue
        kept = None if previous is None else previous(prim)
        if kept is not None:
            lights.append(kept)
            continue
        if kind != _DISTANT_KIND and kind not in _POSITIONAL_KINDS:
            warn(f"{prim.GetPath()}: {kind or 'a prim with LightAPI'} has no GL equivalent; skipped")
            continue
        if not _is_visible(prim, time):
            continue
        mode = light_falloff(prim, falloff)
        try:
            light = _gl_light(prim, kind, time, xform_cache, mode, warn)
        except ValueError as error:
            message = str(error)
            if not message.startswith(str(prim.GetPath())):  # a check in model.Light: add the prim
                message = f"{prim.GetPath()}: {message}"
            raise ValueError(message) from None
        peak = _peak_above_one(light) if mode == "gl" else None
        if peak is not None and not _relies_on_sun_fallback(prim):  # that one has its own warning
            warn(
                f"{prim.GetPath()}: its GL colour reaches {peak:g}, above 1: colours it lights can clamp to white "
                "(its intensity is used as a GL colour because it authors gl:* attributes or falloff 'gl' is forced)"
            )
        link = UsdLux.LightAPI(prim).GetLightLinkCollectionAPI().ComputeMembershipQuery()
        lights.append(SceneLight(path=str(prim.GetPath()), light=light, kind=kind, link=link))
    return lights


def _dome_texture_mean(prim: Usd.Prim, time, warn: Warn) -> tuple[float, float, float] | None:
    """The mean radiance colour of a DomeLight's ``inputs:texture:file``, or None without one.

    A latitude-longitude image (``texture:format`` latlong, or automatic, which Storm reads as
    latlong) is averaged over the sphere: each row weighted by the solid angle it covers,
    cos(latitude); other formats by their plain pixel mean. The image is decoded as a
    UsdUVTexture's would be (``textures.decode_image``, colour space auto: 8-bit colour
    images are sRGB). A file that cannot be read warns and counts as white.
    """
    attr = prim.GetAttribute("inputs:texture:file")
    asset = attr.Get(time) if attr else None
    if not isinstance(asset, Sdf.AssetPath) or not asset.path:
        return None
    from . import textures  # numpy and Pillow only where a dome has a texture

    try:
        if not asset.resolvedPath:
            raise ValueError("cannot be resolved")
        image = textures.decoded_file(asset.resolvedPath, "auto")
    except ValueError as error:
        warn(f"{prim.GetPath()}: inputs:texture:file {asset.path!r} {error}; the dome's colour is used without its texture")
        return None
    texels = image.texels[:, :, :3]
    format_attr = prim.GetAttribute("inputs:texture:format")
    layout = str(format_attr.Get(time)) if format_attr and format_attr.Get(time) is not None else "automatic"
    if layout in ("latlong", "automatic"):
        import numpy as np

        height = texels.shape[0]
        latitude = (np.arange(height) + 0.5) / height * math.pi - math.pi / 2.0
        weights = np.cos(latitude)
        mean = (texels.mean(axis=1) * weights[:, None]).sum(axis=0) / weights.sum()
    else:
        mean = texels.reshape(-1, 3).mean(axis=0)
    return (float(mean[0]), float(mean[1]), float(mean[2]))


def read_scene_ambient(stage: Usd.Stage, time, *, warn: Warn = warnings.warn, prims: list[Usd.Prim] | None = None) -> RGBA | None:
    """The scene ambient a_cs: the sum over the active, visible DomeLights of C x ``inputs:diffuse``
    x the mean colour of ``inputs:texture:file`` (where it can be read).

    Storm's dome lighting of a Lambertian surface is diffuseColor x the irradiance of the dome
    / pi, with no further 1 / pi (previewSurface.glslfx, evaluateIndirectLighting), and
    ``inputs:diffuse`` scales it (hdSt/light.cpp, _PrepareDomeLight); for a dome of constant
    radiance L that is diffuseColor x L: GL's a_cm x a_cs with a_cs = L. A texture is taken
    as its mean over the sphere (``_dome_texture_mean``).

    Returns:
        (r, g, b, 1), or ``None`` when the stage has no such DomeLight (the caller then uses
        GL's (0.2, 0.2, 0.2, 1)). The specular multiplier and light linking do not apply: the
        GL scene ambient has no direction and reaches everything. ``prims``: as for ``read_lights``.
    """
    total = None
    for prim in light_prims(stage) if prims is None else prims:
        if str(prim.GetTypeName()) not in _DOME_KINDS or not _is_visible(prim, time):
            continue
        path = str(prim.GetPath())
        color = light_color(prim, time, warn)
        color = scale(color, schema_number(path, UsdLux.LightAPI(prim).GetDiffuseAttr(), time, minimum=0.0))
        texture = _dome_texture_mean(prim, time, warn)
        if texture is not None:
            color = (color[0] * texture[0], color[1] * texture[1], color[2] * texture[2])
        total = color if total is None else tuple(a + b for a, b in zip(total, color))
    if total is None:
        return None
    if not all(math.isfinite(c) for c in total):
        raise ValueError("the sum of the DomeLight colours overflows")
    return (total[0], total[1], total[2], 1.0)


def light_reaches(scene_light: SceneLight, mesh_prim_path) -> bool:
    """True when the light's ``collection:lightLink`` includes the mesh (or it has no collection)."""
    if scene_light.link is None:
        return True
    return scene_light.link.IsPathIncluded(Sdf.Path(str(mesh_prim_path)))


def default_headlight(viewer_direction: Sequence[float]) -> Light:
    """The light of a stage without lights: directional from the viewer, white, no ambient.

    This is GL's own default light: LIGHT0's defaults are position (0, 0, 1, 0) in eye
    space (a directional light from the viewer's side), diffuse and specular (1, 1, 1, 1),
    ambient (0, 0, 0, 1); here the eye's +Z is ``viewer_direction`` (the direction from the
    scene towards the viewer). It is not usdview's camera light, which is positional, at the
    camera (a nearby perspective camera lights a surface from different directions).
    """
    direction = tuple(float(c) for c in viewer_direction)
    if len(direction) != 3 or not all(math.isfinite(c) for c in direction):
        raise ValueError(f"viewer_direction must be 3 finite numbers, got {viewer_direction!r}")
    length = math.sqrt(sum(c * c for c in direction))
    if length == 0.0:
        raise ValueError(f"viewer_direction must be non-zero, got {viewer_direction!r}")
    unit = tuple(c / length for c in direction)
    return Light(position=(*unit, 0.0), ambient=(0.0, 0.0, 0.0), diffuse=(1.0, 1.0, 1.0), specular=(1.0, 1.0, 1.0))
