"""The driver: plan the chunks, measure a first one, fan the rest out, join, report.

1. Each input's time codes are split into chunks (``chunks.plan_chunks``); the first chunk of
   the first input is small, the *probe*.
2. The probe runs in this process (it also compiles the kernels the job needs into Warp's
   kernel cache on disk, which local workers share). From its time per frame and fixed cost
   the job's time in one process and on the workers is estimated; when the workers would not
   gain (``GAIN_MARGIN``), that is said (a warning) and the rest runs here too, unless
   ``force_workers``. A local cluster starts meanwhile, in a thread
   (``client.BackgroundCluster``): after the probe's second frame if that frame's estimate
   gains (at once when forced or for several files), so the probe hides its start.
3. The other chunks run as Dask tasks (``tasks.run_chunk``); a worker lost mid-task has its
   task rerun elsewhere by the scheduler (a chunk file is written atomically, so a half-done
   task leaves nothing). Bad input fails the job with the chunk's one-line error naming the
   file, prim and time code; the chunk files already written stay and a rerun reuses them.
4. Each file's chunks are joined (``join.py``): by this process while a local cluster of one
   file's job closes; on a worker as soon as the file's chunks are done otherwise.
"""

from __future__ import annotations

import math
import os
import statistics as _statistics
import threading
import time as _clock
import uuid
from dataclasses import dataclass, field, replace
from typing import Sequence

from ..pipeline.batching import ShadeStatistics
from ..pipeline.options import ShadeOptions, once_each
from ..usd import write as usd_write
from ..usd.stage import UsdInputError
from .chunks import ChunkSpec, FileJob, chunk_directory, plan_chunks
from .join import JOINS, choose_join, join_clips, join_for, join_stitched, remove_stale, stitched_bytes
from .tasks import ChunkFailed, open_cached, run_chunk

__all__ = ["DistributedSummary", "shade_distributed", "run_jobs", "file_job", "GAIN_MARGIN", "WORKER_START_SECONDS", "TASK_SECONDS",
           "probe_size"]

#: Workers are used when their estimated time is below this fraction of one process's.
GAIN_MARGIN = 0.8

#: The estimated cost of starting a local worker process (Python, pxr, Warp imports, the
#: scheduler's handshake) before its first chunk; tools/bench_distributed.py measures it.
WORKER_START_SECONDS = 2.0

#: The estimated cost of a task besides its shading: scheduling, moving its record, writing
#: its chunk file and reading it back at the join.
TASK_SECONDS = 0.05


