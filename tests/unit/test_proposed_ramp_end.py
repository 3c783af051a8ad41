"""The proposed method near the ramp end (controller/methods/proposed.py): the short cluster creeps
where faster end speeds cannot be driven, lane keeping after an abort stops as early as braking
allows, an abort never strands the AV where no merge from a stop fits, and the waiting AV's two
pre-checks (kept kinematic verdicts, a gap rule broken at the start) skip only searches that the
planner itself would fail. Plain arrays and the paper's road; no SUMO."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controller.config import Scenario
from controller.domain.state import Lane, Neighbour, Phase, Snapshot, VehicleState
from controller.methods.proposed import GAP_RULE_TOL_M, KinematicVerdicts, ProposedMethod, creep_speeds, drivable
from controller.planning.plan import PlanRequest

DT = 0.1


def _method(road, sc: Scenario | None = None, *, x_m: float = 100.0) -> ProposedMethod:
    m = ProposedMethod(sc or Scenario(), road)
    m.start(VehicleState(x_m=x_m, y_m=road.ramp_lane_y_m, heading_rad=0.0, speed_mps=0.0))
    return m


def _snap(av: VehicleState, neighbours=(), t_s: float = 0.0) -> Snapshot:
    return Snapshot(t_s, t_s, av, Lane.RAMP, 4.5, 2.0, fv=None, rv=None, neighbours=tuple(neighbours))


def _merge_plan(m: ProposedMethod, road, av: VehicleState, neighbours=()):
    m.state = av
    return m._plan(_snap(av, neighbours), road.main_lane_y_m, road.ramp_length_m - 0.5 * m.sc.vehicle.width_m)


def test_creep_speeds_halve_down_to_the_floor():
    assert creep_speeds(5.0, 0.5) == (2.5, 1.25, 0.625)
    assert creep_speeds(5.0, 3.0) == ()
    assert creep_speeds(0.0, 0.5) == ()


@pytest.mark.parametrize("x_m", [170.7, 172.0])
def test_a_standing_av_past_the_fast_merges_creeps_into_the_main_lane(paper_road, x_m):
    """From a stop at 170.7 m (where the fleet's head AV stood for minutes) no end speed of 2.5 m/s
    or more can be driven; the creep can, and without it nothing can."""
    av = VehicleState(x_m=x_m, y_m=paper_road.ramp_lane_y_m, heading_rad=0.0, speed_mps=0.0)
    plan = _merge_plan(_method(paper_road), paper_road, av)
    assert plan.ok and plan.trajectory is not None
    assert plan.trajectory.v_end_mps <= 1.25
    no_creep = dataclasses.replace(Scenario(), planner=dataclasses.replace(Scenario().planner, slow_creep_mps=5.0))
    assert not _merge_plan(_method(paper_road, no_creep), paper_road, av).ok


def test_the_creep_is_asked_only_where_the_faster_end_speed_is_undrivable(paper_road):
    av = VehicleState(x_m=160.0, y_m=paper_road.ramp_lane_y_m, heading_rad=0.0, speed_mps=0.0)
    plan = _merge_plan(_method(paper_road), paper_road, av)
    assert plan.ok and plan.trajectory is not None
    # the paper cluster's band end speed (start + 3 m/s) can be driven from here: no creep
    assert plan.trajectory.v_end_mps == pytest.approx(Scenario().planner.v_end_band_mps)


def _random_requests(road, seed: int, count: int):
    rng = np.random.default_rng(seed)
    sc = Scenario()
    for _ in range(count):
        av = VehicleState(
            x_m=float(rng.uniform(120.0, 176.0)),
            y_m=float(rng.uniform(road.ramp_lane_y_m - 0.2, road.ramp_lane_y_m + 1.0)),
            heading_rad=float(rng.uniform(-0.02, 0.1)),
            speed_mps=float(rng.choice([0.0, rng.uniform(0.0, 15.0)])),
        )
        obstacles = [
            Neighbour(f"m{i}", Lane.MAIN, VehicleState(float(rng.uniform(80.0, 220.0)), road.main_lane_y_m, 0.0, 20.0))
            for i in range(int(rng.integers(0, 6)))
        ]
        yield PlanRequest(
            av,
            y_target_m=road.main_lane_y_m,
            x_limit_m=road.ramp_length_m - 0.5 * sc.vehicle.width_m,
            obstacles=obstacles,
            desired_speed_mps=sc.av.desired_speed_mps,
            v_end_mps=float(rng.choice([0.625, 1.25, 2.5, 5.0, 20.0])),
            clear_y_m=road.lane_line_y_m + 0.5 * sc.vehicle.width_m,
        )


def test_a_kinematic_verdict_does_not_depend_on_the_obstacles(paper_road):
    """The basis of KinematicVerdicts: the same request without obstacles is drivable exactly when
    it is with them, and an undrivable one fails with the same reasons."""
    m = _method(paper_road)
    seen = {True: 0, False: 0}
    for request in _random_requests(paper_road, seed=1, count=60):
        for planner in (m.planner, m.slow_planner):
            with_traffic = planner.plan(request, score_undrivable=False)
            alone = planner.plan(dataclasses.replace(request, obstacles=[]), score_undrivable=False)
            assert drivable(with_traffic) == drivable(alone)
            if not drivable(alone):
                assert with_traffic.reasons == alone.reasons and not with_traffic.ok
            seen[drivable(alone)] += 1
    assert seen[True] > 10 and seen[False] > 10  # both kinds were met


def test_kept_verdicts_give_the_planners_answers(paper_road):
    """Asked in any order, with other obstacles in between, the kept verdicts say what the planner says."""
    m, kept = _method(paper_road), KinematicVerdicts()
    requests = list(_random_requests(paper_road, seed=2, count=30))
    for request in requests + requests[::-1]:
        for planner in (m.planner, m.slow_planner):
            fresh = planner.plan(request, score_undrivable=False)
            again = kept.plan(planner, dataclasses.replace(request, obstacles=list(request.obstacles)[:1]))
            assert drivable(again) == drivable(fresh)
            if not drivable(fresh):
                assert not again.ok and again.reasons == fresh.reasons


@pytest.mark.parametrize("gap_m", [0.3, 1.0, 1.97, 2.0 - 2 * GAP_RULE_TOL_M])
def test_a_queued_av_too_close_to_pull_out_has_no_plan(paper_road, gap_m):
    """Behind a standing ramp-lane vehicle closer than the planner's gap rule: the pre-check holds,
    and the planner itself (asked without it) finds nothing in either cluster at any end speed."""
    m = _method(paper_road)
    y = paper_road.ramp_lane_y_m
    for x_m in (120.0, 150.0, 158.6):
        av = VehicleState(x_m=x_m, y_m=y, heading_rad=0.0, speed_mps=0.0)
        lead = Neighbour("av.4", Lane.RAMP, VehicleState(x_m + 4.5 + gap_m, y, 0.0, 0.0), 4.5, 1.8)
        main = [Neighbour(f"m{i}", Lane.MAIN, VehicleState(60.0 + 40.0 * i, 0.0, 0.0, 25.0)) for i in range(5)]
        m.state = av
        assert m._gap_rule_broken_now(_snap(av, [lead, *main]))
        assert not _merge_plan(m, paper_road, av, [lead, *main]).ok
        alone = _merge_plan(m, paper_road, av, [])
        assert alone.ok  # without the leader a merge exists: the leader is what makes it fail


def test_the_gap_rule_pre_check_keeps_a_pull_out_that_may_succeed(paper_road):
    m = _method(paper_road)
    y = paper_road.ramp_lane_y_m
    av = VehicleState(x_m=150.0, y_m=y, heading_rad=0.0, speed_mps=0.0)
    m.state = av
    for lead in (
        Neighbour("r", Lane.RAMP, VehicleState(150.0 + 4.5 + 2.0, y, 0.0, 0.0), 4.5, 1.8),  # the rule's gap
        Neighbour("r", Lane.RAMP, VehicleState(150.0 + 4.5 + 8.0, y, 0.0, 0.0), 4.5, 1.8),
        Neighbour("m", Lane.MAIN, VehicleState(152.0, 0.0, 0.0, 0.0), 4.5, 1.8),  # beside, the other lane
    ):
        assert not m._gap_rule_broken_now(_snap(av, [lead]))


def _lane_keeping_stop(road, x_m: float, speed_mps: float, y_m: float) -> float:
    """Where lane keeping after an abort (no way back) stops the AV."""
    m = _method(road, x_m=x_m)
    m.phase = Phase.ABORT
    av = VehicleState(x_m=x_m, y_m=y_m, heading_rad=0.0, speed_mps=speed_mps)
    for k in range(300):
        snap = _snap(av, t_s=k * DT)
        m.state = av
        m.gap = m._choose_gap(snap)  # as act() does in this phase
        av = m._keep_lane_step(snap)
        if av.speed_mps == 0.0:
            return av.x_m
    raise AssertionError("lane keeping did not stop")


@pytest.mark.parametrize(("x_m", "speed_mps"), [(120.0, 15.0), (150.0, 9.0), (160.0, 8.0), (166.1, 1.3), (169.1, 3.6)])
def test_lane_keeping_stops_at_the_stop_point_or_as_early_as_braking_allows(paper_road, x_m, speed_mps):
    sc = Scenario()
    stop_point = paper_road.ramp_length_m - sc.idm.ramp_end_stop_margin_m
    earliest = x_m + speed_mps**2 / (2.0 * sc.vehicle.max_decel_mps2)
    x_stop = _lane_keeping_stop(paper_road, x_m, speed_mps, paper_road.ramp_lane_y_m + 0.2)
    assert x_stop <= max(stop_point, earliest) + speed_mps * DT  # within one step of the bound
    assert x_stop >= min(stop_point, earliest) - 1e-9


def test_an_abort_strands_only_where_no_merge_from_a_stop_fits(paper_road):
    m = _method(paper_road)
    y = paper_road.ramp_lane_y_m
    cases = [
        (150.0, 10.0, y, False),  # stops at the stop point
        (169.1, 3.6, y + 0.2, False),  # stops at ~170.2 m, from where the creep merges
        (162.0, 12.0, y, True),  # stops at 174 m, too late for any merge from a stop
        (171.0, 6.0, y, True),
        (173.0, 1.2, y + 0.5, True),  # a creep out of a stop past the last point it fits from
    ]
    for x_m, v, y_m, strands in cases:
        m.state = VehicleState(x_m=x_m, y_m=y_m, heading_rad=0.0, speed_mps=v)
        assert m._keeping_strands() == strands, (x_m, v)
        # an abort is turned into a commit only at a creep (faster: lane keeping, searching on)
        assert m._keeping_strands(creeping_only=True) == (strands and v <= m.sc.planner.slow_v_end_band_mps)
        # the verdict is the planner's: a stop there has (or has not) a drivable merge at any end speed
        x_stop = x_m + v * v / (2.0 * m.sc.vehicle.max_decel_mps2)
        if x_stop > 165.0:
            stopped = VehicleState(x_m=x_stop, y_m=y_m, heading_rad=0.0, speed_mps=0.0)
            assert _merge_plan(m, paper_road, stopped).ok != strands


def test_a_follower_passes_beside_only_a_body_over_the_line_by_less_than_the_spare_width(paper_road):
    """Main lane 3.5 m, follower 2 m wide: 0.75 m spare, less the 0.5 m lateral margin."""
    m = _method(paper_road)
    line, half = paper_road.lane_line_y_m, 0.5 * m.sc.vehicle.width_m
    follower = Neighbour(
        "f", Lane.MAIN, VehicleState(x_m=150.0, y_m=paper_road.main_lane_y_m, heading_rad=0.0, speed_mps=8.0), 4.5, 2.0
    )
    room = 0.5 * (paper_road.main.width_m - 2.0) - m.sc.planner.lateral_margin_m
    m.state = VehicleState(x_m=170.0, y_m=line - 2.0, heading_rad=0.0, speed_mps=0.0)
    snap = _snap(m.state, [follower])

    def over(edge_m: float) -> bool:
        return m._leaves_room(snap, VehicleState(x_m=170.0, y_m=line - half + edge_m, heading_rad=0.0, speed_mps=0.0))

    assert over(0.0) and over(room - 1e-6)
    assert not over(room + 1e-3) and not over(0.81)  # the fv_brake run's 0.81 m: touched
    # a wider follower leaves less room
    wide = dataclasses.replace(follower, width_m=2.4)
    at = VehicleState(x_m=170.0, y_m=line - half + room - 0.1, heading_rad=0.0, speed_mps=0.0)
    assert m._leaves_room(snap, at) and not m._leaves_room(_snap(m.state, [wide]), at)


def test_the_path_stop_is_on_the_path_at_the_braking_distance(paper_road):
    m = _method(paper_road)
    start = VehicleState(x_m=150.0, y_m=paper_road.ramp_lane_y_m, heading_rad=0.0, speed_mps=8.0)
    plan = _merge_plan(m, paper_road, start)
    assert plan.ok and plan.trajectory is not None
    tr = plan.trajectory
    m.state = start
    stop = m._path_stop(tr)
    braking_m = 8.0**2 / (2.0 * m.sc.vehicle.max_decel_mps2)
    assert stop.x_m == pytest.approx(min(150.0 + braking_m, tr.x0_m + tr.x_end_m))
    x_rel = np.array([stop.x_m - tr.x0_m])
    assert stop.y_m == pytest.approx(float(np.polyval(tr.a[::-1], x_rel)[0]))


@pytest.mark.parametrize(
    ("speed_mps", "steer_rad", "heading_rad"), [(8.0, 0.15, 0.1), (8.0, -0.15, 0.1), (3.0, -0.5, 0.2), (0.0, 0.4, 0.05)]
)
def test_lane_keeping_straightens_within_the_steering_rate(paper_road, speed_mps, steer_rad, heading_rad):
    """Lane keeping after an abort steers within tracking.max_steer_rate_radps (what is driven keeps
    it: it jumped from +0.16 to -0.5 rad in one step before), and the heading comes to zero."""
    m = _method(paper_road)
    rate = m.sc.tracking.max_steer_rate_radps
    st = VehicleState(
        x_m=120.0, y_m=paper_road.ramp_lane_y_m, heading_rad=heading_rad, speed_mps=speed_mps, steer_rad=steer_rad
    )
    m.state = st
    m.gap = m._choose_gap(_snap(st))
    headings, steers = [], [steer_rad]
    for _ in range(60):
        m.state = st
        nxt = m._keep_lane_step(_snap(st))
        st = dataclasses.replace(nxt, x_m=min(nxt.x_m, 120.0))  # the ramp end stays far ahead
        steers.append(st.steer_rad)
        headings.append(st.heading_rad)
    assert np.abs(np.diff(steers)).max() <= rate * DT + 1e-12
    if speed_mps > 0.0:
        # at most what the steering turns while it unwinds at its rate (curvature falling linearly)
        unwind = 0.5 * math.tan(abs(steer_rad)) / m.sc.vehicle.wheelbase_m * speed_mps * abs(steer_rad) / rate
        assert abs(headings[-1]) < 0.02 and max(abs(h) for h in headings) <= heading_rad + unwind + 0.01
    assert abs(steers[-1]) <= rate * DT + 1e-12  # the steering unwound as well
