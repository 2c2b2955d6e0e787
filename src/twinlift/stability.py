"""A step-size check before a fixed-step run: the integrator's stability limit on the closed loop.

Modes
-----
Every loop of the geometric controller makes its error obey, to first order,

    e'' + k_w e' + k_q e = 0                 (docs/equations.md §4, "error dynamics")

for the pairs ``(k_x, k_v)`` (rod position), ``(k_qr, k_wr)`` (rod attitude) and
``(k_qj, k_wj)`` (cable j): a double integrator ``e'' = v`` closed by the feedback
``v = −k_q e − k_w e'``, eigenvalues the roots of ``s² + k_w s + k_q``.

With the attitude layer (§5), ``M_j = −(k_R/ε_R²) e_R − (k_Ω/ε_R) e_Ω + …`` acts on
``J_Q Ω̇ = M``: about a principal axis of inertia ``J_i`` the attitude error obeys the same form
with ``k_q = k_R/(ε_R² J_i)`` and ``k_w = k_Ω/(ε_R J_i)``; the smallest ``J_i`` is the fastest.

Elastic cables (§2) add a passive spring–damper mode of the cable stretch,
``δl'' + a c δl' + a k δl = 0``, where ``a`` is an eigenvalue of the §3 matrix
``A = I/m_Q + GᵀG/m_r + (L_r²/J_r) HᵀH``. Every such eigenvalue is at most
``a_max = 1/m_Q + 2/m_r + 2 L_r²/J_r`` at every state (``docs/elastic.md``, tested in
``test_perturbation.py``), and the fastest root grows with ``a``: ``a = a_max`` is a
conservative (never optimistic) estimate of the stiffest mode.

Integrators
-----------
A mode is the linear system ``z' = A z``, ``A = [[0, 1], [−k_q, −k_w]]``; one step maps
``z_{n+1} = S(h) z_n`` and the step is stable while the spectral radius ``ρ(S(h)) < 1``:

* ``euler``: ``S = I + hA``, i.e. ``|1 + hλ| < 1`` for both eigenvalues λ;
* ``rk4``: ``S = R(hA)`` with the RK4 stability polynomial ``R(z) = 1 + z + z²/2 + z³/6 + z⁴/24``
  (on the negative real axis ``|R(z)| < 1`` for ``z > −2.785``: :func:`rk4_real_axis_limit`);
* ``rk4-zoh``: control modes hold their input over the step, and RK4 integrates the double
  integrator with a constant input exactly: ``S = [[1 − h²k_q/2, h − h²k_w/2], [−h k_q, 1 − h
  k_w]]``;
  the passive cable mode is integrated by RK4, ``S = R(hA)``.
* ``radau``, ``lsoda``: adaptive, step chosen by the solver; no limit.

The limit of a mode is the first ``h`` at which ``ρ(S(h))`` reaches 1 (found on a fine
logarithmic grid and refined by bisection to 1e-12 relative); the scenario's estimate is the
smallest over its modes. It is a linearisation about the error-free flow: a step above it makes
the errors grow; a step below it is necessary, not sufficient, for a good run.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass

import numpy as np

from twinlift.errors import StepSizeWarning

#: integrators whose step the solver adapts (no fixed-step limit)
ADAPTIVE = ("radau", "lsoda")


@dataclass(frozen=True)
class Mode:
    """One second-order mode ``e'' + k_w e' + k_q e = 0``.

    ``fields`` name the scenario fields it comes from (for messages); ``held`` is True for a
    control loop (its input is held over the step by ``rk4-zoh``), False for a plant mode.
    """

    fields: tuple[str, ...]
    k_q: float  # 1/s²
    k_w: float  # 1/s
    held: bool = True

    @property
    def eigenvalues(self) -> np.ndarray:
        """(2,) complex roots of ``s² + k_w s + k_q`` (1/s)."""
        disc = complex(self.k_w * self.k_w - 4.0 * self.k_q)
        root = np.sqrt(disc)
        return np.array([(-self.k_w + root) / 2.0, (-self.k_w - root) / 2.0])

    @property
    def rate(self) -> float:
        """``max |λ|`` (1/s)."""
        return float(np.abs(self.eigenvalues).max())

    def matrix(self) -> np.ndarray:
        """(2, 2) ``A = [[0, 1], [−k_q, −k_w]]``."""
        return np.array([[0.0, 1.0], [-self.k_q, -self.k_w]])


def rk4_polynomial(z):
    """``R(z) = 1 + z + z²/2 + z³/6 + z⁴/24`` (scalars or arrays, complex allowed)."""
    return 1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0)))


def rk4_real_axis_limit() -> float:
    """The ``x > 0`` with ``R(−x) = 1``: the real root of ``x³ − 4x² + 12x − 24`` (≈ 2.7853)."""
    roots = np.roots([1.0, -4.0, 12.0, -24.0])
    return float(roots[np.abs(roots.imag) < 1e-12].real.max())


def step_matrix(method: str, mode: Mode, h: float) -> np.ndarray:
    """(2, 2) one-step map ``S(h)`` of ``mode`` under ``method`` (see the module docstring)."""
    a = mode.matrix() * h
    eye = np.eye(2)
    if method == "euler":
        return eye + a
    if method == "rk4-zoh" and mode.held:
        kq, kw = mode.k_q, mode.k_w
        return np.array([[1.0 - 0.5 * h * h * kq, h - 0.5 * h * h * kw], [-h * kq, 1.0 - h * kw]])
    if method in ("rk4", "rk4-zoh"):
        a2 = a @ a
        return eye + a + a2 / 2.0 + a2 @ a / 6.0 + a2 @ a2 / 24.0
    raise ValueError(f"no fixed-step map for integrator {method!r}")


def spectral_radius(method: str, mode: Mode, h: float) -> float:
    """``ρ(S(h))``: for euler and rk4 from the eigenvalues ``p(hλ)`` (exact for a double root)."""
    if method == "euler":
        return float(np.abs(1.0 + h * mode.eigenvalues).max())
    if method == "rk4" or (method == "rk4-zoh" and not mode.held):
        return float(np.abs(rk4_polynomial(h * mode.eigenvalues)).max())
    s = step_matrix(method, mode, h)
    trace, det = s[0, 0] + s[1, 1], s[0, 0] * s[1, 1] - s[0, 1] * s[1, 0]
    root = np.sqrt(complex(trace * trace - 4.0 * det))
    return float(max(abs((trace + root) / 2.0), abs((trace - root) / 2.0)))


def spectral_radii(method: str, mode: Mode, h: np.ndarray) -> np.ndarray:
    """:func:`spectral_radius` at each step of ``h`` (n,), vectorised: (n,)."""
    h = np.asarray(h, dtype=float)
    if method == "euler":
        return np.abs(1.0 + h[:, None] * mode.eigenvalues[None, :]).max(axis=1)
    if method == "rk4" or (method == "rk4-zoh" and not mode.held):
        return np.abs(rk4_polynomial(h[:, None] * mode.eigenvalues[None, :])).max(axis=1)
    kq, kw = mode.k_q, mode.k_w  # the held map of step_matrix, by its trace and determinant
    s00, s01, s10, s11 = 1.0 - 0.5 * h * h * kq, h - 0.5 * h * h * kw, -h * kq, 1.0 - h * kw
    trace, det = s00 + s11, s00 * s11 - s01 * s10
    root = np.sqrt((trace * trace - 4.0 * det).astype(complex))
    return np.maximum(np.abs((trace + root) / 2.0), np.abs((trace - root) / 2.0))


@functools.lru_cache(maxsize=4096)  # modes are frozen (hashable); runs repeat the same gains
def mode_step_limit(method: str, mode: Mode) -> float:
    """The largest stable step ``h`` (s) of one mode: the first ``h`` with ``ρ(S(h)) ≥ 1``.

    A log-spaced scan over five decades around ``1/|λ|`` brackets it and finer linear scans
    refine the bracket to 1e-12 relative (all vectorised: a few hundred microseconds).
    """
    scale = 1.0 / mode.rate
    grid = scale * np.logspace(-3.0, 2.0, 501)
    unstable = np.flatnonzero(spectral_radii(method, mode, grid) >= 1.0)
    if unstable.size == 0:
        return math.inf
    if unstable[0] == 0:  # unstable at any resolvable step (e.g. euler on an undamped mode)
        return 0.0
    hi = grid[unstable[0]]
    lo = grid[unstable[0] - 1]
    while hi - lo > 1e-12 * hi:  # refine the bracket 100-fold per pass (about six passes)
        fine = np.linspace(lo, hi, 101)
        k = int(np.flatnonzero(spectral_radii(method, mode, fine) >= 1.0)[0])
        lo, hi = fine[k - 1], fine[k]
    return float(lo)


def closed_loop_modes(scenario) -> list[Mode]:
    """The modes of a scenario's closed loop: controller loops, attitude layer, cable stretch."""
    g = scenario.gains
    modes = [Mode(("gains.k_x", "gains.k_v"), g.k_x, g.k_v),
             Mode(("gains.k_qr", "gains.k_wr"), g.k_qr, g.k_wr),
             Mode(("gains.k_q1", "gains.k_w1"), g.k_q1, g.k_w1),
             Mode(("gains.k_q2", "gains.k_w2"), g.k_q2, g.k_w2)]
    p = scenario.params
    if scenario.attitude.enabled:
        att = scenario.attitude
        j_min = float(np.linalg.eigvalsh(np.array(p.J_Q, dtype=float)).min())
        modes.append(Mode(("attitude.k_R", "attitude.k_Omega", "attitude.eps_R", "params.J_Q"),
                          att.k_R / (att.eps_R**2 * j_min), att.k_Omega / (att.eps_R * j_min)))
    if scenario.model == "elastic":
        k, c = scenario.cable.stiffness_and_damping(p.m_Q)
        a_max = 1.0 / p.m_Q + 2.0 / p.m_r + 2.0 * p.L_r**2 / p.rod_inertia
        fields = (("cable.stiffness", "cable.damping") if scenario.cable.stiffness is not None
                  else ("cable.kbar", "cable.cbar", "cable.eps"))
        modes.append(Mode(fields, a_max * k, a_max * c, held=False))
    return modes


