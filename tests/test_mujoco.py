"""MuJoCo as an external engine (issue 12, item 4; ``docs/mujoco.md``).

The MJCF of ``twinlift.mujoco.model_xml`` is twinlift's elastic plant: the same accelerations
at random states (bilateral and tension-only cables, point-mass and SO(3) quadrotors), the
same trajectories in open loop (<= 1e-10 m over 5 s at h = 1e-4), the same closed loop of
``paper-full`` (rod within 1e-6 m over 20 s, rk4-zoh and stage-wise rk4), the same slack
intervals of a tension-only drop, the same events; bad input is a one-line ScenarioError.
Skipped only when ``mujoco`` cannot be imported.
"""

from __future__ import annotations

import sys
import warnings

import numpy as np
import pytest

import twinlift as tl
from twinlift.layout import (
    E_Q_R,
    E_V_Q1,
    E_V_Q2,
    E_V_R,
    E_W_R,
    E_X_Q1,
    E_X_Q2,
    E_X_R,
    F_R_1,
)

mujoco = pytest.importorskip("mujoco", reason="the optional extra twinlift[mujoco] is missing")

from twinlift.models.elastic import cable_quantities  # noqa: E402
from twinlift.mujoco import MujocoSystem, model_xml  # noqa: E402
from twinlift.mujoco.model import ROD_AXIAL_FRACTION, matrix_from_quat  # noqa: E402

PAPER_FULL = tl.Scenario.preset("paper-full")
POSITIONS = [E_X_Q1, E_X_Q2, E_X_R]  # the three bodies' position slots
HOVER = (0.755 + 0.25) * 9.81  # N: thrust that carries a quadrotor and half the rod


def _scenario(attitude: bool, k: float | None = None, c: float = 2.0, **changes):
    """paper-full with or without the attitude layer; ``k`` (N/m), ``c`` (N s/m) if given."""
    cable = {} if k is None else {"cable.stiffness": k, "cable.damping": c}
    return PAPER_FULL.replace({"attitude.enabled": attitude, **cable, **changes})


