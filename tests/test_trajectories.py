"""References through waypoints and from data: minimum-snap polynomials, waypoint attitudes on S²,
CSV trajectories. Waypoints passed, derivatives against finite differences, continuity at the
joins, optimality, unit-curve identities, validation messages, and closed-loop tracking."""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest
from scipy.interpolate import make_interp_spline

import twinlift as tl
from twinlift.reference import (
    CsvAttitude,
    CsvPosition,
    LissajousPosition,
    MinimumSnapPosition,
    Reference,
    RotatingAttitude,
    WaypointAttitude,
)

H = 1e-3

SNAP = MinimumSnapPosition(
    times=[0.0, 1.5, 3.0, 5.5, 7.0],
    waypoints=[(0.0, 0.0, -0.5), (1.0, 2.0, 0.0), (2.5, 1.0, -0.2), (1.0, -1.5, 0.5),
               (-0.5, 0.0, 0.0)])
SNAP_GIVEN_ENDS = SNAP.model_copy(update={
    "start_derivatives": [(0.5, -0.2, 0.1), (0.1, 0.3, -0.2), (-0.4, 0.2, 0.3)],
    "end_derivatives": [(0.0, 0.7, 0.0), (0.2, 0.0, 0.0)]})
JERK = SNAP.model_copy(update={"minimize": "jerk"})
ATTITUDE = WaypointAttitude(times=[0.0, 2.0, 4.5, 6.0],
                            directions=[(0.0, 1.0, 0.0), (1.0, 1.0, 0.4), (1.0, -0.3, 0.0),
                                        (0.2, -1.0, -0.3)])
ATTITUDE_SPINNING = ATTITUDE.model_copy(update={"start_angular_velocity": (0.0, 0.0, 0.8),
                                                "end_angular_velocity": (0.3, 0.0, 0.5)})


def _central_derivative(ref, t, order, max_order):
    """5-point central difference of the analytic (order−1)-th derivative, O(h⁴)."""
    stencil = np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / (12 * H)
    values = np.stack([ref.evaluate(t + s * H, max_order)[:, order - 1] for s in (-2, -1, 0, 1, 2)])
    return np.tensordot(stencil, values, axes=1)


def _inside_segments(times, per_segment=7):
    """Times strictly inside the segments, away from the joins by more than the FD stencil."""
    t = np.asarray(times)
    return np.concatenate([np.linspace(a + 0.05, b - 0.05, per_segment)
                           for a, b in zip(t[:-1], t[1:], strict=True)])


def _one_sided(ref, t, order, delta=1e-7):
    return ref.evaluate(np.array([t - delta]), order)[0], ref.evaluate(np.array([t + delta]),
                                                                       order)[0]


# --------------------------------------------------------------------------- minimum snap


@pytest.mark.parametrize("ref", [SNAP, SNAP_GIVEN_ENDS, JERK], ids=["snap", "snap-ends", "jerk"])
def test_polynomials_pass_the_waypoints(ref):
    x = ref.evaluate(np.array(ref.times), 0)[:, 0]
    np.testing.assert_allclose(x, np.array(ref.waypoints), rtol=0, atol=1e-12)


@pytest.mark.parametrize("ref", [SNAP, SNAP_GIVEN_ENDS, JERK], ids=["snap", "snap-ends", "jerk"])
@pytest.mark.parametrize("order", range(1, 7))
def test_derivatives_match_finite_differences(ref, order):
    t = _inside_segments(ref.times)
    analytic = ref.evaluate(t, 6)[:, order]
    numeric = _central_derivative(ref, t, order, 6)
    scale = np.abs(ref.evaluate(t, 7)[:, order - 1:order + 1]).max() + 1.0
    assert np.abs(analytic - numeric).max() < 1e-7 * scale


@pytest.mark.parametrize("ref, continuous", [(SNAP, 6), (SNAP_GIVEN_ENDS, 6), (JERK, 4)],
                         ids=["snap", "snap-ends", "jerk"])