@dataclass
class DistributedSummary:
    """What a distributed (or fanned-out) job did: ``ShadeSummary``'s fields and ``line()``, and more.

    Attributes (besides ``ShadeSummary``'s output, meshes, vertices, lights, frames, seconds,
    statistics and timings, which here hold nothing: the work was done in the chunks):
        outputs: every file written.
        workers: the workers the chunks ran on (1: in this process).
        chunks: chunks in the job; ``chunks_reused``: of those, reused from an earlier run.
        joins: "stitch" or "clips" per output.
        one_process_seconds: one process's time for the job, estimated from the first
            chunk (run in this process, its steady frame from the frames that ran before the
            workers' start: its time alone, ``_alone_seconds``, plus the estimate for the rest,
            ``estimate[0]``, plus the joins' time, the one process's write); the wall time when
            the job ran in this process.
        chunk_seconds: the chunks' own times summed (on busy workers sharing cores, more than
            one process would take; a reused chunk counts its check only).
        in_process: the job ran in this process (too small to gain, or no workers).
        estimate: the probe's estimate (seconds in one process, on the workers), if made.
        files: the number of inputs; join_seconds: the joins' own times summed.
        chunk_records: each chunk's record (``tasks.run_chunk``), in order (for benchmarks).
        join_records: each output's join record: ``join``, ``seconds``, ``steps`` (the stitched
            join's seconds per step: read, write, remove).
        cluster: the local cluster this job started (None: none): seconds of its ``start``
            (to its workers' being up) and ``warm`` (``client.warm_worker``), both overlapping
            the probe, and how long the driver ``waited`` for them after it (None: not used,
            the job ran in this process).
    """

    output: str
    meshes: int
    vertices: int
    lights: int
    frames: int
    seconds: float
    statistics: ShadeStatistics = field(default_factory=ShadeStatistics)
    timings: dict = field(default_factory=dict)
    outputs: list[str] = field(default_factory=list)
    workers: int = 1
    chunks: int = 0
    chunks_reused: int = 0
    joins: list[str] = field(default_factory=list)
    one_process_seconds: float = 0.0
    chunk_seconds: float = 0.0
    in_process: bool = False
    estimate: tuple[float, float] | None = None
    files: int = 1
    join_seconds: float = 0.0
    chunk_records: list[dict] = field(default_factory=list, repr=False)
    join_records: list[dict] = field(default_factory=list, repr=False)
    cluster: dict | None = None

    @property
    def engine_calls(self) -> int:
        return self.statistics.engine_calls

    @property
    def mesh_shadings(self) -> int:
        return self.statistics.mesh_shadings

    @property
    def speedup(self) -> float:
        return self.one_process_seconds / self.seconds if self.seconds > 0 else 0.0

    def line(self) -> str:
        where = "in one process" if self.in_process else f"on {self.workers} worker{'s' if self.workers != 1 else ''}"
        files = f"{self.files} files -> {os.path.dirname(self.outputs[0]) or '.'}" if self.files > 1 else self.output
        reused = f", {self.chunks_reused} reused" if self.chunks_reused else ""
        head = (
            f"{files}: {self.meshes} meshes, {self.vertices} vertices, {self.lights} lights, {self.frames} frame"
            f"{'s' if self.frames != 1 else ''} in {self.chunks} chunk{'s' if self.chunks != 1 else ''}{reused} {where}, "
            f"{self.seconds:.2f} s wall"
        )
        if self.in_process:
            return head
        return (f"{head}, {self.speedup:.2f}x over one process (about {self.one_process_seconds:.1f} s, estimated from the "
                f"first chunk)")


#: The probe's share of the range: it runs alone (the workers start meanwhile), so it is small.
PROBE_SHARE = 1 / 50

#: A local cluster starts once the probe has this many steady frames (or QUIET_SECONDS of
#: them) measured with nothing else running: the workers' start and imports then share the
#: cores with the probe, and its later frames would overstate one process's time.
QUIET_FRAMES = 8
QUIET_SECONDS = 0.5


def probe_size(frames: int, chunk: int | None) -> int:
    """Time codes of the first chunk, which is run in this process to measure the job:
    a fiftieth of the range (about a local cluster's start on a job of a minute), at least 2
    (a steady frame after the first), at most a chunk."""
    size = max(2, math.ceil(frames * PROBE_SHARE))
    if chunk is not None:
        size = min(size, chunk)
    return min(frames, size)


def file_job(input_path: str, output_path: str, times: Sequence[float] | None, single_time: bool) -> FileJob:
    """One input's part of a job (absolute paths); the output is checked before any work.

    Args:
        times: the time codes (None: the default time).
        single_time: one time given as ``time=`` (written as a default value, no frame range).
    """
    input_path, output_path = os.path.abspath(os.fspath(input_path)), os.path.abspath(os.fspath(output_path))
    usd_write.check_output_path(input_path, output_path)
    times = None if times is None else [float(t) for t in times]
    if times is not None and not times:
        raise ValueError("frames: no time to shade")
    return FileJob(input=input_path, output=output_path, times=times, time_is_default=times is None, single_time=single_time)


def _plan(jobs: list[FileJob], options: ShadeOptions, primvar: str, chunk: int | None, workers: int) -> None:
    """Each file's chunks; the first file's first chunk is the probe."""
    several_files = len(jobs) > 1
    for number, job in enumerate(jobs):
        count = job.frames
        size = chunk if chunk is not None else (count if several_files else None)
        first = probe_size(count, chunk) if number == 0 and not several_files and count > 2 else None
        runs = plan_chunks(job.times, size, workers, first=first)
        directory = chunk_directory(job.output)
        for index, (start, stop) in enumerate(runs):
            job.chunks.append(ChunkSpec(
                input=job.input, path=os.path.join(directory, f"chunk_{index:05d}.usdc"), index=index,
                times=None if job.times is None else tuple(job.times[start:stop]),
                prime=None if start == 0 or job.times is None else job.times[start - 1],
                range_frames=count, options=options, primvar=primvar,
            ))


