"""Benchmark: batch throughput of twinlift.simulate_batch (issue 5), not a test.

Run as ``.venv/bin/python benchmarks/bench_batch.py`` (``make bench``); ``--quick`` for smaller
batches and no 10⁵ memory run. For the paper run (reduced model, exact controller, explicit
Euler, h = 0.002 s, T = 20 s: 10⁴ steps per scenario) it measures:

* throughput in scenario-steps/s for N = 10³ and 10⁴ scenarios with 1 and 2 Numba threads
  (``simulate_batch(..., threads=k)``; every scenario a different initial cable angle, so that no
  two are the same computation), and the scaling from 1 to 2 threads;
* the single-scenario time: ``simulate_batch`` with N = 1, and ``tl.simulate`` (which also records
  every step) for comparison;
* the plain-NumPy baseline (``benchmarks/numpy_baseline.py``) on a short run, per step, in the
  same process, and the ratio baseline / batch per scenario-step;
* memory: peak RSS and tracemalloc peak of a 10⁵-scenario batch of the paper run in a fresh
  process (or, with ``--quick``, 10⁴ scenarios of 1/10 of it and of the whole of it: the peak
  must not depend on the number of steps);
* flops per step from an operation count — the kernel's own functions (their pure-Python source,
  ``py_func``) evaluated once with a float type that counts ``+ − × ÷ √`` — against the measured
  rate, and this machine's scalar and AVX-512 floating-point bounds.

``--json FILE`` writes the numbers too.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
import types
import warnings
from pathlib import Path

import numpy as np

BENCHMARKS_DIR = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCHMARKS_DIR))


def paper_variants(n: int, seed: int = 0):
    """The paper scenario and a table of n samples differing in the initial cable angles."""
    import twinlift as tl
    from twinlift.sampling import SweepSpec, draw_samples

    sc = tl.Scenario.preset("paper")
    spec = SweepSpec(initial={"cable_angle": 0.3})
    return sc, draw_samples(spec, n, seed, scenario=sc)


def time_batch(n: int, threads: int, repeats: int = 1) -> float:

    from twinlift.batch import simulate_batch

    sc, samples = paper_variants(n)
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        simulate_batch(sc, samples, threads=threads, progress=False)
        best = min(best, time.perf_counter() - start)
    return best


# ------------------------------------------------------------------------------------------------
# operation count
# ------------------------------------------------------------------------------------------------

COUNTS = {"add": 0, "mul": 0, "div": 0, "sqrt": 0}


class CountingFloat(float):
    """A float whose arithmetic counts itself (into COUNTS) and stays a CountingFloat."""

    def __add__(self, o):
        COUNTS["add"] += 1
        return CountingFloat(float(self) + float(o))

    __radd__ = __add__

    def __sub__(self, o):
        COUNTS["add"] += 1
        return CountingFloat(float(self) - float(o))

    def __rsub__(self, o):
        COUNTS["add"] += 1
        return CountingFloat(float(o) - float(self))

    def __mul__(self, o):
        COUNTS["mul"] += 1
        return CountingFloat(float(self) * float(o))

    __rmul__ = __mul__

    def __truediv__(self, o):
        COUNTS["div"] += 1
        return CountingFloat(float(self) / float(o))

    def __rtruediv__(self, o):
        COUNTS["div"] += 1
        return CountingFloat(float(o) / float(self))

    def __neg__(self):
        return CountingFloat(-float(self))  # a sign flip: not counted

    def __pow__(self, p):
        if p == 2:
            COUNTS["mul"] += 1
            return CountingFloat(float(self) * float(self))
        raise NotImplementedError


class _CountingNumpy(types.ModuleType):
    """``np`` for the counted functions: ``np.sqrt`` counts; everything else is NumPy's."""

    def __init__(self):
        super().__init__("np")

    def __getattr__(self, name):
        return getattr(np, name)

    @staticmethod
    def sqrt(v):
        COUNTS["sqrt"] += 1
        return CountingFloat(np.sqrt(float(v)))


