"""The decision on plain numbers: eqs 2-4 with the interpolated trigger, V_vir, and the gap."""

import dataclasses
import math

import numpy as np
import pytest

from controller.config import DecisionConfig, IDMConfig, Scenario
from controller.domain.state import Lane, Neighbour, Snapshot, VehicleState
from controller.methods.proposed import ProposedMethod
from controller.planning.decision import (
    THRESHOLD_PRINCIPLE,
    Car,
    GapRules,
    Unsatisfaction,
    VirtualTwin,
    adapt_accel,
    decision_time_s,
    evaluate_gaps,
    select_gap,
)

V_DES, DT, FAR = 26.4, 0.1, 1e6


def _trigger(u: Unsatisfaction, speeds: np.ndarray, vir: np.ndarray, room: np.ndarray | None = None) -> float:
    """Feed time-stamped samples every DT; the first interpolated trigger time (inf: none)."""
    for k, (v, w) in enumerate(zip(speeds, vir, strict=True)):
        hit = u.update(k * DT, float(v), float(w), distance_to_ramp_end_m=FAR if room is None else float(room[k]))
        if hit is not None:
            return hit
    return math.inf


def test_threshold_is_one_car_length_at_the_desired_speed():
    sc = Scenario()
    assert sc.decision.threshold_s == pytest.approx(round(sc.vehicle.length_m / sc.av.desired_speed_mps, 2))
    assert "choice" in THRESHOLD_PRINCIPLE and "4.5 / 26.4" in THRESHOLD_PRINCIPLE


def test_levels_are_the_trapezoid_integral_of_the_time_lost():
    u = Unsatisfaction(DecisionConfig(threshold_s=100.0), desired_speed_mps=V_DES)
    t = np.arange(0, 31) * DT
    v = 18.0 + 2.0 * t  # linear: the trapezoid rule is exact
    for k in range(t.size):
        u.update(t[k], v[k], 25.0, distance_to_ramp_end_m=FAR)
    T = t[-1]
    assert u.c_av_s == pytest.approx(T - (18.0 * T + T * T) / V_DES, rel=1e-12)
    assert u.c_vir_s == pytest.approx(T * (1.0 - 25.0 / V_DES), rel=1e-12)


@pytest.mark.parametrize("v_av", [5.0, 15.0, 22.0, 24.0, 26.0])
@pytest.mark.parametrize("threshold", [0.05, 0.17, 0.5])
def test_decision_time_is_interpolated_within_the_step(v_av, threshold):
    cfg = DecisionConfig(threshold_s=threshold, gain_threshold_s=-100.0)
    n = 2000
    got = _trigger(Unsatisfaction(cfg, desired_speed_mps=V_DES), np.full(n, v_av), np.full(n, V_DES))
    exact = threshold * V_DES / (V_DES - v_av)
    analytic = decision_time_s(
        threshold_s=threshold, gain_threshold_s=-100.0, desired_speed_mps=V_DES, speed_mps=v_av, vir_speed_mps=V_DES
    )
    assert got == pytest.approx(exact, rel=1e-9) and analytic == pytest.approx(exact, rel=1e-12)


def test_decision_time_follows_the_speed_profile():
    """Braking makes the AV unsatisfied sooner than accelerating does: the decision time
    depends on what the AV does, here within one step of the exact root."""
    cfg = DecisionConfig(threshold_s=0.17, gain_threshold_s=-100.0)
    t = np.arange(0, 100) * DT
    times = {}
    for a in (-2.0, 0.0, 1.5):
        v = np.clip(22.0 + a * t, 0.0, V_DES)
        times[a] = _trigger(Unsatisfaction(cfg, desired_speed_mps=V_DES), v, np.full(t.size, V_DES))
        # exact: (V_des - 22) t - a t^2 / 2 = 0.17 V_des
        r = np.roots([-0.5 * a, V_DES - 22.0, -0.17 * V_DES]) if a else np.array([0.17 * V_DES / (V_DES - 22.0)])
        exact = min(x.real for x in np.atleast_1d(r) if abs(x.imag) < 1e-12 and x.real > 0)
        assert times[a] == pytest.approx(exact, abs=1e-3)
    assert times[-2.0] < times[0.0] < times[1.5]
    assert times[0.0] == pytest.approx(1.02, abs=1e-9)  # 0.17 / (4.4 / 26.4), not on the 0.1 s grid


