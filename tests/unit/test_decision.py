"""Accumulated unsatisfactory level (eqs 2-4) and the trigger rule."""

import dataclasses
import math

import pytest

from controller.config import DecisionConfig, Scenario
from controller.domain.state import Lane, Neighbour, Snapshot, VehicleState
from controller.methods.proposed import ProposedMethod
from controller.planning.decision import Unsatisfaction, decision_time_s, virtual_main_speed

V_DES, DT = 26.4, 0.1


def _run_until_trigger(
    u: Unsatisfaction, v_av: float, v_vir: float | None, *, max_steps: int = 10000, far_m: float = 1e6
) -> float:
    for k in range(1, max_steps + 1):
        u.update(v_av, v_vir)
        if u.should_change(distance_to_ramp_end_m=far_m):
            return k * DT
    return math.inf


def test_accumulates_per_step_not_times_t():
    u = Unsatisfaction(DecisionConfig(), desired_speed_mps=V_DES, step_s=DT)
    for _ in range(7):
        u.update(22.0, 25.0)
    assert u.c_av_s == pytest.approx(7 * (V_DES - 22.0) / V_DES * DT, rel=1e-12)
    assert u.c_vir_s == pytest.approx(7 * (V_DES - 25.0) / V_DES * DT, rel=1e-12)


@pytest.mark.parametrize("v_av", [5.0, 15.0, 20.0, 22.0, 24.0, 26.0])
@pytest.mark.parametrize("threshold", [0.05, 0.18, 0.5])
def test_decision_time_equals_the_analytic_value_at_constant_speed(v_av, threshold):
    cfg = DecisionConfig(threshold_s=threshold, gain_threshold_s=0.0)
    u = Unsatisfaction(cfg, desired_speed_mps=V_DES, step_s=DT)
    simulated = _run_until_trigger(u, v_av, None)
    analytic = decision_time_s(
        threshold_s=threshold, gain_threshold_s=0.0, desired_speed_mps=V_DES, speed_mps=v_av, step_s=DT
    )
    assert simulated == pytest.approx(analytic, abs=1e-9)
    # threshold / rate, rounded up to the step
    rate = (V_DES - v_av) / V_DES
    assert analytic == pytest.approx(math.ceil(threshold / rate / DT - 1e-9) * DT, abs=1e-9)


def test_default_threshold_at_the_papers_speeds():
    # 22 m/s against 26.4 m/s: rate 1/6, 0.19 s threshold -> 1.14 s -> 12 steps
    cfg = DecisionConfig()
    t = decision_time_s(
        threshold_s=cfg.threshold_s,
        gain_threshold_s=cfg.gain_threshold_s,
        desired_speed_mps=V_DES,
        speed_mps=22.0,
        step_s=DT,
    )
    assert t == pytest.approx(1.2)
    u = Unsatisfaction(cfg, desired_speed_mps=V_DES, step_s=DT)
    assert _run_until_trigger(u, 22.0, V_DES) == pytest.approx(1.2)


def test_gain_condition_uses_c_vir():
    cfg = DecisionConfig(threshold_s=0.18, gain_threshold_s=0.2)
    # the main lane is as slow as the ramp: C_AV - C_vir stays 0, no discretionary change
    assert _run_until_trigger(Unsatisfaction(cfg, desired_speed_mps=V_DES, step_s=DT), 20.0, 20.0) == math.inf
    # a faster main lane: both conditions, the gain one binds here
    simulated = _run_until_trigger(Unsatisfaction(cfg, desired_speed_mps=V_DES, step_s=DT), 20.0, 25.0)
    analytic = decision_time_s(
        threshold_s=0.18, gain_threshold_s=0.2, desired_speed_mps=V_DES, speed_mps=20.0, step_s=DT, vir_speed_mps=25.0
    )
    assert simulated == pytest.approx(analytic, abs=1e-9)
    # C_AV - C_vir grows at (25 - 20) / 26.4 per second: 0.2 s of gain after 1.056 s -> 1.1 s
    assert analytic == pytest.approx(math.ceil(0.2 / ((25.0 - 20.0) / V_DES) / DT - 1e-9) * DT)
    assert analytic > decision_time_s(
        threshold_s=0.18, gain_threshold_s=0.0, desired_speed_mps=V_DES, speed_mps=20.0, step_s=DT
    )


