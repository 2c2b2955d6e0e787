"""Plain-NumPy reference transcription of the paper's closed loop (benchmark baseline).

This module is an independent, deliberately straightforward transcription of
``docs/equations.md``:

* the reduced (inelastic) plant of section 3 (2x2 tension solve ``A T = b``, then accelerations);
* the geometric controller of section 4, computed in the order D0, L0, L1, L2, C, with the exact
  feed-forward ``omega_tilde_j`` and ``omega_tilde_j'``, the corrected sign of (mutildeq) (erratum
  E13) and ``q_tilde_j = -mu_tilde_j / |mu_tilde_j|`` (erratum E14);
* explicit Euler with the control held over the step; after every step the unit vectors are
  renormalised and the angular velocities projected onto their tangent planes (section 8).

It uses ordinary NumPy arrays and a per-step Python loop: it is the "plain NumPy straight
implementation" that the compiled ``twinlift`` core is benchmarked and cross-checked against.
Clarity is preferred over speed throughout; there is no Numba here.

Units are SI (m, s, kg, N, rad). ``e3 = (0, 0, 1)`` points up, gravity is ``-g e3``, and the
cable index ``j`` is 1 or 2 with sign ``s_j = (-1)^j`` (section 0). In code the cables are held in
two-element lists indexed 0 and 1 (cable 1 and cable 2).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

E3 = np.array([0.0, 0.0, 1.0])
CABLE_SIGNS = (-1.0, +1.0)  # s_1 = -1, s_2 = +1 (section 0)


# --------------------------------------------------------------------------------------------
# Parameters, gains, state (section 1, section 4)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Parameters:
    """Physical parameters (section 1).

    m_Q: quadrotor mass [kg]; m_r: rod mass [kg]; L_r: rod HALF length [m];
    L_c: cable length [m]; J_r: rod transverse inertia about its centre [kg m^2];
    g: gravitational acceleration [m/s^2].
    """

    m_Q: float
    m_r: float
    L_r: float
    L_c: float
    J_r: float
    g: float

    @property
    def j_r(self) -> float:
        """Reduced rod-attitude coefficient ``j_r = J_r / L_r`` [kg m] (section 1)."""
        return self.J_r / self.L_r


@dataclass(frozen=True)
class Gains:
    """Controller gains (section 4). Cable gains are per cable: ``k_q[j-1]``, ``k_w[j-1]``.

    k_x [1/s^2], k_v [1/s], k_qr [1/s^2], k_wr [1/s], k_q [1/s^2], k_w [1/s].
    """

    k_x: float
    k_v: float
    k_qr: float
    k_wr: float
    k_q: tuple[float, float]
    k_w: tuple[float, float]


@dataclass(frozen=True)
class State:
    """Reduced-model state X (section 3); every vector has shape (3,).

    x_r [m], v_r [m/s], q_r (unit), omega_r [rad/s] (tangent to q_r),
    q = [q_1, q_2] (unit cable directions, quadrotor -> rod endpoint),
    omega = [omega_1, omega_2] [rad/s] (tangent to q_j).
    """

    x_r: np.ndarray
    v_r: np.ndarray
    q_r: np.ndarray
    omega_r: np.ndarray
    q: list[np.ndarray]
    omega: list[np.ndarray]


@dataclass(frozen=True)
class Desired:
    """Desired curves at one instant (section 4).

    x_d[k] is the k-th time derivative of the desired rod position, k = 0..4 [m/s^k];
    q_r_d[k] is the k-th time derivative of the desired (unit) rod direction, k = 0..4 [1/s^k].
    """

    x_d: list[np.ndarray]
    q_r_d: list[np.ndarray]


def paper_parameters(J_r: float | None = None) -> Parameters:
    """Scenario parameters of section 8; ``J_r=None`` gives the paper's ``(2/3) m_r L_r^2``."""
    m_r, L_r = 0.5, 1.0
    if J_r is None:
        J_r = (2.0 / 3.0) * m_r * L_r**2
    return Parameters(m_Q=0.755, m_r=m_r, L_r=L_r, L_c=1.0, J_r=J_r, g=9.81)


