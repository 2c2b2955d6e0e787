"""One closed-loop time step: ``euler``, ``rk4-zoh`` and ``rk4``, each followed by a retraction.

* ``euler`` — explicit Euler with the control held over the step (the paper's method); order 1.
* ``rk4-zoh`` — classical RK4 on the plant with the control computed at the start of the step and
  held (zero-order hold, a digital controller); order 1 in the closed loop, since the held input
  differs from the continuous one by O(h).
* ``rk4`` — RK4 on the closed loop, the controller re-evaluated at every stage with the reference
  at ``t``, ``t + h/2``, ``t + h``; order 4 (the continuous-time closed loop).

After every step the unit vectors are renormalised and the angular velocities projected onto
their tangent planes (``docs/equations.md`` §2, §8): ``|q| − 1`` and ``ω·q`` stay at round-off. The
projection perturbs the step by O(h^{p+1}) only, so each method keeps its order.
"""

from __future__ import annotations

from numba import njit

from twinlift.control.geometric import control_terms
from twinlift.geometry import retract_sphere_pair
from twinlift.layout import INT_EULER, INT_RK4_ZOH, Q_1, Q_2, Q_R, STATE_SIZE, W_1, W_2, W_R
from twinlift.models.reduced import reduced_rhs_disturbed, reduced_rhs_given_tensions


@njit(cache=True)
def retract(x):
    """Put a reduced state back on the manifold, in place (unit q's, tangent ω's)."""
    retract_sphere_pair(x, Q_R, W_R)
    retract_sphere_pair(x, Q_1, W_1)
    retract_sphere_pair(x, Q_2, W_2)


@njit(cache=True)
def _stage_control(x, xd, qd, i, p_ctrl, gains, ff_mode):
    terms = control_terms(x, xd[i], qd[i], p_ctrl, gains, ff_mode)
    return terms.C1.u, terms.C2.u


@njit(cache=True)
def closed_loop_step(method, x, i_ref, dt, xd, qd, dist, p_ctrl, p_plant, gains, ff_mode, u_1,
                     u_2, T_1, T_2, work, x_next):
    """Advance ``x`` (24,) by ``dt`` into ``x_next`` (24,) and retract it.

    ``u_1, u_2`` are the controls already computed at ``x`` and ``T_1, T_2`` the plant's tensions
    for them (every method uses both for the first stage). ``dist`` (m, 4, 3) holds the §6
    disturbances on the same grid as the reference. For ``rk4`` and ``rk4-zoh`` the reference and
    disturbance arrays are sampled on the half-step grid and ``i_ref`` is the index of ``t``;
    ``i_ref + 1`` is ``t + h/2`` and ``i_ref + 2`` is ``t + h``.
    ``work`` is (5, 24) scratch: four stage slopes and one stage state.
    """
    slopes = work[:4]
    stage = work[4]
    reduced_rhs_given_tensions(x, u_1, u_2, T_1, T_2, p_plant, dist[i_ref], slopes[0])
    if method == INT_EULER:
        for n in range(STATE_SIZE):
            x_next[n] = x[n] + dt * slopes[0, n]
    else:
        # classical RK4: stage s starts from x + c_s dt k_{s-1}, c = (1/2, 1/2, 1); one call
        # site for the controller keeps the compiled code (and its compile time) small
        for s in range(1, 4):
            c = 1.0 if s == 3 else 0.5
            for n in range(STATE_SIZE):
                stage[n] = x[n] + c * dt * slopes[s - 1, n]
            i_stage = i_ref + (2 if s == 3 else 1)
            if method != INT_RK4_ZOH:
                u_1, u_2 = _stage_control(stage, xd, qd, i_stage, p_ctrl, gains, ff_mode)
            reduced_rhs_disturbed(stage, u_1, u_2, p_plant, dist[i_stage], slopes[s])
        sixth = dt / 6.0
        for n in range(STATE_SIZE):
            x_next[n] = x[n] + sixth * (slopes[0, n] + 2.0 * slopes[1, n] + 2.0 * slopes[2, n]
                                        + slopes[3, n])
    retract(x_next)
