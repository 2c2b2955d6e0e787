"""Inputs of the certificate: z's layout, gains, free constants, the domain, reference bounds."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from twinlift.errors import ScenarioError
from twinlift.layout import ERROR_NAMES
from twinlift.reference import sample_reference

#: the order of the 8-vector z (and of every row/column of P_lower, P_upper, W)
Z_NAMES: tuple[str, ...] = ERROR_NAMES
EX, EV, EQR, EWR, EQ1, EW1, EQ2, EW2 = range(8)
GAIN_NAMES = ("k_x", "k_v", "k_qr", "k_wr", "k_q1", "k_q2", "k_w1", "k_w2")
FREE_NAMES = ("c_x", "c_qr", "c_q1", "c_q2")

#: β of ``|μ̃_j| ≤ β(|S| + |D|)``, from ``μ̃_j = (S ∓ D)/2`` (the paper effectively uses 1)
BETA = 0.5


# ==============================================================================================
# inputs: gains, free constants, domain, reference bounds
# ==============================================================================================


def gains_dict(gains: Any) -> dict[str, float]:
    """``{k_x, k_v, k_qr, k_wr, k_q1, k_q2, k_w1, k_w2}`` from a :class:`twinlift.params.Gains`,
    a mapping with those keys, or an (8,) array in the kernel layout."""
    if hasattr(gains, "model_dump"):
        gains = gains.model_dump()
    if isinstance(gains, dict):
        return {k: float(gains[k]) for k in GAIN_NAMES}
    arr = np.asarray(gains, dtype=float)
    if arr.shape != (8,):
        raise ScenarioError(f"gains: expected 8 values {GAIN_NAMES}, got shape {arr.shape}",
                            field="gains")
    return dict(zip(GAIN_NAMES, map(float, arr), strict=True))


@dataclass(frozen=True)
class FreeConstants:
    """The free constants of ``V``: ``c_x`` (1/s) and ``c_qr, c_q1, c_q2`` (1/s).

    ``P_lower ≻ 0`` and ``P_upper ≻ 0`` iff ``0 < c_x < √k_x`` and ``0 < c_qi < √k_qi``.
    """

    c_x: float
    c_qr: float
    c_q1: float
    c_q2: float

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}

    @classmethod
    def fraction_of_sqrt_k(cls, gains: Any, fraction: float = 0.5) -> FreeConstants:
        """``c = fraction · √k`` for each pair (a safe admissible start)."""
        g = gains_dict(gains)
        return cls(fraction * math.sqrt(g["k_x"]), fraction * math.sqrt(g["k_qr"]),
                   fraction * math.sqrt(g["k_q1"]), fraction * math.sqrt(g["k_q2"]))


def alpha_of_psi(psi: float) -> float:
    """``α = √(ψ(2 − ψ))``: the largest ``|e_q| = |q̃ × q|`` with ``Ψ = 1 − q̃·q ≤ ψ ≤ 1``."""
    psi = float(psi)
    return math.sqrt(max(0.0, psi * (2.0 - psi)))


def psi_of_alpha(alpha: float) -> float:
    """Inverse of :func:`alpha_of_psi` on ``[0, 1]``: ``ψ = 1 − √(1 − α²)``."""
    return 1.0 - math.sqrt(max(0.0, 1.0 - alpha * alpha))


@dataclass(frozen=True)
class Domain:
    """The domain D of Theorem 4.1 (E23): ``Ψ_i ≤ ψ_i`` and ``|e_x| ≤ e_x``, ``|e_v| ≤ e_v``,
    ``|e_ωr| ≤ e_wr``, ``|e_ωj| ≤ e_wj``.

    ``ψ_i ∈ [0, 1)`` (dimensionless), ``e_x`` m, ``e_v`` m/s, ``e_w*`` rad/s (``inf`` allowed:
    an unbounded component). ``|e_qi| ≤ α_i = √(ψ_i(2 − ψ_i))`` follows.
    """

    psi_r: float
    psi_1: float
    psi_2: float
    e_x: float
    e_v: float
    e_wr: float
    e_w1: float = math.inf
    e_w2: float = math.inf

    def __post_init__(self):
        for name in ("psi_r", "psi_1", "psi_2"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v < 1.0):
                raise ScenarioError(f"domain.{name} = {v!r}: must be a number in [0, 1)",
                                    field=f"domain.{name}")
        for name in ("e_x", "e_v", "e_wr", "e_w1", "e_w2"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v >= 0.0 and v == v):
                raise ScenarioError(f"domain.{name} = {v!r}: must be a number >= 0",
                                    field=f"domain.{name}")
        for name in asdict(self):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def alpha_r(self) -> float:
        return alpha_of_psi(self.psi_r)

    @property
    def alpha_1(self) -> float:
        return alpha_of_psi(self.psi_1)

    @property
    def alpha_2(self) -> float:
        return alpha_of_psi(self.psi_2)

    @classmethod
    def parse(cls, text: str) -> Domain:
        """``"psi_r,psi_q,e_x,e_v,e_w"`` (one ψ for both cables, one bound for every ``|e_ω|``)
        or all eight values ``"psi_r,psi_1,psi_2,e_x,e_v,e_wr,e_w1,e_w2"``."""
        parts = [p.strip() for p in str(text).split(",")]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise ScenarioError(f"domain = {text!r}: expected comma-separated numbers "
                                "psi_r,psi_q,e_x,e_v,e_w", field="domain") from None
        if len(values) == 5:
            psi_r, psi_q, e_x, e_v, e_w = values
            return cls(psi_r, psi_q, psi_q, e_x, e_v, e_w, e_w, e_w)
        if len(values) == 8:
            return cls(*values)
        raise ScenarioError(f"domain = {text!r}: expected 5 values psi_r,psi_q,e_x,e_v,e_w "
                            f"(or 8), got {len(values)}", field="domain")

    def scaled(self, s: float) -> Domain:
        """The template scaled by ``s``: every error bound times ``s``, and ``α_i → s α_i``
        (``ψ_i = 1 − √(1 − s²α_i²)``); requires ``s α_i < 1``."""
        alphas = [s * self.alpha_r, s * self.alpha_1, s * self.alpha_2]
        if max(alphas) >= 1.0:
            raise ValueError(f"scale {s}: s·α = {max(alphas):.4g} must stay below 1")
        return Domain(psi_of_alpha(alphas[0]), psi_of_alpha(alphas[1]), psi_of_alpha(alphas[2]),
                      s * self.e_x, s * self.e_v, s * self.e_wr, s * self.e_w1, s * self.e_w2)

    def max_scale(self) -> float:
        """The supremum of admissible scales ``s`` (``s α_i < 1``)."""
        a = max(self.alpha_r, self.alpha_1, self.alpha_2)
        return math.inf if a == 0.0 else 1.0 / a

    def contains(self, z: np.ndarray, psi: np.ndarray, rtol: float = 0.0) -> np.ndarray:
        """Whether samples lie in D: ``z`` (n, 8) norms, ``psi`` (n, 3) → (n,) bool."""
        z = np.atleast_2d(z)
        psi = np.atleast_2d(psi)
        f = 1.0 + rtol
        ok = (psi[:, 0] <= self.psi_r * f) & (psi[:, 1] <= self.psi_1 * f)
        ok &= psi[:, 2] <= self.psi_2 * f
        for i, bound in ((EX, self.e_x), (EV, self.e_v), (EWR, self.e_wr), (EW1, self.e_w1),
                         (EW2, self.e_w2)):
            ok &= z[:, i] <= bound * f
        return ok

    def as_dict(self) -> dict[str, float | None]:
        """Plain dict (``None`` for an unbounded component, so that it is valid JSON)."""
        out: dict[str, float | None] = {}
        for k, v in asdict(self).items():
            out[k] = None if math.isinf(v) else float(v)
        out.update(alpha_r=self.alpha_r, alpha_1=self.alpha_1, alpha_2=self.alpha_2)
        return out


@dataclass(frozen=True)
class ReferenceBounds:
    """Sup/inf of the reference-derived quantities on a time grid (``docs/equations.md`` §7).

    * ``A_bar = sup|x_d'' + g e3|``, ``A_min = inf|x_d'' + g e3|`` (m/s²);
    * ``jerk_bar = sup|x_d'''|`` (m/s³);
    * ``Omega_r = sup|ω̃_r|`` with ``ω̃_r = q̃_r × q̃_r'`` (rad/s), ``Omega_r_dot = sup|ω̃_r'|``
      with ``ω̃_r' = q̃_r × q̃_r''``, ``Omega_r_ddot = sup|ω̃_r''|`` with
      ``ω̃_r'' = q̃_r' × q̃_r'' + q̃_r × q̃_r'''`` (``docs/equations.md`` §4, D0).

    The sup over the grid is the sup of the sampled reference (exact for the grid the simulation
    uses; for a smooth reference it approaches the continuous sup as the grid is refined).
    """

    A_bar: float
    A_min: float
    jerk_bar: float
    Omega_r: float
    Omega_r_dot: float
    Omega_r_ddot: float

    @classmethod
    def from_reference(cls, reference, t: np.ndarray, g: float) -> ReferenceBounds:
        xd, qd = sample_reference(reference, np.asarray(t, dtype=float))
        return cls.from_samples(xd, qd, g)

    @classmethod
    def from_samples(cls, xd: np.ndarray, qd: np.ndarray, g: float) -> ReferenceBounds:
        """From sampled ``xd, qd`` (n, 5, 3) (``sample_reference``)."""
        acc = xd[:, 2] + np.array([0.0, 0.0, g])
        a = np.linalg.norm(acc, axis=1)
        w = np.cross(qd[:, 0], qd[:, 1])
        w1 = np.cross(qd[:, 0], qd[:, 2])
        w2 = np.cross(qd[:, 1], qd[:, 2]) + np.cross(qd[:, 0], qd[:, 3])
        return cls(A_bar=float(a.max()), A_min=float(a.min()),
                   jerk_bar=float(np.linalg.norm(xd[:, 3], axis=1).max()),
                   Omega_r=float(np.linalg.norm(w, axis=1).max()),
                   Omega_r_dot=float(np.linalg.norm(w1, axis=1).max()),
                   Omega_r_ddot=float(np.linalg.norm(w2, axis=1).max()))

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}


def gains_array(gains: Any) -> np.ndarray:
    """(8,) kernel-layout gains from anything :func:`gains_dict` accepts."""
    g = gains_dict(gains)
    return np.array([g[k] for k in GAIN_NAMES])
