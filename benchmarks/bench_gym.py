"""Environment-steps per second of the Gymnasium environments (issue 12, item 5).

``TwinLiftVectorEnv`` (one compiled call per step: on Numba's threads, ``parallel=True``, and on
the calling thread, from ``PARALLEL_MIN_ENVS`` environments on both) at N environments, with
random residual actions on the paper's scenario (reduced plant, Euler, h = 0.002 s), autoreset
included (the episodes are shortened to ``--duration`` so that resets happen during the run);
and the single ``TwinLiftEnv`` (``tl.Controller`` + ``tl.Plant.step`` from Python) for scale.
Each figure is the median of ``--repeats`` runs of ``--steps`` vector steps, after a warm-up
(Numba compiles on first use); actions are drawn before the clock starts::

    .venv/bin/python benchmarks/bench_gym.py [--envs 1024] [--steps 200] [--repeats 7]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import numba
import numpy as np

import twinlift as tl
from twinlift.gym import TwinLiftEnv, TwinLiftVectorEnv
from twinlift.gym.vector import PARALLEL_MIN_ENVS


def _vector_rate(n: int, sc, steps: int, repeats: int, parallel: bool) -> tuple[float, float]:
    """Median and best environment-steps per second of the vector env (N = n)."""
    envs = TwinLiftVectorEnv(n, sc, action="residual", parallel=parallel)
    envs.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (steps, n, 6))
    envs.step(actions[0])  # warm-up (compile / load from the cache)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for k in range(steps):
            envs.step(actions[k])
        rates.append(n * steps / (time.perf_counter() - t0))
    return statistics.median(rates), max(rates)


def _single_rate(sc, steps: int, repeats: int) -> float:
    env = TwinLiftEnv(sc, action="residual")
    env.reset(seed=0)
    zero = np.zeros(6)
    rates = []
    for _ in range(repeats):
        env.reset(seed=0)
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(zero)
        rates.append(steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, nargs="+", default=[1, 64, 1024])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--duration", type=float, default=0.2, help="episode length, s")
    args = ap.parse_args()
    warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
    sc = tl.Scenario.preset("paper").replace({"solver.duration": args.duration})
    print(f"numba threads: {numba.get_num_threads()}")
    for n in args.envs:
        for parallel in (False, True) if n >= PARALLEL_MIN_ENVS else (False,):
            median, best = _vector_rate(n, sc, args.steps, args.repeats, parallel)
            label = "threads" if parallel else "serial "
            print(f"TwinLiftVectorEnv N={n:5d} {label}: {median:10.3e} env-steps/s (median; "
                  f"best {best:.3e}), {1e6 * n / median:8.2f} us per vector step")
    single = _single_rate(sc, min(args.steps * 5, sc.solver.n_steps), args.repeats)
    print(f"TwinLiftEnv (single)            : {single:10.3e} env-steps/s "
          f"({1e6 / single:.1f} us/step)")


if __name__ == "__main__":
    main()
