"""The AV as a vehicle: the layer between the method's command and the Sim.

A method returns a :class:`~controller.domain.state.Command`, the state it wants the AV in at
the end of the next step. How that command becomes a motion is ``tracking.mode``:

- ``perfect`` (the paper's setting): the AV is placed exactly there; the command is
  passed on unchanged.
- ``stanley``: the command is the reference of :func:`controller.domain.tracking.track_step`
  (Stanley steering, along-track speed law), which drives the kinematic bicycle model
  (eq. 1) from the *measured* state with the steering, steering-rate and acceleration
  limits; ``moveToXY`` then places the AV where the model puts it.

Either way the method reads the AV's state as the snapshot reports it (:meth:`AvVehicle.measured`),
and a disturbance (:class:`Disturbance`, from ``controller/run/perturbations/disturbance.py``)
acts on the executed motion, so the method sees it at the next step like any other error.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from controller.config import Scenario
from controller.domain.bicycle import step as bicycle_step
from controller.domain.state import Command, VehicleState
from controller.domain.tracking import TrackerGains, track_step, tracking_error
from controller.fields import from_fields

# SUMO keeps the AV's angle in degrees; the round trip through them changes the heading in its
# last bits (up to ~4e-16 rad measured, docs/sumo-notes.md). Within this, the measured heading is
# the placed one, so that "perfect" placement reproduces the placed state exactly.
HEADING_ROUND_TRIP_RAD = 1e-12


@dataclass(frozen=True, slots=True)
class Disturbance:
    """What a disturbance does to the AV during one step (the default: nothing)."""

    lateral_push_m: float = 0.0  # the AV ends the step this far left of its heading (negative: right)
    speed_error_mps: float = 0.0  # ... and this much faster than the actuation made it
    dropout: bool = False  # the step's actuation is lost: the steering and the acceleration are held

    def combine(self, other: Disturbance) -> Disturbance:
        return Disturbance(
            self.lateral_push_m + other.lateral_push_m,
            self.speed_error_mps + other.speed_error_mps,
            self.dropout or other.dropout,
        )


NO_DISTURBANCE = Disturbance()


@dataclass(frozen=True, slots=True)
class StepRecord:
    """The per-step tracking columns of ``steps.parquet`` (NaN: no reference yet / SUMO drives)."""

    lateral_error_m: float = math.nan  # measured against the reference for this step, in its frame
    heading_error_rad: float = math.nan
    steer_rad: float = math.nan  # the steering executed over the step that follows
    steer_rate_radps: float = math.nan  # its change from the step before

    def columns(self) -> dict[str, float]:
        return {
            "track_lat_err_m": self.lateral_error_m,
            "track_heading_err_rad": self.heading_error_rad,
            "av_steer_rad": self.steer_rad,
            "av_steer_rate_radps": self.steer_rate_radps,
        }


def gains_of(sc: Scenario) -> TrackerGains:
    """The tracker's gains (``tracking.*``) and the vehicle's actuator limits (``vehicle.*``), by name."""
    return from_fields(TrackerGains, sc.tracking, sc.vehicle)


class AvVehicle:
    """Executes the method's commands for one run and keeps what the vehicle knows of itself:
    the steering it holds (a steering-angle sensor: SUMO has no steering) and the state it was
    placed in (the reference the next measurement is compared with)."""

    def __init__(self, sc: Scenario) -> None:
        self.mode = sc.tracking.mode
        self.gains = gains_of(sc)
        self.dt = sc.run.step_s
        self.wheelbase_m = sc.vehicle.wheelbase_m
        self.max_speed_mps = sc.vehicle.max_speed_mps
        self.steer_rad = 0.0
        self._placed: VehicleState | None = None  # where the last step put the AV
        self._reference: VehicleState | None = None  # where the last command wanted it

    def measured(self, av: VehicleState) -> VehicleState:
        """The state the method reads: SUMO's report, with the steering held (see
        :data:`HEADING_ROUND_TRIP_RAD` for the heading)."""
        heading = av.heading_rad
        if self._placed is not None and abs(heading - self._placed.heading_rad) <= HEADING_ROUND_TRIP_RAD:
            heading = self._placed.heading_rad
        return dataclasses.replace(av, heading_rad=heading, steer_rad=self.steer_rad)

    def execute(
        self, measured: VehicleState, cmd: Command, disturbance: Disturbance = NO_DISTURBANCE
    ) -> tuple[Command, StepRecord]:
        """The command that places the AV at the end of the step (``cmd`` itself under perfect
        tracking without a disturbance), and this step's tracking columns."""
        err = None if self._reference is None else tracking_error(measured, self._reference)
        steer_before = self.steer_rad
        target = cmd.target()
        if disturbance.dropout:
            nxt = self._hold(measured)
        elif self.mode == "perfect":
            nxt = target
        else:
            # the reference now: the new plan's start after a replan, else the last command's end
            ref_now = cmd.reference_now or self._reference or measured
            nxt = track_step(measured, ref_now, target, gains=self.gains, dt_s=self.dt, wheelbase_m=self.wheelbase_m)
        nxt = self._disturb(nxt, disturbance)
        self._reference, self._placed, self.steer_rad = target, nxt, nxt.steer_rad
        record = StepRecord(
            lateral_error_m=math.nan if err is None else err.lateral_m,
            heading_error_rad=math.nan if err is None else err.heading_rad,
            steer_rad=nxt.steer_rad,
            steer_rate_radps=(nxt.steer_rad - steer_before) / self.dt,
        )
        if nxt is target:
            return cmd, record
        return Command(
            nxt.x_m, nxt.y_m, nxt.heading_rad, nxt.speed_mps, nxt.accel_mps2, cmd.phase, nxt.steer_rad
        ), record

    def _hold(self, measured: VehicleState) -> VehicleState:
        """One step of eq. 1 with the steering and the acceleration held (a lost actuation)."""
        v = measured.speed_mps
        speed = min(max(v + measured.accel_mps2 * self.dt, 0.0), self.max_speed_mps)
        nxt = bicycle_step(
            measured,
            speed_mps=0.5 * (v + speed),
            steer_rad=measured.steer_rad,
            dt_s=self.dt,
            wheelbase_m=self.wheelbase_m,
        )
        return dataclasses.replace(nxt, speed_mps=speed, accel_mps2=(speed - v) / self.dt)

    def _disturb(self, state: VehicleState, d: Disturbance) -> VehicleState:
        """The push and the speed error on the executed state (not an acceleration of the vehicle:
        the reported acceleration stays the actuated one)."""
        if d.lateral_push_m == 0.0 and d.speed_error_mps == 0.0:
            return state
        h = state.heading_rad
        return dataclasses.replace(
            state,
            x_m=state.x_m - d.lateral_push_m * math.sin(h),
            y_m=state.y_m + d.lateral_push_m * math.cos(h),
            speed_mps=min(max(state.speed_mps + d.speed_error_mps, 0.0), self.max_speed_mps),
        )
