"""The traffic around the AV, which the paper does not show: a time-space diagram of one
run per method, and the delay and braking of the vehicles behind the AV."""

from __future__ import annotations

from itertools import cycle

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from analysis.figure_spec import figure
from analysis.load import MissingData, SweepData, representative_run
from analysis.metrics import ROAD_END_MARGIN_M
from analysis.style import PAPER_COLOR, VEHICLE_COLORS, box_and_points, method_color, method_label
from analysis.traffic import HARD_BRAKE_MPS2, follower_metrics, followers, time_space
from controller.domain.ids import AV_ID

SPEED_CMAP = "viridis"
# for the vehicles around the AV: no red, which is the AV's
OTHER_COLORS = ("#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#17becf", "#bcbd22", "#7f7f7f", "#e377c2")


def comparable_runs(data: SweepData) -> dict[str, str]:
    """One complete run per method, all at the same (distance, seed) when the sweep has
    one: the proposed method's representative run decides which."""
    methods = [m for m in data.methods if (data.ok_runs["method"] == m).any()]
    if not methods:
        raise MissingData("no complete run")
    lead = representative_run(data, methods[0])
    point = data.runs.set_index("run_id").loc[lead, ["distance_m", "seed"]]
    ok = data.ok_runs
    chosen = {}
    for m in methods:
        same = ok[(ok["method"] == m) & (ok["distance_m"] == point["distance_m"]) & (ok["seed"] == point["seed"])]
        chosen[m] = str(same["run_id"].iloc[0]) if len(same) else representative_run(data, m)
    return chosen


def draw_time_space(ax: Axes, ts: pd.DataFrame, norm: Normalize) -> LineCollection:
    """x(t) of every vehicle coloured by speed; the AV on top in its own colour."""
    segments: list[np.ndarray] = []
    speeds: list[float] = []
    for vid, v in ts.groupby("vehicle_id", sort=False):
        if vid == AV_ID or len(v) < 2:
            continue
        pts = v[["t_rel_s", "x_m"]].to_numpy()
        segments.extend(np.stack([pts[:-1], pts[1:]], axis=1))
        speeds.extend(v["speed_mps"].to_numpy()[:-1])
    lc = LineCollection(segments, cmap=SPEED_CMAP, norm=norm, linewidths=1.2)
    lc.set_array(np.asarray(speeds))
    ax.add_collection(lc)
    av = ts[ts["vehicle_id"] == AV_ID]
    ax.plot(av["t_rel_s"], av["x_m"], color="black", lw=3.2, zorder=3)
    ax.plot(av["t_rel_s"], av["x_m"], color=VEHICLE_COLORS["av"], lw=1.8, zorder=4)
    ax.autoscale_view()
    return lc


@figure("fig10_time_space", "Time-space diagram of one run per method (not in the paper)")
def fig10_time_space(data: SweepData) -> Figure:
    runs = comparable_runs(data)
    fcd = data.fcd
    frames = {m: time_space(fcd, rid) for m, rid in runs.items()}
    if all(f.empty for f in frames.values()):
        raise MissingData("no FCD output in the chosen runs")
    vmax = max(float(f["speed_mps"].max()) for f in frames.values() if len(f))
    norm = Normalize(0.0, max(vmax, 1.0))
    fig = Figure(figsize=(4.0 * len(runs) + 1.0, 4.2), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(runs), sharey=True))
    lc = None
    for ax, (m, rid) in zip(axes, runs.items()):
        if frames[m].empty:
            continue
        lc = draw_time_space(ax, frames[m], norm)
        ax.axhline(data.layout.road.ramp_length_m, color=PAPER_COLOR, ls="--", lw=0.8)
        ax.set_title(f"{method_label(m)}: {rid}", color=method_color(m))
        ax.set_xlabel("time since the AV's start [s]")
        ax.set_xlim(left=0)
        ax.set_ylim(0, data.layout.road.main_length_m)
    axes[0].set_ylabel("x along the road [m] (dashed: ramp end)")
    axes[0].legend(
        handles=[
            Line2D([], [], color=VEHICLE_COLORS["av"], lw=1.8, label="AV"),
            Line2D([], [], color="#3b528b", lw=1.2, label="other vehicles (colour: speed)"),
        ],
        loc="upper left",
    )
    if lc is not None:
        fig.colorbar(lc, ax=axes.tolist(), label="speed [m/s]")
    fig.suptitle("Time-space diagram, both lanes (same initial distance and seed for every method)")
    return fig