def _merge_remaining(job: FileJob) -> None:
    """The chunks after the probe as one (it runs in this process: one priming, not one per chunk)."""
    if len(job.chunks) <= 2:
        return
    probe, rest = job.chunks[0], job.chunks[1:]
    times = tuple(t for spec in rest for t in spec.times)
    merged = ChunkSpec(input=rest[0].input, path=rest[0].path, index=1, times=times, prime=rest[0].prime,
                       range_frames=rest[0].range_frames, options=rest[0].options, primvar=rest[0].primvar,
                       layer_samples=rest[0].layer_samples)
    job.chunks = [probe, merged]


def _decide_stitched_early(jobs: list[FileJob], join: str, flatten: bool, probe: dict) -> None:
    """Mark the files whose join is known to be stitched once the probe has run, and let their
    chunks still to run write their samples to their sidecars only (the stitched join reads
    nothing else; value clips are the chunk files themselves, so they keep their samples).

    Known: ``join_for`` (choose_join's rule) says "stitch" before any size is known, or, on the
    probe's file, with the output estimated from the probe's rows per frame over the whole
    range, doubled for a margin (a file whose size no chunk has shown yet keeps its samples).
    """
    probe_frames = len(probe.get("times") or ())
    for number, job in enumerate(jobs):
        measured = number == 0 and probe_frames > 0
        estimate = 2 * stitched_bytes([probe], job.output) * job.frames / probe_frames if measured else math.inf
        if join_for(join, flatten, len(job.chunks), job.frames, lambda: estimate) == "stitch":
            job.join = "stitch"
            job.chunks = [spec if spec.index == 0 and number == 0 else replace(spec, layer_samples=False) for spec in job.chunks]


def _steady_frame(record: dict) -> float | None:
    """The probe's steady frame (the median after its first), from the frames that ran while
    no cluster was starting (``quiet_frames``) when at least two did; None: one frame only."""
    frame_seconds = record["frame_seconds"]
    steady = frame_seconds[1:]
    quiet = record.get("quiet_frames")
    if quiet:
        calm = [seconds for seconds, alone in zip(frame_seconds[1:], quiet[1:]) if alone]
        if len(calm) >= 2:
            steady = calm
    return _statistics.median(steady) if steady else None


def _alone_seconds(record: dict) -> float:
    """The probe's time as it would have run alone: its open, first frame and steady frames."""
    steady = _steady_frame(record)
    total = record.get("shade_seconds", record["seconds"])
    if steady is None or not record.get("quiet_frames"):
        return total
    frame_seconds = record["frame_seconds"]
    return min(total, record.get("open_seconds", 0.0) + frame_seconds[0] + steady * (len(frame_seconds) - 1))


def _estimate(record: dict, jobs: list[FileJob], workers: int, start_seconds: float) -> tuple[float, float]:
    """(one process, workers) seconds for everything after the probe, from the probe's record
    (or the first frames of it: ``frame_seconds``, ``open_seconds``), ``start_seconds`` the
    part of the workers' start still to wait for."""
    frame_seconds = record["frame_seconds"]
    opened = record.get("open_seconds", 0.0)
    total = record.get("shade_seconds", record.get("seconds", opened + sum(frame_seconds)))
    steady = _steady_frame(record)
    steady = total if steady is None else steady
    # a chunk's own cost: the stage open (as first opened: this process may hold it already),
    # its first frame beyond a steady one (the static meshes), and a priming frame
    fixed = opened + max(0.0, frame_seconds[0] - steady) + steady if frame_seconds else total
    remaining_frames = sum(spec.frame_count for spec in jobs[0].chunks[1:])
    one_process = steady * remaining_frames + total * (len(jobs) - 1)
    chunk_count = sum(len(job.chunks) for job in jobs) - 1
    per_worker_chunks = math.ceil(chunk_count / max(1, workers)) if chunk_count else 0
    distributed = (start_seconds + (fixed + TASK_SECONDS) * per_worker_chunks
                   + one_process / max(1, workers))
    return one_process, distributed


