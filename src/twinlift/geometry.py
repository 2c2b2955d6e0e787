"""Geometry of S² and SO(3): hat/vee, projections, normalisation, exponential maps.

Two flavours of every operation:

* **3-tuples** ``(x, y, z)`` of floats for the compiled kernels: Numba keeps them in registers,
  so the controller and the plants allocate nothing per step;
* **arrays** (``hat``, ``vee``, ``so3_exp``, ...) for Python-level code and tests.

Conventions (``docs/equations.md`` §0): ``hat(a) b = a × b``; for a unit ``q``,
``Π_q = I − q qᵀ = −hat(q)²`` projects onto the tangent plane ``T_q S²``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# ----------------------------------------------------------------------------------------------
# 3-tuple arithmetic for kernels
# ----------------------------------------------------------------------------------------------


@njit(cache=True)
def vec(a, i):
    """The 3-tuple ``a[i:i+3]`` of a flat array."""
    return (a[i], a[i + 1], a[i + 2])


@njit(cache=True)
def store(a, i, v):
    """Write the 3-tuple ``v`` into ``a[i:i+3]``."""
    a[i] = v[0]
    a[i + 1] = v[1]
    a[i + 2] = v[2]


@njit(cache=True)
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True)
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True)
def scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@njit(cache=True)
def axpy(s, a, b):
    """``s a + b``."""
    return (s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2])


@njit(cache=True)
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True)
def norm(a):
    return np.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@njit(cache=True)
def tangent(q, v):
    """``Π_q v = v − (q·v) q = −hat(q)² v``: the part of ``v`` tangent to the sphere at unit
    ``q``."""
    return axpy(-dot(q, v), q, v)


@njit(cache=True)
def unit(a):
    """``a / |a|``; NaN for the zero vector, which has no direction (a run that reaches one,
    e.g. a desired attitude from a vanishing thrust, stops at the next non-finite check instead
    of raising ZeroDivisionError out of the compiled loop)."""
    n = norm(a)
    if n == 0.0:
        return (np.nan, np.nan, np.nan)
    return scale(1.0 / n, a)


# ----------------------------------------------------------------------------------------------
# in-place manifold maintenance on flat state arrays
# ----------------------------------------------------------------------------------------------


@njit(cache=True)
def retract_sphere_pair(x, iq, iw):
    """Normalise the unit vector ``x[iq:iq+3]`` and project ``x[iw:iw+3]`` onto its tangent plane.

    Applied after every integration step so that ``|q| = 1`` and ``ω·q = 0`` hold to round-off
    (``docs/equations.md`` §2, §8).
    """
    q = unit(vec(x, iq))
    store(x, iq, q)
    store(x, iw, tangent(q, vec(x, iw)))


# ----------------------------------------------------------------------------------------------
# array flavour
# ----------------------------------------------------------------------------------------------


def hat(v):
    """Skew matrix of a 3-vector, ``hat(v) @ b == np.cross(v, b)``. ``v``: (..., 3) ->
    (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def vee(m):
    """Inverse of :func:`hat` on the skew part: (..., 3, 3) -> (..., 3)."""
    m = np.asarray(m, dtype=float)
    return 0.5 * np.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]],
        axis=-1,
    )


