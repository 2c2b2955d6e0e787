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
from numba import njit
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

    def sample(self, t: np.ndarray, channel: int = 0, realisation: int = 0) -> np.ndarray:
        """Values at times ``t`` (n,): (n, 3), each of norm ≤ ``bound``.

        A ``random`` channel is uniform in the ball of radius ``bound``, one value per hold
        interval, from the counter-based stream of ``(realisation, seed, channel, interval)``
        (:func:`random_ball_value`): the value of an interval depends on nothing else, and it
        is the value the batch kernel computes for a sample with ``disturbance.seed =
        realisation``.
        """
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
            out[:] = random_disturbance_samples(realisation, self.seed, channel, t, self.hold,
                                                self.bound)
        return out


class Disturbance(Frozen):
    """The four disturbance channels of §6 (all off by default)."""

    rod_force: DisturbanceChannel = DisturbanceChannel()
    rod_torque: DisturbanceChannel = DisturbanceChannel()
    cable_1: DisturbanceChannel = DisturbanceChannel()
    cable_2: DisturbanceChannel = DisturbanceChannel()
    seed: int = Field(0, ge=0, le=2**63 - 1, strict=True,
                      description="realisation of the random channels (a sweep draws one per "
                                  "sample and writes it here in its worst cases)")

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
        if not self.active:  # every channel zero: no per-channel arrays to stack
            return np.zeros((t.size, len(CHANNELS), 3))
        return np.ascontiguousarray(
            np.stack([getattr(self, c).sample(t, i, self.seed) for i, c in enumerate(CHANNELS)],
                     axis=1))


# ------------------------------------------------------------------------------------------------
# counter-based random numbers (one definition, used here and inside the batch kernel)
# ------------------------------------------------------------------------------------------------


@njit(cache=True, nogil=True)
def splitmix64(z):
    """SplitMix64 finaliser of a ``uint64`` (Steele, Lea & Flood 2014): a bijective 64-bit mix."""
    z = z + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, nogil=True)
def counter_key(a, b, c, d):
    """A 64-bit key from four non-negative integers: nested SplitMix64 (order matters)."""
    h = splitmix64(np.uint64(a))
    h = splitmix64(h ^ np.uint64(b))
    h = splitmix64(h ^ np.uint64(c))
    return splitmix64(h ^ np.uint64(d))


@njit(cache=True, nogil=True)
def counter_uniform(key, k):
    """The k-th uniform double in [0, 1) of the stream ``key`` (53 random bits)."""
    return float(splitmix64(key ^ np.uint64(k)) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


# ------------------------------------------------------------------------------------------------
# the one realisation of a random channel (simulate, batches and sweeps alike)
# ------------------------------------------------------------------------------------------------

_BALL_ATTEMPTS = 64  # P(64 rejections) = 0.48^64 ≈ 4e-21


@njit(cache=True, nogil=True)
def random_ball_value(seed, channel_seed, channel, interval, bound):
    """Value (3-tuple, ``|·| ≤ bound``) of a random channel on one hold interval.

    Uniform in the ball of radius ``bound``: rejection sampling of ``2U − 1`` in the cube from
    the stream ``counter_key(seed, channel_seed, channel, interval)``.
    """
    key = counter_key(seed, channel_seed, channel, interval)
    for attempt in range(_BALL_ATTEMPTS):
        c0 = 2.0 * counter_uniform(key, 3 * attempt) - 1.0
        c1 = 2.0 * counter_uniform(key, 3 * attempt + 1) - 1.0
        c2 = 2.0 * counter_uniform(key, 3 * attempt + 2) - 1.0
        if c0 * c0 + c1 * c1 + c2 * c2 <= 1.0:
            return bound * c0, bound * c1, bound * c2
    return 0.0, 0.0, 0.0


@njit(cache=True, nogil=True)
def hold_interval(t, hold):
    """Index of the hold interval of time t, as ``DisturbanceChannel.sample`` computes it."""
    return np.int64(np.floor(t / hold + 1e-9))


@njit(cache=True)
def _random_samples_into(seed, channel_seed, channel, t, hold, bound, out):
    for n in range(t.size):
        v = random_ball_value(seed, channel_seed, channel, hold_interval(t[n], hold), bound)
        out[n, 0] = v[0]
        out[n, 1] = v[1]
        out[n, 2] = v[2]


def random_disturbance_samples(seed: int, channel_seed: int, channel: int, t: np.ndarray,
                               hold: float, bound: float) -> np.ndarray:
    """The per-sample random channel at times ``t`` (n,), as the kernel computes it: (n, 3) N."""
    t = np.ascontiguousarray(t, dtype=float)
    out = np.empty((t.size, 3))
    _random_samples_into(np.int64(seed), np.int64(channel_seed), np.int64(channel), t,
                         float(hold), float(bound), out)
    return out
