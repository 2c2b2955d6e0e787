"""One writer at a time in twinlift's Numba cache, across processes.

Numba's on-disk cache (``cache=True``) keeps, per function, an index (signature → data file)
and one data file per signature. Each file is replaced atomically, but a save reads the index,
picks the first free data-file name, writes the index and then the data: two processes that
save the same function for two different signatures at the same moment can pick the same name,
and the index can end up pointing at the other signature's machine code (the race of
numba/numba#10128, where a file lock is the suggested fix). Two processes compile at once in
``pytest -n 2`` (``make test``), with Dask ``LocalCluster`` workers and in parallel sweeps.

:func:`install` wraps the index-and-data ``save`` and ``load`` of Numba's cache files in an
exclusive ``fcntl`` lock on a file in the cache folder, for the cache folders of twinlift's own
modules only. It is registered as a ``numba_extensions`` entry point (``pyproject.toml``), which
Numba runs before its first compilation or cache lookup in a process. Without ``fcntl``
(Windows) or with a Numba whose cache class lacks these methods it does nothing.
"""

from __future__ import annotations

import functools
import os

#: the lock file in each cache folder
LOCK_NAME = ".twinlift-numba-cache.lock"


def _is_twinlift_cache(path: str) -> bool:
    # __pycache__ next to twinlift's sources, or their mirror under NUMBA_CACHE_DIR
    return "twinlift" in os.fspath(path)


def _locked(method):
    import fcntl

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        folder = getattr(self, "_cache_path", None)
        if folder is None or not _is_twinlift_cache(folder):
            return method(self, *args, **kwargs)
        os.makedirs(folder, exist_ok=True)
        with open(os.path.join(folder, LOCK_NAME), "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                return method(self, *args, **kwargs)
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)

    wrapper.__twinlift_locked__ = True
    return wrapper


def install() -> bool:
    """Lock the cache files' ``save`` and ``load`` (once per process); True if installed."""
    try:
        import fcntl  # noqa: F401  (POSIX only)

        from numba.core.caching import IndexDataCacheFile
    except ImportError:
        return False
    for name in ("save", "load"):
        method = getattr(IndexDataCacheFile, name, None)
        if method is None:
            return False
        if not getattr(method, "__twinlift_locked__", False):
            setattr(IndexDataCacheFile, name, _locked(method))
    return True


def installed() -> bool:
    """Whether this process's Numba cache files take the lock."""
    from numba.core.caching import IndexDataCacheFile

    return all(getattr(getattr(IndexDataCacheFile, name, None), "__twinlift_locked__", False)
               for name in ("save", "load"))
