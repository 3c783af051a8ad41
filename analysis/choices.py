"""The parameters behind the report's headline numbers that are choices, not the paper's.

:data:`CHOICES` names each one and the numbers it moves; :func:`choices_table` adds its
value in the sweep (the manifest's scenario, overrides included) and the reason written
next to it in the scenario file (its ``# ...`` comment), so the reason is kept in one place.
Values the scenario file marks "paper" are the paper's and are not listed.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from analysis.metrics import PET_WARN_S, TTC_CAP_S
from controller.baselines.compare import TIE_REL_TOL
from controller.baselines.start_states import DEFAULT_MAX_STATES
from controller.methods.sumo_continuous import SumoLCMethod


@dataclass(frozen=True)
class Choice:
    key: str  # a dotted scenario key, or a code constant (``where`` then says where)
    moves: str  # which reported numbers it moves
    where: str = ""  # for a code constant: its place; its value is ``value``
    value: Any = None
    why: str = ""  # for a code constant (a scenario key's reason is its comment in the file)


CHOICES = (
    Choice("decision.threshold_s", "decision time (all five statistics) and so the lane-change start, mean speed"),
    Choice("decision.gain_threshold_s", "whether the decision waits for a main lane no worse than the ramp"),
    Choice("decision.mandatory_distance_m", "forced merges near the ramp end: decision time of the late runs"),
    Choice("decision.gap_horizon_s", "the gap the AV takes (the rollouts' time lost), so its speed before the merge"),
    Choice("decision.gap_hysteresis_s", "how often the AV switches gaps: its speed profile before the merge"),
    Choice("decision.gap_margin_m", "how far inside the gap the AV aims: PET and TTC at the merge"),
    Choice("decision.approach", "the AV's speed before the lane change: decision time, mean speed, first plans"),
    Choice("planner.prediction", "which lane changes are judged safe against the followers: merges, PET, mean speed"),
    Choice("planner.follower.reaction_s", "the follower's predicted reaction: which gaps are accepted, PET"),
    Choice("planner.follower.max_decel_mps2", "how hard a follower is assumed to brake: which gaps are accepted"),
    Choice("idm.max_accel_mps2", "the AV's speed before the decision, so the decision time and the mean speed"),
    Choice("idm.time_headway_s", "following a ramp leader; the AV's approach to its gap: waiting time, mean speed"),
    Choice("idm.comfort_decel_mps2", "braking for a gap: mean speed and its spread"),
    Choice("idm.ramp_end_stop_margin_m", "where a blocked AV stops, so merge position and mean speed"),
    Choice("planner.v_comfort_mps", "the lane change's end speed, so the mean speed after the merge"),
    Choice("planner.v_end_band_mps", "the end speed of an AV slowed by traffic (and whether it can plan at all)"),
    Choice("planner.d_min_m", "the shortest lane change: peak curvature, lateral acceleration"),
    Choice("planner.d_max_m", "the longest lane change: merge position"),
    Choice("planner.t_min_s", "the shortest lane-change duration"),
    Choice("planner.t_max_s", "the longest lane-change duration"),
    Choice("planner.safety_gap_m", "which gaps the AV accepts: PET and TTC at the merge, waiting time"),
    Choice("planner.safety_time_gap_s", "which gaps the AV accepts: PET at the merge (about this plus 2 m / v)"),
    Choice("planner.w_risk", "how far from the FV/RV the chosen candidate stays"),
    Choice("road.speed_limit_mps", "the humans' speeds, so the gaps, V_vir and the SUMO methods' speeds"),
    Choice("av.fv_speed_mps", "the FV's speed: who is ahead when, TTC and PET to the FV"),
    Choice("av.rv_gap_m", "the RV's distance behind the AV: TTC and PET to the RV"),
    Choice("av.start_x_m", "the ramp length left: forced merges, merge position"),
    Choice("demand.arrivals", "the background gaps: the spread of every per-run number"),
    Choice("demand.speed_factor_dev", "the spread of the humans' speeds"),
    Choice("run.warmup_s", "how much background traffic is on the road at the start"),
    Choice("run.max_duration_s", "the mean speed of a run that stops (averaged up to the time-out)"),
    Choice("vehicle.max_accel_mps2", "feasible candidates and the APF's acceleration"),
    Choice("vehicle.max_lat_accel_mps2", "feasible candidates: the shortest lane change at speed"),
    Choice("apf.k_rep", "the APF baseline's caution: its merges, mean speed and TTC"),
    Choice("apf.sigma_x_m", "the APF baseline's longitudinal reach: its mean speed"),
    Choice(
        "sumo_lc lane-change duration [s]",
        "the sumo_lc method's lane-change duration, mean speed and TTC",
        where="controller/methods/sumo_continuous.py",
        value=SumoLCMethod.lane_change_duration_s,
        why="the proposed method's median lane change (3.3 s between the 0.1 m thresholds), at constant lateral speed",
    ),
    Choice(
        "PET threshold [s]",
        "the PET row of the headline table and the safety table's PET share",
        where="analysis/metrics.py",
        value=PET_WARN_S,
        why="a common threshold for a serious conflict; the paper reports no PET",
    ),
    Choice(
        "TTC cap [s]",
        "Figs 7-8 and the TTC table: inf and long TTCs are averaged as this",
        where="analysis/metrics.py",
        value=TTC_CAP_S,
        why="above it nothing is in conflict; a mean over inf is not defined",
    ),
    Choice(
        "curvature tie [relative]",
        "Fig. 5 and the curvature ranks: which differences count",
        where="controller/baselines/compare.py",
        value=TIE_REL_TOL,
        why="the ranks 2-4 at the paper's start differ by under 1.5 %: such differences are within modelling choices",
    ),
    Choice(
        "curvature start states [max]",
        "the curvature ranks: which lane changes are compared",
        where="controller/baselines/start_states.py",
        value=DEFAULT_MAX_STATES,
        why="the proposed method's lane-change starts in the sweep, spread over distances and seeds; else a fixed grid",
    ),
)

_LINE = re.compile(r'^\s*"?([A-Za-z0-9_.]+)"?\s*=\s*(.*?)\s+#\s*(.*)$')
_TABLE = re.compile(r"^\s*\[([A-Za-z0-9_.]+)\]")


def scenario_comments(path: Path) -> dict[str, str]:
    """``dotted key -> its trailing comment`` of a scenario TOML file ({} when unreadable)."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError:
        return {}
    table, out = "", {}
    for line in text.splitlines():
        if m := _TABLE.match(line):
            table = m.group(1)
            continue
        if m := _LINE.match(line):
            out[f"{table}.{m.group(1)}" if table else m.group(1)] = m.group(3).strip()
    return out


def _dotted(d: dict[str, Any], key: str) -> Any:
    for part in key.split("."):
        if not isinstance(d, dict) or part not in d:
            return None
        d = d[part]
    return d


def choices_table(manifest: dict[str, Any]) -> list[dict[str, str]]:
    """One row per :data:`CHOICES`: key, value in this sweep, what it moves, why."""
    scenario = manifest.get("scenario", {})
    path = manifest.get("scenario_file")
    comments = scenario_comments(Path(path)) if path else {}
    overridden = {o.split("=", 1)[0] for o in manifest.get("overrides", []) if "=" in o}
    rows = []
    for c in CHOICES:
        if c.where:
            value, why, key = c.value, c.why, f"{c.key} (`{c.where}`)"
        else:
            value, key = _dotted(scenario, c.key), f"`{c.key}`"
            why = comments.get(c.key, "") + (" (overridden in this sweep)" if c.key in overridden else "")
        shown = "n/a" if value is None else f"{value:g}" if isinstance(value, float) else str(value)
        rows.append({"key": key, "value": shown, "moves": c.moves, "why": why or "see docs/paper-mapping.md"})
    return rows
