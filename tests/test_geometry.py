"""hat/vee, projections and the exponential maps, against SciPy's Rotation and series."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from twinlift import geometry as geo

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
vectors = st.tuples(finite, finite, finite).map(np.array)


@settings(deadline=None)
@given(vectors, vectors)
def test_hat_is_cross_product_and_vee_inverts_it(a, b):
    np.testing.assert_allclose(geo.hat(a) @ b, np.cross(a, b), atol=1e-12)
    np.testing.assert_array_equal(geo.vee(geo.hat(a)), a)
    assert np.array_equal(geo.hat(a).T, -geo.hat(a))


@settings(deadline=None)
@given(vectors, vectors)
def test_tuple_kernels_match_numpy(a, b):
    ta, tb = tuple(a), tuple(b)
    np.testing.assert_allclose(geo.cross(ta, tb), np.cross(a, b), atol=1e-12)
    assert geo.dot(ta, tb) == pytest.approx(a @ b, abs=1e-12)
    assert geo.norm(ta) == pytest.approx(np.linalg.norm(a), abs=1e-12)
    np.testing.assert_allclose(geo.axpy(2.5, ta, tb), 2.5 * a + b, atol=1e-12)


@settings(deadline=None)
@given(vectors, vectors)
def test_projection_is_minus_hat_squared(q, v):
    if np.linalg.norm(q) < 1e-3:
        return
    q = q / np.linalg.norm(q)
    expected = -geo.hat(q) @ geo.hat(q) @ v
    np.testing.assert_allclose(geo.project_tangent(q, v), expected, atol=1e-11)
    np.testing.assert_allclose(geo.tangent(tuple(q), tuple(v)), expected, atol=1e-11)
    assert abs(geo.project_tangent(q, v) @ q) < 1e-11


def test_normalize_rejects_zero_vector():
    with pytest.raises(ValueError, match="zero"):
        geo.normalize([0.0, 0.0, 0.0])


@settings(max_examples=200, deadline=None)
@given(vectors)
def test_so3_exp_matches_scipy_and_matrix_exponential(w):
    r = geo.so3_exp(w)
    np.testing.assert_allclose(r, Rotation.from_rotvec(w).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(r, expm(geo.hat(w)), atol=1e-10)
    ortho, det = geo.orthonormality_error(r)
    assert ortho < 1e-13 and abs(det) < 1e-13


@pytest.mark.parametrize("theta", [0.0, 1e-9, 1e-6, 1e-4 * 0.999, 1e-4 * 1.001, 1e-2])
def test_so3_exp_small_angles_against_series(theta):
    """Near 0 the Taylor branch must agree with the truncated series I + Ŵ + Ŵ²/2 + Ŵ³/6 + Ŵ⁴/24."""
    axis = np.array([0.3, -0.5, 0.81])
    w = theta * axis / np.linalg.norm(axis)
    wh = geo.hat(w)
    series = np.eye(3) + wh + wh @ wh / 2 + wh @ wh @ wh / 6 + wh @ wh @ wh @ wh / 24
    np.testing.assert_allclose(geo.so3_exp(w), series, atol=1e-16 + theta**5)


@settings(max_examples=100, deadline=None)
@given(vectors)
def test_so3_log_inverts_exp(w):
    angle = np.linalg.norm(w)
    if angle > math.pi - 1e-3:
        w = w / angle * (angle % (math.pi - 1e-3))
    np.testing.assert_allclose(geo.so3_log(geo.so3_exp(w)), w, atol=1e-9)


@settings(deadline=None)
@given(vectors, vectors, st.floats(0.0, 2.0))
def test_s2_exp_stays_on_sphere_and_matches_rotation(q, w, h):
    if np.linalg.norm(q) < 1e-3:
        return
    q = q / np.linalg.norm(q)
    moved = geo.s2_exp(q, w, h)
    assert abs(np.linalg.norm(moved) - 1.0) < 1e-14
    np.testing.assert_allclose(moved, Rotation.from_rotvec(h * w).apply(q), atol=1e-12)


def test_retract_sphere_pair_normalises_and_projects():
    x = np.array([0.0, 2.0, 0.0, 1.0, 1.0, 1.0])
    geo.retract_sphere_pair(x, 0, 3)
    np.testing.assert_allclose(x, [0.0, 1.0, 0.0, 1.0, 0.0, 1.0], atol=1e-16)


def test_unit_of_the_zero_vector_is_nan_not_an_exception():
    """A zero vector has no direction: NaN, which the loop's guards turn into a non-finite
    event (a ZeroDivisionError raised out of the compiled loop would lose the run)."""
    from twinlift.geometry import norm, scale, unit

    assert all(np.isnan(unit((0.0, 0.0, 0.0))))
    a = (3.0, -4.0, 12.0)
    assert unit(a) == scale(1.0 / norm(a), a)
