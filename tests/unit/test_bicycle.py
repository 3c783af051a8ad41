"""Kinematic bicycle (eq. 1), eq. 7 boundary conditions and feasibility limits."""

import math

import numpy as np
import pytest

from controller.config import VehicleConfig
from controller.domain.bicycle import (
    LIMIT_REASONS,
    Limits,
    curvature_from_steer,
    motion_along_path,
    motion_along_path_scalar,
    steer_from_curvature,
    step,
    xt_start,
    yx_start,
)
from controller.domain.state import VehicleState
from controller.planning import quintic
from tests.oracles.planner_reference import candidate_motion, candidate_steer_rate

L = 2.7


def _euler(state, *, speed, steer, dt, substeps=20000):
    x, y, phi = state.x_m, state.y_m, state.heading_rad
    h = dt / substeps
    for _ in range(substeps):
        x += speed * math.cos(phi) * h
        y += speed * math.sin(phi) * h
        phi += speed * math.tan(steer) / L * h
    return x, y, phi


def test_step_straight_line_moves_v_dt_along_heading():
    s = VehicleState(x_m=10.0, y_m=-3.5, heading_rad=0.2, speed_mps=20.0)
    n = step(s, speed_mps=22.0, steer_rad=0.0, dt_s=0.1, wheelbase_m=L)
    assert n.x_m == pytest.approx(10.0 + 2.2 * math.cos(0.2), abs=1e-12)
    assert n.y_m == pytest.approx(-3.5 + 2.2 * math.sin(0.2), abs=1e-12)
    assert n.heading_rad == 0.2
    assert n.accel_mps2 == pytest.approx(20.0)  # (22 - 20) / 0.1


@pytest.mark.parametrize("steer", [0.05, -0.3, 1e-9])
def test_step_integrates_eq1_exactly(steer):
    s = VehicleState(x_m=0.0, y_m=0.0, heading_rad=0.4, speed_mps=15.0)
    n = step(s, speed_mps=15.0, steer_rad=steer, dt_s=0.5, wheelbase_m=L)
    x, y, phi = _euler(s, speed=15.0, steer=steer, dt=0.5)
    assert (n.x_m, n.y_m, n.heading_rad) == pytest.approx((x, y, phi), abs=2e-4)
    assert n.heading_rad - s.heading_rad == pytest.approx(15.0 * math.tan(steer) / L * 0.5, rel=1e-12)


def test_step_full_circle_returns_to_start():
    kappa = math.tan(0.2) / L
    period = 2 * math.pi / (10.0 * kappa)
    s = VehicleState(x_m=5.0, y_m=1.0, heading_rad=0.0, speed_mps=10.0)
    n = step(s, speed_mps=10.0, steer_rad=0.2, dt_s=period, wheelbase_m=L)
    assert (n.x_m, n.y_m) == pytest.approx((5.0, 1.0), abs=1e-9)


def test_curvature_steer_round_trip():
    steer = np.linspace(-0.6, 0.6, 13)
    kappa = curvature_from_steer(steer, wheelbase_m=L)
    np.testing.assert_allclose(steer_from_curvature(kappa, wheelbase_m=L), steer, atol=1e-15)
    assert kappa[-1] == pytest.approx(math.tan(0.6) / L)


def test_yx_start_slope_and_curvature_match_the_bicycle():
    s = VehicleState(x_m=0.0, y_m=-2.0, heading_rad=0.15, speed_mps=20.0, steer_rad=0.04)
    y, yp, ypp = yx_start(s, wheelbase_m=L)
    assert y == -2.0
    assert yp == pytest.approx(math.tan(0.15))
    # path curvature y''/(1+y'^2)^1.5 equals tan(delta)/L
    assert ypp / (1 + yp * yp) ** 1.5 == pytest.approx(math.tan(0.04) / L, rel=1e-12)


