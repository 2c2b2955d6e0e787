"""Compiling in the open: a kernel that is not in Numba's on-disk cache says so before it compiles.

A fresh installation compiles its kernels on first use (tens of seconds each on a 2-core
machine); later runs load them from the cache in milliseconds. :func:`prepare` compiles (or
loads) a kernel for the arguments of its first call *before* the run starts, so that

* a user sees one line before a long compile (``twinlift: compiling the simulation kernels of
  the full plant once (about 60 s); cached afterwards``) and, on a terminal, a spinner with the
  seconds so far, then how long it took; in a log (no terminal) the two lines only, no
  carriage-return fragments;
* the run itself, and any rate computed from its time (steps per second), no longer counts the
  compile: the seconds spent compiling are returned and reported on their own.

Whether a kernel is cached is read from Numba's cache index for exactly the signature of the
call (the index key holds the argument types, the machine and a hash of the bytecode), the same
test Numba makes when it loads an overload. The estimates are the measured cold compile times
on a 2-core machine (``docs/architecture.md``, "What a cold compile costs").
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time

#: measured cold compile of each kernel family on a 2-core machine (s): the message's "about"
ESTIMATES = {"reduced": 25, "reduced_vehicle": 35, "full": 60, "batch": 15, "controller": 15}


def signature_of(args: tuple) -> tuple:
    """The Numba argument types of a call with ``args`` (what the dispatcher would compile)."""
    from numba import typeof

    return tuple(typeof(a) for a in args)


def is_compiled(kernel, sig: tuple) -> bool:
    """Whether ``kernel`` (a Numba dispatcher) has ``sig`` in this process already."""
    return tuple(sig) in kernel.overloads


def is_cached(kernel, sig: tuple) -> bool:
    """Whether ``kernel`` has ``sig`` in this process or in its on-disk cache (an index entry
    for exactly this signature, machine and bytecode); False when the cache cannot be read."""
    if is_compiled(kernel, sig):
        return True
    try:
        cache = kernel._cache
        key = cache._index_key(tuple(sig), kernel.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # a Numba without these internals: assume a compile
        return False


def has_any_cached(kernel) -> bool:
    """Whether ``kernel`` has a signature in this process or any in its on-disk cache index."""
    if kernel.overloads:
        return True
    try:
        return bool(kernel._cache._cache_file._load_index())
    except Exception:
        return False


_NOTHING = contextlib.nullcontext()  # reusable: the warm path of every step allocates nothing


def first_use(kernels, what: str, estimate: float, enabled: bool = True):
    """A context for a block whose calls compile ``kernels`` lazily (their arguments are not
    known beforehand): :func:`announce` when one of them is neither compiled in this process
    nor in the cache with any signature; otherwise an empty context (an environment's step
    enters it every call)."""
    if all(has_any_cached(k) for k in kernels):
        return _NOTHING
    return announce(what, estimate, enabled)


def prepare(kernels, progress: bool | None, what: str, estimate: float) -> float:
    """Compile or load each ``(kernel, args)`` of ``kernels`` for those arguments, without
    running it; returns the seconds spent compiling (0.0 when everything came from a cache).

    If one is not cached and ``progress`` is not False, one line says so on stderr first
    (``what``: the kernels, ``estimate``: about how many seconds), with a spinner on a terminal.
    """
    todo = []
    for kernel, args in kernels:
        if kernel.overloads:  # compiled in this process already: nothing to say (and typing
            continue          # the arguments again costs ~0.1 ms a call)
        sig = signature_of(args)
        todo.append((kernel, sig, is_cached(kernel, sig)))
    if not todo:
        return 0.0
    cold = [(kernel, sig) for kernel, sig, cached in todo if not cached]
    for kernel, sig, cached in todo:  # loading from the cache takes milliseconds
        if cached:
            kernel.compile(sig)
    if not cold:
        return 0.0
    started = time.perf_counter()
    with announce(what, estimate, progress is not False):
        for kernel, sig in cold:
            kernel.compile(sig)
    end()  # an early announcement (begin_early) ends with the compile it announced
    return time.perf_counter() - started


#: the announcement in progress, if any: (started, stop event, spinner thread or None)
_ACTIVE: list = []


def begin(what: str, estimate: float, enabled: bool = True) -> bool:
    """Say that ``what`` compiles now (one line on stderr; a spinner on a terminal) unless an
    announcement is already in progress; True if this call started one (:func:`end` ends it)."""
    if not enabled or _ACTIVE:
        return False
    stream = sys.stderr
    stream.write(f"twinlift: compiling {what} once (about {estimate:.0f} s on 2 cores); "
                 "cached afterwards\n")
    stream.flush()
    started = time.perf_counter()
    done = threading.Event()
    spinner = None
    if bool(getattr(stream, "isatty", lambda: False)()):
        def spin():
            marks = "|/-\\"
            i = 0
            while not done.wait(0.25):
                seconds = time.perf_counter() - started
                stream.write(f"\r  {marks[i % 4]} compiling ... {seconds:.0f} s")
                stream.flush()
                i += 1

        spinner = threading.Thread(target=spin, daemon=True)
        spinner.start()
    _ACTIVE.append((started, done, spinner))
    return True


def end() -> None:
    """End the announcement in progress (the time it took on one line); nothing if none."""
    if not _ACTIVE:
        return
    started, done, spinner = _ACTIVE.pop()
    done.set()
    stream = sys.stderr
    if spinner is not None:
        spinner.join()
        stream.write("\r\033[K")
    stream.write(f"twinlift: compiled in {time.perf_counter() - started:.1f} s\n")
    stream.flush()


@contextlib.contextmanager
def announce(what: str, estimate: float, enabled: bool = True):
    """One line before a compile, a spinner while it runs (terminal only), one line after; inside
    an announcement already in progress (:func:`begin_early`), nothing more."""
    started = begin(what, estimate, enabled)
    try:
        yield
    finally:
        if started:
            end()


def begin_early(kernel, what: str, estimate: float, enabled: bool = True) -> bool:
    """At the very start of a run: announce the compile of ``kernel`` (a run's loop) if it has
    no signature in this process or in the cache, before the smaller functions a run compiles on
    its way there (the scenario's first command, the reference); the caller calls :func:`end`
    when the run has started. True if it announced."""
    if has_any_cached(kernel):
        return False
    return begin(what, estimate, enabled)
