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
from typing import Any, Literal

import numpy as np
import pandas as pd

from controller.baselines.compare import TIE_REL_TOL, tolerant_ranks
from controller.domain.ids import AV_ID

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


BIMODAL_BC = 5.0 / 9.0  # Sarle's bimodality coefficient of a uniform distribution: above it, two groups


def bimodality_coefficient(values: pd.Series | np.ndarray | list[float]) -> float:
    """Sarle's bimodality coefficient of the finite values, (g^2 + 1) / (k + 3 (n-1)^2 /
    ((n-2)(n-3))) with g the sample skewness and k the sample excess kurtosis (both
    bias-corrected; Pfister et al., Front. Psychol. 4:700, 2013). Above 5/9 (a uniform
    distribution) the values suggest two groups, which a mean and std hide. NaN for fewer
    than 4 values or no spread."""
    from scipy.stats import kurtosis, skew

    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    n = v.size
    if n < 4 or np.ptp(v) <= 1e-12 * max(1.0, float(np.abs(v).max())):
        return math.nan
    g, k = float(skew(v, bias=False)), float(kurtosis(v, bias=False))
    return float((g * g + 1.0) / (k + 3.0 * (n - 1) ** 2 / ((n - 2) * (n - 3))))


# the paper's decision-time distribution (Section VI): all it gives of it
PAPER_DECISION = Stats(n=0, mean=1.24, median=1.25, std=0.10, min=1.12, max=1.37)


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


def lane_change_ttc_s(runs: pd.DataFrame, method: str, column: str = "min_ttc_lane_change_s") -> pd.Series:
    """A lane-change TTC column of ``runs.parquet`` (e.g. ``min_ttc_lane_change_s``, the 2-D
    TTC to every neighbour minimised over the manoeuvre, or ``ttc_at_lane_change_start_s``)
    for the complete runs whose lane change started; null (no collision course) becomes inf."""
    r = ok_runs(runs, method)
    r = r[np.isfinite(r["lane_change_start_s"].astype(float))]
    return r[column].astype(float).fillna(math.inf)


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


# -- per-run aggregates ---------------------------------------------------------------------
def per_run(run_ids: pd.Series, table: pd.DataFrame, columns: dict[str, tuple[str, Any]]) -> pd.DataFrame:
    """One row per run of ``run_ids``, in their order: ``run_id``, then for each ``name:
    (column, function)`` of ``columns`` that aggregation (as pandas' named ``agg``) of
    ``table``'s rows of the run; NaN for a run with no rows."""
    base = pd.DataFrame({"run_id": run_ids.to_numpy()})
    return base.merge(table.groupby("run_id").agg(**columns), left_on="run_id", right_index=True, how="left")


# -- per-run surrogate safety from SUMO's SSM device ---------------------------------------
SSM_PER_RUN = {  # ssm_metrics' column: (column of the SSM table, aggregation over the run's encounters)
    "ssm_conflicts": ("run_id", "size"),
    "ssm_min_ttc_s": ("min_ttc_s", "min"),
    "ssm_min_pet_s": ("pet_s", "min"),
    "ssm_max_drac_mps2": ("max_drac_mps2", "max"),
}


def ssm_metrics(ssm: pd.DataFrame, run_ids: pd.Series) -> pd.DataFrame:
    """Per run: conflicts, smallest TTC, smallest PET, largest DRAC that SUMO's SSM device
    logged for the AV. SUMO measures TTC only between vehicles on the same lane, so these
    miss the merge itself (the project's TTC covers it)."""
    if ssm.empty:  # no table to group: no conflict in any run
        out = pd.DataFrame({"run_id": run_ids.to_numpy()}).assign(**dict.fromkeys(SSM_PER_RUN, math.nan))
    else:
        out = per_run(run_ids, ssm, SSM_PER_RUN)
    out["ssm_conflicts"] = out["ssm_conflicts"].fillna(0).astype(int)
    return out


