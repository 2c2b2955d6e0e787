"""Static feasibility of a set-up: what the vehicle must produce at rest, against its limits.

Before a run, :func:`static_problems` compares the thrust each quadrotor needs to hold itself and
its share of the rod at rest, ``(m_Q + m_r/2) g`` (N, the reduced model's hover, docs/equations.md
§3), with what ``[vehicle]`` lets it produce: ``vehicle.thrust_max``, and with
``[vehicle.rotors]`` four rotors at ``speed_max``, ``4 k_f ω_max²``. A set-up below either cannot
hover: before this check, ``vehicle.thrust_max = 5`` on ``paper`` (hover needs 9.86 N) ran for
18 s while the rod fell 1000 m. :func:`warn_if_infeasible` warns
(:class:`twinlift.InfeasibleSetupWarning`) once per call of ``simulate`` / ``simulate_batch``,
naming the field, and ``twinlift scenario check`` reports the margins.
"""

from __future__ import annotations

import warnings

from twinlift.errors import InfeasibleSetupWarning


def hover_thrust(scenario) -> float:
    """``(m_Q + m_r/2) g`` (N): each quadrotor's thrust at rest with the rod hanging level."""
    p = scenario.params
    return (p.m_Q + 0.5 * p.m_r) * p.g


def thrust_limits(scenario) -> dict[str, float]:
    """The largest thrust magnitude each limit of ``[vehicle]`` allows (N), by field."""
    vehicle = scenario.vehicle
    limits = {}
    if vehicle.thrust_max is not None:
        limits["vehicle.thrust_max"] = float(vehicle.thrust_max)
    rotors = vehicle.rotors
    if rotors is not None:
        limits["vehicle.rotors.speed_max"] = 4.0 * rotors.thrust_coefficient * rotors.speed_max ** 2
    return limits


def radii_of_gyration(params) -> tuple[float, float, float]:
    """``sqrt(J_i / m_Q)`` (m) of the quadrotor's principal moments ``J_i`` (ascending): the
    distance from each principal axis at which all of ``m_Q`` would give ``J_Q``.

    A body has no mass farther from an axis than its farthest point, so a frame whose mass lies
    within radius ``r`` of its yaw axis has ``sqrt(J_zz/m_Q) <= r``. The paper's ``J_Q`` with
    ``m_Q = 0.755`` kg gives 0.33, 0.33 and 0.43 m: the inertia of a 4.34-kg vehicle with arms of
    0.315 m (erratum E32, ``docs/errata.md``).
    """
    import numpy as np

    moments = np.linalg.eigvalsh(np.asarray(params.J_Q, dtype=float))
    return tuple(float(np.sqrt(j / params.m_Q)) for j in moments)


def inertia_problems(scenario) -> list[str]:
    """With ``[vehicle.rotors]``: a yaw radius of gyration beyond the rotors' arm, which no rigid
    frame of mass ``m_Q`` and that size has (rotors and motors sit at the arm's end; the
    propellers add little mass beyond it); empty otherwise."""
    rotors = scenario.vehicle.rotors
    if rotors is None:
        return []
    radius = radii_of_gyration(scenario.params)[-1]
    if radius <= rotors.arm_length:
        return []
    return [f"params.J_Q: sqrt(J_zz / m_Q) = {radius:.3g} m exceeds vehicle.rotors.arm_length = "
            f"{rotors.arm_length:.3g} m: no frame of m_Q = {scenario.params.m_Q:.4g} kg that "
            "size has this inertia (docs/errata.md, E32)"]


def hover_margins(scenario) -> dict[str, float]:
    """Each thrust limit over the hover thrust (1 = exactly enough; below 1: cannot hover)."""
    need = hover_thrust(scenario)
    return {field: limit / need for field, limit in thrust_limits(scenario).items()}


def static_problems(scenario) -> list[str]:
    """One message per limit of ``[vehicle]`` below what the set-up needs at rest (empty: none)."""
    need = hover_thrust(scenario)
    return [f"{field} allows {limit:.4g} N, below the {need:.4g} N each quadrotor needs to hold "
            f"itself and half the rod ((m_Q + m_r/2) g): the vehicle cannot hover"
            for field, limit in thrust_limits(scenario).items() if limit < need]


def warn_if_infeasible(scenario, stacklevel: int = 3) -> list[str]:
    """Warn (:class:`twinlift.InfeasibleSetupWarning`) for each of :func:`static_problems`;
    returns them."""
    problems = static_problems(scenario)
    for problem in problems:
        warnings.warn(problem, InfeasibleSetupWarning, stacklevel=stacklevel)
    return problems
