"""Clang's precompiled Warp headers kept on disk, so that a new process's first kernel does not
build them again.

Warp compiles every CPU module against its ``builtin.h``, through a precompiled header (PCH)
that it builds in a temporary directory of its own for each process and thread
(``runtime._get_or_create_pch_dir``; Warp 1.19 and 1.20) and never reuses across processes.
Building it is most of a process's first compile: 1.5-2 s of the 2-2.5 s that the first
kernel of a ``warp-light shade`` costs on an empty kernel cache on this project's machine,
against 0.5 s with the header already there (docs/performance.md, cold starts).

So each new PCH directory is seeded with the headers kept in :func:`store_directory`, and a
header built by a compile in this process is copied there afterwards (a copy written under
a temporary name and renamed: another process never reads a half-written file, and never
writes into this process's directory). Warp names each header file by what it was built
with (block dimension, optimization level, a digest of the flags), so a kept header is used
only by compiles it fits; the store is per Warp version and ``builtin.h``, so an upgraded or
changed Warp never meets an old header. Nothing here is needed for correctness: any failure
(no such Warp internals, a read-only cache directory) leaves Warp's own behaviour.
"""

from __future__ import annotations

import glob
import hashlib
import os
import shutil
import tempfile
import threading

__all__ = ["install", "save_new_headers", "store_directory"]

_installed = False
_lock = threading.Lock()
_store: str | None = None


def store_directory() -> str | None:
    """The directory of kept headers: inside Warp's kernel cache, named for the Warp version
    and its ``builtin.h`` (path, size, modification time). None before Warp is initialized."""
    global _store
    if _store is None:
        import warp as wp

        cache = wp.config.kernel_cache_dir
        if not cache:
            return None
        header = os.path.join(os.path.dirname(wp.__file__), "native", "builtin.h")
        try:
            stat = os.stat(header)
            identity = f"{wp.config.version}|{header}|{stat.st_size}|{stat.st_mtime_ns}"
        except OSError:
            identity = f"{wp.config.version}|{header}"
        digest = hashlib.sha256(identity.encode()).hexdigest()[:12]
        _store = os.path.join(cache, "warp-light-pch", digest)
    return _store


def install() -> bool:
    """Seed Warp's per-thread PCH directories from the store from now on (once per process;
    after ``wp.init()``). Returns whether Warp has the hook this needs."""
    global _installed
    with _lock:
        if _installed:
            return True
        import warp as wp

        runtime = getattr(wp._src.context, "runtime", None) if hasattr(wp, "_src") else None
        create = getattr(runtime, "_get_or_create_pch_dir", None)
        directories = getattr(runtime, "_pch_dirs", None)
        if create is None or not isinstance(directories, dict):
            return False

        def seeded_pch_directory() -> str:
            new = threading.get_ident() not in directories
            directory = create()
            if new:
                _seed(directory)
            return directory

        runtime._get_or_create_pch_dir = seeded_pch_directory
        _installed = True
        return True


def _seed(directory: str) -> None:
    store = store_directory()
    if store is None:
        return
    try:
        for header in glob.glob(os.path.join(store, "*.pch")):
            shutil.copyfile(header, os.path.join(directory, os.path.basename(header)))
    except OSError:  # a header being replaced, a full disk: Warp builds what it lacks
        pass


def save_new_headers() -> None:
    """Keep the headers this thread's compiles built that the store lacks (after a compile)."""
    if not _installed:
        return
    import warp as wp

    directories = getattr(wp._src.context.runtime, "_pch_dirs", {})
    entry = directories.get(threading.get_ident())
    store = store_directory()
    if entry is None or store is None:
        return
    try:
        os.makedirs(store, exist_ok=True)
        for header in glob.glob(os.path.join(entry.name, "*.pch")):
            kept = os.path.join(store, os.path.basename(header))
            if os.path.exists(kept):
                continue
            handle, partial = tempfile.mkstemp(dir=store, suffix=".partial")
            os.close(handle)
            try:
                shutil.copyfile(header, partial)
                os.replace(partial, kept)
            finally:
                if os.path.exists(partial):
                    os.unlink(partial)
    except OSError:
        pass
