"""Figs 2-3: one proposed run's lane change on the road with its candidate curves, and
the loss landscapes of its first plan over the (x_e, T) candidates."""

from __future__ import annotations

import math
from typing import Any, cast

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from analysis.load import MissingData, SweepData, representative_run
from analysis.style import LANE_COLORS, VEHICLE_COLORS
from controller.domain.road import RoadGeometry
from controller.run import rundir

MARK_EVERY_S = 1.0  # vehicle markers along the trajectories
LOSS_TERMS = (
    ("U_yx", "$U_{y-x}$: lateral smoothness"),
    ("U_xt", "$U_{x-t}$: longitudinal speed and smoothness"),
    ("U_risk", "$U_{risk}$: risk field (RV, FV)"),
    ("U_total", "$U_{total}$: weighted sum (eq. 8)"),
)


def draw_road(ax: Axes, road: RoadGeometry) -> None:
    """Main lane (blue) over its whole length, ramp lane (green) beside it (on its right,
    below) up to the ramp end."""
    main, ramp = road.main, road.ramp
    for name, lane in (("main", main), ("ramp", ramp)):
        y, w, length = lane.centre_y_m, lane.width_m, lane.end_x_m
        ax.add_patch(Rectangle((0.0, y - w / 2), length, w, facecolor=LANE_COLORS[name], edgecolor="none", zorder=0))
        ax.plot([0, length], [y, y], color="white", lw=0.8, ls=(0, (6, 6)), zorder=0.5)
    top, bottom = main.centre_y_m + main.width_m / 2, ramp.centre_y_m - ramp.width_m / 2
    edge_kw: dict[str, Any] = {"color": "#555555", "lw": 1.0, "zorder": 0.6}
    ax.plot([0, road.main_length_m], [top] * 2, **edge_kw)
    ax.plot([0, road.ramp_length_m], [bottom] * 2, **edge_kw)
    ax.plot([road.ramp_length_m] * 2, [bottom, road.lane_line_y_m], **edge_kw)
    ax.plot([road.ramp_length_m, road.main_length_m], [road.lane_line_y_m] * 2, **edge_kw)
    ax.plot([0, road.ramp_length_m], [road.lane_line_y_m] * 2, color="#888888", lw=0.8, ls="--", zorder=0.6)
    ax.text(road.ramp_length_m, bottom - 0.4, "ramp end", ha="center", va="top", fontsize=7, color="#555555")


def _example_run(data: SweepData) -> str:
    """A proposed run with its candidate curves if any has them, else any proposed run."""
    for needs in ((rundir.CANDIDATE_PATHS,), (rundir.CANDIDATES,), ()):
        try:
            return representative_run(data, "proposed", needs=needs)
        except MissingData:
            continue
    raise MissingData("no complete proposed run")


def fig2_trajectory(data: SweepData) -> Figure:
    """The AV's lane change on the road, its first plan's candidate curves, AV/FV/RV markers."""
    run_id = _example_run(data)
    steps = cast(pd.DataFrame, data.run_table(run_id, "steps")).sort_values("t_rel_s")  # complete runs have it
    paths = data.run_table(run_id, "candidate_paths")  # absent in runs made before it was recorded
    paths = paths if paths is not None else pd.DataFrame(columns=["m", "n", "x_m", "y_m", "feasible", "chosen"])
    layout = data.layout
    run = data.runs.set_index("run_id").loc[run_id]

    fig = Figure(figsize=(10.0, 3.8), layout="constrained")
    ax = fig.add_subplot()
    draw_road(ax, layout.road)
    handles = []
    if len(paths):
        for (_, _), c in paths.groupby(["m", "n"], sort=False):
            feasible = bool(c["feasible"].iloc[0])
            ax.plot(
                c["x_m"],
                c["y_m"],
                lw=0.5,
                zorder=1,
                color="#6b6b6b" if feasible else "#e8a0a0",
                alpha=0.5 if feasible else 0.25,
            )
        chosen = paths[paths["chosen"]]
        if len(chosen):
            ax.plot(chosen["x_m"], chosen["y_m"], color="black", lw=1.1, ls="--", zorder=4.5)
        handles += [
            Line2D([], [], color="#6b6b6b", lw=0.8, label="feasible candidates"),
            Line2D([], [], color="#e8a0a0", lw=0.8, label="infeasible candidates"),
            Line2D([], [], color="black", lw=1.2, ls="--", label="chosen candidate"),
        ]
    ax.plot(steps["av_x_m"], steps["av_y_m"], color=VEHICLE_COLORS["av"], lw=2.0, zorder=4)
    handles.append(Line2D([], [], color=VEHICLE_COLORS["av"], lw=2.0, label="AV trajectory"))

    every = max(1, round(MARK_EVERY_S / layout.step_s))
    marks = steps.iloc[::every]
    for tag, marker, label in (("av", "o", "AV"), ("fv", "s", "FV"), ("rv", "s", "RV")):
        m = marks.dropna(subset=[f"{tag}_x_m"])
        ax.scatter(
            m[f"{tag}_x_m"],
            m[f"{tag}_y_m"],
            marker=marker,
            s=28,
            zorder=5,
            color=VEHICLE_COLORS[tag],
            edgecolor="black",
            linewidth=0.5,
        )
        handles.append(
            Line2D(
                [],
                [],
                marker=marker,
                ls="",
                color=VEHICLE_COLORS[tag],
                markeredgecolor="black",
                markeredgewidth=0.5,
                label=f"{label} every {MARK_EVERY_S:g} s",
            )
        )
    for t, x, y in zip(marks["t_rel_s"], marks["av_x_m"], marks["av_y_m"]):
        ax.annotate(
            f"{t:g}",
            (x, y),
            xytext=(0, -9),
            textcoords="offset points",
            ha="center",
            fontsize=6,
            color=VEHICLE_COLORS["av"],
        )
    for key, marker, label in (
        ("decision_time_s", "*", "decision"),
        ("lane_change_start_s", ">", "lane change starts"),
        ("lane_change_end_s", "|", "lane change ends"),
    ):
        t = float(cast(float, run.get(key, math.nan)))
        hit = steps[np.isclose(steps["t_rel_s"], t)] if math.isfinite(t) else steps.iloc[0:0]
        if len(hit):
            ax.scatter(hit["av_x_m"], hit["av_y_m"], marker=marker, s=80, color="black", zorder=6)
            handles.append(
                Line2D([], [], marker=marker, ls="", color="black", markersize=8, label=f"{label} ({t:.1f} s)")
            )
    road = layout.road
    ax.set_xlim(0, road.main_length_m)
    ax.set_ylim(road.ramp_lane_y_m - road.ramp.width_m / 2 - 1.2, road.main_lane_y_m + road.main.width_m / 2 + 0.8)
    ax.grid(False)
    ax.set_xlabel("x along the road [m]")
    ax.set_ylabel("y [m]")
    note = "" if len(paths) else " (candidate curves not recorded for this run)"
    ax.set_title(
        f"Fig. 2: the AV's merge, run {run_id}, initial distance FV - AV {run['distance_m']:g} m{note}\n"
        "positions are front bumpers; AV labels: time since its start [s]"
    )
    fig.legend(handles=handles, loc="outside lower center", ncol=4)
    return fig