def test_continuity_at_the_joins(ref, continuous):
    """Derivatives 0..2r−2 agree on both sides of every interior waypoint (to δ·|x^(k+1)|); the
    next one jumps, which shows the check can see a discontinuity."""
    delta = 1e-7
    jumps = []
    for t in ref.times[1:-1]:
        left, right = _one_sided(ref, t, continuous + 1, delta)
        bound = np.abs(np.stack([left, right])).max(axis=(0, 2))  # per order
        for k in range(continuous + 1):
            slope = bound[k + 1] if k + 1 <= continuous + 1 else 0.0
            assert np.abs(left[k] - right[k]).max() < 4 * delta * slope + 1e-9 * (bound[k] + 1), k
        jumps.append(np.abs(left[continuous + 1] - right[continuous + 1]).max())
    assert max(jumps) > 1e-2


def test_boundary_derivatives_zero_by_default_and_given_ones_honoured():
    start, end = SNAP.evaluate(np.array([SNAP.times[0], SNAP.times[-1]]), 3)
    assert np.abs(start[1:]).max() < 1e-11 and np.abs(end[1:]).max() < 1e-11
    start, end = SNAP_GIVEN_ENDS.evaluate(np.array([SNAP.times[0], SNAP.times[-1]]), 3)
    np.testing.assert_allclose(start[1:], SNAP_GIVEN_ENDS.start_derivatives, atol=1e-11)
    np.testing.assert_allclose(end[1:3], SNAP_GIVEN_ENDS.end_derivatives, atol=1e-11)
    np.testing.assert_allclose(end[3], 0.0, atol=1e-10)  # jerk not given: zero


def test_outside_the_waypoint_times_the_boundary_taylor_polynomial_continues():
    before = SNAP.evaluate(np.array([-2.0, -0.5]), 4)
    np.testing.assert_allclose(before[:, 0], [SNAP.waypoints[0]] * 2)
    assert np.abs(before[:, 1:]).max() == 0.0
    # with a given end velocity and acceleration: x(τ) = w + v τ + a τ²/2
    tau = 0.8
    after = SNAP_GIVEN_ENDS.evaluate(np.array([SNAP.times[-1] + tau]), 3)[0]
    v, a = (np.array(d) for d in SNAP_GIVEN_ENDS.end_derivatives)
    np.testing.assert_allclose(after[0], np.array(SNAP.waypoints[-1]) + v * tau + a * tau**2 / 2)
    np.testing.assert_allclose(after[1], v + a * tau)
    np.testing.assert_allclose(after[2], a)


@pytest.mark.parametrize("ref, degree", [(SNAP, 7), (SNAP_GIVEN_ENDS, 7), (JERK, 5)],
                         ids=["snap", "snap-ends", "jerk"])
def test_equals_scipys_clamped_interpolating_spline(ref, degree):
    """The minimiser of ∫|x^(r)|² is the clamped interpolating spline of degree 2r−1 (an
    independent construction: SciPy's B-spline collocation)."""
    r = (degree + 1) // 2
    bc = ([(k, np.array(ref.start_derivatives[k - 1]) if k <= len(ref.start_derivatives)
            else np.zeros(3)) for k in range(1, r)],
          [(k, np.array(ref.end_derivatives[k - 1]) if k <= len(ref.end_derivatives)
            else np.zeros(3)) for k in range(1, r)])
    spline = make_interp_spline(ref.times, np.array(ref.waypoints), k=degree, bc_type=bc)
    t = np.linspace(ref.times[0], ref.times[-1], 301)
    ours = ref.evaluate(t, degree - 1)
    for k in range(degree):
        theirs = spline(t, nu=k)
        assert np.abs(ours[:, k] - theirs).max() < 1e-8 * (np.abs(theirs).max() + 1.0), k


def _segment_integral(f, a, b, n=12):
    """Gauss–Legendre quadrature of f over [a, b] (exact for polynomials of degree < 2n)."""
    x, w = np.polynomial.legendre.leggauss(n)
    t = 0.5 * (b - a) * x + 0.5 * (a + b)
    return 0.5 * (b - a) * np.tensordot(w, f(t), axes=1)


