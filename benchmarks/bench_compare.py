"""Wall time of ``twinlift compare``'s study: four scenarios x four controllers, 256 samples each.

Run: ``.venv/bin/python benchmarks/bench_compare.py [--repeat N] [--duration T]``. The first
repetition includes Numba compilation of anything not yet in the on-disk cache; the median of
the later ones is the figure to report (target: < 60 s on the 2-core development VM).

Every registered ``[controller] kind`` runs (``twinlift.layout.CONTROLLER_KINDS``: geometric,
decoupled, lqr, cooperative). Measured: median 26.1 s warm, 77 s for the first run (session 18,
quiet machine).
"""

from __future__ import annotations

import argparse
import statistics
import time

from twinlift.analysis.compare import DEFAULT_CONTROLLERS, run_comparison, study_scenarios


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--samples", type=int, default=256)
    parser.add_argument("--duration", type=float, default=20.0, help="s, every scenario")
    args = parser.parse_args()
    scenarios = study_scenarios(args.duration)
    times = []
    for i in range(args.repeat):
        start = time.perf_counter()
        run_comparison(scenarios, DEFAULT_CONTROLLERS, samples=args.samples, seed=0)
        times.append(time.perf_counter() - start)
        print(f"run {i + 1}: {times[-1]:.1f} s", flush=True)
    later = times[1:] or times
    print(f"{len(scenarios)} scenarios x {len(DEFAULT_CONTROLLERS)} controllers x "
          f"{args.samples} samples, {args.duration:g} s each: "
          f"median {statistics.median(later):.1f} s"
          f" (of {len(later)} warm runs; first {times[0]:.1f} s)")


if __name__ == "__main__":
    main()
