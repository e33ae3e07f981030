"""``shade_files``: the public entry point, several inputs (or one) with workers or without.

It resolves the outputs (beside each input, or into a directory) and the time codes, then
hands the job to ``job.run_jobs``. It is the only module here that imports
``pipeline.shade`` (for ``parse_frames``, ``default_output_path`` and the output's provenance): ``pipeline.shade``
imports ``job`` for ``shade_file(workers=)``, so ``job`` must not import it back.
"""

from __future__ import annotations

import functools
import os
from typing import Sequence

from ..pipeline.options import ShadeOptions
from ..pipeline.shade import default_output_path, parse_frames, run_provenance
from .job import DistributedSummary, file_job, run_jobs

__all__ = ["shade_files", "output_paths"]


def output_paths(inputs: Sequence[str], output: str | os.PathLike | None) -> list[str]:
    """Each input's output: ``output`` for one input, else beside the input or in the directory ``output``.

    Raises:
        ValueError: several inputs and ``output`` is not an existing directory, or two inputs
            would write the same file.
    """
    if not inputs:
        raise ValueError("no input file")
    output = None if output is None else os.fspath(output)
    if len(inputs) > 1 and output is not None and not os.path.isdir(output):
        raise ValueError(f"output {output}: with several inputs, -o must be an existing directory")
    targets = []
    for path in inputs:
        if output is None:
            target = default_output_path(path)
        elif os.path.isdir(output):
            target = os.path.join(output, os.path.basename(default_output_path(path)))
        else:
            target = output
        target = os.path.abspath(target)
        if target in targets:
            raise ValueError(f"output {target}: two inputs would write it")
        targets.append(target)
    return targets


def shade_files(
    inputs: Sequence[str | os.PathLike],
    output: str | os.PathLike | None = None,
    *,
    time: float | None = None,
    frames: Sequence[float] | str | None = None,
    primvar: str = "displayColor",
    flatten: bool = False,
    progress: bool = False,
    preview_material: bool = False,
    options: ShadeOptions | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    client=None,
    chunk: int | None = None,
    join: str = "auto",
    force_workers: bool = False,
    **keywords,
) -> DistributedSummary:
    """Shade several files, or one file's frames, in chunks, on Dask workers or in this process.

    Each output is the file ``shade_file`` would write (bit for bit with the stitched join).

    Args:
        inputs: the USD files.
        output: one input: the output file (default: beside the input); several: an existing
            directory that receives every output (default: each beside its input).
        time, frames, primvar, flatten, progress, preview_material, options, **keywords: as
            for ``shade_file``; ``progress`` shows one bar over the chunks.
        workers: start a local Dask cluster of this many worker processes; or
        scheduler: connect to a running scheduler (``tcp://host:8786`` or a scheduler file); or
        client: use this ``dask.distributed.Client``. None of them: this process only.
        chunk: time codes per chunk (default: an equal share per worker, at most
            ``chunks.DEFAULT_MAX_CHUNK``; several files: one chunk per file).
        join: "auto", "stitch" or "clips" (``join.py`` says which when).
        force_workers: use the workers even when the probe estimates they would not gain.

    Returns:
        A ``DistributedSummary``.

    Raises:
        UsdInputError: bad input (the message names the file, prim and time code); no output
            is written, the chunk files already done stay for a rerun.
        ValueError: bad arguments, or Dask missing when workers are asked for.
    """
    if time is not None and frames is not None:
        raise ValueError("time and frames are exclusive")
    given_frames = frames
    if isinstance(frames, str):
        frames = parse_frames(frames)
    times = list(frames) if frames is not None else (None if time is None else [time])
    paths = [os.fspath(path) for path in inputs]
    jobs = [file_job(path, target, times, single_time=frames is None) for path, target in zip(paths, output_paths(paths, output))]
    options = ShadeOptions.from_keywords(options, **keywords)
    # what shade_file writes into each output's customLayerData (its frames as given)
    output_provenance = functools.partial(run_provenance, options=options.replace(warn=None), time=time, frames=given_frames)
    return run_jobs(jobs, primvar=primvar, flatten=flatten, progress=progress, preview_material=preview_material, options=options,
                    workers=workers, scheduler=scheduler, client=client, chunk=chunk, join=join, force_workers=force_workers,
                    output_provenance=output_provenance)