def _run_local(spec: ChunkSpec, on_frame=None) -> dict:
    try:
        return run_chunk(spec, on_frame)
    except ChunkFailed as error:
        raise UsdInputError(str(error)) from None


def _join_task(job: FileJob, records: list[dict], join: str, primvar: str, flatten: bool, preview_material: bool,
               output_provenance=None) -> dict:
    """Join one file's chunks (on a worker or here); returns the join chosen, seconds (wall and
    this process's CPU), the stitched join's seconds per step, warnings."""
    started = _clock.perf_counter()
    cpu_started = _clock.process_time()
    warnings: list[str] = []
    stage = open_cached(job.input)
    chosen = job.join or choose_join(join, records, job.output, flatten, job.frames)
    steps = {}
    if chosen == "clips":
        join_clips(job, records, stage, primvar=primvar, preview_material=preview_material, warn=warnings.append,
                   output_provenance=output_provenance)
    else:
        steps = join_stitched(job, records, stage, primvar=primvar, flatten=flatten, preview_material=preview_material,
                              warn=warnings.append, output_provenance=output_provenance)
    return {"join": chosen, "seconds": _clock.perf_counter() - started, "cpu_seconds": _clock.process_time() - cpu_started,
            "steps": steps, "warnings": warnings}


def _warm_quietly(client) -> None:
    """``client.warm_worker`` on every worker of a running cluster (a failure shows in the chunks)."""
    from .client import warm_worker

    try:
        client.run(warm_worker)
    except Exception:  # noqa: BLE001  (a worker that cannot import fails its chunk with the reason)
        pass


def _progress_bar(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="chunk", disable=None if enabled else True, leave=False)


def shade_distributed(input, output, *, time=None, frames: Sequence[float] | None = None, **arguments) -> DistributedSummary:
    """``shade_file(workers=, client=)``: one input, its output path and time codes resolved
    (``frames`` a list); the other arguments as for ``run_jobs``."""
    if time is not None and frames is not None:
        raise ValueError("time and frames are exclusive")
    times = list(frames) if frames is not None else (None if time is None else [time])
    return run_jobs([file_job(input, output, times, single_time=frames is None)], **arguments)


