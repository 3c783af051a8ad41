"""The RV accelerates toward the AV and tailgates (``hostile.rv_*``), closing the
ramp-lane gap an abort would return to."""

from __future__ import annotations

from controller.config import Scenario
from controller.domain.ids import RV_ID
from controller.domain.state import Snapshot
from controller.run.perturbations.base import OneShot
from controller.run.perturbations.fv_brake import lane_change_started
from controller.sumo.sim import Sim


class RvClose(OneShot):
    summary_key = "rv_close_s"

    @classmethod
    def enabled(cls, sc: Scenario) -> bool:
        return sc.hostile.rv_close_gap

    def fire(self, sim: Sim, snap: Snapshot) -> str | None:
        h = self.sc.hostile
        if snap.rv is None or not (h.rv_trigger == "start" or lane_change_started(self.sc, self.road, snap)):
            return None
        sim.push(RV_ID, accel_mps2=h.rv_accel_mps2, speed_mps=h.rv_target_speed_mps, headway_s=h.rv_headway_s)
        return (
            f"rv closes at {h.rv_accel_mps2:g} m/s^2 toward {h.rv_target_speed_mps:g} m/s, "
            f"headway {h.rv_headway_s:g} s ({snap.av.x_m - snap.rv.state.x_m:.1f} m behind the AV)"
        )
