"""The adaptive SciPy integrators on the elastic closed loop (stiff for small ε)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import twinlift as tl


@pytest.fixture(scope="module")
def elastic():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        sc = tl.Scenario.preset("paper-full").replace({"attitude.enabled": False,
                                                       "solver.duration": 1.0})
        reference = tl.simulate(sc, integrator="rk4", dt=2.5e-4)
    return sc, reference


@pytest.mark.parametrize("method", ["radau", "lsoda"])
def test_adaptive_matches_fine_rk4(method, elastic):
    sc, reference = elastic
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        res = tl.simulate(sc, integrator=method, dt=1e-3)
    assert res.ok and res.t.size == 1001
    np.testing.assert_array_equal(res.t, reference.t[::4])
    deviation = np.abs(res.state - reference.state[::4]).max()
    assert deviation < 1e-6, deviation
    np.testing.assert_allclose(res.tensions, reference.tensions[::4], rtol=0, atol=1e-3)


def test_radau_handles_very_stiff_cables(elastic):
    """ε = 0.002 (k ≈ 1e6 N/m): an explicit step would need dt ~ 1e-5 s."""
    sc, reduced_like = elastic
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        res = tl.simulate(sc.replace({"cable.eps": 0.002}), integrator="radau", dt=1e-3)
        reduced = tl.simulate(sc.replace({"model": "reduced"}), integrator="rk4", dt=1e-3)
    assert res.ok
    # close to the inelastic limit (E27: O(eps^2) in the rod position)
    assert np.abs(res.states["x_r"] - reduced.states["x_r"]).max() < 1e-3
    assert np.abs(res.cables[:, :, 0] - sc.params.L_c).max() < 1e-4  # stretch T/k is tiny


@pytest.mark.filterwarnings("ignore::twinlift.InitialStateProjectedWarning")
def test_adaptive_rejects_the_attitude_layer():
    sc = tl.Scenario.preset("paper-full")
    with pytest.raises(tl.ScenarioError, match="solver.integrator.*attitude layer"):
        tl.simulate(sc, integrator="radau", duration=0.1)
