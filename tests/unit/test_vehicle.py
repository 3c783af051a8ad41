"""The AV's vehicle layer (controller/run/vehicle.py) on plain states: perfect placement passes
the command on, Stanley tracking keeps the actuator limits, disturbances act on the motion."""

from __future__ import annotations

import math

import pytest

from controller.domain.state import Command, Phase, VehicleState
from controller.run.vehicle import AvVehicle, Disturbance

DT = 0.1


def _cmd(state: VehicleState, phase: Phase = Phase.LANE_CHANGE) -> Command:
    return Command(state.x_m, state.y_m, state.heading_rad, state.speed_mps, state.accel_mps2, phase, state.steer_rad)


def _straight(x_m: float, y_m: float, speed_mps: float = 22.0) -> VehicleState:
    return VehicleState(x_m=x_m, y_m=y_m, heading_rad=0.0, speed_mps=speed_mps)


def test_perfect_passes_the_command_on_and_measures_no_error(paper):
    car = AvVehicle(paper)
    start = _straight(40.0, -3.5)
    cmd = _cmd(VehicleState(42.2, -3.49, 0.01, 22.1, 1.0, 0.004))
    executed, rec = car.execute(car.measured(start), cmd)
    assert executed is cmd and math.isnan(rec.lateral_error_m)  # no reference before the first command
    assert rec.steer_rad == 0.004 and rec.steer_rate_radps == pytest.approx(0.04)
    # SUMO's degrees round trip moves the heading in its last bits; the placed one is measured
    back = VehicleState(42.2, -3.49, 0.01 + 3e-16, 22.1, 1.0)
    measured = car.measured(back)
    assert measured.heading_rad == 0.01 and measured.steer_rad == 0.004
    _, rec = car.execute(measured, _cmd(VehicleState(44.41, -3.48, 0.01, 22.2, 1.0, 0.004)))
    assert rec.lateral_error_m == 0.0 and rec.heading_error_rad == 0.0
    # a real heading difference stays measured
    assert car.measured(VehicleState(44.41, -3.48, 0.02, 22.2)).heading_rad == 0.02


def test_stanley_keeps_steering_rate_and_acceleration_limits(paper):
    sc = paper.with_values({"tracking.mode": "stanley"})
    car = AvVehicle(sc)
    state = _straight(40.0, -3.5)
    rate_max = sc.tracking.max_steer_rate_radps
    worst_rate, worst_accel = 0.0, 0.0
    # a reference 1 m to the left and 5 m/s slower than the AV: the tracker must saturate
    for k in range(60):
        ref = _straight(40.0 + 17.0 * (k + 1) * DT, -2.5, speed_mps=17.0)
        executed, rec = car.execute(car.measured(state), _cmd(ref, Phase.RAMP))
        worst_rate = max(worst_rate, abs(rec.steer_rate_radps))
        worst_accel = max(worst_accel, -executed.accel_mps2)
        assert abs(rec.steer_rad) <= sc.vehicle.max_steer_rad
        state = VehicleState(executed.x_m, executed.y_m, executed.heading_rad, executed.speed_mps, executed.accel_mps2)
    assert worst_rate == pytest.approx(rate_max)  # saturated, never beyond
    assert worst_accel == pytest.approx(sc.vehicle.max_decel_mps2)
    # and it got there: on the reference's line; at its speed less the along-track law's pull
    # back (the AV overshot while braking; that error decays with 1 / k_position = 2 s)
    assert state.y_m == pytest.approx(-2.5, abs=0.02) and 16.8 < state.speed_mps < 17.0


def test_push_moves_the_av_left_of_its_heading(paper):
    car = AvVehicle(paper)
    heading = 0.2
    cmd = _cmd(VehicleState(50.0, -3.0, heading, 22.0, 0.0, 0.01))
    executed, _ = car.execute(car.measured(_straight(48.0, -3.2)), cmd, Disturbance(lateral_push_m=0.3))
    assert executed.x_m == pytest.approx(50.0 - 0.3 * math.sin(heading))
    assert executed.y_m == pytest.approx(-3.0 + 0.3 * math.cos(heading))
    assert (executed.speed_mps, executed.accel_mps2, executed.heading_rad) == (22.0, 0.0, heading)
    executed, _ = car.execute(car.measured(_straight(50.0, -3.0)), cmd, Disturbance(speed_error_mps=1.0))
    assert executed.speed_mps == 23.0 and executed.accel_mps2 == 0.0  # not an acceleration the AV made


def test_dropout_holds_steering_and_acceleration(paper):
    car = AvVehicle(paper)
    first = VehicleState(42.0, -3.5, 0.0, 22.0, 1.0, 0.01)
    car.execute(car.measured(_straight(40.0, -3.5)), _cmd(first))
    measured = car.measured(first)
    wanted = _cmd(VehicleState(44.0, -3.0, 0.3, 25.0, 3.0, 0.2))  # far off: would show if it were applied
    executed, rec = car.execute(measured, wanted, Disturbance(dropout=True))
    assert rec.steer_rad == 0.01 and rec.steer_rate_radps == 0.0
    assert executed.speed_mps == pytest.approx(22.1) and executed.accel_mps2 == pytest.approx(1.0)
    kappa = math.tan(0.01) / paper.vehicle.wheelbase_m
    assert executed.heading_rad == pytest.approx(22.05 * DT * kappa)
    assert executed.x_m == pytest.approx(42.0 + 22.05 * DT, abs=1e-3)