def run_jobs(
    jobs: list[FileJob],
    *,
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
    output_provenance=None,
    **keywords,
) -> DistributedSummary:
    """Shade the files' time codes in chunks, on Dask workers or in this process, and join them.

    The arguments are ``files.shade_files``'s (which builds the ``FileJob``s), and
    ``output_provenance(input, viewer=)``: the (layer settings, provenance) written into each
    output's customLayerData as one process writes them (None: none).
    """
    started = _clock.perf_counter()
    options = ShadeOptions.from_keywords(options, **keywords)
    if join not in JOINS:
        raise ValueError(f"join must be one of {', '.join(JOINS)}, got {join!r}")
    if sum(x is not None for x in (workers, scheduler, client)) > 1:
        raise ValueError("workers, scheduler and client are exclusive")
    if workers is not None and workers < 1:
        raise ValueError(f"workers: need at least 1, got {workers}")
    if chunk is not None and chunk < 1:
        raise ValueError(f"chunk: need at least 1 frame per chunk, got {chunk}")
    emit = once_each(options.warn)
    task_options = options.replace(warn=None)
    wants_workers = workers is not None or scheduler is not None or client is not None

    from .client import BackgroundCluster, connect, require_dask, worker_count

    if wants_workers:
        require_dask()
    stack = None
    if client is not None or scheduler is not None:
        stack = connect(scheduler=scheduler, client=client)
        active = stack.__enter__()
        planned_workers = worker_count(active)
    else:
        active = None
        planned_workers = workers or 1
    local: BackgroundCluster | None = None  # a local cluster, started while the probe runs
    waited = 0.0
    try:
        _plan(jobs, task_options, primvar, chunk, planned_workers)
        specs = [spec for job in jobs for spec in job.chunks]
        for job in jobs:
            remove_stale(chunk_directory(job.output), {spec.path for spec in job.chunks})
        starts_local = workers is not None and len(specs) > 1
        quiet: list[bool] = []  # per probe frame: no cluster was starting while it ran
        starting = False
        warming = None
        if active is not None and len(specs) > 1:  # a running cluster: its workers import while the probe runs
            warming = threading.Thread(target=_warm_quietly, args=(active,), name="warp-light-warm-workers", daemon=True)
            warming.start()
        if starts_local and len(jobs) > 1:
            local = BackgroundCluster(workers)  # several files: the probe is the first file's one frame
            starting = True

        def start_when_worth_it(frame_seconds: list[float], open_seconds: float) -> None:
            """Once the probe has QUIET_FRAMES steady frames (or QUIET_SECONDS of them) measured
            alone, start the local cluster if they say the job gains (or it is forced); the
            decision after the probe stands."""
            nonlocal local, starting
            quiet.append(not starting)
            if starting and local.ready:
                starting = False
            steady = frame_seconds[1:]
            if local is None and (len(steady) >= QUIET_FRAMES or (len(steady) >= 2 and sum(steady) >= QUIET_SECONDS)):
                guess = _estimate({"frame_seconds": frame_seconds, "open_seconds": open_seconds}, jobs, planned_workers,
                                  WORKER_START_SECONDS)
                if force_workers or guess[1] < GAIN_MARGIN * guess[0]:
                    local = BackgroundCluster(workers)
                    starting = True

        records: dict[str, dict] = {}
        bar = _progress_bar(len(specs), progress)
        with bar:
            probe = specs[0]
            records[probe.path] = _run_local(probe, start_when_worth_it if starts_local and local is None else None)
            if quiet:
                records[probe.path]["quiet_frames"] = quiet
            bar.update()
            _decide_stitched_early(jobs, join, flatten, records[probe.path])
            specs = [spec for job in jobs for spec in job.chunks]
            if warming is not None:
                warming.join()
            estimate = None
            run_here = not wants_workers or len(specs) == 1
            if wants_workers and len(specs) == 1:
                emit("the job is one chunk (one file, one time): nothing to share among workers; it ran in this process")
            if wants_workers and len(specs) > 1:
                if active is not None or (local is not None and local.ready):
                    to_start = 0.0
                else:
                    to_start = WORKER_START_SECONDS - (local.elapsed() if local is not None else 0.0)
                estimate = _estimate(records[probe.path], jobs, planned_workers, max(0.0, to_start))
                if estimate[1] >= GAIN_MARGIN * estimate[0] and not force_workers:
                    emit(f"the job is too small to gain from {planned_workers} worker(s): about {estimate[0]:.1f} s in one "
                         f"process against {estimate[1]:.1f} s on the workers (estimated from the first chunk); running in "
                         f"this process (force_workers / --force-workers uses them anyway)")
                    run_here = True
            if run_here:
                if local is not None:  # started for nothing: it closes while the rest runs here
                    threading.Thread(target=local.close, name="warp-light-cluster-close", daemon=True).start()
                if len(jobs) == 1:
                    _merge_remaining(jobs[0])
                    bar.total = len(jobs[0].chunks)
                    bar.refresh()
                for spec in (spec for job in jobs for spec in job.chunks):
                    if spec.path not in records:
                        records[spec.path] = _run_local(spec)
                        bar.update()
                used_workers = 1
                joined = [_join_task(job, [records[s.path] for s in job.chunks], join, primvar, flatten, preview_material,
                                     output_provenance) for job in jobs]
            else:
                if active is None:
                    if local is None:
                        local = BackgroundCluster(workers)
                    waiting = _clock.perf_counter()
                    active = local.client()
                    waited = _clock.perf_counter() - waiting
                used_workers = worker_count(active)
                # one file on a cluster of our own: this process joins while the cluster closes (a second)
                join_here = local is not None and len(jobs) == 1
                joined = _run_on_cluster(active, jobs, records, bar, join, primvar, flatten, preview_material, output_provenance,
                                         join_here=join_here)
                if join_here:
                    closing = threading.Thread(target=local.close, name="warp-light-cluster-close", daemon=True)
                    closing.start()
                    try:
                        joined = [_join_task(jobs[0], [records[s.path] for s in jobs[0].chunks], join, primvar, flatten,
                                             preview_material, output_provenance)]
                    finally:
                        closing.join()
    finally:
        if local is not None:
            local.close()
        if stack is not None:
            stack.__exit__(None, None, None)
    for job in jobs:
        for spec in job.chunks:
            for message in records[spec.path].get("warnings", []):
                emit(message)
    for result in joined:
        for message in result["warnings"]:
            emit(message)
    summary = _summary(jobs, records, joined, used_workers, run_here, estimate, _clock.perf_counter() - started)
    if local is not None:
        summary.cluster = {"start": local.start_seconds, "warm": local.warm_seconds, "waited": None if run_here else waited}
    return summary


