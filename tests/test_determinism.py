"""Determinism of single runs: the same scenario gives bit-identical arrays in two runs, after
other runs, from its own archive, and in separate processes with NUMBA_NUM_THREADS = 1 and 2.

What may differ elsewhere (other machines, library versions) and by how much is in
``docs/reliability.md``; the last test measures the size quoted there.
"""

from __future__ import annotations

import os
import subprocess
import sys
import warnings

import h5py
import numpy as np
import pytest

import twinlift as tl

SERIES = ("t", "state", "inputs", "tensions", "error_array", "reference_array")
INTEGRATORS = ("euler", "rk4-zoh", "rk4")


def scenario() -> tl.Scenario:
    """A run that exercises every input: a rotating, wobbling reference direction, a sum of sines,
    and all four disturbance channels, two of them random (seeded)."""
    return tl.Scenario.preset("paper-physical").replace({
        "reference.position": {"kind": "sines", "amplitude": [[1.0, 0.5, 0.2], [0.1, 0.2, 0.0]],
                               "angular_frequency": [[0.7, 0.4, 1.1], [2.0, 1.5, 0.0]],
                               "phase": [[0.0, 1.0, 2.0], [0.5, 0.0, 0.0]]},
        "reference.attitude": {"kind": "rotating", "axis": [0.0, 0.0, 1.0],
                               "initial": [0.3, 1.0, 0.0], "rate": 0.3, "wobble_amplitude": 0.2,
                               "wobble_frequency": 0.8},
        "disturbance": {
            "rod_force": {"kind": "random", "bound": 0.5, "hold": 0.05, "seed": 11},
            "rod_torque": {"kind": "sinusoidal", "bound": 0.2, "frequency": 3.0},
            "cable_1": {"kind": "random", "bound": 0.3, "hold": 0.02, "seed": 12},
            "cable_2": {"kind": "constant", "bound": 0.1, "direction": [1.0, 1.0, 0.0]}},
        "solver.duration": 2.0}, name="determinism")


def run(sc: tl.Scenario, integrator: str) -> tl.Result:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        return tl.simulate(sc, integrator=integrator, progress=False)


def assert_identical(a, b) -> None:
    for name in SERIES:
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        assert x.shape == y.shape and x.tobytes() == y.tobytes(), name  # bits, not values


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_two_runs_are_bit_identical(integrator):
    sc = scenario()
    first = run(sc, integrator)
    run(tl.Scenario.preset("paper"), "rk4")  # unrelated work in between: no hidden state
    second = run(sc, integrator)
    assert_identical(first, second)
    assert first.events == second.events and first.status == second.status


def test_the_archived_scenario_reproduces_the_archive(tmp_path):
    original = run(scenario(), "rk4")
    back = tl.load_result(original.save(tmp_path / "run.h5"))
    assert_identical(run(back.scenario, "rk4"), original)


def test_two_archives_of_one_scenario_differ_only_in_their_creation_time(tmp_path):
    a = run(scenario(), "euler").save(tmp_path / "a.h5")
    b = run(scenario(), "euler").save(tmp_path / "b.h5")
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        attrs_a, attrs_b = dict(fa.attrs), dict(fb.attrs)
        attrs_a.pop("created"), attrs_b.pop("created")
        assert attrs_a.keys() == attrs_b.keys()
        assert all(np.array_equal(attrs_a[k], attrs_b[k]) for k in attrs_a)
        names = []
        fa.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset)
                      else None)
        for name in names:
            assert fa[name][()].tobytes() == fb[name][()].tobytes(), name


CHILD = r"""
import sys, warnings
import numpy as np
import numba
import twinlift as tl
warnings.simplefilter("ignore")
sc = tl.load_scenario(sys.argv[1])
arrays = {"threads": np.array(numba.config.NUMBA_NUM_THREADS)}
for integrator in ("euler", "rk4-zoh", "rk4"):
    res = tl.simulate(sc, integrator=integrator, progress=False)
    for name in ("t", "state", "inputs", "tensions", "error_array", "reference_array"):
        arrays[f"{integrator}/{name}"] = getattr(res, name)
np.savez(sys.argv[2], **arrays)
"""


def test_separate_processes_and_thread_counts_are_bit_identical(tmp_path):
    sc = scenario()
    path = sc.save(tmp_path / "s.toml")
    children = {}
    for threads in (1, 2):  # both at once: each is mostly start-up time
        env = {**os.environ, "NUMBA_NUM_THREADS": str(threads)}
        children[threads] = subprocess.Popen(
            [sys.executable, "-c", CHILD, str(path), str(tmp_path / f"threads{threads}.npz")],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    outputs = {}
    for threads, child in children.items():
        _, err = child.communicate(timeout=300)
        assert child.returncode == 0, err
        outputs[threads] = np.load(tmp_path / f"threads{threads}.npz")
        assert int(outputs[threads]["threads"]) == threads
    for integrator in INTEGRATORS:
        here = run(sc, integrator)
        for name in SERIES:
            key = f"{integrator}/{name}"
            one, two = outputs[1][key], outputs[2][key]
            mine = np.asarray(getattr(here, name))
            assert one.tobytes() == two.tobytes() == mine.tobytes(), key


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_round_off_stays_at_round_off_on_the_paper_run(integrator):
    """The size of cross-platform differences quoted in docs/reliability.md: a 1-ulp change of
    the initial state (what a different libm or SIMD width may cause in one operation) moves
    the converging paper run by at most ~1e-14 anywhere on [0, 20] s."""
    sc = tl.Scenario.preset("paper")
    x_r = list(sc.initial.x_r)
    x_r[0] = float(np.nextafter(x_r[0], np.inf))
    a, b = run(sc, integrator), run(sc.replace({"initial.x_r": x_r}), integrator)
    assert a.ok and b.ok
    assert 0.0 < np.abs(a.state - b.state).max() < 1e-13
    assert np.abs(a.error_array - b.error_array).max() < 1e-13


def test_random_disturbance_does_not_depend_on_the_horizon():
    channel = tl.Scenario.preset("paper").replace(
        {"disturbance.rod_force": {"kind": "random", "bound": 1.0, "hold": 0.1, "seed": 3}}
    ).disturbance.rod_force
    short = channel.sample(np.linspace(0.0, 1.0, 101))
    long = channel.sample(np.linspace(0.0, 2.0, 201))
    np.testing.assert_array_equal(short, long[:101])
