"""Old commit against the working tree: the hot paths, interleaved, median ratios.

Run as ``.venv/bin/python benchmarks/bench_ab.py [--base REV] [--rounds N]``. The base revision
(default ``HEAD~1``) is checked out into a temporary git worktree with its own Numba cache;
each round runs one fresh process per version, alternating, and each process reports the best
of several timings of:

* ``simulate(paper)`` (10,000 Euler steps), with ``rk4``, and ``paper-full`` for 5 s;
* ``simulate_batch`` of 2,048 paper variants for 2 s (the structure-of-arrays Euler kernel), on
  all cores and on one thread (on a shared 2-core VM the two-thread time varies by ±30 % between
  processes; the one-thread time is the kernel's).

It prints, per path, the median over rounds of each version's best time and the median of the
per-round ratios ``base / new`` (≥ 1: the new code is not slower). Interleaving spreads the
drift of a shared, noisy machine over both versions; on this 2-core VM the same code varies by
up to ±30 % between processes, so use at least 7 rounds and read the ratios, not the times.
Nothing here is a test: speed is measured, never asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: the probe: run by each version's interpreter with that version's src/ first on sys.path
PROBE = r"""
import json, time, warnings
warnings.simplefilter("ignore")
import twinlift as tl

def best(f, n):
    f()
    out = []
    for _ in range(n):
        t0 = time.perf_counter(); f(); out.append(time.perf_counter() - t0)
    return min(out)

paper = tl.Scenario.preset("paper")
full = tl.Scenario.preset("paper-full")
sweep = {"samples": 2048, "seed": 1, "params": {"m_r": {
    "distribution": "uniform", "low": -0.2, "high": 0.2, "relative": True, "target": "both"}}}
batch = paper.replace({"solver.duration": 2.0, "sweep": sweep, "params.J_r": (2.0 / 3.0) * 0.5})
print(json.dumps({
    "simulate paper (euler)": best(lambda: tl.simulate(paper, progress=False), 15),
    "simulate paper (rk4)": best(lambda: tl.simulate(paper, integrator="rk4", progress=False), 8),
    "simulate paper-full (5 s)": best(lambda: tl.simulate(full, duration=5.0, progress=False), 5),
    "simulate_batch 2048 x 1000": best(lambda: tl.simulate_batch(batch, 2048, progress=False), 3),
    "simulate_batch, 1 thread": best(
        lambda: tl.simulate_batch(batch, 2048, progress=False, threads=1), 3),
}))
"""


def _probe(src: Path, cache: Path) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(src), "NUMBA_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True,
                         check=True, timeout=1800)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="HEAD~1", help="git revision to compare against")
    parser.add_argument("--new", default=None,
                        help="git revision to measure (default: the working tree); a revision "
                             "gets its own worktree, so edits during the run do not leak in")
    parser.add_argument("--rounds", type=int, default=7, help="interleaved rounds (>= 3)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="twinlift-ab-") as tmp:
        tmp = Path(tmp)
        base = tmp / "base"
        trees = [base]
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(base), args.base],
                       cwd=REPO, check=True)
        new_src = REPO / "src"
        if args.new is not None:
            new = tmp / "new"
            trees.append(new)
            subprocess.run(["git", "worktree", "add", "--detach", "-q", str(new), args.new],
                           cwd=REPO, check=True)
            new_src = new / "src"
        try:
            versions = {"base": (base / "src", tmp / "cache-base"),
                        "new": (new_src, tmp / "cache-new")}
            for src, cache in versions.values():  # compile once, outside the timed rounds
                cache.mkdir()
                _probe(src, cache)
            rounds: dict[str, list[dict]] = {name: [] for name in versions}
            for _ in range(max(3, args.rounds)):
                for name, (src, cache) in versions.items():
                    rounds[name].append(_probe(src, cache))
        finally:
            for tree in trees:
                subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=REPO,
                               check=False)
    against = "the working tree" if args.new is None else args.new
    print(f"base {args.base} against {against}, {max(3, args.rounds)} interleaved rounds "
          f"(load average {os.getloadavg()[0]:.2f})")
    print(f"{'path':30s} {'base':>10s} {'new':>10s} {'ratio base/new':>15s}")
    for path in rounds["base"][0]:
        b = [r[path] for r in rounds["base"]]
        n = [r[path] for r in rounds["new"]]
        ratio = statistics.median(x / y for x, y in zip(b, n, strict=True))
        print(f"{path:30s} {statistics.median(b) * 1e3:8.2f} ms {statistics.median(n) * 1e3:8.2f} "
              f"ms {ratio:15.3f}")


if __name__ == "__main__":
    main()