def counting_version(func, cache: dict):
    """The pure-Python source of a Numba function, with its callees and np swapped for counters."""
    from numba.core.registry import CPUDispatcher

    if func in cache:
        return cache[func]
    py = func.py_func
    namespace = dict(py.__globals__)
    new = types.FunctionType(py.__code__, namespace, py.__name__, py.__defaults__,
                             py.__closure__)
    cache[func] = new
    for name in py.__code__.co_names:
        value = namespace.get(name)
        if isinstance(value, CPUDispatcher):
            namespace[name] = counting_version(value, cache)
        elif value is np:
            namespace[name] = _CountingNumpy()
    return new


def flops_per_step() -> dict:
    """Counted operations of one recorded sample + Euler step of the batch kernel's loop body."""
    import twinlift as tl
    from twinlift import metrics
    from twinlift.control.geometric import control_terms, error_norms_into
    from twinlift.engine.compile import project_initial_state
    from twinlift.engine.plants import reduced_retract
    from twinlift.models.reduced import (
        disturbance_terms,
        reduced_rhs_given_tensions,
        solve_tensions_disturbed,
    )
    from twinlift.reference import sample_reference

    sc = tl.Scenario.preset("paper")
    x, _ = project_initial_state(sc.initial.to_array(), warn=False)
    xd, qd = sample_reference(sc.reference, np.array([0.0, sc.solver.dt]))

    def counted(a):
        out = np.empty(a.shape, dtype=object)
        for i, v in np.ndenumerate(a):
            out[i] = CountingFloat(v)
        return out

    cache: dict = {}
    f_control = counting_version(control_terms, cache)
    f_errors = counting_version(error_norms_into, cache)
    f_dist = counting_version(disturbance_terms, cache)
    f_tension = counting_version(solve_tensions_disturbed, cache)
    f_rhs = counting_version(reduced_rhs_given_tensions, cache)
    f_retract = counting_version(reduced_retract, cache)
    f_magnitude = counting_version(metrics.error_magnitude, cache)
    p = counted(sc.params.to_array())
    g = counted(sc.gains.to_array())
    xc, xdc, qdc = counted(x), counted(xd), counted(qd)
    dist = counted(np.zeros((2, 4, 3)))
    err = np.empty(8, dtype=object)
    slope = np.empty(24, dtype=object)
    for k in COUNTS:
        COUNTS[k] = 0
    stages = {}

    def stage(name, fn):
        before = dict(COUNTS)
        value = fn()
        stages[name] = sum(COUNTS[k] - before[k] for k in COUNTS)
        return value

    terms = stage("controller (D0, L0-L2, C)", lambda: f_control(xc, xdc[0], qdc[0], p, g, 0))
    force, torque, _, _ = stage("disturbance projection", lambda: f_dist(xc, dist[0]))
    T_1, T_2 = stage("tension solve", lambda: f_tension(xc, terms.C1.u, terms.C2.u, p, force,
                                                          torque))
    stage("error norms", lambda: f_errors(terms, err))
    def euler_step():  # the reduced plant's slope, x + dt f(x), the retraction (engine/loop.py)
        f_rhs(xc, terms.C1.u, terms.C2.u, T_1, T_2, p, dist[0], slope)
        x_next = xc + CountingFloat(sc.solver.dt) * slope
        f_retract(None, x_next)

    stage("plant + Euler + retraction", euler_step)
    stage("batch metrics (|z|, thrust norms, ~40 compares)",
          lambda: (f_magnitude(err), np.sqrt(sum(float(v) ** 2 for v in terms.C1.u))))
    total = dict(COUNTS)
    total["total"] = sum(COUNTS.values())
    return {"by_kind": total, "by_stage": stages}


