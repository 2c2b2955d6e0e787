"""Physical parameters and controller gains: frozen, validated, units in the field docs.

``PhysicalParams`` is the static model of ``docs/equations.md`` §1; ``Gains`` the six (eight, with
per-cable values) gains of §4. Both convert to the flat arrays the kernels take
(:mod:`twinlift.layout`).
"""

from __future__ import annotations

import math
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
    length = math.sqrt(math.fsum(c * c for c in v))  # overflows to inf, underflows to 0
    if length == 0.0:
        raise ValueError("a direction is required here: the vector must be nonzero "
                         "(its length is 0 in floating point)")
    if not math.isfinite(length):
        raise ValueError("a direction is required here: its length overflows to inf; give a "
                         "vector of moderate size (it is normalised where it is used)")
    return v


#: a nonzero 3-vector (a direction; normalised where it is used)
Direction = Annotated[Vec3, AfterValidator(_nonzero)]


def _unicode_text(v: str) -> str:
    try:
        v.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise ValueError(f"not valid Unicode text: a lone surrogate {v[exc.start]!r} at index "
                         f"{exc.start} cannot be written to a TOML (UTF-8) file") from None
    return v


#: free text that a TOML (UTF-8) file can hold
Text = Annotated[str, AfterValidator(_unicode_text)]


def _run_name(v: str) -> str:
    v = _unicode_text(v)
    why = "must be a plain folder name (it names the output folder out/<name>)"
    if not v.strip():
        raise ValueError(f"{why}: it is empty")
    bad = [c for c in v if c in '/\\:*?"<>|' or ord(c) < 32 or ord(c) == 127]
    if bad:
        raise ValueError(f"{why}: {bad[0]!r} is not allowed (nor / \\ : * ? \" < > | or control "
                         "characters)")
    if v in (".", "..") or v != v.strip():
        raise ValueError(f"{why}: not '.' or '..', and no leading or trailing spaces")
    return v


#: the name of a run: also the name of its output folder, so a plain file name
RunName = Annotated[str, AfterValidator(_run_name)]


class Frozen(BaseModel):
    """Base of every configuration model: immutable, unknown keys rejected, finite numbers only."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _spd_matrix(m: tuple[Vec3, Vec3, Vec3]) -> tuple[Vec3, Vec3, Vec3]:
    """An inertia matrix: symmetric, positive definite, principal moments of a rigid body."""
    a = np.array(m, dtype=float)
    scale_ = float(np.abs(a).max())
    if scale_ == 0.0:
        raise ValueError("must be positive definite (got the zero matrix)")
    asym = np.abs(a - a.T)
    i, j = np.unravel_index(int(np.argmax(asym)), asym.shape)
    if asym[i, j] > 1e-12 * scale_:
        raise ValueError(f"must be symmetric: [{i}][{j}] = {float(a[i, j])!r} but [{j}][{i}] = "
                         f"{float(a[j, i])!r}")
    moments = np.linalg.eigvalsh(0.5 * (a + a.T))
    if moments.min() <= 0.0:
        raise ValueError(f"must be positive definite: its smallest eigenvalue is "
                         f"{moments.min():.6g}")
    # a rigid body's principal moments obey J1 + J2 >= J3 (MuJoCo checks the same); allow
    # round-off, so that a flat plate (J1 + J2 = J3 exactly) passes
    if moments[0] + moments[1] < moments[2] * (1.0 - 1e-9):
        raise ValueError(f"principal moments {moments[0]:.6g}, {moments[1]:.6g}, {moments[2]:.6g} "
                         "violate the triangle inequality J1 + J2 >= J3 of every rigid body")
    return m


PAPER_J_Q = ((0.082, 0.0, 0.0), (0.0, 0.0845, 0.0), (0.0, 0.0, 0.1377))


class PhysicalParams(Frozen):
    """Physical parameters (SI units), ``docs/equations.md`` §1.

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
        PAPER_J_Q, description="quadrotor inertia (body frame), kg m^2, symmetric positive definite"
                               " (a rigid body: J1 + J2 >= J3)")
    g: NonNegativeReal = Field(9.81, description="gravitational acceleration, m/s^2",
                               json_schema_extra={"reason": "gravity is -g e3 by convention"})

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


#: why every gain must be positive (appended to the error message of a gain <= 0)
GAIN_REASON = ("to first order each error obeys e'' + k_w e' + k_q e = 0 (docs/equations.md §4), "
               "exponentially stable only for positive gains")


def _gain(description: str):
    return Field(description=description, json_schema_extra={"reason": GAIN_REASON})


class Gains(Frozen):
    """Controller gains of ``docs/equations.md`` §4 (per cable for ``k_qj, k_wj``); all must be > 0.

    Positivity is the whole admissible range here: the closed-loop error of each subsystem is,
    to first order, ``ë + k_w ė + k_q e = 0``, Hurwitz exactly when both gains are positive.
    Conditions that a *certificate* needs on top (Theorem 4.1's constants, e.g. ``c < √k``) are
    checked by ``twinlift certify``, not here: a scenario may be run without being certified.
    """

    k_x: PositiveReal = _gain("rod position gain, 1/s^2")
    k_v: PositiveReal = _gain("rod velocity gain, 1/s")
    k_qr: PositiveReal = _gain("rod attitude gain, 1/s^2")
    k_wr: PositiveReal = _gain("rod angular-velocity gain, 1/s")
    k_q1: PositiveReal = _gain("cable 1 direction gain, 1/s^2")
    k_q2: PositiveReal = _gain("cable 2 direction gain, 1/s^2")
    k_w1: PositiveReal = _gain("cable 1 angular-velocity gain, 1/s")
    k_w2: PositiveReal = _gain("cable 2 angular-velocity gain, 1/s")

    def to_array(self) -> np.ndarray:
        """(8,) array in the kernel layout ``G_*``."""
        out = np.empty(GAIN_SIZE)
        for name, index in GAIN_FIELDS.items():
            out[index] = getattr(self, name)
        return out
