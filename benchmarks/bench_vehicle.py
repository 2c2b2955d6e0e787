"""What ``[vehicle]`` and ``[sensors]`` cost: steps per second with and without them, same run,
same process.

Issue 13's target: the vehicle model costs at most 1.5x the steps per second of the same run
without it. Two pairs, each interleaved over ``--repeats`` rounds (CPU time of the calling
thread, median), after a warm-up run of each (Numba compiles on first use):

* ``paper-full`` (elastic cables, attitude layer), ``rk4-zoh``: the same 48-slot plant with and
  without the vehicle — the cost of the vehicle's path itself;
* ``paper`` (Euler): the 24-slot reduced plant; with a vehicle it runs its own compiled loop
  (``reduced_vehicle_evaluate``) — the cost a user of the paper's setup sees.

Vehicle: thrust limit 15 N, tilt 0.6 rad, moments 0.1 N m, control at 100 Hz, 10 ms delay,
30 ms motor lag; "vehicle+sensors" adds noise and bias on every measured channel (the law then
runs twice per control instant: once on the true state for the recorded errors); "+estimator"
adds the Kalman filter of ``[estimator]``::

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
SENSORS = {"sensors": {name: {"noise": 1e-3, "bias": 1e-3} for name in (
    "position", "velocity", "rod_direction", "rod_rate", "cable_direction", "cable_rate",
    "attitude", "body_rate")}}
ESTIMATOR = {"estimator": {"kind": "kalman"}}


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
        variants = {"vehicle": ideal.replace(VEHICLE),
                    "vehicle+sensors": ideal.replace(VEHICLE).replace(SENSORS),
                    "+estimator": ideal.replace(VEHICLE).replace(SENSORS).replace(ESTIMATOR)}
        steps = ideal.solver.n_steps
        for sc in (ideal, *variants.values()):
            _cpu_seconds(sc)  # compile
        times = {key: [] for key in ("ideal", *variants)}
        for _ in range(args.repeats):
            times["ideal"].append(_cpu_seconds(ideal))
            for key, sc in variants.items():
                times[key].append(_cpu_seconds(sc))
        a = statistics.median(times["ideal"])
        line = f"{name:20s} ideal {steps / a / 1e3:7.1f} k steps/s"
        for key in variants:
            b = statistics.median(times[key])
            line += f"   {key} {steps / b / 1e3:7.1f} k steps/s (cost x{b / a:.2f})"
        print(line)


if __name__ == "__main__":
    main()
