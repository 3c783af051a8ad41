"""Baseline: SUMO drives the AV with its own car following (Krauss) and LC2013 lane change.

Same vehicle type otherwise; its maximum speed is the AV's desired speed. This is what a
SUMO user gets for free, so the comparison shows what the planner adds. LC2013 as
configured here changes lanes within one step (docs/sumo-notes.md); the continuous
variant is :mod:`controller.methods.sumo_continuous`.
"""

from __future__ import annotations

from controller.domain.state import Lane, Phase, Snapshot
from controller.methods.base import Method


class SumoMethod(Method):
    name = "sumo"
    label = "SUMO LC2013"
    color = "#2ca02c"
    sumo_drives = True
    # SUMO's continuous lane change for the AV (s, --lanechange.duration); None: one step
    lane_change_duration_s: float | None = None

    def act(self, snap: Snapshot) -> None:
        if self.phase == Phase.RAMP and snap.av_lane == Lane.MAIN:
            self.phase = Phase.MAIN
            self.log(snap.t_rel_s, "merge", f"x={snap.av.x_m:.2f}")
        return None
