"""The paper's headline numbers (Section VI) against a sweep's, one verdict per row.

Verdict rule, the same for every row of a kind (the paper gives no error bars):

- a mean, median or range end agrees when within one of the paper's standard deviations
  of that quantity (decision time 0.10 s; speed 0.46 m/s proposed, 0.14 m/s APF);
- a standard deviation agrees when within +-50 % of the paper's;
- "no collisions", "TTC above 3 s", rankings and "faster than APF" agree only when they
  hold in every run / exactly; a ranking is a method's most frequent rank over the start
  states of ``rampctl trajectories``, where values within 2 % are tied.

"no data" when the sweep holds nothing to measure (e.g. no APF runs).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import cast

import numpy as np
import pandas as pd

from analysis.metrics import (
    PAPER_DECISION,
    PET_WARN_S,
    TTC_SAFE_S,
    Stats,
    collision_runs,
    decision_times_s,
    lane_change_ttc_s,
    mean_speeds_mps,
    ok_runs,
    rank_distribution,
    state_ranks,
)

AGREES, DIFFERS, NO_DATA = "agrees", "differs", "no data"


@dataclass(frozen=True)
class ClaimResult:
    """One row of the comparison table."""

    key: str  # stable id (report.json, tests)
    label: str
    unit: str
    paper: float
    paper_text: str
    measured: float  # NaN: no data
    tolerance_text: str
    verdict: str
    basis: str  # what the measured value is computed over, e.g. "62 proposed runs"


def _within(measured: float, paper: float, tol: float) -> str:
    if not math.isfinite(measured):
        return NO_DATA
    return AGREES if abs(measured - paper) <= tol + 1e-12 else DIFFERS


def _holds(measured: float, ok: Callable[[float], bool]) -> str:
    if math.isnan(measured):  # inf is a measurement here (TTC: never on a collision course)
        return NO_DATA
    return AGREES if ok(measured) else DIFFERS


def _stat_rows(
    prefix: str, what: str, unit: str, stats: Stats, basis: str, paper: dict[str, float], spread: float
) -> list[ClaimResult]:
    """Rows for the statistics in ``paper`` (keys of :class:`Stats`), by the verdict rule."""
    rows = []
    for field, value in paper.items():
        measured = getattr(stats, field)
        if field == "std":
            verdict, tol = _within(measured, value, 0.5 * value), f"+-50 % ({0.5 * value:.2f} {unit})"
        else:
            verdict, tol = _within(measured, value, spread), f"+-{spread:.2f} {unit} (paper's std)"
        rows.append(
            ClaimResult(
                f"{prefix}_{field}", f"{what}, {field}", unit, value, f"{value:.2f}", measured, tol, verdict, basis
            )
        )
    return rows


def headline_claims(
    runs: pd.DataFrame, trajectory_states: pd.DataFrame | None, pet: pd.DataFrame | None = None
) -> list[ClaimResult]:
    """Every headline number of the paper next to the sweep's; ``trajectory_states``: the
    curvature comparison over many start states (``rampctl trajectories``); ``pet``: the
    post-encroachment time of each run (:func:`analysis.metrics.merge_pet`)."""
    rows: list[ClaimResult] = []
    n_prop = len(ok_runs(runs, "proposed"))

    dt = decision_times_s(runs)
    rows += _stat_rows(
        "decision_time",
        "Lane-change decision time",
        "s",
        Stats.of(dt),
        f"{len(dt)} of {n_prop} proposed runs decided",
        {k: getattr(PAPER_DECISION, k) for k in ("mean", "median", "std", "min", "max")},
        PAPER_DECISION.std,
    )

    n_coll = collision_runs(runs, "proposed") if n_prop else math.nan
    rows.append(
        ClaimResult(
            "collision_runs",
            "Runs with a collision (proposed)",
            "runs",
            0.0,
            "0",
            float(n_coll),
            "exactly 0",
            _holds(n_coll, lambda v: v == 0),
            f"{n_prop} proposed runs",
        )
    )

    rows += _safety_rows(runs, pet)

    speeds = {}
    for method, label, mean, std in (("proposed", "Proposed", 22.27, 0.46), ("apf", "APF", 17.94, 0.14)):
        v = mean_speeds_mps(runs, method)
        speeds[method] = Stats.of(v)
        rows += _stat_rows(
            f"mean_speed_{method}",
            f"Mean AV speed, {label}",
            "m/s",
            speeds[method],
            f"{speeds[method].n} {method} runs",
            {"mean": mean, "std": std},
            std,
        )
    gain = speeds["proposed"].mean - speeds["apf"].mean
    rows.append(
        ClaimResult(
            "speed_gain_over_apf_mps",
            "Mean speed, proposed minus APF",
            "m/s",
            22.27 - 17.94,
            f"{22.27 - 17.94:+.2f}",
            gain,
            "> 0 (proposed faster)",
            _holds(gain, lambda v: v > 0),
            "difference of the two means above",
        )
    )

    rows += _curvature_rows(trajectory_states)
    return rows


def _safety_rows(runs: pd.DataFrame, pet: pd.DataFrame | None) -> list[ClaimResult]:
    """The paper's "TTC above 3 s" with a TTC that can fail: to every neighbour, at the
    lane-change start and over the whole manoeuvre (inf only when no vehicle in range is
    ever on a collision course, which the basis counts); and the merge's PET against a
    threshold of ours."""
    started = ok_runs(runs, "proposed")
    started = started[np.isfinite(started["lane_change_start_s"].astype(float))]
    at_start = lane_change_ttc_s(runs, "proposed", "ttc_at_lane_change_start_s")
    over = lane_change_ttc_s(runs, "proposed", "min_ttc_lane_change_s")
    n, n_inf = len(over), int(np.isinf(over).sum())
    basis = f"{n} proposed lane changes, {n_inf} never on a collision course with any vehicle in range (inf)"
    share = float((over > TTC_SAFE_S).mean() * 100.0) if n else math.nan
    smallest_at_start = float(at_start.min()) if len(at_start) else math.nan
    smallest_over = float(over.min()) if n else math.nan
    above = "> 3 s"
    rows = [
        ClaimResult(
            "ttc_at_lane_change_start_min_s",
            "Smallest 2-D TTC to any neighbour at the lane-change start",
            "s",
            TTC_SAFE_S,
            "> 3",
            smallest_at_start,
            above,
            _holds(smallest_at_start, lambda v: v > TTC_SAFE_S),
            basis,
        ),
        ClaimResult(
            "ttc_lane_change_above_3s_pct",
            "Lane changes whose 2-D TTC to every neighbour stays > 3 s from start to end",
            "%",
            100.0,
            '100 ("above 3 s")',
            share,
            "exactly 100 %",
            _holds(share, lambda v: v >= 100.0 - 1e-9),
            basis,
        ),
        ClaimResult(
            "ttc_lane_change_min_s",
            "Smallest 2-D TTC to any neighbour over the lane change",
            "s",
            TTC_SAFE_S,
            "> 3",
            smallest_over,
            above,
            _holds(smallest_over, lambda v: v > TTC_SAFE_S),
            basis,
        ),
    ]
    p = pet[pet["run_id"].isin(started["run_id"])]["pet_s"].astype(float).dropna() if pet is not None else None
    share_pet = float((p >= PET_WARN_S).mean() * 100.0) if p is not None and len(p) else math.nan
    rows.append(
        ClaimResult(
            "pet_merge_above_1s_pct",
            f"Merges with a PET >= {PET_WARN_S:g} s (paper: 'safe'; the threshold is ours)",
            "%",
            100.0,
            "100 (no conflict)",
            share_pet,
            "exactly 100 %",
            _holds(share_pet, lambda v: v >= 100.0 - 1e-9),
            f"{len(p) if p is not None else 0} proposed merges (FCD); median PET "
            f"{float(p.median()) if p is not None and len(p) else math.nan:.2f} s",
        )
    )
    return rows


def _rank_basis(dist: pd.DataFrame, method: str, source: str) -> str:
    r = {c: int(cast(int, dist.at[method, c])) for c in dist.columns if c != "modal_rank"}
    counts = ", ".join(f"#{c[5:]}: {n}" for c, n in r.items() if c.startswith("rank_") and n)
    return f"most frequent over {r['states']} {source} ({counts}; tied within 2 % in {r['tied']})"


def _curvature_rows(per_state: pd.DataFrame | None) -> list[ClaimResult]:
    """The paper's two curvature claims, over the start states of ``rampctl trajectories``:
    a method's rank in each state (ties within 2 %), then its most frequent rank."""
    specs = (
        ("quintic_mean_curvature_rank", "Rank of the quintic's mean |curvature| (1 = lowest)", "quintic",
         "mean_abs_curvature_1pm", False, 2.0, "2 (second-lowest)"),
        ("bezier_peak_curvature_rank", "Rank of Bezier's peak |curvature| (1 = sharpest)", "bezier",
         "max_abs_curvature_1pm", True, 1.0, "1 (sharpest peaks)"),
    )  # fmt: skip
    rows = []
    for key, label, method, column, descending, paper, paper_text in specs:
        measured, basis = math.nan, "no rampctl trajectories output (trajectory_states.parquet)"
        if per_state is not None and len(per_state) and method in set(per_state["method"]):
            dist = rank_distribution(state_ranks(per_state, column, descending=descending))
            measured = float(cast(float, dist.loc[method, "modal_rank"]))
            basis = _rank_basis(dist, method, "start states")
        verdict = NO_DATA if math.isnan(measured) else AGREES if measured == paper else DIFFERS
        rows.append(ClaimResult(key, label, "rank", paper, paper_text, measured, f"exactly {paper:g}", verdict, basis))
    return rows
