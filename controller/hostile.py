"""Hostile FV/RV behaviour of the stress scenarios (``[hostile]``), applied through :class:`Sim`.

The loop calls :meth:`HostileTraffic.update` once per step with the fresh snapshot;
each behaviour fires once and returns a line for the run's event log.
"""

from __future__ import annotations

from .config import Scenario
from .sim import Sim
from .state import Snapshot


class HostileTraffic:
    def __init__(self, sc: Scenario, *, fv_id: str, rv_id: str) -> None:
        self.cfg = sc.hostile
        self.fv_id, self.rv_id = fv_id, rv_id
        self.ramp_y_m = sc.road.ramp_lane_y_m
        self.lateral_done_m = sc.planner.lateral_done_m
        self.fv_brake_s: float | None = None  # t_rel_s when it fired
        self.rv_close_s: float | None = None

    def lane_change_started(self, snap: Snapshot) -> bool:
        """The summary's ``lane_change_start_s`` criterion, so both name the same step."""
        return abs(snap.av.y_m - self.ramp_y_m) > self.lateral_done_m

    def update(self, sim: Sim, snap: Snapshot) -> list[str]:
        h, fired = self.cfg, []
        changing = self.lane_change_started(snap)
        if h.fv_brake_at_lane_change and self.fv_brake_s is None and changing and snap.fv is not None:
            sim.brake(self.fv_id, decel_mps2=h.fv_brake_decel_mps2, to_speed_mps=h.fv_brake_to_speed_mps)
            self.fv_brake_s = snap.t_rel_s
            fired.append(f"fv brakes at {h.fv_brake_decel_mps2:g} m/s^2 from {snap.fv.state.speed_mps:.1f} "
                         f"to {h.fv_brake_to_speed_mps:g} m/s")
        rv_go = changing or h.rv_trigger == "start"
        if h.rv_close_gap and self.rv_close_s is None and rv_go and snap.rv is not None:
            sim.push(self.rv_id, accel_mps2=h.rv_accel_mps2, speed_mps=h.rv_target_speed_mps)
            self.rv_close_s = snap.t_rel_s
            fired.append(f"rv closes at {h.rv_accel_mps2:g} m/s^2 toward {h.rv_target_speed_mps:g} m/s "
                         f"({snap.av.x_m - snap.rv.state.x_m:.1f} m behind the AV)")
        return fired
