"""Support code shared by tools/ and tests/, kept out of the wheel.

* ``mesa_oracle``: Mesa's llvmpipe through OSMesa, the independent oracle of GL lighting
  (tests/conformance, tests/hard_cases, tools/bench_peers.py);
* ``bench``: the benchmark kit of tools/ (machine description, timing rounds, README markers).

Importable as ``tools.support`` with the repository root on ``sys.path``: pytest puts it there
(``pythonpath = ["."]`` in pyproject.toml) and every tool inserts it when run as a script or
through ``warp-light bench``.
"""
