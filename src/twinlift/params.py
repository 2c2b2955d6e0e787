"""Physical parameters and controller gains: frozen, validated, units in the field docs.

``PhysicalParams`` is the static model of ``equations.md`` §1; ``Gains`` the six (eight, with
per-cable values) gains of §4. Both convert to the flat arrays the kernels take
(:mod:`twinlift.layout`).
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from twinlift.layout import GAIN_FIELDS, GAIN_SIZE, PARAM_FIELDS, PARAM_SIZE

#: a real number given as a number (strings and booleans are rejected), finite
Real = Annotated[float, Field(strict=True)]
PositiveReal = Annotated[float, Field(strict=True, gt=0.0)]
NonNegativeReal = Annotated[float, Field(strict=True, ge=0.0)]
Vec3 = tuple[Real, Real, Real]


def _nonzero(v: tuple[float, float, float]) -> tuple[float, float, float]:
    if float(np.linalg.norm(v)) == 0.0:
        raise ValueError("a direction is required here: the vector must be nonzero")
    return v


#: a nonzero 3-vector (a direction; normalised where it is used)
Direction = Annotated[Vec3, AfterValidator(_nonzero)]


class Frozen(BaseModel):
    """Base of every configuration model: immutable, unknown keys rejected, finite numbers only."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _spd_matrix(m: tuple[Vec3, Vec3, Vec3]) -> tuple[Vec3, Vec3, Vec3]:
    a = np.array(m, dtype=float)
    if not np.allclose(a, a.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(a).max())):
        raise ValueError("must be symmetric")
    if np.linalg.eigvalsh(a).min() <= 0.0:
        raise ValueError("must be positive definite")
    return m


PAPER_J_Q = ((0.082, 0.0, 0.0), (0.0, 0.0845, 0.0), (0.0, 0.0, 0.1377))


class PhysicalParams(Frozen):
    """Physical parameters (SI units), ``equations.md`` §1.

    ``J_r`` is the rod's transverse moment of inertia about its **centre**; omitted, it is that
    of a uniform thin rod, ``m_r L_r²/3``. The paper's equations correspond to
    ``J_r = (2/3) m_r L_r²`` (errata E1–E3).
    """

    m_Q: PositiveReal = Field(description="mass of each quadrotor, kg")
    m_r: PositiveReal = Field(description="rod mass, kg")
    L_r: PositiveReal = Field(description="HALF length of the rod, m")
    L_c: PositiveReal = Field(description="cable rest length, m")
    J_r: PositiveReal | None = Field(None, description="rod inertia about its centre, kg m^2")
    J_Q: Annotated[tuple[Vec3, Vec3, Vec3], AfterValidator(_spd_matrix)] = Field(
        PAPER_J_Q, description="quadrotor inertia (body frame), kg m^2, symmetric positive definite")
    g: NonNegativeReal = Field(9.81, description="gravitational acceleration, m/s^2")

    @property
    def rod_inertia(self) -> float:
        """``J_r`` (kg m²), resolved to ``m_r L_r²/3`` when not given."""
        return self.J_r if self.J_r is not None else self.m_r * self.L_r**2 / 3.0

    @property
    def j_r(self) -> float:
        """``J_r / L_r`` (kg m), the coefficient of the reduced rod-attitude equation (E3)."""
        return self.rod_inertia / self.L_r

    def to_array(self) -> np.ndarray:
        """(6,) array in the kernel layout ``P_*``."""
        out = np.empty(PARAM_SIZE)
        values = {"m_Q": self.m_Q, "m_r": self.m_r, "L_r": self.L_r, "L_c": self.L_c,
                  "J_r": self.rod_inertia, "g": self.g}
        for name, index in PARAM_FIELDS.items():
            out[index] = values[name]
        return out


class Gains(Frozen):
    """Controller gains of ``equations.md`` §4 (per cable for ``k_qj, k_wj``); all must be > 0."""

    k_x: PositiveReal = Field(description="rod position gain, 1/s^2")
    k_v: PositiveReal = Field(description="rod velocity gain, 1/s")
    k_qr: PositiveReal = Field(description="rod attitude gain, 1/s^2")
    k_wr: PositiveReal = Field(description="rod angular-velocity gain, 1/s")
    k_q1: PositiveReal = Field(description="cable 1 direction gain, 1/s^2")
    k_q2: PositiveReal = Field(description="cable 2 direction gain, 1/s^2")
    k_w1: PositiveReal = Field(description="cable 1 angular-velocity gain, 1/s")
    k_w2: PositiveReal = Field(description="cable 2 angular-velocity gain, 1/s")

    def to_array(self) -> np.ndarray:
        """(8,) array in the kernel layout ``G_*``."""
        out = np.empty(GAIN_SIZE)
        for name, index in GAIN_FIELDS.items():
            out[index] = getattr(self, name)
        return out
