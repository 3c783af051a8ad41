"""A disturbance of the AV itself (``disturbance.*``): a lateral push, a speed error, or lost
actuation, once, at the lane-change start or at a chosen time.

It acts on the executed motion (controller/run/vehicle.py), not on what the method is told:
the method finds the AV off its plan in the next snapshot and has to recover from there.
"""

from __future__ import annotations

from controller.config import Scenario
from controller.domain.road import RoadGeometry
from controller.domain.state import Snapshot
from controller.run.perturbations.base import OneShot
from controller.run.perturbations.fv_brake import lane_change_started
from controller.run.vehicle import NO_DISTURBANCE, Disturbance
from controller.sumo.sim import Sim


class AvDisturbance(OneShot):
    summary_key = "disturbance_s"

    def __init__(self, sc: Scenario, road: RoadGeometry) -> None:
        super().__init__(sc, road)
        self._steps_left = 0  # steps the disturbance still acts on (a dropout may last several)

    @classmethod
    def enabled(cls, sc: Scenario) -> bool:
        return sc.disturbance.kind != "none"

    def fire(self, sim: Sim, snap: Snapshot) -> str | None:
        d = self.sc.disturbance
        due = (
            lane_change_started(self.sc, self.road, snap)
            if d.trigger == "lane_change"
            else snap.t_rel_s >= d.at_s - 1e-9
        )
        if not due:
            return None
        self._steps_left = d.dropout_steps if d.kind == "dropout" else 1
        what = {
            "lateral_push": f"pushed {d.lateral_push_m:+g} m sideways",
            "speed_error": f"speed off by {d.speed_error_mps:+g} m/s",
            "dropout": f"actuation lost for {d.dropout_steps} step(s)",
        }[d.kind]
        return f"av {what} at x={snap.av.x_m:.2f} m"

    def disturbance(self, snap: Snapshot) -> Disturbance:
        if self._steps_left <= 0:
            return NO_DISTURBANCE
        self._steps_left -= 1
        d = self.sc.disturbance
        if d.kind == "lateral_push":
            return Disturbance(lateral_push_m=d.lateral_push_m)
        if d.kind == "speed_error":
            return Disturbance(speed_error_mps=d.speed_error_mps)
        return Disturbance(dropout=True)
