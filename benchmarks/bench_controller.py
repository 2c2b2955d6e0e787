"""Per-call cost of ``tl.Controller.step`` from Python (issue 12: target <= 20 us for one state).

Times ``step`` on one state (the paper's reduced 24-slot state and the paper-full 48-slot one)
and on a batch of N states per call, after a warm-up call (Numba compiles on first use). Each
figure is the median of ``--repeats`` runs of ``--calls`` calls; the times t_k = k dt advance
so every call is a real control instant (on the scenario's sample grid, where the sampled
reference rows are read, and off it by dt/3, where the reference objects are evaluated)::

    .venv/bin/python benchmarks/bench_controller.py [--calls 10000] [--repeats 5] [--batch 1024]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import numpy as np

import twinlift as tl


def _per_call(ctrl, state, dt: float, calls: int, repeats: int, offset: float = 0.0) -> float:
    """Median seconds per ``step`` call over ``repeats`` runs of ``calls`` calls at
    ``t_k = k dt + offset``."""
    runs = []
    for _ in range(repeats):
        ctrl.reset(0.0, state)
        t0 = time.perf_counter()
        for k in range(calls):
            ctrl.step(k * dt + offset, state)
        runs.append((time.perf_counter() - t0) / calls)
    return statistics.median(runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=10000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--batch", type=int, default=1024)
    args = ap.parse_args()
    warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
    for name in ("paper", "paper-full"):
        sc = tl.Scenario.preset(name)
        ctrl = tl.Controller.from_scenario(sc)
        state = tl.Plant.from_scenario(sc, integrator="rk4-zoh").initial_state()
        ctrl.step(0.0, state)  # compile
        dt = sc.solver.dt
        calls = min(args.calls, sc.solver.n_steps)  # on the scenario's grid: sampled reference
        one = _per_call(ctrl, state, dt, calls, args.repeats)
        off = _per_call(ctrl, state, dt, calls, args.repeats, offset=dt / 3)
        batch = np.repeat(state.to_array()[None, :], args.batch, axis=0)
        many = _per_call(ctrl, batch, dt, max(args.calls // args.batch, 20), args.repeats)
        print(f"{name:11s} ({state.size} slots): step {one * 1e6:6.2f} us/call (one state; "
              f"{off * 1e6:6.2f} us off the grid, reference evaluated); "
              f"batch N={args.batch}: {many * 1e3:7.3f} ms/call = "
              f"{many / args.batch * 1e6:6.3f} us/state")


if __name__ == "__main__":
    main()
