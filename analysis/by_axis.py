"""Results broken down by every axis of a sweep (``sweep.axes`` and the method), with confidence
intervals over the seeds: what the report, the traffic figures and the notebooks tabulate.

A *cell* is one combination of axis values and a method; its runs differ only in the seed. For each
value column a cell has the mean, the standard deviation (ddof=1), the number of runs with a finite
value and the half-width of the 95 % confidence interval of the mean (Student's t, n - 1 degrees of
freedom; NaN with fewer than two runs).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy import stats

from analysis.load import SweepData

CONFIDENCE = 0.95
STATS = ("mean", "ci95", "std", "n")


def ci_half_width(values: Sequence[float] | np.ndarray | pd.Series, confidence: float = CONFIDENCE) -> float:
    """Half-width of the t confidence interval of the mean of the finite ``values``."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size < 2:
        return math.nan
    return float(stats.t.ppf(0.5 + confidence / 2.0, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))


def cell_columns(data: SweepData) -> list[str]:
    """The columns that define a cell: every sweep axis, then the method."""
    return [*data.axes, "method"]


def breakdown(runs: pd.DataFrame, values: Sequence[str], by: Sequence[str]) -> pd.DataFrame:
    """One row per cell (``by``), columns ``(value, stat)`` for ``stat`` in :data:`STATS`; cells in
    the order of their first run, infinite values left out (e.g. a TTC that never became finite)."""
    by = list(by)
    present = [v for v in values if v in runs]
    finite = runs[[*by, *present]].copy()
    for v in present:
        finite[v] = pd.to_numeric(finite[v], errors="coerce").astype(float).replace([np.inf, -np.inf], np.nan)
    if not by:
        finite = finite.assign(_all="all")
        by = ["_all"]
    g = finite.groupby(by, sort=False, dropna=False)
    parts = {}
    for v in present:
        col = g[v]
        parts[(v, "mean")] = col.mean()
        parts[(v, "ci95")] = col.agg(ci_half_width)
        parts[(v, "std")] = col.std(ddof=1)
        parts[(v, "n")] = col.count()
    out = pd.DataFrame(parts)
    out.columns = pd.MultiIndex.from_tuples(list(parts), names=["value", "stat"])
    return out


def axis_breakdown(data: SweepData, values: Sequence[str]) -> pd.DataFrame:
    """:func:`breakdown` of the sweep's complete runs by :func:`cell_columns`."""
    return breakdown(data.ok_runs, values, cell_columns(data))


def mean_ci_text(mean: float, ci: float, digits: int) -> str:
    """``12.34 +- 0.56`` (no interval with one run; n/a without data)."""
    if mean is None or not math.isfinite(mean):
        return "n/a"
    if ci is None or not math.isfinite(ci):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {ci:.{digits}f}"