def test_xt_start_acceleration_has_the_minus_sign():
    """Differentiate x(t) of a simulated eq.-1 motion: x'' = a cos(phi) - v^2 tan(delta) sin(phi) / L."""
    phi0, v0, a, steer = 0.3, 18.0, 1.5, 0.08
    s = VehicleState(x_m=0.0, y_m=0.0, heading_rad=phi0, speed_mps=v0, accel_mps2=a, steer_rad=steer)
    _, xd, xdd = xt_start(s, wheelbase_m=L)

    def x_at(t, n=4000):  # eq. 1 with v(t) = v0 + a t, fine midpoint integration
        x, phi, h = 0.0, phi0, t / n
        for i in range(n):
            v = v0 + a * (i + 0.5) * h
            phi_mid = phi + 0.5 * v * math.tan(steer) / L * h
            x += v * math.cos(phi_mid) * h
            phi += v * math.tan(steer) / L * h
        return x

    h = 1e-2
    xp, xm = x_at(h), x_at(-h)
    numeric_xd = (xp - xm) / (2 * h)
    numeric_xdd = (xp - 2 * 0.0 + xm) / h**2
    assert xd == pytest.approx(v0 * math.cos(phi0), rel=1e-12)
    assert numeric_xd == pytest.approx(xd, rel=1e-5)
    assert numeric_xdd == pytest.approx(xdd, abs=2e-3)
    paper_plus = a * math.cos(phi0) + v0**2 * math.tan(steer) * math.sin(phi0) / L
    assert abs(numeric_xdd - paper_plus) > 1.0  # the printed '+' is measurably wrong


def test_motion_along_path_matches_finite_differences_of_a_quintic_motion():
    b = quintic.solve(p0=0.0, v0=20.0, a0=0.5, p1=70.0, v1=24.0, a1=0.0, T=3.0)
    a = quintic.solve(p0=-3.5, v0=0.01, a0=0.001, p1=0.0, v1=0.0, a1=0.0, T=70.0)
    t = np.linspace(0.2, 2.8, 9)
    _, _, v, acc, kappa = candidate_motion(a, b, t)  # motion_along_path of y(x) = a, x(t) = b

    def xy(tt):
        xx = quintic.evaluate(b, tt)
        return xx, quintic.evaluate(a, xx)

    h = 1e-4
    (x1, y1), (x0, y0) = xy(t + h), xy(t - h)
    speed = lambda tt: np.hypot(*(np.subtract(xy(tt + h), xy(tt - h)) / (2 * h)))  # noqa: E731
    np.testing.assert_allclose(v, np.hypot(x1 - x0, y1 - y0) / (2 * h), rtol=1e-7)
    np.testing.assert_allclose(acc, (speed(t + 1e-3) - speed(t - 1e-3)) / 2e-3, atol=1e-4)
    # curvature of the parametric curve: (x'y'' - y'x'') / |v|^3
    xs, ys = xy(t)
    xd, yd = (x1 - x0) / (2 * h), (y1 - y0) / (2 * h)
    xdd, ydd = (x1 - 2 * xs + x0) / h**2, (y1 - 2 * ys + y0) / h**2
    np.testing.assert_allclose(kappa, (xd * ydd - yd * xdd) / (xd**2 + yd**2) ** 1.5, atol=1e-6)


def test_steer_rate_is_the_time_derivative_of_the_steering_a_path_needs():
    """delta' of eq. 1 along a steep, slow lane change (x_e = 12 m at 5 m/s) against a central
    difference of delta(t) = atan(L kappa(t))."""
    L = VehicleConfig().wheelbase_m
    b = quintic.solve(p0=0.0, v0=5.0, a0=0.2, p1=12.0, v1=4.0, a1=0.0, T=2.6)
    a = quintic.solve(p0=-3.5, v0=0.05, a0=0.01, p1=0.0, v1=0.0, a1=0.0, T=12.0)
    t = np.linspace(0.1, 2.5, 13)

    def steer(tt):
        return steer_from_curvature(candidate_motion(a, b, tt)[4], wheelbase_m=L)

    rate = candidate_steer_rate(a, b, t, wheelbase_m=L)
    h = 1e-5
    np.testing.assert_allclose(rate, (steer(t + h) - steer(t - h)) / (2 * h), rtol=1e-6, atol=1e-9)
    assert np.abs(rate).max() > 0.5  # steep enough for the rate limit of the paper scenario to matter


