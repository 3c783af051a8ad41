"""Baseline: SUMO drives the AV (Krauss, LC2013) with a lane change that takes time.

The `sumo` method's LC2013 moves the AV to the main lane within one 0.1 s step, a
lateral jump no car can make, which flatters its speed: it never occupies both lanes.
Here SUMO's simple continuous lane change (``--lanechange.duration``) moves the AV
sideways at a constant lateral speed over :attr:`lane_change_duration_s`, during which
LC2013 and Krauss keep it behind the leaders of both lanes. The option is global, so the
background humans' vehicle type overrides it with a one-step lateral speed and their
lane changes stay instantaneous (docs/sumo-notes.md has the measurement).
"""

from __future__ import annotations

from controller.methods.sumo_native import SumoMethod


class SumoLCMethod(SumoMethod):
    name = "sumo_lc"
    label = "SUMO LC2013, continuous"
    color = "#98df8a"
    # The proposed method's lane changes in the paper sweep take 3.3 s between the
    # planner.lateral_done_m thresholds (median); at a constant lateral speed 3.5 s
    # gives the same 3.3 s between them. A choice, not SUMO's (its default is 0: a jump).
    lane_change_duration_s = 3.5