def paper_gains() -> Gains:
    """Scenario gains of section 8 (equal for both cables)."""
    return Gains(k_x=9.0, k_v=6.0, k_qr=2.0, k_wr=2.0 * math.sqrt(2.0), k_q=(36.0, 36.0),
                 k_w=(12.0, 12.0))


def paper_desired(t: float) -> Desired:
    """Desired curves of section 8 at time ``t`` [s], with analytic derivatives up to the 4th.

    x_d(t) = (1.2 sin(a t), 4.2 cos(b t), -0.5) with a = 0.4 pi, b = 0.2 pi; q_r_d = (0, 1, 0).
    """
    a, b = 0.4 * math.pi, 0.2 * math.pi
    sin_at, cos_at = math.sin(a * t), math.cos(a * t)
    sin_bt, cos_bt = math.sin(b * t), math.cos(b * t)
    # successive derivatives: sin -> (sin, cos, -sin, -cos, sin), cos -> (cos, -sin, -cos, sin, cos)
    sin_cycle = (sin_at, cos_at, -sin_at, -cos_at, sin_at)
    cos_cycle = (cos_bt, -sin_bt, -cos_bt, sin_bt, cos_bt)
    x_d = [np.array([1.2 * a**k * sin_cycle[k], 4.2 * b**k * cos_cycle[k], -0.5 if k == 0 else 0.0])
           for k in range(5)]
    q_r_d = [np.array([0.0, 1.0, 0.0])] + [np.zeros(3) for _ in range(4)]
    return Desired(x_d=x_d, q_r_d=q_r_d)