def test_faster_than_desired_never_triggers_but_mandatory_does():
    u = Unsatisfaction(DecisionConfig(mandatory_distance_m=40.0), desired_speed_mps=V_DES, step_s=DT)
    assert _run_until_trigger(u, 28.0, None, max_steps=500) == math.inf
    assert u.c_av_s < 0
    assert not u.should_change(distance_to_ramp_end_m=40.1)
    assert u.should_change(distance_to_ramp_end_m=40.0)
    assert (
        decision_time_s(threshold_s=0.18, gain_threshold_s=0.0, desired_speed_mps=V_DES, speed_mps=28.0, step_s=DT)
        == math.inf
    )


def test_only_reset_clears_the_sums():
    u = Unsatisfaction(DecisionConfig(), desired_speed_mps=V_DES, step_s=DT)
    t = _run_until_trigger(u, 22.0, None)
    assert t < math.inf
    for _ in range(30):  # e.g. an aborted lane change: the decision stays on
        u.update(22.0, None)
        assert u.should_change(distance_to_ramp_end_m=1e6)
    u.reset()
    assert (u.c_av_s, u.c_vir_s) == (0.0, 0.0)
    assert not u.should_change(distance_to_ramp_end_m=1e6)


def test_empty_main_lane_window_counts_as_desired_speed():
    a = Unsatisfaction(DecisionConfig(), desired_speed_mps=V_DES, step_s=DT)
    b = Unsatisfaction(DecisionConfig(), desired_speed_mps=V_DES, step_s=DT)
    for _ in range(5):
        a.update(21.0, None)
        b.update(21.0, V_DES)
    assert a.c_vir_s == b.c_vir_s == 0.0


def test_rejects_non_positive_desired_speed():
    with pytest.raises(ValueError):
        Unsatisfaction(DecisionConfig(), desired_speed_mps=0.0, step_s=DT)
    assert dataclasses.is_dataclass(DecisionConfig())


# -- V_vir (eq. 4): the contract of controller.planning.decision.virtual_main_speed ----------------
SC = Scenario()  # V_des 26.4 m/s, a 60 m window, 4.5 m long cars
AV_X = 100.0


def _car(vid: str, lane: Lane, dx: float, speed: float) -> Neighbour:
    y = SC.road.main_lane_y_m if lane == Lane.MAIN else SC.road.ramp_lane_y_m
    return Neighbour(vid, lane, VehicleState(x_m=AV_X + dx, y_m=y, heading_rad=0.0, speed_mps=speed))


def _snap(*neighbours: Neighbour, av_speed: float = 20.0) -> Snapshot:
    av = VehicleState(x_m=AV_X, y_m=SC.road.ramp_lane_y_m, heading_rad=0.0, speed_mps=av_speed)
    return Snapshot(0.0, 0.0, av, Lane.RAMP, 4.5, 2.0, fv=None, rv=None, neighbours=tuple(neighbours))


def test_vir_speed_is_the_nearest_main_lane_vehicle_alongside_or_ahead():
    behind = _car("behind", Lane.MAIN, -4.6, 5.0)  # its front just behind the AV's rear: not beside it
    alongside = _car("alongside", Lane.MAIN, -4.4, 15.0)
    ahead = _car("ahead", Lane.MAIN, 20.0, 10.0)
    far = _car("far", Lane.MAIN, 40.0, 3.0)
    assert virtual_main_speed(_snap(behind, alongside, ahead, far), SC) == 15.0
    assert virtual_main_speed(_snap(behind, ahead, far), SC) == 10.0
    assert virtual_main_speed(_snap(far, behind), SC) == 3.0


def test_vir_speed_ignores_the_ramp_lane():
    slow_ramp = (_car("ramp.lead", Lane.RAMP, 8.0, 4.0), _car("ramp.beside", Lane.RAMP, -2.0, 1.0))
    assert virtual_main_speed(_snap(*slow_ramp, _car("main", Lane.MAIN, 30.0, 18.0)), SC) == 18.0
    assert virtual_main_speed(_snap(*slow_ramp), SC) == SC.av.desired_speed_mps


