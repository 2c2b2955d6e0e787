"""Shared helpers for the closed-loop, reduced-model, integrator and paper tests.

Random draws come from seeded NumPy generators (one seed per parametrised case), so a failure
names the seed that reproduces it. The helpers work on the flat arrays of
:mod:`twinlift.layout`.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

import twinlift as tl
from twinlift import layout as L
from twinlift.control.geometric import control_terms
from twinlift.models.reduced import reduced_rhs
from twinlift.reference import sample_reference

E3 = np.array([0.0, 0.0, 1.0])


def pytest_configure(config):
    """With pytest-xdist workers, compile the suite's kernels once before they start
    (``tests/warmup.py``, two groups in two processes at once), so that no two workers compile
    the same kernel; ``TWINLIFT_NO_WARMUP=1`` skips it. Only the controller process does this."""
    workers = getattr(config.option, "numprocesses", None)
    if hasattr(config, "workerinput") or not workers or os.environ.get("TWINLIFT_NO_WARMUP"):
        return
    script = Path(__file__).with_name("warmup.py")
    started = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, str(script), group], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True)
             for group in ("full", "reduced")]
    failed = []
    for group, proc in zip(("full", "reduced"), procs, strict=True):
        _, err = proc.communicate()
        if proc.returncode != 0:
            failed.append(f"{group}: {err.strip().splitlines()[-1] if err.strip() else '?'}")
    note = f"; failed ({'; '.join(failed)}), the tests compile on demand" if failed else ""
    sys.stderr.write(f"warm-up: kernels compiled or loaded in {time.perf_counter() - started:.0f}"
                     f" s before the workers start{note}\n")


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def random_tangent(rng, q, size):
    """A random vector tangent to the unit sphere at ``q``, of norm ``size``."""
    w = rng.normal(size=3)
    w -= (w @ q) * q
    return size * unit(w)


def tilted_down(rng, max_angle):
    """A unit vector at a random angle in [0.1, 1]·max_angle from ``−e3`` (a cable direction)."""
    angle = rng.uniform(0.1, 1.0) * max_angle
    azimuth = rng.uniform(0.0, 2.0 * np.pi)
    return np.array([np.sin(angle) * np.cos(azimuth), np.sin(angle) * np.sin(azimuth),
                     -np.cos(angle)])


def random_params(rng):
    """(6,) parameters: free ``J_r`` (not any uniform-rod value) and ``L_r != L_c``."""
    p = np.empty(L.PARAM_SIZE)
    p[L.P_M_Q] = rng.uniform(0.4, 1.5)
    p[L.P_M_R] = rng.uniform(0.2, 1.5)
    p[L.P_L_R] = rng.uniform(0.4, 1.5)
    p[L.P_L_C] = p[L.P_L_R] * rng.choice([-1, 1]) * rng.uniform(0.2, 0.6) + p[L.P_L_R]
    p[L.P_J_R] = p[L.P_M_R] * p[L.P_L_R] ** 2 * rng.uniform(0.1, 1.5)
    p[L.P_G] = 9.81
    return p


def random_gains(rng):
    g = np.empty(L.GAIN_SIZE)
    g[L.G_K_X] = rng.uniform(2.0, 12.0)
    g[L.G_K_V] = rng.uniform(2.0, 8.0)
    g[L.G_K_QR] = rng.uniform(1.0, 6.0)
    g[L.G_K_WR] = rng.uniform(1.0, 5.0)
    g[L.G_K_Q1], g[L.G_K_Q2] = rng.uniform(10.0, 40.0, size=2)
    g[L.G_K_W1], g[L.G_K_W2] = rng.uniform(4.0, 15.0, size=2)
    return g


def random_reference(rng):
    """A two-term sum-of-sines ``x_d`` and a rotating, wobbling ``q̃_r(t)`` (never constant)."""
    position = tl.SinesPosition(
        amplitude=rng.uniform(-1.0, 1.0, size=(2, 3)).tolist(),
        angular_frequency=rng.uniform(0.2, 2.0, size=(2, 3)).tolist(),
        phase=rng.uniform(0.0, 2.0 * np.pi, size=(2, 3)).tolist(),
        offset=rng.normal(size=3).tolist())
    # the initial direction is at least 70° from the axis and the rotation rate stays above
    # 0.5 − 0.3·1.2 = 0.14 rad/s, so that |ω̃_r| > 0.13 rad/s at all times
    axis = unit(rng.normal(size=3))
    initial = random_tangent(rng, axis, 1.0) + rng.uniform(-0.3, 0.3) * axis
    attitude = tl.RotatingAttitude(
        axis=axis.tolist(), initial=initial.tolist(),
        angle=float(rng.uniform(0.0, 2.0 * np.pi)), rate=float(rng.uniform(0.5, 1.0)),
        wobble_amplitude=float(rng.uniform(0.1, 0.3)),
        wobble_frequency=float(rng.uniform(0.5, 1.2)),
        wobble_phase=float(rng.uniform(0.0, 2.0 * np.pi)))
    return tl.Reference(position=position, attitude=attitude)


CABLE_ANGLE = np.deg2rad(30.0)


def random_state(rng, max_cable_angle=CABLE_ANGLE, x_near=None, q_near=None):
    """A reduced state on the manifold with random velocities: cables within
    ``max_cable_angle`` of ``−e3``; ``x_r`` within ~0.5 m of ``x_near`` and ``q_r`` within 40° of
    ``q_near`` if given (else at most 45° from horizontal)."""
    x = np.empty(L.STATE_SIZE)
    centre = np.zeros(3) if x_near is None else np.asarray(x_near)
    x[L.X_R:L.X_R + 3] = centre + rng.normal(scale=0.3, size=3)
    x[L.V_R:L.V_R + 3] = rng.normal(scale=0.5, size=3)
    if q_near is None:
        azimuth = rng.uniform(0.0, 2.0 * np.pi)
        elevation = rng.uniform(-0.25, 0.25) * np.pi
        q_r = np.array([np.cos(elevation) * np.cos(azimuth),
                        np.cos(elevation) * np.sin(azimuth), np.sin(elevation)])
    else:
        q0 = unit(q_near)
        angle = rng.uniform(0.0, np.deg2rad(40.0))
        q_r = np.cos(angle) * q0 + np.sin(angle) * random_tangent(rng, q0, 1.0)
    x[L.Q_R:L.Q_R + 3] = q_r
    x[L.W_R:L.W_R + 3] = random_tangent(rng, q_r, rng.uniform(0.0, 1.0))
    for iq, iw in ((L.Q_1, L.W_1), (L.Q_2, L.W_2)):
        q = tilted_down(rng, max_cable_angle)
        x[iq:iq + 3] = q
        x[iw:iw + 3] = random_tangent(rng, q, rng.uniform(0.0, 1.5))
    return x


def near_hover_state(rng, spread):
    """A reduced state (24,) near hover: the rod along y, cables down, every slot perturbed by
    normal noise of scale ``spread``; unit q's, tangent ω's."""
    x = rng.normal(size=L.STATE_SIZE) * spread
    for iq, iw, q0 in ((L.Q_R, L.W_R, (0, 1, 0)), (L.Q_1, L.W_1, (0, 0, -1)),
                       (L.Q_2, L.W_2, (0, 0, -1))):
        q = np.array(q0, float) + rng.normal(size=3) * spread
        q /= np.linalg.norm(q)
        x[iq:iq + 3] = q
        x[iw:iw + 3] -= (x[iw:iw + 3] @ q) * q
    return x


def sample(reference, t):
    """``(xd, qd)``, each (5, 3), at one time ``t``."""
    xd, qd = sample_reference(reference, np.array([float(t)]))
    return xd[0], qd[0]


def controls(x, reference, t, params, gains, ff_mode=L.FF_EXACT):
    xd, qd = sample(reference, t)
    return control_terms(np.ascontiguousarray(x, dtype=float), xd, qd, params, gains, ff_mode)


def closed_loop_rhs(reference, params, gains, ff_mode=L.FF_EXACT):
    """``f(t, x)`` of the continuous closed loop: controller at ``(x, t)`` applied to the plant."""

    def f(t, x):
        x = np.ascontiguousarray(x, dtype=float)
        terms = controls(x, reference, t, params, gains, ff_mode)
        out = np.empty(L.STATE_SIZE)
        reduced_rhs(x, terms.C1.u, terms.C2.u, params, out)
        return out

    return f


def flow(f, x0, t0, t1, rtol=1e-13):
    """The closed-loop state at ``t1`` from ``x0`` at ``t0`` (DOP853; ``t1 < t0`` allowed)."""
    if t1 == t0:
        return np.array(x0, dtype=float)
    sol = solve_ivp(f, (t0, t1), x0, method="DOP853", rtol=rtol, atol=rtol * 1e-2)
    assert sol.success, sol.message
    return sol.y[:, -1]


def vector_error(a, b):
    return float(np.linalg.norm(np.asarray(a, dtype=float) - np.asarray(b, dtype=float)))


@functools.cache
def paper_run(preset="paper", **options):
    """A cached :func:`twinlift.simulate` of a preset (options as keyword overrides)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        return tl.simulate(tl.Scenario.preset(preset), **options)


