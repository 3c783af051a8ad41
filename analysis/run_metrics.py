"""What the paper does not report, per run and per method: merge position, surrogate
safety (2-D TTC, SSM's TTC/PET/DRAC), the traffic behind the AV, and comfort."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from analysis.load import SweepData
from analysis.metrics import PET_WARN_S, TTC_SAFE_S, comfort_metrics, merge_pet, ssm_metrics
from analysis.traffic import HARD_BRAKE_MPS2, follower_metrics, followers

LANE_CHANGE_TTC = (  # runs.parquet: null = inf (no collision course) where the lane change started
    "ttc_at_lane_change_start_s",
    "min_ttc_lane_change_s",
    "min_ttc_main_ahead_lane_change_s",
    "min_ttc_main_behind_lane_change_s",
)
RUN_COLUMNS = (
    "run_id",
    "method",
    "distance_m",
    "seed",
    "merged",
    "merge_x_m",
    "decision_time_s",
    "lane_change_start_s",
    "lane_change_duration_s",
    "min_ttc_fv_s",
    *LANE_CHANGE_TTC,
    "collisions",
    "stopped_on_ramp",
    "mean_speed_mps",
)


DISTRIBUTIONS = (  # run_metrics column, axis label
    ("mean_speed_mps", "mean AV speed [m/s]"),
    ("decision_time_s", "decision time [s]"),
    ("lane_change_start_s", "lane-change start [s]"),
    ("lane_change_duration_s", "lane-change duration [s]"),
    ("pet_s", "PET at the merge [s]"),
)


def run_metrics(data: SweepData) -> pd.DataFrame:
    """One row per complete run: :data:`RUN_COLUMNS` (null min TTC -> inf), then the SSM,
    follower and comfort metrics of :mod:`analysis.metrics` and :mod:`analysis.traffic`."""
    ok = data.ok_runs
    base = ok[[c for c in RUN_COLUMNS if c in ok]].copy()
    base["min_ttc_fv_s"] = base["min_ttc_fv_s"].astype(float).fillna(math.inf)
    started = np.isfinite(base["lane_change_start_s"].astype(float))
    for c in LANE_CHANGE_TTC:
        v = base[c].astype(float) if c in base else pd.Series(math.nan, index=base.index)
        base[c] = v.where(~started, v.fillna(math.inf))  # NaN: no lane change; inf: no collision course
    ttc = base["min_ttc_lane_change_s"]
    base["ttc_lane_change_below_safe"] = (ttc < TTC_SAFE_S).astype(float).where(started)
    base["ttc_lane_change_never"] = np.isinf(ttc).astype(float).where(started)
    step = data.layout.step_s
    road_end_x_m = data.layout.road.main_length_m if len(ok) else math.inf  # no run, no steps, and maybe no net
    pet = (
        merge_pet(
            data.fcd,
            main_lane_y_m=data.layout.road.main_lane_y_m,
            ramp_lane_y_m=data.layout.road.ramp_lane_y_m,
            vehicle_length_m=data.layout.vehicle_length_m,
        )
        if len(ok)
        else pd.DataFrame(columns=["run_id", "pet_s"])
    )
    pet["pet_below_warn"] = (pet["pet_s"].astype(float) < PET_WARN_S).astype(float).where(pet["pet_s"].notna())
    parts = [
        pet,
        ssm_metrics(data.ssm, ok["run_id"]),
        follower_metrics(followers(data.fcd, step_s=step), data.tripinfo, ok["run_id"]),
        comfort_metrics(data.steps, step_s=step, road_end_x_m=road_end_x_m).drop(columns="method"),
    ]
    for part in parts:
        base = base.merge(part, on="run_id", how="left")
    return base.reset_index(drop=True)


@dataclass(frozen=True)
class MethodMetric:
    """One column of the per-method tables: how runs' values become one number."""

    group: str  # report sub-table
    label: str
    unit: str
    column: str
    agg: Callable[[pd.Series], float]
    digits: int = 2


def _finite(s: pd.Series) -> np.ndarray:
    v = s.astype(float).to_numpy()
    return v[np.isfinite(v)]


def _mean(s: pd.Series) -> float:
    v = _finite(s)
    return float(v.mean()) if v.size else math.nan


def _std(s: pd.Series) -> float:
    v = _finite(s)
    return float(v.std(ddof=1)) if v.size > 1 else math.nan


def _present(s: pd.Series) -> np.ndarray:
    return s.astype(float).dropna().to_numpy()  # inf kept: "never on a collision course" is a value


def _median(s: pd.Series) -> float:
    v = _present(s)
    return float(np.median(v)) if v.size else math.nan


def _min(s: pd.Series) -> float:
    v = _present(s)
    return float(v.min()) if v.size else math.nan


def _max(s: pd.Series) -> float:
    v = _finite(s)
    return float(v.max()) if v.size else math.nan


def _share_pct(s: pd.Series) -> float:
    return float(s.astype(float).gt(0).mean() * 100.0) if len(s) else math.nan


def _share_of_defined_pct(s: pd.Series) -> float:
    """Share (%) of the runs where the 0/1 value is defined (NaN: not applicable)."""
    v = s.astype(float).dropna()
    return float(v.mean() * 100.0) if len(v) else math.nan