# -- post-encroachment time at the merge, from FCD -------------------------------------------
PET_WARN_S = 1.0  # PET below this: a serious conflict (a common threshold; not the paper's)
STOP_SPEED_MPS = 0.1  # slower than this: standing (no extrapolation)
PET_COLUMNS = ["run_id", "pet_lead_s", "pet_follow_s", "pet_s", "pet_partner", "merge_conflict_x_m"]


def _time_at_x(t: np.ndarray, x: np.ndarray, v: np.ndarray, target: float) -> float:
    """When a forward-moving point at ``x`` (samples at ``t``, speeds ``v``) first reaches
    ``target``: interpolated between samples, extrapolated at the first or last speed
    outside them (inf when it stands still there)."""
    x = np.maximum.accumulate(x)  # SUMO's vehicles never reverse; guards against rounding
    i = int(np.searchsorted(x, target))
    if i == 0:
        return float(t[0] - (x[0] - target) / v[0]) if v[0] > STOP_SPEED_MPS else -math.inf
    if i == len(x):
        return float(t[-1] + (target - x[-1]) / v[-1]) if v[-1] > STOP_SPEED_MPS else math.inf
    f = (target - x[i - 1]) / (x[i] - x[i - 1])
    return float(t[i - 1] + f * (t[i] - t[i - 1]))


def merge_pet(
    fcd: pd.DataFrame, *, main_lane_y_m: float, ramp_lane_y_m: float, vehicle_length_m: float
) -> pd.DataFrame:
    """Per run: the post-encroachment time where the AV enters the main lane, from SUMO's FCD
    (front bumpers; every vehicle ``vehicle_length_m`` long).

    The conflict point is x_c, the AV's front bumper when it crosses the lane line (the
    middle between the lane centres), at t_c (both interpolated between the 0.1 s records).
    For each vehicle on the main lane at t_c: a leader (front ahead of x_c) gives
    ``t_c - (when its rear passed x_c)``, a follower ``(when its front reaches x_c) - (when
    the AV's rear leaves x_c)``, each clipped at 0 (0: both there at once, side by side);
    times outside the record are extrapolated at the recorded speed. ``pet_lead_s`` and
    ``pet_follow_s`` are the minima over leaders and followers (inf: none), ``pet_s`` the
    smaller, ``pet_partner`` its vehicle. NaN for runs whose AV never crossed.
    """
    if fcd.empty:
        return pd.DataFrame(columns=PET_COLUMNS)
    line = 0.5 * (main_lane_y_m + ramp_lane_y_m)
    side = 1.0 if main_lane_y_m > ramp_lane_y_m else -1.0
    rows = []
    for run_id, f in fcd[fcd["t_rel_s"] >= -1e-9].groupby("run_id", sort=False):
        row: dict[str, object] = {"run_id": run_id, "pet_lead_s": math.nan, "pet_follow_s": math.nan}
        row.update(pet_s=math.nan, pet_partner="", merge_conflict_x_m=math.nan)
        by = {vid: g.sort_values("t_rel_s") for vid, g in f.groupby("vehicle_id", sort=False)}
        av = by.pop(AV_ID, None)
        if av is None:
            rows.append(row)
            continue
        t, x, y, v = (av[c].to_numpy(dtype=float) for c in ("t_rel_s", "x_m", "y_m", "speed_mps"))
        crossed = np.flatnonzero(side * (y - line) >= 0.0)
        if not crossed.size or crossed[0] == 0:
            rows.append(row)
            continue
        k = int(crossed[0])
        frac = (line - y[k - 1]) / (y[k] - y[k - 1])
        t_c, x_c = t[k - 1] + frac * (t[k] - t[k - 1]), x[k - 1] + frac * (x[k] - x[k - 1])
        t_av_rear = _time_at_x(t, x - vehicle_length_m, v, x_c)
        lead, follow = (math.inf, ""), (math.inf, "")
        for vid, g in by.items():
            tt, xx, yy, vv = (g[c].to_numpy(dtype=float) for c in ("t_rel_s", "x_m", "y_m", "speed_mps"))
            if tt[0] > t_c or tt[-1] < t_c:
                continue  # not on the road when the AV entered the lane
            if side * (np.interp(t_c, tt, yy) - line) <= 0.0:
                continue  # on the ramp lane
            if np.interp(t_c, tt, xx) > x_c:
                pet = t_c - _time_at_x(tt, xx - vehicle_length_m, vv, x_c)
                lead = min(lead, (max(pet, 0.0), str(vid)))
            else:
                pet = _time_at_x(tt, xx, vv, x_c) - t_av_rear
                follow = min(follow, (max(pet, 0.0), str(vid)))
        best = min(lead, follow)
        row.update(pet_lead_s=lead[0], pet_follow_s=follow[0], pet_s=best[0], pet_partner=best[1])
        row["merge_conflict_x_m"] = x_c
        rows.append(row)
    return pd.DataFrame(rows, columns=PET_COLUMNS)


