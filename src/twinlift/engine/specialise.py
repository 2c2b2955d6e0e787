"""Compiled copies of one Python function with some of its globals bound: one loop, many plants.

The loop (:mod:`twinlift.engine.loop`) calls its parts — a plant's ``evaluate``, ``slope``,
``retract``, ``separation`` and a recorder — by global names. :func:`bound_copy` compiles a copy
of the loop's source whose globals point at one plant and one recorder, under its own qualified
name. Numba then sees each part as a compile-time constant (direct calls, inlining, nothing of
the elastic or attitude code in the paper's reduced run) and keeps every copy in its own on-disk
cache entry.

Why not pass the parts as function arguments: Numba can compile that, but its cache index keeps
the dispatcher types of such signatures through weak references; a second specialisation saved
to the same index (another plant or recorder) then fails to re-pickle the first one
(``ReferenceError: underlying object has vanished``) in a fresh process. Closures built by
factories would not be cached at all (numba#6264).
"""

from __future__ import annotations

import types
from collections.abc import Callable

from numba import njit

_COPIES: dict[tuple, Callable] = {}


def bound_copy(source: Callable, suffix: str, options: dict | None = None, **bindings):
    """``source`` (a plain Python function) compiled with ``bindings`` as its globals, cached
    on disk under the qualified name ``<qualname>__<suffix>``; one copy per (source, suffix).

    ``options`` are Numba options (default: ``cache=True, nogil=True``).
    """
    key = (source, suffix)
    if key in _COPIES:
        return _COPIES[key]
    namespace = dict(source.__globals__)
    namespace.update(bindings)
    copy = types.FunctionType(source.__code__, namespace, source.__name__, source.__defaults__,
                              source.__closure__)
    copy.__qualname__ = f"{source.__qualname__}__{suffix}"
    copy.__module__ = source.__module__
    copy.__doc__ = source.__doc__
    compiled = njit(**(options or {"cache": True, "nogil": True}))(copy)
    _COPIES[key] = compiled
    return compiled
