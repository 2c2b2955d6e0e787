"""Steps per second of ``simulate(engine="mujoco")`` next to the native engine, paper-full.

For each integrator (``rk4-zoh``: one ``mj_step`` per sample with the command held; ``rk4``:
the controller also re-evaluated at the three inner RK4 stages from MuJoCo's control
callback), times one run of ``--duration`` seconds of the preset on each engine after a
warm-up run (Numba compiles on first use), repeated ``--repeats`` times, and prints the medians;
also the bare ``mj_step`` of the same model (no controller, no recording) for scale. Times are
CPU time of this process (both engines run on one thread), which a shared machine disturbs less
than wall time::

    .venv/bin/python benchmarks/bench_mujoco.py [--duration 5] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import twinlift as tl
from twinlift.mujoco import MujocoSystem


def _steps_per_second(sc, engine: str, repeats: int) -> float:
    """Median recorded samples per second of ``simulate(sc, engine=engine)``."""
    tl.simulate(sc.replace({"solver.duration": 0.05}), engine=engine)  # warm-up
    runs = []
    for _ in range(repeats):
        t0 = time.process_time()
        res = tl.simulate(sc, engine=engine, progress=False)
        runs.append(res.t.size / (time.process_time() - t0))
    return statistics.median(runs)


def _bare_mj_step(sc, repeats: int) -> float:
    """Median ``mj_step`` calls per second of the scenario's model (inputs held at zero)."""
    system = MujocoSystem(sc)
    system.set_state(tl.Plant.from_scenario(sc, integrator="rk4-zoh").initial_state()
                     .to_array())
    n = min(sc.solver.n_steps, 20000)
    runs = []
    for _ in range(repeats):
        t0 = time.process_time()
        for k in range(n):
            system.step(k * sc.solver.dt)
        runs.append(n / (time.process_time() - t0))
    return statistics.median(runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
    base = tl.Scenario.preset("paper-full").replace({"solver.duration": args.duration})
    for integrator in ("rk4-zoh", "rk4"):
        sc = base.replace({"solver.integrator": integrator})
        native = _steps_per_second(sc, "native", args.repeats)
        mj = _steps_per_second(sc, "mujoco", args.repeats)
        print(f"paper-full {integrator:7s}: native {native:9.0f} steps/s, mujoco {mj:7.0f} "
              f"steps/s ({native / mj:5.1f}x slower)")
    print(f"bare mj_step of the paper-full model: {_bare_mj_step(base, args.repeats):7.0f} "
          "steps/s (MuJoCo's RK4, no controller, no recording)")


if __name__ == "__main__":
    main()
