"""The tracking layer over the sweep: lateral error and executed steering rate against the
time since the lane-change start, per ``tracking`` mode (not in the paper: its AV is placed
exactly on the plan)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from analysis.figure_spec import figure
from analysis.load import MissingData, SweepData
from analysis.metrics import ok_runs

MODE_STYLE = {"perfect": ("#7f7f7f", "perfect (placed on the plan)"), "stanley": ("#d62728", "Stanley on eq. 1")}
WINDOW_S = (-2.0, 8.0)


@figure("fig13_tracking", "Tracking the plan: lateral error and steering rate per tracking mode (not in the paper)")
def fig13_tracking(data: SweepData) -> Figure:
    """Per tracking mode, every proposed run's lateral error against its plan and its executed
    steering rate, aligned on the lane-change start, with the steering-rate limit."""
    runs = ok_runs(data.runs, "proposed")
    if "tracking" not in runs.columns or runs.empty:
        raise MissingData("no complete proposed run with the tracking fields")
    steps = data.steps
    if "track_lat_err_m" not in steps.columns:
        raise MissingData("steps.parquet without the tracking columns")
    starts = runs.set_index("run_id")["lane_change_start_s"].astype(float)
    modes = runs.set_index("run_id")["tracking"]
    fig = Figure(figsize=(11.0, 4.0), layout="constrained")
    ax_e, ax_r = fig.subplots(1, 2)
    shown = set()
    for run_id, st in steps[steps["run_id"].isin(starts.index)].groupby("run_id", sort=False):
        t0 = starts[run_id]
        if not np.isfinite(t0):
            continue
        color, label = MODE_STYLE.get(str(modes[run_id]), ("#1f77b4", str(modes[run_id])))
        t = st["t_rel_s"].to_numpy(float) - t0
        keep = (t >= WINDOW_S[0]) & (t <= WINDOW_S[1])
        first = label not in shown
        shown.add(label)
        kw = {"color": color, "lw": 0.7, "alpha": 0.5, "label": label if first else None}
        ax_e.plot(t[keep], st["track_lat_err_m"].to_numpy(float)[keep] * 100.0, **kw)
        ax_r.plot(t[keep], st["av_steer_rate_radps"].to_numpy(float)[keep], **kw)
    if not shown:
        raise MissingData("no proposed run started a lane change")
    limit = float(data.manifest.get("scenario", {}).get("tracking", {}).get("max_steer_rate_radps", np.nan))
    if np.isfinite(limit):
        for sign in (1, -1):
            ax_r.axhline(
                sign * limit, color="black", ls="--", lw=0.8, label="steering-rate limit" if sign > 0 else None
            )
    ax_e.set_xlabel("time since the lane-change start [s]")
    ax_e.set_ylabel("lateral error against the plan [cm]")
    ax_e.set_title("Measured position against the reference")
    ax_r.set_xlabel("time since the lane-change start [s]")
    ax_r.set_ylabel("executed steering rate [rad/s]")
    ax_r.set_title("Steering rate at the road wheels")
    ax_e.legend(loc="upper right", fontsize=8)
    ax_r.legend(loc="center right", fontsize=8)
    fig.suptitle("Tracking the plan: every proposed run, by tracking mode (not in the paper)")
    return fig
