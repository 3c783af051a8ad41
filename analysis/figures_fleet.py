"""The traffic experiment's figures (docs/traffic.md): flow-delay and flow-throughput curves per
method and AV share with 95 % confidence intervals over the seeds, the speed field of the merge
area, and conflicts against flow. Each takes the loaded sweep (:mod:`analysis.traffic_study`)."""

from __future__ import annotations

from itertools import cycle

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from analysis.figure_spec import figure
from analysis.load import MissingData, SweepData
from analysis.style import PAPER_COLOR, method_color
from analysis.traffic_study import (
    FLOW_AXIS,
    NO_AVS,
    SHARE_AXIS,
    cell_keys,
    groups,
    representative_runs,
    speed_field,
    traffic_cells,
    traffic_runs,
)

SPEED_CMAP = "RdYlGn"
NO_AVS_COLOR = "#555555"
_MARKERS = ("o", "s", "^", "D", "v")


def _styles(data: SweepData) -> dict[str, tuple[str, str, str]]:
    """group -> (colour, line style, marker): colour by method, line style by share."""
    runs = traffic_runs(data)
    shares = sorted(s for s in runs[SHARE_AXIS].unique() if s > 0)
    dashes = dict(zip(shares, cycle(("-", "--", ":", "-."))))
    marks = dict(zip(shares, cycle(_MARKERS)))
    out = {}
    for g in groups(data):
        row = runs[runs["group"] == g].iloc[0]
        share = float(row[SHARE_AXIS])
        if g == NO_AVS:
            out[g] = (NO_AVS_COLOR, "-", "x")
        else:
            out[g] = (method_color(str(row["method"])), dashes[share], marks[share])
    return out


def _curves(ax: Axes, data: SweepData, cells: pd.DataFrame, value: str, *, scale: float = 1.0) -> None:
    """``value`` against the main flow, one line per group (other axes: one line per value)."""
    styles = _styles(data)
    frame = cells[value].reset_index()
    others = [k for k in cell_keys(data) if k not in (FLOW_AXIS, "group")]
    for (g, *rest), part in frame.groupby(["group", *others], sort=False):
        color, ls, marker = styles[str(g)]
        part = part.sort_values(FLOW_AXIS)
        label = str(g) + "".join(f", {k}={v:g}" if isinstance(v, float) else f", {k}={v}" for k, v in zip(others, rest))
        ax.errorbar(
            part[FLOW_AXIS],
            part["mean"] * scale,
            yerr=(part["ci95"] * scale).fillna(0.0),
            color=color,
            ls=ls,
            marker=marker,
            ms=4,
            capsize=3,
            lw=1.3,
            label=label,
        )
    ax.set_xlabel("main flow [veh/h]")


def _ci_note(data: SweepData) -> str:
    n = traffic_runs(data).groupby(cell_keys(data)).size()
    return (
        f"mean over {n.min()}-{n.max()} seeds, bars: 95 % CI"
        if n.min() != n.max()
        else f"mean over {n.min()} seeds, bars: 95 % CI"
    )


def _flow_panels(
    data: SweepData, panels: tuple[tuple[str, str, str, float], ...], title: str, *, extra: int = 0
) -> tuple[Figure, np.ndarray]:
    """One panel per (value, panel title, y label, scale) against the main flow, ``extra`` empty
    panels after them; the legend in the first, the seeds and the interval in the title."""
    cells = traffic_cells(data)
    fig = Figure(figsize=(5.0 * (len(panels) + extra), 3.9), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(panels) + extra))
    for ax, (value, panel_title, ylabel, scale) in zip(axes, panels):
        _curves(ax, data, cells, value, scale=scale)
        ax.set_title(panel_title)
        ax.set_ylabel(ylabel)
    axes[0].legend(loc="upper left")
    fig.suptitle(f"{title} ({_ci_note(data)})")
    return fig, axes


@figure("traffic_delay", "Delay of main-lane and ramp vehicles against main flow", experiment="traffic")
def fig_traffic_delay(data: SweepData) -> Figure:
    delay = "delay: mean time loss per vehicle [s]"
    fig, _ = _flow_panels(
        data,
        (
            ("main_delay_s_per_veh", "Main-lane vehicles", delay, 1.0),
            ("ramp_delay_s_per_veh", "Ramp vehicles (humans and AVs)", delay, 1.0),
        ),
        "Delay against main flow: SUMO's tripinfo timeLoss of the trips ending in the window",
    )
    return fig