# -- trajectory baselines (Figs 4-5) ----------------------------------------------------------
def state_ranks(per_state: pd.DataFrame, column: str, *, descending: bool = False) -> pd.DataFrame:
    """Per start state and method of ``rampctl trajectories`` (``trajectory_states.parquet``):
    ``value`` of ``column``, its ``rank`` within the state (1 = lowest, or highest with
    ``descending``) and ``tied``, both with differences under ``TIE_REL_TOL`` (2 %) as ties
    (:func:`controller.baselines.compare.tolerant_ranks`)."""
    parts = []
    for state, r in per_state.groupby("state", sort=False):
        ranks, tied = tolerant_ranks(r[column].astype(float).tolist(), rel_tol=TIE_REL_TOL, descending=descending)
        parts.append(
            pd.DataFrame({"state": state, "method": r["method"], "value": r[column], "rank": ranks, "tied": tied})
        )
    cols = ["state", "method", "value", "rank", "tied"]
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=cols)


def rank_distribution(ranks: pd.DataFrame) -> pd.DataFrame:
    """Per method (in first-seen order): ``states``, ``rank_1`` .. ``rank_n`` (how often it
    took each rank), ``tied`` (states where it tied another) and ``modal_rank`` (the most
    frequent rank, the better one when two are as frequent)."""
    methods = list(dict.fromkeys(ranks["method"]))
    n = len(methods)
    rows = {}
    for m in methods:
        r = ranks[ranks["method"] == m]
        counts = {f"rank_{k}": int((r["rank"] == k).sum()) for k in range(1, n + 1)}
        modal = max(range(1, n + 1), key=lambda k: (counts[f"rank_{k}"], -k)) if len(r) else math.nan
        rows[m] = {"states": len(r), **counts, "tied": int(r["tied"].sum()), "modal_rank": modal}
    return pd.DataFrame.from_dict(rows, orient="index")


# -- the tracking layer (controller/run/vehicle.py) ----------------------------------------
TRACKING_MEASURES = {  # RunSummary field -> report label; the tracking table's columns
    "max_lateral_error_m": "max lateral error [m]",
    "max_heading_error_rad": "max heading error [rad]",
    "max_steer_rad": "max steering [rad]",
    "max_steer_rate_radps": "max steering rate [rad/s]",
    "max_accel_mps2": "max acceleration [m/s^2]",
    "max_decel_mps2": "max deceleration [m/s^2]",
}


def tracking_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per method and ``tracking`` mode (rows in the runs' order): complete runs, merged runs,
    AV-caused collisions, and the largest of each :data:`TRACKING_MEASURES` over the runs
    (NaN: no run had a command to execute). Empty for a sweep without the tracking fields."""
    r = ok_runs(runs)
    if "tracking" not in r.columns or r.empty:
        return pd.DataFrame()
    rows = []
    for (method, mode), g in r.groupby(["method", "tracking"], sort=False):
        row: dict[str, object] = {
            "method": method,
            "tracking": mode,
            "runs": len(g),
            "merged": int(g["merged"].astype(bool).sum()),
            "av_caused_collisions": int(g["av_caused_collisions"].astype(float).fillna(0).sum()),
        }
        for column in TRACKING_MEASURES:
            v = g[column].astype(float)
            row[column] = float(v.max()) if v.notna().any() else math.nan
        rows.append(row)
    return pd.DataFrame(rows).set_index(["method", "tracking"])