@figure("fig11_traffic_behind", "Delay and braking of the vehicles behind the AV (not in the paper)")
def fig11_traffic_behind(data: SweepData) -> Figure:
    follow = followers(data.fcd, step_s=data.layout.step_s)
    per_run = follower_metrics(follow, data.tripinfo, data.ok_runs["run_id"]).merge(
        data.ok_runs[["run_id", "method"]], on="run_id"
    )
    per_run = per_run[per_run["followers"] > 0]
    if per_run.empty:
        raise MissingData("no vehicle behind the AV in any run's FCD")
    methods = [m for m in data.methods if (per_run["method"] == m).any()]
    fig = Figure(figsize=(10.0, 3.8), layout="constrained")
    axes = fig.subplots(1, 2)
    panels = (
        ("followers_time_lost_s", "time lost by the vehicles behind, per run [s]", "Delay"),
        ("followers_min_accel_mps2", "hardest braking of a vehicle behind [m/s$^2$]", "Braking"),
    )
    rng = np.random.default_rng(0)
    for ax, (col, ylabel, title) in zip(axes, panels):
        values = [per_run.loc[per_run["method"] == m, col].dropna().to_numpy() for m in methods]
        box_and_points(ax, values, [method_color(m) for m in methods], rng=rng)
        ax.set_xticks(range(len(methods)), [method_label(m) for m in methods])
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.grid(axis="x", visible=False)
    axes[1].axhline(
        HARD_BRAKE_MPS2, color=PAPER_COLOR, ls="--", lw=1.0, label=f"hard braking ({HARD_BRAKE_MPS2:g} m/s$^2$)"
    )
    axes[1].legend(loc="lower right")
    fig.suptitle(
        "Vehicles behind the AV (from SUMO's FCD): time lost against their speed when first seen, and hardest braking"
    )
    return fig


def follower_speeds(data: SweepData) -> Figure:
    """Speed over time of every vehicle behind the AV in one comparable run per method
    (the AV in its colour, without the road-end step where SUMO stops it): who slowed down, and when."""
    runs = comparable_runs(data)
    follow = followers(data.fcd, step_s=data.layout.step_s)
    fcd = data.fcd
    follow = follow[follow["run_id"].isin(list(runs.values()))]
    colors = dict(zip(sorted(follow["vehicle_id"].unique()), cycle(OTHER_COLORS)))  # a vehicle keeps its colour
    fig = Figure(figsize=(4.0 * len(runs), 3.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(runs), sharey=True))
    for ax, (m, rid) in zip(axes, runs.items()):
        ts = time_space(fcd, rid)
        ids = follow.loc[follow["run_id"] == rid, "vehicle_id"]
        for vid, v in ts[ts["vehicle_id"].isin(ids)].groupby("vehicle_id"):
            ax.plot(v["t_rel_s"], v["speed_mps"], lw=1.0, color=colors[vid], label=str(vid))
        av = ts[(ts["vehicle_id"] == AV_ID) & (ts["x_m"] < data.layout.road.main_length_m - ROAD_END_MARGIN_M)]
        ax.plot(av["t_rel_s"], av["speed_mps"], color=VEHICLE_COLORS["av"], lw=2.2, label="AV")
        ax.set_title(f"{method_label(m)}: {rid}", color=method_color(m))
        ax.set_xlabel("time since the AV's start [s]")
        ax.legend(loc="lower left", ncol=2, fontsize=7)
    axes[0].set_ylabel("speed [m/s]")
    fig.suptitle("Speeds of the vehicles behind the AV (and the AV)")
    return fig
