"""Past one machine: a file's frames, or many files, shaded in chunks on Dask workers (docs/distributed.md).

* ``chunks``: chunk planning and each chunk's provenance.
* ``tasks``: what a worker runs (``run_chunk``: shade a chunk into its chunk file).
* ``join``: a file's chunks into its output (stitched layer or value clips).
* ``client``: a local cluster, a scheduler address or file, or a given ``Client``.
* ``job``: the driver (``run_jobs``; ``shade_distributed`` for ``shade_file(workers=)``).
* ``files``: ``shade_files``, the entry point (outputs and time codes resolved).

``import warp_light`` never imports this package; this package imports Dask only when a job
asks for workers (``pip install "warp-light[distributed]"``).
"""

from .files import shade_files
from .job import DistributedSummary, shade_distributed

__all__ = ["DistributedSummary", "shade_distributed", "shade_files"]