def test_gain_condition_holds_back_a_worse_main_lane():
    cfg = DecisionConfig(threshold_s=0.17, gain_threshold_s=-0.17)
    n = 300
    # the twin is far slower than the AV: C_AV - C_vir falls below -0.17 before C_AV reaches 0.17
    assert _trigger(Unsatisfaction(cfg, desired_speed_mps=V_DES), np.full(n, 24.0), np.full(n, 5.0)) == math.inf
    got = _trigger(Unsatisfaction(cfg, desired_speed_mps=V_DES), np.full(n, 20.0), np.full(n, 21.0))
    assert got == pytest.approx(
        decision_time_s(
            threshold_s=0.17, gain_threshold_s=-0.17, desired_speed_mps=V_DES, speed_mps=20.0, vir_speed_mps=21.0
        ),
        rel=1e-9,
    )


def test_mandatory_trigger_interpolates_the_distance():
    u = Unsatisfaction(DecisionConfig(mandatory_distance_m=40.0), desired_speed_mps=V_DES)
    room = 60.0 - 30.0 * np.arange(10) * DT  # 40 m is passed at t = 2/3 s
    assert _trigger(u, np.full(10, 30.0), np.full(10, V_DES), room) == pytest.approx(2.0 / 3.0, rel=1e-9)


def test_faster_than_desired_never_triggers_and_reset_restarts():
    u = Unsatisfaction(DecisionConfig(), desired_speed_mps=V_DES)
    assert _trigger(u, np.full(500, 28.0), np.full(500, V_DES)) == math.inf
    assert u.c_av_s < 0
    u.reset()
    assert (u.c_av_s, u.c_vir_s) == (0.0, 0.0)
    assert u.update(100.0, 10.0, V_DES, distance_to_ramp_end_m=FAR) is None  # the first sample starts the sums
    with pytest.raises(ValueError, match="increasing"):
        u.update(100.0, 10.0, V_DES, distance_to_ramp_end_m=FAR)
    with pytest.raises(ValueError):
        Unsatisfaction(DecisionConfig(), desired_speed_mps=0.0)


def test_virtual_twin_is_continuous_and_reaches_its_reference():
    idm = IDMConfig()
    twin = VirtualTwin(idm, speed_mps=22.0, accel_mps2=3.0, decel_mps2=6.0)
    speeds = [twin.speed_mps]
    for ref in [26.4] * 100 + [15.0] * 100:  # the chosen gap changes: the reference jumps, V_vir does not
        speeds.append(twin.step(ref, DT))
    steps = np.diff(speeds)
    assert np.abs(steps).max() <= 6.0 * DT + 1e-12  # within the vehicle's limits every step
    assert (steps[:100] > 0).all() and (steps[100:] < 0).all()  # straight toward each reference ...
    assert 25.5 < speeds[100] < 26.4 and speeds[-1] == pytest.approx(15.0, abs=0.2)  # ... never past it


# -- gaps ----------------------------------------------------------------------------------------
SC = Scenario()


@pytest.fixture(scope="module")
def rules(paper_road):
    return GapRules.from_scenario(SC, paper_road)


