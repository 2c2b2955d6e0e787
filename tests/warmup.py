"""Compile the suite's kernels once, before the pytest workers start (``conftest.py``).

Two workers that need the same kernel both compile it: Numba's cache lock serialises the
writes, not the compiles, and a cold suite spent about 40 % of its compile time on such
duplicates. ``conftest.pytest_configure`` runs this script in two processes at once, one per
group (about the same compile time each), and the workers then load every kernel from the
on-disk cache. A failure here costs nothing but time: the tests compile what they need anyway.

Usage: ``python tests/warmup.py GROUP`` (``full`` or ``reduced``).
"""

from __future__ import annotations

import sys
import warnings

import numpy as np

SHORT = {"solver.duration": 0.02}
SWEEP = {"samples": 2, "params": {"m_r": {"distribution": "uniform", "low": -0.1, "high": 0.1,
                                          "relative": True}}}


def full() -> None:
    """The full plant: its loop (series and batch rows, parallel and serial), the adaptive
    path (its right-hand side and the replay through the full loop) and the Gymnasium vector
    environment's kernels (about the same compile time as :func:`reduced`)."""
    import gymnasium

    import twinlift as tl
    import twinlift.gym  # noqa: F401  (registers the environment)
    from twinlift.batch.inputs import BatchProblem, direct_arrays
    from twinlift.batch.run import run_arrays

    sc = tl.Scenario.preset("paper-full").replace(SHORT)
    tl.simulate(sc, progress=False)
    tl.simulate_batch(sc.replace({"sweep": SWEEP}), progress=False)
    problem = BatchProblem.from_scenario(sc)
    run_arrays(problem, direct_arrays(problem, np.tile(problem.x0, (2, 1)), None, None, None),
               parallel=False)
    tl.simulate(tl.Scenario.preset("paper").replace({**SHORT, "solver.integrator": "radau"}),
                progress=False)
    envs = gymnasium.make_vec("twinlift/TwinLift-v0", num_envs=2)
    envs.reset(seed=0)
    envs.step(np.zeros(envs.action_space.shape, dtype=envs.action_space.dtype))
    envs.close()


def reduced() -> None:
    """The reduced plant with and without a vehicle (series and rows), the lanes kernel, the
    controller kernel of ``tl.Controller`` (one for every plant) and the single Gymnasium
    environment's kernels (which run it)."""
    import gymnasium

    import twinlift as tl
    import twinlift.gym  # noqa: F401  (registers the environment)

    paper = tl.Scenario.preset("paper").replace(SHORT)
    tl.simulate(paper, progress=False)
    tl.simulate_batch(paper.replace({"sweep": SWEEP}), progress=False)  # the lanes kernel
    rk4 = paper.replace({"solver.integrator": "rk4", "sweep": SWEEP})
    tl.simulate_batch(rk4, progress=False)  # the reduced plant's rows
    vehicle = paper.replace({"vehicle.thrust_max": 40.0, "vehicle.control_rate": 250.0})
    tl.simulate(vehicle, progress=False)
    tl.simulate_batch(vehicle.replace({"sweep": SWEEP}), progress=False)
    full = tl.Scenario.preset("paper-full")
    tl.Controller.from_scenario(full).step(0.0, tl.Plant.from_scenario(full).initial_state())
    env = gymnasium.make("twinlift/TwinLift-v0")
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape, dtype=env.action_space.dtype))
    env.close()


GROUPS = {"full": full, "reduced": reduced}

if __name__ == "__main__":
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        GROUPS[sys.argv[1]]()