def project_tangent(q, v):
    """``Π_q v`` for unit ``q`` (arrays of shape (..., 3))."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    return v - np.sum(q * v, axis=-1, keepdims=True) * q


def normalize(v):
    """``v / |v|``; raises ``ValueError`` for a zero vector (a direction is undefined)."""
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n == 0.0) or not np.all(np.isfinite(n)):
        raise ValueError("cannot normalise a zero or non-finite vector")
    return v / n


@njit(cache=True)
def _sinc_and_cosc(theta):
    """``sin θ/θ`` and ``(1 − cos θ)/θ²``, by Taylor series near 0 (no cancellation)."""
    if theta < 1e-4:
        t2 = theta * theta
        return 1.0 - t2 / 6.0 + t2 * t2 / 120.0, 0.5 - t2 / 24.0 + t2 * t2 / 720.0
    return np.sin(theta) / theta, (1.0 - np.cos(theta)) / (theta * theta)


@njit(cache=True)
def rotate_about(w, v):
    """``exp(hat(w)) v`` (Rodrigues) for 3-tuples: rotate ``v`` by the angle ``|w|`` about ``w``."""
    a, b = _sinc_and_cosc(norm(w))
    wxv = cross(w, v)
    return add(v, add(scale(a, wxv), scale(b, cross(w, wxv))))


@njit(cache=True)
def _so3_exp_into(w0, w1, w2, out):
    theta = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    a, b = _sinc_and_cosc(theta)
    # exp(hat w) = I + a hat(w) + b hat(w)^2, hat(w)^2 = w w^T - |w|^2 I
    out[0, 0] = 1.0 + b * (w0 * w0 - theta * theta)
    out[1, 1] = 1.0 + b * (w1 * w1 - theta * theta)
    out[2, 2] = 1.0 + b * (w2 * w2 - theta * theta)
    out[0, 1] = -a * w2 + b * w0 * w1
    out[1, 0] = a * w2 + b * w0 * w1
    out[0, 2] = a * w1 + b * w0 * w2
    out[2, 0] = -a * w1 + b * w0 * w2
    out[1, 2] = -a * w0 + b * w1 * w2
    out[2, 1] = a * w0 + b * w1 * w2


def so3_exp(w):
    """Exponential map ``so(3) → SO(3)``: ``exp(hat(w))`` for a rotation vector ``w`` (rad),
    (3,) -> (3,3)."""
    w = np.asarray(w, dtype=float)
    out = np.empty((3, 3))
    _so3_exp_into(w[0], w[1], w[2], out)
    return out


def s2_exp(q, w, h=1.0):
    """Move unit ``q`` along the sphere with angular velocity ``w`` for time ``h``:
    ``exp(h hat(w)) q``."""
    q = np.asarray(q, dtype=float)
    w = np.asarray(w, dtype=float) * h
    return np.array(rotate_about((w[0], w[1], w[2]), (q[0], q[1], q[2])))


def so3_log(r):
    """Rotation vector of ``r ∈ SO(3)`` (angle in [0, π]); inverse of :func:`so3_exp` away
    from π."""
    r = np.asarray(r, dtype=float)
    cos_theta = np.clip(0.5 * (np.trace(r) - 1.0), -1.0, 1.0)
    theta = np.arccos(cos_theta)
    skew = vee(r)  # = sin(theta) * axis
    if theta < 1e-6:
        return skew * (1.0 + theta**2 / 6.0)
    if np.pi - theta < 1e-6:
        # near pi the skew part vanishes; take the axis from the symmetric part
        sym = 0.5 * (r + np.eye(3))
        axis = sym[np.argmax(np.diag(sym))]
        axis = axis / np.linalg.norm(axis)
        return theta * axis
    return skew * (theta / np.sin(theta))


def orthonormality_error(r):
    """``‖RᵀR − I‖_F`` and ``det R − 1`` of a rotation matrix (or stack of them)."""
    r = np.asarray(r, dtype=float)
    eye = np.eye(3)
    rtr = np.swapaxes(r, -1, -2) @ r
    return np.linalg.norm(rtr - eye, axis=(-2, -1)), np.linalg.det(r) - 1.0


# --- 3×3 arrays with 3-tuples (the attitude layer and SO(3) dynamics) -----------------------


@njit(cache=True)
def column(A, k):
    """Column ``k`` of the (3, 3) array ``A`` as a 3-tuple."""
    return (A[0, k], A[1, k], A[2, k])


@njit(cache=True)
def mat_vec(A, v):
    """``A v`` for a (3, 3) array and a 3-tuple."""
    return (A[0, 0] * v[0] + A[0, 1] * v[1] + A[0, 2] * v[2],
            A[1, 0] * v[0] + A[1, 1] * v[1] + A[1, 2] * v[2],
            A[2, 0] * v[0] + A[2, 1] * v[1] + A[2, 2] * v[2])


@njit(cache=True)
def mat_t_vec(A, v):
    """``Aᵀ v`` for a (3, 3) array and a 3-tuple."""
    return (A[0, 0] * v[0] + A[1, 0] * v[1] + A[2, 0] * v[2],
            A[0, 1] * v[0] + A[1, 1] * v[1] + A[2, 1] * v[2],
            A[0, 2] * v[0] + A[1, 2] * v[1] + A[2, 2] * v[2])


@njit(cache=True)
def solve3(A, b):
    """``A⁻¹ b`` for an invertible (3, 3) array, by Cramer's rule on its columns."""
    c0 = column(A, 0)
    c1 = column(A, 1)
    c2 = column(A, 2)
    c1xc2 = cross(c1, c2)
    inv_det = 1.0 / dot(c0, c1xc2)
    return (dot(b, c1xc2) * inv_det, dot(b, cross(c2, c0)) * inv_det,
            dot(b, cross(c0, c1)) * inv_det)
