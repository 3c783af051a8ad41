"""Baseline: SUMO drives the AV with its own car following (Krauss) and LC2013 lane change.

Same vehicle type otherwise; its maximum speed is the AV's desired speed. This is what a
SUMO user gets for free, so the comparison shows what the planner adds.
"""

from __future__ import annotations

from ..state import Snapshot
from .base import Method


class SumoMethod(Method):
    name = "sumo"
    sumo_drives = True

    def act(self, snap: Snapshot) -> None:
        if self.phase == "ramp" and snap.av_lane == 1:
            self.phase = "main"
            self.log(snap.t_rel_s, "merge", f"x={snap.av.x_m:.2f}")
        return None