def _quiet(f, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        return f(*args, **kwargs)


def _plant(sc):
    """tl.Plant of ``sc`` (rk4-zoh: Plant.step holds the command; rhs is the same)."""
    return _quiet(tl.Plant.from_scenario, sc, integrator="rk4-zoh")


def _random_state(rng, sc) -> np.ndarray:
    """A random full state (48,) on the manifold: cables 0.9–1.1 L_c long (some compressed)."""
    X = _plant(sc).initial_state().to_array().copy()
    X[:24] += rng.normal(scale=0.05, size=24)
    X[E_V_Q1:E_V_Q1 + 3] = rng.normal(size=3)
    X[E_V_Q2:E_V_Q2 + 3] = rng.normal(size=3)
    q = X[E_Q_R:E_Q_R + 3] / np.linalg.norm(X[E_Q_R:E_Q_R + 3])
    X[E_Q_R:E_Q_R + 3] = q
    w = rng.normal(size=3)
    X[E_W_R:E_W_R + 3] = w - (w @ q) * q
    if sc.attitude.enabled:
        for j in range(2):
            base = F_R_1 + 12 * j
            quat = rng.normal(size=4)
            X[base:base + 9] = matrix_from_quat(quat).ravel()
            X[base + 9:base + 12] = rng.normal(size=3)
    else:
        X[F_R_1:] = 0.0
    return X


class _Inputs:
    """A command-like object: ``u`` (2, 3), ``f`` (2,), ``M`` (2, 3)."""

    def __init__(self, u=None, f=None, M=None):
        self.u = np.zeros((2, 3)) if u is None else np.asarray(u, dtype=float)
        self.f = np.zeros(2) if f is None else np.asarray(f, dtype=float)
        self.M = np.zeros((2, 3)) if M is None else np.asarray(M, dtype=float)


def _prescribed(t: float, attitude: bool) -> _Inputs:
    """Simple time-varying inputs near hover (held over each step)."""
    if attitude:
        return _Inputs(f=[HOVER * (1 + 0.05 * np.sin(2 * t)), HOVER * (1 - 0.03 * np.cos(3 * t))],
                       M=[[0.01 * np.sin(t), 0.02, -0.01], [0.0, -0.01 * np.cos(2 * t), 0.015]])
    return _Inputs(u=[[0.3 * np.sin(t), 0.2, HOVER * (1 + 0.05 * np.sin(2 * t))],
                      [-0.2, 0.1 * np.cos(3 * t), HOVER]])


# ---------------------------------------------------------------------------------------------
# the model
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("attitude", [False, True], ids=["point-mass", "SO3"])
@pytest.mark.parametrize("tension_only", [False, True], ids=["bilateral", "tension-only"])
def test_model_holds_the_scenario(attitude, tension_only):
    """Masses, inertias (rod axial 1e-6 J_r, J_Q), tendons, gravity, step, RK4, no contacts."""
    sc = _scenario(attitude, **{"cable.tension_only": tension_only})
    m = mujoco.MjModel.from_xml_string(model_xml(sc))
    p = sc.params
    k, c = sc.cable.stiffness_and_damping(p.m_Q)
    body = {name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
            for name in ("quad1", "quad2", "rod")}
    assert m.body_mass[body["rod"]] == p.m_r and m.body_mass[body["quad1"]] == p.m_Q
    J_r = p.m_r * p.L_r ** 2 / 3.0
    np.testing.assert_allclose(np.sort(m.body_inertia[body["rod"]]),
                               [ROD_AXIAL_FRACTION * J_r, J_r, J_r], rtol=1e-15)
    if attitude:  # the full inertia from MuJoCo's principal axes and moments
        R = matrix_from_quat(m.body_iquat[body["quad1"]])
        J = R @ np.diag(m.body_inertia[body["quad1"]]) @ R.T
        np.testing.assert_allclose(J, np.array(p.J_Q), atol=1e-15)
    assert m.nv == (18 if attitude else 12) and m.nu == (8 if attitude else 6) + 2 * tension_only
    np.testing.assert_array_equal(m.opt.gravity, [0.0, 0.0, -p.g])
    assert m.opt.timestep == sc.solver.dt
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert not m.geom_contype.any() and not m.geom_conaffinity.any()
    assert not m.dof_damping.any() and not m.dof_armature.any()
    if tension_only:  # no tendon spring: the clamped actuator is the cable
        assert not m.tendon_stiffness.any() and not m.tendon_damping.any()
    else:
        np.testing.assert_array_equal(m.tendon_stiffness, [k, k])
        np.testing.assert_array_equal(m.tendon_damping, [c, c])
        np.testing.assert_array_equal(m.tendon_lengthspring[:, 0], [p.L_c, p.L_c])


@pytest.mark.parametrize("attitude", [False, True], ids=["point-mass", "SO3"])
def test_state_round_trip_and_geometry(attitude):
    """X -> (qpos, qvel) -> X is the identity; MuJoCo's sites, tendon lengths and rates, body
    attitudes and world angular velocities are twinlift's (the body-frame ω of free joints)."""
    sc = _scenario(attitude)
    system = MujocoSystem(sc)
    rng = np.random.default_rng(3)
    for _ in range(5):
        X = _random_state(rng, sc)
        qpos, qvel = system.map.to_mujoco(X)
        np.testing.assert_allclose(system.map.from_mujoco(qpos, qvel), X, atol=2e-15)
        system.set_state(X)
        system.forward(0.0)
        d = system.data
        params = sc.params.to_array()
        for j in (1, 2):
            l_j, l_dot_j, _, _ = cable_quantities(X, j, params)
            np.testing.assert_allclose(system.cables()[j - 1], [l_j, l_dot_j], atol=1e-14)
            end = X[E_X_R:E_X_R + 3] + (2 * j - 3) * sc.params.L_r * X[E_Q_R:E_Q_R + 3]
            site = mujoco.mj_name2id(system.model, mujoco.mjtObj.mjOBJ_SITE, f"rod_end{j}")
            np.testing.assert_allclose(d.site_xpos[site], end, atol=1e-15)
        rod = mujoco.mj_name2id(system.model, mujoco.mjtObj.mjOBJ_BODY, "rod")
        velocity = np.zeros(6)
        mujoco.mj_objectVelocity(system.model, d, mujoco.mjtObj.mjOBJ_BODY, rod, velocity, 0)
        np.testing.assert_allclose(velocity[:3], X[E_W_R:E_W_R + 3], atol=1e-15)  # world ω_r
        if attitude:
            for j in range(2):
                base = F_R_1 + 12 * j
                R = X[base:base + 9].reshape(3, 3)
                np.testing.assert_allclose(d.xmat[1 + j].reshape(3, 3), R, atol=1e-15)
                mujoco.mj_objectVelocity(system.model, d, mujoco.mjtObj.mjOBJ_BODY, 1 + j,
                                         velocity, 0)
                np.testing.assert_allclose(velocity[:3], R @ X[base + 9:base + 12], atol=1e-14)


@pytest.mark.parametrize("attitude", [False, True], ids=["point-mass", "SO3"])
@pytest.mark.parametrize("tension_only", [False, True], ids=["bilateral", "tension-only"])
def test_accelerations_equal_the_plant_rhs(attitude, tension_only):
    """mj_forward's qacc is twinlift's plant_rhs at random states and inputs, slack cables
    included, and MuJoCo applies twinlift's tensions (tension-only: max(0, ·), never a push)."""
    sc = _scenario(attitude, k=2000.0, c=5.0, **{"cable.tension_only": tension_only})
    system = MujocoSystem(sc)
    plant = _plant(sc)
    k, c = sc.cable.stiffness_and_damping(sc.params.m_Q)
    rng = np.random.default_rng(7)
    slack = 0
    for _ in range(20):
        X = _random_state(rng, sc)
        inputs = _Inputs(u=rng.normal(scale=5.0, size=(2, 3)), f=rng.uniform(5.0, 15.0, 2),
                         M=rng.normal(scale=0.1, size=(2, 3)))
        dX = plant.rhs(0.0, X, inputs)
        system.set_state(X)
        system.set_inputs(**({"f": inputs.f, "M": inputs.M} if attitude else {"u": inputs.u}))
        system.forward(0.0)
        T = system.tensions()
        raw = k * (system.cables()[:, 0] - sc.params.L_c) + c * system.cables()[:, 1]
        np.testing.assert_allclose(T, np.maximum(raw, 0.0) if tension_only else raw,
                                   rtol=1e-12, atol=1e-9)
        slack += int((raw < 0.0).sum())
        qacc = system.data.qacc
        m = system.map
        scale = 1e-12 * max(1.0, np.abs(dX).max())
        for j, iv in enumerate((E_V_Q1, E_V_Q2)):
            np.testing.assert_allclose(qacc[m.quad_v[j]:m.quad_v[j] + 3], dX[iv:iv + 3],
                                       atol=scale)
            if attitude:
                base = F_R_1 + 12 * j + 9
                np.testing.assert_allclose(qacc[m.quad_v[j] + 3:m.quad_v[j] + 6],
                                           dX[base:base + 3], atol=scale)
        np.testing.assert_allclose(qacc[m.rod_v:m.rod_v + 3], dX[E_V_R:E_V_R + 3], atol=scale)
        R_rod = system.data.xmat[mujoco.mj_name2id(system.model, mujoco.mjtObj.mjOBJ_BODY,
                                                   "rod")].reshape(3, 3)
        w_dot = R_rod @ qacc[m.rod_v + 3:m.rod_v + 6]
        q_r = X[E_Q_R:E_Q_R + 3]
        # about the rod's own axis the inertia is 1e-6 J_r: round-off torques (1e-16 relative)
        # give an axial spin-up of ~1e-10 |ω̇_r| that moves no point of the axis
        assert abs(w_dot @ q_r) < 1e-8 * max(1.0, np.linalg.norm(w_dot))
        np.testing.assert_allclose(w_dot - (w_dot @ q_r) * q_r, dX[E_W_R:E_W_R + 3], atol=scale)
    assert slack >= 5  # compressed cables were exercised


# ---------------------------------------------------------------------------------------------
# open loop: prescribed inputs, MuJoCo's RK4 against twinlift's Plant.step (rk4-zoh)
# ---------------------------------------------------------------------------------------------


def _open_loop_gap(attitude: bool, k: float, duration: float, h: float = 1e-4) -> float:
    """Largest |position difference| (m) of the three bodies, checked every 10 steps."""
    sc = _scenario(attitude, k=k, **{"solver.integrator": "rk4-zoh", "solver.dt": h,
                                     "solver.duration": duration})
    plant = _quiet(tl.Plant.from_scenario, sc)
    system = MujocoSystem(sc)
    X = plant.initial_state().to_array().copy()
    system.set_state(X)
    gap = 0.0
    got = np.zeros(48)
    for i in range(sc.solver.n_steps):
        t = i * h
        inputs = _prescribed(t, attitude)
        system.set_inputs(**({"f": inputs.f, "M": inputs.M} if attitude else {"u": inputs.u}))
        system.step(t)
        X = plant.step(X, inputs, h, t).to_array()
        if i % 10 == 9:
            system.state(got)
            gap = max(gap, max(np.abs(got[s:s + 3] - X[s:s + 3]).max() for s in POSITIONS))
    assert np.abs(X[E_X_R:E_X_R + 3] - plant.initial_state().x_r).max() > 0.1  # it moved
    return gap


@pytest.mark.parametrize(("attitude", "k", "duration"), [
    (True, 2000.0, 5.0), (True, 200.0, 1.0), (False, 2000.0, 1.0), (False, 200.0, 1.0),
], ids=["SO3-k2000-5s", "SO3-k200-1s", "point-mass-k2000-1s", "point-mass-k200-1s"])
def test_open_loop_positions_agree(attitude, k, duration):
    """Measured over 5 s: 7.1e-14 (point mass, k = 2000) to 7.0e-13 m (SO(3), k = 2000);
    the bound is 1e-10 m."""
    assert _open_loop_gap(attitude, k, duration) <= 1e-10


# ---------------------------------------------------------------------------------------------
# closed loop: twinlift's controller on MuJoCo's plant
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module", params=["rk4-zoh", "rk4"])
def paper_full_pair(request):
    """(native, mujoco, native with the other integrator) Results of paper-full over 20 s."""
    sc = PAPER_FULL.replace({"solver.integrator": request.param})
    other = "rk4" if request.param == "rk4-zoh" else "rk4-zoh"
    return (_quiet(tl.simulate, sc), _quiet(tl.simulate, sc, engine="mujoco"),
            _quiet(tl.simulate, sc, integrator=other))


def test_closed_loop_paper_full_rod_within_1e_6(paper_full_pair):
    """Measured: rod 2.2e-9 m (rk4) and 1.1e-9 m (rk4-zoh) at most over 20 s; the two
    integrators' native runs differ by 1.5e-3 m, so the stage semantics are what is matched."""
    native, mj, other = paper_full_pair
    assert native.ok and mj.ok and mj.status == "completed"
    assert np.array_equal(native.t, mj.t) and native.events == mj.events == ()
    assert np.abs(mj.states["x_r"] - native.states["x_r"]).max() <= 1e-6
    assert np.abs(mj.states["x_r"] - other.states["x_r"]).max() > 1e-4
    assert native.errors["e_x"][-1] < 0.05  # both track the reference
    assert mj.errors["e_x"][-1] < 0.05


def test_closed_loop_result_has_the_native_series(paper_full_pair):
    """Same series, shapes and units; each close to the native one."""
    native, mj, _ = paper_full_pair
    tolerance = {"state": 1e-6, "inputs": 1e-5, "tensions": 1e-3, "error_array": 1e-6,
                 "reference_array": 0.0, "plant_state": 1e-6, "applied_forces": 1e-5,
                 "cables": 1e-6, "attitudes": 1e-6, "body_rates": 1e-3, "attitude_errors": 1e-4,
                 "applied_moments": 1e-4}
    for name in tl.Result.SERIES + tl.Result.OPTIONAL_SERIES:
        a, b = getattr(native, name), getattr(mj, name)
        assert (a is None) == (b is None), name
        if a is not None:
            assert a.shape == b.shape, name
            assert np.abs(a - b).max() <= tolerance.get(name, 0.0), name
    assert mj.summary()["status"] == "completed"


def test_tension_only_cables_go_slack_at_the_same_steps():
    """A drop that slackens both cables: the same slack/taut events (step and cable) and zero
    tensions at the same samples as the native plant.

    0.65 s: slack at 0, taut at 0.3025 s, slack at 0.361 s, taut at 0.615 s. Later the
    quadrotors pull down harder than gravity and the hanging rod is an inverted pendulum:
    the native run stays exactly symmetric (its round-off is), while MuJoCo's 1e-16 asymmetry
    grows ~1e6-fold in 0.1 s (|e_ω1| 3e-10 at 0.65 s, O(1) at 0.73 s; measured)."""
    sc = PAPER_FULL.replace({
        "attitude.enabled": False, "initial": {"x_r": (0.0, 0.0, 0.0), "q_r": (0.0, 1.0, 0.0),
                                               "q_1": (0.0, 0.0, -1.0), "q_2": (0.0, 0.0, -1.0),
                                               "v_r": (0.0, 0.0, 0.0), "omega_r": (0, 0, 0)},
        "reference.position": {"kind": "setpoint", "position": (0.0, 0.0, -5.0)},
        "reference.attitude": {"kind": "constant", "direction": (0.0, 1.0, 0.0)},
        "cable.tension_only": True, "cable.start": "unstretched", "solver.integrator": "rk4",
        "solver.dt": 5e-4, "solver.duration": 0.65})
    native, mj = _quiet(tl.simulate, sc), _quiet(tl.simulate, sc, engine="mujoco")
    changes = [(e.kind, e.step, e.index) for e in native.events]
    assert [(e.kind, e.step, e.index) for e in mj.events] == changes
    assert sum(kind == "cable_slack" for kind, _, _ in changes) >= 4  # slack, taut, slack again
    assert any(kind == "cable_slack" and step > 0 for kind, step, _ in changes)
    np.testing.assert_array_equal(mj.tensions == 0.0, native.tensions == 0.0)
    assert mj.tensions.min() == 0.0
    assert np.abs(mj.states["x_r"] - native.states["x_r"]).max() < 1e-6


@pytest.mark.parametrize("integrator", ["rk4", "rk4-zoh"])
def test_disturbances_are_applied_per_stage(integrator):
    """Constant and sinusoidal §6 disturbances on every channel: MuJoCo's xfrc_applied written
    at each RK4 stage gives the native closed loop (and differs from the undisturbed one)."""
    channel = {"kind": "sinusoidal", "bound": 0.5, "direction": (0.3, -1.0, 0.2),
               "frequency": 3.0}
    sc = PAPER_FULL.replace({"solver.duration": 1.0, "solver.integrator": integrator,
                             "disturbance": {
        "rod_force": {"kind": "constant", "bound": 1.0, "direction": (1.0, 0.5, -0.3)},
        "rod_torque": channel, "cable_1": channel, "cable_2": {**channel, "phase": 1.0}}})
    native, mj = _quiet(tl.simulate, sc), _quiet(tl.simulate, sc, engine="mujoco")
    calm = _quiet(tl.simulate, sc.replace({"disturbance": {}}), engine="mujoco")
    assert np.abs(mj.plant_state - native.plant_state).max() < 1e-7
    assert np.abs(mj.plant_state - calm.plant_state).max() > 1e-3


def test_a_fatal_event_stops_the_run_and_keeps_the_samples():
    """A 40 N upward push on the rod: pushing cables (negative-tension events) at 2 ms, then
    |e_v| beyond divergence_limit = 3.2 at 47 ms in both engines, the 48 samples kept."""
    sc = PAPER_FULL.replace({"solver.duration": 0.2, "solver.divergence_limit": 3.2,
                             "disturbance": {"rod_force": {"kind": "constant", "bound": 40.0,
                                                           "direction": (0.0, 0.0, 1.0)}}})
    native, mj = _quiet(tl.simulate, sc), _quiet(tl.simulate, sc, engine="mujoco")
    assert native.status == mj.status == "stopped"
    kinds = [(e.kind, e.step, e.index) for e in mj.events]
    assert kinds == [(e.kind, e.step, e.index) for e in native.events]
    assert ("tension_negative", 2, 1) in kinds and kinds[-1] == ("diverged", 47, 1)
    assert mj.t.size == native.t.size == 48 and mj.events[-1].fatal
    assert np.abs(mj.states["x_r"] - native.states["x_r"]).max() < 1e-8
    with pytest.raises(RuntimeError, match="diverged"):
        _quiet(tl.simulate, sc, engine="mujoco", raise_on_failure=True)


def test_a_fatal_controller_event_stops_before_recording():
    """min_cable_force above |μ̃_1| = 4.73 N: cable_force_singular at step 0, no sample."""
    sc = PAPER_FULL.replace({"solver.duration": 0.1, "controller.min_cable_force": 1e3})
    native, mj = _quiet(tl.simulate, sc), _quiet(tl.simulate, sc, engine="mujoco")
    assert mj.status == native.status == "stopped" and mj.t.size == native.t.size == 0
    assert mj.events == native.events and mj.events[0].kind == "cable_force_singular"


@pytest.mark.parametrize("kind", ["decoupled", "lqr"])
def test_the_baseline_controllers_fly_mujoco_too(kind):
    """[controller] kind: the same Controller object, the same run (measured 4e-10, 2e-9 m)."""
    sc = PAPER_FULL.replace({"solver.duration": 1.0, "controller.kind": kind})
    native, mj = _quiet(tl.simulate, sc), _quiet(tl.simulate, sc, engine="mujoco")
    assert native.ok and mj.ok
    assert np.abs(mj.states["x_r"] - native.states["x_r"]).max() < 1e-7
    assert [e.kind for e in mj.events] == [e.kind for e in native.events]


# ---------------------------------------------------------------------------------------------
# what MuJoCo's model cannot run: one-line errors
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("changes", "kwargs", "field", "allowed"), [
    ({"model": "reduced", "attitude.enabled": False}, {}, "model", "'elastic'"),
    ({"solver.integrator": "euler"}, {}, "solver.integrator", "'rk4-zoh', 'rk4'"),
    ({"solver.integrator": "radau", "attitude.enabled": False}, {}, "solver.integrator",
     "'rk4-zoh', 'rk4'"),
    ({}, {"engine": "bullet"}, "engine", "'native', 'mujoco'"),
], ids=["reduced", "euler", "radau", "unknown-engine"])
def test_refused_with_a_one_line_error(changes, kwargs, field, allowed):
    sc = PAPER_FULL.replace(changes)
    with pytest.raises(tl.ScenarioError) as info:
        _quiet(tl.simulate, sc, **{"engine": "mujoco", **kwargs})
    assert info.value.field == field
    message = str(info.value)
    assert "\n" not in message and message.startswith(field) and allowed in message
    if field == "model":  # the MJCF writer refuses it too
        with pytest.raises(tl.ScenarioError, match="^model = 'reduced'"):
            model_xml(sc)


