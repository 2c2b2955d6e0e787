"""Benchmark: twinlift's compiled simulate() against the plain-NumPy baseline.

Run as ``.venv/bin/python benchmarks/bench_simulate.py`` (``make bench``).

Times, for the paper scenario (10,000 explicit-Euler steps, h = 0.002 s, T = 20 s):

* ``tl.simulate(sc)`` after one warm-up call, best of ``--repeats`` (>= 20) runs, and the
  median of ``--median-of`` (7) runs of it and of the same scenario cut to 5 s, in alternation:
  the speed-up over the baseline is the ratio of medians, and a 20-s run should cost about 4x
  a 5-s run (the per-step cost does not grow with the run);
* ``tl.simulate(sc, integrator="rk4")`` and ``integrator="rk4-zoh"``, the same way;
* the NumPy baseline (benchmarks/numpy_baseline.py), median of ``--baseline-repeats`` (1-7)
  runs;
* a cold ``twinlift reproduce --out <tmpdir>`` subprocess (wall time), unless ``--quick``:
  once with the Numba on-disk cache as it is, once with an empty cache (``NUMBA_CACHE_DIR``
  pointed to a new directory, so the JIT compilation is included).

It prints a table, the speed-up baseline / twinlift, and how far the two Euler runs' errors
deviate. With ``--json FILE`` the numbers are also written to FILE.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

BENCHMARKS_DIR = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCHMARKS_DIR))

import numpy_baseline  # noqa: E402

ERROR_KEYS = numpy_baseline.ERROR_KEYS
STATE_KEYS = numpy_baseline.STATE_KEYS


def best_time(func: Callable[[], object], repeats: int) -> tuple[float, object]:
    """Smallest wall time [s] of ``repeats`` calls (time.perf_counter), and the last result."""
    best, result = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        result = func()
        best = min(best, time.perf_counter() - start)
    return best, result


def median_time(func: Callable[[], object], repeats: int) -> tuple[float, object]:
    """Median wall time [s] of ``repeats`` calls, and the last result."""
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = func()
        times.append(time.perf_counter() - start)
    return float(np.median(times)), result


def time_first_call(func: Callable[[], object]) -> tuple[float, object]:
    """Wall time [s] of a single call (the warm-up: JIT compilation or cache load included)."""
    return best_time(func, 1)


def twinlift_executable() -> str:
    """The ``twinlift`` console script beside the running interpreter (the venv), else on PATH."""
    beside = Path(sys.executable).parent / "twinlift"
    if beside.exists():
        return str(beside)
    found = shutil.which("twinlift")
    if found is None:
        raise FileNotFoundError("no 'twinlift' executable beside the interpreter or on PATH")
    return found


def time_reproduce(empty_numba_cache: bool) -> float:
    """Wall time [s] of ``twinlift reproduce --out <fresh tmpdir>`` in a new process."""
    env = dict(os.environ)
    with tempfile.TemporaryDirectory(prefix="twinlift-bench-") as tmp:
        if empty_numba_cache:
            env["NUMBA_CACHE_DIR"] = str(Path(tmp) / "numba-cache")
        command = [twinlift_executable(), "reproduce", "--out", str(Path(tmp) / "out")]
        start = time.perf_counter()
        subprocess.run(command, check=True, env=env, stdout=subprocess.DEVNULL)
        return time.perf_counter() - start


def final_error_deviation(result, baseline: dict) -> float:
    """max_k |e_k(T)| difference [SI units of each error] between twinlift and the baseline."""
    return max(abs(float(result.errors[key][-1]) - float(baseline["errors"][key][-1]))
               for key in ERROR_KEYS)


def state_deviation(result, baseline: dict) -> float:
    """Largest relative deviation of the state series: max over keys of max|a-b| / max|b|."""
    worst = 0.0
    for key in STATE_KEYS:
        reference = baseline[key]
        diff = np.max(np.abs(np.asarray(result.states[key]) - reference))
        worst = max(worst, float(diff / np.max(np.abs(reference))))
    return worst


def print_table(rows: list[tuple[str, str]]) -> None:
    width = max(len(label) for label, _ in rows)
    rule = "-" * (width + 18)
    print(rule)
    for label, value in rows:
        print(f"{label:<{width}}  {value:>15}")
    print(rule)


def simulate_rows(numbers: dict, args: argparse.Namespace, n_steps: int) -> list[tuple[str, str]]:
    """Table rows for the simulate() and baseline timings and the agreement of the two runs."""
    return [
        ("paper run, explicit Euler steps", f"{n_steps:d}"),
        ("twinlift Euler, first call [s]", f"{numbers['twinlift_euler_first_call_s']:.4f}"),
        (f"twinlift Euler, best of {args.repeats} [ms]",
         f"{1e3 * numbers['twinlift_euler_s']:.3f}"),
        (f"twinlift rk4, best of {args.repeats} [ms]", f"{1e3 * numbers['twinlift_rk4_s']:.3f}"),
        (f"twinlift rk4-zoh, best of {args.repeats} [ms]",
         f"{1e3 * numbers['twinlift_rk4-zoh_s']:.3f}"),
        (f"twinlift Euler, median of {args.median_of} [ms]",
         f"{1e3 * numbers['twinlift_euler_median_s']:.3f}"),
        (f"twinlift Euler, 5-s run, median of {args.median_of} [ms]",
         f"{1e3 * numbers['twinlift_euler_5s_median_s']:.3f}"),
        ("cost of a 20-s run / a 5-s run", f"{numbers['cost_ratio_20s_over_5s']:.2f}"),
        (f"NumPy baseline, median of {args.baseline_repeats} [s]",
         f"{numbers['numpy_baseline_s']:.3f}"),
        ("speed-up baseline / twinlift Euler (medians)",
         f"{numbers['speedup_baseline_over_twinlift']:.0f}x"),
        ("max |final error| deviation", f"{numbers['max_final_error_deviation']:.2e}"),
        ("max relative state deviation", f"{numbers['max_relative_state_deviation']:.2e}"),
    ]


def full_model_rows(numbers: dict, tl) -> list[tuple[str, str]]:
    """Steps per second of the elastic and full models, and the perturbation study's wall time."""
    full = tl.Scenario.preset("paper-full")
    variants = {
        "elastic, rk4 (paper-full without attitude)": full.replace({"attitude.enabled": False}),
        "reduced + attitude layer, rk4": full.replace({"model": "reduced"}),
        "paper-full (elastic + attitude), rk4": full,
    }
    rows = []
    for label, scenario in variants.items():
        tl.simulate(scenario, duration=0.1)  # warm-up: compile this combination
        seconds, result = best_time(lambda sc=scenario: tl.simulate(sc), 3)
        rate = (result.t.size - 1) / seconds
        key = label.split(",")[0].replace(" ", "_")
        numbers[f"steps_per_s_{key}"] = rate
        rows.append((f"{label} [steps/s]", f"{rate:,.0f}"))
    from twinlift.analysis.perturbation import run_perturbation_study

    started = time.perf_counter()
    study = run_perturbation_study([0.1, 0.05, 0.025, 0.0125], kbar=4.0, cbar=None,
                                   start="static")
    numbers["perturbation_study_s"] = time.perf_counter() - started
    rows.append(("perturbation study, 4 eps, T = 20 s [s]",
                 f"{numbers['perturbation_study_s']:.1f}"))
    rows.append(("  fitted slope, rod position", f"{study['slope_position']:.2f}"))
    return rows


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the 'twinlift reproduce' timing")
    parser.add_argument("--repeats", type=int, default=20,
                        help="repeats of each twinlift timing (best is kept; default 20)")
    parser.add_argument("--median-of", type=int, default=7,
                        help="runs of each median timing (default 7)")
    parser.add_argument("--baseline-repeats", type=int, default=3, choices=range(1, 8),
                        metavar="{1..7}",
                        help="runs of the NumPy baseline, median kept (about 16 s each; "
                             "default 3)")
    parser.add_argument("--json", metavar="FILE", type=Path, help="also write the numbers to FILE")
    args = parser.parse_args(argv)
    if args.repeats < 20:
        parser.error("--repeats must be at least 20")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    import twinlift as tl

    # the paper's printed initial data is projected onto the manifold (section 8): expected
    warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
    scenario = tl.Scenario.preset("paper")
    numbers: dict[str, float] = {}

    numbers["twinlift_euler_first_call_s"], _ = time_first_call(lambda: tl.simulate(scenario))
    numbers["twinlift_euler_s"], result = best_time(lambda: tl.simulate(scenario), args.repeats)
    n_steps = len(result.t) - 1
    for integrator in ("rk4", "rk4-zoh"):
        run = functools.partial(tl.simulate, scenario, integrator=integrator)
        run()  # warm-up (compilation of this integrator's kernel)
        numbers[f"twinlift_{integrator}_s"], _ = best_time(run, args.repeats)

    short = scenario.replace({"solver.duration": 5.0})
    tl.simulate(short)  # warm-up: the same kernel, another length
    # medians, in alternation, so that a change of load hits both lengths alike
    long_runs, short_runs = [], []
    for _ in range(args.median_of):
        long_runs.append(median_time(lambda: tl.simulate(scenario), 1)[0])
        short_runs.append(median_time(lambda: tl.simulate(short), 1)[0])
    numbers["twinlift_euler_median_s"] = float(np.median(long_runs))
    numbers["twinlift_euler_5s_median_s"] = float(np.median(short_runs))
    numbers["cost_ratio_20s_over_5s"] = (numbers["twinlift_euler_median_s"]
                                         / numbers["twinlift_euler_5s_median_s"])
    numbers["numpy_baseline_s"], baseline = median_time(numpy_baseline.run_paper_baseline,
                                                        args.baseline_repeats)
    numbers["speedup_baseline_over_twinlift"] = (numbers["numpy_baseline_s"]
                                                 / numbers["twinlift_euler_median_s"])
    numbers["max_final_error_deviation"] = final_error_deviation(result, baseline)
    numbers["max_relative_state_deviation"] = state_deviation(result, baseline)

    print_table(simulate_rows(numbers, args, n_steps))
    print_table(full_model_rows(numbers, tl))

    status = 0
    if not args.quick:
        reproduce_rows = []
        for key, label, empty_cache in (
            ("reproduce_cold_process_s", "twinlift reproduce, new process [s]", False),
            ("reproduce_empty_numba_cache_s", "twinlift reproduce, empty Numba cache [s]", True),
        ):
            try:
                numbers[key] = time_reproduce(empty_numba_cache=empty_cache)
                reproduce_rows.append((label, f"{numbers[key]:.2f}"))
            except (subprocess.CalledProcessError, FileNotFoundError) as failure:
                reproduce_rows.append((label, "FAILED"))
                print(f"{label}: {failure}", file=sys.stderr)
                status = 1
        print_table(reproduce_rows)

    if args.json is not None:
        record = {"n_steps": n_steps, "repeats": args.repeats,
                  "baseline_repeats": args.baseline_repeats, **numbers}
        args.json.write_text(json.dumps(record, indent=2) + "\n")
        print(f"wrote {args.json}")
    return status


if __name__ == "__main__":
    sys.exit(main())
