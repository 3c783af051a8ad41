"""Figs 4-5: the five lane-change trajectories (``rampctl trajectories``) and their curvature:
from the paper's start (Fig. 4) and ranked over many start states (Fig. 5)."""

from __future__ import annotations

from typing import cast

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from analysis.figure_spec import figure
from analysis.load import MissingData, SweepData
from analysis.metrics import rank_distribution, state_ranks
from analysis.style import box_and_points, trajectory_color, trajectory_label
from controller.baselines.compare import TIE_REL_TOL

CURVATURE_SCALE = 1e3  # curvatures are ~1e-3 1/m: plotted in 1e-3 1/m


def _require(data: SweepData, what: str) -> pd.DataFrame:
    table = data.trajectories if what == "table" else data.trajectory_samples
    if table is None or table.empty:
        raise MissingData(
            f"no rampctl trajectories output in {data.trajectories_dir} "
            f"(run: rampctl trajectories SCENARIO --out {data.trajectories_dir})"
        )
    return table


@figure("fig4_trajectories_curvature", "Fig. 4: the five lane-change trajectories and their curvature")
def fig4_trajectories_curvature(data: SweepData) -> Figure:
    """Left: y(x) of each method; right: signed curvature along x."""
    samples = _require(data, "samples")
    fig = Figure(figsize=(10.0, 3.8), layout="constrained")
    ax_path, ax_curv = fig.subplots(1, 2)
    for method, s in samples.groupby("method", sort=False):
        kw = {
            "color": trajectory_color(cast(str, method)),
            "label": trajectory_label(cast(str, method)),
            "lw": 2.0 if method == "quintic" else 1.3,
            "zorder": 3 if method == "quintic" else 2,
        }
        ax_path.plot(s["x_m"], s["y_m"], **kw)
        ax_curv.plot(s["x_m"], s["curvature_1pm"] * CURVATURE_SCALE, **kw)
    y = samples["y_m"]
    for level in (y.min(), y.max()):
        ax_path.axhline(level, color="#999999", lw=0.8, ls=":", zorder=1)
    ax_path.set_xlabel("x [m]")
    ax_path.set_ylabel("y [m]")
    ax_path.set_title("Lane-change trajectories from the paper's start (same start and end conditions)")
    ax_curv.axhline(0.0, color="#999999", lw=0.8)
    ax_curv.set_xlabel("x [m]")
    ax_curv.set_ylabel("curvature [$10^{-3}$ 1/m]")
    ax_curv.set_title("Curvature profiles")
    ax_path.legend(loc="lower right")
    fig.suptitle("Fig. 4: trajectories and curvature of quintic, Bezier, B-spline, MPC and NMPC")
    return fig


RANK_PANELS = (
    ("mean_abs_curvature_1pm", "mean |curvature|"),
    ("max_abs_curvature_1pm", "peak |curvature|"),
    ("curvature_sq_integral_1pm", "$\\int \\kappa^2\\,ds$"),
    ("max_jerk_mps3", "peak jerk"),
)
RANK_COLORS = ("#1a9850", "#91cf60", "#d9ef8b", "#fc8d59", "#d73027", "#7f0000")  # rank 1 (best) ..


@figure("fig5_curvature_ranks", "Fig. 5: curvature and jerk ranks of the trajectory methods over many start states")
def fig5_curvature_ranks(data: SweepData) -> Figure:
    """Over the start states of ``rampctl trajectories``: each measure relative to the
    quintic of the same state (top), and how often each method took each rank (bottom),
    with values within 2 % tied."""
    per_state = data.trajectory_states
    if per_state is None or per_state.empty:
        raise MissingData(
            f"no start-state comparison in {data.trajectories_dir} "
            f"(run: rampctl trajectories SCENARIO --out {data.trajectories_dir})"
        )
    methods = list(dict.fromkeys(per_state["method"]))
    n_states = per_state["state"].nunique()
    states = data.start_states
    source = "sweep" if states is not None and (states["source"] == "sweep").any() else "grid"
    fig = Figure(figsize=(13.0, 6.0), layout="constrained")
    axes = fig.subplots(2, len(RANK_PANELS), sharey="row")
    rng = np.random.default_rng(0)  # fixed jitter: the same data gives the same picture
    for j, (column, title) in enumerate(RANK_PANELS):
        ax_v, ax_r = axes[0, j], axes[1, j]
        ref = per_state[per_state["method"] == "quintic"].set_index("state")[column]
        ratios = [
            (r[column].to_numpy() / ref.reindex(r["state"]).to_numpy())
            for _, r in ((m, per_state[per_state["method"] == m]) for m in methods)
        ]
        ax_v.axhspan(
            1.0 - TIE_REL_TOL, 1.0 + TIE_REL_TOL, color="#999999", alpha=0.2, lw=0, label="tie with the quintic"
        )
        box_and_points(ax_v, ratios, [trajectory_color(m) for m in methods], rng=rng, width=0.55, jitter=0.15, size=6)
        ax_v.set_xticks(range(len(methods)), [trajectory_label(m) for m in methods], rotation=30, ha="right")
        ax_v.set_title(title)
        ax_v.grid(axis="x", visible=False)

        dist = rank_distribution(state_ranks(per_state, column)).reindex(methods)
        left = np.zeros(len(methods))
        for k in range(1, len(methods) + 1):
            counts = dist[f"rank_{k}"].to_numpy(dtype=float)
            ax_r.barh(
                range(len(methods)),
                counts,
                left=left,
                color=RANK_COLORS[min(k, len(RANK_COLORS)) - 1],
                edgecolor="white",
                lw=0.5,
                label=f"rank {k}" if j == 0 else None,
            )
            left += counts
        for i, tied in enumerate(dist["tied"]):
            ax_r.annotate(
                f"tied {int(tied)}", (left[i], i), xytext=(3, 0), textcoords="offset points", va="center", fontsize=7
            )
        ax_r.set_yticks(range(len(methods)), [trajectory_label(m) for m in methods])
        if j == 0:  # the axes share y: invert once, the quintic on top
            ax_r.invert_yaxis()
        ax_r.set_xlim(0, n_states * 1.25)
        ax_r.set_xlabel("start states")
        ax_r.grid(axis="y", visible=False)
    axes[0, 0].set_ylabel("value / the quintic's, same start")
    axes[0, 0].legend(loc="upper left")
    fig.legend(*axes[1, 0].get_legend_handles_labels(), loc="outside lower center", ncol=len(methods))
    fig.suptitle(
        f"Fig. 5: curvature and jerk over {n_states} start states ({source}), rank 1 = lowest, "
        f"within {TIE_REL_TOL:.0%} = tie (the paper: quintic #2 in mean curvature, Bezier sharpest peaks)"
    )
    return fig
