"""A run's safety figures for ``summary.json``: minimum TTCs, who caused each collision,
ramp-end stops and overruns (docs/safety.md)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from .config import Scenario
from .safety import Contact
from .sim import RAMP_LANE
STOP_SPEED_MPS = 0.1  # "stopped" below this, as the summary's stopped_on_ramp


def _min_finite(values: pd.Series) -> float:
    v = values.to_numpy(dtype=float)
    v = v[~np.isnan(v)]
    return float(v.min()) if v.size else math.inf


def ramp_overrun_m(sc: Scenario, steps: pd.DataFrame) -> float:
    """How far (m) any corner of the AV's body got past the ramp end while still on the
    ramp-lane side of the lane line; 0 when it never did (the merge was not forced)."""
    road, veh = sc.road, sc.vehicle
    x, y, h = (steps[c].to_numpy(dtype=float) for c in ("av_x_m", "av_y_m", "av_heading_rad"))
    c, s = np.cos(h), np.sin(h)
    line = 0.5 * (road.main_lane_y_m + road.ramp_lane_y_m)
    ramp_side = 1.0 if road.ramp_lane_y_m > line else -1.0
    worst = 0.0
    for back in (0.0, veh.length_m):  # front and rear corners
        for lat in (-0.5 * veh.width_m, 0.5 * veh.width_m):
            cx, cy = x - back * c - lat * s, y - back * s + lat * c
            past = cx[ramp_side * (cy - line) > 0] - road.ramp_length_m
            if past.size:
                worst = max(worst, float(past.max()))
    return worst


def safety_summary(sc: Scenario, steps: pd.DataFrame, *, contacts: Sequence[Contact],
                   sumo_collisions: Sequence[dict[str, Any]], av_id: str, event_kinds: Sequence[str],
                   fv_brake_s: float | None, rv_close_s: float | None) -> dict[str, Any]:
    """The summary keys of docs/safety.md.

    A partner counts once however many contacts. ``av_caused_collisions``: partners of a
    contact the AV caused (:class:`controller.safety.Contact`) or of a SUMO collision
    with the AV as collider.
    """
    av_caused = {c.other for c in contacts if c.av_at_fault}
    av_caused |= {c["victim"] for c in sumo_collisions if c["collider"] == av_id}
    others = {c.other for c in contacts if not c.av_at_fault} - av_caused
    others |= {c["collider"] for c in sumo_collisions if c["victim"] == av_id} - av_caused
    stopped = (steps["av_speed_mps"] < STOP_SPEED_MPS) & (steps["av_lane"] == RAMP_LANE)
    first_stop = np.flatnonzero(stopped.to_numpy())
    i_min = steps["ttc_min_s"].astype(float).idxmin() if steps["ttc_min_s"].notna().any() else None
    min_ttc = _min_finite(steps["ttc_min_s"])
    return {
        "min_ttc_rv_s": _min_finite(steps["ttc_rv_s"]),
        "min_ttc_s": min_ttc,
        "min_ttc_partner": str(steps.at[i_min, "ttc_min_id"]) if i_min is not None and math.isfinite(min_ttc) else "",
        "av_caused_collisions": len(av_caused),
        "other_caused_collisions": len(others),
        "contact_kinds": sorted({c.kind for c in contacts}),
        "sumo_av_collider": len({c["victim"] for c in sumo_collisions if c["collider"] == av_id}),  # partners
        "ramp_stop_x_m": float(steps["av_x_m"].iloc[first_stop[0]]) if first_stop.size else math.nan,
        "ramp_stop_room_m": (sc.road.ramp_length_m - float(steps["av_x_m"].iloc[first_stop[0]])
                             if first_stop.size else math.nan),
        "ramp_overrun_m": ramp_overrun_m(sc, steps),
        "commits": sum(k == "commit" for k in event_kinds),  # fallbacks that kept the path into the main lane
        "fv_brake_s": math.nan if fv_brake_s is None else fv_brake_s,
        "rv_close_s": math.nan if rv_close_s is None else rv_close_s,
    }
