"""``report.md`` of a traffic-experiment sweep, and the by-axis section of a paper sweep's report.

The traffic report tabulates every cell of the sweep (main flow, the other axes, method and AV
share) with means and 95 % confidence intervals over the seeds (:mod:`analysis.by_axis`), checks
what must hold (every run complete, no collision caused by an AV, throughput within 10 % of the
inflow where no queue forms), and answers what a share of AVs does at the sweep's middle flow
(:func:`analysis.traffic_study.impact`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from analysis.by_axis import axis_breakdown, cell_columns, mean_ci_text
from analysis.load import MissingData, SweepData
from analysis.report import TRAFFIC_REPORT_TITLE, FigureNote, Report, _figures_section, _json_value, _table, fmt
from analysis.style import method_label
from analysis.traffic_study import (
    FLOW_AXIS,
    NO_AVS,
    SHARE_AXIS,
    cell_keys,
    impact,
    sumo_baseline,
    traffic_cells,
    traffic_runs,
)

QUEUE_TOLERANCE = 0.10  # throughput within this of the inflow: no queue kept growing in the window


@dataclass(frozen=True)
class TableColumn:
    """A value column of a by-cell table: its mean ± 95 % CI over the cell's runs, times ``scale``."""

    value: str  # the column of the runs' table
    header: str
    digits: int = 2
    scale: float = 1.0  # e.g. 100 for a share in %
    per_hour: bool = False  # a count in the measurement window, shown per hour of it instead of scaled


COLUMNS = (  # the traffic report's cell table
    TableColumn("inflow_veh_per_h", "inflow [veh/h]", 0),
    TableColumn("throughput_veh_per_h", "throughput [veh/h]", 0),
    TableColumn("main_delay_s_per_veh", "main delay [s/veh]"),
    TableColumn("ramp_delay_s_per_veh", "ramp delay [s/veh]"),
    TableColumn("co2_g_per_km", "CO2 [g/km]", 1),
    TableColumn("ssm_conflicts", "SSM conflicts [1/h]", 1, per_hour=True),
    TableColumn("av_count", "AVs", 1),
    TableColumn("av_merged", "merged", 1),
    TableColumn("av_ramp_stops", "ramp stops", 1),
    TableColumn("av_on_ramp_at_end", "on the ramp at the end", 1),
    TableColumn("collisions", "AV collisions"),
    TableColumn("av_caused_collisions", "AV-caused"),
)


