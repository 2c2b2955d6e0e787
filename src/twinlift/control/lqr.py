"""The ``lqr`` baseline: a centralised LQR on the reduced model linearised about hover.

**Chart.** The reduced state lives on ``R³×R³×TS²×TS²×TS²``; about the hover equilibrium
(rod direction ``q_r0``, both cables hanging straight down, ``q_j0 = −e_3``, at rest) each unit
vector ``q`` with base ``q0`` and orthonormal tangent basis ``b_1, b_2`` of ``q0`` gets the
coordinates (-, rad/s)

    ξ_k = (b_k·q) / (q0·q),      η_k = b_k·ω,      k = 1, 2,

(inverse: ``q = (q0 + Σ ξ_k b_k)/|·|``, ``ω = Σ η_k b_k + β q0`` with ``β`` making ``ω ⊥ q``).
The deviation is the 18-vector

    z = (x_r − x_d, v_r − ẋ_d, ξ_r − ξ_r(q̃_r), η_r − η_r(q̃_r × q̃_r'), ξ_1, η_1, ξ_2, η_2)

(m, m/s, -, rad/s), the input the 6-vector ``v = (u_1 − u_h, u_2 − u_h)`` (N) about the hover
thrust ``u_h = (m_Q + m_r/2) g e_3``.

**Design.** ``A = ∂ż/∂z``, ``B = ∂ż/∂v`` at hover by central differences of the engine's
reduced right-hand side :func:`twinlift.models.reduced.reduced_rhs` through the chart (with the
parameters the controller believes); the gain ``K`` (6, 18) is ``control.lqr(A, B, Q, R)`` with
Bryson weights ``Q = diag(1/z_max²)``, ``R = I/u_max²`` from ``[controller.lqr]``
(:class:`twinlift.scenario.LqrOptions`). The law is

    u_j = u_h + (m_Q + m_r/2) ẍ_d − (K z)_j,

the acceleration feed-forward making it track a moving reference as well as hold a setpoint.

**Discrete design** (``[controller.lqr] discrete = true``). A digital controller holds its
command over the control period ``T`` (``solver.dt``, or ``1/vehicle.control_rate``); the
continuous gain ignores that hold, and near ``T`` of the order of the fastest closed-loop time
constant it loses damping first. The discrete design uses the exact zero-order-hold
discretisation ``A_d = e^{AT}``, ``B_d = ∫_0^T e^{As} ds B`` (one matrix exponential of
``[[A, B], [0, 0]] T``) and ``K = control.dlqr(A_d, B_d, Q T, R T)`` (the continuous weights
integrated over one period, so that both designs weigh the same cost as ``T → 0``); the poles
it reports are those of ``A_d − B_d K`` (inside the unit circle).
The gain is built once per scenario (``Model.ctrl``): a batch that varies the controller's
parameters keeps the nominal gain.

The recorded error norms are those of ``docs/equations.md`` §4 (cable errors against the
geometric design's desired directions, :func:`twinlift.control.geometric.control_terms`, for
the norms only); ``n_j = |u_j|`` (N).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from twinlift.control.geometric import control_terms, error_norms_into
from twinlift.geometry import cross, dot, norm, vec
from twinlift.layout import (
    P_G,
    P_M_Q,
    P_M_R,
    Q_1,
    Q_2,
    Q_R,
    STATE_SIZE,
    V_R,
    W_1,
    W_2,
    W_R,
    X_R,
)

N_DEV = 18  # deviation coordinates z
N_IN = 6  # inputs v = (u_1 - u_h, u_2 - u_h)
# Model.ctrl layout: q_r0 (3) | b_r1 (3) | b_r2 (3) | K (6 x 18, row-major)
C_Q_R0 = 0
C_B_R1 = 3
C_B_R2 = 6
C_K = 9
CTRL_SIZE = C_K + N_IN * N_DEV
_CABLE_BASE = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # q_j0, b_1, b_2

#: ``period``: the control period T (s) of a discrete design (then ``poles`` are those of
#: ``A_d − B_d K``, z-plane, and ``A_d``, ``B_d`` the ZOH discretisation), else None (``poles``:
#: ``eig(A − B K)``, 1/s; ``A_d = B_d = None``)
LqrDesign = namedtuple("LqrDesign", "A B Q R K poles q_r0 basis period A_d B_d")


# ------------------------------------------------------------------------ compiled law


@njit(cache=True, nogil=True)
def _xi(q, q0, b1, b2):
    """Chart coordinates ``(b_1·q, b_2·q)/(q0·q)`` of a unit vector ``q`` (-)."""
    c = dot(q0, q)
    return dot(b1, q) / c, dot(b2, q) / c


@njit(cache=True, nogil=True)
def deviation(x, xd, qd, ctrl, z):
    """The deviation ``z`` (18,) of the state ``x`` (24,) from the reference rows ``xd``, ``qd``
    (≥2, 3) in the chart stored in ``ctrl`` (module docstring)."""
    q0 = vec(ctrl, C_Q_R0)
    b1 = vec(ctrl, C_B_R1)
    b2 = vec(ctrl, C_B_R2)
    for c in range(3):
        z[c] = x[X_R + c] - xd[0, c]
        z[3 + c] = x[V_R + c] - xd[1, c]
    qd0 = vec(qd[0], 0)
    xi_0, xi_1 = _xi(vec(x, Q_R), q0, b1, b2)
    xd_0, xd_1 = _xi(qd0, q0, b1, b2)
    z[6] = xi_0 - xd_0
    z[7] = xi_1 - xd_1
    w = vec(x, W_R)
    w_d = cross(qd0, vec(qd[1], 0))
    z[8] = dot(b1, w) - dot(b1, w_d)
    z[9] = dot(b2, w) - dot(b2, w_d)
    for at, iq, iw in ((10, Q_1, W_1), (14, Q_2, W_2)):
        c = -x[iq + 2]  # q_j0 = -e_3, b = e_1, e_2
        z[at] = x[iq] / c
        z[at + 1] = x[iq + 1] / c
        z[at + 2] = x[iw]
        z[at + 3] = x[iw + 1]


@njit(cache=True, nogil=True)
def lqr_control(model, x, xd, qd, err, with_errors):
    """The LQR law of the engine: ``(u_1, u_2, |u_1|, |u_2|)`` (N) from the reduced state ``x``
    (24,) and the reference rows ``xd``, ``qd`` (5, 3); the §4 error norms into ``err`` (8,) when
    ``with_errors``."""
    p = model.p_ctrl
    ctrl = model.ctrl
    m = p[P_M_Q] + 0.5 * p[P_M_R]
    z = np.empty(N_DEV)
    deviation(x, xd, qd, ctrl, z)
    v = np.zeros(N_IN)
    for i in range(N_IN):
        acc = 0.0
        for k in range(N_DEV):
            acc += ctrl[C_K + i * N_DEV + k] * z[k]
        v[i] = -acc
    up = m * p[P_G]
    u_1 = (m * xd[2, 0] + v[0], m * xd[2, 1] + v[1], up + m * xd[2, 2] + v[2])
    u_2 = (m * xd[2, 0] + v[3], m * xd[2, 1] + v[4], up + m * xd[2, 2] + v[5])
    if with_errors:
        error_norms_into(control_terms(x, xd, qd, p, model.gains, model.ff_mode), err)
    return u_1, u_2, norm(u_1), norm(u_2)


# ------------------------------------------------------------------------ design (Python)


def tangent_basis(q0: np.ndarray) -> np.ndarray:
    """``(q0, b_1, b_2)`` (3, 3): ``b_1 = e_3 × q0/|·|`` (horizontal), ``b_2 = q0 × b_1``."""
    q0 = np.asarray(q0, dtype=float) / np.linalg.norm(q0)
    b1 = np.cross([0.0, 0.0, 1.0], q0)
    b1 /= np.linalg.norm(b1)
    return np.array([q0, b1, np.cross(q0, b1)])


def _to_chart(x: np.ndarray, dx: np.ndarray, rod: np.ndarray) -> np.ndarray:
    """``ż`` (18,) of the state ``x`` (24,) moving with ``dx`` (24,), about hover (ξ, η exact)."""
    out = np.empty(N_DEV)
    out[0:3] = dx[X_R:X_R + 3]
    out[3:6] = dx[V_R:V_R + 3]
    for at, iq, iw, base in ((6, Q_R, W_R, rod), (10, Q_1, W_1, _CABLE_BASE),
                             (14, Q_2, W_2, _CABLE_BASE)):
        q0, b = base[0], base[1:]
        q, q_dot = x[iq:iq + 3], dx[iq:iq + 3]
        c = q0 @ q
        out[at:at + 2] = ((b @ q_dot) * c - (b @ q) * (q0 @ q_dot)) / c**2
        out[at + 2:at + 4] = b @ dx[iw:iw + 3]
    return out


def from_chart(z: np.ndarray, x_r0: np.ndarray, rod: np.ndarray) -> np.ndarray:
    """The reduced state (24,) with chart coordinates ``z`` (18,) about hover at ``x_r0`` (m);
    ``z[0:3]`` is the offset of ``x_r`` from ``x_r0``."""
    x = np.empty(STATE_SIZE)
    x[X_R:X_R + 3] = x_r0 + z[0:3]
    x[V_R:V_R + 3] = z[3:6]
    for at, iq, iw, base in ((6, Q_R, W_R, rod), (10, Q_1, W_1, _CABLE_BASE),
                             (14, Q_2, W_2, _CABLE_BASE)):
        q0, b = base[0], base[1:]
        q = q0 + z[at:at + 2] @ b
        q /= np.linalg.norm(q)
        w = z[at + 2:at + 4] @ b
        w -= (w @ q) / (q0 @ q) * q0  # ω ⊥ q, b·ω unchanged
        x[iq:iq + 3] = q
        x[iw:iw + 3] = w
    return x


def linearise(params: np.ndarray, q_r0: np.ndarray, rhs, step: float = 1e-6):
    """``(A, B)`` (18×18, 18×6) of the reduced model about hover with rod direction ``q_r0``,
    by central differences (step ``step`` in every coordinate) of ``rhs(x, u_1, u_2, params,
    out)`` — :func:`twinlift.models.reduced.reduced_rhs` — through the chart."""
    params = np.asarray(params, dtype=float)
    rod = tangent_basis(q_r0)
    u_h = (params[P_M_Q] + 0.5 * params[P_M_R]) * params[P_G]
    dx = np.empty(STATE_SIZE)

    def zdot(z, v):
        x = from_chart(z, np.zeros(3), rod)
        rhs(x, (v[0], v[1], u_h + v[2]), (v[3], v[4], u_h + v[5]), params, dx)
        return _to_chart(x, dx, rod)

    z0, v0 = np.zeros(N_DEV), np.zeros(N_IN)
    A = np.empty((N_DEV, N_DEV))
    B = np.empty((N_DEV, N_IN))
    for k in range(N_DEV):
        e = np.zeros(N_DEV)
        e[k] = step
        A[:, k] = (zdot(z0 + e, v0) - zdot(z0 - e, v0)) / (2.0 * step)
    for k in range(N_IN):
        e = np.zeros(N_IN)
        e[k] = step
        B[:, k] = (zdot(z0, v0 + e) - zdot(z0, v0 - e)) / (2.0 * step)
    return A, B


def bryson_weights(options) -> tuple[np.ndarray, np.ndarray]:
    """``Q`` (18×18) and ``R`` (6×6) from the ``[controller.lqr]`` scales (module docstring)."""
    scales = np.array([options.position] * 3 + [options.velocity] * 3 + [options.rod_angle] * 2
                      + [options.rod_rate] * 2 + ([options.cable_angle] * 2
                                                  + [options.cable_rate] * 2) * 2)
    return np.diag(1.0 / scales**2), np.eye(N_IN) / options.thrust**2


def design_rod_direction(scenario) -> np.ndarray:
    """The hover rod direction ``q_r0``: the desired direction at t = 0 (unit)."""
    from twinlift.errors import ScenarioError

    q = scenario.reference.attitude.evaluate(np.zeros(1), 1)[0, 0]
    q = q / np.linalg.norm(q)
    if np.linalg.norm(np.cross([0.0, 0.0, 1.0], q)) < 0.1:
        raise ScenarioError(f"reference.attitude: the desired rod direction at t = 0 is "
                            f"{q.round(3).tolist()}, within 6 deg of vertical; the lqr controller "
                            "linearises about hover with a non-vertical rod", field="reference")
    return q


def zoh_discretise(A: np.ndarray, B: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A_d, B_d)``: the exact zero-order-hold discretisation of ``ż = A z + B v`` over
    ``period`` (s), from one matrix exponential of ``[[A, B], [0, 0]] period``."""
    from scipy.linalg import expm

    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A
    block[:n, n:] = B
    E = expm(block * period)
    return E[:n, :n], E[:n, n:]


