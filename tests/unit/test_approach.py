"""The ``least_acceleration`` approach to the slot (``decision.approach``) on plain numbers: the
two-phase profile of :func:`controller.planning.decision.two_phase_accel`, and the law of
:func:`controller.planning.decision.adapt_accel` that plans it toward a predicted leader."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.config import Scenario
from controller.planning.decision import Car, GapRules, adapt_accel, two_phase_accel

SC = Scenario()
LO, HI, H = -SC.idm.comfort_decel_mps2, SC.vehicle.max_accel_mps2, 0.01


@pytest.fixture(scope="module")
def rules(paper_road):
    return dataclasses.replace(GapRules.from_scenario(SC, paper_road), approach="least_acceleration")


def _replan(gain_m: float, speed_gain_mps: float, tau_s: float) -> tuple[float, float, float]:
    """Drive the profile, replanned every H: (displacement beyond constant speed, speed gained,
    largest |a|) at ``tau_s``."""
    x = v = peak = 0.0
    for k in range(round(tau_s / H)):
        left = tau_s - k * H
        a = two_phase_accel(gain_m - x - v * left, speed_gain_mps - v, left, LO, HI)
        peak = max(peak, abs(a))
        x, v = x + v * H + 0.5 * a * H * H, v + a * H
    return x, v, peak


@pytest.mark.parametrize(
    ("gain_m", "speed_gain_mps", "tau_s"),
    [(-10.0, 0.0, 5.0), (-10.0, 2.0, 6.0), (5.0, 1.0, 4.0), (2.0, -1.0, 3.0), (-3.0, 3.0, 4.0)],
)
def test_the_profile_arrives_level_at_the_slots_speed_within_the_limits(gain_m, speed_gain_mps, tau_s):
    x, v, peak = _replan(gain_m, speed_gain_mps, tau_s)
    assert x == pytest.approx(gain_m, abs=0.05) and v == pytest.approx(speed_gain_mps, abs=0.05)
    assert peak <= max(-LO, HI) + 1e-12


def test_the_least_peak_is_symmetric_and_smaller_than_any_other_two_phase_profile():
    # falling back 10 m in 5 s at the same speed: -a for 2.5 s, +a for 2.5 s, a = 4 D / tau^2 = 1.6
    assert two_phase_accel(-10.0, 0.0, 5.0, LO, HI) == pytest.approx(-1.6)
    # at a constant acceleration the speed gain fixes the displacement (D = W tau / 2): one phase
    assert two_phase_accel(3.0, 2.0, 3.0, LO, HI) == pytest.approx(2.0 / 3.0)
    # a profile the limits cannot match keeps the first phase at its limit
    assert two_phase_accel(-40.0, 0.0, 4.0, LO, HI) == LO


@settings(max_examples=400, deadline=None)
@given(gain=st.floats(-200.0, 200.0), speed_gain=st.floats(-30.0, 30.0), tau=st.floats(0.05, 12.0))
def test_never_beyond_the_adaptation_limits(gain, speed_gain, tau):
    a = two_phase_accel(gain, speed_gain, tau, LO, HI)
    assert LO <= a <= HI and math.isfinite(a)


def test_it_closes_on_a_leader_at_the_time_it_planned_for(rules):
    """Against a leader at constant speed, driven step by step with the law (the ramp-end cap moved
    away: the law's own physics): when the slot's edge reaches the last start point plus the time
    to the main lane, the AV is level with it at the leader's speed, within the limits."""
    free = dataclasses.replace(rules, stop_x_m=1e9)
    v_lead = 24.0
    lead = Car("fv", 60.0, v_lead, 4.5)
    edge = free.slot_edge_m(60.0, 4.5, v_lead)  # 39.5 m: 0.5 m behind the AV, which is 2 m/s slower
    arrive = (free.last_start_x_m(v_lead) - edge) / v_lead + free.start_lead_s
    x, v, accels = 40.0, 22.0, []
    for k in range(round(arrive / free.step_s)):
        a = adapt_accel(free, x_m=x, speed_mps=v, t_s=k * free.step_s, leader=lead, on_ramp=True)
        accels.append(a)
        v_new = v + a * free.step_s
        x, v = x + 0.5 * (v + v_new) * free.step_s, v_new
    t = round(arrive / free.step_s) * free.step_s
    # (its last position_time_s is planned with that horizon, holding the slot: not exactly at the instant)
    assert free.slot_edge_m(lead.at(t), 4.5, v_lead) - x == pytest.approx(0.0, abs=0.3)
    assert v == pytest.approx(v_lead, abs=0.2)
    # the plan made at the start: 10 m more than at 22 m/s and 2 m/s faster in 5.2 s, two phases of
    # +-0.87 m/s^2; the replanned steps keep to it until the last position_time_s
    peak = two_phase_accel(edge + v_lead * arrive - 40.0 - 22.0 * arrive, 2.0, arrive, LO, HI)
    assert accels[0] == pytest.approx(peak) and 0.85 < peak < 0.9
    planned = accels[: round((arrive - free.position_time_s) / free.step_s)]
    assert max(abs(a) for a in planned) <= 1.02 * peak
    assert min(accels) >= -free.decel_mps2 and max(accels) <= free.accel_mps2


def test_the_acceleration_varies_continuously_with_the_leaders_distance(rules):
    """Unlike the comfort-limit law, which brakes at the limit for every leader alongside, the
    acceleration falls and rises with the distance, without a jump (1 cm steps)."""
    comfort = dataclasses.replace(rules, approach="comfort_limit")
    offsets = np.arange(-15.0, 15.0, 0.01)
    law = np.array(
        [
            adapt_accel(rules, x_m=40.0, speed_mps=22.0, t_s=0.0, leader=Car("fv", 40.0 + d, 22.0, 4.5), on_ramp=True)
            for d in offsets
        ]
    )
    limit = np.array(
        [
            adapt_accel(comfort, x_m=40.0, speed_mps=22.0, t_s=0.0, leader=Car("fv", 40.0 + d, 22.0, 4.5), on_ramp=True)
            for d in offsets
        ]
    )
    assert np.abs(np.diff(law)).max() < 0.01
    assert len(np.unique(np.round(law, 6))) > 100  # a different acceleration for (almost) every distance
    assert (limit <= -rules.decel_mps2 + 1e-9).mean() > 0.9  # the comfort-limit law: the limit, nearly always
    assert (law > -rules.decel_mps2 + 1e-9).mean() > 0.2


def test_the_law_predicts_the_leaders_acceleration(rules):
    """A leader seen speeding up opens the gap by itself: the AV falls back less hard."""
    steady = Car("fv", 45.0, 22.0, 4.5)
    speeding = Car("fv", 45.0, 22.0, 4.5, accel_mps2=2.0, speed_cap_mps=25.0)
    a_steady = adapt_accel(rules, x_m=40.0, speed_mps=22.0, t_s=0.0, leader=steady, on_ramp=True)
    a_speeding = adapt_accel(rules, x_m=40.0, speed_mps=22.0, t_s=0.0, leader=speeding, on_ramp=True)
    assert a_steady < a_speeding
