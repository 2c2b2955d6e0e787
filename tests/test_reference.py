"""Reference trajectories: analytic derivatives against finite differences and
unit-curve identities."""

from __future__ import annotations

import numpy as np
import pytest

from twinlift.reference import (
    ConstantAttitude,
    LissajousPosition,
    RotatingAttitude,
    SetpointPosition,
    SinesPosition,
)

H = 1e-3
T = np.linspace(0.0, 7.0, 23)


def _central_derivative(f, t, order):
    """5-point central difference of the (order-1)-th analytic derivative (O(h^4))."""
    stencil = np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / (12 * H)
    values = np.stack([f(t + s * H)[:, order - 1] for s in (-2, -1, 0, 1, 2)])
    return np.tensordot(stencil, values, axes=1)


POSITIONS = [
    LissajousPosition(amplitude=(1.2, 4.2, 0.3), angular_frequency=(1.3, 0.6, 2.0),
                      phase=(0.0, 1.5707963267948966, -0.4), offset=(0.0, 0.0, -0.5)),
    SinesPosition(amplitude=[(1.0, -0.2, 0.5), (0.3, 0.7, -0.8)],
                  angular_frequency=[(1.4, 0.35, 0.42), (0.64, 0.33, 0.4)],
                  phase=[(4.25, 1.49, 4.09), (3.31, 5.0, 0.99)], offset=(0.1, 0.2, 0.3)),
]
ATTITUDES = [
    RotatingAttitude(axis=(-0.47, 0.17, 0.87), initial=(-0.46, 0.74, -0.5), angle=1.46,
                     rate=0.3, wobble_amplitude=0.39, wobble_frequency=0.9, wobble_phase=4.7),
    RotatingAttitude(axis=(0.0, 0.0, 1.0), initial=(1.0, 0.0, 0.0), rate=0.5),
]


@pytest.mark.parametrize("ref", POSITIONS + ATTITUDES, ids=lambda r: r.kind)
@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_derivatives_match_finite_differences(ref, order):
    analytic = ref.evaluate(T, 4)[:, order]
    numeric = _central_derivative(lambda t: ref.evaluate(t, 4), T, order)
    scale = np.abs(analytic).max() + 1.0
    assert np.abs(analytic - numeric).max() < 1e-9 * scale


@pytest.mark.parametrize("ref", POSITIONS, ids=lambda r: r.kind)
def test_sixth_derivative_available(ref):
    d = ref.evaluate(T, 6)
    assert d.shape == (T.size, 7, 3)
    numeric = _central_derivative(lambda t: ref.evaluate(t, 6), T, 6)
    assert np.abs(d[:, 6] - numeric).max() < 1e-8 * (np.abs(d[:, 6]).max() + 1.0)


@pytest.mark.parametrize("ref", ATTITUDES, ids=lambda r: f"{r.kind}-{r.wobble_amplitude}")
def test_attitude_is_a_unit_curve(ref):
    """q·q = 1 and its derivatives: q·q' = 0, q·q'' + |q'|² = 0, ..., exactly (to rounding)."""
    q = ref.evaluate(T, 4)
    d = [q[:, k] for k in range(5)]

    def dot(a, b):
        return np.sum(a * b, axis=1)

    np.testing.assert_allclose(dot(d[0], d[0]), 1.0, atol=1e-15)
    np.testing.assert_allclose(dot(d[0], d[1]), 0.0, atol=1e-14)
    np.testing.assert_allclose(dot(d[0], d[2]) + dot(d[1], d[1]), 0.0, atol=1e-14)
    np.testing.assert_allclose(dot(d[0], d[3]) + 3 * dot(d[1], d[2]), 0.0, atol=1e-13)
    np.testing.assert_allclose(dot(d[0], d[4]) + 4 * dot(d[1], d[3]) + 3 * dot(d[2], d[2]), 0.0,
                               atol=1e-13)


def test_uniform_rotation_has_constant_rate():
    ref = ATTITUDES[1]
    q = ref.evaluate(T, 2)
    np.testing.assert_allclose(q[:, 0], np.stack([np.cos(0.5 * T), np.sin(0.5 * T),
                                                  0 * T], axis=1), atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(q[:, 1], axis=1), 0.5, atol=1e-15)


def test_constant_and_setpoint_have_zero_derivatives():
    c = ConstantAttitude(direction=(0.0, 2.0, 0.0)).evaluate(T, 4)
    np.testing.assert_array_equal(c[:, 0], np.tile([0.0, 1.0, 0.0], (T.size, 1)))
    assert not c[:, 1:].any()
    s = SetpointPosition(position=(1.0, 2.0, 3.0)).evaluate(T, 6)
    np.testing.assert_array_equal(s[:, 0], np.tile([1.0, 2.0, 3.0], (T.size, 1)))
    assert not s[:, 1:].any()


def test_sines_need_matching_term_counts():
    with pytest.raises(ValueError, match="same number of terms"):
        SinesPosition(amplitude=[(1.0, 0, 0)], angular_frequency=[(1.0, 0, 0), (2.0, 0, 0)],
                      phase=[(0.0, 0, 0)])
