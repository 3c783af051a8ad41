"""Metrics of a sweep that the figures and the report share.

Conventions (also stated in the report):

- Only complete runs (``status == "ok"``) count; runs that did not merge are kept (a run
  that stopped on the ramp is a result, not an outlier). NaN means "not reached".
- Standard deviations across runs use ddof=1, as MATLAB's ``std`` (the paper's tool).
- TTC is the project's 2-D TTC (``controller.domain.footprint.ttc_2d``): the first time at which the
  AV's and the FV's footprints overlap at constant velocity vectors, ``inf`` when their
  courses never meet. ``summary.json`` stores ``inf`` as null, so in ``runs.parquet`` a
  null TTC where the lane change did start means "no collision course" (or no FV sensed).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np
import pandas as pd

TTC_CAP_S = 10.0  # TTC above this (and inf) is plotted and averaged as this: no conflict
TTC_SAFE_S = 3.0  # the paper's warning threshold (its ref. [das2019defining])
LATERAL_JUMP_M = 1.0  # a lateral move this large in one step is a jump (SUMO's instant lane change)


@dataclass(frozen=True)
class Stats:
    """Summary of finite values; NaN fields when there are none."""

    n: int
    mean: float
    median: float
    std: float
    min: float
    max: float

    @classmethod
    def of(cls, values: pd.Series | np.ndarray | list[float]) -> Stats:
        v = np.asarray(values, dtype=float)
        v = v[np.isfinite(v)]
        if not v.size:
            return cls(0, math.nan, math.nan, math.nan, math.nan, math.nan)
        std = float(np.std(v, ddof=1)) if v.size > 1 else math.nan
        return cls(int(v.size), float(v.mean()), float(np.median(v)), std, float(v.min()), float(v.max()))

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def ok_runs(runs: pd.DataFrame, method: str | None = None) -> pd.DataFrame:
    sel = runs[runs["status"] == "ok"]
    return sel if method is None else sel[sel["method"] == method]


def decision_times_s(runs: pd.DataFrame, method: str = "proposed") -> pd.Series:
    """Lane-change decision time (unsatisfaction trigger) of each complete run that decided."""
    t = ok_runs(runs, method)["decision_time_s"].astype(float)
    return t[np.isfinite(t)]


def mean_speeds_mps(runs: pd.DataFrame, method: str) -> pd.Series:
    """Each run's mean AV speed over the whole run (the quantity of the paper's Fig. 9)."""
    return ok_runs(runs, method)["mean_speed_mps"].astype(float)


def ttc_at_lane_change_start_s(runs: pd.DataFrame, method: str) -> pd.Series:
    """TTC to the FV when the lane change started, for runs whose lane change started;
    null (no collision course) becomes inf."""
    r = ok_runs(runs, method)
    r = r[np.isfinite(r["lane_change_start_s"].astype(float))]
    return r["ttc_fv_at_lane_change_start_s"].astype(float).fillna(math.inf)


def collision_runs(runs: pd.DataFrame, method: str) -> int:
    """Complete runs with at least one collision (SUMO's or the project's overlap check)."""
    return int((ok_runs(runs, method)["collisions"].astype(float).fillna(0) > 0).sum())


# -- time series across trials (Figs 7-8) ------------------------------------------------
def ttc_profile(
    steps: pd.DataFrame,
    runs: pd.DataFrame,
    *,
    align: Literal["start", "lane_change"],
    step_s: float,
    cap_s: float = TTC_CAP_S,
) -> pd.DataFrame:
    """Mean and std of the TTC to the FV across runs, per method and time.

    ``align="start"``: time since the AV started; ``"lane_change"``: time since the run's
    lane-change start (runs without one are left out). TTC is capped at ``cap_s`` (inf
    included); steps without an FV (NaN) are left out. Columns: method, t_s, ttc_mean_s,
    ttc_std_s, n_runs.
    """
    cols = ["method", "t_s", "ttc_mean_s", "ttc_std_s", "n_runs"]
    if steps.empty:
        return pd.DataFrame(columns=cols)
    s = steps[["run_id", "method", "t_rel_s", "ttc_fv_s"]].dropna(subset=["ttc_fv_s"])
    if align == "lane_change":
        lc = ok_runs(runs).set_index("run_id")["lane_change_start_s"].astype(float)
        s = s.assign(t_rel_s=s["t_rel_s"] - s["run_id"].map(lc)).dropna(subset=["t_rel_s"])
    # integer step index: float times of different runs then group exactly
    s = s.assign(k=np.rint(s["t_rel_s"] / step_s).astype(int), ttc=np.minimum(s["ttc_fv_s"], cap_s))
    g = s.groupby(["method", "k"])["ttc"]
    out = pd.DataFrame({"ttc_mean_s": g.mean(), "ttc_std_s": g.std(ddof=1), "n_runs": g.size()}).reset_index()
    out["t_s"] = np.round(out.pop("k") * step_s, 9)  # 0.3, not 0.30000000000000004
    return out[cols]


# -- per-run comfort from steps.parquet ---------------------------------------------------
ROAD_END_MARGIN_M = 1.0  # the loop stops the run this close to the road end (controller.run.loop)


MIN_CHORD_M = 1e-3  # the driven path's curvature is left out where the AV moved less than this in a step


def _driven_lateral_accel(x: np.ndarray, y: np.ndarray, step_s: float) -> np.ndarray:
    """|v^2 kappa| at the interior samples of a driven path sampled every ``step_s``: kappa is
    the curvature of the circle through three consecutive positions (Menger curvature,
    4 area / product of the sides), v the mean speed over the two chords; NaN where the AV
    (nearly) stood."""
    ax, ay = x[1:-1] - x[:-2], y[1:-1] - y[:-2]
    bx, by = x[2:] - x[1:-1], y[2:] - y[1:-1]
    a, b = np.hypot(ax, ay), np.hypot(bx, by)
    c = np.hypot(x[2:] - x[:-2], y[2:] - y[:-2])
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = 2.0 * np.abs(ax * by - ay * bx) / (a * b * c)
    v = 0.5 * (a + b) / step_s
    return np.where((a > MIN_CHORD_M) & (b > MIN_CHORD_M), v * v * kappa, np.nan)


def comfort_metrics(steps: pd.DataFrame, *, step_s: float, road_end_x_m: float = math.inf) -> pd.DataFrame:
    """Per run: peak |longitudinal jerk| (d a / dt of the AV's acceleration) and peak
    |lateral acceleration| ``v^2 kappa`` of the driven path (the AV's recorded positions:
    the curvature of the circle through each three consecutive ones, the speed over their
    chords; what the vehicle did, not what a plan said). The lateral acceleration is not
    d^2y/dt^2 in the road frame: that mixes in the tangential acceleration times sin(heading)
    and is off at the headings of a slow lane change.

    The step that reaches the road end (within :data:`ROAD_END_MARGIN_M` of
    ``road_end_x_m``) is left out: SUMO emergency-stops the AV at the end of its route
    there, so its speed and acceleration are SUMO's, not the method's (up to ~140 m/s^2).

    Lateral values are NaN for runs whose AV moved laterally by more than
    :data:`LATERAL_JUMP_M` in one step: SUMO's own lane change (method ``sumo``) moves the
    car to the next lane in a single step, so its lateral acceleration is not a manoeuvre's.
    """
    columns = ["run_id", "method", "peak_jerk_mps3", "peak_lat_accel_mps2", "lateral_jump"]
    if steps.empty:
        return pd.DataFrame(columns=columns)
    rows = []
    steps = steps[steps["av_x_m"] < road_end_x_m - ROAD_END_MARGIN_M]
    for run_id, r in steps.sort_values(["run_id", "t_rel_s"]).groupby("run_id", sort=False):
        a = r["av_accel_mps2"].to_numpy(float)
        x, y = r["av_x_m"].to_numpy(float), r["av_y_m"].to_numpy(float)
        jerk = np.abs(np.diff(a)) / step_s if a.size > 1 else np.array([math.nan])
        jumped = bool(y.size > 1 and np.nanmax(np.abs(np.diff(y))) > LATERAL_JUMP_M)
        lat = _driven_lateral_accel(x, y, step_s) if y.size > 2 else np.array([math.nan])
        rows.append(
            {
                "run_id": run_id,
                "method": r["method"].iloc[0],
                "peak_jerk_mps3": float(np.nanmax(jerk)),
                "peak_lat_accel_mps2": math.nan if jumped or np.isnan(lat).all() else float(np.nanmax(lat)),
                "lateral_jump": jumped,
            }
        )
    return pd.DataFrame(rows, columns=columns)


# -- per-run surrogate safety from SUMO's SSM device ---------------------------------------
def ssm_metrics(ssm: pd.DataFrame, run_ids: pd.Series) -> pd.DataFrame:
    """Per run: conflicts, smallest TTC, smallest PET, largest DRAC that SUMO's SSM device
    logged for the AV. SUMO measures TTC only between vehicles on the same lane, so these
    miss the merge itself (the project's TTC covers it)."""
    base = pd.DataFrame({"run_id": run_ids.to_numpy()})
    if ssm.empty:
        return base.assign(ssm_conflicts=0, ssm_min_ttc_s=math.nan, ssm_min_pet_s=math.nan, ssm_max_drac_mps2=math.nan)
    g = ssm.groupby("run_id")
    agg = pd.DataFrame(
        {
            "ssm_conflicts": g.size(),
            "ssm_min_ttc_s": g["min_ttc_s"].min(),
            "ssm_min_pet_s": g["pet_s"].min(),
            "ssm_max_drac_mps2": g["max_drac_mps2"].max(),
        }
    )
    out = base.merge(agg, left_on="run_id", right_index=True, how="left")
    out["ssm_conflicts"] = out["ssm_conflicts"].fillna(0).astype(int)
    return out


# -- trajectory baselines (Figs 4-5) ----------------------------------------------------------
def curvature_ranks(trajectories: pd.DataFrame) -> pd.DataFrame:
    """Methods with their mean and peak |curvature| and rank (1 = lowest mean, 1 = sharpest peak)."""
    t = trajectories[["method", "mean_abs_curvature_1pm", "max_abs_curvature_1pm"]].copy()
    t["mean_rank"] = t["mean_abs_curvature_1pm"].rank(method="min").astype(int)
    t["peak_rank"] = t["max_abs_curvature_1pm"].rank(method="min", ascending=False).astype(int)
    return t.sort_values("mean_rank").reset_index(drop=True)
