"""Figs 6-9, over the whole sweep: decision time, TTC to the FV over time, mean speed."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from analysis.figure_spec import figure
from analysis.load import MissingData, SweepData
from analysis.metrics import (
    BIMODAL_BC,
    PAPER_DECISION,
    TTC_CAP_S,
    TTC_SAFE_S,
    Stats,
    bimodality_coefficient,
    decision_times_s,
    mean_speeds_mps,
    ok_runs,
    ttc_profile,
)
from analysis.run_metrics import DISTRIBUTIONS, run_metrics
from analysis.style import PAPER_COLOR, box_and_points, method_color, method_label

PAPER_SPEED_MPS = {"proposed": (22.27, 0.46), "apf": (17.94, 0.14)}  # mean, std
LANE_CHANGE_WINDOW_S = (-3.0, 5.0)
MIN_RUNS_SHOWN = 2  # a mean and std need two runs


def _seed_offsets(runs: pd.DataFrame) -> pd.Series:
    """Trials side by side within +-30 % of the distance spacing, so equal times stay visible."""
    d = np.unique(runs["distance_m"].dropna())
    spacing = float(np.min(np.diff(d))) if d.size > 1 else 1.0
    rank = runs["seed"].rank(method="dense")
    n = max(float(rank.max()), 1.0) if len(runs) else 1.0
    return ((rank - 0.5) / n - 0.5) * 0.6 * spacing


@figure("fig6_decision_time", "Fig. 6: lane-change decision time over the sweep")
def fig6_decision_times(data: SweepData) -> Figure:
    """Histogram of the proposed method's decision times, and decision time against the
    initial distance, against the paper's mean and range."""
    r = ok_runs(data.runs, "proposed")
    t = decision_times_s(data.runs)
    if t.empty:
        raise MissingData("no proposed run reached a lane-change decision")
    s = Stats.of(t)
    step = data.layout.step_s
    fig = Figure(figsize=(10.0, 3.8), layout="constrained")
    ax_h, ax_d = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.4]})
    lo, hi = min(t.min(), PAPER_DECISION.min), max(t.max(), PAPER_DECISION.max)
    bins = np.arange(np.floor(lo / step) * step - step / 2, hi + step, step)  # one bin per step: times are multiples
    ax_h.hist(t, bins=bins, color=method_color("proposed"), alpha=0.8, edgecolor="white")
    p = PAPER_DECISION
    ax_h.axvspan(p.min, p.max, color=PAPER_COLOR, alpha=0.08, label=f"paper: range {p.min}-{p.max} s")
    ax_h.axvline(p.mean, color=PAPER_COLOR, ls="--", lw=1.2, label=f"paper: mean {p.mean} s")
    ax_h.axvline(p.median, color=PAPER_COLOR, ls=":", lw=1.2, label=f"paper: median {p.median} s")
    ax_h.axvline(s.mean, color=method_color("proposed"), lw=1.5, label=f"measured: mean {s.mean:.2f} s")
    ax_h.axvline(s.median, color=method_color("proposed"), lw=1.2, ls=":", label=f"measured: median {s.median:.2f} s")
    top = ax_h.get_ylim()[1]
    ax_h.set_ylim(0, top * 1.3)  # room for the two mean +- std bars
    for y, st, c, who in ((top * 1.2, p, PAPER_COLOR, "paper"), (top * 1.1, s, method_color("proposed"), "measured")):
        std = 0.0 if math.isnan(st.std) else st.std
        ax_h.errorbar(
            st.mean, y, xerr=std, fmt="o", color=c, ms=4, capsize=3, label=f"{who}: mean +- std ({std:.2f} s)"
        )
    ax_h.set_xlabel("decision time [s]")
    ax_h.set_ylabel("runs")
    ax_h.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=7)
    ax_h.set_title(f"Distribution ({s.n} runs, std {s.std:.2f} s)")

    by = r.dropna(subset=["decision_time_s"]).groupby("distance_m")["decision_time_s"]
    ax_d.scatter(
        r["distance_m"] + _seed_offsets(r),
        r["decision_time_s"],
        s=12,
        color=method_color("proposed"),
        alpha=0.5,
        label="one run",
    )
    ax_d.errorbar(
        by.mean().index,
        by.mean(),
        yerr=by.std(ddof=1).fillna(0.0),
        color=method_color("proposed"),
        lw=1.4,
        capsize=2,
        label="mean and std across trials",
    )
    ax_d.axhspan(PAPER_DECISION.min, PAPER_DECISION.max, color=PAPER_COLOR, alpha=0.08, label="paper: range")
    ax_d.axhline(PAPER_DECISION.mean, color=PAPER_COLOR, ls="--", lw=1.2, label="paper: mean")
    ax_d.set_xlabel("initial distance $x_{FV} - x_{AV}$ [m]")
    ax_d.set_ylabel("decision time [s]")
    ax_d.legend(loc="upper right", ncol=2)
    ax_d.set_title("Against the initial distance to the FV")
    fig.suptitle("Fig. 6: lane-change decision time of the proposed method")
    return fig


