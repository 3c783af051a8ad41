"""Every figure of ``rampctl figures``: the paper's Figs 2-9, two on the traffic behind, one on tracking;
for a traffic-experiment sweep, the traffic study's figures (:mod:`analysis.figures_fleet`).

Each figure function takes a :class:`~analysis.load.SweepData` and returns a
:class:`~matplotlib.figure.Figure`, or raises :class:`~analysis.load.MissingData` when the
sweep lacks what it needs; :func:`write_figures` then records why instead of failing.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from matplotlib.figure import Figure

from analysis.figures_baselines import fig4_trajectories_curvature, fig5_curvature_ranks
from analysis.figures_fleet import (
    fig_traffic_conflicts,
    fig_traffic_delay,
    fig_traffic_speed_field,
    fig_traffic_throughput,
)
from analysis.figures_planner import fig2_trajectory, fig3_loss_landscapes
from analysis.figures_sweep import (
    fig6_decision_times,
    fig7_ttc_from_start,
    fig8_ttc_from_lane_change,
    fig9_mean_speed,
    fig12_distributions,
)
from analysis.figures_tracking import fig13_tracking
from analysis.figures_traffic import fig10_time_space, fig11_traffic_behind
from analysis.load import MissingData, SweepData
from analysis.report import FigureNote
from analysis.style import ALL_FORMATS, FORMATS, save, styled
from controller.files import staged_dir


@dataclass(frozen=True)
class FigureSpec:
    name: str  # file stem in figures/
    title: str
    draw: Callable[[SweepData], Figure]
    experiment: str = "paper"  # the sweeps it is drawn for (SweepData.experiment)


FIGURES = (
    FigureSpec("fig2_trajectory", "Fig. 2: trajectory on the road with the candidate curves", fig2_trajectory),
    FigureSpec("fig3_loss_landscapes", "Fig. 3: loss landscapes U_yx, U_xt, U_risk, U_total", fig3_loss_landscapes),
    FigureSpec(
        "fig4_trajectories_curvature",
        "Fig. 4: the five lane-change trajectories and their curvature",
        fig4_trajectories_curvature,
    ),
    FigureSpec(
        "fig5_curvature_ranks",
        "Fig. 5: curvature and jerk ranks of the trajectory methods over many start states",
        fig5_curvature_ranks,
    ),
    FigureSpec("fig6_decision_time", "Fig. 6: lane-change decision time over the sweep", fig6_decision_times),
    FigureSpec("fig7_ttc_from_start", "Fig. 7: TTC to the FV from the AV's start, mean and std", fig7_ttc_from_start),
    FigureSpec(
        "fig8_ttc_from_lane_change",
        "Fig. 8: TTC to the FV around the lane-change start, mean and std",
        fig8_ttc_from_lane_change,
    ),
    FigureSpec("fig9_mean_speed", "Fig. 9: mean AV speed per method", fig9_mean_speed),
    FigureSpec("fig10_time_space", "Time-space diagram of one run per method (not in the paper)", fig10_time_space),
    FigureSpec(
        "fig11_traffic_behind",
        "Delay and braking of the vehicles behind the AV (not in the paper)",
        fig11_traffic_behind,
    ),
    FigureSpec(
        "fig12_distributions",
        "Distributions per method: mean speed, decision time, lane-change start and duration, PET (not in the paper)",
        fig12_distributions,
    ),
    FigureSpec(
        "fig13_tracking",
        "Tracking the plan: lateral error and steering rate per tracking mode (not in the paper)",
        fig13_tracking,
    ),
    FigureSpec("traffic_delay", "Delay of main-lane and ramp vehicles against main flow", fig_traffic_delay, "traffic"),
    FigureSpec("traffic_throughput", "Throughput against main flow and inflow", fig_traffic_throughput, "traffic"),
    FigureSpec(
        "traffic_speed_field",
        "Time-space speed field of the merge area, one run per group",
        fig_traffic_speed_field,
        "traffic",
    ),
    FigureSpec(
        "traffic_conflicts", "Conflicts (TTC) and collisions against main flow", fig_traffic_conflicts, "traffic"
    ),
)


def draw_figure(name: str, data: SweepData) -> Figure:
    """One figure by its file stem (see :data:`FIGURES`), in the project's style; raises
    :class:`MissingData` when the sweep cannot show it."""
    spec = next((f for f in FIGURES if f.name == name), None)
    if spec is None:
        raise KeyError(f"unknown figure {name!r} (known: {', '.join(f.name for f in FIGURES)})")
    if spec.experiment != data.experiment:
        raise MissingData(f"a figure of the {spec.experiment} experiment; this sweep is of the {data.experiment} one")
    with styled():
        return spec.draw(data)


def write_figures(
    data: SweepData, out_dir: Path | None = None, *, formats: Sequence[str] = FORMATS, only: Sequence[str] = ()
) -> list[FigureNote]:
    """Draw every figure (or those named in ``only``) into ``out_dir`` (default ``SWEEP_DIR/figures``)."""
    out = Path(out_dir) if out_dir is not None else data.root / "figures"
    notes = []
    # drawn into a temporary directory that then replaces ``out`` whole; with ``only``, the
    # other figures of an earlier ``out`` are carried over (an earlier file of a figure
    # skipped now is not: it would show data this sweep does not have)
    with staged_dir(out, carry_over=lambda entry: bool(only) and entry.stem not in only) as stage:
        for spec in FIGURES:
            if only and spec.name not in only or spec.experiment != data.experiment:
                continue
            with styled():
                try:
                    fig = spec.draw(data)
                except MissingData as exc:
                    notes.append(FigureNote(spec.name, spec.title, (), f"skipped: {exc}"))
                    continue
                paths = save(fig, stage, spec.name, formats)
            files = tuple(os.path.relpath(out / p.name, data.root) for p in paths)
            notes.append(FigureNote(spec.name, spec.title, files))
    return notes


def is_figure_file(name: str) -> bool:
    """A file name :func:`write_figures` writes (``<figure>.<format>``)."""
    stem, _, ext = name.rpartition(".")
    return ext in ALL_FORMATS and any(spec.name == stem for spec in FIGURES)
