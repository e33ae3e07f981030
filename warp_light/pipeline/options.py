"""What ``shade_stage`` / ``shade_file`` / ``inspect_stage`` are asked to do, and where warnings go.

``ShadeOptions`` is the frozen, validated form of their keyword options; constructing one is
the only place an option is checked. Warnings (a skipped mesh, a default light, an ignored
value) go to a *sink*: the ``warn`` callable when given, else ``warnings.warn`` with
:class:`WarpLightWarning`; with ``strict`` they are errors.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, fields
from typing import Callable, Sequence

from ..approx import RSQRT_RELATIVE_ERROR, Approx, as_approx
from ..usd.lights import FALLOFFS
from ..usd.stage import UsdInputError
from ..usd.traversal import DEFAULT_PURPOSES, parse_purposes

__all__ = ["PRECISIONS", "ShadeOptions", "WarpLightWarning", "Warn", "once_each"]

PRECISIONS = ("fp16", "fp32", "fp64")

Warn = Callable[[str], None]


class WarpLightWarning(UserWarning):
    """A problem in the input that warp-light works around (a skipped mesh, a default light)."""


@dataclass(frozen=True)
class ShadeOptions:
    """The options of a shade or inspect run, validated on construction.

    Attributes:
        camera: the viewer camera's prim path (None: the stage's first camera, else GL's eye).
        precision: the engine's precision, "fp16", "fp32" (default) or "fp64".
        local_viewer: GL_LIGHT_MODEL_LOCAL_VIEWER (None: from the file, else off).
        separate_specular: GL_SEPARATE_SPECULAR_COLOR (None: from the file, else off).
        ambient: the scene ambient RGB(A) (None: from the file, the DomeLights or GL's 0.2).
        falloff: None (default: per light, a light with gl:* attributes is a GL light, any
            other gets Storm's physical approximation; ``customLayerData["warpLight"]["falloff"]``
            may force one), "gl" or "physical" (forced for every light; ``usd.lights.read_lights``).
        textures: sample UsdUVTexture nodes per vertex (False: ``--no-textures``, their
            inputs take the authored or fallback value).
        purposes: the UsdGeom purposes shaded, a tuple or "default,proxy" (default: usdview's,
            "default" and "proxy"; ``usd.traversal``).
        default_light: add a headlight to a stage without lights.
        strict: warnings become errors (UsdInputError).
        warn: the warning sink (None: ``warnings.warn`` with WarpLightWarning).
        specialize: True: light culling, specialized kernels, batching and frame reuse;
            False: the "everything enabled" comparison path (same colours).
        batch: with ``specialize``, run mesh sides sharing a kernel and lights as one engine
            call (default); False: one call per mesh side (for comparisons: then culling and
            specialized kernels change no bit of the colours).
        approx: approximations "NAME[,NAME]" (warp_light.approx), or None for exact.
        overlap: both cores in the pipeline (``pipeline.shader``): at one time, a large mesh's
            engine calls run in a feeder thread while the next meshes are read (over frames too
            with ``shader.OVERLAP_FRAMES``, off: no gain measured); False: all in the calling
            thread (for comparisons: the same output, statistics, warnings and errors).

    Raises:
        ValueError: an unknown precision, falloff, purpose or approximation.
        TypeError: ``warn`` is not callable.
    """

    camera: str | None = None
    precision: str = "fp32"
    local_viewer: bool | None = None
    separate_specular: bool | None = None
    ambient: Sequence[float] | None = None
    falloff: str | None = None
    default_light: bool = True
    strict: bool = False
    warn: Warn | None = None
    specialize: bool = True
    batch: bool = True
    approx: str | Approx | None = None
    textures: bool = True
    purposes: tuple[str, ...] | str | None = DEFAULT_PURPOSES
    overlap: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "purposes", parse_purposes(self.purposes))  # ValueError naming a bad purpose
        if self.precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {self.precision!r}")
        if self.falloff is not None and self.falloff not in FALLOFFS:
            raise ValueError(f"falloff must be None or one of {', '.join(FALLOFFS)}, got {self.falloff!r}")
        if self.warn is not None and not callable(self.warn):
            raise TypeError(f"warn must be callable, got {self.warn!r}")
        as_approx(self.approx)  # ValueError naming a bad approximation

    @classmethod
    def from_keywords(cls, options: ShadeOptions | None = None, **keywords) -> ShadeOptions:
        """``options`` (default: the defaults) with the keyword options replaced.

        Raises:
            TypeError: an unknown option name.
        """
        known = {f.name for f in fields(cls)}
        unknown = set(keywords) - known
        if unknown:
            raise TypeError(f"unknown option(s): {', '.join(sorted(unknown))}")
        base = options if options is not None else cls()
        return base.replace(**keywords) if keywords else base

    def replace(self, **changes) -> ShadeOptions:
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values.update(changes)
        return ShadeOptions(**values)

    # -- what the options imply ---------------------------------------------------------

    @property
    def approximation(self) -> Approx:
        """The parsed approximations (passed to every engine call)."""
        return as_approx(self.approx)

    @property
    def engine_precision(self) -> str:
        """The precision the kernels run in: half storage is fp16, whatever ``precision`` says
        (culling and batching must know it)."""
        return "fp16" if self.approximation.half_storage else self.precision

    @property
    def batching(self) -> bool:
        """Meshes sharing a kernel and lights run as one engine call; not in fp16, where a
        batch's larger extent would coarsen half's rounding of the positions."""
        return self.specialize and self.batch and self.engine_precision != "fp16"

    @property
    def length_error(self) -> float:
        """The relative error of normalized directions culling's spot test allows for (rsqrt)."""
        return 4.0 * RSQRT_RELATIVE_ERROR if self.approximation.rsqrt else 0.0

    def warning_sink(self) -> Warn:
        """The callable that receives every warning of a run (raises with ``strict``)."""
        strict, sink = self.strict, self.warn

        def warn(message: str) -> None:
            if strict:
                raise UsdInputError(f"{message} (an error with --strict)")
            _emit(sink, message)

        return warn


    def note_sink(self) -> Warn:
        """The callable for notes: what warp-light chose where the input leaves a choice (the
        first of several cameras, GL's default eye, de-instancing); never an error, even
        with ``strict``."""
        sink = self.warn

        def note(message: str) -> None:
            _emit(sink, message)

        return note


def _emit(sink: Warn | None, message: str) -> None:
    if sink is None:
        warnings.warn(message, WarpLightWarning, stacklevel=4)
    else:
        sink(message)


def once_each(sink: Warn | None) -> Warn:
    """A sink that passes each distinct message on once (a frame range repeats the same warnings)."""
    seen: set[str] = set()

    def warn(message: str) -> None:
        if message not in seen:
            seen.add(message)
            _emit(sink, message)

    return warn