@dataclass(frozen=True)
class StepEstimate:
    """The stability estimate of a scenario: the step limit (s) and the mode that sets it."""

    method: str
    limit: float  # s
    mode: Mode

    def describe(self, dt: float) -> str:
        """The warning text for a step ``dt`` (s) above the limit."""
        return (f"solver.dt = {dt:.6g} s exceeds the stability estimate {self.limit:.3g} s of "
                f"{self.method} on this closed loop (limiting mode |λ| = {self.mode.rate:.3g} 1/s "
                f"from {', '.join(self.mode.fields)}; see twinlift.stability)")

    def hint(self, dt: float) -> str:
        """The note appended to a fatal event's message."""
        return f"(solver.dt = {dt:.6g} s is beyond the stability estimate {self.limit:.3g} s)"


def step_estimate(scenario) -> StepEstimate | None:
    """The smallest step limit over the modes of ``scenario`` (None for adaptive integrators)."""
    method = scenario.solver.integrator
    if method in ADAPTIVE:
        return None
    limits = [(mode_step_limit(method, mode), mode) for mode in closed_loop_modes(scenario)]
    limit, mode = min(limits, key=lambda pair: pair[0])
    return StepEstimate(method, limit, mode)


def check_step(scenario, stacklevel: int = 3) -> str | None:
    """Warn (:class:`StepSizeWarning`) if ``solver.dt`` exceeds the estimate; return the hint.

    The hint (None when the step is within the estimate) is meant for the message of a fatal
    event that ends such a run.
    """
    estimate = step_estimate(scenario)
    dt = scenario.solver.dt
    if estimate is None or dt <= estimate.limit:
        return None
    warnings.warn(estimate.describe(dt), StepSizeWarning, stacklevel=stacklevel)
    return estimate.hint(dt)