@figure("traffic_throughput", "Throughput against main flow and inflow", experiment="traffic")
def fig_traffic_throughput(data: SweepData) -> Figure:
    fig, axes = _flow_panels(
        data,
        (("throughput_veh_per_h", "Throughput", "throughput at the downstream loop [veh/h]", 1.0),),
        "Throughput against main flow at SUMO's downstream induction loop",
        extra=1,
    )
    runs = traffic_runs(data)
    lo, hi = float(runs["inflow_veh_per_h"].min()), float(runs["inflow_veh_per_h"].max())
    styles = _styles(data)
    for g, part in runs.groupby("group", sort=False):
        color, _, marker = styles[str(g)]
        axes[1].scatter(part["inflow_veh_per_h"], part["throughput_veh_per_h"], color=color, marker=marker, s=16)
    axes[1].plot([lo, hi], [lo, hi], color=PAPER_COLOR, lw=0.8, ls="--", label="throughput = inflow")
    axes[1].plot([lo, hi], [0.9 * lo, 0.9 * hi], color=PAPER_COLOR, lw=0.6, ls=":", label="-10 %")
    axes[1].set_xlabel("inflow: vehicles entering the road [veh/h]")
    axes[1].set_ylabel("throughput [veh/h]")
    axes[1].set_title("Each run: what came in against what got through")
    axes[1].legend(loc="upper left")
    return fig


@figure("traffic_conflicts", "Conflicts (TTC) and collisions against main flow", experiment="traffic")
def fig_traffic_conflicts(data: SweepData) -> Figure:
    runs = traffic_runs(data)
    per_h = 3600.0 / float(runs["measure_s"].iloc[0])
    caused = int(runs["av_caused_collisions"].sum())
    fig, axes = _flow_panels(
        data,
        (
            ("ssm_conflicts", "SUMO's SSM, every vehicle: TTC below the threshold", "conflicts per hour", per_h),
            ("av_ttc_conflicts", "The AVs' 2-D TTC below the threshold", "(AV, vehicle) pairs per hour", per_h),
            ("collisions", f"Collisions involving an AV ({caused} caused by one)", "collisions per run", 1.0),
        ),
        "Conflicts against main flow",
    )
    for ax in axes:  # counts: from 0, and a visible axis when every run had none
        ax.set_ylim(0.0, max(ax.get_ylim()[1], 1.0))
    return fig


@figure("traffic_speed_field", "Time-space speed field of the merge area, one run per group", experiment="traffic")
def fig_traffic_speed_field(data: SweepData) -> Figure:
    runs = representative_runs(data)
    table = traffic_runs(data).set_index("run_id")
    layout = data.layout
    x0, x1 = -200.0, layout.road.ramp_length_m + 200.0  # the merge area: 200 m either side of the ramp
    fields = {g: speed_field(data.run_fcd(rid), x0_m=x0, x1_m=x1) for g, rid in runs.items()}
    fields = {g: f for g, f in fields.items() if not f.empty}
    if not fields:
        raise MissingData("no FCD in the chosen runs")
    norm = Normalize(0.0, max(layout.speed_limit_mps * 1.1, 1.0))
    fig = Figure(figsize=(3.6 * len(fields) + 1.2, 4.2), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(fields), sharey=True))
    mesh = None
    for ax, (g, field) in zip(axes, fields.items()):
        xs, ts = field.columns.to_numpy(dtype=float), field.index.to_numpy(dtype=float)
        dx = xs[1] - xs[0] if len(xs) > 1 else 20.0
        dt = ts[1] - ts[0] if len(ts) > 1 else 10.0
        mesh = ax.pcolormesh(
            np.append(xs, xs[-1] + dx), np.append(ts, ts[-1] + dt), field.to_numpy(), cmap=SPEED_CMAP, norm=norm
        )
        for x in (0.0, layout.road.ramp_length_m):
            ax.axvline(x, color=PAPER_COLOR, lw=0.8, ls="--")
        rid = runs[g]
        ax.set_title(f"{g} (seed {int(table['seed'].loc[rid])})")
        ax.set_xlabel("x along the main lane [m] (dashed: the ramp)")
    axes[0].set_ylabel("time in the measurement window [s]")
    if mesh is not None:
        fig.colorbar(mesh, ax=axes.tolist(), label="mean speed, main lane [m/s]")
    flow = float(table[FLOW_AXIS].loc[next(iter(runs.values()))])
    fig.suptitle(f"Speed in the merge area at {flow:g} veh/h on the main lane (SUMO's FCD, 20 m x 10 s bins)")
    return fig