def _ttc_figure(data: SweepData, align: Literal["start", "lane_change"]) -> Figure:
    prof = ttc_profile(data.steps, data.runs, align=align, step_s=data.layout.step_s)
    prof = prof[prof["n_runs"] >= MIN_RUNS_SHOWN]
    if align == "lane_change":
        prof = prof[prof["t_s"].between(*LANE_CHANGE_WINDOW_S)]
    if prof.empty:
        raise MissingData(
            "no TTC to the FV in two or more runs" + (" that started a lane change" if align == "lane_change" else "")
        )
    fig = Figure(figsize=(9.0, 5.0), layout="constrained")
    ax, ax_n = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    for i, method in enumerate(data.methods):
        p = prof[prof["method"] == method]
        if p.empty:
            continue
        c, z = method_color(method), 3 + len(data.methods) - i  # the first method (proposed) on top
        std = p["ttc_std_s"].fillna(0.0)
        ax.fill_between(
            p["t_s"],
            (p["ttc_mean_s"] - std).clip(lower=0),
            (p["ttc_mean_s"] + std).clip(upper=TTC_CAP_S),
            color=c,
            alpha=0.15,
            lw=0,
        )
        ax.plot(p["t_s"], p["ttc_mean_s"], color=c, lw=1.6, zorder=z, label=f"{method_label(method)}: mean")
        ax_n.plot(p["t_s"], p["n_runs"], color=c, lw=1.2, zorder=z)
    ax.axhline(TTC_SAFE_S, color=PAPER_COLOR, ls="--", lw=1.0, label=f"{TTC_SAFE_S:g} s threshold (paper)")
    if align == "start":
        ax.axvline(PAPER_DECISION.mean, color=PAPER_COLOR, ls=":", lw=1.0, label="paper: mean decision time")
        ax_n.set_xlabel("time since the AV's start [s]")
    else:
        ax.axvline(0.0, color=PAPER_COLOR, ls=":", lw=1.0, label="lane-change start")
        ax_n.set_xlabel("time since the lane-change start [s]")
    ax.set_ylim(0, TTC_CAP_S * 1.05)
    ax.set_ylabel(f"TTC to the FV [s] (capped at {TTC_CAP_S:g} s)")
    ax.legend(
        handles=[*ax.get_legend_handles_labels()[0], Patch(color="#999999", alpha=0.3, label="+-1 std")],
        loc="lower right",
        ncol=2,
    )
    ax_n.set_ylabel("runs")
    ax_n.set_ylim(bottom=0)
    return fig


@figure("fig7_ttc_from_start", "Fig. 7: TTC to the FV from the AV's start, mean and std")
def fig7_ttc_from_start(data: SweepData) -> Figure:
    fig = _ttc_figure(data, "start")
    fig.suptitle("Fig. 7: 2-D TTC to the FV over time, mean and std across runs (inf counted as the cap)")
    return fig


@figure("fig8_ttc_from_lane_change", "Fig. 8: TTC to the FV around the lane-change start, mean and std")
def fig8_ttc_from_lane_change(data: SweepData) -> Figure:
    fig = _ttc_figure(data, "lane_change")
    fig.suptitle("Fig. 8: 2-D TTC to the FV around the lane-change start, mean and std across runs")
    return fig


