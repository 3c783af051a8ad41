"""Plain state types shared by the loop, the methods and the planner.

Coordinates are lane coordinates (controller/domain/frenet.py, controller/domain/road.py):
x is the station along the target lane's centre line (m, 0 where it starts), y the offset
across it (m, main-lane centre at 0, positive to the left; the paper's ramp-lane centre at
-3.5), heading in radians from the lane's direction, counter-clockwise positive. On the
paper's straight net they are SUMO's x and y. Positions are the
centre of the FRONT BUMPER, SUMO's convention, everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum, StrEnum


class Lane(IntEnum):
    """The two lanes of the merge (and any other lane of the net)."""

    RAMP = 0  # the lane that ends
    MAIN = 1  # the target lane it merges into
    OTHER = 2  # any other lane (the main road's other lanes, other roads)


class Phase(StrEnum):
    """Where a method is in the manoeuvre (the ``phase`` column of ``steps.parquet``)."""

    RAMP = "ramp"  # driving in the ramp lane, before or without a lane change
    LANE_CHANGE = "lane_change"  # following a plan into the main lane
    ABORT = "abort"  # returning to the ramp-lane centre after an unsafe plan
    COMMIT = "commit"  # body already in the main lane: keep the path, brake for what is ahead
    MAIN = "main"  # merged: lane keeping in the main lane
    STOP = "stop"  # standing in the ramp lane (a command's phase only)


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Kinematic state of one vehicle (front-bumper reference point)."""

    x_m: float
    y_m: float
    heading_rad: float
    speed_mps: float
    accel_mps2: float = 0.0
    steer_rad: float = 0.0


def body_centre(state: VehicleState, *, length_m: float) -> tuple[float, float]:
    """Geometric centre (x, y) of a body of ``length_m`` behind the front bumper at ``state``."""
    half = 0.5 * length_m
    return state.x_m - half * math.cos(state.heading_rad), state.y_m - half * math.sin(state.heading_rad)


@dataclass(frozen=True, slots=True)
class Neighbour:
    """A surrounding vehicle as SUMO reports it."""

    vid: str
    lane: Lane
    state: VehicleState
    length_m: float = 4.5
    width_m: float = 2.0

    def centre_xy(self) -> tuple[float, float]:
        """Geometric centre of the body, from the front bumper and heading."""
        return body_centre(self.state, length_m=self.length_m)


@dataclass(frozen=True, slots=True)
class Snapshot:
    """Everything a method may read at one step.

    ``fv``/``rv`` are the scenario's designated front vehicle (main lane) and
    rear vehicle (ramp lane); ``None`` once they have left the network.
    ``neighbours`` holds every vehicle within the sensing range, FV and RV included.
    """

    time_s: float  # simulation time
    t_rel_s: float  # time since the AV started (its control began)
    av: VehicleState
    av_lane: Lane  # the lane the AV's centre is on
    av_length_m: float
    av_width_m: float
    fv: Neighbour | None
    rv: Neighbour | None
    neighbours: tuple[Neighbour, ...] = field(default_factory=tuple)

    def leader(self, lane: Lane, *, x_m: float | None = None) -> Neighbour | None:
        """Nearest neighbour ahead of ``x_m`` (default: the AV) on ``lane``."""
        x0 = self.av.x_m if x_m is None else x_m
        ahead = [n for n in self.neighbours if n.lane == lane and n.state.x_m > x0]
        return min(ahead, key=lambda n: n.state.x_m, default=None)


@dataclass(frozen=True, slots=True)
class Command:
    """What a method asks the AV to do during the next step.

    For externally driven methods the loop moves the AV to (x_m, y_m) with
    ``heading_rad`` and reports ``speed_mps``/``accel_mps2`` to SUMO, or, with
    ``tracking.mode = "stanley"``, uses the command as the reference a tracking controller
    follows (``controller/run/vehicle.py``). A method that lets SUMO drive (``sumo``)
    returns ``None`` instead of a Command.
    """

    x_m: float
    y_m: float
    heading_rad: float
    speed_mps: float
    accel_mps2: float
    phase: Phase
    steer_rad: float = 0.0  # the steering that drives the reference there (a tracker's feed-forward)
    # the reference at the start of the step, when it is not the previous command's end (a new plan)
    reference_now: VehicleState | None = None

    def target(self) -> VehicleState:
        """The commanded state at the end of the step."""
        return VehicleState(self.x_m, self.y_m, self.heading_rad, self.speed_mps, self.accel_mps2, self.steer_rad)
