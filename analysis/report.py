"""``SWEEP_DIR/report.md`` (and ``report.json``, the same numbers unrounded).

The report puts every headline number of the paper next to the sweep's
(:mod:`analysis.claims`), then what the paper does not report, per method
(:mod:`analysis.run_metrics`), with the definitions each number rests on.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import pandas as pd

from analysis.choices import choices_table
from analysis.claims import ClaimResult, headline_claims
from analysis.load import SweepData
from analysis.metrics import (
    BIMODAL_BC,
    PAPER_DECISION,
    PET_WARN_S,
    TRACKING_MEASURES,
    TTC_CAP_S,
    TTC_SAFE_S,
    Stats,
    bimodality_coefficient,
    decision_times_s,
    rank_distribution,
    state_ranks,
    tracking_table,
    ttc_profile,
)
from analysis.run_metrics import DISTRIBUTIONS, METHOD_METRICS, method_summary, run_metrics
from analysis.style import method_label, trajectory_label
from analysis.traffic import HARD_BRAKE_MPS2, SETTLE_S
from controller.files import write_text_atomic
from controller.planning.decision import THRESHOLD_PRINCIPLE

REPORT_TITLE = "# Paper versus measured"  # report.md's first line: how an earlier report is recognised
TRAFFIC_REPORT_TITLE = "# Traffic study"  # the same for a traffic sweep's report
REPORT_FILES = ("report.md", "report.json")

UNIT_DIGITS = {"s": 3, "m/s": 3, "%": 1, "runs": 0, "rank": 0}
MAX_LISTED_FAILURES = 10
TTC_AFTER_WINDOW_S = (0.0, 2.0)  # "after the lane change starts" in the TTC table


@dataclass(frozen=True)
class FigureNote:
    """A figure as the report lists it: its files, or why it was not drawn."""

    name: str
    title: str
    files: tuple[str, ...]  # relative to the sweep directory
    note: str | None = None


def fmt(value: float, digits: int = 2) -> str:
    """NaN -> "n/a", inf -> "inf" (never: e.g. no collision course)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:.{digits}f}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"  # "|x|" must not end a cell

    return [line(header), "|" + "|".join("---" for _ in header) + "|", *(line(r) for r in rows)]


def coverage(data: SweepData) -> pd.DataFrame:
    """Per method: grid points with a run directory, complete, failed, merged."""
    r = data.runs.assign(merged_ok=data.runs["ok"] & data.runs["merged"])
    g = r.groupby("method", sort=False)
    out = pd.DataFrame({"runs": g.size(), "complete": g["ok"].sum(), "merged": g["merged_ok"].sum()})
    out["failed"] = out["runs"] - out["complete"]
    return out.reindex(data.methods).fillna(0).astype(int)


def ttc_phases(data: SweepData) -> pd.DataFrame:
    """Per method: mean capped TTC to the FV at the lane-change start and over the
    :data:`TTC_AFTER_WINDOW_S` after it (what Fig. 8's text is about)."""
    prof = ttc_profile(data.steps, data.runs, align="lane_change", step_s=data.layout.step_s)
    rows = {}
    for m in data.methods:
        p = prof[prof["method"] == m]
        at = p.loc[np.isclose(p["t_s"], 0.0), "ttc_mean_s"]
        lo, hi = TTC_AFTER_WINDOW_S
        after = p.loc[(p["t_s"] > lo + 1e-9) & (p["t_s"] <= hi + 1e-9), "ttc_mean_s"]
        rows[m] = {
            "at_start_s": float(at.iloc[0]) if len(at) else math.nan,
            "after_mean_s": float(after.mean()) if len(after) else math.nan,
            "after_min_s": float(after.min()) if len(after) else math.nan,
        }
    return pd.DataFrame.from_dict(rows, orient="index")


