"""Hostile traffic of the stress scenarios (``[hostile]``), applied through :class:`Sim`.

The loop calls :meth:`HostileTraffic.setup` once while it places the FV and RV, and
:meth:`HostileTraffic.update` every step with the fresh snapshot; each behaviour
returns lines for the run's event log.
"""

from __future__ import annotations

import math

from .config import Scenario
from .demand import HUMAN_TYPE
from .sim import MAIN_LANE, Sim
from .state import Snapshot

PLATOON_PREFIX = "platoon."
PLATOON_COLOR = (150, 150, 150, 255)
PLATOON_TYPE = "platoon"  # a human with a short headway, so SUMO inserts it at the platoon's gap
PLATOON_TAU_S = 0.3


class HostileTraffic:
    def __init__(self, sc: Scenario, *, fv_id: str, rv_id: str) -> None:
        self.sc, self.cfg = sc, sc.hostile
        self.fv_id, self.rv_id = fv_id, rv_id
        self.fv_brake_s: float | None = None  # t_rel_s when it fired
        self.rv_close_s: float | None = None
        self._platoon: list[str] = []  # in order of entry; the last one is nearest the lane start
        self._spacing_m = sc.vehicle.length_m + self.cfg.main_platoon_gap_m

    @property
    def fv_type(self) -> str:
        """The FV's vehicle type: a platoon member's when the main lane is a platoon."""
        return PLATOON_TYPE if self.cfg.main_platoon else HUMAN_TYPE

    def lane_change_started(self, snap: Snapshot) -> bool:
        """The summary's ``lane_change_start_s`` criterion, so both name the same step."""
        return abs(snap.av.y_m - self.sc.road.ramp_lane_y_m) > self.sc.planner.lateral_done_m

    # -- main-lane platoon ---------------------------------------------------------------
    def setup(self, sim: Sim, *, fv_x_m: float) -> list[str]:
        """Before the FV is added: replace the main lane's traffic by a platoon through the
        FV's slot (the FV then holds the platoon's speed, see :meth:`start`)."""
        if not self.cfg.main_platoon:
            return []
        road, length = self.sc.road, self.sc.vehicle.length_m
        removed = sim.clear_zone(lane=MAIN_LANE, x_m=0.0, ahead_m=road.main_length_m, behind_m=0.0)
        sim.copy_vtype(HUMAN_TYPE, PLATOON_TYPE, tau_s=PLATOON_TAU_S)
        # vehicles are added on the two-lane edge, which ends with the ramp
        k_min = math.ceil((length - fv_x_m) / self._spacing_m)
        k_max = math.floor((road.ramp_length_m - fv_x_m) / self._spacing_m)
        for k in range(k_max, k_min - 1, -1):  # front to back
            if k != 0:
                self._add(sim, fv_x_m + k * self._spacing_m)
        return [f"main lane: {len(removed)} vehicles replaced by a platoon of {len(self._platoon) + 1} "
                f"(gap {self.cfg.main_platoon_gap_m:g} m at {self.cfg.main_platoon_speed_mps:g} m/s)"]

    def start(self, sim: Sim) -> None:
        """Once the FV is on the road."""
        if self.cfg.main_platoon:
            for vid in (*self._platoon, self.fv_id):
                sim.hold_lane(vid, True)
                sim.hold_speed(vid, self.cfg.main_platoon_speed_mps)

    def _add(self, sim: Sim, x_m: float) -> str:
        vid = f"{PLATOON_PREFIX}{len(self._platoon)}"
        sim.add_vehicle(vid, lane=MAIN_LANE, x_m=x_m, speed_mps=self.cfg.main_platoon_speed_mps, vtype=PLATOON_TYPE,
                        color=PLATOON_COLOR)
        self._platoon.append(vid)
        return vid

    def _feed(self, sim: Sim, t_rel_s: float) -> None:
        """A new platoon vehicle at the lane start once the last one has moved a spacing on."""
        if t_rel_s >= self.cfg.main_platoon_feed_s or not self._platoon:
            return
        x_last = sim.front_x(self._platoon[-1])
        x_new = None if x_last is None else x_last - self._spacing_m
        if x_new is not None and x_new >= self.sc.vehicle.length_m:
            vid = self._add(sim, x_new)
            sim.hold_lane(vid, True)
            sim.hold_speed(vid, self.cfg.main_platoon_speed_mps)

    # -- every step ------------------------------------------------------------------------
    def update(self, sim: Sim, snap: Snapshot) -> list[str]:
        h, fired = self.cfg, []
        if h.main_platoon:
            self._feed(sim, snap.t_rel_s)
        changing = self.lane_change_started(snap)
        if h.fv_brake_at_lane_change and self.fv_brake_s is None and changing and snap.fv is not None:
            sim.brake(self.fv_id, decel_mps2=h.fv_brake_decel_mps2, to_speed_mps=h.fv_brake_to_speed_mps)
            self.fv_brake_s = snap.t_rel_s
            fired.append(f"fv brakes at {h.fv_brake_decel_mps2:g} m/s^2 from {snap.fv.state.speed_mps:.1f} "
                         f"to {h.fv_brake_to_speed_mps:g} m/s")
        rv_go = changing or h.rv_trigger == "start"
        if h.rv_close_gap and self.rv_close_s is None and rv_go and snap.rv is not None:
            sim.push(self.rv_id, accel_mps2=h.rv_accel_mps2, speed_mps=h.rv_target_speed_mps, headway_s=h.rv_headway_s)
            self.rv_close_s = snap.t_rel_s
            fired.append(f"rv closes at {h.rv_accel_mps2:g} m/s^2 toward {h.rv_target_speed_mps:g} m/s, "
                         f"headway {h.rv_headway_s:g} s "
                         f"({snap.av.x_m - snap.rv.state.x_m:.1f} m behind the AV)")
        return fired
