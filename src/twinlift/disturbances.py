"""Bounded unstructured disturbances of ``docs/equations.md`` §6, sampled on the time grid.

The disturbed reduced closed loop is::

    m_r (v̇_r + g e3) = μ_1 + μ_2 + Δx_r
    j_r ω̇_r          = q_r × (μ_2 − μ_1) + Δq_r                 (Δq_r ⊥ q_r)
    m_Q L_c ω̇_j      = m_Q q_j × (a_j) − q_j × u_j + Δq_j       (Δq_j ⊥ q_j)

``Δx_r`` is a force on the rod (N); ``Δq_r`` a torque divided by ``L_r`` (N); ``Δq_j`` acts on
cable j like a force ``q_j × Δq_j`` on quadrotor j (N). Each channel is sampled before the loop
with ``|Δ| ≤ bound``; the kernel projects it onto the tangent plane of the current unit vector
at every evaluation, which can only shrink it, so the bound and the tangency both hold at every
step.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from twinlift.params import Direction, Frozen, NonNegativeReal, PositiveReal, Real

#: channel order in the sampled array (n, 4, 3)
CHANNELS = ("rod_force", "rod_torque", "cable_1", "cable_2")


class DisturbanceChannel(Frozen):
    """One disturbance channel; ``kind = "none"`` (the default) switches it off."""

    kind: Literal["none", "constant", "sinusoidal", "random"] = Field(
        "none", description="none, constant, sinusoidal, or random piecewise-constant")
    bound: NonNegativeReal = Field(0.0, description="|Δ| ≤ bound, N")
    direction: Direction = Field((1.0, 0.0, 0.0),
                                 description="constant/sinusoidal: direction (normalised)")
    frequency: Real = Field(1.0, description="sinusoidal: angular frequency, rad/s")
    phase: Real = Field(0.0, description="sinusoidal: phase, rad")
    hold: PositiveReal = Field(0.5, description="random: hold time of each value, s")
    seed: int = Field(0, ge=0, le=2**63 - 1, strict=True,
                      description="random: seed (an integer in [0, 2^63 - 1], TOML's range)")

    def sample(self, t: np.ndarray, channel: int = 0) -> np.ndarray:
        """Values at times ``t`` (n,): (n, 3), each of norm ≤ ``bound``."""
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, 3))
        if self.kind == "none" or self.bound == 0.0:
            return out
        d = np.array(self.direction) / np.linalg.norm(self.direction)
        if self.kind == "constant":
            out[:] = self.bound * d
        elif self.kind == "sinusoidal":
            out[:] = self.bound * np.sin(self.frequency * t + self.phase)[:, None] * d
        else:
            # uniform in the ball of radius `bound`, one value per hold interval (reproducible:
            # the value of interval i depends only on the seed, the channel and i)
            interval = np.floor(t / self.hold + 1e-9).astype(np.int64)
            n_intervals = int(interval.max()) + 1 if t.size else 0
            # two streams, so that the first k values never depend on how many are drawn
            gauss = np.random.default_rng([self.seed, channel, 0]).normal(size=(n_intervals, 3))
            radius = self.bound * np.random.default_rng([self.seed, channel, 1]).uniform(
                size=n_intervals) ** (1.0 / 3.0)
            values = gauss / np.linalg.norm(gauss, axis=1, keepdims=True) * radius[:, None]
            out[:] = values[interval]
        return out


class Disturbance(Frozen):
    """The four disturbance channels of §6 (all off by default)."""

    rod_force: DisturbanceChannel = DisturbanceChannel()
    rod_torque: DisturbanceChannel = DisturbanceChannel()
    cable_1: DisturbanceChannel = DisturbanceChannel()
    cable_2: DisturbanceChannel = DisturbanceChannel()

    @property
    def active(self) -> bool:
        return any(getattr(self, c).kind != "none" and getattr(self, c).bound > 0
                   for c in CHANNELS)

    @property
    def bounds(self) -> dict[str, float]:
        """``{"rod_force": δx_r, "rod_torque": δq_r, "cable_1": δq_1, "cable_2": δq_2}`` (N)."""
        return {c: (getattr(self, c).bound if getattr(self, c).kind != "none" else 0.0)
                for c in CHANNELS}

    def sample(self, t: np.ndarray) -> np.ndarray:
        """All channels at times ``t``: (n, 4, 3) in the order of :data:`CHANNELS`."""
        t = np.asarray(t, dtype=float)
        return np.ascontiguousarray(
            np.stack([getattr(self, c).sample(t, i) for i, c in enumerate(CHANNELS)], axis=1))