def cpu_facts() -> dict:
    mhz = None
    flags = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("cpu MHz") and mhz is None:
                mhz = float(line.split(":")[1])
            if line.startswith("flags") and not flags:
                flags = line
    except OSError:
        pass
    width = 8 if " avx512f" in flags else 4 if " avx2" in flags else 2
    return {"cpu": platform.processor() or platform.machine(), "mhz": mhz,
            "simd_doubles": width, "cores": os.cpu_count()}


# ------------------------------------------------------------------------------------------------
# memory (in a fresh process, so that the peak belongs to the batch alone)
# ------------------------------------------------------------------------------------------------


def memory_child(n: int, duration: float) -> None:
    import resource
    import tracemalloc

    import twinlift as tl
    from twinlift.sampling import SweepSpec, draw_samples

    warnings.simplefilter("ignore")
    sc = tl.Scenario.preset("paper").replace({"solver.duration": duration})
    from twinlift.batch import simulate_batch

    simulate_batch(sc.replace({"solver.duration": 0.01}))  # load the compiled kernel
    samples = draw_samples(SweepSpec(initial={"cable_angle": 0.3}), n, 0, scenario=sc)
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    tracemalloc.start()
    start = time.perf_counter()
    table = simulate_batch(sc, samples, progress=False, block=8192)
    elapsed = time.perf_counter() - start
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"n": n, "n_steps": sc.solver.n_steps, "elapsed_s": elapsed,
                      "tracemalloc_peak_MB": peak / 1e6, "peak_rss_MB": rss / 1e3,
                      "rss_before_MB": rss_before / 1e3, "rows": len(table),
                      "fraction_converged": float(table["converged"].mean())}))


