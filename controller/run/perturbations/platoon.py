"""The main lane becomes one platoon with no usable gap, the FV in it (``hostile.main_platoon*``)."""

from __future__ import annotations

import math

from controller.config import Scenario
from controller.domain.ids import FV_ID
from controller.domain.road import RoadGeometry
from controller.domain.state import Lane, Snapshot
from controller.run.perturbations.base import Perturbation
from controller.sumo.demand import HUMAN_TYPE
from controller.sumo.sim import Sim

PLATOON_PREFIX = "platoon."
PLATOON_COLOR = (150, 150, 150, 255)
PLATOON_TYPE = "platoon"  # a human with a short headway, so SUMO inserts it at the platoon's gap
PLATOON_TAU_S = 0.3


class MainPlatoon(Perturbation):
    def __init__(self, sc: Scenario, road: RoadGeometry) -> None:
        super().__init__(sc, road)
        self.cfg = sc.hostile
        self._members: list[str] = []  # in order of entry; the last one is nearest the lane start
        self._added = 0  # vehicles ever added (their ids), members or not
        self._spacing_m = sc.vehicle.length_m + self.cfg.main_platoon_gap_m

    @classmethod
    def enabled(cls, sc: Scenario) -> bool:
        return sc.hostile.main_platoon

    def fv_type(self) -> str:
        return PLATOON_TYPE  # the FV is a platoon member

    def setup(self, sim: Sim, *, fv_x_m: float) -> list[str]:
        """Replace the main lane's traffic by a platoon through the FV's slot (the FV then
        holds the platoon's speed, see :meth:`start`)."""
        road, length = self.road, self.sc.vehicle.length_m
        removed = sim.clear_zone(lane=Lane.MAIN, x_m=0.0, ahead_m=road.main_length_m, behind_m=0.0)
        sim.copy_vtype(HUMAN_TYPE, PLATOON_TYPE, tau_s=PLATOON_TAU_S)
        # vehicles are added on the two-lane edge, which ends with the ramp
        k_min = math.ceil((length - fv_x_m) / self._spacing_m)
        k_max = math.floor((road.ramp_length_m - fv_x_m) / self._spacing_m)
        for k in range(k_max, k_min - 1, -1):  # front to back
            if k != 0:
                self._add(sim, fv_x_m + k * self._spacing_m)
        return [
            f"main lane: {len(removed)} vehicles replaced by a platoon of {len(self._members) + 1} "
            f"(gap {self.cfg.main_platoon_gap_m:g} m at {self.cfg.main_platoon_speed_mps:g} m/s)"
        ]

    def start(self, sim: Sim) -> None:
        present = sim.present()
        self._members = [m for m in self._members if m in present]  # room may have been made for the FV
        for vid in (*self._members, FV_ID):
            self._hold(sim, vid)

    def update(self, sim: Sim, snap: Snapshot) -> list[str]:
        """A new platoon vehicle at the lane start once the last one has moved a spacing on."""
        if snap.t_rel_s >= self.cfg.main_platoon_feed_s or not self._members:
            return []
        x_last = sim.front_x(self._members[-1])
        x_new = None if x_last is None else x_last - self._spacing_m
        if x_new is not None and x_new >= self.sc.vehicle.length_m:
            self._hold(sim, self._add(sim, x_new))
        return []

    def _hold(self, sim: Sim, vid: str) -> None:
        sim.hold_lane(vid, True)
        sim.hold_speed(vid, self.cfg.main_platoon_speed_mps)

    def _add(self, sim: Sim, x_m: float) -> str:
        vid = f"{PLATOON_PREFIX}{self._added}"
        self._added += 1
        sim.add_vehicle(
            vid,
            lane=Lane.MAIN,
            x_m=x_m,
            speed_mps=self.cfg.main_platoon_speed_mps,
            vtype=PLATOON_TYPE,
            color=PLATOON_COLOR,
        )
        self._members.append(vid)
        return vid
