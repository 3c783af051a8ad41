"""The tracking layer on plain arrays: a planned lane change followed through eq. 1."""

from __future__ import annotations

import math

import pytest

from controller.domain.state import VehicleState
from controller.domain.tracking import TrackerGains, track_step, tracking_error
from controller.planning.arrow_cluster import ArrowClusterPlanner, PlanRequest
from controller.planning.plan import QuinticTrajectory

DT = 0.1


def _lane_change(paper) -> QuinticTrajectory:
    planner = ArrowClusterPlanner(paper.planner, paper.vehicle)
    start = VehicleState(x_m=60.0, y_m=paper.road.ramp_lane_y_m, heading_rad=0.0, speed_mps=22.0)
    plan = planner.plan(
        PlanRequest(
            start,
            y_target_m=paper.road.main_lane_y_m,
            x_limit_m=math.inf,
            obstacles=[],
            desired_speed_mps=paper.av.desired_speed_mps,
        )
    )
    assert plan.ok and plan.trajectory is not None
    return plan.trajectory


def _follow(
    tr: QuinticTrajectory, start: VehicleState, gains: TrackerGains, wheelbase_m: float, *, steps: int
) -> list[tuple[VehicleState, VehicleState]]:
    state, out = start, []
    for k in range(1, steps + 1):
        ref = tr.sample(k * DT)
        state = track_step(state, tr.sample((k - 1) * DT), ref, gains=gains, dt_s=DT, wheelbase_m=wheelbase_m)
        out.append((state, ref))
    return out


def _gains(paper) -> TrackerGains:
    v = paper.vehicle
    return TrackerGains(
        max_steer_rad=v.max_steer_rad,
        max_accel_mps2=v.max_accel_mps2,
        max_decel_mps2=v.max_decel_mps2,
        max_speed_mps=v.max_speed_mps,
    )


def test_error_is_expressed_in_the_reference_frame():
    ref = VehicleState(x_m=10.0, y_m=0.0, heading_rad=math.pi / 2, speed_mps=10.0)
    e = tracking_error(VehicleState(x_m=9.0, y_m=2.0, heading_rad=math.pi / 2 + 0.1, speed_mps=10.0), ref)
    # heading north: 1 m to the west is to the left, 2 m north is ahead
    assert e.lateral_m == pytest.approx(1.0) and e.along_m == pytest.approx(2.0)
    assert e.heading_rad == pytest.approx(0.1)


def test_a_plan_started_on_it_is_followed_within_a_few_centimetres(paper):
    tr = _lane_change(paper)
    steps = math.ceil(tr.t_end_s / DT) + 10
    out = _follow(tr, tr.sample(0.0), _gains(paper), paper.vehicle.wheelbase_m, steps=steps)
    lateral = max(abs(tracking_error(s, r).lateral_m) for s, r in out)
    assert lateral < 0.05
    end, ref = out[-1]
    assert end.y_m == pytest.approx(paper.road.main_lane_y_m, abs=0.05) and abs(end.heading_rad) < 0.01


@pytest.mark.parametrize("push", [(0.3, 0.0), (-0.3, 0.0), (0.0, 1.0), (0.0, -1.0)])
def test_a_pushed_vehicle_returns_to_the_plan(paper, push):
    dy, dv = push
    tr = _lane_change(paper)
    s0 = tr.sample(0.0)
    start = VehicleState(x_m=s0.x_m, y_m=s0.y_m + dy, heading_rad=s0.heading_rad, speed_mps=s0.speed_mps + dv)
    steps = math.ceil(tr.t_end_s / DT) + 30
    out = _follow(tr, start, _gains(paper), paper.vehicle.wheelbase_m, steps=steps)
    errors = [tracking_error(s, r) for s, r in out]
    assert abs(errors[-1].lateral_m) < 0.05 and abs(errors[-1].along_m) < 0.3
    assert abs(errors[-1].heading_rad) < 0.01
    # never worse than the push by more than the overshoot of a damped correction
    assert max(abs(e.lateral_m) for e in errors) <= abs(dy) + 0.1


def test_actuator_limits_hold_for_every_step(paper):
    tr = _lane_change(paper)
    gains = _gains(paper)
    s0 = tr.sample(0.0)
    start = VehicleState(x_m=s0.x_m, y_m=s0.y_m + 1.5, heading_rad=0.2, speed_mps=s0.speed_mps - 4.0)
    prev = start
    for state, _ in _follow(tr, start, gains, paper.vehicle.wheelbase_m, steps=80):
        assert abs(state.steer_rad) <= gains.max_steer_rad + 1e-12
        assert abs(state.steer_rad - prev.steer_rad) <= gains.max_steer_rate_radps * DT + 1e-12
        assert -gains.max_decel_mps2 - 1e-9 <= state.accel_mps2 <= gains.max_accel_mps2 + 1e-9
        # eq. 1: the heading turned by v tan(delta) / L over the step, at the step's mean speed
        v_mean = 0.5 * (prev.speed_mps + state.speed_mps)
        turn = v_mean * math.tan(state.steer_rad) / paper.vehicle.wheelbase_m * DT
        assert state.heading_rad - prev.heading_rad == pytest.approx(turn, abs=1e-9)
        prev = state