@figure("fig9_mean_speed", "Fig. 9: mean AV speed per method")
def fig9_mean_speed(data: SweepData) -> Figure:
    """Each run's mean AV speed per method (box and points, the paper's mean and std
    beside), and against the initial distance."""
    methods = [m for m in data.methods if len(mean_speeds_mps(data.runs, m))]
    if not methods:
        raise MissingData("no complete run")
    fig = Figure(figsize=(10.0, 4.0), layout="constrained")
    ax_b, ax_d = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.4]})
    values = [mean_speeds_mps(data.runs, m).to_numpy() for m in methods]
    rng = np.random.default_rng(0)  # fixed jitter: the same sweep gives the same picture
    box_and_points(ax_b, values, [method_color(m) for m in methods], rng=rng)
    for i, (m, v) in enumerate(zip(methods, values)):
        ax_b.errorbar(
            i + 0.38, v.mean(), yerr=v.std(ddof=1) if v.size > 1 else 0, fmt="o", color=method_color(m), ms=5, capsize=3
        )
        if m in PAPER_SPEED_MPS:
            paper_mean, paper_std = PAPER_SPEED_MPS[m]
            ax_b.errorbar(i + 0.5, paper_mean, yerr=paper_std, fmt="D", color=PAPER_COLOR, ms=5, capsize=3)
    ax_b.errorbar([], [], yerr=[], fmt="o", color="#555555", capsize=3, label="measured mean and std")
    ax_b.errorbar([], [], yerr=[], fmt="D", color=PAPER_COLOR, capsize=3, label="paper mean and std")
    ax_b.set_xticks(range(len(methods)), [method_label(m) for m in methods], rotation=20, ha="right")
    ax_b.set_xlim(-0.6, len(methods) - 0.3)
    ax_b.set_ylabel("mean AV speed of a run [m/s]")
    ax_b.legend(loc="upper center", bbox_to_anchor=(0.5, -0.3), ncol=2)
    ax_b.grid(axis="x", visible=False)
    ax_b.set_title("Per method")
    for m in methods:
        by = ok_runs(data.runs, m).groupby("distance_m")["mean_speed_mps"]
        mean, std = by.mean(), by.std(ddof=1).fillna(0.0)
        ax_d.plot(mean.index, mean, color=method_color(m), lw=1.5, marker="o", ms=3, label=method_label(m))
        ax_d.fill_between(mean.index, mean - std, mean + std, color=method_color(m), alpha=0.15, lw=0)
    ax_d.set_xlabel("initial distance $x_{FV} - x_{AV}$ [m]")
    ax_d.set_ylabel("mean AV speed [m/s]")
    ax_d.legend(loc="lower right")
    ax_d.set_title("Against the initial distance to the FV (band: +-1 std across trials)")
    fig.suptitle("Fig. 9: mean AV speed, proposed against APF and SUMO's own lane change (one-step and continuous)")
    return fig


@figure(
    "fig12_distributions",
    "Distributions per method: mean speed, decision time, lane-change start and duration, PET (not in the paper)",
)
def fig12_distributions(data: SweepData) -> Figure:
    """Per method and quantity, every run (points) and the density (violins) where the
    mean and std would hide two groups; "two groups" marks a bimodality coefficient above 5/9."""
    per_run = run_metrics(data)
    if per_run.empty:
        raise MissingData("no complete run")
    fig = Figure(figsize=(15.0, 4.2), layout="constrained")
    axes = fig.subplots(1, len(DISTRIBUTIONS))
    rng = np.random.default_rng(0)  # fixed jitter
    for ax, (column, label) in zip(axes, DISTRIBUTIONS):
        shown = []
        for m in data.methods:
            v = per_run.loc[per_run["method"] == m, column].astype(float).to_numpy()
            v = v[np.isfinite(v)]
            if v.size:
                shown.append((m, v))
        for i, (m, v) in enumerate(shown):
            c = method_color(m)
            if v.size >= 2 and np.ptp(v) > 0:
                parts = ax.violinplot([v], positions=[i], widths=0.8, showextrema=False)
                for body in parts["bodies"]:
                    body.set(facecolor=c, edgecolor=c, alpha=0.3)
            ax.scatter(i + rng.uniform(-0.12, 0.12, v.size), v, s=6, color=c, alpha=0.7, zorder=3)
            ax.plot([i - 0.25, i + 0.25], [np.median(v)] * 2, color="black", lw=1.2, zorder=4)
            bc = bimodality_coefficient(v)
            if bc > BIMODAL_BC:
                ax.annotate("two groups", (i, float(v.max())), xytext=(0, 4), textcoords="offset points",
                            ha="center", fontsize=7)  # fmt: skip
        if column == "decision_time_s":
            ax.axhspan(PAPER_DECISION.min, PAPER_DECISION.max, color=PAPER_COLOR, alpha=0.08, label="paper: range")
            ax.axhline(PAPER_DECISION.mean, color=PAPER_COLOR, ls="--", lw=1.0, label="paper: mean")
            ax.legend(loc="upper right", fontsize=7)
        ax.set_xticks(range(len(shown)), [method_label(m) for m, _ in shown], rotation=30, ha="right")
        ax.set_xlim(-0.6, max(len(shown), 1) - 0.4)
        ax.set_title(label)
        ax.grid(axis="x", visible=False)
    fig.suptitle("Distributions per method: every run (points), density (violins), median (bar)")
    return fig