@pytest.mark.parametrize("segment", [0, 2, 3])
def test_snap_is_orthogonal_to_admissible_variations(segment):
    """First-order optimality: ∫ x'''' · b'''' dt = 0 for every variation b that keeps the
    waypoints and the boundary derivatives (here b = (t−a)⁴(t−b)⁴ e on one segment, C³ and zero
    with its first three derivatives at both ends); a perturbed curve has a larger cost."""
    a, b = SNAP.times[segment], SNAP.times[segment + 1]
    bump = np.polynomial.Polynomial.fromroots([a] * 4 + [b] * 4)
    bump = bump / abs(bump((a + b) / 2))
    bump4 = bump.deriv(4)
    e = np.array([0.3, -0.5, 0.8])
    snap = lambda t: SNAP.evaluate(t, 4)[:, 4]  # noqa: E731
    cross = _segment_integral(lambda t: snap(t) @ e * bump4(t), a, b)
    size = _segment_integral(lambda t: bump4(t) ** 2, a, b) ** 0.5
    cost = _segment_integral(lambda t: np.sum(snap(t) ** 2, axis=1), a, b) ** 0.5
    assert abs(cross) < 1e-9 * size * cost
    perturbed = _segment_integral(
        lambda t: np.sum((snap(t) + 0.01 * np.outer(bump4(t), e)) ** 2, axis=1), a, b)
    assert perturbed > cost**2


def test_single_segment_is_the_rest_to_rest_polynomial():
    """Two waypoints, zero ends: x = w0 + (w1 − w0)(35s⁴ − 84s⁵ + 70s⁶ − 20s⁷)."""
    ref = MinimumSnapPosition(times=[1.0, 3.0], waypoints=[(0.0, 0.0, 0.0), (2.0, -1.0, 0.5)])
    t = np.linspace(1.0, 3.0, 11)
    s = (t - 1.0) / 2.0
    blend = 35 * s**4 - 84 * s**5 + 70 * s**6 - 20 * s**7
    np.testing.assert_allclose(ref.evaluate(t, 0)[:, 0], np.outer(blend, [2.0, -1.0, 0.5]),
                               atol=1e-13)


# --------------------------------------------------------------------------- attitude on S²


def _unit_curve_identities(q):
    """d^k/dt^k (q·q) = 0 for k = 1..4, written with the derivatives of q: (n, 4) residuals."""
    dot = lambda a, b: np.einsum("ni,ni->n", a, b)  # noqa: E731
    return np.stack([
        dot(q[:, 0], q[:, 1]),
        dot(q[:, 0], q[:, 2]) + dot(q[:, 1], q[:, 1]),
        dot(q[:, 0], q[:, 3]) + 3 * dot(q[:, 1], q[:, 2]),
        dot(q[:, 0], q[:, 4]) + 4 * dot(q[:, 1], q[:, 3]) + 3 * dot(q[:, 2], q[:, 2]),
    ], axis=1)


@pytest.mark.parametrize("ref", [ATTITUDE, ATTITUDE_SPINNING], ids=["rest", "spinning"])
def test_attitude_passes_the_waypoints_and_is_a_unit_curve(ref):
    q = ref.evaluate(np.array(ref.times), 0)[:, 0]
    d = np.array(ref.directions)
    np.testing.assert_allclose(q, d / np.linalg.norm(d, axis=1, keepdims=True), atol=1e-13)
    t = np.linspace(ref.times[0] - 1.0, ref.times[-1] + 1.0, 401)
    q = ref.evaluate(t, 4)
    assert np.abs(np.linalg.norm(q[:, 0], axis=1) - 1.0).max() < 1e-14
    assert np.abs(_unit_curve_identities(q)).max() < 1e-11 * (np.abs(q).max() ** 2 + 1)
    omega = np.cross(q[:, 0], q[:, 1])  # ω̃ = q̃ × q̃' is tangent and gives back q̃' = ω̃ × q̃
    assert np.abs(np.einsum("ni,ni->n", omega, q[:, 0])).max() < 1e-13
    np.testing.assert_allclose(np.cross(omega, q[:, 0]), q[:, 1], atol=1e-12)


@pytest.mark.parametrize("ref", [ATTITUDE, ATTITUDE_SPINNING], ids=["rest", "spinning"])
@pytest.mark.parametrize("order", range(1, 7))
def test_attitude_derivatives_match_finite_differences(ref, order):
    t = _inside_segments(ref.times)
    analytic = ref.evaluate(t, 6)[:, order]
    numeric = _central_derivative(ref, t, order, 6)
    scale = np.abs(ref.evaluate(t, 7)[:, order - 1:order + 1]).max() + 1.0
    assert np.abs(analytic - numeric).max() < 1e-7 * scale


