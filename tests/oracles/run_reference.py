"""Independent references for one run directory: the per-run scalars of ``summary.json``
recomputed from ``steps.parquet``, and the physics every recorded AV path must obey.

Written from the definitions (the comments of :class:`controller.run.summary.RunSummary`,
docs/safety.md), one row at a time in plain Python; nothing here calls
:mod:`controller.run.summary`, so agreement checks its vectorised code.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from controller.run import rundir
from controller.run.rundir import NET
from controller.sumo import sim
from controller.sumo.road import read_road

EVERY_RUN_WRITES = (rundir.SUMMARY, rundir.SCENARIO, rundir.DEMAND, rundir.STEPS, rundir.EVENTS)
EVERY_RUN_WRITES += (sim.FCD, sim.SSM, sim.TRIPINFO)  # SUMO's outputs
STOPPED_BELOW_MPS = 0.1  # "stopped"
RAMP_LANE = 0  # steps.parquet's av_lane of the ramp lane


def missing_outputs(run_dir: Path, *more: str) -> list[str]:
    """The files of :data:`EVERY_RUN_WRITES` and ``more`` that the run left absent or empty."""
    names = (*EVERY_RUN_WRITES, *more)
    return [n for n in names if not (run_dir / n).is_file() or (run_dir / n).stat().st_size == 0]


@dataclass(frozen=True)
class Geometry:
    """The scenario values the definitions need."""

    ramp_lane_y_m: float
    main_lane_y_m: float
    ramp_length_m: float
    lateral_done_m: float

    @classmethod
    def of_run(cls, run_dir: Path) -> Geometry:
        """The geometry of the net the run used (scenario.json need not state it)."""
        sc = json.loads((run_dir / "scenario.json").read_text())
        road = read_road(run_dir / NET)
        return cls(road.ramp_lane_y_m, road.main_lane_y_m, road.ramp_length_m, sc["planner"]["lateral_done_m"])


def _min_present(values: list[float]) -> float:
    """Smallest non-NaN value (inf counts); inf when there is none."""
    present = [v for v in values if not math.isnan(v)]
    return min(present) if present else math.inf


def reference_summary(steps: pd.DataFrame, g: Geometry) -> dict[str, Any]:
    """The summary's per-run scalars from the step rows alone."""
    rows = steps.sort_values("t_rel_s").to_dict("records")
    speeds = [float(r["av_speed_mps"]) for r in rows]
    mean = sum(speeds) / len(speeds)
    lc_start = next((r for r in rows if abs(r["av_y_m"] - g.ramp_lane_y_m) > g.lateral_done_m), None)
    lc_end = None
    if lc_start is not None:
        lc_end = next(
            (
                r
                for r in rows
                if r["t_rel_s"] >= lc_start["t_rel_s"] and abs(r["av_y_m"] - g.main_lane_y_m) <= g.lateral_done_m
            ),
            None,
        )
    stop = next((r for r in rows if r["av_speed_mps"] < STOPPED_BELOW_MPS and r["av_lane"] == RAMP_LANE), None)
    finite_fv = [float(r["ttc_fv_s"]) for r in rows if math.isfinite(r["ttc_fv_s"])]
    start_s = lc_start["t_rel_s"] if lc_start is not None else math.nan
    end_s = lc_end["t_rel_s"] if lc_end is not None else math.nan
    return {
        "mean_speed_mps": mean,
        "std_speed_mps": math.sqrt(sum((v - mean) ** 2 for v in speeds) / len(speeds)),
        "lane_change_start_s": start_s,
        "lane_change_end_s": end_s,
        "lane_change_duration_s": end_s - start_s,
        "merge_x_m": lc_end["av_x_m"] if lc_end is not None else math.nan,
        "min_ttc_fv_s": min(finite_fv) if finite_fv else math.inf,
        "ttc_fv_at_lane_change_start_s": lc_start["ttc_fv_s"] if lc_start is not None else math.nan,
        "min_ttc_rv_s": _min_present([float(r["ttc_rv_s"]) for r in rows]),
        "min_ttc_s": _min_present([float(r["ttc_min_s"]) for r in rows]),
        "stopped_on_ramp": stop is not None,
        "ramp_stop_x_m": stop["av_x_m"] if stop is not None else math.nan,
        "ramp_stop_room_m": g.ramp_length_m - stop["av_x_m"] if stop is not None else math.nan,
        "duration_s": rows[-1]["t_rel_s"],
        **_lane_change_ttc(rows, lc_start, end_s),
        **_tracking_maxima(rows),
    }


def _tracking_maxima(rows: list[dict[str, Any]]) -> dict[str, float]:
    """Largest |value| of each tracking column (NaN rows skipped; NaN when all are), and the
    acceleration's extremes."""

    def largest(column: str) -> float:
        present = [abs(float(r[column])) for r in rows if not math.isnan(float(r[column]))]
        return max(present) if present else math.nan

    accel = [float(r["av_accel_mps2"]) for r in rows]
    return {
        "max_lateral_error_m": largest("track_lat_err_m"),
        "max_heading_error_rad": largest("track_heading_err_rad"),
        "max_steer_rad": largest("av_steer_rad"),
        "max_steer_rate_radps": largest("av_steer_rate_radps"),
        "max_accel_mps2": max(accel),
        "max_decel_mps2": -min(accel),
    }