def test_last_start_follows_from_the_vehicle_limits(rules):
    # minimum-jerk lane change over 3.5 m: the lateral limit needs x_e >= v sqrt(5.7735 * 3.5 / 4);
    # the body clears the ramp lane at y = (1.75 + 1) / 3.5 of the way, u = 0.6256
    u = next(u for u in np.linspace(0, 1, 200001) if u**3 * (10 - 15 * u + 6 * u * u) >= 2.75 / 3.5)
    length = 22.0 * math.sqrt(5.7735 * 3.5 / 4.0)
    assert rules.last_start_x_m(22.0) == pytest.approx(179.0 - u * length, abs=1e-3)
    kappa = math.tan(0.5) / 2.7  # from a stop: the steering limit
    assert rules.last_start_x_m(0.0) == pytest.approx(179.0 - u * math.sqrt(5.7735 * 3.5 / kappa), abs=1e-3)


def test_car_prediction_accelerates_to_its_cap_then_cruises():
    car = Car("c", 10.0, 20.0, 4.5, accel_mps2=2.0, speed_cap_mps=24.0)
    assert car.speed_at(1.0) == 22.0 and car.speed_at(5.0) == 24.0
    assert car.at(2.0) == pytest.approx(10.0 + 40.0 + 4.0)
    assert car.at(4.0) == pytest.approx(10.0 + 40.0 + 4.0 + 48.0) and car.at(6.0) == pytest.approx(102.0 + 48.0)
    brake = car.reacting(1.0, 18.0, 2.0)  # from t = 1 s it brakes at 2 m/s^2 from 22 to 18 m/s
    assert brake.speed_at(2.0) == pytest.approx(20.0) and brake.speed_at(10.0) == pytest.approx(18.0)
    assert brake.at(3.0) == pytest.approx(car.at(1.0) + 22.0 * 2.0 - 4.0)
    assert brake.at(5.0) == pytest.approx(car.at(1.0) + (22.0 * 2.0 - 4.0) + 18.0 * 2.0)


def test_free_road_single_gap_accelerates_to_the_desired_speed(rules):
    (opt,) = evaluate_gaps(rules, x_m=40.0, speed_mps=22.0, ramp_leader=None, main=[])
    assert opt.leader is None and opt.follower is None and opt.feasible and opt.ready_s == 0.0
    assert opt.slot_speed_mps == V_DES and opt.accel_mps2 == pytest.approx(SC.vehicle.max_accel_mps2)


def test_behind_a_leader_the_slot_edge_is_the_planners_rule(rules):
    # a leader 60 m ahead at 22 m/s: closes to its slot; right at the edge it holds the leader's speed
    lead = Car("l", 100.0, 22.0, 4.5)
    assert adapt_accel(rules, x_m=40.0, speed_mps=22.0, t_s=0.0, leader=lead, on_ramp=False) > 0
    edge = 100.0 - 4.5 - SC.planner.safety_gap_m - SC.planner.safety_time_gap_s * 22.0 - SC.decision.gap_margin_m
    assert adapt_accel(rules, x_m=edge, speed_mps=22.0, t_s=0.0, leader=lead, on_ramp=False) == pytest.approx(0.0)
    # alongside: falls back at the comfortable deceleration
    assert adapt_accel(rules, x_m=100.0, speed_mps=22.0, t_s=0.0, leader=lead, on_ramp=False) == pytest.approx(
        -SC.idm.comfort_decel_mps2
    )
    # near the ramp end the stop cap brakes harder than comfortably
    near_end = adapt_accel(rules, x_m=150.0, speed_mps=22.0, t_s=0.0, leader=None, on_ramp=True)
    assert near_end < -SC.idm.comfort_decel_mps2


def test_a_slow_follower_behind_is_passed_a_fast_one_is_let_by(rules):
    slow = Car("f", 20.0, 18.0, 4.5)  # 20 m behind, 4 m/s slower
    ahead, behind = evaluate_gaps(rules, x_m=40.0, speed_mps=22.0, ramp_leader=None, main=[slow])
    assert ahead.follower == slow and behind.leader == slow
    assert ahead.feasible and ahead.cost_s < behind.cost_s
    assert select_gap([ahead, behind], previous=None, rules=rules) is ahead
    fast = Car("f", 35.0, 30.0, 4.5)  # 5 m behind, faster than the AV can go
    ahead, behind = evaluate_gaps(rules, x_m=40.0, speed_mps=22.0, ramp_leader=None, main=[fast])
    assert not ahead.feasible and behind.feasible
    assert behind.accel_mps2 < 0  # falls back to let it by
    assert select_gap([ahead, behind], previous="", rules=rules) is behind


