"""A traffic run's summary: the fleet's per-AV fields combined, and the road's measures from SUMO's
own outputs (docs/traffic.md has every definition)."""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from controller.config import Scenario
from controller.domain.road import RoadGeometry
from controller.domain.state import Lane
from controller.run.spec import RunSpec
from controller.run.summary import RunSummary, Timing, av_fields, run_identity, summary_columns
from controller.sumo.measure import (
    EDGEDATA_FILE,
    EMISSIONS_FILE,
    LOOPS_FILE,
    read_detector,
    read_meandata,
    read_ssm,
    read_trips,
)
from controller.sumo.sim import SimOutputs
from controller.sumo.traffic_demand import FLOW_ORIGIN, flow_of

EPS_S = 1e-6

# how a per-AV field of avs.parquet becomes the run's, over the run's AVs, where the rule by type
# (how_to_combine) does not fit
AGGREGATE = {
    "merged": "all",  # every AV merged (true when there were none)
    "ramp_overrun_m": "max",
}
EMPTY = {"all": True, "any": False, "sum": 0, "mean": math.nan, "min": math.inf, "max": 0.0}


def how_to_combine(name: str, kind: type) -> str:
    """:data:`AGGREGATE`'s rule for a per-AV field, or one by its type (a field added to the
    summary since: a minimum for ``min_*``, else a mean; counts summed; flags any)."""
    if name in AGGREGATE:
        return AGGREGATE[name]
    if kind is bool:
        return "any"
    if kind is int:
        return "sum"
    if kind is float:
        return "min" if name.startswith("min_") else "mean"
    return "listed" if kind is list else "first"


def _combine(values: pd.Series, how: str) -> Any:
    v = values.dropna()
    if how in ("mean", "min", "max"):
        v = v[v.abs() != math.inf] if how == "mean" else v
    if v.empty:
        return EMPTY[how]
    if how == "all":
        return bool(v.astype(bool).all())
    if how == "any":
        return bool(v.astype(bool).any())
    if how == "sum":
        return int(v.sum())
    return float(getattr(v, how)())


def _listed(avs: pd.DataFrame, col: str) -> list[str]:
    """The union of a per-AV list column (stored comma-separated)."""
    if avs.empty:
        return []
    return sorted({p for text in avs[col].dropna() for p in str(text).split(",") if p})


def aggregate_avs(
    sc: Scenario, road: RoadGeometry, spec: RunSpec, avs: pd.DataFrame, *, timing: Timing, measures: dict[str, Any]
) -> RunSummary:
    """The run's :class:`RunSummary` from ``avs.parquet`` and :func:`traffic_measures`."""
    kinds = summary_columns()
    fields: dict[str, Any] = {}
    for name in av_fields():
        how = how_to_combine(name, kinds[name])
        if how == "listed":
            fields[name] = _listed(avs, name)
        elif how == "first":
            fields[name] = ""
        else:
            fields[name] = _combine(avs[name] if name in avs else pd.Series(dtype=float), how)
    worst = avs.sort_values("min_ttc_s").iloc[0] if not avs.empty and math.isfinite(fields["min_ttc_s"]) else None

    def count(col: str) -> int:
        return int(avs[col].astype(bool).to_numpy().sum()) if not avs.empty else 0

    fields.update(
        min_ttc_fv_s=math.inf,  # no FV and no RV in a traffic run
        ttc_fv_at_lane_change_start_s=math.nan,
        min_ttc_rv_s=math.inf,
        duration_s=sc.run.warmup_s + sc.run.measure_s,
        min_ttc_partner="" if worst is None else f"{worst['av_id']}/{worst['min_ttc_partner']}",
        ramp_stop_room_m=road.ramp_length_m - fields["ramp_stop_x_m"],
    )
    return RunSummary(
        **run_identity(sc, spec),
        fv_id="",
        rv_id="",
        end_reason="window_end",
        timing=timing,
        experiment="traffic",
        av_count=len(avs),
        av_merged=count("merged"),
        av_ramp_stops=count("stopped_on_ramp"),
        av_on_ramp_at_end=count("on_ramp_at_end"),
        **fields,
        **measures,
    )


def _in_window(frame: pd.DataFrame, sc: Scenario) -> pd.DataFrame:
    """Bins of a detector or edge output that lie in the measurement window."""
    w0, w1 = sc.run.warmup_s, sc.run.warmup_s + sc.run.measure_s
    return frame[(frame["begin"] >= w0 - EPS_S) & (frame["end"] <= w1 + EPS_S)]


def traffic_measures(sc: Scenario, outputs: SimOutputs, run_dir: Any) -> dict[str, Any]:
    """Throughput, inflow, delays by origin, CO2 per km and SSM conflicts over the window."""
    w0, w1 = sc.run.warmup_s, sc.run.warmup_s + sc.run.measure_s
    per_h = 3600.0 / sc.run.measure_s
    passed = _in_window(read_detector(run_dir / LOOPS_FILE), sc).groupby("id")["nVehContrib"].sum()
    edges = _in_window(read_meandata(run_dir / EDGEDATA_FILE), sc)
    emissions = _in_window(read_meandata(run_dir / EMISSIONS_FILE), sc)
    trips = read_trips(outputs.tripinfo)
    trips = trips[(trips["arrival"] > w0 + EPS_S) & (trips["arrival"] <= w1 + EPS_S)]
    origin = trips["id"].map(flow_of).map(FLOW_ORIGIN)
    main, ramp = trips[origin == Lane.MAIN], trips[origin == Lane.RAMP]
    ssm = read_ssm(outputs.ssm)
    distance_m = float(edges["distance"].sum()) if len(edges) else 0.0
    return {
        "measure_s": sc.run.measure_s,
        "inflow_veh_per_h": float(edges["departed"].sum()) * per_h if len(edges) else 0.0,
        "throughput_veh_per_h": float(passed.get("downstream", 0.0)) * per_h,
        "main_delay_s_per_veh": float(main["timeLoss"].mean()) if len(main) else math.nan,
        "ramp_delay_s_per_veh": float(ramp["timeLoss"].mean()) if len(ramp) else math.nan,
        "main_trips": len(main),
        "ramp_trips": len(ramp),
        "co2_g_per_km": float(emissions["CO2_abs"].sum()) / distance_m if distance_m > 0 else math.nan,
        "ssm_conflicts": int(
            ((ssm["min_ttc_s"] < sc.measure.ttc_conflict_s) & (ssm["begin_s"] >= w0) & (ssm["begin_s"] < w1)).sum()
        ),
    }
