"""What ``[vehicle]`` costs: steps per second with and without it, same run, same process.

Issue 13's target: the vehicle model costs at most 1.5x the steps per second of the same run
without it. Two pairs, each interleaved over ``--repeats`` rounds (CPU time of the calling
thread, median), after a warm-up run of each (Numba compiles on first use):

* ``paper-full`` (elastic cables, attitude layer), ``rk4-zoh``: the same 48-slot plant with and
  without the vehicle — the cost of the vehicle's path itself;
* ``paper`` (Euler): the ideal run uses the 24-slot reduced plant, a vehicle moves it to the
  48-slot full plant — the cost a user of the paper's setup sees.

Vehicle: thrust limit 15 N, tilt 0.6 rad, moments 0.1 N m, control at 100 Hz, 10 ms delay,
30 ms motor lag::

    .venv/bin/python benchmarks/bench_vehicle.py [--repeats 5] [--duration 10]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import twinlift as tl

VEHICLE = {"vehicle.thrust_max": 15.0, "vehicle.max_tilt": 0.6,
           "vehicle.moment_max": [0.1, 0.1, 0.1], "vehicle.control_rate": 100.0,
           "vehicle.delay": 0.01, "vehicle.motor_time_constant": 0.03}


def _cpu_seconds(sc: tl.Scenario) -> float:
    t0 = time.thread_time()
    r = tl.simulate(sc, progress=False)
    elapsed = time.thread_time() - t0
    assert r.status == "completed", r.failure_message()
    return elapsed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--duration", type=float, default=10.0)
    args = ap.parse_args()
    warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
    warnings.simplefilter("ignore", tl.StepSizeWarning)
    pairs = {
        "paper-full rk4-zoh": tl.Scenario.preset("paper-full").replace(
            {"solver.integrator": "rk4-zoh", "solver.duration": args.duration}),
        "paper euler": tl.Scenario.preset("paper").replace({"solver.duration": args.duration}),
    }
    for name, ideal in pairs.items():
        vehicle = ideal.replace(VEHICLE)
        steps = ideal.solver.n_steps
        _cpu_seconds(ideal), _cpu_seconds(vehicle)  # compile
        without, with_ = [], []
        for _ in range(args.repeats):
            without.append(_cpu_seconds(ideal))
            with_.append(_cpu_seconds(vehicle))
        a, b = statistics.median(without), statistics.median(with_)
        print(f"{name:20s} ideal {steps / a / 1e3:7.1f} k steps/s   vehicle {steps / b / 1e3:7.1f}"
              f" k steps/s   cost x{b / a:.2f}")


if __name__ == "__main__":
    main()