def measure_memory(n: int, duration: float) -> dict:
    command = [sys.executable, __file__, "--memory-child", str(n), str(duration)]
    done = subprocess.run(command, check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


# ------------------------------------------------------------------------------------------------


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 200 and 10³; small memory run")
    parser.add_argument("--json", type=Path, help="also write the numbers to FILE")
    parser.add_argument("--memory-child", nargs=2, metavar=("N", "DURATION"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.memory_child:
        memory_child(int(args.memory_child[0]), float(args.memory_child[1]))
        return 0

    import numba

    import twinlift as tl
    from twinlift.batch import simulate_batch

    warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
    numbers: dict = {"cpu": cpu_facts(), "numba_threads_max": numba.config.NUMBA_NUM_THREADS}
    sc = tl.Scenario.preset("paper")
    n_steps = sc.solver.n_steps
    start = time.perf_counter()
    simulate_batch(sc.replace({"solver.duration": 0.01}))
    numbers["first_call_s"] = time.perf_counter() - start

    rows = []
    single = min(time_batch(1, 1) for _ in range(5))
    simulate_s = min((lambda t0: (tl.simulate(sc), time.perf_counter() - t0)[1])(
        time.perf_counter()) for _ in range(5))
    numbers["single_scenario_batch_s"] = single
    numbers["single_scenario_simulate_s"] = simulate_s
    rows += [("paper run: steps per scenario", f"{n_steps}"),
             ("one scenario, simulate_batch [ms]", f"{1e3 * single:.2f}"),
             ("one scenario, simulate (records) [ms]", f"{1e3 * simulate_s:.2f}")]

    sizes = (200, 1000) if args.quick else (1000, 10000)
    numbers["throughput"] = {}
    for n in sizes:
        for threads in (1, 2):
            if threads > numba.config.NUMBA_NUM_THREADS:
                continue
            elapsed = time_batch(n, threads)
            rate = n * n_steps / elapsed
            numbers["throughput"][f"N={n},threads={threads}"] = rate
            rows.append((f"N = {n:>5}, {threads} thread(s) [scenario-steps/s]", f"{rate:.3e}"))
        one = numbers["throughput"].get(f"N={n},threads=1")
        two = numbers["throughput"].get(f"N={n},threads=2")
        if one and two:
            rows.append((f"N = {n:>5}, scaling 1 -> 2 threads", f"{two / one:.2f}x"))
    best = max(numbers["throughput"].values())
    numbers["best_rate"] = best
    rows.append(("target >= 5e6 with 2 threads", "met" if best >= 5e6 else
                 f"missed ({best / 5e6:.2f} of it)"))

    import numpy_baseline

    baseline_steps = 100
    start = time.perf_counter()
    numpy_baseline.run_paper_baseline(duration=baseline_steps * 0.002)
    per_step = (time.perf_counter() - start) / baseline_steps
    numbers["numpy_baseline_per_step_s"] = per_step
    numbers["ratio_baseline_over_batch"] = per_step * best
    rows += [("NumPy baseline, per step [ms]", f"{1e3 * per_step:.3f}"),
             ("ratio baseline / batch (per scenario-step)", f"{per_step * best:.0f}x")]

    ops = flops_per_step()
    numbers["ops_per_step"] = ops
    facts = numbers["cpu"]
    per_thread = numbers["throughput"][f"N={sizes[-1]},threads=1"]
    gflops = ops["by_kind"]["total"] * per_thread / 1e9
    numbers["gflops_per_thread"] = gflops
    rows += [("ops per step (+-, x, /, sqrt)", "{add}, {mul}, {div}, {sqrt}".format(
        **ops["by_kind"])), ("ops per step, total", f"{ops['by_kind']['total']}"),
        ("achieved, 1 thread [GFlop/s]", f"{gflops:.2f}")]
    if facts["mhz"]:
        scalar_bound = 2 * facts["mhz"] / 1e3  # 2 FP ports, 1 double each, no FMA fusion
        vector_bound = scalar_bound * facts["simd_doubles"]
        numbers["scalar_bound_gflops"] = scalar_bound
        numbers["vector_bound_gflops"] = vector_bound
        # the clock is the one /proc/cpuinfo reports (a VM shows the nominal one; turbo is
        # higher), and 2 scalar ops/cycle is the FMA-port count: above 100 % means both are low
        rows += [(f"scalar bound, 2 ops/cycle at {facts['mhz']:.0f} MHz [GFlop/s]",
                  f"{scalar_bound:.1f}"),
                 ("fraction of that scalar bound", f"{gflops / scalar_bound:.0%}"),
                 (f"{facts['simd_doubles']}-wide SIMD bound [GFlop/s]", f"{vector_bound:.1f}"),
                 ("fraction of the SIMD bound", f"{gflops / vector_bound:.1%}")]

    if args.quick:
        short = measure_memory(10000, 2.0)
        full = measure_memory(10000, 20.0)
        numbers["memory"] = {"short": short, "full": full}
        rows += [("memory, 1e4 x 1e3 steps: peak RSS / traced [MB]",
                  f"{short['peak_rss_MB']:.0f} / {short['tracemalloc_peak_MB']:.1f}"),
                 ("memory, 1e4 x 1e4 steps: peak RSS / traced [MB]",
                  f"{full['peak_rss_MB']:.0f} / {full['tracemalloc_peak_MB']:.1f}")]
    else:
        full = measure_memory(100000, 20.0)
        numbers["memory"] = {"full": full}
        rows += [("1e5 paper runs (1e9 scenario-steps) [s]", f"{full['elapsed_s']:.0f}"),
                 ("1e5 paper runs: peak RSS [MB]", f"{full['peak_rss_MB']:.0f}"),
                 ("1e5 paper runs: tracemalloc peak [MB]", f"{full['tracemalloc_peak_MB']:.1f}"),
                 ("per-step arrays would need [GB]", f"{1e5 * (n_steps + 1) * 42 * 8 / 1e9:.0f}")]

    width = max(len(label) for label, _ in rows)
    print("-" * (width + 18))
    for label, value in rows:
        print(f"{label:<{width}}  {value:>15}")
    print("-" * (width + 18))
    print("ops by stage: " + ", ".join(f"{k} {v}" for k, v in ops["by_stage"].items()))
    if args.json:
        args.json.write_text(json.dumps(numbers, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
