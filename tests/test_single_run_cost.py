"""What a single run costs outside its loop: the signals sampled once, no page faults.

``docs/architecture.md`` ("What a single run costs") has the measurements; these tests check the
mechanisms, not times (``benchmarks/bench_simulate.py`` measures the times).
"""

from __future__ import annotations

import resource
import warnings

import numpy as np
import pytest

import twinlift as tl
from twinlift.engine import compile as engine_compile
from twinlift.engine.heap import keep_freed_memory


def _simulate(sc):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return tl.simulate(sc, progress=False)


def test_the_same_scenario_reads_its_signals_from_the_cache():
    sc = tl.Scenario.preset("paper").replace({"solver.duration": 1.0})
    first = engine_compile.compile_scenario(sc, warn=False)
    again = engine_compile.compile_scenario(sc.replace({"gains.k_x": 20.0}), warn=False)
    assert again.xd is first.xd and again.qd is first.qd and again.dist is first.dist
    other = engine_compile.compile_scenario(sc.replace({"solver.dt": 0.001}), warn=False)
    assert other.xd is not first.xd and other.xd.shape[0] == 1001
    # the cached arrays are what sampling gives
    t = np.arange(first.xd.shape[0]) * sc.solver.dt
    xd, qd = tl.reference.sample_reference(sc.reference, t)
    assert np.array_equal(first.xd, xd) and np.array_equal(first.qd, qd)
    assert np.array_equal(first.dist, sc.disturbance.sample(t))


def test_the_signal_cache_keeps_a_few_entries_only():
    sc = tl.Scenario.preset("paper").replace({"solver.duration": 0.1})
    for k in range(engine_compile.SIGNAL_CACHE_ENTRIES + 3):
        engine_compile.compile_scenario(sc.replace({"solver.duration": 0.1 + 0.01 * k}),
                                        warn=False)
    assert len(engine_compile._SIGNALS) == engine_compile.SIGNAL_CACHE_ENTRIES


def test_runs_do_not_fault_their_pages_in_again():
    """A 20-s run frees about 7 MB; with glibc's thresholds raised (engine/heap.py) the next run
    reuses those pages instead of faulting 1,860 of them in again."""
    if not keep_freed_memory():
        pytest.skip("not glibc, or switched off: the default thresholds apply")
    sc = tl.Scenario.preset("paper")
    for _ in range(2):
        _simulate(sc)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(3):
        _simulate(sc)
    per_run = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 3
    assert per_run < 200, per_run