def test_without_mujoco_the_error_says_how_to_install(monkeypatch, capsys, tmp_path):
    """``import mujoco`` failing: one line naming pip install 'twinlift[mujoco]'; CLI exit 2."""
    from twinlift.cli import main

    monkeypatch.setitem(sys.modules, "mujoco", None)  # makes `import mujoco` raise ImportError
    with pytest.raises(ImportError, match=r"pip install 'twinlift\[mujoco\]'") as info:
        _quiet(tl.simulate, PAPER_FULL, engine="mujoco")
    assert isinstance(info.value, tl.ScenarioError) and "\n" not in str(info.value)
    code = main(["run", "--preset", "paper-full", "--engine", "mujoco", "--out",
                 str(tmp_path / "out"), "--no-figures", "--quiet"])
    assert code == 2
    assert "pip install 'twinlift[mujoco]'" in capsys.readouterr().err


def test_cli_runs_on_mujoco(tmp_path, capsys):
    from twinlift.cli import main

    out = tmp_path / "run"
    code = main(["run", "--preset", "paper-full", "--engine", "mujoco", "--duration", "0.05",
                 "--out", str(out), "--no-figures", "--quiet"])
    assert code == 0 and (out / "run.h5").exists()
    assert "|e_x|" in capsys.readouterr().out
    loaded = tl.load_result(out / "run.h5")
    assert loaded.t.size == 51 and loaded.attitudes is not None


