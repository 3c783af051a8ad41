"""Every figure of ``rampctl figures``: the paper's Figs 2-9, two on the traffic behind, one on tracking;
for a traffic-experiment sweep, the traffic study's figures (:mod:`analysis.figures_fleet`).

Each figure function takes a :class:`~analysis.load.SweepData` and returns a
:class:`~matplotlib.figure.Figure`, or raises :class:`~analysis.load.MissingData` when the
sweep lacks what it needs; :func:`write_figures` then records why instead of failing.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from matplotlib.figure import Figure

from analysis.figure_spec import FigureSpec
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

# the order ``rampctl figures`` draws them in and the report lists them in; each function's
# ``@figure`` gives its file stem and title
FIGURES: tuple[FigureSpec, ...] = (
    fig2_trajectory,
    fig3_loss_landscapes,
    fig4_trajectories_curvature,
    fig5_curvature_ranks,
    fig6_decision_times,
    fig7_ttc_from_start,
    fig8_ttc_from_lane_change,
    fig9_mean_speed,
    fig10_time_space,
    fig11_traffic_behind,
    fig12_distributions,
    fig13_tracking,
    fig_traffic_delay,
    fig_traffic_throughput,
    fig_traffic_speed_field,
    fig_traffic_conflicts,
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
