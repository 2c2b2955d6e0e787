"""Benchmark: how long a first contact with the command line takes (wall time, subprocesses).

Run as ``.venv/bin/python benchmarks/bench_startup.py`` (part of ``make bench``).

Times, each as the median of ``--repeats`` runs of a fresh ``twinlift`` process:

* ``twinlift --version`` and ``twinlift --help`` (no heavy import to parse arguments);
* ``twinlift reproduce --out <new dir>`` with the Numba cache filled (one warm-up run first);
* the same with an empty Numba cache (``NUMBA_CACHE_DIR`` = a new empty directory per run), so
  the JIT compilation is included (``--cold-repeats`` runs, they take about half a minute each);
* ``twinlift view RUN.h5 --html replay.html --gif replay.gif`` of the 20-s ``paper-full`` run
  (the archive is made first with ``twinlift run --preset paper-full --no-figures``).

It prints a table of medians beside the targets, and the load average: the machine is shared,
so compare before/after numbers taken in the same conditions. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TWINLIFT = [sys.executable, "-m", "twinlift"]

#: what -> target wall time, s (docs/changelog.md "Speed")
TARGETS = {
    "twinlift --version": 0.3,
    "twinlift --help": 0.3,
    "twinlift reproduce, cached": 6.0,
    "twinlift reproduce, empty Numba cache": 30.0,
    "twinlift view paper-full --html --gif": 10.0,
}


def wall_time(argv: list[str], env: dict[str, str] | None = None) -> float:
    """Seconds of wall time of one run of ``argv`` (output discarded; a failure raises)."""
    start = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                   env={**os.environ, **(env or {})})
    return time.perf_counter() - start


def median_time(make_argv, repeats: int, make_env=None) -> tuple[float, list[float]]:
    """Median and all times of ``repeats`` runs; ``make_argv(i)`` / ``make_env(i)`` give run i."""
    times = [wall_time(make_argv(i), make_env(i) if make_env else None) for i in range(repeats)]
    return statistics.median(times), times


def measure(args: argparse.Namespace, work: Path) -> dict[str, tuple[float, list[float]]]:
    """All the timings (see the module docstring), in seconds."""
    out: dict[str, tuple[float, list[float]]] = {}
    n = args.repeats
    out["twinlift --version"] = median_time(lambda i: [*TWINLIFT, "--version"], n)
    out["twinlift --help"] = median_time(lambda i: [*TWINLIFT, "--help"], n)

    wall_time([*TWINLIFT, "reproduce", "--quiet", "--out", str(work / "warm")])  # fills the cache
    out["twinlift reproduce, cached"] = median_time(
        lambda i: [*TWINLIFT, "reproduce", "--quiet", "--out", str(work / f"cached{i}")], n)
    if args.cold_repeats > 0:
        out["twinlift reproduce, empty Numba cache"] = median_time(
            lambda i: [*TWINLIFT, "reproduce", "--quiet", "--out", str(work / f"cold{i}")],
            args.cold_repeats,
            lambda i: {"NUMBA_CACHE_DIR": tempfile.mkdtemp(prefix="numba-", dir=work)})

    run = work / "paper-full"
    wall_time([*TWINLIFT, "run", "--preset", "paper-full", "--no-figures", "--quiet",
               "--out", str(run)])
    archive = str(run / "run.h5")
    out["twinlift view paper-full --html --gif"] = median_time(
        lambda i: [*TWINLIFT, "view", archive, "--html", str(work / f"replay{i}.html"),
                   "--gif", str(work / f"replay{i}.gif")], n)
    return out


def table(numbers: dict[str, tuple[float, list[float]]]) -> str:
    """The results as a text table: median, target, met or not, all runs."""
    rows = [f"{'what':40s} {'median':>8s} {'target':>8s}  met  runs (s)"]
    for what, (median, times) in numbers.items():
        target = TARGETS[what]
        met = "yes" if median <= target else "NO"
        runs = ", ".join(f"{x:.2f}" for x in times)
        rows.append(f"{what:40s} {median:7.2f}s {target:7.1f}s  {met:3s}  {runs}")
    return "\n".join(rows)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs per timing (median)")
    parser.add_argument("--cold-repeats", type=int, default=3,
                        help="runs with an empty Numba cache (0 skips them)")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="twinlift-startup-") as tmp:
        load_before = os.getloadavg()[0]
        numbers = measure(args, Path(tmp))
        load_after = os.getloadavg()[0]
    print(table(numbers))
    print(f"load average (1 min) {load_before:.2f} before, {load_after:.2f} after, on "
          f"{os.cpu_count()} cores: above the core count, the numbers are inflated")
    return 0


if __name__ == "__main__":
    sys.exit(main())