@pytest.mark.parametrize("attitude", [True, False])
def test_a_vehicle_with_sensors_and_a_filter_flies_mujoco_as_the_native_loop(attitude):
    """``paper-realistic`` (thrust limit, 20 ms lag, 250 Hz control, 5 ms delay, noise, Kalman
    filter; with and without the attitude layer): MuJoCo runs the native vehicle path on its
    own states, so the series match the native run's as the ideal vehicle's do.

    Measured over 1 s: rod 2.5e-9 m (attitude layer) and 7.9e-11 m (point mass) apart, applied
    forces 8.7e-8 N; the limit flags are the same at every sample."""
    sc = tl.Scenario.preset("paper-realistic").replace({"solver.duration": 1.0,
                                                        "attitude.enabled": attitude})
    native = _quiet(tl.simulate, sc)
    mj = _quiet(tl.simulate, sc, engine="mujoco")
    assert native.ok and mj.ok
    assert np.abs(mj.states["x_r"] - native.states["x_r"]).max() <= 1e-8
    np.testing.assert_allclose(mj.applied_forces, native.applied_forces, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(mj.limits, native.limits)
    assert mj.limited_fraction()["thrust"][0] > 0.0  # the limit is met, on both engines
    assert mj.events == native.events and any(e.kind == "limit_active" for e in mj.events)
    # the noise reaches the law: without [sensors] the run is another one
    exact = _quiet(tl.simulate, sc.replace({"sensors": {}, "estimator": {}}), engine="mujoco")
    assert np.abs(exact.states["x_r"] - mj.states["x_r"]).max() > 1e-5