@pytest.mark.parametrize("ref", [ATTITUDE, ATTITUDE_SPINNING], ids=["rest", "spinning"])
def test_attitude_continuity_at_the_joins_and_ends(ref):
    """C⁶ at the interior waypoints; at the ends the continuation (rest or uniform rotation)
    joins up to the 3rd derivative, so ω̃_r, ω̃_r' and ω̃_r'' are continuous everywhere."""
    delta = 1e-7
    for t, orders in [(t, 6) for t in ref.times[1:-1]] + [(ref.times[0], 3), (ref.times[-1], 3)]:
        left, right = _one_sided(ref, t, 7, delta)
        bound = np.abs(np.stack([left, right])).max(axis=(0, 2))
        for k in range(orders + 1):
            assert np.abs(left[k] - right[k]).max() < 4 * delta * bound[k + 1] + 1e-9, (t, k)


def test_attitude_at_rest_at_the_ends_and_spinning_when_asked():
    q = ATTITUDE.evaluate(np.array([ATTITUDE.times[0], ATTITUDE.times[-1]]), 3)
    assert np.abs(q[:, 1:]).max() < 1e-11
    q = ATTITUDE_SPINNING.evaluate(np.array([ATTITUDE.times[0]]), 1)[0]
    np.testing.assert_allclose(np.cross(q[0], q[1]), (0.0, 0.0, 0.8), atol=1e-11)  # ⟂ (0,1,0)
    # after the end: uniform rotation at the normal part of the end angular velocity
    late = ATTITUDE_SPINNING.evaluate(np.array([8.0, 9.0]), 1)
    rates = np.linalg.norm(np.cross(late[:, 0], late[:, 1]), axis=1)
    d = np.array(ATTITUDE.directions[-1]) / np.linalg.norm(ATTITUDE.directions[-1])
    w = np.array(ATTITUDE_SPINNING.end_angular_velocity)
    np.testing.assert_allclose(rates, np.linalg.norm(w - (w @ d) * d), rtol=1e-12)


