"""Figs 2-3: one proposed run's lane change on the road with its candidate curves, and
the losses of its first plan: U_yx over the end distance x_e, the others over the (x_e, T)
candidates (each x_e with its own durations, the kinematic band)."""

from __future__ import annotations

import json
import math
from typing import Any, cast

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from analysis.figure_spec import figure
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


@figure("fig2_trajectory", "Fig. 2: trajectory on the road with the candidate curves")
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


def _grid(cands: pd.DataFrame, column: str) -> np.ndarray:
    """A column of the candidate table as an (M, N) array; row m is one end distance x_e(m)
    and its durations T(m, n), which depend on m (the kinematic band)."""
    table = cands.pivot(index="m", columns="n", values=column).sort_index().sort_index(axis=1)
    grid: np.ndarray = table.to_numpy(float)
    return grid


def _norm(z: np.ndarray) -> Normalize:
    """Log scale when the values span more than two decades (U_risk near a vehicle)."""
    finite = z[np.isfinite(z)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if lo > 0 and hi / lo > 100:
        return LogNorm(lo, hi)
    return Normalize(lo, hi if hi > lo else lo + 1.0)


def _excess(z: np.ndarray) -> np.ndarray:
    """z minus its minimum, floored at 1e-6 of the range so that a log scale shows it."""
    finite = z[np.isfinite(z)]
    if not finite.size:
        return z
    excess = z - finite.min()
    floored: np.ndarray = np.maximum(excess, 1e-6 * max(float(excess[np.isfinite(excess)].max()), 1e-12))
    return floored


def _planner_weights(data: SweepData, run_id: str) -> dict[str, float]:
    """The run's U_yx weights (scenario.json), empty when the run has none recorded."""
    try:
        planner = json.loads((data.run_dir(run_id) / "scenario.json").read_text(encoding="utf-8")).get("planner", {})
    except (OSError, ValueError):
        return {}
    return {k: float(planner[k]) for k in ("w_yx_1", "w_yx_2", "w_yx_3") if k in planner}


def _u_yx_curve(ax: Axes, cands: pd.DataFrame, weights: dict[str, float], chosen: pd.DataFrame) -> None:
    """U_yx depends on the end distance only (the paper's S_y-x(m)): a curve, with its three
    weighted terms when the run recorded them."""
    per_m = cands.sort_values("m").groupby("m").first()
    ax.plot(per_m["x_end_m"], per_m["U_yx"], color="black", lw=1.6, marker="o", ms=3, label="$U_{y-x}$", zorder=3)
    terms = (
        ("I_yx_1", "w_yx_1", "arc length"),
        ("I_yx_2", "w_yx_2", "curvature"),
        ("I_yx_3", "w_yx_3", "its variation"),
    )
    for (col, key, label), color in zip(terms, ("#1f77b4", "#2ca02c", "#9467bd")):
        if col in per_m and key in weights:
            ax.plot(per_m["x_end_m"], weights[key] * per_m[col], color=color, lw=1.0, label=f"{label} (weighted)")
    i = int(np.argmin(per_m["U_yx"].to_numpy()))
    x_min, u_min = float(per_m["x_end_m"].iloc[i]), float(per_m["U_yx"].iloc[i])
    ax.scatter([x_min], [u_min], marker="v", s=60, color="black", zorder=4)
    ax.annotate(
        f"min at {x_min:.0f} m", (x_min, u_min), xytext=(0, 8), textcoords="offset points", ha="center", fontsize=7
    )
    if len(chosen):
        ax.axvline(float(chosen["x_end_m"].iloc[0]), color="#d62728", lw=0.8, ls="--", label="chosen $x_e$")
    ax.set_ylabel("[-]")
    ax.legend(fontsize=6, loc="upper center", ncol=2)


@figure("fig3_loss_landscapes", "Fig. 3: loss landscapes U_yx, U_xt, U_risk, U_total")
def fig3_loss_landscapes(data: SweepData) -> Figure:
    """U_yx over x_e, and U_xt, U_risk, U_total of every candidate of the first plan over (x_e, T)."""
    run_id = representative_run(data, "proposed", needs=(rundir.CANDIDATES,))
    cands = data.run_table(run_id, "candidates")
    if cands is None or cands.empty:
        raise MissingData(f"{run_id}: candidates.parquet is empty")
    feasible = cands["feasible"].astype(bool)
    best = cands[feasible].nsmallest(1, "U_total")
    x, t = _grid(cands, "x_end_m"), _grid(cands, "t_end_s")
    fig = Figure(figsize=(10.0, 7.0), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    _u_yx_curve(axes[0, 0], cands, _planner_weights(data, run_id), best)
    axes[0, 0].set_title(LOSS_TERMS[0][1])
    for ax, (col, title) in zip(axes.ravel()[1:], LOSS_TERMS[1:]):
        z, label = _grid(cands, col), f"{col} [-]"
        if col in ("U_risk", "U_total"):  # a few candidates close to a vehicle would flatten the rest
            z, label = _excess(z), f"{col} - its minimum [-] (log)"
        mesh = ax.pcolormesh(x, t, np.ma.masked_invalid(z), shading="nearest", cmap="viridis", norm=_norm(z))
        fig.colorbar(mesh, ax=ax, label=label)
        ok = cands[feasible]
        ax.scatter(ok["x_end_m"], ok["t_end_s"], s=5, facecolor="none", edgecolor="white", lw=0.4, alpha=0.8, zorder=4)
        if len(best):
            ax.scatter(best["x_end_m"], best["t_end_s"], marker="*", s=160, color="white", edgecolor="black", zorder=5)
        ax.set_title(title)
        ax.set_ylabel("$T$: lane-change duration [s]")
        ax.grid(False)
    for ax in axes[1]:
        ax.set_xlabel("$x_e$: lane-change length [m]")
    n_ok = int(feasible.sum())
    fig.suptitle(
        f"Fig. 3: loss landscapes of the first plan of run {run_id}\n"
        f"{len(cands)} candidates: each x_e with the durations T its kinematics allow; "
        f"{n_ok} feasible (white rings); star: the chosen one"
    )
    return fig
