"""Physical parameters and controller gains: frozen, validated, units in the field docs.

``PhysicalParams`` is the static model of ``docs/equations.md`` §1; ``Gains`` the six (eight, with
per-cable values) gains of §4. Both convert to the flat arrays the kernels take
(:mod:`twinlift.layout`).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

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


#: rule name -> how ``J_r`` (kg m², about the rod's centre) follows ``m_r`` and ``L_r``
ROD_INERTIA_RULES = {
    "uniform": "uniform thin rod m_r L_r^2/3",
    "paper": "paper coefficient (2/3) m_r L_r^2",
}


def rod_inertia_by_rule(rule: str, m_r, L_r):
    """``J_r`` (kg m²) of a rule from ``m_r`` (kg) and the HALF length ``L_r`` (m).

    Floats or arrays of one shape (a sweep's per-sample rows). The operations and their order
    are those the presets have always used (``m_r * L_r**2 / 3.0`` and
    ``(2.0 / 3.0) * m_r * L_r**2``), so the preset values are the same floats, bit for bit.
    """
    if rule == "uniform":
        return m_r * L_r**2 / 3.0
    if rule == "paper":
        return (2.0 / 3.0) * m_r * L_r**2
    raise ValueError(f"unknown rod-inertia rule {rule!r}; allowed: "
                     f"{', '.join(repr(r) for r in ROD_INERTIA_RULES)}")


class PhysicalParams(Frozen):
    """Physical parameters (SI units), ``docs/equations.md`` §1.

    ``J_r`` is the rod's transverse moment of inertia about its **centre**. Given, it is used as
    is; omitted, it follows ``m_r`` and ``L_r`` by ``J_r_rule``: ``"uniform"`` (the default), the
    uniform thin rod's ``m_r L_r²/3``, or ``"paper"``, the coefficient the paper's equations
    use, ``(2/3) m_r L_r²`` (errata E1–E3). So a copy with another ``m_r`` (or a sweep of it)
    keeps a consistent inertia unless ``J_r`` is pinned explicitly.
    """

    m_Q: PositiveReal = Field(description="mass of each quadrotor, kg")
    m_r: PositiveReal = Field(description="rod mass, kg")
    L_r: PositiveReal = Field(description="HALF length of the rod, m")
    L_c: PositiveReal = Field(description="cable rest length, m")
    J_r_rule: Literal["uniform", "paper"] = Field(
        "uniform", description="J_r when not given: uniform = m_r L_r^2/3, paper = (2/3) m_r "
                               "L_r^2 (errata E1-E3)")
    J_r: PositiveReal | None = Field(
        None, description="rod inertia about its centre, kg m^2 (given: overrides J_r_rule)")
    J_Q: Annotated[tuple[Vec3, Vec3, Vec3], AfterValidator(_spd_matrix)] = Field(
        PAPER_J_Q, description="quadrotor inertia (body frame), kg m^2, symmetric positive definite"
                               " (a rigid body: J1 + J2 >= J3)")
    g: NonNegativeReal = Field(9.81, description="gravitational acceleration, m/s^2",
                               json_schema_extra={"reason": "gravity is -g e3 by convention"})

    @property
    def rod_inertia(self) -> float:
        """``J_r`` (kg m²): the given value, else ``J_r_rule`` applied to ``m_r, L_r``."""
        if self.J_r is not None:
            return self.J_r
        return rod_inertia_by_rule(self.J_r_rule, self.m_r, self.L_r)

    @property
    def rod_inertia_origin(self) -> str:
        """Where :attr:`rod_inertia` comes from: ``"given"`` or the rule's formula in words."""
        return "given" if self.J_r is not None else ROD_INERTIA_RULES[self.J_r_rule]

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


class ControllerParams(Frozen):
    """The parameters the controller believes, where they differ from the plant's ``[params]``.

    Every field is optional: a field not given is the plant's. So ``[controller.params]`` with
    ``m_r = 0.6`` is a controller designed for a 0.6 kg rod flying the plant's rod (a
    plant-controller mismatch). ``J_r`` follows the merged ``m_r``, ``L_r`` and ``J_r_rule``
    unless it is given (here or, pinned, in the plant's ``[params]``). The attitude layer uses
    the plant's ``J_Q``.
    """

    m_Q: PositiveReal | None = Field(None, description="mass of each quadrotor, kg")
    m_r: PositiveReal | None = Field(None, description="rod mass, kg")
    L_r: PositiveReal | None = Field(None, description="HALF length of the rod, m")
    L_c: PositiveReal | None = Field(None, description="cable rest length, m")
    J_r_rule: Literal["uniform", "paper"] | None = Field(
        None, description="J_r when not given: uniform = m_r L_r^2/3, paper = (2/3) m_r L_r^2")
    J_r: PositiveReal | None = Field(None, description="rod inertia about its centre, kg m^2")
    g: NonNegativeReal | None = Field(None, description="gravitational acceleration, m/s^2")

    def resolve(self, plant: PhysicalParams) -> PhysicalParams:
        """The controller's full parameter set: the plant's, with the given fields replaced."""
        given = self.model_dump(exclude_none=True)
        return PhysicalParams.model_validate({**plant.model_dump(), **given})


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