def test_attitude_rejects_a_near_reversal():
    with pytest.raises(ValueError, match=r"directions\[0\] and directions\[1\].*intermediate"):
        WaypointAttitude(times=[0.0, 1.0], directions=[(1.0, 0.0, 0.0), (-1.0, 0.05, 0.0)])
    # the same turn in two steps is fine
    WaypointAttitude(times=[0.0, 1.0, 2.0],
                     directions=[(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (-1.0, 0.05, 0.0)])


# --------------------------------------------------------------------------- CSV


def _write_csv(path, t, columns, header):
    np.savetxt(path, np.column_stack([t, *columns]), delimiter=",", header=header, comments="",
               fmt="%.12g")
    return path


LISSAJOUS = LissajousPosition(amplitude=(1.2, 0.8, 0.3), angular_frequency=(0.8, 0.5, 1.1),
                              phase=(0.0, 1.0, 0.3), offset=(0.0, 0.0, -0.5))
ROTATING = RotatingAttitude(axis=(0.1, 0.2, 1.0), initial=(0.0, 1.0, 0.0), rate=0.4,
                            wobble_amplitude=0.2, wobble_frequency=0.7)


@pytest.fixture
def csv_file(tmp_path):
    t = np.arange(0.0, 10.0 + 1e-9, 0.02)
    x = LISSAJOUS.evaluate(t, 0)[:, 0]
    q = ROTATING.evaluate(t, 0)[:, 0]
    return _write_csv(tmp_path / "trajectory.csv", t, [x[:, 0], x[:, 1], x[:, 2], q[:, 0],
                                                       q[:, 1], q[:, 2]],
                      "time (s), x (m), y (m), z (m), qx, qy, qz")


def test_csv_position_fits_the_data_and_its_derivatives(csv_file):
    ref = CsvPosition(path=str(csv_file))
    t = np.linspace(1.0, 9.0, 81)  # away from the ends, where a spline's derivatives degrade
    fit, exact = ref.evaluate(t, 4), LISSAJOUS.evaluate(t, 4)
    # approximate: position to the data's rounding (12 digits), each derivative ~100x worse
    for k, tol in enumerate([1e-10, 1e-8, 1e-6, 1e-4, 1e-2]):
        assert np.abs(fit[:, k] - exact[:, k]).max() < tol * (np.abs(exact[:, k]).max() + 1), k


def test_csv_position_smooths_noise(tmp_path):
    rng = np.random.default_rng(6)
    t = np.arange(0.0, 10.0 + 1e-9, 0.02)
    x = LISSAJOUS.evaluate(t, 0)[:, 0] + rng.normal(scale=0.01, size=(t.size, 3))
    path = _write_csv(tmp_path / "noisy.csv", t, list(x.T), "t,x,y,z")
    inner = np.linspace(1.0, 9.0, 161)
    exact = LISSAJOUS.evaluate(inner, 2)
    for noise in (None, 0.01):  # estimated or given
        fit = CsvPosition(path=str(path), noise=noise).evaluate(inner, 2)
        assert np.abs(fit[:, 0] - exact[:, 0]).max() < 0.01  # below the noise
        assert np.abs(fit[:, 1] - exact[:, 1]).max() < 0.15  # velocity from noisy data


def test_csv_attitude_is_exactly_unit_and_close_to_the_data(csv_file):
    ref = CsvAttitude(path=str(csv_file))
    t = np.linspace(1.0, 9.0, 81)
    fit, exact = ref.evaluate(t, 4), ROTATING.evaluate(t, 4)
    assert np.abs(np.linalg.norm(fit[:, 0], axis=1) - 1.0).max() < 1e-14
    assert np.abs(_unit_curve_identities(fit)).max() < 1e-10
    for k, tol in enumerate([1e-10, 1e-8, 1e-6, 1e-4, 1e-2]):
        assert np.abs(fit[:, k] - exact[:, k]).max() < tol * (np.abs(exact[:, k]).max() + 1), k


def test_csv_outside_the_data_holds_the_end_point(csv_file):
    ref = CsvPosition(path=str(csv_file))
    out = ref.evaluate(np.array([-1.0, 12.0]), 4)
    np.testing.assert_allclose(out[:, 0], ref.evaluate(np.array([0.0, 10.0]), 0)[:, 0])
    assert np.abs(out[:, 1:]).max() == 0.0


def test_csv_samples_are_embedded_so_scenarios_need_no_file(csv_file, tmp_path):
    sc = tl.Scenario.preset("paper").replace({
        "reference.position": {"kind": "csv", "path": str(csv_file)},
        "reference.attitude": {"kind": "csv", "path": str(csv_file)}})
    text = sc.to_toml()
    csv_file.unlink()
    again = tl.scenario_from_toml(text)
    assert again == sc
    t = np.linspace(0.0, 10.0, 7)
    np.testing.assert_array_equal(again.reference.position.evaluate(t),
                                  sc.reference.position.evaluate(t))


def _bad_reference(change):
    return tl.Scenario.preset("paper").replace({"reference.position": change})


@pytest.mark.parametrize("content, needle", [
    (None, "no such file"),
    ("t,x,y\n0,1,2\n", "no column 'z'"),
    ("t,x,y,z\n" + "".join(f"{i},0,0,0\n" for i in range(3)), "at least 8 are needed"),
    ("t,x,y,z\n" + "".join(f"{i},0,0,0\n" for i in range(9)) + "8,0,0,0\n", "line 11: time 8.0 "
     "does not increase"),
    ("t,x,y,z\n" + "".join(f"{i},0,0,0\n" for i in range(9)) + "9,0,zero,0\n", "line 11: expected "
     "numbers"),
])
def test_csv_errors_name_the_file_and_the_problem(tmp_path, content, needle):
    path = tmp_path / "bad.csv"
    if content is not None:
        path.write_text(content)
    with pytest.raises(tl.ScenarioError) as info:
        _bad_reference({"kind": "csv", "path": str(path)})
    message = str(info.value)
    # (pydantic names the union member, ".csv", in the location only once its schema is built)
    assert re.match(r"reference\.position(\.csv)?: path = '.*bad\.csv'", message), message
    assert needle in message, message


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize("change, needle", [
    ({"times": [0.0, 2.0, 2.0], "waypoints": [(0, 0, 0)] * 3},
     "times = [0.0, 2.0, 2.0]: times must be strictly increasing: "
     "times[1] = 2.0 is followed by times[2] = 2.0"),
    ({"times": [0.0, 1.0, 2.0], "waypoints": [(0, 0, 0)] * 2},
     "waypoints and times need the same length (got 2 waypoints and 3 times)"),
    ({"times": [0.0, 1.0], "waypoints": [(0, 0, 0)] * 2, "minimize": "jerk",
      "start_derivatives": [(0, 0, 0)] * 3}, "start_derivatives: minimum-jerk takes at most 2"),
    ({"times": [0.0], "waypoints": [(0, 0, 0)]}, "times = [0.0]: List should have at least 2"),
    ({"times": [0.0, 1.0], "waypoints": [(0, 0, 0)] * 2, "minimise": "snap"},
     "unknown key (did you mean 'minimize'?)"),
])
def test_waypoint_errors_name_the_field(change, needle):
    with pytest.raises(tl.ScenarioError) as info:
        _bad_reference({"kind": "minimum-snap", **change})
    message = str(info.value)
    # the path may or may not name the union member ("minimum-snap") depending on errors.py
    assert re.match(r"reference\.position(\.minimum-snap)?[.:]", message), message
    assert needle in message, message


def test_attitude_errors_name_the_field():
    with pytest.raises(tl.ScenarioError, match=r"reference\.attitude(\.waypoints)?\.times = "):
        tl.Scenario.preset("paper").replace({"reference.attitude": {
            "kind": "waypoints", "times": [1.0, 0.0], "directions": [(1, 0, 0), (0, 1, 0)]}})
    with pytest.raises(tl.ScenarioError,
                       match=r"directions\[1\] = \(0, 0, 0\): .*nonzero"):
        tl.Scenario.preset("paper").replace({"reference.attitude": {
            "kind": "waypoints", "times": [0.0, 1.0], "directions": [(1, 0, 0), (0, 0, 0)]}})


def test_new_references_round_trip_through_toml():
    sc = tl.Scenario.preset("paper").replace({"reference": Reference(position=SNAP_GIVEN_ENDS,
                                                                     attitude=ATTITUDE_SPINNING)})
    again = tl.scenario_from_toml(sc.to_toml())
    assert again == sc
    assert "kind = \"minimum-snap\"" in sc.to_toml() and "kind = \"waypoints\"" in sc.to_toml()


# --------------------------------------------------------------------------- closed loop


def test_paper_controller_tracks_a_minimum_snap_trajectory_and_waypoint_attitude():
    """The paper's gains, continuous control (rk4): from the paper's (projected) initial state,
    far from the start of the path, every error converges while the rod flies through the
    waypoints and turns through the attitude waypoints (a time-varying q̃_r: E13 matters)."""
    position = MinimumSnapPosition(
        times=[0.0, 4.0, 8.0, 12.0, 16.0],
        waypoints=[(0.0, 4.2, -0.5), (1.5, 2.0, 0.0), (0.0, 0.0, 0.5), (-1.5, -2.0, 0.0),
                   (0.0, -4.0, -0.5)])
    attitude = WaypointAttitude(times=[0.0, 6.0, 12.0, 16.0],
                                directions=[(0.0, 1.0, 0.0), (0.7, 0.7, 0.0), (1.0, 0.0, 0.2),
                                            (0.7, -0.7, 0.0)])
    sc = tl.Scenario.preset("paper").replace({
        "reference": Reference(position=position, attitude=attitude).model_dump(mode="json"),
        "solver.duration": 16.0, "solver.dt": 0.004})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        res = tl.simulate(sc, integrator="rk4")
    assert res.ok and min(res.tensions.min(axis=0)) > 0.0
    errors = res.errors
    early = {k: v[: res.t.size // 8].max() for k, v in errors.items()}
    final = {k: v[-1] for k, v in errors.items()}
    assert early["e_x"] > 0.5  # it did start far away
    for key, value in final.items():  # measured: 5e-12 (e_x) to 3e-9 (e_wr)
        assert value < 1e-7, (key, value)
    # and the rod passes the late waypoints: at t = 12 s it is within 1 mm of its waypoint
    k = int(round(12.0 / sc.solver.dt))
    assert np.linalg.norm(res.states["x_r"][k] - position.waypoints[3]) < 1e-3
    assert math.isclose(res.t[-1], 16.0)
