"""The certificate's quantities along a simulated run: error vectors, Ψ_i, V(t)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from twinlift.analysis.lyapunov.constants import Constants, make_constants
from twinlift.analysis.lyapunov.inputs import (
    BETA,
    EV,
    EW1,
    EW2,
    EWR,
    EX,
    Domain,
    FreeConstants,
    ReferenceBounds,
    gains_array,
    gains_dict,
)
from twinlift.control.geometric import control_terms
from twinlift.geometry import dot, norm
from twinlift.layout import FF_EXACT, P_G, Q_1, Q_2, Q_R
from twinlift.reference import sample_reference

# ==============================================================================================
# V along a simulated trajectory
# ==============================================================================================


@njit(cache=True)
def _dist2(a, b):
    return (a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2


@njit(cache=True)
def _trajectory_kernel(states, xd, qd, params, gains, ff_mode, vectors, psi, dots, cable_force,
                       cable_rate):
    """For each sample k: the 8 error vectors (n, 8, 3) in the order of ``Z_NAMES``,
    ``Ψ_r, Ψ_1, Ψ_2`` (n, 3), the dot products ``e_x·e_v, e_qr·e_ωr, e_q1·e_ω1, e_q2·e_ω2``
    (n, 4), ``n_j = |μ̃_j|`` (n, 2) and ``|ω̃_j|`` (n, 2), from :func:`control_terms`."""
    for k in range(states.shape[0]):
        x = states[k]
        t = control_terms(x, xd[k], qd[k], params, gains, ff_mode)
        vs = (t.L0.e_x, t.L0.e_v, t.L0.e_qr, t.L0.e_wr, t.C1.e_q, t.C1.e_w, t.C2.e_q, t.C2.e_w)
        for i in range(8):
            for c in range(3):
                vectors[k, i, c] = vs[i][c]
        q_r = (x[Q_R], x[Q_R + 1], x[Q_R + 2])
        q_1 = (x[Q_1], x[Q_1 + 1], x[Q_1 + 2])
        q_2 = (x[Q_2], x[Q_2 + 1], x[Q_2 + 2])
        qd0 = (qd[k, 0, 0], qd[k, 0, 1], qd[k, 0, 2])
        # Ψ = 1 − q̃·q = ½|q̃ − q|² for unit vectors (no cancellation for small Ψ)
        psi[k, 0] = 0.5 * _dist2(qd0, q_r)
        psi[k, 1] = 0.5 * _dist2(t.C1.q_tilde, q_1)
        psi[k, 2] = 0.5 * _dist2(t.C2.q_tilde, q_2)
        dots[k, 0] = dot(t.L0.e_x, t.L0.e_v)
        dots[k, 1] = dot(t.L0.e_qr, t.L0.e_wr)
        dots[k, 2] = dot(t.C1.e_q, t.C1.e_w)
        dots[k, 3] = dot(t.C2.e_q, t.C2.e_w)
        cable_force[k, 0] = t.C1.n
        cable_force[k, 1] = t.C2.n
        cable_rate[k, 0] = norm(t.C1.omega_tilde)
        cable_rate[k, 1] = norm(t.C2.omega_tilde)


@dataclass(frozen=True)
class TrajectoryTerms:
    """Everything ``V`` and the visited domain need, per recorded sample.

    ``t`` (n,) s; ``vectors`` (n, 8, 3): the error vectors ``e_x, e_v, e_qr, e_ωr, e_q1, e_ω1,
    e_q2, e_ω2``; ``psi`` (n, 3): ``Ψ_r = 1 − q̃_r·q_r``, ``Ψ_j = 1 − q̃_j·q_j``; ``dots`` (n, 4):
    ``e_x·e_v, e_qi·e_ωi``; ``cable_force`` (n, 2): ``n_j = |μ̃_j|`` (N); ``cable_rate`` (n, 2):
    ``|ω̃_j|`` (rad/s); ``reference``: the sup/inf of the reference over the same samples.
    """

    t: np.ndarray
    vectors: np.ndarray
    psi: np.ndarray
    dots: np.ndarray
    cable_force: np.ndarray
    cable_rate: np.ndarray
    reference: ReferenceBounds

    @property
    def z(self) -> np.ndarray:
        """(n, 8) error norms (the 8-vector z of §7 at each sample)."""
        return np.linalg.norm(self.vectors, axis=2)

    def visited_domain(self) -> Domain:
        """The smallest :class:`Domain` containing every sample (sup of each bound)."""
        z = self.z
        p = self.psi.max(axis=0)
        return Domain(float(min(p[0], np.nextafter(1.0, 0.0))),
                      float(min(p[1], np.nextafter(1.0, 0.0))),
                      float(min(p[2], np.nextafter(1.0, 0.0))),
                      float(z[:, EX].max()), float(z[:, EV].max()), float(z[:, EWR].max()),
                      float(z[:, EW1].max()), float(z[:, EW2].max()))

    def measured_constants(self, params: np.ndarray, beta: float = BETA) -> Constants:
        """:class:`Constants` of the visited domain with ``Ω̄_j = max_t |ω̃_j(t)|``."""
        omega = self.cable_rate.max(axis=0)
        return make_constants(params, self.visited_domain(), self.reference, omega[0],
                              omega[1], beta, source="measured")


def trajectory_terms(result, ff_mode: int = FF_EXACT) -> TrajectoryTerms:
    """Recompute the error vectors and ``Ψ_i`` of a :class:`twinlift.Result` from its states.

    The reference (with derivatives) is re-sampled at ``result.t`` from the scenario; the
    controller's own :func:`control_terms` gives every quantity, so nothing is re-derived.
    """
    sc = result.scenario
    t = np.asarray(result.t, dtype=float)
    xd, qd = sample_reference(sc.reference, t)
    return trajectory_terms_from_states(np.asarray(result.state, dtype=float), xd, qd,
                                        sc.params.to_array(), sc.gains.to_array(), t, ff_mode)


def trajectory_terms_from_states(states, xd, qd, params, gains, t=None,
                                 ff_mode: int = FF_EXACT) -> TrajectoryTerms:
    """:func:`trajectory_terms` for raw arrays: states (n, 24), ``xd, qd`` (n, 5, 3)."""
    # writable C-contiguous copies: one compiled signature (Numba types read-only arrays apart)
    states = np.array(np.atleast_2d(states), dtype=float, order="C")
    xd = np.array(xd, dtype=float, order="C")
    qd = np.array(qd, dtype=float, order="C")
    n = states.shape[0]
    vectors = np.empty((n, 8, 3))
    psi = np.empty((n, 3))
    dots = np.empty((n, 4))
    force = np.empty((n, 2))
    rate = np.empty((n, 2))
    _trajectory_kernel(states, xd, qd, np.array(params, dtype=float),
                       gains_array(gains), int(ff_mode), vectors, psi, dots, force, rate)
    g = float(params[P_G])
    return TrajectoryTerms(t=np.arange(n, dtype=float) if t is None else np.asarray(t, float),
                           vectors=vectors, psi=psi, dots=dots, cable_force=force,
                           cable_rate=rate, reference=ReferenceBounds.from_samples(xd, qd, g))


def lyapunov_function(terms: TrajectoryTerms, gains: Any,
                      free: FreeConstants) -> dict[str, np.ndarray]:
    """``V`` and its terms along a trajectory (``docs/equations.md`` §7), each (n,):

    * ``V_x = ½|e_v|² + ½k_x|e_x|² + c_x e_x·e_v``;
    * ``V_qi = ½|e_ωi|² + k_qi Ψ_i + c_qi e_qi·e_ωi`` for i = r, 1, 2;
    * ``V = V_x + V_qr + V_q1 + V_q2``.
    """
    g = gains_dict(gains)
    z = terms.z
    out = {"V_x": 0.5 * z[:, EV] ** 2 + 0.5 * g["k_x"] * z[:, EX] ** 2
           + free.c_x * terms.dots[:, 0]}
    for i, (name, k_q, c_q, ew) in enumerate((("V_qr", g["k_qr"], free.c_qr, EWR),
                                              ("V_q1", g["k_q1"], free.c_q1, EW1),
                                              ("V_q2", g["k_q2"], free.c_q2, EW2))):
        out[name] = 0.5 * z[:, ew] ** 2 + k_q * terms.psi[:, i] + c_q * terms.dots[:, i + 1]
    out["V"] = out["V_x"] + out["V_qr"] + out["V_q1"] + out["V_q2"]
    return out


def quadratic_form(m: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``zᵀ M z`` per row of ``z`` (n, 8) → (n,)."""
    z = np.atleast_2d(z)
    return np.einsum("ni,ij,nj->n", z, m, z)
