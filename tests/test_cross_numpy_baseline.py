"""Cross-check of the compiled core against the plain-NumPy baseline (benchmarks/numpy_baseline.py).

The baseline is an independent, straightforward transcription of docs/equations.md sections 3, 4 and
8 (reduced plant, geometric controller, explicit Euler with the section-8 sanitation). Here both
run the paper scenario for 1 s (500 Euler steps), and every recorded series must agree.
"""

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

BENCHMARKS_DIR = Path(__file__).parents[1] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS_DIR))

import numpy_baseline  # noqa: E402

from _vectors import vectors_path  # noqa: E402

# The two implementations evaluate the same formulas in a different order of operations
# (compiled code, possible fused multiply-adds, another grouping of sums and products), so they
# differ by round-off: about 1e-16 relative per step. The closed loop is contracting, so
# round-off does not grow. A perturbation of the initial state by 1 ulp moves the 500-step series
# by at most ~2e-15 relative. 1e-10 leaves a wide margin and still catches any formula slip: the
# smallest of the pitfalls the conformance vectors list changes u_j by 5e-4.
RTOL = 1e-10
DURATION = 1.0  # s; 500 steps of h = 0.002 s

STATE_KEYS = ("x_r", "v_r", "q_r", "omega_r", "q_1", "omega_1", "q_2", "omega_2")
ERROR_KEYS = ("e_x", "e_v", "e_qr", "e_wr", "e_q1", "e_w1", "e_q2", "e_w2")


def assert_series_close(mine, reference, name: str) -> None:
    """Agreement to RTOL relative to the largest magnitude in the reference series.

    The scale is per series, not per element, because components that pass through zero have no
    meaningful elementwise relative error.
    """
    mine, reference = np.asarray(mine, dtype=float), np.asarray(reference, dtype=float)
    assert mine.shape == reference.shape, f"{name}: shape {mine.shape} != {reference.shape}"
    scale = float(np.max(np.abs(reference)))
    np.testing.assert_allclose(mine, reference, rtol=RTOL, atol=RTOL * scale, err_msg=name)


@pytest.fixture(scope="module")
def baseline():
    return numpy_baseline.run_paper_baseline(duration=DURATION)


@pytest.fixture(scope="module")
def twinlift_result():
    # imported here, not at module level, so that the vector test runs without the compiled core
    import twinlift as tl

    # the paper's printed initial data is off the manifold; projecting it is expected (section 8)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        return tl.simulate(tl.Scenario.preset("paper"), duration=DURATION)


def test_baseline_matches_conformance_vectors():
    worst = numpy_baseline.check_against_vectors(vectors_path())
    assert worst["tolerance_rule_passed"]
    assert worst["u"] < 1e-10
    assert worst["reduced_plant"] < 1e-10
    assert worst["controller"] < 1e-10
    assert worst["desired"] < 1e-12


def test_twinlift_run_completed(twinlift_result):
    assert twinlift_result.ok, twinlift_result.failure_message()


def test_time_grid_agrees(twinlift_result, baseline):
    assert_series_close(twinlift_result.t, baseline["t"], "t")


@pytest.mark.parametrize("key", STATE_KEYS)
def test_states_agree(twinlift_result, baseline, key):
    assert_series_close(twinlift_result.states[key], baseline[key], key)


def test_thrust_forces_agree(twinlift_result, baseline):
    assert_series_close(twinlift_result.inputs, baseline["u"], "u")  # (n+1, 2, 3) N


def test_tensions_agree(twinlift_result, baseline):
    assert_series_close(twinlift_result.tensions, baseline["T"], "T")  # (n+1, 2) N


@pytest.mark.parametrize("key", ERROR_KEYS)
def test_errors_agree(twinlift_result, baseline, key):
    assert_series_close(twinlift_result.errors[key], baseline["errors"][key], key)
