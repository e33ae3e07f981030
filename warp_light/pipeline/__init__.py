"""Shade a USD stage: USD reader -> call plans -> engine -> writer (docs/architecture.md).

* ``options``: ``ShadeOptions``, the validated options, and the warning sinks.
* ``scene``: the scene-wide inputs at one time, and one mesh's inputs (through ``usd/``).
* ``batching``: jobs (a mesh side with its culled lights), batches and engine calls.
* ``frames``: frame ranges, reading and shading once what does not vary.
* ``shader``: ``StageShader``, which puts those together; ``MeshShading``.
* ``shade``: the public ``shade_stage`` / ``shade_file`` / ``stage_engine_calls``.
* ``inspect``: ``inspect_stage``'s JSON.

Nothing here imports Warp until a kernel runs (or ``inspect`` looks up the kernel cache).
"""

from ..usd.stage import UsdInputError
from .batching import EngineCall, EngineCallRecord, ShadeStatistics
from .inspect import inspect_stage
from .options import PRECISIONS, ShadeOptions, WarpLightWarning
from .shade import (
    MAX_FRAMES,
    ShadeSummary,
    default_output_path,
    parse_frames,
    shade_file,
    shade_stage,
    stage_engine_calls,
)
from .shader import MeshShading

__all__ = [
    "EngineCall",
    "EngineCallRecord",
    "MAX_FRAMES",
    "MeshShading",
    "PRECISIONS",
    "ShadeOptions",
    "ShadeStatistics",
    "ShadeSummary",
    "UsdInputError",
    "WarpLightWarning",
    "default_output_path",
    "inspect_stage",
    "parse_frames",
    "shade_file",
    "shade_stage",
    "stage_engine_calls",
]