# Numba compiles a kernel on its first call (seconds); hypothesis must not count that against a
# per-example deadline.
from hypothesis import settings as _hypothesis_settings  # noqa: E402

_hypothesis_settings.register_profile("twinlift", deadline=None)
_hypothesis_settings.load_profile("twinlift")


#: a sweep of the rod mass by ±20 % (the batch tests' per-sample variation)
ROD_MASS_SWEEP = {"params": {"m_r": {"distribution": "uniform", "low": -0.2, "high": 0.2,
                                     "relative": True}}}


def assert_batch_rows_equal_simulate(sc, samples: int, seed: int, **sweep):
    """``simulate_batch`` of ``sc`` with ``samples`` rows of :data:`ROD_MASS_SWEEP` and the
    further ``[sweep]`` tables ``sweep`` (seed ``seed``): each row's final |e_x| and largest
    |e_qr| equal ``simulate`` of that sample, and its replay scenario has no notes. Returns the
    table."""
    sc = sc.replace(sweep={"samples": samples, "seed": seed, **ROD_MASS_SWEEP, **sweep})
    table = tl.simulate_batch(sc, progress=False)
    for row in range(len(table)):
        one, notes = tl.batch.sample_scenario(sc, table, row)
        assert notes == []
        s = tl.simulate(one, progress=False).summary()
        assert table.iloc[row]["final.e_x"] == s["final"]["e_x"]
        assert table.iloc[row]["max.e_qr"] == s["max"]["e_qr"]
    return table


def hover_scenario(duration: float = 10.0) -> tl.Scenario:
    """The paper's system holding its rod on a setpoint from the reference itself (rk4-zoh,
    h = 2 ms: no Euler floor, so without noise every error norm is exactly zero)."""
    return tl.Scenario.preset("paper").replace({
        "reference": {"position": {"kind": "setpoint", "position": [0.0, 0.0, 0.0]},
                      "attitude": {"kind": "constant", "direction": [0.0, 1.0, 0.0]}},
        "initial": {"x_r": [0.0, 0.0, 0.0], "q_r": [0.0, 1.0, 0.0],
                    "q_1": [0.0, 0.0, -1.0], "q_2": [0.0, 0.0, -1.0]},
        "solver.integrator": "rk4-zoh", "solver.dt": 0.002, "solver.duration": duration})