def _run_on_cluster(client, jobs, records, bar, join, primvar, flatten, preview_material, output_provenance,
                    join_here: bool = False) -> list[dict] | None:
    """Run the chunks not yet recorded; each file's join is submitted as soon as its chunks are
    done (``join_here``: none is, None is returned: the caller joins)."""
    from distributed import as_completed

    futures = {}
    for job in jobs:
        for spec in job.chunks:
            if spec.path not in records:
                future = client.submit(run_chunk, spec, pure=False, key=f"warp-light-chunk-{uuid.uuid4().hex}")
                futures[future] = spec
    joins: dict[int, object] = {}

    def submit_ready_joins():
        if join_here:
            return
        for number, job in enumerate(jobs):
            if number not in joins and all(spec.path in records for spec in job.chunks):
                joins[number] = client.submit(_join_task, job, [records[s.path] for s in job.chunks], join, primvar, flatten,
                                              preview_material, output_provenance, pure=False,
                                              key=f"warp-light-join-{uuid.uuid4().hex}")

    try:
        submit_ready_joins()
        for future in as_completed(list(futures)):
            spec = futures[future]
            try:
                records[spec.path] = future.result()
            except ChunkFailed as error:
                raise UsdInputError(str(error)) from None
            bar.update()
            submit_ready_joins()
        return None if join_here else client.gather([joins[number] for number in range(len(jobs))])
    except BaseException:
        client.cancel(list(futures) + list(joins.values()))
        raise


def _summary(jobs, records, joined, workers, in_process, estimate, seconds) -> DistributedSummary:
    first = records[jobs[0].chunks[0].path]
    meshes: set[tuple[str, str]] = set()
    lights: set[tuple[str, str]] = set()
    vertices = 0
    chunk_seconds = 0.0
    reused = 0
    frames = 0
    for job in jobs:
        job_vertices = 0
        for spec in job.chunks:
            record = records[spec.path]
            meshes.update((job.input, entry["path"]) for entry in record["meshes"])
            lights.update((job.input, path) for path in record["lights"])
            job_vertices += record["vertices"]
            chunk_seconds += record["seconds"]  # a reused chunk: its check only
            reused += bool(record.get("reused"))
        vertices += job_vertices // job.frames
        frames += job.frames
    return DistributedSummary(
        output=jobs[0].output, meshes=len(meshes), vertices=vertices, lights=len(lights),
        frames=frames if len(jobs) > 1 else jobs[0].frames, seconds=seconds,
        outputs=[job.output for job in jobs], workers=workers, chunks=sum(len(job.chunks) for job in jobs), chunks_reused=reused,
        joins=[result["join"] for result in joined], chunk_seconds=chunk_seconds,
        one_process_seconds=seconds if in_process or estimate is None else (
            _alone_seconds(first) + estimate[0] + sum(r["seconds"] for r in joined)),
        in_process=in_process, estimate=estimate, files=len(jobs), join_seconds=sum(r["seconds"] for r in joined),
        chunk_records=[records[spec.path] for job in jobs for spec in job.chunks], join_records=list(joined),
    )
