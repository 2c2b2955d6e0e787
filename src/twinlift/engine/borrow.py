"""Borrowed views: the arguments of a compiled loop without Numba's reference counting.

Numba counts references to every array it holds (NRT): each array view, each array field read
out of a named tuple, each argument of an inlined part costs an atomic increment and a matching
decrement, and the loop's parts read dozens of them per sample. That made the paper's
10,000-step Euler run 1.7x slower than the pre-redesign loops, which passed loose arrays
(``docs/architecture.md``, "Borrowed arguments").

:func:`borrowed` returns its argument — an array, or a tuple / named tuple of arrays, nested to
any depth — with the owner of every array cleared (``meminfo`` and ``parent`` null). Numba's
increments and decrements of a null owner return at once, and views of a borrowed array are
borrowed too, so the loop's hot path does no atomic operation on them. The data, shapes and
strides are untouched: reads and writes go to the caller's memory.

The rule that keeps it safe: borrow only a function's own arguments, at its top, and never let
a borrowed array outlive the call (return it, or store it where the caller keeps it). The caller
owns the arguments for the whole call, so their memory cannot be freed while the borrowed views
are in use. Arrays the function allocates itself keep their owners (borrowing those would let
Numba free them after their last direct use). Unlike switching Numba's NRT option off for the
loop (``engine/loop.py``, ``LOOP``), nothing is compiled without reference counting: every
callee is the same machine code an NRT caller links.
"""

from __future__ import annotations

from numba.core import cgutils, types
from numba.extending import intrinsic

__all__ = ["borrowed"]


def _without_owner(context, builder, typ, value):
    """``value`` of Numba type ``typ`` with the meminfo and parent of every array nulled."""
    if isinstance(typ, types.Array):
        array = context.make_array(typ)(context, builder, value)
        array.meminfo = cgutils.get_null_value(array.meminfo.type)
        array.parent = cgutils.get_null_value(array.parent.type)
        return array._getvalue()
    if isinstance(typ, types.BaseTuple):
        for i, item_type in enumerate(typ):
            item = _without_owner(context, builder, item_type, builder.extract_value(value, i))
            value = builder.insert_value(value, item, i)
    return value


@intrinsic
def borrowed(typingctx, value):
    """``value`` (an array, or a tuple / named tuple holding arrays and scalars) with no owner on
    any of its arrays: same type, same data (see the module for when it is safe)."""

    def codegen(context, builder, signature, args):
        return _without_owner(context, builder, signature.args[0], args[0])

    return value(value), codegen