@pytest.fixture
def limits():
    return Limits.from_config(VehicleConfig())


def test_limits_from_config(limits):
    cfg = VehicleConfig()
    assert limits.max_curvature_per_m == pytest.approx(math.tan(cfg.max_steer_rad) / cfg.wheelbase_m)
    assert set(limits.bounds()) == set(LIMIT_REASONS)


@pytest.mark.parametrize(
    ("speed", "accel", "kappa", "reason"),
    [
        ([20.0, 25.0], [0.0, 1.0], [0.0, 0.001], None),
        ([20.0, 33.5], [0.0, 0.0], [0.0, 0.0], "speed"),
        ([-0.1, 20.0], [0.0, 0.0], [0.0, 0.0], "speed"),  # reversing
        ([20.0, 20.0], [3.1, 0.0], [0.0, 0.0], "accel"),
        ([20.0, 20.0], [0.0, -6.2], [0.0, 0.0], "accel"),
        ([1.0, 1.0], [0.0, 0.0], [0.0, 0.3], "curvature"),
        ([20.0, 20.0], [0.0, 0.0], [0.0, 0.011], "lat_accel"),  # 400 * 0.011 = 4.4 m/s^2 > 4
        ([40.0, 20.0], [9.0, 0.0], [0.3, 0.0], "speed"),  # first in LIMIT_REASONS order wins
    ],
)
def test_limit_violation_reasons(limits, speed, accel, kappa, reason):
    assert limits.violation(speed_mps=speed, accel_mps2=accel, curvature_per_m=kappa) == reason


def test_limits_accept_a_state_exactly_on_the_limit(limits):
    assert limits.violation(speed_mps=[33.0], accel_mps2=[3.0], curvature_per_m=[0.0]) is None
    assert limits.violation(speed_mps=[33.001], accel_mps2=[0.0], curvature_per_m=[0.0]) == "speed"


def test_a_curved_lane_takes_its_share_of_the_steering_and_lateral_limits():
    from controller.domain.bicycle import limits_on_curve

    v = VehicleConfig()  # tan(0.5)/2.7 = 0.2023 1/m, 4 m/s^2
    assert limits_on_curve(v, curvature_per_m=0.0, speed_mps=26.4) is v
    left = limits_on_curve(v, curvature_per_m=-1.0 / 500.0, speed_mps=26.4)  # a right-hand curve, R = 500 m
    assert math.tan(left.max_steer_rad) / left.wheelbase_m == pytest.approx(math.tan(0.5) / 2.7 - 1.0 / 500.0)
    assert left.max_lat_accel_mps2 == pytest.approx(4.0 - 26.4**2 / 500.0)  # 2.61 m/s^2 left to the lane change
    with pytest.raises(ValueError, match="radius 150 m"):
        limits_on_curve(v, curvature_per_m=1.0 / 150.0, speed_mps=26.4)  # 4.65 m/s^2 on the curve alone


def test_scalar_motion_along_path_is_the_array_one_bit_for_bit():
    """The per-step trajectory sample uses the plain-float form: the same three numbers."""
    rng = np.random.default_rng(11)
    for _ in range(500):
        xd, xdd, yp, ypp = rng.normal(size=4) * (20.0, 2.0, 0.2, 0.02)
        got = motion_along_path_scalar(x_dot_mps=xd, x_ddot_mps2=xdd, slope=yp, slope_dx_per_m=ypp)
        want = motion_along_path(x_dot_mps=xd, x_ddot_mps2=xdd, slope=yp, slope_dx_per_m=ypp)
        assert [v.hex() for v in got] == [float(v).hex() for v in want]
