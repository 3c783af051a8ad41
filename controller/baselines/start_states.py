"""Where the compared lane changes begin (Figs 4-5): start states for the curvature comparison.

One start state decides the ranking of five curves whose mean curvatures differ by a few
per cent, so the comparison runs over many (:mod:`.compare`). Two sources:

- :func:`sweep_start_states`: the proposed method's state at each lane-change start of a
  sweep (``rampctl sweep``): the ``steps.parquet`` row at the run's
  ``lane_change_start_s`` (the AV first ``planner.lateral_done_m`` off the ramp centre),
  so heading, lateral offset and steering are those of a lane change under way;
- :func:`grid_start_states`: without a sweep, a fixed grid of :data:`GRID_SPEEDS_MPS`
  times :data:`GRID_VARIANTS` (25 states): speeds 10-26 m/s, each centred on the ramp
  lane and straight (the paper's start), accelerating, braking, turning in (0.15 m off,
  heading 0.02 rad, steering) and under way (0.5 m off, heading 0.04 rad).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from controller.config import Scenario
from controller.domain.bicycle import steer_from_curvature
from controller.domain.road import RoadGeometry
from controller.domain.state import VehicleState
from controller.errors import InputError
from controller.run.rundir import STEPS
from controller.sweep.store import SweepDir

SWEEP_METHOD = "proposed"  # whose lane-change starts are taken from a sweep
DEFAULT_MAX_STATES = 40  # from a sweep: evenly spread over its runs (0: all of them)


@dataclass(frozen=True)
class StartState:
    name: str  # a grid point ("v22_centred") or the sweep's run id
    source: str  # "grid" or "sweep"
    state: VehicleState


@dataclass(frozen=True)
class Variant:
    """A kind of start: offset from the ramp centre toward the main lane, heading, etc."""

    name: str
    offset_m: float = 0.0
    heading_rad: float = 0.0
    accel_mps2: float = 0.0
    curvature_1pm: float = 0.0  # turning toward the main lane (steering through eq. 1)


GRID_SPEEDS_MPS = (10.0, 14.0, 18.0, 22.0, 26.0)  # from a slowed AV to above the desired speed
GRID_VARIANTS = (
    Variant("centred"),  # on the ramp centre, straight: the paper's start
    Variant("accelerating", accel_mps2=1.0),
    Variant("braking", accel_mps2=-1.0),
    # just past the lane-change start: 0.15 m off, heading 0.02 rad, steering in
    Variant("turning_in", offset_m=0.15, heading_rad=0.02, curvature_1pm=0.001),
    # a replan half a metre into the manoeuvre, heading 0.04 rad (~ 1 m/s sideways at 22 m/s)
    Variant("under_way", offset_m=0.5, heading_rad=0.04),
)


def grid_start_states(sc: Scenario, road: RoadGeometry) -> list[StartState]:
    """The 25 grid states, all at the AV's start x (``av.start_x_m``)."""
    toward = math.copysign(1.0, road.main_lane_y_m - road.ramp_lane_y_m)
    wheelbase = sc.vehicle.wheelbase_m
    states = []
    for v in GRID_SPEEDS_MPS:
        for var in GRID_VARIANTS:
            st = VehicleState(
                x_m=sc.av.start_x_m,
                y_m=road.ramp_lane_y_m + toward * var.offset_m,
                heading_rad=toward * var.heading_rad,
                speed_mps=v,
                accel_mps2=var.accel_mps2,
                steer_rad=float(steer_from_curvature(toward * var.curvature_1pm, wheelbase_m=wheelbase)),
            )
            states.append(StartState(f"v{v:g}_{var.name}", "grid", st))
    return states


def _steer_at(steps: pd.DataFrame, i: int, wheelbase_m: float) -> float:
    """Steering at row ``i`` through eq. 1 from the heading's change along the path
    (central difference; one-sided at the ends)."""
    x, y, h = (steps[c].to_numpy(dtype=float) for c in ("av_x_m", "av_y_m", "av_heading_rad"))
    lo, hi = max(i - 1, 0), min(i + 1, len(x) - 1)
    ds = float(np.hypot(np.diff(x[lo : hi + 1]), np.diff(y[lo : hi + 1])).sum())
    kappa = (h[hi] - h[lo]) / ds if ds > 1e-9 else 0.0
    return float(steer_from_curvature(kappa, wheelbase_m=wheelbase_m))


def sweep_start_states(
    sweep_dir: Path, sc: Scenario, road: RoadGeometry, *, max_states: int = DEFAULT_MAX_STATES
) -> list[StartState]:
    """The proposed method's state at each lane-change start in ``sweep_dir`` (runs sorted
    by distance and seed; at most ``max_states``, evenly spread, 0 for all)."""
    store = SweepDir(Path(sweep_dir))
    if not store.table_path.is_file():
        raise InputError(
            f"--sweep {sweep_dir}: no runs.parquet, so not a sweep directory (make one with rampctl sweep)"
        )
    runs = pd.read_parquet(store.table_path)
    if not {"method", "status", "lane_change_start_s", "run_id"} <= set(runs.columns):
        raise InputError(f"--sweep {sweep_dir}: runs.parquet lacks the method/status/lane_change_start_s columns")
    t_start = pd.to_numeric(runs["lane_change_start_s"], errors="coerce")
    sel = runs[(runs["method"] == SWEEP_METHOD) & (runs["status"] == "ok") & t_start.notna()]
    sel = sel.assign(t_start=t_start).sort_values(["distance_m", "seed", "run_id"])
    if sel.empty:
        raise InputError(f"--sweep {sweep_dir}: no complete {SWEEP_METHOD} run started a lane change")
    if 0 < max_states < len(sel):
        sel = sel.iloc[np.unique(np.linspace(0, len(sel) - 1, max_states).round().astype(int))]
    states = []
    for run_id, t in sel[["run_id", "t_start"]].itertuples(index=False):
        steps = pd.read_parquet(store.runs / str(run_id) / STEPS)
        hit = np.flatnonzero(np.isclose(steps["t_rel_s"].to_numpy(dtype=float), t, atol=1e-9))
        if not hit.size:
            continue
        i = int(hit[0])
        row = steps.iloc[i]
        st = VehicleState(
            x_m=float(row["av_x_m"]),
            y_m=float(row["av_y_m"]),
            heading_rad=float(row["av_heading_rad"]),
            speed_mps=float(row["av_speed_mps"]),
            accel_mps2=float(row["av_accel_mps2"]),
            steer_rad=_steer_at(steps, i, sc.vehicle.wheelbase_m),
        )
        states.append(StartState(str(run_id), "sweep", st))
    return states


def states_frame(states: list[StartState]) -> pd.DataFrame:
    """One row per start state (``start_states.parquet``)."""
    return pd.DataFrame(
        [
            {
                "state": s.name,
                "source": s.source,
                "x_m": s.state.x_m,
                "y_m": s.state.y_m,
                "heading_rad": s.state.heading_rad,
                "speed_mps": s.state.speed_mps,
                "accel_mps2": s.state.accel_mps2,
                "steer_rad": s.state.steer_rad,
            }
            for s in states
        ]
    )
