"""Arrow-cluster planner (eqs 5-11): sampling, boundary conditions, losses, feasibility, reference agreement."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from controller.config import PlannerConfig, VehicleConfig
from controller.domain.bicycle import Limits, motion_along_path, steer_from_curvature
from controller.domain.state import Neighbour, VehicleState
from controller.methods.plan_tables import candidate_paths_frame, candidates_frame
from controller.planning import quintic
from controller.planning.arrow_cluster import REASONS, ArrowClusterPlanner, PlanRequest, QuinticTrajectory
from controller.planning.plan import CandidateTable, ClusterGrid, gap_conflict, paper_grid
from tests.oracles.planner_reference import candidate_motion, candidate_steer_rate, end_distance_limit, plan_reference

VEH = VehicleConfig()
SMALL = dataclasses.replace(PlannerConfig(), num_d=7, num_t=6, risk_samples=25, post_samples=4)
FREE = dataclasses.replace(SMALL, xt_end_speed="free")
V_DES = 26.4
RAMP_START = VehicleState(x_m=40.0, y_m=-3.5, heading_rad=0.0, speed_mps=22.0)
MIDWAY = VehicleState(x_m=70.0, y_m=-2.1, heading_rad=0.035, speed_mps=23.0, accel_mps2=0.6, steer_rad=-0.002)
KINEMATIC = [REASONS.index(r) for r in ("speed", "accel", "curvature", "lat_accel", "steer_rate")]


def _nb(vid, lane, x, y, v, *, h=0.0, a=0.0, length=4.5):
    return Neighbour(vid, lane, VehicleState(x_m=x, y_m=y, heading_rad=h, speed_mps=v, accel_mps2=a), length_m=length)


TRAFFIC = (_nb("fv", 1, 85.0, 0.0, 22.0), _nb("rv", 0, 22.0, -3.5, 21.0), _nb("lead", 0, 95.0, -3.5, 20.0))


def _kwargs(obstacles=(), **over):
    return dict(y_target_m=0.0, x_limit_m=180.0, obstacles=list(obstacles), desired_speed_mps=V_DES) | over


def _dense_arc_length(a, x_e):
    """int_0^x_e sqrt(1 + y'^2) dx of y(x) with coefficients ``a`` by adaptive quadrature."""
    slope = np.polynomial.polynomial.polyder(a)
    return quad(
        lambda x: math.sqrt(1.0 + np.polynomial.polynomial.polyval(x, slope) ** 2),
        0.0,
        x_e,
        epsabs=0,
        epsrel=1e-13,
        limit=200,
    )[0]


# --- sampling (eqs 5-6) ---------------------------------------------------------------------------


def test_boundary_conditions_hold_for_every_candidate():
    planner = ArrowClusterPlanner(PlannerConfig(), VEH)
    plan = planner.plan(PlanRequest(MIDWAY, **_kwargs(TRAFFIC)))
    c = plan.candidates
    M, N = c.shape
    assert (M, N) == (20, 20)
    a = c.yx_coeffs  # (M, 6) in x - x_s
    b = c.xt_coeffs.reshape(M, N, 6)  # in t - t0
    xe, T = c.grid("x_end_m"), c.grid("t_end_s")
    L = VEH.wheelbase_m
    slope = math.tan(MIDWAY.heading_rad)
    ev = quintic.evaluate
    np.testing.assert_allclose(ev(a, 0.0), MIDWAY.y_m, atol=1e-9)
    np.testing.assert_allclose(ev(a, 0.0, 1), slope, atol=1e-9)
    np.testing.assert_allclose(ev(a, 0.0, 2), (1 + slope**2) ** 1.5 * math.tan(MIDWAY.steer_rad) / L, atol=1e-9)
    for order, target in ((0, 0.0), (1, 0.0), (2, 0.0)):  # y_target, level, straight
        np.testing.assert_allclose(ev(a, xe[:, 0], order), target, atol=1e-9)
    phi, v, acc, k = MIDWAY.heading_rad, MIDWAY.speed_mps, MIDWAY.accel_mps2, math.tan(MIDWAY.steer_rad) / L
    np.testing.assert_allclose(ev(b, 0.0), 0.0, atol=1e-9)
    np.testing.assert_allclose(ev(b, 0.0, 1), v * math.cos(phi), atol=1e-9)
    np.testing.assert_allclose(ev(b, 0.0, 2), acc * math.cos(phi) - v * v * k * math.sin(phi), atol=1e-9)
    np.testing.assert_allclose(ev(b, T), xe, atol=1e-9)  # couples the samplings: end at x_e(m)
    np.testing.assert_allclose(ev(b, T, 1), PlannerConfig().v_comfort_mps, atol=1e-9)
    np.testing.assert_allclose(ev(b, T, 2), 0.0, atol=1e-9)
    np.testing.assert_allclose(c.v_end_mps, PlannerConfig().v_comfort_mps)
    # eqs 5-6 within the kinematic band: x_e evenly spaced (bin centres), each x_e's durations too
    np.testing.assert_allclose(np.diff(xe[:, 0]), np.diff(xe[:, 0])[0], rtol=1e-9)
    np.testing.assert_allclose(np.diff(T, axis=1), np.diff(T, axis=1)[:, :1] * np.ones((1, N - 1)), rtol=1e-9)
    assert np.all(np.diff(T, axis=1) > 0)
    cfg = PlannerConfig()
    assert cfg.d_min_m <= xe.min() and xe.max() <= cfg.d_max_m
    assert cfg.t_min_s <= T.min() and T.max() <= cfg.t_max_s


@pytest.mark.parametrize("cfg", [SMALL, FREE], ids=["comfort", "free"])
@pytest.mark.parametrize(
    "start", [RAMP_START, MIDWAY, dataclasses.replace(RAMP_START, speed_mps=9.0, accel_mps2=-1.5)], ids=str
)
def test_sampled_candidates_can_be_driven(cfg, start):
    """Every candidate's x-t profile keeps speed and acceleration within the limits at the
    samples (the band), and the band spans braking and accelerating lane changes."""
    dense = dataclasses.replace(cfg, num_d=10, num_t=8)
    plan = ArrowClusterPlanner(dense, VEH).plan(PlanRequest(start, **_kwargs(v_end_mps=start.speed_mps + 1.0)))
    c = plan.candidates
    tol = 1e-6
    for i in range(c.m.size):
        s = np.linspace(0.0, 1.0, dense.risk_samples)
        xd = quintic.evaluate(c.xt_coeffs[i], s * c.t_end_s[i], 1)
        xdd = quintic.evaluate(c.xt_coeffs[i], s * c.t_end_s[i], 2)
        assert xd.min() >= VEH.min_speed_mps - tol and xd.max() <= VEH.max_speed_mps + tol
        assert xdd.min() >= -VEH.max_decel_mps2 - tol and xdd.max() <= VEH.max_accel_mps2 + tol
    # only the path's slope (the speed and acceleration along it) can still push one over a
    # longitudinal limit; the lateral limits (curvature, lateral acceleration) are the check's
    assert np.isin(c.reason, [REASONS.index("speed"), REASONS.index("accel")]).mean() < 0.05
    # braking and accelerating: ending behind and ahead of a ghost that keeps the start speed
    ghost = start.speed_mps * math.cos(start.heading_rad) * c.t_end_s
    assert (c.x_end_m < ghost - 5.0).any() and (c.x_end_m > ghost + 5.0).any()


def test_feasible_candidates_respect_the_limits_when_sampled_densely():
    """The check runs at ``risk_samples`` times; between them a feasible candidate exceeds no
    limit by more than 0.1 % of it (measured: 0.04 % for acceleration at 50 samples)."""
    rate_limit = 0.05  # rad/s: binds on some candidates of these starts (asserted below)
    bitten = 0
    limits = Limits.from_config(VEH, max_steer_rate_radps=rate_limit).bounds()
    for cfg in (PlannerConfig(), dataclasses.replace(PlannerConfig(), xt_end_speed="free")):
        planner = ArrowClusterPlanner(cfg, VEH, max_steer_rate_radps=rate_limit)
        for start in (RAMP_START, MIDWAY, dataclasses.replace(RAMP_START, speed_mps=8.0)):
            plan = planner.plan(
                PlanRequest(start, **_kwargs(x_limit_m=math.inf, v_end_mps=min(24.0, start.speed_mps + 3)))
            )
            c = plan.candidates
            assert c.feasible.mean() > 0.4
            bitten += plan.reasons["steer_rate"]
            for i in np.flatnonzero(c.feasible):
                t = np.linspace(0.0, c.t_end_s[i], 1001)
                a, b = c.yx_coeffs[c.m[i]], c.xt_coeffs[i]
                xr, _, v, acc, kappa = candidate_motion(a, b, t)
                rate = candidate_steer_rate(a, b, t, wheelbase_m=VEH.wheelbase_m)
                motion = (("speed", v), ("accel", acc), ("curvature", kappa), ("lat_accel", v * v * kappa))
                for name, val in (*motion, ("steer_rate", rate)):
                    lo, hi = limits[name]
                    slack = 1e-3 * max(abs(lo), abs(hi))
                    assert lo - slack <= val.min() and val.max() <= hi + slack, (name, i)
    assert bitten > 0


def test_an_undrivable_start_gets_the_printed_grid_and_no_plan():
    """At 33 m/s (the top speed) asked to end at 1 m/s within 6 s, no end distance keeps the
    limits: the candidates are eq. 6's grid as printed and all fail."""
    cfg = dataclasses.replace(SMALL, t_max_s=4.0)
    plan = ArrowClusterPlanner(cfg, VEH).plan(
        PlanRequest(dataclasses.replace(RAMP_START, speed_mps=33.0), **_kwargs(v_end_mps=1.0))
    )
    x_e, t_e = paper_grid(cfg)
    np.testing.assert_allclose(plan.candidates.grid("x_end_m")[:, 0], x_e)
    np.testing.assert_allclose(plan.candidates.grid("t_end_s"), t_e)
    assert not plan.ok and plan.reasons["ok"] == 0


def test_both_gaps_are_candidates_and_the_checks_pick():
    """An FV alongside at the AV's speed: the band holds lane changes that end ahead of it and
    behind it. With the FV 15 m back only ahead ones are safe (accelerating), 15 m forward only
    behind ones (braking); the choice is the cheapest safe one, no rule."""
    planner = ArrowClusterPlanner(PlannerConfig(), VEH)
    start = dataclasses.replace(RAMP_START, x_m=0.0)

    def plan_with_fv_at(gap):
        fv = _nb("fv", 1, gap, 0.0, start.speed_mps)
        plan = planner.plan(PlanRequest(start, **_kwargs([fv], x_limit_m=math.inf, v_end_mps=start.speed_mps)))
        c = plan.candidates
        return plan, c.x_end_m > gap + start.speed_mps * c.t_end_s  # ends ahead of the FV

    plan, ahead = plan_with_fv_at(0.0)
    drivable = ~np.isin(plan.candidates.reason, KINEMATIC)
    assert (drivable & ahead).sum() > 100 and (drivable & ~ahead).sum() > 100
    assert not plan.ok  # alongside, neither gap is safe now
    for gap, side in ((-15.0, True), (15.0, False)):
        plan, ahead = plan_with_fv_at(gap)
        c = plan.candidates
        assert plan.ok and c.feasible.sum() > 40
        assert np.all(ahead[c.feasible] == side)
        assert plan.chosen == int(np.argmin(np.where(c.feasible, c.U_total, np.inf)))


# --- losses (eqs 8-11) ----------------------------------------------------------------------------


def test_closed_form_losses_equal_quadrature():
    cfg = SMALL
    plan = ArrowClusterPlanner(cfg, VEH).plan(PlanRequest(MIDWAY, **_kwargs()))
    c = plan.candidates
    for idx in (0, 11, c.m.size - 1):
        a, b = c.yx_coeffs[c.m[idx]], c.xt_coeffs[idx]
        xe, T = c.x_end_m[idx], c.t_end_s[idx]

        def integral(f, upper):
            return quad(f, 0.0, upper, epsabs=0, epsrel=1e-12, limit=200)[0]

        def sq(coef, order, shift=0.0):
            d = np.polynomial.polynomial.polyder(coef, order)
            return lambda s: (np.polynomial.polynomial.polyval(s, d) - shift) ** 2

        i_yx = (_dense_arc_length(a, xe), integral(sq(a, 2), xe), integral(sq(a, 3), xe))
        i_xt = (integral(sq(b, 1, shift=V_DES), T), integral(sq(b, 2), T), integral(sq(b, 3), T))
        for r in range(3):
            assert getattr(c, f"I_yx_{r + 1}")[idx] == pytest.approx(i_yx[r], rel=1e-8)
            assert getattr(c, f"I_xt_{r + 1}")[idx] == pytest.approx(i_xt[r], rel=1e-8)
        u_yx = cfg.w_yx_1 * i_yx[0] + cfg.w_yx_2 * i_yx[1] + cfg.w_yx_3 * i_yx[2]
        u_xt = cfg.w_xt_1 * i_xt[0] + cfg.w_xt_2 * i_xt[1] + cfg.w_xt_3 * i_xt[2]
        assert c.U_yx[idx] == pytest.approx(u_yx, rel=1e-8)
        assert c.U_xt[idx] == pytest.approx(u_xt, rel=1e-8)
        assert c.U_total[idx] == pytest.approx(cfg.w_yx * u_yx + cfg.w_xt * u_xt, rel=1e-8)


def test_arc_length_matches_a_dense_integral_even_for_steep_short_lane_changes():
    """Gauss-Legendre over 8 nodes: within 1e-5 of adaptive quadrature, from the paper's cluster
    at 22 m/s to the short cluster (5-45 m) from a crawl; the second-order form x_e + 1/2 int y'^2
    would be 3.7 % off there."""
    slow = dataclasses.replace(PlannerConfig(), d_min_m=5.0, d_max_m=45.0)
    worst_approx = 0.0
    for cfg, start in ((PlannerConfig(), RAMP_START), (slow, dataclasses.replace(RAMP_START, speed_mps=1.0))):
        plan = ArrowClusterPlanner(cfg, VEH).plan(
            PlanRequest(start, **_kwargs(x_limit_m=math.inf, v_end_mps=start.speed_mps + 3))
        )
        c = plan.candidates
        for m in range(c.shape[0]):
            idx = m * c.shape[1]
            a, xe = c.yx_coeffs[m], c.x_end_m[idx]
            dense = _dense_arc_length(a, xe)
            assert c.I_yx_1[idx] == pytest.approx(dense, rel=1e-5)
            worst_approx = max(worst_approx, abs(xe + 0.5 * quintic.integral_sq_derivative(a, xe, 1) - dense) / dense)
    assert worst_approx > 0.01  # why the planner integrates rather than expanding the square root


def test_u_yx_has_an_interior_minimum_in_x_e_and_the_printed_length_term_has_none():
    """From the ramp centre at 22 m/s: U_yx over the band's end distances falls, then rises
    (its minimum strictly inside); with the printed first term int y'^2 dx instead of the arc
    length it would only fall (the longest candidate always wins)."""
    plan = ArrowClusterPlanner(PlannerConfig(), VEH).plan(PlanRequest(RAMP_START, **_kwargs(x_limit_m=math.inf)))
    c = plan.candidates
    N = c.shape[1]
    u_yx, x_e = c.U_yx[::N], c.x_end_m[::N]
    best = int(np.argmin(u_yx))
    assert 0 < best < u_yx.size - 1
    assert np.all(np.diff(u_yx[: best + 1]) < 0) and np.all(np.diff(u_yx[best:]) > 0)
    cfg = PlannerConfig()
    printed = (
        cfg.w_yx_1 * np.array([quintic.integral_sq_derivative(a, xe, 1) for a, xe in zip(c.yx_coeffs, x_e)])
        + cfg.w_yx_2 * c.I_yx_2[::N]
        + cfg.w_yx_3 * c.I_yx_3[::N]
    )
    assert np.all(np.diff(printed) < 0)


def _nominal_integrals(x_e, T, *, v0=22.0, v1=None, w=3.5, v_des=V_DES):
    """The unweighted integrals of eqs 9-10 for a w lane change over x_e in T from v0 (end speed
    v1, default the average-speed-consistent 2 x_e / T - v0)."""
    v1 = 2.0 * x_e / T - v0 if v1 is None else v1
    a = quintic.solve(p0=0.0, v0=0.0, a0=0.0, p1=w, v1=0.0, a1=0.0, T=x_e)
    arc = _dense_arc_length(a, x_e)
    b = quintic.solve(p0=0.0, v0=v0, a0=0.0, p1=x_e, v1=v1, a1=0.0, T=T)
    i_xt = quintic.integral_sq_derivative(b, T, 1) - 2 * v_des * x_e + v_des**2 * T
    isd = quintic.integral_sq_derivative
    return np.array([arc, isd(a, x_e, 2), isd(a, x_e, 3)]), np.array([i_xt, isd(b, T, 2), isd(b, T, 3)])


@pytest.mark.parametrize("which", ["defaults", "paper.toml"])
def test_weights_follow_the_stated_principle(which, paper):
    """The nominal lane change (3.5 m in 4.5 s, 22 -> 24 m/s, 103.5 m) is where U_yx (over x_e)
    and U_xt (over T at its average speed) are stationary, each equal to 1, with the two
    smoothing terms of each taking equal shares; a risk distance of 6.125 adds 1 (3 figures)."""
    cfg = PlannerConfig() if which == "defaults" else paper.planner
    w_yx = np.array([cfg.w_yx_1, cfg.w_yx_2, cfg.w_yx_3])
    w_xt = np.array([cfg.w_xt_1, cfg.w_xt_2, cfg.w_xt_3])
    x_n, t_n, h = 103.5, 4.5, 1e-3
    i_yx, i_xt = _nominal_integrals(x_n, t_n)
    assert w_yx @ i_yx == pytest.approx(1.0, rel=5e-3) and w_xt @ i_xt == pytest.approx(1.0, rel=5e-3)
    d_yx = (_nominal_integrals(x_n + h, t_n)[0] - _nominal_integrals(x_n - h, t_n)[0]) / (2 * h)
    along = [_nominal_integrals(23.0 * t, t)[1] for t in (t_n + h, t_n - h)]  # at the nominal average speed
    d_xt = (along[0] - along[1]) / (2 * h)
    for w, d in ((w_yx, d_yx), (w_xt, d_xt)):
        shares = w * d
        assert abs(shares.sum()) < 5e-3 * abs(shares[0])  # stationary
        assert shares[1] == pytest.approx(shares[2], rel=1e-2)  # equal shares of the balance
    assert cfg.w_risk * (1.0 / -math.expm1(-6.125) - 1.0) == pytest.approx(1.0, rel=5e-3)


def test_risk_grows_as_the_fv_closes_in():
    planner = ArrowClusterPlanner(SMALL, VEH)
    smooth = planner.plan(
        PlanRequest(RAMP_START, **_kwargs())
    ).chosen  # the pick without traffic (same grid: no obstacle enters it)
    chosen_risk, best = [], []
    for gap in (40.0, 30.0, 22.0, 15.0, 10.0, 6.0):
        plan = planner.plan(PlanRequest(RAMP_START, **_kwargs([_nb("fv", 1, RAMP_START.x_m + gap, 0.0, 22.0)])))
        chosen_risk.append(plan.candidates.U_risk[smooth])
        best.append(plan.candidates.U_risk.min())
    assert np.all(np.diff(chosen_risk) > 0)
    assert np.all(np.diff(best) > 0)  # even the safest candidate gets riskier
    assert best[0] == pytest.approx(1.0, abs=1e-3)  # far away the term tends to 1 (one obstacle)
    assert chosen_risk[-1] > 2.0


def test_without_traffic_the_cheapest_feasible_candidate_wins_inside_the_grid():
    cfg = PlannerConfig()
    for start in (RAMP_START, dataclasses.replace(RAMP_START, speed_mps=18.0), MIDWAY):
        plan = ArrowClusterPlanner(cfg, VEH).plan(PlanRequest(start, **_kwargs(x_limit_m=math.inf)))
        c = plan.candidates
        assert plan.ok and np.all(c.U_risk == 0.0)
        smooth = cfg.w_yx * c.U_yx + cfg.w_xt * c.U_xt
        assert plan.chosen == int(np.argmin(np.where(c.feasible, smooth, np.inf)))
        assert plan.losses["U_total"] == pytest.approx(smooth[plan.chosen])
        M, N = c.shape
        assert 0 < c.m[plan.chosen] < M - 1 and 0 < c.n[plan.chosen] < N - 1


# --- feasibility ----------------------------------------------------------------------------------


def test_candidates_end_within_the_x_limit_and_none_when_nothing_fits():
    """The ramp end is part of the state: the band's end distances stop at x_limit (so no
    candidate is spent beyond it); with 5 m left nothing can be driven, and every candidate
    (eq. 6's printed grid) fails on it."""
    planner = ArrowClusterPlanner(SMALL, VEH)
    free = planner.plan(PlanRequest(RAMP_START, **_kwargs(x_limit_m=math.inf))).candidates
    plan = planner.plan(PlanRequest(RAMP_START, **_kwargs(x_limit_m=RAMP_START.x_m + 100.0)))
    c = plan.candidates
    assert free.x_end_m.max() > 100.0 >= c.x_end_m.max()
    assert plan.ok and plan.reasons["x_limit"] == 0
    none = planner.plan(PlanRequest(RAMP_START, **_kwargs(x_limit_m=RAMP_START.x_m + 5.0)))
    assert not none.ok and none.trajectory is None and none.chosen is None
    assert none.reasons["x_limit"] == c.m.size


def test_the_end_distances_stop_at_the_x_limit_and_none_is_spent_beyond_it():
    """The ramp-end bound of the sampling: with a lane end closer than the band's own far edge
    (155 m here), the end distances are the bin centres of [near, x_limit], so the far edge is
    the limit itself, up to rounding, and no candidate fails on it; just inside the limit
    (1e-6 m less) the edge moves with it."""
    planner = ArrowClusterPlanner(SMALL, VEH)
    M, N = SMALL.num_d, SMALL.num_t

    def far_edge(room: float) -> tuple[float, np.ndarray]:
        c = planner.plan(PlanRequest(RAMP_START, **_kwargs(x_limit_m=RAMP_START.x_m + room))).candidates
        x = c.x_end_m[::N]
        return x[-1] + (x[-1] - x[0]) / (2 * (M - 1)), c.reason  # the last centre plus half a bin

    free, _ = far_edge(math.inf)
    assert free > 150.0
    for room in (70.0, 100.0, 120.0, 120.0 - 1e-6):
        edge, reason = far_edge(room)
        assert edge == pytest.approx(room, rel=1e-12, abs=1e-9)
        assert not (reason == REASONS.index("x_limit")).any()


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_the_steering_limit_is_the_curvature_of_the_path(dtype):
    """One steep candidate (3.5 m over 8 m): with the steering limit 3 % above the largest
    curvature y''/(1 + y'^2)^1.5 at its samples it passes, 3 % below it fails on curvature
    (speed and acceleration limits loose, so that nothing else decides)."""
    cfg = dataclasses.replace(SMALL, num_d=1, num_t=1, d_min_m=8.0, d_max_m=8.0, t_min_s=0.8, t_max_s=0.8)
    start = dataclasses.replace(RAMP_START, speed_mps=10.0)
    loose = dataclasses.replace(VEH, max_accel_mps2=15.0, max_decel_mps2=15.0, max_lat_accel_mps2=15.0)
    kw = _kwargs(v_end_mps=10.0)
    c = ArrowClusterPlanner(cfg, loose, sample_dtype=dtype).plan(PlanRequest(start, **kw)).candidates
    x = quintic.evaluate(c.xt_coeffs[0], c.t_end_s[0] * np.linspace(0.0, 1.0, cfg.risk_samples))
    yp, ypp = (quintic.evaluate(c.yx_coeffs[0], x, order=r) for r in (1, 2))
    peak = np.abs(ypp / (1.0 + yp**2) ** 1.5).max()
    for factor, fails in ((1.03, False), (0.97, True)):
        veh = dataclasses.replace(loose, max_steer_rad=math.atan(factor * peak * VEH.wheelbase_m))
        reason = ArrowClusterPlanner(cfg, veh, sample_dtype=dtype).plan(PlanRequest(start, **kw)).candidates.reason[0]
        assert (REASONS[reason] == "curvature") == fails, (factor, REASONS[reason])


def test_ramp_end_needs_only_the_crossing_of_the_lane_line():
    """With the crossing rule the candidates may end after the lane does, up to the end distance
    whose curve just reaches the line there; the check stays exact on either side of it."""
    planner = ArrowClusterPlanner(SMALL, VEH)
    limit = RAMP_START.x_m + 80.0
    strict = planner.plan(PlanRequest(RAMP_START, **_kwargs(x_limit_m=limit))).candidates
    crossing = planner.plan(PlanRequest(RAMP_START, **_kwargs(x_limit_m=limit, clear_y_m=-0.75)))
    c = crossing.candidates
    assert strict.x_end_m.max() <= 80.0 < c.x_end_m.max()
    late = RAMP_START.x_m + c.x_end_m > limit
    assert late.sum() > c.m.size // 2 and crossing.ok
    y_at = np.array([np.polynomial.polynomial.polyval(limit - RAMP_START.x_m, c.yx_coeffs[m]) for m in c.m])
    assert np.all((c.reason == REASONS.index("x_limit")) == (late & (y_at < -0.75)))
    assert (c.reason == REASONS.index("x_limit")).sum() <= c.shape[1]  # at most the row at the bound's edge
    # the bound: the curve of the longest end distance allowed reaches the line at the lane end
    room = limit - RAMP_START.x_m
    x_max = end_distance_limit(
        ClusterGrid.from_config(SMALL), y_start=(-3.5, 0.0, 0.0), y_target_m=0.0, room_m=room, clear_y_m=-0.75
    )
    assert c.x_end_m.max() <= x_max
    a = quintic.solve(p0=-3.5, v0=0.0, a0=0.0, p1=0.0, v1=0.0, a1=0.0, T=x_max)
    assert quintic.evaluate(a, room) == pytest.approx(-0.75, abs=0.01)  # linear interpolation, 4.8 % steps


def test_end_speed_override_sets_the_x_t_end_condition():
    plan = ArrowClusterPlanner(SMALL, VEH).plan(PlanRequest(RAMP_START, **_kwargs(v_end_mps=19.0)))
    assert plan.ok and plan.trajectory.v_end_mps == 19.0
    b = plan.trajectory.b
    assert np.polynomial.polynomial.polyval(
        plan.trajectory.t_end_s, np.polynomial.polynomial.polyder(b)
    ) == pytest.approx(19.0, abs=1e-9)


def test_free_end_speed_is_the_minimum_jerk_profile_of_each_x_e_and_t():
    plan = ArrowClusterPlanner(FREE, VEH).plan(PlanRequest(MIDWAY, **_kwargs(v_end_mps=5.0)))  # v_end_mps is not used
    c = plan.candidates
    v0 = MIDWAY.speed_mps * math.cos(MIDWAY.heading_rad)
    assert plan.ok
    for i in range(c.m.size):
        b, T = c.xt_coeffs[i], c.t_end_s[i]
        assert quintic.evaluate(b, T, 1) == pytest.approx(c.v_end_mps[i], abs=1e-9)
        assert abs(b[5]) < 1e-12  # a quartic: no fifth-order term
    assert c.v_end_mps.min() < v0 < c.v_end_mps.max()
    assert plan.trajectory.v_end_mps == pytest.approx(c.v_end_mps[plan.chosen])


def test_stopped_vehicle_in_the_target_lane_blocks_every_candidate():
    stopped = _nb("stopped", 1, RAMP_START.x_m + 60.0, 0.0, 0.0)
    plan = ArrowClusterPlanner(PlannerConfig(), VEH).plan(PlanRequest(RAMP_START, **_kwargs([stopped])))
    assert not plan.ok
    assert plan.reasons["collision"] > 0 and plan.reasons["ok"] == 0
    assert sum(plan.reasons.values()) == 400
    # the loop then heads back to the ramp-lane centre with the same planner
    back = ArrowClusterPlanner(PlannerConfig(), VEH).plan(
        PlanRequest(MIDWAY, **_kwargs(y_target_m=-3.5, x_limit_m=math.inf, t_now_s=12.0))
    )
    assert back.ok
    tr = back.trajectory
    s0, s_end = tr.sample(0.0), tr.sample(tr.t_end_s)
    assert (s0.x_m, s0.y_m, s0.heading_rad, s0.speed_mps) == pytest.approx(
        (MIDWAY.x_m, MIDWAY.y_m, MIDWAY.heading_rad, MIDWAY.speed_mps), abs=1e-9
    )
    assert s0.steer_rad == pytest.approx(MIDWAY.steer_rad, abs=1e-9)
    assert (s_end.y_m, s_end.heading_rad) == pytest.approx((-3.5, 0.0), abs=1e-9)
    assert s_end.speed_mps == pytest.approx(tr.v_end_mps, abs=1e-9)


def test_trajectory_sample_starts_at_the_state_and_holds_v_comfort_after_t():
    plan = ArrowClusterPlanner(PlannerConfig(), VEH).plan(PlanRequest(MIDWAY, **_kwargs(t_now_s=3.0)))
    tr = plan.trajectory
    s0 = tr.sample(0.0)
    for f in ("x_m", "y_m", "heading_rad", "speed_mps", "accel_mps2", "steer_rad"):
        assert getattr(s0, f) == pytest.approx(getattr(MIDWAY, f), abs=1e-9), f
    end = tr.sample(tr.t_end_s)
    assert (end.x_m, end.y_m, end.heading_rad, end.speed_mps) == pytest.approx(
        (MIDWAY.x_m + tr.x_end_m, 0.0, 0.0, 24.0), abs=1e-9
    )
    later = tr.sample(tr.t_end_s + 1.5)
    assert later.x_m == pytest.approx(MIDWAY.x_m + tr.x_end_m + 1.5 * 24.0)
    assert tr.t_end_abs_s == pytest.approx(3.0 + tr.t_end_s)
    mid = tr.sample(0.5 * tr.t_end_s)
    assert -2.1 < mid.y_m < 0.0 and 20.0 < mid.speed_mps < 27.0


def test_replanning_from_a_sampled_state_continues_every_derivative():
    """State -> eq. 7 -> quintic -> state is lossless (and needs the sign fix in x'')."""
    planner = ArrowClusterPlanner(SMALL, VEH)
    tr = planner.plan(PlanRequest(RAMP_START, **_kwargs())).trajectory
    t = 0.37 * tr.t_end_s
    state = tr.sample(t)
    xr = quintic.evaluate(tr.b, t)
    new = planner.plan(PlanRequest(state, **_kwargs())).candidates
    ev = quintic.evaluate
    np.testing.assert_allclose(ev(new.xt_coeffs, 0.0, 1), ev(tr.b, t, 1), atol=1e-9)
    np.testing.assert_allclose(ev(new.xt_coeffs, 0.0, 2), ev(tr.b, t, 2), atol=1e-9)
    for order in (0, 1, 2):
        np.testing.assert_allclose(ev(new.yx_coeffs, 0.0, order), ev(tr.a, xr, order), atol=1e-9)


def test_candidate_table_frame_and_paths():
    plan = ArrowClusterPlanner(SMALL, VEH).plan(PlanRequest(RAMP_START, **_kwargs(TRAFFIC)))
    df = candidates_frame(plan.candidates)
    M, N = plan.candidates.shape
    assert len(df) == M * N and list(df.columns) == list(plan.candidates.COLUMNS)
    assert df["reason"].value_counts().to_dict() == plan.reasons
    assert df.loc[plan.chosen, "feasible"] and df.loc[plan.chosen, "U_total"] == df.loc[df.feasible, "U_total"].min()
    x, y = plan.candidate_paths(num_points=30)
    assert x.shape == y.shape == (M, N, 30)
    np.testing.assert_allclose(x[..., 0], RAMP_START.x_m)
    np.testing.assert_allclose(y[..., 0], RAMP_START.y_m)
    np.testing.assert_allclose(x[..., -1], RAMP_START.x_m + plan.candidates.grid("x_end_m"), atol=1e-9)
    np.testing.assert_allclose(y[..., -1], 0.0, atol=1e-9)


def test_rejects_non_finite_input():
    with pytest.raises(ValueError):
        ArrowClusterPlanner(SMALL, VEH).plan(
            PlanRequest(dataclasses.replace(RAMP_START, speed_mps=math.nan), **_kwargs())
        )


def test_the_short_cluster_built_by_replace_plans_from_a_stop():
    """The method's second cluster (dataclasses.replace on the config): from a standstill 20 m
    before the ramp end its candidates are short, slow and end by the lane line."""
    p = PlannerConfig()
    slow = dataclasses.replace(
        p, d_min_m=p.slow_d_min_m, d_max_m=p.slow_d_max_m, t_max_s=p.slow_t_max_s, v_end_band_mps=p.slow_v_end_band_mps
    )
    stop = VehicleState(x_m=160.0, y_m=-3.5, heading_rad=0.0, speed_mps=0.0)
    plan = ArrowClusterPlanner(slow, VEH).plan(
        PlanRequest(stop, **_kwargs(x_limit_m=179.0, v_end_mps=5.0, clear_y_m=-0.75))
    )
    assert plan.ok
    c = plan.candidates
    assert p.slow_d_min_m <= c.x_end_m.min() and c.x_end_m.max() <= p.slow_d_max_m
    assert np.isin(c.reason, KINEMATIC).mean() < 0.5


# --- the vectorised planner against the reference loop --------------------------------------------

SCENES = {
    "traffic": (RAMP_START, TRAFFIC),
    "midway": (MIDWAY, TRAFFIC),
    "tilted": (MIDWAY, (_nb("fv", 1, 80.0, 0.2, 21.0, h=-0.02), _nb("rv", 0, 55.0, -3.5, 24.0, h=0.01))),
    "close_fv": (RAMP_START, (_nb("fv", 1, 48.0, 0.0, 22.0),)),
    "empty": (RAMP_START, ()),
    "offset": (RAMP_START, (_nb("straddling", 1, 60.0, 2.1, 22.0),)),  # |dy| just inside the overlap width
    "seven_obstacles": (
        MIDWAY,
        tuple(_nb(f"o{i}", i % 2, 20.0 + 15 * i, -3.5 * (1 - i % 2), 18.0 + i) for i in range(7)),
    ),  # more than the preallocated buffers
    # the gap rule at its edge: a faster follower in the target lane, 13.5 m (bumper to bumper) behind
    "closing_follower": (RAMP_START, (_nb("m", 1, RAMP_START.x_m - 18.0, 0.0, 25.0),)),
    # merging slowly near the ramp end (the short cluster's case): steep paths, curvature limits bind
    "slow": (VehicleState(x_m=140.0, y_m=-3.5, heading_rad=0.0, speed_mps=6.0), (_nb("fv", 1, 170.0, 0.0, 8.0),)),
}


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize(
    "variant",
    [
        "default",
        "const_accel",
        "no_lateral_weight",
        "no_longitudinal_weight",
        "one_candidate",
        "long_post_horizon",
        "no_post_horizon",
        "ramp_end_crossing",
        "free_end_speed",
        "short_cluster",
        "steer_rate",
    ],
)
def test_vectorised_matches_reference_loop(scene, dtype, variant):
    cfg = {
        "default": SMALL,
        "const_accel": dataclasses.replace(SMALL, prediction="constant_acceleration"),
        "no_lateral_weight": dataclasses.replace(SMALL, p1=0.0),
        "no_longitudinal_weight": dataclasses.replace(SMALL, p2=0.0),
        "one_candidate": dataclasses.replace(SMALL, num_d=1, num_t=1, risk_samples=2),
        "long_post_horizon": dataclasses.replace(SMALL, risk_samples=2, post_samples=12),  # more post rows than samples
        "no_post_horizon": dataclasses.replace(SMALL, post_horizon_s=0.0),
        "ramp_end_crossing": SMALL,
        "free_end_speed": FREE,
        "short_cluster": dataclasses.replace(SMALL, d_min_m=5.0, d_max_m=45.0, t_max_s=6.0, v_end_band_mps=5.0),
        "steer_rate": SMALL,
    }[variant]
    # 0.02 rad/s: the short lane changes at 22 m/s steer faster, so the rate check decides some candidates
    rate = {"max_steer_rate_radps": 0.02 if variant == "steer_rate" else math.inf}
    start, obstacles = SCENES[scene]
    if variant == "const_accel":
        obstacles = tuple(
            dataclasses.replace(o, state=dataclasses.replace(o.state, accel_mps2=-2.5)) for o in obstacles
        )
    kw = _kwargs(obstacles)
    if variant == "ramp_end_crossing":  # a lane end 70 m ahead, crossing only, another end speed
        kw.update(x_limit_m=start.x_m + 70.0, clear_y_m=-0.75, v_end_mps=start.speed_mps)
    if variant == "short_cluster":  # as the proposed method plans it (v_end: the start speed + the band)
        kw.update(v_end_mps=start.speed_mps + cfg.v_end_band_mps)
    vec = ArrowClusterPlanner(cfg, VEH, sample_dtype=dtype, **rate).plan(PlanRequest(start, **kw))
    vc = vec.candidates
    # stage 1 (sampling) on its own; the later stages on the candidates the planner sampled, so
    # that rounding in the band arithmetic is not amplified by a near-zero risk distance
    sampled = plan_reference(cfg, VEH, PlanRequest(start, **kw), **rate).candidates
    for name in ("x_end_m", "t_end_s"):
        np.testing.assert_allclose(getattr(vc, name), getattr(sampled, name), rtol=1e-9, atol=1e-12, err_msg=name)
    M, N = vc.shape
    ref = plan_reference(
        cfg, VEH, PlanRequest(start, **kw), **rate, samples=(vc.x_end_m[::N].copy(), vc.t_end_s.reshape(M, N).copy())
    )
    np.testing.assert_array_equal(vc.reason, ref.candidates.reason)
    assert vec.reasons == ref.reasons
    assert vec.chosen == ref.chosen and vec.ok == ref.ok
    rc = ref.candidates
    for name in ("x_end_m", "t_end_s", "v_end_mps", "U_yx", "U_xt", *vc.INTEGRALS):
        scale = np.abs(getattr(rc, name)).max()
        np.testing.assert_allclose(getattr(vc, name), getattr(rc, name), rtol=1e-9, atol=1e-11 * scale, err_msg=name)
    # the risk term: float32 sample arithmetic resolves positions to ~1e-6 of the distance
    rtol_risk = 1e-9 if dtype is np.float64 else 1e-2
    for name in ("U_risk", "U_total"):
        np.testing.assert_allclose(getattr(vc, name), getattr(rc, name), rtol=rtol_risk, atol=1e-9, err_msg=name)
    np.testing.assert_allclose(vc.xt_coeffs, rc.xt_coeffs, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(vc.yx_coeffs, rc.yx_coeffs, rtol=1e-12, atol=1e-15)


states = st.builds(
    VehicleState,
    x_m=st.floats(0.0, 150.0),
    y_m=st.floats(-3.5, 0.0),
    heading_rad=st.floats(-0.12, 0.12),
    speed_mps=st.one_of(st.just(0.0), st.floats(12.0, 33.0)),  # standing, or moving
    accel_mps2=st.floats(-3.0, 3.0),
    steer_rad=st.floats(-0.03, 0.03),
)
neighbours = st.lists(
    st.builds(
        lambda x, lane, v, h: _nb("o", lane, x, -3.5 if lane == 0 else 0.0, v, h=h),
        st.floats(0.0, 250.0),
        st.sampled_from([0, 1]),
        st.floats(0.0, 30.0),
        st.sampled_from([0.0, 0.01]),
    ),
    max_size=3,
)
_PLANNERS: dict[tuple[str, str], ArrowClusterPlanner] = {}


def _planner(cfg: PlannerConfig, dtype) -> ArrowClusterPlanner:
    # hypothesis re-runs the test body; one planner (and its buffers) per configuration for all examples
    key = (cfg.xt_end_speed, np.dtype(dtype).name)
    return _PLANNERS.setdefault(key, ArrowClusterPlanner(cfg, VEH, sample_dtype=dtype))


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(start=states, obstacles=neighbours, free=st.booleans(), v_end=st.floats(0.0, 30.0))
def test_property_equals_the_reference_loop_on_random_scenes(start, obstacles, free, v_end):
    """Same choice and the same reason for every candidate as the per-candidate loop (float64),
    no NaN anywhere, and the float32 planner never chooses a candidate the loop rejects."""
    cfg = FREE if free else SMALL
    kw = _kwargs(obstacles, v_end_mps=v_end)
    plan = _planner(cfg, np.float64).plan(PlanRequest(start, **kw))
    ref = plan_reference(cfg, VEH, PlanRequest(start, **kw))
    c = plan.candidates
    np.testing.assert_array_equal(c.reason, ref.candidates.reason)
    assert plan.chosen == ref.chosen
    for name in ("U_yx", "U_xt", "U_risk", "U_total", "t_end_s", "v_end_mps"):
        assert np.all(np.isfinite(getattr(c, name))), name
    assert sum(plan.reasons.values()) == c.m.size
    assert plan.ok == bool(c.feasible.any())
    fast = _planner(cfg, np.float32).plan(PlanRequest(start, **kw))
    if fast.ok:
        assert ref.candidates.feasible[fast.chosen], REASONS[ref.candidates.reason[fast.chosen]]
        for t in np.linspace(0.0, fast.trajectory.t_end_s + 1.0, 7):
            s = fast.trajectory.sample(t)
            assert all(math.isfinite(v) for v in (s.x_m, s.y_m, s.heading_rad, s.speed_mps, s.accel_mps2, s.steer_rad))


def _candidate_trajectory(plan, idx):
    c = plan.candidates
    return QuinticTrajectory(
        x0_m=c.x0_m,
        t0_s=c.t0_s,
        a=c.yx_coeffs[c.m[idx]],
        b=c.xt_coeffs[idx],
        x_end_m=float(c.x_end_m[idx]),
        t_end_s=float(c.t_end_s[idx]),
        v_end_mps=float(c.v_end_mps[idx]),
        wheelbase_m=VEH.wheelbase_m,
    )


def test_is_safe_agrees_with_the_planners_collision_flags():
    planner = ArrowClusterPlanner(PlannerConfig(), VEH)
    obstacles = [_nb("fv", 1, 75.0, 0.0, 22.0), _nb("rv", 0, 10.0, -3.5, 22.0)]  # some safe, some not
    plan = planner.plan(PlanRequest(RAMP_START, **_kwargs(obstacles)))
    assert plan.ok
    assert planner.is_safe(plan.trajectory, t_from_s=0.0, obstacles=obstacles)
    collide = np.flatnonzero(plan.candidates.reason == REASONS.index("collision"))
    assert collide.size > 0
    for idx in collide[:: max(1, collide.size // 8)]:
        assert not planner.is_safe(_candidate_trajectory(plan, idx), t_from_s=0.0, obstacles=obstacles)
    # halfway through, the FV brakes hard to a stop right in the merge zone: the rest is unsafe
    t = 0.5 * plan.trajectory.t_end_s
    x_av = plan.trajectory.sample(t).x_m
    braked = [_nb("fv", 1, x_av + 12.0, 0.0, 0.0), obstacles[1]]
    assert not planner.is_safe(plan.trajectory, t_from_s=t, obstacles=braked)
    assert planner.is_safe(plan.trajectory, t_from_s=t, obstacles=[])


def test_vectorised_motion_matches_sample_and_the_plan_summary():
    plan = ArrowClusterPlanner(SMALL, VEH).plan(PlanRequest(MIDWAY, **_kwargs()))
    tr = plan.trajectory
    t = np.array([0.0, 0.3, 0.5 * tr.t_end_s, tr.t_end_s, tr.t_end_s + 2.0])
    x, y, v = tr.motion(t)
    for i, ti in enumerate(t):
        s = tr.sample(ti)
        assert (x[i], y[i], v[i]) == pytest.approx((s.x_m, s.y_m, s.speed_mps), abs=1e-9)
    assert plan.losses["U_total"] == pytest.approx(plan.candidates.U_total[plan.chosen])
    frame = candidate_paths_frame(plan, num_points=12)
    assert len(frame) == plan.candidates.m.size * 12
    chosen = frame[frame.chosen]
    assert len(chosen) == 12 and chosen.feasible.all()
    assert chosen.x_m.iloc[-1] == pytest.approx(MIDWAY.x_m + tr.x_end_m)
    assert chosen.t_s.iloc[-1] == pytest.approx(tr.t_end_s)


def _motion_written_out(tr, t_rel_s):
    """``QuinticTrajectory.motion`` as first written (the oracle): one ``evaluate`` call per quantity."""
    t = np.clip(np.asarray(t_rel_s, dtype=float), 0.0, None)
    tc = np.minimum(t, tr.t_end_s)
    xr = quintic.evaluate(tr.b, tc)
    v = quintic.evaluate(tr.b, tc, 1) * np.sqrt(1.0 + quintic.evaluate(tr.a, xr, 1) ** 2)
    after = t > tr.t_end_s
    xr = np.where(after, tr.x_end_m + tr.v_end_mps * (t - tr.t_end_s), xr)
    y = quintic.evaluate(tr.a, np.minimum(xr, tr.x_end_m))
    return tr.x0_m + xr, y, np.where(after, tr.v_end_mps, v)


def _sample_written_out(tr, t_rel_s):
    """``QuinticTrajectory.sample`` with the bicycle's array function (the oracle), as a tuple of floats."""
    t = max(float(t_rel_s), 0.0)
    a, b = tr.a.tolist(), tr.b.tolist()
    if t >= tr.t_end_s:
        y_end = quintic.evaluate_scalar(a, tr.x_end_m)
        return (tr.x0_m + tr.x_end_m + tr.v_end_mps * (t - tr.t_end_s), y_end, 0.0, tr.v_end_mps, 0.0, 0.0)
    xr, xd, xdd = (quintic.evaluate_scalar(b, t, r) for r in range(3))
    y, yp, ypp = (quintic.evaluate_scalar(a, xr, r) for r in range(3))
    v, acc, kappa = motion_along_path(x_dot_mps=xd, x_ddot_mps2=xdd, slope=yp, slope_dx_per_m=ypp)
    steer = float(steer_from_curvature(kappa, wheelbase_m=tr.wheelbase_m))
    return (tr.x0_m + xr, y, math.atan(yp), float(v), float(acc), steer)


def test_motion_and_sample_are_their_written_out_formulas_bit_for_bit():
    """``motion`` evaluates derivative coefficients cached per trajectory and ``sample`` the bicycle's
    formulas in plain floats: every number is that of the array functions, on a plan's candidates and
    on random trajectories with zero coefficients of either sign."""
    plan = ArrowClusterPlanner(SMALL, VEH).plan(PlanRequest(MIDWAY, **_kwargs(TRAFFIC)))
    trajectories = [_candidate_trajectory(plan, i) for i in range(0, plan.candidates.m.size, 5)]
    rng = np.random.default_rng(3)
    for _ in range(30):
        a, b = (
            rng.normal(size=6) * [1.0, 0.1, 1e-2, 1e-3, 1e-5, 1e-7],
            rng.normal(size=6) * [0.0, 20.0, 1.0, 0.3, 0.1, 0.01],
        )
        a[rng.integers(0, 6)], b[rng.integers(3, 6)] = -0.0, 0.0
        trajectories.append(
            QuinticTrajectory(
                x0_m=rng.uniform(0.0, 100.0),
                t0_s=rng.uniform(0.0, 30.0),
                a=a,
                b=b,
                x_end_m=rng.uniform(10.0, 120.0),
                t_end_s=rng.uniform(1.0, 6.0),
                v_end_mps=rng.uniform(0.0, 30.0),
                wheelbase_m=VEH.wheelbase_m,
            )
        )
    for tr in trajectories:
        t = np.concatenate([[-0.5, 0.0, tr.t_end_s], rng.uniform(0.0, tr.t_end_s + 2.0, 39)])
        for times in (t, t.reshape(6, 7), float(t[4])):
            for got, want in zip(tr.motion(times), _motion_written_out(tr, times), strict=True):
                assert np.shape(got) == np.shape(want) and np.asarray(got).tobytes() == np.asarray(want).tobytes()
        for ti in t[::3]:
            s = tr.sample(ti)
            got = (s.x_m, s.y_m, s.heading_rad, s.speed_mps, s.accel_mps2, s.steer_rad)
            assert all(type(v) is float for v in got)
            assert [v.hex() for v in got] == [float(v).hex() for v in _sample_written_out(tr, ti)]


def _gap_conflict_written_out(dx, dy, v_av, v_obs, length_obs, width_obs, vehicle, cfg):
    """``gap_conflict`` without its shortcut for no lateral overlap (the oracle)."""
    overlap = np.abs(dy) < 0.5 * (vehicle.width_m + width_obs) + cfg.lateral_margin_m
    ahead = dx >= 0
    gap = np.where(ahead, dx - vehicle.length_m, -dx - length_obs)
    return overlap & (gap < cfg.safety_gap_m + cfg.safety_time_gap_s * np.where(ahead, v_obs, v_av))


@pytest.mark.parametrize("lateral_m", [0.0, 1.5, 3.5, 6.0])  # alongside, overlapping at times, never
def test_gap_conflict_is_the_written_out_rule(lateral_m):
    rng = np.random.default_rng(int(lateral_m * 10))
    cfg = PlannerConfig()
    dx = rng.uniform(-40.0, 40.0, (3, 60))
    dy = lateral_m + rng.uniform(-1.0, 1.0, (3, 60))
    v_av, v_obs = rng.uniform(0.0, 30.0, 60), rng.uniform(0.0, 30.0, (3, 60))
    length, width = np.array([[4.5], [5.0], [12.0]]), np.array([[1.8], [2.0], [2.5]])
    got = gap_conflict(
        dx_m=dx, dy_m=dy, v_av_mps=v_av, v_obs_mps=v_obs, length_obs_m=length, width_obs_m=width, vehicle=VEH, cfg=cfg
    )
    want = _gap_conflict_written_out(dx, dy, v_av, v_obs, length, width, VEH, cfg)
    assert got.shape == want.shape and np.array_equal(got, want)


def test_infinite_x_limit_means_no_limit():
    planner = ArrowClusterPlanner(SMALL, VEH)
    plan = planner.plan(PlanRequest(RAMP_START, **_kwargs(x_limit_m=math.inf)))
    assert plan.reasons["x_limit"] == 0 and plan.ok
    with pytest.raises(ValueError):
        planner.plan(PlanRequest(RAMP_START, **_kwargs(x_limit_m=math.nan)))


@pytest.mark.parametrize("count", [1, 4, 5, 9])
def test_reused_buffers_do_not_leak_between_plans(count):
    """Scratch memory is shared between stages and plans; every plan must still equal the reference."""
    obstacles = [_nb(f"o{i}", i % 2, 30.0 + 9.0 * i, -3.5 * (1 - i % 2), 19.0 + 0.5 * i) for i in range(count)]
    planner = ArrowClusterPlanner(SMALL, VEH, sample_dtype=np.float64)
    for start, obs in ((MIDWAY, obstacles), (RAMP_START, obstacles[:1]), (MIDWAY, obstacles), (RAMP_START, [])):
        vec = planner.plan(PlanRequest(start, **_kwargs(obs)))
        ref = plan_reference(SMALL, VEH, PlanRequest(start, **_kwargs(obs)))
        np.testing.assert_array_equal(vec.candidates.reason, ref.candidates.reason)
        np.testing.assert_allclose(vec.candidates.U_total, ref.candidates.U_total, rtol=1e-9)


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("x_limit_ahead_m", [math.inf, 50.0, 8.0])  # 8 m: nothing can be driven
def test_skipping_the_traffic_stage_when_nothing_is_drivable_decides_the_same(scene, x_limit_ahead_m):
    """``score_undrivable=False`` (the control loop's plans) gives the same reasons and choice; a plan
    that succeeds is the full plan bit for bit, one that fails among obstacles leaves U_risk
    uncomputed (NaN: the traffic stage skipped, or stopped once no candidate was left)."""
    start, obstacles = SCENES[scene]
    kw = _kwargs(obstacles)
    kw.update(x_limit_m=start.x_m + x_limit_ahead_m)
    planner = ArrowClusterPlanner(SMALL, VEH)
    full, lean = planner.plan(PlanRequest(start, **kw)), planner.plan(PlanRequest(start, **kw), score_undrivable=False)
    np.testing.assert_array_equal(lean.candidates.reason, full.candidates.reason)
    assert (lean.ok, lean.chosen, lean.reasons) == (full.ok, full.chosen, full.reasons)
    if lean.ok or not obstacles:
        for name in CandidateTable.COLUMNS:
            np.testing.assert_array_equal(getattr(lean.candidates, name), getattr(full.candidates, name), err_msg=name)
    else:
        assert np.isnan(lean.candidates.U_risk).all() and np.isnan(lean.candidates.U_total).all()
    if x_limit_ahead_m == 8.0:
        assert not full.ok and full.reasons["x_limit"] == full.candidates.reason.size


def _random_scene(rng, max_obstacles, spread_m=100.0):
    """A start state (moving or standing, on either lane or between them) and up to ``max_obstacles``
    vehicles on the two lanes (some moving sideways, some braking harder than an emergency)."""
    start = VehicleState(
        x_m=rng.uniform(0.0, 160.0),
        y_m=rng.uniform(-3.5, 0.0),
        heading_rad=rng.uniform(-0.1, 0.1),
        speed_mps=0.0 if rng.random() < 0.2 else rng.uniform(4.0, 32.0),
        accel_mps2=rng.uniform(-2.5, 2.5),
        steer_rad=rng.uniform(-0.02, 0.02),
    )
    obstacles = [
        _nb(
            f"o{i}",
            lane := int(rng.integers(0, 2)),
            start.x_m + rng.uniform(-spread_m, 1.2 * spread_m),
            -3.5 * (1 - lane),
            rng.uniform(0.0, 30.0),
            h=float(rng.choice([0.0, 0.0, 0.0, 0.01])),
            a=float(rng.choice([0.0, 0.0, -1.0, -9.0])),
        )
        for i in range(int(rng.integers(0, max_obstacles + 1)))
    ]
    kw = _kwargs(obstacles, v_end_mps=float(rng.uniform(0.0, 30.0)))
    if rng.random() < 0.5:
        kw.update(x_limit_m=start.x_m + rng.uniform(20.0, 120.0), clear_y_m=-0.75)
    return PlanRequest(start, **kw)


class _AlwaysExactRate(ArrowClusterPlanner):
    """The planner with the steering rate computed at every sample, whatever the bound says."""

    def _rate_within_limit(self, *args):
        return False


@pytest.mark.parametrize("rate", [0.5, 0.1, 0.02])
def test_the_steering_rate_bound_skips_only_samples_that_cannot_break_the_limit(rate):
    """Where the cheap bound says no sample can break the rate limit, computing the rate anyway
    changes no candidate's reason; both branches occur."""
    rng = np.random.default_rng(12)
    cfg = dataclasses.replace(PlannerConfig(), num_d=8, num_t=8, risk_samples=30)
    lean, exact = (cls(cfg, VEH, max_steer_rate_radps=rate) for cls in (ArrowClusterPlanner, _AlwaysExactRate))
    bounded = 0
    for _ in range(150):
        request = _random_scene(rng, 3)
        a, b = lean.plan(request), exact.plan(request)
        np.testing.assert_array_equal(a.candidates.reason, b.candidates.reason)
        np.testing.assert_array_equal(a.candidates.U_total, b.candidates.U_total)
        assert a.chosen == b.chosen
        bounded += bool((lean._mot_max[4] == 0.0).all() and (lean._mot_min[4] == 0.0).all())
    assert 0 < bounded < 150  # the bound decided some plans, the full computation the others


def test_many_obstacles_nearest_first_and_stopping_early_keep_the_reference_answers():
    """Obstacles in several passes (nearest the AV first, the lanes' terms shared): the same reasons,
    choice and risk as the per-candidate loop; with ``score_undrivable=False`` the same reasons and
    choice, and a plan that succeeds equals the full one bit for bit."""
    rng = np.random.default_rng(7)
    planner = ArrowClusterPlanner(SMALL, VEH, sample_dtype=np.float64, max_steer_rate_radps=0.5)
    outcomes = set()
    for i in range(30):
        request = _random_scene(rng, 12, spread_m=100.0 if i % 2 else 300.0)
        full, lean = planner.plan(request), planner.plan(request, score_undrivable=False)
        ref = plan_reference(SMALL, VEH, request, max_steer_rate_radps=0.5)
        np.testing.assert_array_equal(full.candidates.reason, ref.candidates.reason)
        assert full.chosen == ref.chosen
        np.testing.assert_allclose(full.candidates.U_risk, ref.candidates.U_risk, rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(lean.candidates.reason, full.candidates.reason)
        assert (lean.ok, lean.chosen, lean.reasons) == (full.ok, full.chosen, full.reasons)
        if lean.ok:
            np.testing.assert_array_equal(lean.candidates.U_total, full.candidates.U_total)
        outcomes.add((full.ok, len(request.obstacles) > 3))
    assert {(True, True), (False, True)} <= outcomes  # both outcomes with more than one pass
