"""Freed memory kept for the next run: no page faults in a run's first pass over its arrays.

A 20-s paper run allocates about 7 MB (the sampled reference, the time series it returns) and
frees most of it when the caller drops the result. With glibc's default thresholds that memory
goes back to the operating system (``munmap`` of a block over the mmap threshold, or a heap
trim once the free top exceeds the trim threshold), and the next run faults every 4-KB page in
again inside its loop: 1,860 page faults per run, which made a 20-s run cost 5.3x a 5-s run
instead of 4x (10 ms against 6 ms outside the faults; ``benchmarks/bench_simulate.py``).

:func:`keep_freed_memory` raises glibc's mmap threshold to 32 MiB (glibc's own maximum for its
dynamic threshold) and its trim threshold to 64 MiB, once per process, so that those blocks are
reused: a process keeps up to 64 MiB of freed heap instead of returning it. It does nothing on
other C libraries, when the user has set ``MALLOC_MMAP_THRESHOLD_`` or
``MALLOC_TRIM_THRESHOLD_`` themselves, or with ``TWINLIFT_KEEP_FREED_MEMORY=0``.
"""

from __future__ import annotations

import os
import platform
import sys

#: glibc's mallopt parameters (malloc.h)
M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 32 * 2**20
TRIM_THRESHOLD = 64 * 2**20

_state = {"done": False, "applied": False}


def keep_freed_memory() -> bool:
    """Raise glibc's mmap and trim thresholds once per process (see the module); True if they
    are raised (now or before)."""
    if _state["done"]:
        return _state["applied"]
    _state["done"] = True
    if (os.environ.get("TWINLIFT_KEEP_FREED_MEMORY", "1") == "0"
            or os.environ.get("MALLOC_MMAP_THRESHOLD_") or os.environ.get("MALLOC_TRIM_THRESHOLD_")
            or not sys.platform.startswith("linux") or platform.libc_ver()[0] != "glibc"):
        return False
    try:
        import ctypes

        mallopt = ctypes.CDLL(None).mallopt
        mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
        mallopt.restype = ctypes.c_int
        _state["applied"] = bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)
                                 and mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD))
    except (OSError, AttributeError):
        return False
    return _state["applied"]
