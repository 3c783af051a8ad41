"""Following a planned trajectory with the kinematic bicycle model (eq. 1).

A plan is a reference in time, ``r(t)`` (position, heading, speed, acceleration and the
steering that drives it, :meth:`controller.planning.plan.QuinticTrajectory.sample`).
Every step the tracker takes the vehicle's *measured* state, the reference now and one
step ahead, and returns the vehicle's next state under eq. 1, so that a plan is executed the
way a vehicle would execute it, not placed exactly by construction.

Lateral: the Stanley law (Hoffmann et al. 2007, written for the steered axle) on the
reference point: ``delta = delta_ref + k_heading e_phi + atan(k_lat e_y / (v + v_soft))``,
with e_y the lateral and e_phi the heading error in the reference's frame and
delta_ref the reference's steering (feed-forward). Longitudinal: the speed the
reference has at the end of the step, less ``k_position`` times the along-track error
(which then decays with time constant 1 / k_position), reached within the step. Both
are then limited as an actuator would be: the steering angle and its rate, the
acceleration and the deceleration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.domain.bicycle import rate_limited_steer, step
from controller.domain.state import VehicleState


@dataclass(frozen=True, slots=True)
class TrackerGains:
    """Gains and actuator limits of :func:`track_step`."""

    k_lat_1ps: float = 2.0  # Stanley gain on the lateral error (1/s: e_y k / v is an angle)
    k_heading: float = 1.0  # on the heading error
    soft_speed_mps: float = 1.0  # keeps the lateral term finite at standstill
    k_position_1ps: float = 0.5  # on the along-track error: it decays with a 2 s time constant
    max_steer_rad: float = 0.5
    max_steer_rate_radps: float = 0.5  # a fast but human-like steering wheel: ~0.5 rad/s at the road wheels
    max_accel_mps2: float = 3.0
    max_decel_mps2: float = 6.0
    max_speed_mps: float = 33.0


@dataclass(frozen=True, slots=True)
class TrackingError:
    """The measured state against the reference, in the reference's frame."""

    lateral_m: float  # positive: the vehicle is left of the reference (counter-clockwise side)
    heading_rad: float  # vehicle minus reference, wrapped to (-pi, pi]
    along_m: float  # positive: the vehicle is ahead of the reference


def _wrap(angle_rad: float) -> float:
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))


def tracking_error(measured: VehicleState, reference: VehicleState) -> TrackingError:
    dx, dy = measured.x_m - reference.x_m, measured.y_m - reference.y_m
    c, s = math.cos(reference.heading_rad), math.sin(reference.heading_rad)
    return TrackingError(
        lateral_m=-s * dx + c * dy,
        heading_rad=_wrap(measured.heading_rad - reference.heading_rad),
        along_m=c * dx + s * dy,
    )


def _clamp(value: float, lo: float, hi: float) -> float:
    return min(max(value, lo), hi)


def track_step(
    measured: VehicleState,
    ref_now: VehicleState,
    ref_next: VehicleState,
    *,
    gains: TrackerGains,
    dt_s: float,
    wheelbase_m: float,
) -> VehicleState:
    """The vehicle's state after one step of ``dt_s`` from the ``measured`` state (whose
    ``steer_rad`` is the steering held so far, where the rate limit starts), with the
    reference at the same time (``ref_now``: the errors) and at the end of the step
    (``ref_next``: the speed to reach)."""
    err = tracking_error(measured, ref_now)
    v = max(measured.speed_mps, 0.0)
    steer = (
        ref_now.steer_rad
        - gains.k_heading * err.heading_rad
        - math.atan2(gains.k_lat_1ps * err.lateral_m, v + gains.soft_speed_mps)
    )
    steer = rate_limited_steer(steer, held_rad=measured.steer_rad, max_rate_radps=gains.max_steer_rate_radps, dt_s=dt_s)
    steer = _clamp(steer, -gains.max_steer_rad, gains.max_steer_rad)
    target_mps = ref_next.speed_mps - gains.k_position_1ps * err.along_m
    accel = _clamp((target_mps - v) / dt_s, -gains.max_decel_mps2, gains.max_accel_mps2)
    speed = _clamp(v + accel * dt_s, 0.0, gains.max_speed_mps)
    # eq. 1 over the step at the mean speed of the step (constant acceleration)
    nxt = step(measured, speed_mps=0.5 * (v + speed), steer_rad=steer, dt_s=dt_s, wheelbase_m=wheelbase_m)
    return VehicleState(
        x_m=nxt.x_m,
        y_m=nxt.y_m,
        heading_rad=nxt.heading_rad,
        speed_mps=speed,
        accel_mps2=(speed - v) / dt_s,
        steer_rad=steer,
    )
