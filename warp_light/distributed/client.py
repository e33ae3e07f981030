"""Where the tasks run: a local Dask cluster, an existing scheduler, or a given ``Client``.

Dask (``pip install "warp-light[distributed]"``) is imported here only, and only when a job
asks for workers.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time as _clock

__all__ = ["require_dask", "connect", "worker_count", "warm_worker", "BackgroundCluster", "CONNECT_SECONDS"]

#: How long connecting to a scheduler may take before the job fails (seconds).
CONNECT_SECONDS = 30


def require_dask():
    """``dask.distributed``, or a one-line error saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise ValueError('workers: Dask is not installed; pip install "warp-light[distributed]"') from None
    return distributed


@contextlib.contextmanager
def connect(workers: int | None = None, scheduler: str | None = None, client=None):
    """A ``Client``: the given one (left open), one on ``scheduler`` (an address such as
    ``tcp://host:8786`` or a scheduler file, as dask-jobqueue or the Dask Kubernetes operator
    write), or a ``LocalCluster`` of ``workers`` processes with one thread each (Warp's engine
    runs its own thread pool); what this opened is closed on exit.
    """
    if client is not None:
        yield client
        return
    distributed = require_dask()
    if scheduler is not None:
        try:
            if os.path.isfile(scheduler):
                opened = distributed.Client(scheduler_file=scheduler, timeout=CONNECT_SECONDS)
            else:
                opened = distributed.Client(scheduler, timeout=CONNECT_SECONDS)
        except (OSError, TimeoutError, ValueError) as error:
            reason = " ".join(str(error).split()) or type(error).__name__
            raise ValueError(f"scheduler {scheduler}: cannot connect ({reason})") from None
        try:
            yield opened
        finally:
            opened.close()
        return
    if workers is None or workers < 1:
        raise ValueError(f"workers: need at least 1, got {workers}")
    # no dashboard; the scheduler's HTTP endpoints on a free port (not a warning when 8787 is taken);
    # the workers' logs below CRITICAL silenced (not their heartbeat errors while the cluster closes)
    cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                                       scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=50)
    opened = distributed.Client(cluster)
    try:
        yield opened
    finally:
        opened.close()
        cluster.close()


def worker_count(client) -> int:
    """The number of workers the client's scheduler has now (at least 1)."""
    return max(1, len(client.scheduler_info(n_workers=-1).get("workers", {})))


def warm_worker() -> None:
    """What a worker's first chunk would import first (pxr, Warp, the pipeline): run on each
    worker while the driver runs the probe, so that the first chunks do not wait for it."""
    import warp_light.distributed.tasks  # noqa: F401  (pxr, numpy, the pipeline)
    import warp_light.engine  # noqa: F401  (Warp)


class BackgroundCluster:
    """A local cluster (``connect(workers=)``) started in a thread, its workers warmed
    (``warm_worker``), while this process runs the probe chunk.

    Attributes:
        workers: the worker processes asked for.
        start_seconds: from the start to the workers' being up (None until then).
        warm_seconds: the warm-up on the workers after that (None until then).
    """

    def __init__(self, workers: int):
        require_dask()
        if workers < 1:
            raise ValueError(f"workers: need at least 1, got {workers}")
        self.workers = workers
        self.start_seconds: float | None = None
        self.warm_seconds: float | None = None
        self._stack = connect(workers=workers)
        self._client = None
        self._error: BaseException | None = None
        self._closing = threading.Lock()
        self._begun = _clock.perf_counter()
        self._thread = threading.Thread(target=self._start, name="warp-light-cluster-start", daemon=True)
        self._thread.start()

    def _start(self) -> None:
        try:
            client = self._stack.__enter__()
            self._client = client
            self.start_seconds = _clock.perf_counter() - self._begun
            started = _clock.perf_counter()
            client.run(warm_worker)
            self.warm_seconds = _clock.perf_counter() - started
        except BaseException as error:  # raised by client()
            self._error = error

    def elapsed(self) -> float:
        """Seconds since the start began."""
        return _clock.perf_counter() - self._begun

    @property
    def ready(self) -> bool:
        return not self._thread.is_alive()

    def client(self):
        """The cluster's ``Client``, once its workers are up and warmed (waits for them)."""
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._client

    def close(self) -> None:
        """Close the cluster (after its start has finished; again: nothing, once the first close is done)."""
        self._thread.join()
        with self._closing:
            if self._client is not None:
                self._client = None
                self._stack.__exit__(None, None, None)