def control_period(scenario) -> float:
    """The period (s) over which the controller's command is held: ``solver.dt``, times the
    vehicle's rate divisor when ``[vehicle] control_rate`` is set."""
    dt = scenario.solver.dt
    return dt * scenario.vehicle.control_steps(dt)


def lqr_design(scenario, rhs) -> LqrDesign:
    """The whole design for ``scenario``: ``A, B, Q, R``, the gain ``K`` (6, 18) of
    ``control.lqr`` (or ``control.dlqr`` of the ZOH plant with ``discrete``, see the module),
    the closed-loop poles, ``q_r0`` and its basis."""
    import control

    options = scenario.controller.lqr_options
    q_r0 = design_rod_direction(scenario)
    A, B = linearise(scenario.controller_params.to_array(), q_r0, rhs)
    Q, R = bryson_weights(options)
    period = A_d = B_d = None
    if options.discrete:
        period = control_period(scenario)
        A_d, B_d = zoh_discretise(A, B, period)
        K, _, poles = control.dlqr(A_d, B_d, Q * period, R * period)
    else:
        K, _, poles = control.lqr(A, B, Q, R)
    return LqrDesign(A, B, Q, R, np.asarray(K), np.asarray(poles), q_r0, tangent_basis(q_r0),
                     period, A_d, B_d)


def lqr_data(scenario, rhs) -> np.ndarray:
    """``Model.ctrl`` (CTRL_SIZE,) for ``scenario``: the chart's rod basis and the gain."""
    design = lqr_design(scenario, rhs)
    return np.concatenate([design.basis.ravel(), design.K.ravel()])