def _header(data: SweepData) -> list[str]:
    m = data.manifest
    grid = m.get("grid", {})
    versions = m.get("versions", {})
    dists = grid.get("distances_m") or sorted(data.runs["distance_m"].dropna().unique())
    seeds = grid.get("seeds") or sorted(data.runs["seed"].dropna().unique())
    lines = [f"{REPORT_TITLE}: `{data.root}`", ""]
    name, sha = m.get("scenario", {}).get("name", "?"), str(m.get("scenario_sha256", "?"))[:12]
    overrides = f", overrides: {', '.join(f'`{o}`' for o in m['overrides'])}" if m.get("overrides") else ""
    lines.append(f"- Scenario `{name}`, sha256 `{sha}`{overrides}")
    if len(dists):
        lines.append(
            f"- Grid: methods {', '.join(data.methods)}; initial distance FV - AV "
            f"{min(dists):g} to {max(dists):g} m ({len(dists)} values); {len(seeds)} trials (seeds) each"
        )
    lines.append(
        f"- Versions: package {versions.get('package_version', '?')}, "
        f"SUMO {versions.get('sumo_version', '?')}; sweep state: {m.get('state', '?')}"
    )
    lines.append(
        "- The paper's numbers come from its own MATLAB simulation; ours from SUMO co-simulation of the same "
        "scenario (docs/paper-mapping.md lists every choice where the paper is silent)."
    )
    return lines


def _coverage_section(data: SweepData) -> list[str]:
    cov = coverage(data)
    lines = ["", "## Runs", ""]
    lines += _table(
        ["method", "runs", "complete", "failed", "merged"],
        [[method_label(m), *(str(cov.loc[m, c]) for c in ("runs", "complete", "failed", "merged"))] for m in cov.index],
    )
    failed = data.runs[~data.runs["ok"]]
    if len(failed):
        lines += ["", f"Failed runs are left out of every number below ({len(failed)}; first errors):", ""]
        for rid, err in failed[["run_id", "error"]].head(MAX_LISTED_FAILURES).itertuples(index=False):
            first = (str(err).strip().splitlines() or ["?"])[0]
            lines.append(f"- `{rid}`: {first}")
    return lines


def _claims_section(claims: list[ClaimResult]) -> list[str]:
    lines = ["", "## Headline numbers", ""]
    rows = [
        [
            c.label,
            c.unit,
            c.paper_text,
            fmt(c.measured, UNIT_DIGITS.get(c.unit, 3)),
            c.tolerance_text,
            f"**{c.verdict}**",
            c.basis,
        ]
        for c in claims
    ]
    lines += _table(["quantity", "unit", "paper", "measured", "agrees when", "verdict", "measured over"], rows)
    counts = {v: sum(c.verdict == v for c in claims) for v in ("agrees", "differs", "no data")}
    lines += [
        "",
        f"{counts['agrees']} agree, {counts['differs']} differ, {counts['no data']} without data. "
        "Means, medians and range ends agree when within one of the paper's standard deviations, "
        "standard deviations when within +-50 %; the other rows must hold exactly.",
    ]
    return lines