def test_a_gap_too_small_is_infeasible_and_hysteresis_keeps_a_choice(rules):
    lead, foll = Car("l", 60.0, 24.0, 4.5), Car("f", 45.0, 24.0, 4.5)  # 10.5 m between them
    _, opt, _ = evaluate_gaps(rules, x_m=40.0, speed_mps=22.0, ramp_leader=None, main=[foll, lead])
    assert (opt.leader, opt.follower) == (lead, foll)
    assert not opt.feasible and opt.cost_s == math.inf
    a = dataclasses.replace(opt, feasible=True, cost_s=1.0, leader=Car("a", 0, 0, 4.5))
    b = dataclasses.replace(opt, feasible=True, cost_s=1.0 - 0.5 * rules.hysteresis_s, leader=Car("b", 0, 0, 4.5))
    c = dataclasses.replace(opt, feasible=True, cost_s=1.0 - 2.0 * rules.hysteresis_s, leader=Car("c", 0, 0, 4.5))
    assert select_gap([a, b], previous="a", rules=rules) is a  # not enough cheaper to switch
    assert select_gap([a, b, c], previous="a", rules=rules) is c
    assert select_gap([a, b], previous=None, rules=rules) is b
    assert select_gap([opt, opt], previous=None, rules=rules) is opt  # nothing feasible: the last one


def test_the_proposed_method_accumulates_c_vir_from_its_twin(paper_road):
    """Wiring: the method's C_vir is the trapezoid integral of its twin's speeds (eq. 4, the
    first sample at the AV's speed); a slow main-lane car ahead pulls the twin below V_des,
    while the same car on the ramp lane leaves C_vir as on an empty road."""
    sc = SC.with_values({"decision.threshold_s": 100.0})  # no decision: the AV stays in the ramp phase
    c_vir = {}
    for lane in (None, Lane.MAIN, Lane.RAMP):
        method = ProposedMethod(sc, paper_road)
        av = VehicleState(x_m=10.0, y_m=paper_road.ramp_lane_y_m, heading_rad=0.0, speed_mps=22.0)
        method.start(av)
        twin = [av.speed_mps]
        for k in range(8):  # before the mandatory zone (its braking distance, 40 m, from the ramp end)
            y = paper_road.main_lane_y_m if lane == Lane.MAIN else paper_road.ramp_lane_y_m
            others = () if lane is None else (Neighbour("x", lane, VehicleState(80.0 + 15.0 * k * DT, y, 0.0, 15.0)),)
            snap = Snapshot(k * DT, k * DT, av, Lane.RAMP, 4.5, 2.0, fv=None, rv=None, neighbours=others)
            cmd = method.act(snap)
            twin.append(method.telemetry()["v_vir_mps"])
            av = VehicleState(x_m=cmd.x_m, y_m=cmd.y_m, heading_rad=cmd.heading_rad, speed_mps=cmd.speed_mps)
        v = np.array(twin[:-1])  # the speed each sample used: the twin before its step
        expected = float(np.sum((1.0 - 0.5 * (v[:-1] + v[1:]) / V_DES) * DT))
        assert method.telemetry()["c_vir_s"] == pytest.approx(expected, abs=1e-12), lane
        assert method.decision_time_s is None
        c_vir[lane] = method.telemetry()["c_vir_s"]
    assert c_vir[Lane.RAMP] == pytest.approx(c_vir[None], abs=1e-12)
    assert c_vir[Lane.MAIN] > c_vir[None] + 1e-3