def _value_text(name: str, value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return method_label(str(value)) if name == "method" else str(value)


def _key(idx: Any) -> tuple[Any, ...]:
    return idx if isinstance(idx, tuple) else (idx,)


def _header(data: SweepData) -> list[str]:
    m = data.manifest
    grid, versions = m.get("grid", {}), m.get("versions", {})
    name, sha = m.get("scenario", {}).get("name", "?"), str(m.get("scenario_sha256", "?"))[:12]
    run = m.get("scenario", {}).get("run", {})
    axes = "; ".join(f"`{k}` = {', '.join(_value_text(k, v) for v in vs)}" for k, vs in grid.get("axes", {}).items())
    lines = [f"{TRAFFIC_REPORT_TITLE}: `{data.root}`", ""]
    lines.append(f"- Scenario `{name}` (experiment `traffic`), sha256 `{sha}`")
    lines.append(
        f"- Grid: methods {', '.join(data.methods)}; axes {axes or 'none'}; {len(grid.get('seeds', []))} seeds each"
    )
    lines.append(
        f"- Warm-up {run.get('warmup_s', '?')} s, then a measurement window of {run.get('measure_s', '?')} s; "
        f"versions: package {versions.get('package_version', '?')}, SUMO {versions.get('sumo_version', '?')}; "
        f"sweep state: {m.get('state', '?')}"
    )
    lines.append(
        f"- Runs without AVs (share 0) are the same simulation for every method: they are shown once, as "
        f"*{NO_AVS}*. Every value is a mean over the seeds ± the half-width of its 95 % confidence interval."
    )
    return lines


def _runs_section(data: SweepData) -> list[str]:
    r = data.runs
    lines = ["", "## Runs", "", f"{int(r['ok'].sum())} of {len(r)} runs complete."]
    failed = r[~r["ok"]]
    for rid, err in failed[["run_id", "error"]].head(10).itertuples(index=False):
        lines.append(f"- `{rid}`: {(str(err).strip().splitlines() or ['?'])[0]}")
    return lines


def _breakdown_rows(
    cells: pd.DataFrame, keys: list[str], columns: Sequence[TableColumn], per_hour: float = 1.0
) -> list[list[str]]:
    """One table row per cell: its key values, then each column's mean ± CI times its scale
    (``per_hour``, the windows per hour, for a ``per_hour`` column)."""
    rows = []
    for idx, row in cells.iterrows():
        out = [_value_text(n, k) for n, k in zip(keys, _key(idx))]
        for c in columns:
            s = per_hour if c.per_hour else c.scale
            out.append(mean_ci_text(row[(c.value, "mean")] * s, row[(c.value, "ci95")] * s, c.digits))
        rows.append(out)
    return rows


def _cell_rows(data: SweepData, cells: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    per_h = 3600.0 / float(traffic_runs(data)["measure_s"].iloc[0])
    keys = cell_keys(data)
    header = [k if k != FLOW_AXIS else "main flow [veh/h]" for k in keys] + [c.header for c in COLUMNS]
    return header, _breakdown_rows(cells, keys, COLUMNS, per_h)


def _checks(data: SweepData, cells: pd.DataFrame) -> tuple[list[str], dict[str, Any]]:
    runs = traffic_runs(data)
    ratio = runs["throughput_veh_per_h"] / runs["inflow_veh_per_h"]
    flowing = ratio >= 1.0 - QUEUE_TOLERANCE
    caused = int(runs["av_caused_collisions"].sum())
    lines = [
        "",
        "## Checks",
        "",
        f"- Complete runs: {int(data.runs['ok'].sum())} of {len(data.runs)}.",
        f"- Collisions caused by an AV: {caused} (collisions involving an AV: {int(runs['collisions'].sum())}).",
        f"- AVs that merged: {int(runs['av_merged'].sum())} of {int(runs['av_count'].sum())}; still on the ramp when "
        f"their run ended: {int(runs['av_on_ramp_at_end'].sum())}.",
        f"- Throughput within {QUEUE_TOLERANCE:.0%} of the inflow (no queue building up in the window): "
        f"{int(flowing.sum())} of {len(runs)} distinct runs (a run without AVs counted once).",
    ]
    slow = runs[~flowing]
    if len(slow):
        by = slow.groupby([FLOW_AXIS, "group"]).size()
        where = ", ".join(f"{g} at {f:g} veh/h ({n} runs)" for (f, g), n in zip(by.index.to_list(), by.to_list()))
        lines.append(f"  A queue grew in: {where} (the throughput is what the merge let through, below the demand).")
    numbers = {"complete": int(data.runs["ok"].sum()), "runs": len(data.runs), "av_caused_collisions": caused}
    numbers["throughput_within_10pct_of_inflow"] = int(flowing.sum())
    return lines, numbers


def _impact_section(data: SweepData) -> tuple[list[str], dict[str, Any]]:
    runs = traffic_runs(data)
    flows = sorted(runs[FLOW_AXIS].unique())
    flow = float(flows[len(flows) // 2])
    shares = sorted(s for s in runs[SHARE_AXIS].unique() if s > 0)
    methods = [m for m in data.methods if m in set(runs["method"])]
    lines = ["", f"## What a share of AVs does at {flow:g} veh/h", ""]
    numbers: dict[str, Any] = {}
    versus = sumo_baseline(methods)
    rows = []
    for share in shares:
        for m in methods:
            try:
                t = impact(data, flow_veh_per_h=flow, share=share, method=m, versus=versus or m)
            except MissingData:
                continue
            numbers[f"{m}@{share:g}"] = t.to_dict(orient="index")
            for value, r in t.iterrows():
                vs = "" if versus in (None, m) else _diff(r, "versus")
                rows.append(
                    [
                        f"{method_label(m)} {share:.0%}",
                        str(value),
                        fmt(r["none_mean"]),
                        fmt(r["method_mean"]),
                        _diff(r, "none"),
                        vs,
                    ]
                )
    if not rows:
        return [*lines, "No runs both with and without AVs at this flow."], numbers
    lines += _table(
        ["AVs", "measure", NO_AVS, "with the AVs", "difference to no AVs (95 % CI)", "difference to SUMO-driven AVs"],
        rows,
    )
    lines += [
        "",
        "Differences are means over the seeds with a 95 % interval, paired by seed: the runs of one seed have "
        "the same arrivals whatever the share or the method (docs/traffic.md). An interval that includes 0 is no "
        "evidence of an effect at this number of seeds.",
    ]
    return lines, numbers


def _diff(row: pd.Series, key: str) -> str:
    d, lo, hi = row[f"minus_{key}"], row[f"minus_{key}_lo"], row[f"minus_{key}_hi"]
    if not np.isfinite(d):
        return "n/a"
    return f"{d:+.2f} [{lo:+.2f}, {hi:+.2f}]" if np.isfinite(lo) else f"{d:+.2f}"


def _definitions() -> list[str]:
    return [
        "",
        "## Definitions (docs/traffic.md)",
        "",
        "- **Inflow**: vehicles SUMO inserted during the window (edgeData `departed`), per hour.",
        "- **Throughput**: vehicles over the downstream induction loop during the window, per hour.",
        "- **Delay**: mean `timeLoss` (tripinfo) of the trips that ended in the window, by where they entered: "
        "main lane, or ramp (human ramp vehicles and AVs).",
        "- **CO2**: every vehicle's CO2 in the window (edge emissions, HBEFA) per km driven (edgeData `distance`).",
        "- **SSM conflicts**: SUMO's SSM device on every vehicle: encounters whose TTC fell below "
        "`measure.ttc_conflict_s` that began in the window.",
        "- **AVs, merged, ramp stops, on the ramp at the end, collisions**: per run, over every AV it controlled "
        "(warm-up included); a collision between two AVs counts for each; *AV-caused*: the project's judge "
        "(docs/safety.md) or SUMO with the AV as collider.",
    ]


def build_traffic_report(data: SweepData, figures: Sequence[FigureNote] = ()) -> Report:
    cells = traffic_cells(data)
    header, rows = _cell_rows(data, cells)
    lines = _header(data) + _runs_section(data)
    checks, check_numbers = _checks(data, cells)
    lines += checks + ["", "## Every cell of the sweep", ""] + _table(header, rows)
    impact_lines, impact_numbers = _impact_section(data)
    lines += impact_lines + _definitions() + _figures_section(figures)
    cell_records = [
        {**dict(zip(cell_keys(data), _key(idx))), **{f"{c[0]}_{c[1]}": r[c] for c in cells.columns}}
        for idx, r in cells.iterrows()
    ]
    numbers = {
        "sweep_dir": str(data.root),
        "experiment": "traffic",
        "checks": check_numbers,
        "cells": cell_records,
        "impact": impact_numbers,
        "figures": [f.__dict__ for f in figures],
    }
    return Report(markdown="\n".join(lines) + "\n", numbers=_json_value(numbers))


# -- the paper experiment with sweep axes ---------------------------------------------------------
PAPER_VALUES = (
    TableColumn("merged", "merged [%]", 1, scale=100.0),
    TableColumn("collisions", "collisions"),
    TableColumn("av_caused_collisions", "AV-caused"),
    TableColumn("decision_time_s", "decision [s]", 3),
    TableColumn("lane_change_duration_s", "lane change [s]", 3),
    TableColumn("mean_speed_mps", "mean speed [m/s]", 3),
    TableColumn("min_ttc_s", "min TTC [s]"),
)


def paper_axes_section(data: SweepData) -> list[str]:
    """The paper sweep broken down by its extra axes (nothing when it has none)."""
    if not data.axes or data.ok_runs.empty:
        return []
    cells = axis_breakdown(data, [c.value for c in PAPER_VALUES])
    keys = cell_columns(data)
    rows = _breakdown_rows(cells, keys, PAPER_VALUES)
    lines = [
        "",
        "## By sweep axis",
        "",
        "Means over each cell's runs (every distance and seed) ± 95 % CI; "
        "min TTC leaves out runs that were never on a collision course.",
        "",
    ]
    return lines + _table([*keys, *(c.header for c in PAPER_VALUES)], rows)
