"""Arrow-cluster planner (eqs 5-11): boundary conditions, losses, feasibility, reference agreement."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from controller.config import PlannerConfig, VehicleConfig
from controller.domain.state import Neighbour, VehicleState
from controller.methods.plan_tables import candidate_paths_frame, candidates_frame
from controller.planning import quintic
from controller.planning.arrow_cluster import REASONS, ArrowClusterPlanner, QuinticTrajectory
from tests.oracles.planner_reference import plan_reference

VEH = VehicleConfig()
SMALL = dataclasses.replace(PlannerConfig(), num_d=7, num_t=6, risk_samples=25, post_samples=4)
V_DES = 26.4
RAMP_START = VehicleState(x_m=40.0, y_m=-3.5, heading_rad=0.0, speed_mps=22.0)
MIDWAY = VehicleState(x_m=70.0, y_m=-2.1, heading_rad=0.035, speed_mps=23.0, accel_mps2=0.6, steer_rad=-0.002)


def _nb(vid, lane, x, y, v, *, h=0.0, a=0.0, length=4.5):
    return Neighbour(vid, lane, VehicleState(x_m=x, y_m=y, heading_rad=h, speed_mps=v, accel_mps2=a), length_m=length)


TRAFFIC = (_nb("fv", 1, 85.0, 0.0, 22.0), _nb("rv", 0, 22.0, -3.5, 21.0), _nb("lead", 0, 95.0, -3.5, 20.0))


def _kwargs(obstacles=(), **over):
    return dict(y_target_m=0.0, x_limit_m=180.0, obstacles=list(obstacles), desired_speed_mps=V_DES) | over


def test_boundary_conditions_hold_for_every_candidate():
    planner = ArrowClusterPlanner(PlannerConfig(), VEH)
    plan = planner.plan(MIDWAY, **_kwargs(TRAFFIC))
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
    # eqs 5-6: linspace sampling, d_s = (d_max - d_min)/(M - 1)
    np.testing.assert_allclose(np.diff(xe[:, 0]), (100.0 - 30.0) / 19)
    np.testing.assert_allclose(T[0], np.linspace(1.5, 5.0, 20))


def test_closed_form_losses_equal_quadrature():
    cfg = SMALL
    plan = ArrowClusterPlanner(cfg, VEH).plan(MIDWAY, **_kwargs())
    c = plan.candidates
    for idx in (0, 11, c.m.size - 1):
        a, b = c.yx_coeffs[c.m[idx]], c.xt_coeffs[idx]
        xe, T = c.x_end_m[idx], c.t_end_s[idx]

        def integral(coef, upper, order, shift=0.0):
            d = np.polynomial.polynomial.polyder(coef, order)
            f = lambda s: (np.polynomial.polynomial.polyval(s, d) - shift) ** 2  # noqa: E731
            return quad(f, 0.0, upper, epsabs=0, epsrel=1e-12, limit=200)[0]

        u_yx = cfg.w_yx_1 * integral(a, xe, 1) + cfg.w_yx_2 * integral(a, xe, 2) + cfg.w_yx_3 * integral(a, xe, 3)
        u_xt = (
            cfg.w_xt_1 * integral(b, T, 1, shift=V_DES)
            + cfg.w_xt_2 * integral(b, T, 2)
            + cfg.w_xt_3 * integral(b, T, 3)
        )
        assert c.U_yx[idx] == pytest.approx(u_yx, rel=1e-8)
        assert c.U_xt[idx] == pytest.approx(u_xt, rel=1e-8)
        assert c.U_total[idx] == pytest.approx(cfg.w_yx * u_yx + cfg.w_xt * u_xt, rel=1e-8)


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
        "no_post_horizon",
        "ramp_end_crossing",
        "short_cluster",
    ],
)
def test_vectorised_matches_reference_loop(scene, dtype, variant):
    cfg = {
        "default": SMALL,
        "const_accel": dataclasses.replace(SMALL, prediction="constant_acceleration"),
        "no_lateral_weight": dataclasses.replace(SMALL, p1=0.0),
        "no_longitudinal_weight": dataclasses.replace(SMALL, p2=0.0),
        "one_candidate": dataclasses.replace(SMALL, num_d=1, num_t=1, risk_samples=2),
        "no_post_horizon": dataclasses.replace(SMALL, post_horizon_s=0.0),
        "ramp_end_crossing": SMALL,
        "short_cluster": dataclasses.replace(SMALL, d_min_m=5.0, d_max_m=45.0, t_max_s=6.0, v_end_band_mps=5.0),
    }[variant]
    start, obstacles = SCENES[scene]
    if variant == "const_accel":
        obstacles = tuple(
            dataclasses.replace(o, state=dataclasses.replace(o.state, accel_mps2=-2.5)) for o in obstacles
        )
    kw = _kwargs(obstacles)
    if variant == "ramp_end_crossing":  # a lane end 50 m ahead, crossing only, another end speed
        kw.update(x_limit_m=start.x_m + 50.0, clear_y_m=-0.75, v_end_mps=start.speed_mps)
    if variant == "short_cluster":  # as the proposed method plans it (v_end: the start speed + the band)
        kw.update(v_end_mps=start.speed_mps + cfg.v_end_band_mps)
    vec = ArrowClusterPlanner(cfg, VEH, sample_dtype=dtype).plan(start, **kw)
    ref = plan_reference(cfg, VEH, start, **kw)
    np.testing.assert_array_equal(vec.candidates.reason, ref.candidates.reason)
    assert vec.reasons == ref.reasons
    assert vec.chosen == ref.chosen and vec.ok == ref.ok
    rtol_risk = 1e-9 if dtype is np.float64 else 2e-3  # float32 sample arithmetic
    for name, rtol in (("U_yx", 1e-9), ("U_xt", 1e-9), ("U_risk", rtol_risk), ("U_total", rtol_risk)):
        np.testing.assert_allclose(getattr(vec.candidates, name), getattr(ref.candidates, name), rtol=rtol, atol=1e-9)
    np.testing.assert_allclose(vec.candidates.xt_coeffs, ref.candidates.xt_coeffs, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(vec.candidates.yx_coeffs, ref.candidates.yx_coeffs, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("x_limit_ahead_m", [math.inf, 50.0, 8.0])  # 8 m: nothing can be driven
def test_skipping_the_traffic_stage_when_nothing_is_drivable_decides_the_same(scene, x_limit_ahead_m):
    """``score_undrivable=False`` (the control loop's plans) gives the same reasons, choice and
    losses; only when no candidate passes the kinematic checks is U_risk left uncomputed (NaN)."""
    start, obstacles = SCENES[scene]
    kw = _kwargs(obstacles)
    kw.update(x_limit_m=start.x_m + x_limit_ahead_m)
    planner = ArrowClusterPlanner(SMALL, VEH)
    full, lean = planner.plan(start, **kw), planner.plan(start, **kw, score_undrivable=False)
    np.testing.assert_array_equal(lean.candidates.reason, full.candidates.reason)
    assert (lean.ok, lean.chosen, lean.reasons) == (full.ok, full.chosen, full.reasons)
    kinematic = np.isin(full.candidates.reason, [REASONS.index(r) for r in REASONS[1:6]])
    if kinematic.all() and obstacles:
        assert np.isnan(lean.candidates.U_risk).all()
    else:
        np.testing.assert_array_equal(lean.candidates.U_risk, full.candidates.U_risk)
    if x_limit_ahead_m == 8.0:
        assert not full.ok and full.reasons["x_limit"] == full.candidates.reason.size


def test_risk_grows_as_the_fv_closes_in():
    planner = ArrowClusterPlanner(SMALL, VEH)
    smooth = planner.plan(RAMP_START, **_kwargs()).chosen  # the pick without traffic
    chosen_risk, best = [], []
    for gap in (40.0, 30.0, 22.0, 15.0, 10.0, 6.0):
        plan = planner.plan(RAMP_START, **_kwargs([_nb("fv", 1, RAMP_START.x_m + gap, 0.0, 22.0)]))
        chosen_risk.append(plan.candidates.U_risk[smooth])
        best.append(plan.candidates.U_risk.min())
    assert np.all(np.diff(chosen_risk) > 0)
    assert np.all(np.diff(best) > 0)  # even the safest candidate gets riskier
    assert best[0] == pytest.approx(1.0, abs=1e-3)  # far away the term tends to 1 (one obstacle)
    assert chosen_risk[-1] > 2.0


def test_without_traffic_the_smoothest_feasible_candidate_wins():
    cfg = PlannerConfig()
    plan = ArrowClusterPlanner(cfg, VEH).plan(RAMP_START, **_kwargs())
    c = plan.candidates
    assert plan.ok and np.all(c.U_risk == 0.0)
    smooth = cfg.w_yx * c.U_yx + cfg.w_xt * c.U_xt
    assert plan.chosen == int(np.argmin(np.where(c.feasible, smooth, np.inf)))
    assert c.feasible[plan.chosen]
    assert plan.losses["U_total"] == pytest.approx(smooth[plan.chosen])
    # with these weights the start speed (22 m/s, v_comfort 24) makes x_e ~ 23 T: the pick is one of those
    assert abs(c.x_end_m[plan.chosen] / c.t_end_s[plan.chosen] - 23.0) < 3.0


def test_end_beyond_x_limit_is_infeasible():
    planner = ArrowClusterPlanner(SMALL, VEH)
    plan = planner.plan(RAMP_START, **_kwargs(x_limit_m=RAMP_START.x_m + 70.0))
    c = plan.candidates
    beyond = RAMP_START.x_m + c.x_end_m > RAMP_START.x_m + 70.0
    assert beyond.any() and np.all(c.reason[beyond] == REASONS.index("x_limit"))
    assert plan.ok and c.x_end_m[plan.chosen] <= 70.0
    none = planner.plan(RAMP_START, **_kwargs(x_limit_m=RAMP_START.x_m + 10.0))
    assert not none.ok and none.trajectory is None and none.chosen is None
    assert none.reasons["x_limit"] == c.m.size


def test_an_end_exactly_at_the_x_limit_is_allowed():
    planner = ArrowClusterPlanner(SMALL, VEH)
    start = dataclasses.replace(RAMP_START, x_m=64.0)  # 64 + 100 - 64 is exactly 100
    at = planner.plan(start, **_kwargs(x_limit_m=start.x_m + SMALL.d_max_m)).candidates
    assert at.x_end_m.max() == SMALL.d_max_m and not (at.reason == REASONS.index("x_limit")).any()
    short = planner.plan(start, **_kwargs(x_limit_m=start.x_m + SMALL.d_max_m - 1e-6)).candidates
    assert np.array_equal(short.reason == REASONS.index("x_limit"), short.x_end_m == SMALL.d_max_m)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_the_steering_limit_is_the_curvature_of_the_path(dtype):
    """One steep candidate (3.5 m over 8 m): with the steering limit 3 % above the largest
    curvature y''/(1 + y'^2)^1.5 at its samples it passes, 3 % below it fails on curvature
    (speed and acceleration limits loose, so that nothing else decides)."""
    cfg = dataclasses.replace(SMALL, num_d=1, num_t=1, d_min_m=8.0, d_max_m=8.0, t_min_s=0.8, t_max_s=0.8)
    start = dataclasses.replace(RAMP_START, speed_mps=10.0)
    loose = dataclasses.replace(VEH, max_accel_mps2=15.0, max_decel_mps2=15.0, max_lat_accel_mps2=15.0)
    kw = _kwargs(v_end_mps=10.0)
    c = ArrowClusterPlanner(cfg, loose, sample_dtype=dtype).plan(start, **kw).candidates
    x = quintic.evaluate(c.xt_coeffs[0], c.t_end_s[0] * np.linspace(0.0, 1.0, cfg.risk_samples))
    yp, ypp = (quintic.evaluate(c.yx_coeffs[0], x, order=r) for r in (1, 2))
    peak = np.abs(ypp / (1.0 + yp**2) ** 1.5).max()
    for factor, fails in ((1.03, False), (0.97, True)):
        veh = dataclasses.replace(loose, max_steer_rad=math.atan(factor * peak * VEH.wheelbase_m))
        reason = ArrowClusterPlanner(cfg, veh, sample_dtype=dtype).plan(start, **kw).candidates.reason[0]
        assert (REASONS[reason] == "curvature") == fails, (factor, REASONS[reason])


def test_ramp_end_needs_only_the_crossing_of_the_lane_line():
    planner = ArrowClusterPlanner(SMALL, VEH)
    limit = RAMP_START.x_m + 50.0
    strict = planner.plan(RAMP_START, **_kwargs(x_limit_m=limit))
    crossing = planner.plan(RAMP_START, **_kwargs(x_limit_m=limit, clear_y_m=-0.75))
    c = crossing.candidates
    late = RAMP_START.x_m + c.x_end_m > limit
    assert crossing.reasons["x_limit"] < strict.reasons["x_limit"]
    # every admitted late candidate is above the line at the lane end; every rejected one below
    for idx in np.flatnonzero(late):
        y_at = float(np.polynomial.polynomial.polyval(limit - RAMP_START.x_m, c.yx_coeffs[c.m[idx]]))
        assert (c.reason[idx] == REASONS.index("x_limit")) == (y_at < -0.75)


def test_end_speed_override_sets_the_x_t_end_condition():
    plan = ArrowClusterPlanner(SMALL, VEH).plan(RAMP_START, **_kwargs(v_end_mps=19.0))
    assert plan.ok and plan.trajectory.v_end_mps == 19.0
    b = plan.trajectory.b
    assert np.polynomial.polynomial.polyval(
        plan.trajectory.t_end_s, np.polynomial.polynomial.polyder(b)
    ) == pytest.approx(19.0, abs=1e-9)


def test_stopped_vehicle_in_the_target_lane_blocks_every_candidate():
    stopped = _nb("stopped", 1, RAMP_START.x_m + 60.0, 0.0, 0.0)
    plan = ArrowClusterPlanner(PlannerConfig(), VEH).plan(RAMP_START, **_kwargs([stopped]))
    assert not plan.ok
    assert plan.reasons["collision"] > 0 and plan.reasons["ok"] == 0
    assert sum(plan.reasons.values()) == 400
    # the loop then heads back to the ramp-lane centre with the same planner
    back = ArrowClusterPlanner(PlannerConfig(), VEH).plan(
        MIDWAY, **_kwargs(y_target_m=-3.5, x_limit_m=math.inf, t_now_s=12.0)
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
    plan = ArrowClusterPlanner(PlannerConfig(), VEH).plan(MIDWAY, **_kwargs(t_now_s=3.0))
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
    tr = planner.plan(RAMP_START, **_kwargs()).trajectory
    t = 0.37 * tr.t_end_s
    state = tr.sample(t)
    xr = quintic.evaluate(tr.b, t)
    new = planner.plan(state, **_kwargs()).candidates
    ev = quintic.evaluate
    np.testing.assert_allclose(ev(new.xt_coeffs, 0.0, 1), ev(tr.b, t, 1), atol=1e-9)
    np.testing.assert_allclose(ev(new.xt_coeffs, 0.0, 2), ev(tr.b, t, 2), atol=1e-9)
    for order in (0, 1, 2):
        np.testing.assert_allclose(ev(new.yx_coeffs, 0.0, order), ev(tr.a, xr, order), atol=1e-9)


def test_candidate_table_frame_and_paths():
    plan = ArrowClusterPlanner(SMALL, VEH).plan(RAMP_START, **_kwargs(TRAFFIC))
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
        ArrowClusterPlanner(SMALL, VEH).plan(dataclasses.replace(RAMP_START, speed_mps=math.nan), **_kwargs())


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


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(start=states, obstacles=neighbours)
def test_property_no_nan_and_never_an_infeasible_choice(start, obstacles):
    planner = _property_planner()
    kw = _kwargs(obstacles)
    plan = planner.plan(start, **kw)
    c = plan.candidates
    for name in ("U_yx", "U_xt", "U_risk", "U_total"):
        assert np.all(np.isfinite(getattr(c, name))), name
    assert sum(plan.reasons.values()) == c.m.size
    assert plan.ok == bool(c.feasible.any())
    if plan.ok:
        ref = plan_reference(SMALL, VEH, start, **kw)
        assert ref.candidates.feasible[plan.chosen], REASONS[ref.candidates.reason[plan.chosen]]
        for t in np.linspace(0.0, plan.trajectory.t_end_s + 1.0, 7):
            s = plan.trajectory.sample(t)
            assert all(math.isfinite(v) for v in (s.x_m, s.y_m, s.heading_rad, s.speed_mps, s.accel_mps2, s.steer_rad))


_PLANNERS: dict[str, ArrowClusterPlanner] = {}


def _property_planner() -> ArrowClusterPlanner:
    # hypothesis re-runs the test body; one planner (and its buffers) for all examples
    return _PLANNERS.setdefault("small", ArrowClusterPlanner(SMALL, VEH))


def _candidate_trajectory(plan, idx):
    c = plan.candidates
    return QuinticTrajectory(
        x0_m=c.x0_m,
        t0_s=c.t0_s,
        a=c.yx_coeffs[c.m[idx]],
        b=c.xt_coeffs[idx],
        x_end_m=float(c.x_end_m[idx]),
        t_end_s=float(c.t_end_s[idx]),
        v_end_mps=24.0,
        wheelbase_m=VEH.wheelbase_m,
    )


def test_is_safe_agrees_with_the_planners_collision_flags():
    planner = ArrowClusterPlanner(PlannerConfig(), VEH)
    obstacles = [_nb("fv", 1, 65.0, 0.0, 22.0), _nb("rv", 0, 10.0, -3.5, 22.0)]  # some safe, some not
    plan = planner.plan(RAMP_START, **_kwargs(obstacles))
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
    plan = ArrowClusterPlanner(SMALL, VEH).plan(MIDWAY, **_kwargs())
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


def test_infinite_x_limit_means_no_limit():
    planner = ArrowClusterPlanner(SMALL, VEH)
    plan = planner.plan(RAMP_START, **_kwargs(x_limit_m=math.inf))
    assert plan.reasons["x_limit"] == 0 and plan.ok
    with pytest.raises(ValueError):
        planner.plan(RAMP_START, **_kwargs(x_limit_m=math.nan))


@pytest.mark.parametrize("count", [1, 4, 5, 9])
def test_reused_buffers_do_not_leak_between_plans(count):
    """Scratch memory is shared between stages and plans; every plan must still equal the reference."""
    obstacles = [_nb(f"o{i}", i % 2, 30.0 + 9.0 * i, -3.5 * (1 - i % 2), 19.0 + 0.5 * i) for i in range(count)]
    planner = ArrowClusterPlanner(SMALL, VEH, sample_dtype=np.float64)
    for start, obs in ((MIDWAY, obstacles), (RAMP_START, obstacles[:1]), (MIDWAY, obstacles), (RAMP_START, [])):
        vec = planner.plan(start, **_kwargs(obs))
        ref = plan_reference(SMALL, VEH, start, **_kwargs(obs))
        np.testing.assert_array_equal(vec.candidates.reason, ref.candidates.reason)
        np.testing.assert_allclose(vec.candidates.U_total, ref.candidates.U_total, rtol=1e-9)
