"""Chunked runs: a compiled kernel called over consecutive sample ranges from Python.

A compiled chunk cannot be interrupted, so the loop is cut into chunks of :data:`CHUNK` samples:
between two chunks a progress bar is updated and Ctrl-C (``KeyboardInterrupt``) is seen, within
milliseconds, keeping every sample recorded so far. The results do not depend on the chunk
size (tested bit for bit).
"""

from __future__ import annotations

import time

from twinlift.events import STATUS_COMPLETED, STATUS_INTERRUPTED

#: samples per kernel call: small enough for a live progress bar and a prompt Ctrl-C
CHUNK = 4096
#: runs expected to take longer than this (s) show a progress bar when progress is "auto"
PROGRESS_AFTER = 2.0


def progress_bar(progress: bool | None, **options):
    """A tqdm bar, or None: with ``progress`` None ("auto") only on a terminal, so that a log
    holds no carriage-return fragments; ``options`` go to tqdm."""
    import sys

    if progress is None and not getattr(sys.stderr, "isatty", lambda: False)():
        return None
    from tqdm.auto import tqdm

    return tqdm(**options)


def run_in_chunks(run_chunk, n_samples_total: int, progress: bool | None, label: str):
    """Call ``run_chunk(k0, k1)`` over consecutive chunks; a progress bar; Ctrl-C keeps the rest.

    Returns ``(n_samples, status)``. Ctrl-C arrives between chunks (a compiled chunk cannot be
    interrupted), i.e. within milliseconds; the samples recorded so far are kept.
    """
    k = 0
    status = STATUS_COMPLETED
    bar = None
    started = time.perf_counter()
    try:
        while k < n_samples_total:
            k_stop = min(n_samples_total, k + CHUNK)
            k_next, status = run_chunk(k, k_stop)
            k = k_next
            if status != STATUS_COMPLETED or k < k_stop:
                break
            if bar is None and progress is not False and k < n_samples_total:
                elapsed = time.perf_counter() - started
                expected = elapsed * n_samples_total / max(k, 1)
                if progress or expected > PROGRESS_AFTER:
                    bar = progress_bar(progress, total=n_samples_total, initial=k, desc=label,
                                       unit="step", leave=False)
            if bar is not None:
                bar.update(k - bar.n)
    except KeyboardInterrupt:
        status = STATUS_INTERRUPTED
    finally:
        if bar is not None:
            bar.close()
    return k, status
