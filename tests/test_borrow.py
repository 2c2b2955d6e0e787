"""Borrowed views (``twinlift.engine.borrow``): the compiled loops' arguments without owners.

What must hold: a borrowed value is the same data (reads and writes reach the caller's arrays,
through named tuples nested to any depth, with scalars untouched), none of its arrays or their
views has an owner, arrays allocated next to it keep theirs, and the loops that borrow their
arguments leave Numba's allocation count balanced (nothing leaked, nothing freed twice).
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections import namedtuple

import numpy as np
from numba import njit
from numba.core import cgutils, types
from numba.extending import intrinsic

from twinlift.engine.borrow import borrowed

Inner = namedtuple("Inner", "a scale")
Outer = namedtuple("Outer", "inner b n")


@intrinsic
def _has_owner(typingctx, array):
    """True if the array carries an NRT owner (a non-null meminfo)."""

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.not_(cgutils.is_null(builder, ary.meminfo))

    return types.boolean(array), codegen


@njit
def _borrow_and_write(outer):
    view = borrowed(outer)
    inner = view.inner
    inner.a[1, 2] = 7.5 * inner.scale  # writes go to the caller's array
    view.b[:] += view.n
    row = inner.a[1]
    fresh = np.zeros(3)
    return (_has_owner(outer.b), _has_owner(inner.a), _has_owner(view.b), _has_owner(row),
            _has_owner(fresh), row.sum(), inner.scale, view.n)


def test_a_borrowed_named_tuple_is_the_callers_data_without_owners():
    a = np.arange(12.0).reshape(3, 4)
    b = np.ones(5)
    outer = Outer(Inner(a, 2.0), b, 3)
    had, a_owned, b_owned, row_owned, fresh_owned, row_sum, scale, n = _borrow_and_write(outer)
    assert had  # the argument itself has its owner (NumPy's array, adapted by Numba)
    assert not a_owned and not b_owned and not row_owned  # borrowed, and a view of borrowed
    assert fresh_owned  # an array allocated beside them keeps its owner
    assert a[1, 2] == 15.0 and np.array_equal(b, np.full(5, 4.0))
    assert row_sum == a[1].sum() and scale == 2.0 and n == 3


@njit
def _borrowed_array(x):
    y = borrowed(x)
    return y.shape[0], y.strides[0], y[-1], _has_owner(y)


def test_a_borrowed_array_keeps_shape_strides_and_values():
    x = np.arange(10.0)[::3]  # a strided view
    size, stride, last, owned = _borrowed_array(x)
    assert (size, stride, last, owned) == (4, 24, 9.0, False)


_BALANCE = """
import gc, warnings
warnings.simplefilter("ignore")
import numpy as np
import twinlift as tl
from numba.core.runtime import rtsys

paper = tl.Scenario.preset("paper").replace({"solver.duration": 0.2})
ctrl = tl.Controller.from_scenario(paper)
x = tl.Plant.from_scenario(paper).initial_state().to_array()
pair = np.stack([x, x])
sweep = {"samples": 4, "seed": 1, "params": {"m_r": {"distribution": "uniform", "low": -0.1,
                                                     "high": 0.1, "relative": True}}}
rows = paper.replace({"solver.integrator": "rk4", "sweep": sweep})

def once():
    tl.simulate(paper, progress=False)
    tl.simulate(paper, integrator="rk4", progress=False)
    ctrl.reset(0.0, x)
    for k in range(3):
        ctrl.step(k * 0.002, x)
    ctrl.reset(0.0, pair)
    ctrl.step(0.0, pair)
    tl.simulate_batch(rows, 4, progress=False)  # rows: workspaces allocated in the kernel

once()
gc.collect()
before = rtsys.get_allocation_stats()
for _ in range(3):
    once()
gc.collect()
after = rtsys.get_allocation_stats()
grew = after.alloc - before.alloc
print(grew, (after.alloc - after.free) - (before.alloc - before.free),
      (after.mi_alloc - after.mi_free) - (before.mi_alloc - before.mi_free))
"""


def test_the_loops_that_borrow_leave_the_allocation_count_balanced():
    """The loop and the controller kernel borrow their arguments: over repeated runs (Euler,
    rk4, ``Controller.step`` on one state and on a batch, a batch of rows whose workspaces the
    compiled row allocates and lends to the loop) every NRT allocation is freed once
    (``NUMBA_NRT_STATS`` must be set before Numba is imported: a fresh process)."""
    env = {**os.environ, "NUMBA_NRT_STATS": "1"}
    proc = subprocess.run([sys.executable, "-c", _BALANCE], env=env, capture_output=True,
                          text=True, timeout=1800)
    assert proc.returncode == 0, proc.stderr[-2000:]
    grew, live, live_meminfos = (int(v) for v in proc.stdout.split()[-3:])
    assert grew > 0  # the runs do allocate through NRT (their workspaces), so the count is live
    assert (live, live_meminfos) == (0, 0)