def _count(s: pd.Series) -> float:
    return float(len(s))


def _share(group: str, label: str, column: str, agg: Callable[[pd.Series], float] = _share_pct) -> MethodMetric:
    """A row in whole per cent: of the runs, or with :func:`_share_of_defined_pct` of those it applies to."""
    return MethodMetric(group, label, "%", column, agg, 0)


METHOD_METRICS = (
    MethodMetric("Merge", "complete runs", "", "run_id", _count, 0),
    _share("Merge", "merged", "merged"),
    _share("Merge", "stopped on the ramp", "stopped_on_ramp"),
    MethodMetric("Merge", "merge position x, mean", "m", "merge_x_m", _mean, 1),
    MethodMetric("Merge", "merge position x, std", "m", "merge_x_m", _std, 1),
    MethodMetric("Merge", "lane-change start, mean", "s", "lane_change_start_s", _mean),
    MethodMetric("Merge", "lane-change duration, mean", "s", "lane_change_duration_s", _mean),
    _share("Safety", "runs with a collision", "collisions"),
    MethodMetric("Safety", "2-D TTC to the FV, smallest", "s", "min_ttc_fv_s", _min),
    MethodMetric("Safety", "2-D TTC to the FV, median of run minima", "s", "min_ttc_fv_s", _median),
    MethodMetric(
        "Safety", "2-D TTC to any neighbour at the lane-change start, smallest", "s", "ttc_at_lane_change_start_s", _min
    ),
    MethodMetric(
        "Safety", "2-D TTC to any neighbour over the lane change, smallest", "s", "min_ttc_lane_change_s", _min
    ),
    MethodMetric("Safety", "... median of run minima", "s", "min_ttc_lane_change_s", _median),
    MethodMetric("Safety", "... to the main lane ahead, smallest", "s", "min_ttc_main_ahead_lane_change_s", _min),
    MethodMetric("Safety", "... to the main lane behind, smallest", "s", "min_ttc_main_behind_lane_change_s", _min),
    _share(
        "Safety", f"lane changes with a TTC below {TTC_SAFE_S:g} s", "ttc_lane_change_below_safe", _share_of_defined_pct
    ),
    _share(
        "Safety",
        "lane changes never on a collision course (TTC inf throughout)",
        "ttc_lane_change_never",
        _share_of_defined_pct,
    ),
    MethodMetric("Safety", "PET at the merge, smallest", "s", "pet_s", _min),
    MethodMetric("Safety", "PET at the merge, median", "s", "pet_s", _median),
    MethodMetric("Safety", "... to the main-lane leader, median", "s", "pet_lead_s", _median),
    MethodMetric("Safety", "... to the main-lane follower, median", "s", "pet_follow_s", _median),
    _share("Safety", f"merges with a PET below {PET_WARN_S:g} s", "pet_below_warn", _share_of_defined_pct),
    _share("Safety", "runs with an SSM conflict", "ssm_conflicts"),
    MethodMetric("Safety", "SSM TTC, smallest", "s", "ssm_min_ttc_s", _min),
    MethodMetric("Safety", "SSM PET, smallest", "s", "ssm_min_pet_s", _min),
    MethodMetric("Safety", "SSM DRAC, largest", "m/s^2", "ssm_max_drac_mps2", _max),
    MethodMetric("Traffic behind the AV", "followers per run", "", "followers", _mean, 1),
    MethodMetric("Traffic behind the AV", "time lost per run, mean", "s", "followers_time_lost_s", _mean),
    MethodMetric("Traffic behind the AV", "time lost per run, max", "s", "followers_time_lost_s", _max),
    MethodMetric("Traffic behind the AV", "SUMO timeLoss per arrived follower", "s", "follower_mean_timeloss_s", _mean),
    MethodMetric("Traffic behind the AV", "hardest follower braking", "m/s^2", "followers_min_accel_mps2", _min),
    _share(
        "Traffic behind the AV",
        f"runs with a follower braking below {HARD_BRAKE_MPS2:g} m/s^2",
        "followers_hard_braking",
    ),
    MethodMetric("Comfort", "peak |jerk|, median", "m/s^3", "peak_jerk_mps3", _median, 1),
    MethodMetric("Comfort", "peak |jerk|, max", "m/s^3", "peak_jerk_mps3", _max, 1),
    MethodMetric("Comfort", "peak |lateral accel|, median", "m/s^2", "peak_lat_accel_mps2", _median),
    MethodMetric("Comfort", "peak |lateral accel|, max", "m/s^2", "peak_lat_accel_mps2", _max),
)


def method_summary(per_run: pd.DataFrame, methods: list[str]) -> pd.DataFrame:
    """Rows: :data:`METHOD_METRICS` (index ``group``, ``label``, ``unit``); columns: methods."""
    out = {}
    for method in methods:
        r = per_run[per_run["method"] == method]
        out[method] = [m.agg(r[m.column]) if m.column in r else math.nan for m in METHOD_METRICS]
    index = pd.MultiIndex.from_tuples(
        [(m.group, m.label, m.unit) for m in METHOD_METRICS], names=["group", "label", "unit"]
    )
    return pd.DataFrame(out, index=index)
