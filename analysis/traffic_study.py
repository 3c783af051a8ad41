"""The traffic experiment's measures across a sweep (docs/traffic.md): cells by main flow, AV share,
method and any other axis, the speed field of the merge area, and the effect of a share of AVs.

A run with no AVs (``fleet.av_share = 0``) is the same simulation whatever the method (the methods
drive nobody), so such runs are kept once, from the first method of the grid, under the
group ``no AVs``: counting them once per method would narrow their confidence intervals.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from analysis.by_axis import breakdown
from analysis.load import MissingData, SweepData
from analysis.style import method_label

FLOW_AXIS = "demand.main_veh_per_h"
SHARE_AXIS = "fleet.av_share"
NO_AVS = "no AVs"
# per-run measures of runs.parquet (controller/run/summary.py) the traffic tables show
TRAFFIC_VALUES = (
    "throughput_veh_per_h",
    "inflow_veh_per_h",
    "main_delay_s_per_veh",
    "ramp_delay_s_per_veh",
    "co2_g_per_km",
    "ssm_conflicts",
    "av_ttc_conflicts",
    "collisions",
    "av_caused_collisions",
    "av_count",
    "av_merged",
    "av_ramp_stops",
    "av_on_ramp_at_end",
)
MAIN_LANE_MIN_Y_M = -1.75  # main-lane vehicles (centre above the lane line) in the speed field
# what a share of AVs is compared with besides none: SUMO driving them, the fair baseline first
# (sumo_lc: a lane change that takes time, controller/methods/sumo_continuous.py)
SUMO_BASELINES = ("sumo_lc", "sumo")


def sumo_baseline(methods: list[str]) -> str | None:
    """The first of :data:`SUMO_BASELINES` the sweep ran, None when it ran neither."""
    return next((m for m in SUMO_BASELINES if m in methods), None)


def group_label(method: str, share: float) -> str:
    return NO_AVS if share <= 0 else f"{method_label(method)} {share:.0%}"


def traffic_runs(data: SweepData) -> pd.DataFrame:
    """The complete traffic runs with the main flow, the AV share (from the scenario when they are not
    axes) and ``group`` (method and share), runs without AVs once (see the module's docstring)."""
    if data.experiment != "traffic":
        raise MissingData("not a traffic-experiment sweep (experiment = 'traffic')")
    runs = data.ok_runs.copy()
    if runs.empty:
        raise MissingData("no complete run")
    scenario = data.manifest.get("scenario", {})
    for axis in (FLOW_AXIS, SHARE_AXIS):
        if axis not in runs:
            table, key = axis.split(".")
            runs[axis] = float(scenario.get(table, {}).get(key, math.nan))
    runs[SHARE_AXIS] = runs[SHARE_AXIS].astype(float)
    runs[FLOW_AXIS] = runs[FLOW_AXIS].astype(float)
    first = data.methods[0] if data.methods else runs["method"].iloc[0]
    runs = runs[(runs[SHARE_AXIS] > 0) | (runs["method"] == first)]
    runs["group"] = [group_label(m, s) for m, s in zip(runs["method"], runs[SHARE_AXIS])]
    return runs.reset_index(drop=True)


def cell_keys(data: SweepData) -> list[str]:
    """Main flow, the other axes, then the group (method and share)."""
    others = [a for a in data.axes if a not in (FLOW_AXIS, SHARE_AXIS)]
    return [FLOW_AXIS, *others, "group"]


def traffic_cells(data: SweepData, values: tuple[str, ...] = TRAFFIC_VALUES) -> pd.DataFrame:
    """:func:`analysis.by_axis.breakdown` of :func:`traffic_runs` by :func:`cell_keys`, flows ascending."""
    runs = traffic_runs(data)
    cells = breakdown(runs.sort_values(FLOW_AXIS, kind="stable"), values, cell_keys(data))
    return cells


def groups(data: SweepData) -> list[str]:
    """The groups in a stable order: no AVs first, then method by method, share by share."""
    runs = traffic_runs(data)
    order = runs.sort_values([SHARE_AXIS], kind="stable")
    names = list(dict.fromkeys(order["group"]))
    return sorted(names, key=lambda g: (g != NO_AVS, names.index(g)))


def representative_runs(data: SweepData, flow_veh_per_h: float | None = None) -> dict[str, str]:
    """One run per group at ``flow_veh_per_h`` (default: the middle flow of the sweep), lowest seed."""
    runs = traffic_runs(data)
    flows = sorted(runs[FLOW_AXIS].unique())
    flow = flows[len(flows) // 2] if flow_veh_per_h is None else flow_veh_per_h
    at = runs[np.isclose(runs[FLOW_AXIS], flow)].sort_values("seed", kind="stable")
    if at.empty:
        raise MissingData(f"no complete run at a main flow of {flow:g} veh/h")
    return {g: str(at.loc[at["group"] == g, "run_id"].iloc[0]) for g in groups(data) if (at["group"] == g).any()}


def speed_field(
    fcd: pd.DataFrame, *, x0_m: float, x1_m: float, x_bin_m: float = 20.0, t_bin_s: float = 10.0
) -> pd.DataFrame:
    """Mean speed (m/s) of the main-lane vehicles of one run's FCD, by time (rows, bin starts in
    ``t_rel_s``) and position (columns, bin starts in x); NaN where no vehicle was."""
    main = fcd[(fcd["y_m"] > MAIN_LANE_MIN_Y_M) & (fcd["x_m"] >= x0_m) & (fcd["x_m"] < x1_m) & (fcd["t_rel_s"] >= 0)]
    t = np.floor(main["t_rel_s"].to_numpy() / t_bin_s) * t_bin_s
    x = x0_m + np.floor((main["x_m"].to_numpy() - x0_m) / x_bin_m) * x_bin_m
    field = pd.DataFrame({"t": t, "x": x, "v": main["speed_mps"].to_numpy()}).pivot_table(
        index="t", columns="x", values="v", aggfunc="mean"
    )
    xs = x0_m + x_bin_m * np.arange(int(math.ceil((x1_m - x0_m) / x_bin_m)))
    return field.reindex(columns=xs)


def seed_difference(a: pd.Series, b: pd.Series) -> tuple[float, float, float]:
    """Mean of ``a`` minus mean of ``b`` (both indexed by seed) with a 95 % interval: paired over the
    seeds both have (the runs of one seed share their arrivals, so the difference is measured on
    the same traffic), else Welch's. NaN bounds with fewer than two values."""
    a, b = a.dropna().astype(float), b.dropna().astype(float)
    both = a.index.intersection(b.index)
    if len(both) >= 2:
        d = a[both] - b[both]
        if d.std() == 0:
            return float(d.mean()), float(d.mean()), float(d.mean())
        ci = stats.ttest_1samp(d, 0.0).confidence_interval(0.95)
        return float(d.mean()), float(ci.low), float(ci.high)
    diff = float(a.mean() - b.mean()) if len(a) and len(b) else math.nan
    if len(a) < 2 or len(b) < 2 or (a.std() == 0 and b.std() == 0):
        return diff, math.nan, math.nan
    ci = stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    return diff, float(ci.low), float(ci.high)


def impact(
    data: SweepData,
    *,
    flow_veh_per_h: float,
    share: float,
    method: str = "proposed",
    versus: str = SUMO_BASELINES[0],
    values: tuple[str, ...] = ("main_delay_s_per_veh", "throughput_veh_per_h", "ramp_delay_s_per_veh"),
) -> pd.DataFrame:
    """What a ``share`` of ``method`` AVs does at a main flow, against no AVs and against the same
    share driven by ``versus``: per value, the three means (over seeds) and the two differences with
    their 95 % intervals (:func:`seed_difference`: paired by seed)."""
    runs = traffic_runs(data)
    at = runs[np.isclose(runs[FLOW_AXIS], flow_veh_per_h)]
    pick = {
        "none": at[at["group"] == NO_AVS],
        "method": at[(at["method"] == method) & np.isclose(at[SHARE_AXIS], share)],
        "versus": at[(at["method"] == versus) & np.isclose(at[SHARE_AXIS], share)],
    }
    if pick["none"].empty or pick["method"].empty:
        raise MissingData(f"needs runs without AVs and with {share:.0%} {method} at {flow_veh_per_h:g} veh/h")
    rows: list[dict[str, Any]] = []
    for v in values:
        row: dict[str, Any] = {"value": v, "runs": len(pick["method"])}
        for key, frame in pick.items():
            row[f"{key}_mean"] = float(frame[v].mean()) if len(frame) else math.nan
        by_seed = {key: frame.set_index("seed")[v] for key, frame in pick.items()}
        for key in ("none", "versus"):
            d, lo, hi = seed_difference(by_seed["method"], by_seed[key])
            row.update({f"minus_{key}": d, f"minus_{key}_lo": lo, f"minus_{key}_hi": hi})
        rows.append(row)
    out = pd.DataFrame(rows).set_index("value")
    out.attrs.update(flow_veh_per_h=flow_veh_per_h, share=share, method=method, versus=versus)
    return out