def test_vir_speed_is_capped_at_the_desired_speed():
    assert virtual_main_speed(_snap(_car("fast", Lane.MAIN, 5.0, 31.0)), SC) == SC.av.desired_speed_mps


def test_an_empty_window_gives_the_desired_speed():
    window = SC.decision.vir_lookahead_m
    v_des = SC.av.desired_speed_mps
    assert virtual_main_speed(_snap(), SC) == v_des
    assert virtual_main_speed(_snap(_car("edge", Lane.MAIN, window, 12.0)), SC) == 12.0  # boundary included
    assert virtual_main_speed(_snap(_car("beyond", Lane.MAIN, window + 0.01, 12.0)), SC) == v_des
    assert virtual_main_speed(_snap(_car("gone", Lane.MAIN, -30.0, 12.0)), SC) == v_des


def _decides_within(sc: Scenario, snaps: list[Snapshot]) -> float:
    """Feed eqs 3-4 one snapshot per step (V_vir from each); the decision time, inf if none."""
    u = Unsatisfaction(sc.decision, desired_speed_mps=sc.av.desired_speed_mps, step_s=DT)
    for k, snap in enumerate(snaps, start=1):
        u.update(snap.av.speed_mps, virtual_main_speed(snap, sc))
        if u.should_change(distance_to_ramp_end_m=1e6):
            return k * DT
    return math.inf


def test_a_slow_main_lane_holds_the_decision_back():
    """With a gain threshold, C_AV - C_vir must reach it: a main lane as slow as the ramp
    never gets there; an empty one (or one with only ramp traffic beside) does at the
    analytic time."""
    sc = SC.with_values({"decision.gain_threshold_s": 0.1})
    slow_main = [_snap(_car("m", Lane.MAIN, 3.0, 20.0)) for _ in range(300)]
    assert _decides_within(sc, slow_main) == math.inf
    analytic = decision_time_s(
        threshold_s=sc.decision.threshold_s, gain_threshold_s=0.1, desired_speed_mps=V_DES, speed_mps=20.0, step_s=DT
    )
    assert _decides_within(sc, [_snap()] * 300) == pytest.approx(analytic)
    slow_ramp = [_snap(_car("r", Lane.RAMP, 3.0, 20.0)) for _ in range(300)]
    assert _decides_within(sc, slow_ramp) == pytest.approx(analytic)
    # without the gain threshold the slow main lane does not matter
    assert _decides_within(SC, slow_main) == pytest.approx(
        decision_time_s(
            threshold_s=SC.decision.threshold_s,
            gain_threshold_s=0.0,
            desired_speed_mps=V_DES,
            speed_mps=20.0,
            step_s=DT,
        )
    )


def test_the_proposed_method_accumulates_c_vir_from_the_snapshot(paper_road):
    """Wiring: the method's C_vir grows with V_vir of the snapshots it is given (a main-lane
    car beside the AV at 15 m/s), not with the ramp traffic (the same car on the ramp)."""
    sc = SC.with_values({"decision.threshold_s": 100.0})  # no decision: the AV stays in the ramp phase
    for lane, expected in ((Lane.MAIN, 5 * (V_DES - 15.0) / V_DES * DT), (Lane.RAMP, 0.0)):
        method = ProposedMethod(sc, paper_road)
        av = VehicleState(x_m=40.0, y_m=paper_road.ramp_lane_y_m, heading_rad=0.0, speed_mps=22.0)
        method.start(av)
        for k in range(5):
            other = Neighbour(
                "x", lane, VehicleState(x_m=av.x_m + 1.0, y_m=-3.5 + 3.5 * lane, heading_rad=0.0, speed_mps=15.0)
            )
            cmd = method.act(Snapshot(k * DT, k * DT, av, Lane.RAMP, 4.5, 2.0, fv=None, rv=None, neighbours=(other,)))
            av = VehicleState(x_m=cmd.x_m, y_m=cmd.y_m, heading_rad=cmd.heading_rad, speed_mps=cmd.speed_mps)
        assert method.telemetry()["c_vir_s"] == pytest.approx(expected, abs=1e-12), lane
        assert method.decision_time_s is None
