"""Helpers shared by the spline and data references: time checks, derivatives of c/|c|."""

from __future__ import annotations

import math

import numpy as np


def strictly_increasing(name: str, times) -> None:
    steps = np.diff(np.asarray(times, dtype=float))
    if steps.size and not np.all(steps > 0.0):
        k = int(np.argmax(~(steps > 0.0)))
        raise ValueError(f"{name} must be strictly increasing: {name}[{k}] = {times[k]} is "
                         f"followed by {name}[{k + 1}] = {times[k + 1]}")


def normalised_derivatives(c: np.ndarray) -> np.ndarray:
    """Derivatives 0..K of ``n = c/|c|`` from those of ``c`` (n, K+1, 3), exactly.

    With ``ρ = |c|``: ``(ρ²)^(k) = Σ_j C(k,j) c^(j)·c^(k−j)`` gives
    ``ρ^(k) = [(c·c)^(k) − Σ_{j=1}^{k−1} C(k,j) ρ^(j) ρ^(k−j)] / (2ρ)``, and ``c = ρ n`` gives
    ``n^(k) = [c^(k) − Σ_{j=1}^{k} C(k,j) ρ^(j) n^(k−j)] / ρ`` (Leibniz).
    """
    K = c.shape[1] - 1
    rho = np.zeros(c.shape[:2])
    rho[:, 0] = np.linalg.norm(c[:, 0], axis=1)
    n = np.zeros_like(c)
    n[:, 0] = c[:, 0] / rho[:, :1]
    for k in range(1, K + 1):
        cc = sum(math.comb(k, j) * np.einsum("ni,ni->n", c[:, j], c[:, k - j])
                 for j in range(k + 1))
        cross = sum((math.comb(k, j) * rho[:, j] * rho[:, k - j] for j in range(1, k)),
                    np.zeros(c.shape[0]))
        rho[:, k] = (cc - cross) / (2.0 * rho[:, 0])
        acc = c[:, k].copy()
        for j in range(1, k + 1):
            acc -= math.comb(k, j) * rho[:, j, None] * n[:, k - j]
        n[:, k] = acc / rho[:, :1]
    return n
