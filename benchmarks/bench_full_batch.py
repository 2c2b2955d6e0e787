"""Batches of the full model: scenario-steps per second of ``simulate_batch`` of ``paper-full``
(elastic cables + attitude layer, RK4) on 1 and 2 threads, against one ``simulate`` of the same
scenario, in the same run.

Run as ``.venv/bin/python benchmarks/bench_full_batch.py [--samples N] [--duration S]``. Each
timing is the best of ``--repeat`` runs after a warm-up (the Numba cache is filled first).
Nothing here is a test: speed is measured, never asserted.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings


def best(f, repeat: int) -> float:
    f()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    import twinlift as tl

    sc = tl.Scenario.preset("paper-full").replace({"solver.duration": args.duration})
    steps = sc.solver.n_steps
    sweep = {"samples": args.samples, "seed": 1, "params": {"m_r": {
        "distribution": "uniform", "low": -0.1, "high": 0.1, "relative": True}}}
    batch = sc.replace(sweep=sweep)
    single = best(lambda: tl.simulate(sc, progress=False), args.repeat)
    rates = {"simulate (1 run)": steps / single}
    for threads in (1, 2):
        t = best(lambda n=threads: tl.simulate_batch(batch, threads=n, progress=False),
                 args.repeat)
        rates[f"simulate_batch ({args.samples} runs, {threads} thread(s))"] = \
            args.samples * steps / t
    base = rates["simulate (1 run)"]
    for name, rate in rates.items():
        print(f"{name:40s} {rate:12.0f} steps/s   x{rate / base:5.2f}")
    print(json.dumps({k: round(v) for k, v in rates.items()}))


if __name__ == "__main__":
    main()
