"""The loop driver: chunking, interruption, disturbances, safety events, overrides."""

from __future__ import annotations

import importlib
import warnings

import numpy as np
import pytest

import twinlift as tl
from twinlift.disturbances import CHANNELS, Disturbance, DisturbanceChannel
from twinlift.engine import driver
from twinlift.events import STATUS_COMPLETED, STATUS_INTERRUPTED
from twinlift.models.reduced import accelerations, disturbance_terms, solve_tensions_disturbed

sim = importlib.import_module("twinlift.simulate")  # the package re-exports the function


@pytest.fixture(autouse=True)
def _quiet_projection():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        yield


def _short(**changes):
    return tl.Scenario.preset("paper").replace({"solver.duration": 0.6, **changes})


@pytest.mark.parametrize("integrator", ["euler", "rk4-zoh", "rk4"])
def test_chunked_run_is_bit_identical(integrator, monkeypatch):
    whole = tl.simulate(_short(), integrator=integrator)
    monkeypatch.setattr(driver, "CHUNK", 7)
    pieces = tl.simulate(_short(), integrator=integrator)
    for name in ("state", "inputs", "tensions", "error_array"):
        np.testing.assert_array_equal(getattr(pieces, name), getattr(whole, name))


def test_keyboard_interrupt_keeps_the_samples_computed():
    calls = []

    def run_chunk(k0, k1):
        calls.append((k0, k1))
        if len(calls) == 3:
            raise KeyboardInterrupt
        return k1, STATUS_COMPLETED

    n, status = driver.run_in_chunks(run_chunk, 3 * driver.CHUNK + 5, progress=False, label="x")
    assert status == STATUS_INTERRUPTED and n == 2 * driver.CHUNK


def test_interrupted_simulation_returns_partial_result(monkeypatch):
    from twinlift.engine import series

    real = series.run_loop
    calls = {"n": 0}

    def interrupt_on_second_chunk(*args):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(driver, "CHUNK", 50)
    monkeypatch.setattr(series, "run_loop", interrupt_on_second_chunk)
    res = tl.simulate(_short())
    assert res.status == "interrupted" and not res.ok and res.t.size == 50
    assert np.isfinite(res.state).all()


def test_min_separation_event_stops_the_run():
    res = tl.simulate(_short(**{"solver.min_separation": 10.0}))
    assert res.status == "stopped" and res.t.size == 1 and res.events[-1].step == 0
    assert res.events[-1].kind == "quadrotors_too_close" and res.events[-1].value < 10.0


def test_divergence_event_keeps_samples_before_it():
    res = tl.simulate(_short(**{"solver.divergence_limit": 2.0}))
    first_bad = np.nonzero(res.error_array.max(axis=1) > 2.0)[0]
    assert res.status == "stopped" and res.events[-1].kind == "diverged"
    assert first_bad.size == 1 and first_bad[0] == res.t.size - 1  # recorded, then stopped


# --------------------------------------------------------------------------- disturbances


@pytest.mark.parametrize("kind", ["constant", "sinusoidal", "random"])
def test_disturbance_channels_respect_their_bound(kind):
    channel = DisturbanceChannel(kind=kind, bound=0.7, direction=(1.0, 2.0, 2.0), frequency=3.0,
                                 hold=0.05, seed=4)
    t = np.linspace(0.0, 3.0, 3001)
    values = channel.sample(t)
    norms = np.linalg.norm(values, axis=1)
    assert norms.max() <= 0.7 * (1 + 1e-15) and norms.max() > 0.3
    if kind == "random":  # piecewise constant over hold intervals, reproducible by seed
        np.testing.assert_array_equal(values, channel.sample(t))
        assert len(np.unique(values[:, 0])) == pytest.approx(3.0 / 0.05, abs=2)
        other = channel.model_copy(update={"seed": 5}).sample(t)
        assert not np.array_equal(values, other)


def test_disturbed_tensions_satisfy_the_implicit_formula():
    """T_j = m_Q q_j·a_j + m_Q L_c|ω_j|² − q_j·u_j with the disturbed rod accelerations."""
    rng = np.random.default_rng(3)
    p = tl.Scenario.preset("paper-physical").params.to_array()
    for _ in range(20):
        x = np.empty(24)
        x[0:6] = rng.normal(size=6)
        for iq, iw in ((6, 9), (12, 15), (18, 21)):
            q = rng.normal(size=3)
            q /= np.linalg.norm(q)
            if iq != 6:
                q = -np.abs(q) * np.array([0.3, 0.3, 1.0])
                q /= np.linalg.norm(q)
            w = rng.normal(size=3)
            x[iq:iq + 3], x[iw:iw + 3] = q, w - (w @ q) * q
        dist = rng.normal(size=(4, 3))
        u1, u2 = tuple(rng.normal(size=3) + [0, 0, 10]), tuple(rng.normal(size=3) + [0, 0, 10])
        force, torque, _, _ = disturbance_terms(x, dist)
        assert abs(np.dot(torque, x[6:9])) < 1e-15
        T1, T2 = solve_tensions_disturbed(x, u1, u2, p, force, torque)
        _, _, _, a1, a2, _, _ = accelerations(x, u1, u2, T1, T2, p, force, torque)
        m_Q, L_c = p[0], p[3]
        for T, a, iq, iw, u in ((T1, a1, 12, 15, u1), (T2, a2, 18, 21, u2)):
            q, w = x[iq:iq + 3], x[iw:iw + 3]
            implicit = m_Q * q @ np.array(a) + m_Q * L_c * w @ w - q @ np.array(u)
            assert T == pytest.approx(implicit, rel=1e-12, abs=1e-12)


def test_disturbance_moves_the_closed_loop_and_is_tangent():
    channels = {c: DisturbanceChannel(kind="constant", bound=0.3, direction=(0.0, 1.0, 1.0))
                for c in CHANNELS}
    disturbed = tl.simulate(_short().replace({"disturbance": Disturbance(**channels)}))
    clean = tl.simulate(_short())
    assert np.abs(disturbed.state - clean.state).max() > 1e-4
    for iq, iw in ((6, 9), (12, 15), (18, 21)):
        tangency = np.einsum("ij,ij->i", disturbed.state[:, iq:iq + 3],
                             disturbed.state[:, iw:iw + 3])
        assert np.abs(tangency).max() < 1e-13
