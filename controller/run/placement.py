"""Placing the AV, the FV and the RV where the scenario says, after the warm-up.

Room is cleared first (:meth:`Sim.clear_zone`, :meth:`Sim.clear_unsafe`); SUMO may still
refuse a vehicle, most often because a ramp vehicle changes into the main lane in front of
the FV in the very insertion step. Then the three are taken out again, more room is made
around the one refused (:func:`make_room`: a wider stretch each attempt, on its lane and
the lane beside it, and the unsafe leaders and followers of the new state) and all three
are placed again one step later. Everything removed is recorded as a ``make_room`` event.
It depends on the simulation's state alone, so a seed still gives one run.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from controller.config import Scenario
from controller.domain.ids import AV_ID, FV_ID, RV_ID
from controller.domain.state import Lane, VehicleState
from controller.errors import SimulationError
from controller.run.perturbations.base import Perturbation
from controller.run.spec import RunSpec
from controller.sumo.demand import HUMAN_TYPE
from controller.sumo.sim import Sim

MAX_ATTEMPTS = 6  # placements; the last clears the whole sensing range around the refused vehicle


@dataclass(frozen=True)
class Slot:
    """Where a placed vehicle goes."""

    vid: str
    lane: Lane
    x_m: float
    speed_mps: float
    vtype: str = HUMAN_TYPE


@dataclass
class Placed:
    """What :func:`place_vehicles` did: the AV's start, and the lines for the event log."""

    start: VehicleState
    hostile: list[str] = field(default_factory=list)  # the perturbations' notes
    make_room: list[str] = field(default_factory=list)  # what was removed after a refusal


def place_vehicles(
    sim: Sim, sc: Scenario, spec: RunSpec, perturbations: Sequence[Perturbation], *, sumo_drives: bool
) -> Placed:
    """Insert FV, RV and AV (clearing room for them) and subscribe to them."""
    x_av = sc.av.start_x_m
    x_fv, x_rv = x_av + spec.distance_m, x_av - sc.av.rv_gap_m
    for lane, x, speed in (
        (Lane.MAIN, x_fv, sc.av.fv_speed_mps),
        (Lane.RAMP, x_rv, sc.av.rv_speed_mps),
        (Lane.RAMP, x_av, sc.av.start_speed_mps),
    ):
        sim.clear_zone(lane=lane, x_m=x, ahead_m=sc.run.clear_zone_m, behind_m=_behind_m(sc, speed))
    hostile = [line for p in perturbations for line in p.setup(sim, fv_x_m=x_fv)]
    fv_type = next((t for p in perturbations if (t := p.fv_type()) is not None), HUMAN_TYPE)
    fv = Slot(FV_ID, Lane.MAIN, x_fv, sc.av.fv_speed_mps, fv_type)
    rv = Slot(RV_ID, Lane.RAMP, x_rv, sc.av.rv_speed_mps)
    # slow leaders and fast followers (sloppy or dense traffic) would make SUMO refuse the FV/RV
    for slot in (fv, rv):
        sim.clear_unsafe(lane=slot.lane, x_m=slot.x_m, speed_mps=slot.speed_mps, vtype=slot.vtype)
    start = VehicleState(x_m=x_av, y_m=sim.road.ramp_lane_y_m, heading_rad=0.0, speed_mps=sc.av.start_speed_mps)
    placed = Placed(start, hostile)
    for attempt in range(1, MAX_ATTEMPTS + 1):
        missing = _insert(sim, fv, rv, start, sumo_drives=sumo_drives)
        if not missing:
            break
        refused = [s for s in (fv, rv) if s.vid in missing]
        if attempt == MAX_ATTEMPTS or not refused:
            raise SimulationError(
                f"SUMO could not insert {', '.join(missing)} at t={sim.time_s:.1f} s, "
                f"even after making room {attempt - 1} times"
            )
        t_s = sim.time_s
        sim.withdraw([AV_ID, FV_ID, RV_ID])  # placed again together, one step later
        removed = [vid for slot in refused for vid in make_room(sim, sc, slot, attempt)]
        placed.make_room.append(
            f"t={t_s:.1f} s: SUMO refused {', '.join(missing)}; removed {', '.join(removed) or 'nothing'}; "
            f"placing again (attempt {attempt + 1})"
        )
    sim.subscribe([FV_ID, RV_ID])  # results are available at once, no extra step
    for p in perturbations:
        p.start(sim)
    return placed


def _behind_m(sc: Scenario, speed_mps: float) -> float:
    """How far behind a placed vehicle room is cleared: SUMO refuses an insertion that cuts
    into a follower's safe gap, which grows with the speed."""
    return sc.run.clear_zone_m + speed_mps * sc.run.clear_headway_s


def _insert(sim: Sim, fv: Slot, rv: Slot, start: VehicleState, *, sumo_drives: bool) -> list[str]:
    """Add the three and step once; returns the ids SUMO did not put on the road."""
    for slot in (fv, rv):
        sim.add_vehicle(slot.vid, lane=slot.lane, x_m=slot.x_m, speed_mps=slot.speed_mps, vtype=slot.vtype)
    # The paper's RV follows the AV in the ramp lane; LC2013 would move it to the main
    # lane at once (the ramp ends), so it is held there until the AV has left the ramp.
    sim.hold_lane(RV_ID, True)
    sim.add_av(start, sumo_drives=sumo_drives)
    sim.step()
    sim.report_av_speed()
    present = sim.present()
    return [v for v in (AV_ID, FV_ID, RV_ID) if v not in present]


def make_room(sim: Sim, sc: Scenario, slot: Slot, attempt: int) -> list[str]:
    """Remove what may have kept SUMO from inserting ``slot``; returns the removed ids.

    Vehicles waiting to be inserted go first (SUMO inserts nothing else on their edge
    while they wait). Attempt ``k`` then clears ``k`` times the first clearing's stretch
    around the slot on its lane and on the other lane (a vehicle there may change lanes
    into it during the insertion step), then the leaders and followers left too close;
    the last attempt clears the sensing range.
    """
    if attempt >= MAX_ATTEMPTS - 1:
        ahead = behind = sc.run.sensing_range_m
    else:
        ahead, behind = attempt * sc.run.clear_zone_m, attempt * _behind_m(sc, slot.speed_mps)
    removed = sim.withdraw_waiting()
    for lane in (slot.lane, Lane.RAMP if slot.lane == Lane.MAIN else Lane.MAIN):
        removed += sim.clear_zone(lane=lane, x_m=slot.x_m, ahead_m=ahead, behind_m=behind)
    removed += sim.clear_unsafe(lane=slot.lane, x_m=slot.x_m, speed_mps=slot.speed_mps, vtype=slot.vtype)
    return removed
