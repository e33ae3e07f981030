"""Where the tasks run: a local Dask cluster, an existing scheduler, or a given ``Client``.

Dask (``pip install "warp-light[distributed]"``) is imported here only, and only when a job
asks for workers.
"""

from __future__ import annotations

import contextlib
import os

__all__ = ["require_dask", "connect", "worker_count", "CONNECT_SECONDS"]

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
    cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                                       silence_logs=40)
    opened = distributed.Client(cluster)
    try:
        yield opened
    finally:
        opened.close()
        cluster.close()


def worker_count(client) -> int:
    """The number of workers the client's scheduler has now (at least 1)."""
    return max(1, len(client.scheduler_info(n_workers=-1).get("workers", {})))