def _definitions() -> list[str]:
    return [
        "",
        "## Definitions",
        "",
        "- **Decision time**: `decision_time_s`, seconds from the AV's start until the accumulated "
        "unsatisfaction (eqs 2-4) triggers the lane change (the proposed method only).",
        "- **Mean speed**: each run's mean AV speed over the whole run (start to the road end or the time-out); "
        "mean and std are across runs (std with ddof=1, as MATLAB's `std`). Runs that did not merge count.",
        "- **TTC**: the project's 2-D time to collision (`controller.domain.footprint.ttc_2d`): the first time "
        "at which two footprints (4.5 m x 2 m rectangles aligned with the road) overlap if both keep their "
        "velocity vectors; `inf` when the courses never meet. It is defined while the AV is between lanes, unlike "
        "SUMO's SSM TTC, which needs both on one lane. The headline rows take it to *every* vehicle in range, at "
        "the lane-change start (first step 0.1 m off the ramp centre) and minimised from there to the lane-change "
        "end; `inf` then means no vehicle in range was ever on a collision course, which the rows count, because "
        "a TTC of inf passes any threshold. `summary.json` stores `inf` as null. Figs 7-8 show the TTC to the FV, "
        f"averaged with a cap of {TTC_CAP_S:g} s (inf included), steps without an FV left out.",
        "- **PET** (post-encroachment time, from SUMO's FCD, `analysis.metrics.merge_pet`): where the AV's front "
        "bumper crosses the lane line, the time between the main-lane leader's rear leaving that point and the "
        "AV's front reaching it, and between the AV's rear leaving it and the main-lane follower's front reaching "
        f"it; the smaller over all main-lane vehicles, 0 when side by side. Unlike TTC it is finite whenever a "
        f"vehicle passes the point. Below {PET_WARN_S:g} s: a serious conflict (our threshold).",
        "- **SSM**: SUMO's `device.ssm` for the AV (TTC, DRAC, PET), logged only once AV and foe share a lane.",
        "- **Followers**: vehicles upstream of the AV when first seen after it started (the RV, main-lane vehicles "
        f"behind, later arrivals), from FCD. Measured from {SETTLE_S:g} s after the start: the RV is inserted "
        "inside Krauss's safe gap and brakes at 4.5 m/s^2 for 0.3 s in every run, whatever the method. "
        "*Time lost*: `sum max(0, 1 - v/v_ref) dt`, v_ref its speed when first seen; *SUMO timeLoss*: tripinfo, "
        f"only for followers whose trip ended before the run; *hard braking*: below {HARD_BRAKE_MPS2:g} m/s^2.",
        "- **Comfort**: peak |jerk| = max |da/dt| of the AV's longitudinal acceleration; peak |lateral accel| = "
        "max v^2 kappa of the driven path (kappa of the circle through three consecutive recorded positions, "
        "v their mean speed). n/a for SUMO's one-step lane change (method `sumo`), which moves the car to the "
        "next lane in one step; `sumo_lc`'s constant lateral speed starts and stops within a step, a kink in "
        "its path, so its peak lateral acceleration is that kink's, about 10 m/s^2 at 22 m/s. The step that "
        "reaches the road end is left out: SUMO emergency-stops the AV at the end of its route there.",
    ]


def _methods_section(summary: pd.DataFrame, methods: list[str]) -> list[str]:
    lines = [
        "",
        "## What the paper does not report",
        "",
        "Values over each method's complete runs (n/a: nothing to measure; inf: never on a collision course).",
    ]
    digits = {(m.group, m.label): m.digits for m in METHOD_METRICS}
    for group in dict.fromkeys(summary.index.get_level_values("group")):
        block = summary.xs(group, level="group")
        lines += ["", f"### {group}", ""]
        rows = [
            [
                label + (f" [{unit}]" if unit else ""),
                *(fmt(cast(float, block.loc[(label, unit), m]), digits[(group, label)]) for m in methods),
            ]
            for label, unit in block.index
        ]
        lines += _table(["", *(method_label(m) for m in methods)], rows)
    return lines


def _ttc_section(phases: pd.DataFrame) -> list[str]:
    lo, hi = TTC_AFTER_WINDOW_S
    lines = [
        "",
        "## TTC around the lane change (Fig. 8)",
        "",
        'The paper\'s text contradicts itself (TTC below zero at 0.5 s, then "stabilises at 1.4 s"). '
        f"Measured, mean TTC across runs capped at {TTC_CAP_S:g} s, aligned on each run's lane-change start:",
        "",
    ]
    rows = [
        [method_label(cast(str, m)), fmt(r.at_start_s), fmt(r.after_mean_s), fmt(r.after_min_s)]
        for m, r in phases.iterrows()
    ]
    lines += _table(
        ["method", "at the start [s]", f"mean over +{lo:g}..+{hi:g} s [s]", f"lowest mean over +{lo:g}..+{hi:g} s [s]"],
        rows,
    )
    lines += ["", f"The 3 s line of the paper is TTC = {TTC_SAFE_S:g} s in Figs 7-8."]
    return lines