def onto_sphere(q: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Renormalise ``q``; project ``omega`` onto the tangent plane of the unit ``q`` (section 8)."""
    q_unit = q / np.linalg.norm(q)
    return q_unit, omega - np.dot(omega, q_unit) * q_unit


def sanitised(state: State) -> State:
    """The state with every (q, omega) pair put back on (S^2, T S^2) (section 8)."""
    q_r, omega_r = onto_sphere(state.q_r, state.omega_r)
    cables = [onto_sphere(q_j, w_j) for q_j, w_j in zip(state.q, state.omega, strict=True)]
    return replace(state, q_r=q_r, omega_r=omega_r, q=[c[0] for c in cables],
                   omega=[c[1] for c in cables])


def paper_initial_state() -> State:
    """Printed initial data of section 8, normalised and projected (section 8, 'Initial data')."""
    printed = State(
        x_r=np.array([1.0, 4.9, -1.0]),
        v_r=np.array([1.2, 0.55, 0.15]),
        q_r=np.array([0.24, 0.97, -0.1]),
        omega_r=np.array([0.1, -0.1, 0.0]),
        q=[np.array([0.53, 0.63, -0.56]), np.array([0.48, 0.67, -0.56])],
        omega=[np.zeros(3), np.zeros(3)],
    )
    return sanitised(printed)


# --------------------------------------------------------------------------------------------
# Reduced (inelastic) plant, section 3
# --------------------------------------------------------------------------------------------


def reduced_plant(state: State, u: list[np.ndarray], p: Parameters) -> dict:
    """Tensions and state derivatives of the reduced model (section 3).

    ``u = [u_1, u_2]`` are the thrust forces [N], inertial frame, shape (3,) each.
    Returns a dict keyed as in the conformance vectors: ``A`` (2, 2) [1/kg], ``b`` (2,) [m/s^2],
    ``T_1``, ``T_2`` [N], and the derivatives ``x_r_dot``, ``v_r_dot``, ``q_r_dot``,
    ``omega_r_dot``, ``q_r_ddot``, ``a_1``, ``a_2``, ``q_1_dot``, ``omega_1_dot``, ``q_2_dot``,
    ``omega_2_dot``, each (3,).
    """
    q_r, omega_r, q = state.q_r, state.omega_r, state.q
    q_r_dot = np.cross(omega_r, q_r)
    q_dot = [np.cross(state.omega[j], q[j]) for j in range(2)]

    # tension system A T = b (section 3)
    c = [CABLE_SIGNS[j] * q[j] for j in range(2)]
    Pi_r = np.eye(3) - np.outer(q_r, q_r)
    A = np.empty((2, 2))
    for j in range(2):
        for k in range(2):
            A[j, k] = ((1.0 / p.m_Q if j == k else 0.0) + np.dot(q[j], q[k]) / p.m_r
                       + (p.L_r**2 / p.J_r) * np.dot(c[j], Pi_r @ c[k]))
    b = np.array([p.L_c * np.dot(q_dot[j], q_dot[j])
                  + CABLE_SIGNS[j] * p.L_r * np.dot(q[j], np.cross(omega_r, q_r_dot))
                  - np.dot(q[j], u[j]) / p.m_Q
                  for j in range(2)])
    T = np.linalg.solve(A, b)

    # accelerations (section 3)
    v_r_dot = -(T[0] * q[0] + T[1] * q[1]) / p.m_r - p.g * E3
    omega_r_dot = (p.L_r / p.J_r) * np.cross(q_r, T[0] * q[0] - T[1] * q[1])
    q_r_ddot = np.cross(omega_r_dot, q_r) + np.cross(omega_r, q_r_dot)
    a = [v_r_dot + CABLE_SIGNS[j] * p.L_r * q_r_ddot + p.g * E3 for j in range(2)]
    omega_dot = [np.cross(q[j], a[j] - u[j] / p.m_Q) / p.L_c for j in range(2)]

    return {
        "A": A, "b": b, "T_1": T[0], "T_2": T[1],
        "x_r_dot": state.v_r, "v_r_dot": v_r_dot, "q_r_dot": q_r_dot, "omega_r_dot": omega_r_dot,
        "q_r_ddot": q_r_ddot, "a_1": a[0], "a_2": a[1],
        "q_1_dot": q_dot[0], "omega_1_dot": omega_dot[0],
        "q_2_dot": q_dot[1], "omega_2_dot": omega_dot[1],
    }


# --------------------------------------------------------------------------------------------
# Geometric controller, section 4 (D0, L0, L1, L2, C)
# --------------------------------------------------------------------------------------------


def _desired_rod_rates(qt: list[np.ndarray]) -> dict:
    """D0: omega_tilde_r and its first three derivatives from q_tilde_r, ..., q_tilde_r''''."""
    return {
        "omega_tilde_r": np.cross(qt[0], qt[1]),
        "omega_tilde_r_dot": np.cross(qt[0], qt[2]),
        "omega_tilde_r_ddot": np.cross(qt[1], qt[2]) + np.cross(qt[0], qt[3]),
        "omega_tilde_r_dddot": 2.0 * np.cross(qt[1], qt[3]) + np.cross(qt[0], qt[4]),
    }


def _level0(state: State, des: Desired, d0: dict, p: Parameters, k: Gains) -> dict:
    """L0: errors, desired cable forces mu_tilde_j, actual mu_j, predicted rod accelerations."""
    xd, qt = des.x_d, des.q_r_d[0]
    q, w = state.q_r, state.omega_r
    wt, wt1 = d0["omega_tilde_r"], d0["omega_tilde_r_dot"]

    e_x = state.x_r - xd[0]
    e_v = state.v_r - xd[1]
    S = p.m_r * (xd[2] + p.g * E3 - k.k_v * e_v - k.k_x * e_x)  # (mutilde)
    e_qr = np.cross(qt, q)
    e_wr = w - wt + np.dot(q, wt) * q
    D = p.j_r * (-np.cross(q, wt1) + np.dot(q, wt) * w  # (mutildeq), corrected sign E13
                 + k.k_wr * np.cross(q, e_wr) + k.k_qr * np.cross(q, e_qr))
    mu_tilde = [(S - D) / 2.0, (S + D) / 2.0]
    mu = [np.dot(state.q[j], mu_tilde[j]) * state.q[j] for j in range(2)]
    v_r_dot = (mu[0] + mu[1]) / p.m_r - p.g * E3
    omega_r_dot = np.cross(q, mu[1] - mu[0]) / p.j_r
    q_r_dot = np.cross(w, q)
    q_r_ddot = np.cross(omega_r_dot, q) + np.cross(w, q_r_dot)
    return {
        "e_x": e_x, "e_v": e_v, "S": S, "e_qr": e_qr, "e_wr": e_wr, "D": D,
        "mu_tilde_1": mu_tilde[0], "mu_tilde_2": mu_tilde[1], "mu_1": mu[0], "mu_2": mu[1],
        "v_r_dot": v_r_dot, "omega_r_dot": omega_r_dot, "q_r_dot": q_r_dot, "q_r_ddot": q_r_ddot,
    }


def _level1(state: State, des: Desired, d0: dict, l0: dict, p: Parameters, k: Gains) -> dict:
    """L1: first time derivatives along the closed-loop reduced flow."""
    xd, qt = des.x_d, des.q_r_d
    q, w = state.q_r, state.omega_r
    wt, wt1, wt2 = d0["omega_tilde_r"], d0["omega_tilde_r_dot"], d0["omega_tilde_r_ddot"]
    q_dot, w_dot = l0["q_r_dot"], l0["omega_r_dot"]
    e_qr, e_wr = l0["e_qr"], l0["e_wr"]
    mu_tilde = [l0["mu_tilde_1"], l0["mu_tilde_2"]]
    mu = [l0["mu_1"], l0["mu_2"]]

    e_v_dot = l0["v_r_dot"] - xd[2]
    S_dot = p.m_r * (xd[3] - k.k_v * e_v_dot - k.k_x * l0["e_v"])
    e_qr_dot = np.cross(qt[1], q) + np.cross(qt[0], q_dot)
    sigma_1 = np.dot(q_dot, wt) + np.dot(q, wt1)
    e_wr_dot = w_dot - wt1 + sigma_1 * q + np.dot(q, wt) * q_dot
    D_dot = p.j_r * (-np.cross(q_dot, wt1) - np.cross(q, wt2) + sigma_1 * w
                     + np.dot(q, wt) * w_dot
                     + k.k_wr * (np.cross(q_dot, e_wr) + np.cross(q, e_wr_dot))
                     + k.k_qr * (np.cross(q_dot, e_qr) + np.cross(q, e_qr_dot)))
    mu_tilde_dot = [(S_dot - D_dot) / 2.0, (S_dot + D_dot) / 2.0]
    q_c = state.q  # cable directions q_j
    q_c_dot = [np.cross(state.omega[j], q_c[j]) for j in range(2)]
    mu_dot = [(np.dot(q_c_dot[j], mu_tilde[j]) + np.dot(q_c[j], mu_tilde_dot[j])) * q_c[j]
              + np.dot(q_c[j], mu_tilde[j]) * q_c_dot[j]
              for j in range(2)]
    v_r_ddot = (mu_dot[0] + mu_dot[1]) / p.m_r
    omega_r_ddot = (np.cross(q_dot, mu[1] - mu[0]) + np.cross(q, mu_dot[1] - mu_dot[0])) / p.j_r
    return {
        "e_v_dot": e_v_dot, "S_dot": S_dot, "e_qr_dot": e_qr_dot, "sigma_1": sigma_1,
        "e_wr_dot": e_wr_dot, "D_dot": D_dot,
        "mu_tilde_dot_1": mu_tilde_dot[0], "mu_tilde_dot_2": mu_tilde_dot[1],
        "q_1_dot": q_c_dot[0], "q_2_dot": q_c_dot[1],
        "mu_dot_1": mu_dot[0], "mu_dot_2": mu_dot[1],
        "v_r_ddot": v_r_ddot, "omega_r_ddot": omega_r_ddot,
    }


def _level2(state: State, des: Desired, d0: dict, l0: dict, l1: dict, p: Parameters,
            k: Gains) -> dict:
    """L2: second time derivatives along the closed-loop reduced flow."""
    xd, qt = des.x_d, des.q_r_d
    q, w = state.q_r, state.omega_r
    wt, wt1 = d0["omega_tilde_r"], d0["omega_tilde_r_dot"]
    wt2, wt3 = d0["omega_tilde_r_ddot"], d0["omega_tilde_r_dddot"]
    q_dot, q_ddot, w_dot = l0["q_r_dot"], l0["q_r_ddot"], l0["omega_r_dot"]
    e_qr, e_wr = l0["e_qr"], l0["e_wr"]
    e_qr_dot, e_wr_dot, sigma_1 = l1["e_qr_dot"], l1["e_wr_dot"], l1["sigma_1"]
    w_ddot = l1["omega_r_ddot"]

    e_v_ddot = l1["v_r_ddot"] - xd[3]
    S_ddot = p.m_r * (xd[4] - k.k_v * e_v_ddot - k.k_x * l1["e_v_dot"])
    e_qr_ddot = np.cross(qt[2], q) + 2.0 * np.cross(qt[1], q_dot) + np.cross(qt[0], q_ddot)
    sigma_2 = np.dot(q_ddot, wt) + 2.0 * np.dot(q_dot, wt1) + np.dot(q, wt2)
    e_wr_ddot = w_ddot - wt2 + sigma_2 * q + 2.0 * sigma_1 * q_dot + np.dot(q, wt) * q_ddot
    D_ddot = p.j_r * (
        -np.cross(q_ddot, wt1) - 2.0 * np.cross(q_dot, wt2) - np.cross(q, wt3)
        + sigma_2 * w + 2.0 * sigma_1 * w_dot + np.dot(q, wt) * w_ddot
        + k.k_wr * (np.cross(q_ddot, e_wr) + 2.0 * np.cross(q_dot, e_wr_dot)
                    + np.cross(q, e_wr_ddot))
        + k.k_qr * (np.cross(q_ddot, e_qr) + 2.0 * np.cross(q_dot, e_qr_dot)
                    + np.cross(q, e_qr_ddot)))
    return {
        "e_v_ddot": e_v_ddot, "S_ddot": S_ddot, "e_qr_ddot": e_qr_ddot, "sigma_2": sigma_2,
        "e_wr_ddot": e_wr_ddot, "D_ddot": D_ddot,
        "mu_tilde_ddot_1": (S_ddot - D_ddot) / 2.0, "mu_tilde_ddot_2": (S_ddot + D_ddot) / 2.0,
    }


def _cable_loop(state: State, l0: dict, l1: dict, l2: dict, p: Parameters, k: Gains) -> dict:
    """C: desired cable directions, their exact rates, cable errors and thrust forces u_j."""
    out = {}
    for j in range(2):
        name = str(j + 1)
        q_j, w_j = state.q[j], state.omega[j]
        mu_tilde = l0["mu_tilde_" + name]
        mu_tilde_dot = l1["mu_tilde_dot_" + name]
        mu_tilde_ddot = l2["mu_tilde_ddot_" + name]
        mu_j = l0["mu_" + name]

        n_j = np.linalg.norm(mu_tilde)
        q_tilde = -mu_tilde / n_j  # NOT / |mu_j| (E14)
        w_tilde = -np.cross(q_tilde, mu_tilde_dot) / n_j
        w_tilde_dot = -(np.cross(q_tilde, mu_tilde_ddot)
                        - 2.0 * np.dot(q_tilde, mu_tilde_dot) * w_tilde) / n_j
        e_q = np.cross(q_tilde, q_j)
        e_w = w_j - w_tilde + np.dot(q_j, w_tilde) * q_j
        a_j = l0["v_r_dot"] + CABLE_SIGNS[j] * p.L_r * l0["q_r_ddot"] + p.g * E3
        u_parallel = mu_j + p.m_Q * (np.dot(q_j, a_j) + p.L_c * np.dot(w_j, w_j)) * q_j
        bracket = a_j + p.L_c * np.cross(q_j, w_tilde_dot) - p.L_c * np.dot(q_j, w_tilde) * w_j
        u_perp = (-p.m_Q * np.cross(q_j, np.cross(q_j, bracket))  # -m_Q hat(q_j)^2 [...]
                  - p.m_Q * p.L_c * np.cross(q_j, k.k_q[j] * e_q + k.k_w[j] * e_w))
        out.update({
            "n_" + name: n_j, "q_tilde_" + name: q_tilde,
            "omega_tilde_" + name: w_tilde, "omega_tilde_dot_" + name: w_tilde_dot,
            "e_q" + name: e_q, "e_w" + name: e_w, "a_" + name: a_j,
            "u_parallel_" + name: u_parallel, "u_perp_" + name: u_perp,
            "u_" + name: u_parallel + u_perp, "T_pred_" + name: -np.dot(q_j, mu_j),
        })
    return out


def geometric_controller(state: State, des: Desired, p: Parameters, k: Gains) -> dict:
    """The controller of section 4; returns every intermediate, grouped by step.

    Returns ``{"D0": ..., "L0": ..., "L1": ..., "L2": ..., "C": ...}``, each a dict keyed as in
    the conformance vectors (e.g. ``out["C"]["u_1"]`` is the thrust force of quadrotor 1 [N],
    shape (3,)).
    """
    d0 = _desired_rod_rates(des.q_r_d)
    l0 = _level0(state, des, d0, p, k)
    l1 = _level1(state, des, d0, l0, p, k)
    l2 = _level2(state, des, d0, l0, l1, p, k)
    c = _cable_loop(state, l0, l1, l2, p, k)
    return {"D0": d0, "L0": l0, "L1": l1, "L2": l2, "C": c}


# --------------------------------------------------------------------------------------------
# Closed loop: explicit Euler, control held over the step (section 8)
# --------------------------------------------------------------------------------------------


def euler_step(state: State, derivs: dict, h: float) -> State:
    """One explicit Euler step of length ``h`` [s], then the section-8 sanitation."""
    stepped = State(
        x_r=state.x_r + h * derivs["x_r_dot"],
        v_r=state.v_r + h * derivs["v_r_dot"],
        q_r=state.q_r + h * derivs["q_r_dot"],
        omega_r=state.omega_r + h * derivs["omega_r_dot"],
        q=[state.q[0] + h * derivs["q_1_dot"], state.q[1] + h * derivs["q_2_dot"]],
        omega=[state.omega[0] + h * derivs["omega_1_dot"],
               state.omega[1] + h * derivs["omega_2_dot"]],
    )
    return sanitised(stepped)


STATE_KEYS = ("x_r", "v_r", "q_r", "omega_r", "q_1", "omega_1", "q_2", "omega_2")
ERROR_KEYS = ("e_x", "e_v", "e_qr", "e_wr", "e_q1", "e_w1", "e_q2", "e_w2")


def _state_vectors(state: State) -> dict:
    return {"x_r": state.x_r, "v_r": state.v_r, "q_r": state.q_r, "omega_r": state.omega_r,
            "q_1": state.q[0], "omega_1": state.omega[0],
            "q_2": state.q[1], "omega_2": state.omega[1]}


def _error_norms(control: dict) -> dict:
    l0, c = control["L0"], control["C"]
    errors = {key: l0[key] for key in ("e_x", "e_v", "e_qr", "e_wr")}
    errors.update({key: c[key] for key in ("e_q1", "e_w1", "e_q2", "e_w2")})
    return {key: float(np.linalg.norm(value)) for key, value in errors.items()}


def run_paper_baseline(duration: float = 20.0, dt: float = 0.002, J_r: float | None = None) -> dict:
    """Simulate the paper's scenario (section 8) with explicit Euler and the reduced plant.

    Parameters
    ----------
    duration : simulated time [s]; the number of steps is ``n = round(duration / dt)``.
    dt : Euler step ``h`` [s].
    J_r : rod inertia about its centre [kg m^2]; ``None`` gives the paper preset
        ``(2/3) m_r L_r^2`` (so ``j_r = J_r / L_r``).

    Returns
    -------
    dict with
        ``t`` (n+1,) [s], sample times ``k dt``;
        ``x_r``, ``v_r``, ``q_r``, ``omega_r``, ``q_1``, ``omega_1``, ``q_2``, ``omega_2``, each
        (n+1, 3), the state at every sample (units as in :class:`State`);
        ``u`` (n+1, 2, 3) [N], the control computed from the state at each sample (held over the
        following step);
        ``T`` (n+1, 2) [N], the tensions of the section-3 solve with that state and ``u``;
        ``errors``: dict of (n+1,) arrays ``e_x`` [m], ``e_v`` [m/s], ``e_qr`` [-], ``e_wr``
        [rad/s], ``e_q1``, ``e_w1``, ``e_q2``, ``e_w2`` (Euclidean norms; the cable errors use the
        controller's q_tilde_j and omega_tilde_j).
    """
    p, k = paper_parameters(J_r), paper_gains()
    n = int(round(duration / dt))
    t = dt * np.arange(n + 1)
    out = {key: np.empty((n + 1, 3)) for key in STATE_KEYS}
    out["u"] = np.empty((n + 1, 2, 3))
    out["T"] = np.empty((n + 1, 2))
    errors = {key: np.empty(n + 1) for key in ERROR_KEYS}

    state = paper_initial_state()
    for i in range(n + 1):
        control = geometric_controller(state, paper_desired(t[i]), p, k)
        u = [control["C"]["u_1"], control["C"]["u_2"]]
        plant = reduced_plant(state, u, p)
        for key, value in _state_vectors(state).items():
            out[key][i] = value
        out["u"][i] = u
        out["T"][i] = (plant["T_1"], plant["T_2"])
        for key, value in _error_norms(control).items():
            errors[key][i] = value
        if i < n:
            state = euler_step(state, plant, dt)

    out["t"] = t
    out["errors"] = errors
    return out


# --------------------------------------------------------------------------------------------
# Conformance vectors (tests/data/README.md)
# --------------------------------------------------------------------------------------------


def default_vectors_path() -> Path:
    """The repository's conformance vectors, or ``$TWINLIFT_VECTORS``: the lookup of
    ``tests/_vectors.py`` (standard library only), loaded by file path so that this module still
    imports nothing of ``twinlift`` or the test suite's package layout."""
    import importlib.util

    helper = Path(__file__).resolve().parents[1] / "tests" / "_vectors.py"
    spec = importlib.util.spec_from_file_location("_twinlift_vectors_lookup", helper)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.vectors_path()


def _case_inputs(case: dict) -> tuple[State, Desired, Parameters, Gains]:
    inp = case["inputs"]
    par, gain, st, des = inp["parameters"], inp["gains"], inp["state"], inp["desired"]
    p = Parameters(m_Q=par["m_Q"], m_r=par["m_r"], L_r=par["L_r"], L_c=par["L_c"],
                   J_r=par["J_r"], g=par["g"])
    k = Gains(k_x=gain["k_x"], k_v=gain["k_v"], k_qr=gain["k_qr"], k_wr=gain["k_wr"],
              k_q=(gain["k_q1"], gain["k_q2"]), k_w=(gain["k_w1"], gain["k_w2"]))
    vec = {key: np.array(value, dtype=float) for key, value in st.items()}
    state = State(x_r=vec["x_r"], v_r=vec["v_r"], q_r=vec["q_r"], omega_r=vec["omega_r"],
                  q=[vec["q_1"], vec["q_2"]], omega=[vec["omega_1"], vec["omega_2"]])
    desired = Desired(x_d=[np.array(des["x_d"][f"d{i}"]) for i in range(5)],
                      q_r_d=[np.array(des["q_r_d"][f"d{i}"]) for i in range(5)])
    return state, desired, p, k


def _relative_error(mine, expected) -> float:
    """``norm(mine - expected) / norm(expected)``; the absolute difference for a zero field."""
    expected = np.asarray(expected, dtype=float)
    diff = float(np.linalg.norm(np.asarray(mine, dtype=float) - expected))
    scale = float(np.linalg.norm(expected))
    return diff / scale if scale > 0.0 else diff


def check_against_vectors(path: str | Path | None = None) -> dict:
    """Compare this transcription with the conformance vectors (every case in the file; ``path``
    defaults to :func:`default_vectors_path`).

    The controller is fed each case's inputs; the reduced plant is fed the case's
    ``reduced_plant.inputs`` (README step 4). Every output field is compared as a whole with
    ``norm(mine - expected) / norm(expected)`` (absolute difference for the fields that are exactly
    zero), maximised over fields and cases.

    Returns a dict of maxima: ``u`` (the thrust forces u_1, u_2), ``reduced_plant`` (all outputs
    of the tension solve and accelerations), ``controller`` (every field of D0, L0, L1, L2, C),
    ``desired`` (:func:`paper_desired` vs ``d0 ... d4`` of the cases sampled from the paper's
    Lissajous curve) and ``tolerance_rule_passed`` (the README rule with its per-field rtol and
    atol = 1e-14, applied to the controller and reduced-plant fields).
    """
    data = json.loads(Path(default_vectors_path() if path is None else path).read_text())
    tol = data["tolerances"]
    chain = set(tol["derivative_chain_fields"])
    worst = {"u": 0.0, "reduced_plant": 0.0, "controller": 0.0, "desired": 0.0}
    passed = True

    def compare(group: str, field: str, mine, expected) -> None:
        nonlocal passed
        err = _relative_error(mine, expected)
        worst[group] = max(worst[group], err)
        is_chain = field in chain or field.startswith(("controller.L1.", "controller.L2."))
        rtol = tol["rtol_derivative_chain"] if is_chain else tol["rtol_algebraic"]
        diff = np.linalg.norm(np.asarray(mine, dtype=float) - np.asarray(expected, dtype=float))
        passed = passed and bool(diff <= rtol * np.linalg.norm(expected) + tol["atol"])

    for case in data["cases"]:
        state, desired, p, k = _case_inputs(case)
        control = geometric_controller(state, desired, p, k)
        for step, expected_fields in case["controller"].items():
            for name, expected in expected_fields.items():
                compare("controller", f"controller.{step}.{name}", control[step][name], expected)
        for name in ("u_1", "u_2"):
            compare("u", f"controller.C.{name}", control["C"][name], case["controller"]["C"][name])

        plant_u = [np.array(case["reduced_plant"]["inputs"][name]) for name in ("u_1", "u_2")]
        plant = reduced_plant(state, plant_u, p)
        for name, expected in case["reduced_plant"]["outputs"].items():
            compare("reduced_plant", f"reduced_plant.outputs.{name}", plant[name], expected)

        if case["inputs"]["desired"]["x_d_generator"]["type"] == "lissajous":
            ours = paper_desired(case["inputs"]["t"])
            for i in range(5):
                worst["desired"] = max(worst["desired"],
                                       _relative_error(ours.x_d[i], desired.x_d[i]),
                                       _relative_error(ours.q_r_d[i], desired.q_r_d[i]))

    worst["tolerance_rule_passed"] = passed
    return worst


if __name__ == "__main__":
    import time

    print("conformance vectors:", check_against_vectors())
    start = time.perf_counter()
    result = run_paper_baseline()
    elapsed = time.perf_counter() - start
    final = {key: f"{value[-1]:.3e}" for key, value in result["errors"].items()}
    print(f"paper run, {len(result['t']) - 1} Euler steps: {elapsed:.2f} s")
    print("final errors:", final)