def _grid(cands: pd.DataFrame, column: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    table = cands.pivot(index="t_end_s", columns="x_end_m", values=column).sort_index().sort_index(axis=1)
    return table.columns.to_numpy(float), table.index.to_numpy(float), table.to_numpy(float)


def _norm(z: np.ndarray) -> Normalize:
    """Log scale when the values span more than two decades (U_risk near a vehicle)."""
    finite = z[np.isfinite(z)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if lo > 0 and hi / lo > 100:
        return LogNorm(lo, hi)
    return Normalize(lo, hi if hi > lo else lo + 1.0)


def _spacing(v: np.ndarray) -> float:
    return float(np.min(np.diff(v))) if v.size > 1 else 1.0


def _outline_cells(ax: Axes, cells: pd.DataFrame, *, dx: float, dt: float) -> None:
    """White frames around the feasible candidates' cells: the landscape stays readable."""
    for x, t in zip(cells["x_end_m"], cells["t_end_s"]):
        ax.add_patch(Rectangle((x - dx / 2, t - dt / 2), dx, dt, fill=False, edgecolor="white", lw=1.0, zorder=4))


def fig3_loss_landscapes(data: SweepData) -> Figure:
    """U_yx, U_xt, U_risk, U_total of every candidate of the first plan, over (x_e, T)."""
    run_id = representative_run(data, "proposed", needs=(rundir.CANDIDATES,))
    cands = data.run_table(run_id, "candidates")
    if cands is None or cands.empty:
        raise MissingData(f"{run_id}: candidates.parquet is empty")
    feasible = cands["feasible"].astype(bool)
    best = cands[feasible].nsmallest(1, "U_total")
    fig = Figure(figsize=(10.0, 7.0), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True, sharey=True)
    for ax, (col, title) in zip(axes.ravel(), LOSS_TERMS):
        x, t, z = _grid(cands, col)
        zm = np.ma.masked_invalid(z)
        mesh = ax.pcolormesh(x, t, zm, shading="nearest", cmap="viridis", norm=_norm(z))
        fig.colorbar(mesh, ax=ax, label=f"{col} [-]")
        _outline_cells(ax, cands[feasible], dx=_spacing(x), dt=_spacing(t))
        if len(best):
            ax.scatter(best["x_end_m"], best["t_end_s"], marker="*", s=160, color="white", edgecolor="black", zorder=5)
        ax.set_title(title)
        ax.grid(False)
    for ax in axes[1]:
        ax.set_xlabel("$x_e$: lane-change length [m]")
    for ax in axes[:, 0]:
        ax.set_ylabel("$T$: lane-change duration [s]")
    n_ok = int(feasible.sum())
    fig.suptitle(
        f"Fig. 3: loss landscapes of the first plan of run {run_id}\n"
        f"{len(cands)} candidates (x_e, T), {n_ok} feasible (white frames); star: the chosen one"
    )
    return fig