def _lane_change_ttc(rows: list[dict[str, Any]], lc_start: dict[str, Any] | None, end_s: float) -> dict[str, Any]:
    """TTCs at the lane-change start and their minima from there to its end (or the run's end)."""
    keys = {"": "ttc_min_s", "main_ahead_": "ttc_main_ahead_s", "main_behind_": "ttc_main_behind_s"}
    if lc_start is None:
        out: dict[str, Any] = {f"ttc_{k}at_lane_change_start_s": math.nan for k in keys}
        out.update({f"min_ttc_{k}lane_change_s": math.nan for k in keys})
        return out | {"min_ttc_lane_change_partner": ""}
    during = [r for r in rows if lc_start["t_rel_s"] <= r["t_rel_s"] <= (end_s if math.isfinite(end_s) else math.inf)]
    out = {f"ttc_{k}at_lane_change_start_s": float(lc_start[c]) for k, c in keys.items()}
    out.update({f"min_ttc_{k}lane_change_s": _min_present([float(r[c]) for r in during]) for k, c in keys.items()})
    finite = [r for r in during if math.isfinite(r["ttc_min_s"])]
    out["min_ttc_lane_change_partner"] = min(finite, key=lambda r: r["ttc_min_s"])["ttc_min_id"] if finite else ""
    return out


def _same(stored: Any, expected: Any) -> bool:
    """Equal up to float summation order; JSON stores NaN and inf as null."""
    if isinstance(expected, bool):
        return stored is expected
    if isinstance(expected, str):
        return stored == expected
    if stored is None:
        return not math.isfinite(expected)
    if math.isnan(expected):
        return math.isnan(stored)
    return math.isclose(stored, expected, rel_tol=1e-12, abs_tol=1e-12)


def summary_mismatches(summary: dict[str, Any], steps: pd.DataFrame, g: Geometry) -> dict[str, tuple[Any, Any]]:
    """Keys whose stored value differs from :func:`reference_summary`: key -> (stored, expected)."""
    expected = reference_summary(steps, g)
    return {k: (summary[k], v) for k, v in expected.items() if not _same(summary[k], v)}


def run_summary_mismatches(run_dir: Path) -> dict[str, tuple[Any, Any]]:
    """:func:`summary_mismatches` of a run directory's ``summary.json`` against its ``steps.parquet``."""
    summary = json.loads((run_dir / "summary.json").read_text())
    return summary_mismatches(summary, pd.read_parquet(run_dir / "steps.parquet"), Geometry.of_run(run_dir))


def physics_violations(steps: pd.DataFrame, sc: dict[str, Any]) -> list[str]:
    """What in the AV's recorded motion breaks the vehicle's limits or the kinematics (empty: none).

    ``sc`` is the scenario as a dict (``scenario.json``). The speed stays within
    [min, max]; it changes by no more than the acceleration limits allow; each step's
    displacement is the trapezoid of its speeds (no teleport); a step that moves the AV
    sideways (by more than 5 cm) does so in a direction between its headings at the step's
    ends (0.5 degree slack: the path is smooth, so the chord is the tangent somewhere in between).

    One exception, a known limit (docs/safety.md): the step into lane keeping after an
    abort with no safe way back (heading snapped to 0, y held) drops the lateral speed at
    once; there only the speed along the road, ``v cos(heading)``, must respect the braking
    limit.
    """
    veh, dt = sc["vehicle"], sc["run"]["step_s"]
    st = steps.sort_values("t_rel_s")
    v = st["av_speed_mps"].to_numpy(float)
    x, y, h = (st[c].to_numpy(float) for c in ("av_x_m", "av_y_m", "av_heading_rad"))
    out = []
    if v.min() < veh["min_speed_mps"] - 1e-9 or v.max() > veh["max_speed_mps"] + 1e-9:
        out.append(f"speed outside [{veh['min_speed_mps']}, {veh['max_speed_mps']}]: {v.min():.3f}..{v.max():.3f}")
    snapped = (h[1:] == 0.0) & (h[:-1] != 0.0) & (y[1:] == y[:-1])
    before = np.where(snapped, v[:-1] * np.cos(h[:-1]), v[:-1])
    dv = (v[1:] - before) / dt
    if dv.max() > veh["max_accel_mps2"] + 1e-6 or dv.min() < -veh["max_decel_mps2"] - 1e-6:
        k = int(np.argmax(np.maximum(dv - veh["max_accel_mps2"], -veh["max_decel_mps2"] - dv)))
        out.append(f"step {k}: speed {v[k]:.3f} -> {v[k + 1]:.3f} m/s, {dv[k]:.3f} m/s^2 beyond the limits")
    ds = np.hypot(np.diff(x), np.diff(y))
    trapezoid = 0.5 * (v[1:] + v[:-1]) * dt
    jumps = np.flatnonzero(np.abs(ds - trapezoid) > 0.02 * trapezoid + 0.01)
    if jumps.size:
        k = int(jumps[0])
        out.append(f"step {k}: moved {ds[k]:.3f} m at speeds {v[k]:.3f}, {v[k + 1]:.3f} m/s")
    sideways = np.flatnonzero(np.abs(np.diff(y)) > 0.05)  # not the APF's last 2-3 cm onto the lane centre
    slack = np.radians(0.5)
    direction = np.arctan2(np.diff(y), np.diff(x))
    lo, hi = np.minimum(h[:-1], h[1:]) - slack, np.maximum(h[:-1], h[1:]) + slack
    off = sideways[(direction[sideways] < lo[sideways]) | (direction[sideways] > hi[sideways])]
    if off.size:
        k = int(off[0])
        out.append(
            f"step {k}: moved at {np.degrees(direction[k]):.2f} deg, heading {np.degrees(h[k]):.2f} -> "
            f"{np.degrees(h[k + 1]):.2f} deg"
        )
    return out