def _tracking_section(data: SweepData) -> list[str]:
    """Per method and tracking mode: merges, AV-caused collisions and the executed motion's
    extremes, beside the limits they must keep (controller/run/vehicle.py)."""
    table = tracking_table(data.runs)
    if table.empty:
        return []
    sc = data.manifest.get("scenario", {})
    veh, trk = sc.get("vehicle", {}), sc.get("tracking", {})
    lines = [
        "",
        "## Tracking the plan",
        "",
        '`tracking = "perfect"` places the AV exactly on its command (the paper\'s setting); `"stanley"` '
        "follows it with a Stanley tracker on the kinematic bicycle model (eq. 1). Errors are the measured "
        "state against the reference of the same step; maxima over each method's complete runs.",
        "",
    ]
    header = ["method", "tracking", "runs", "merged", "AV-caused collisions", *TRACKING_MEASURES.values()]
    rows = [
        [method_label(str(m)), str(mode), *(str(int(r[c])) for c in ("runs", "merged", "av_caused_collisions"))]
        + [fmt(float(r[c]), 4) for c in TRACKING_MEASURES]
        for (m, mode), r in zip(table.index.to_list(), (row for _, row in table.iterrows()))
    ]
    lines += _table(header, rows)
    lines += [
        "",
        f"Limits: steering {veh.get('max_steer_rad', 'n/a')} rad, steering rate "
        f"{trk.get('max_steer_rate_radps', 'n/a')} rad/s (Stanley only), acceleration "
        f"{veh.get('max_accel_mps2', 'n/a')} m/s^2, deceleration {veh.get('max_decel_mps2', 'n/a')} m/s^2.",
    ]
    return lines


CURVATURE_MEASURES = {
    "mean_abs_curvature_1pm": "Mean |curvature| (arc-length weighted) [1/m]",
    "max_abs_curvature_1pm": "Peak |curvature| [1/m]",
    "curvature_sq_integral_1pm": "Bending energy, integral of curvature^2 ds [1/m]",
    "max_jerk_mps3": "Peak jerk, |(lateral, longitudinal)| [m/s^3]",
}


