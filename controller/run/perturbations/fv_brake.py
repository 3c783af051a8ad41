"""The FV brakes hard at the step the AV's lane change starts (``hostile.fv_brake_*``)."""

from __future__ import annotations

from controller.config import Scenario
from controller.domain.ids import FV_ID
from controller.domain.road import RoadGeometry
from controller.domain.state import Snapshot
from controller.run.perturbations.base import OneShot
from controller.sumo.sim import Sim


def lane_change_started(sc: Scenario, road: RoadGeometry, snap: Snapshot) -> bool:
    """The summary's ``lane_change_start_s`` criterion, so both name the same step."""
    return abs(snap.av.y_m - road.ramp_lane_y_m) > sc.planner.lateral_done_m


class FvBrake(OneShot):
    summary_key = "fv_brake_s"

    @classmethod
    def enabled(cls, sc: Scenario) -> bool:
        return sc.hostile.fv_brake_at_lane_change

    def fire(self, sim: Sim, snap: Snapshot) -> str | None:
        h = self.sc.hostile
        if snap.fv is None or not lane_change_started(self.sc, self.road, snap):
            return None
        sim.brake(FV_ID, decel_mps2=h.fv_brake_decel_mps2, to_speed_mps=h.fv_brake_to_speed_mps)
        return (
            f"fv brakes at {h.fv_brake_decel_mps2:g} m/s^2 from {snap.fv.state.speed_mps:.1f} "
            f"to {h.fv_brake_to_speed_mps:g} m/s"
        )