def curvature_over_states(per_state: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Per measure of :data:`CURVATURE_MEASURES`: per method, the median value, the median
    ratio to the quintic of the same start state and the rank distribution (ties within 2 %)."""
    out = {}
    for column in CURVATURE_MEASURES:
        ranks = state_ranks(per_state, column)
        ref = ranks[ranks["method"] == "quintic"].set_index("state")["value"]
        ratio = ranks["value"] / ranks["state"].map(ref)
        table = rank_distribution(ranks)
        table.insert(0, "median", ranks.groupby("method", sort=False)["value"].median())
        table.insert(1, "median_ratio_to_quintic", ratio.groupby(ranks["method"], sort=False).median())
        out[column] = table
    return out


def _curvature_section(data: SweepData) -> list[str]:
    lines = ["", "## Curvature of the trajectory methods (Figs 4-5)", ""]
    per_state, states, single = data.trajectory_states, data.start_states, data.trajectories
    if per_state is None or per_state.empty:
        return lines + [f"No start-state comparison in `{data.trajectories_dir}` (run `rampctl trajectories`)."]
    n = per_state["state"].nunique()
    src = "sweep" if states is not None and (states["source"] == "sweep").any() else "grid"
    skipped = states[states["status"] != "ok"] if states is not None else pd.DataFrame()
    where = (
        "the proposed method's state at each lane-change start of a sweep (`rampctl trajectories --sweep`)"
        if src == "sweep"
        else "a fixed grid (speeds 10-26 m/s; centred, accelerating, braking, turning in, under way)"
    )
    lines.append(
        f"The five methods solve the same lane change (the planner's choice without traffic: end point, "
        f"duration, end speed) from each of {n} start states: {where}"
        + (f"; {len(skipped)} more {'; '.join(sorted(set(skipped['status'])))}" if len(skipped) else "")
        + ". Rank 1 = lowest; two values closer than 2 % of the larger are a tie (ranks count only the "
        "methods clearly better). Bezier is of degree 5 (C2 where it joins straight driving, as the quintic)."
    )
    for column, title in CURVATURE_MEASURES.items():
        table = curvature_over_states(per_state)[column]
        ranks = [c for c in table.columns if c.startswith("rank_")]
        lines += ["", f"**{title}**", ""]
        rows = [
            [
                trajectory_label(str(m)),
                f"{r['median']:.4g}",
                fmt(float(r["median_ratio_to_quintic"]), 3),
                *(str(int(r[c])) for c in ranks),
                str(int(r["tied"])),
                str(int(r["modal_rank"])),
            ]
            for m, r in table.iterrows()
        ]
        lines += _table(
            ["method", "median", "median / quintic", *(f"#{c[5:]}" for c in ranks), "tied", "most often"], rows
        )
    if single is not None and len(single):
        shown = (*CURVATURE_MEASURES, "max_lat_accel_mps2", "length_m", "duration_s")
        cols = [c for c in shown if c in single]
        lines += ["", "From the paper's start alone (the curves of Fig. 4):", ""]
        lines += _table(
            ["method", *cols],
            [[trajectory_label(str(r["method"])), *(f"{r[c]:.4g}" for c in cols)] for _, r in single.iterrows()],
        )
    return lines


def _figure_image(figures: Sequence[FigureNote], name: str) -> list[str]:
    png = next((p for f in figures if f.name == name for p in f.files if p.endswith(".png")), None)
    return ["", f"![{name}]({png})", ""] if png else ["", f"(figure `{name}` not drawn)", ""]


def _bimodality_text(bc: float) -> str:
    if math.isnan(bc):
        return "Bimodality coefficient: not defined (fewer than 4 values or all equal)."
    verdict = "two groups" if bc > BIMODAL_BC else "one group"
    return f"Bimodality coefficient {bc:.2f} ({verdict}; the threshold is {BIMODAL_BC:.3f})."


def _decision_section(data: SweepData, figures: Sequence[FigureNote]) -> list[str]:
    """The paper's decision-time distribution (it gives five numbers) next to ours."""
    t = decision_times_s(data.runs)
    m = Stats.of(t)
    paper = PAPER_DECISION
    lines = [
        "",
        "## Decision time: the paper's distribution and the measured one",
        "",
        "The paper gives five numbers of its decision-time distribution; the measured distribution of the proposed "
        f"method's {m.n} decisions beside them (histogram: Fig. 6, with the paper's range, mean, median and "
        f"mean +- std marked). The decision time is interpolated within the 0.1 s step (where the trigger rule "
        "became true), not a multiple of it. " + _bimodality_text(bimodality_coefficient(t)),
        "",
        f"The threshold is a choice, and the measured times follow from it: {THRESHOLD_PRINCIPLE} It was not "
        "fitted to the paper's distribution; the other parameters that move the decision time are named in the "
        "choices table above (`decision.*`, the IDM and the gap rules).",
        "",
    ]
    rows = [[k, f"{getattr(paper, k):.2f}", fmt(getattr(m, k), 3)] for k in ("mean", "median", "std", "min", "max")]
    lines += _table(["", "paper [s]", "measured [s]"], rows)
    return lines + _figure_image(figures, "fig6_decision_time")


def _distributions_section(per_run: pd.DataFrame, methods: list[str], figures: Sequence[FigureNote]) -> list[str]:
    """Per method and quantity: the spread beyond mean and std, and whether it has two groups."""
    lines = [
        "",
        "## Distributions per method",
        "",
        "A mean and a standard deviation describe one group. Where a method's runs fall into two groups (e.g. "
        "those that merged at once and those that waited for a gap), the table says so: Sarle's bimodality "
        f"coefficient above {BIMODAL_BC:.3f} (that of a uniform distribution). Fig. 12 shows every run.",
    ]
    for column, label in DISTRIBUTIONS:
        lines += ["", f"**{label}**", ""]
        rows = []
        for m in methods:
            v = per_run.loc[per_run["method"] == m, column].astype(float) if column in per_run else pd.Series([])
            v = v[np.isfinite(v)]
            if not len(v):
                continue
            st, bc = Stats.of(v), bimodality_coefficient(v)
            q1, q3 = (float(np.percentile(v, q)) for q in (25, 75))
            two = "n/a" if math.isnan(bc) else ("yes" if bc > BIMODAL_BC else "no")
            rows.append(
                [
                    method_label(m),
                    str(st.n),
                    f"{fmt(st.mean)} +- {fmt(st.std)}",
                    fmt(st.median),
                    f"{fmt(q1)} - {fmt(q3)}",
                    f"{fmt(st.min)} - {fmt(st.max)}",
                    fmt(bc),
                    two,
                ]
            )
        lines += _table(["method", "runs", "mean +- std", "median", "quartiles", "range", "BC", "two groups"], rows)
    return lines + _figure_image(figures, "fig12_distributions")


def _choices_section(data: SweepData) -> list[str]:
    lines = [
        "",
        "## Choices behind the numbers",
        "",
        "Values the paper does not give but the numbers above depend on: the scenario keys (their value in this "
        "sweep; the reason is the comment beside them in the scenario file) and the constants of the code and of "
        "this report. Changing one changes the headline numbers; `docs/paper-mapping.md` has the reasoning.",
        "",
    ]
    rows = [[r["key"], r["value"], r["moves"], r["why"]] for r in choices_table(data.manifest)]
    return lines + _table(["choice", "value", "moves", "why"], rows)


def _figures_section(figures: Sequence[FigureNote]) -> list[str]:
    if not figures:
        return []
    lines = ["", "## Figures", ""]
    for f in figures:
        files = ", ".join(f"`{p}`" for p in f.files) if f.files else "not drawn"
        lines.append(f"- {f.title}: {files}" + (f" ({f.note})" if f.note else ""))
        png = next((p for p in f.files if p.endswith(".png")), None)
        if png:
            lines += ["", f"  ![{f.title}]({png})", ""]
    return lines


def _json_value(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _json_value(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_value(x) for x in v]
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")  # JSON has neither
    return v


@dataclass(frozen=True)
class Report:
    markdown: str
    numbers: dict[str, Any]  # report.json


def build_report(data: SweepData, figures: Sequence[FigureNote] = ()) -> Report:
    from analysis.report_traffic import build_traffic_report, paper_axes_section  # it imports this module

    if data.experiment == "traffic":
        return build_traffic_report(data, figures)
    per_run = run_metrics(data)
    claims = headline_claims(data.runs, data.trajectory_states, per_run[["run_id", "pet_s"]])
    summary = method_summary(per_run, data.methods)
    phases = ttc_phases(data)
    tracking = tracking_table(data.runs)
    lines = _header(data) + _coverage_section(data) + _claims_section(claims) + _choices_section(data)
    lines += _decision_section(data, figures) + _distributions_section(per_run, data.methods, figures)
    lines += _definitions() + _methods_section(summary, data.methods) + _ttc_section(phases)
    lines += _tracking_section(data) + _curvature_section(data) + paper_axes_section(data) + _figures_section(figures)
    numbers = {
        "sweep_dir": str(data.root),
        "claims": [asdict(c) for c in claims],
        "coverage": coverage(data).to_dict(orient="index"),
        "methods": {
            m: {
                f"{g}: {label}" + (f" [{unit}]" if unit else ""): summary.loc[(g, label, unit), m]
                for g, label, unit in summary.index
            }
            for m in data.methods
        },
        "ttc_around_lane_change": phases.to_dict(orient="index"),
        "tracking": {f"{m} / {mode}": tracking.loc[(m, mode)].to_dict() for m, mode in tracking.index.to_list()},
        "curvature_over_start_states": {
            c: t.to_dict(orient="index")
            for c, t in (
                curvature_over_states(data.trajectory_states) if data.trajectory_states is not None else {}
            ).items()
        },
        "choices": choices_table(data.manifest),
        "figures": [asdict(f) for f in figures],
        "notes": 'null: no data (NaN); "inf": never (e.g. no collision course)',
    }
    return Report(markdown="\n".join(lines) + "\n", numbers=_json_value(numbers))


def is_report(path: Path) -> bool:
    """``report.md`` or ``report.json`` beside an earlier ``report.md`` of :func:`write_report`."""
    try:
        with (path.parent / REPORT_FILES[0]).open(encoding="utf-8") as fh:
            return fh.readline().startswith((REPORT_TITLE, TRAFFIC_REPORT_TITLE))
    except (OSError, UnicodeDecodeError):
        return False


def write_report(data: SweepData, figures: Sequence[FigureNote] = ()) -> Path:
    """Write ``report.md`` and ``report.json`` into the sweep directory; returns report.md's path."""
    report = build_report(data, figures)
    md, js = (data.root / name for name in REPORT_FILES)
    write_text_atomic(md, report.markdown)
    write_text_atomic(js, json.dumps(report.numbers, indent=2) + "\n")
    return md
