"""Curvature comparison of the five lane-change methods (paper Figs 4-5).

``rampctl trajectories SCENARIO [--sweep DIR] [--out DIR]``: from a start state, the
planner's chosen quintic with no traffic defines the boundary conditions
(:func:`plan_spec`); Bezier, B-spline, LTV-MPC and NMPC solve the same lane change; every
trajectory is measured by :func:`~.common.trajectory_metrics`. This is done from the
paper's start (the table and the curves of Fig. 4) and from every start state of
:mod:`.start_states` (the ranks of Fig. 5), where differences under :data:`TIE_REL_TOL`
are ties (:func:`tolerant_ranks`).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from controller.baselines.common import (
    LaneChangeSpec,
    Trajectory,
    TrajectoryError,
    VehicleLimits,
    trajectory_metrics,
    trajectory_profile,
)
from controller.baselines.settings import ComparisonConfig
from controller.baselines.start_states import (
    DEFAULT_MAX_STATES,
    StartState,
    grid_start_states,
    states_frame,
    sweep_start_states,
)
from controller.errors import InputError
from controller.files import staged_dir
from controller.outputs import claim, files_only
from controller.subcommand import add_command

if TYPE_CHECKING:
    from controller.config import Scenario
    from controller.domain.road import RoadGeometry
    from controller.domain.state import VehicleState

METHOD_NAMES = ("quintic", "bezier", "bspline", "mpc", "nmpc")
TABLE_COLUMNS = (
    "mean_abs_curvature_1pm",
    "max_abs_curvature_1pm",
    "curvature_sq_integral_1pm",
    "max_lat_accel_mps2",
    "max_jerk_mps3",
    "length_m",
    "duration_s",
    "solve_time_s",
)
# what Fig. 5 ranks over the start states, all "lower is smoother"
RANKED_COLUMNS = ("mean_abs_curvature_1pm", "max_abs_curvature_1pm", "curvature_sq_integral_1pm", "max_jerk_mps3")
TIE_REL_TOL = 0.02  # two values closer than 2 % of the larger are a tie


def build_trajectories(
    spec: LaneChangeSpec, *, config: ComparisonConfig | None = None, quintic: Trajectory | None = None
) -> dict[str, Trajectory]:
    """The five trajectories, in :data:`METHOD_NAMES` order (for tables and plots).

    ``quintic``: the planner's own trajectory (see :func:`plan_spec`); without
    it the quintic is eq. 7 solved for the spec's end point and duration.
    """
    # The solver stack (scipy.interpolate, OSQP, casadi) loads here, not when rampctl imports this module.
    from controller.baselines.bezier import bezier_trajectory
    from controller.baselines.bspline import bspline_trajectory
    from controller.baselines.mpc import mpc_trajectory
    from controller.baselines.nmpc import nmpc_trajectory
    from controller.baselines.quintic import quintic_trajectory

    cfg = config or ComparisonConfig()
    step = cfg.step_s
    return {  # keys in METHOD_NAMES order
        "quintic": quintic if quintic is not None else quintic_trajectory(spec, step_s=step),
        "bezier": bezier_trajectory(spec, config=cfg.bezier, step_s=step),
        "bspline": bspline_trajectory(spec, config=cfg.bspline, step_s=step),
        "mpc": mpc_trajectory(spec, config=cfg.mpc, step_s=step),
        "nmpc": nmpc_trajectory(spec, config=cfg.nmpc, step_s=step),
    }


def comparison_table(trajectories: Mapping[str, Trajectory]) -> pd.DataFrame:
    """One row per trajectory: ``method`` then :data:`TABLE_COLUMNS`."""
    rows = [{"method": name, **trajectory_metrics(traj)} for name, traj in trajectories.items()]
    return pd.DataFrame(rows, columns=["method", *TABLE_COLUMNS])


def compare_trajectories(
    spec: LaneChangeSpec, *, config: ComparisonConfig | None = None, quintic: Trajectory | None = None
) -> pd.DataFrame:
    """The comparison table for one spec (see :func:`build_trajectories`)."""
    return comparison_table(build_trajectories(spec, config=config, quintic=quintic))


def samples_frame(trajectories: Mapping[str, Trajectory]) -> pd.DataFrame:
    """Long format: method, t_s, x_m, y_m, heading_rad, speed_mps, curvature_1pm."""
    parts = []
    for name, traj in trajectories.items():
        parts.append(
            pd.DataFrame(
                {
                    "method": name,
                    "t_s": traj.t_s,
                    "x_m": traj.x_m,
                    "y_m": traj.y_m,
                    "heading_rad": traj.heading_rad,
                    "speed_mps": traj.speed_mps,
                    "curvature_1pm": trajectory_profile(traj).curvature_1pm,
                }
            )
        )
    return pd.concat(parts, ignore_index=True)


OUTPUT_FILES = {
    "table_csv": "trajectories.csv",
    "table_parquet": "trajectories.parquet",
    "samples_parquet": "trajectory_samples.parquet",
    "states_parquet": "start_states.parquet",
    "per_state_parquet": "trajectory_states.parquet",
    "ranks_csv": "trajectory_ranks.csv",
    "ranks_parquet": "trajectory_ranks.parquet",
}
TRAJECTORIES = files_only("trajectories directory", lambda name: name in OUTPUT_FILES.values())


def write_outputs(out_dir: str | Path, tables: Mapping[str, pd.DataFrame]) -> dict[str, Path]:
    """``key of OUTPUT_FILES -> frame``, all at once (a temporary directory renamed into
    place: never half written); CSV or parquet by the file name."""
    out = Path(out_dir)
    with staged_dir(out) as stage:
        for key, frame in tables.items():
            name = OUTPUT_FILES[key]
            if name.endswith(".csv"):
                frame.to_csv(stage / name, index=False)
            else:
                frame.to_parquet(stage / name, index=False)
    return {key: out / OUTPUT_FILES[key] for key in tables}


def comparison_tables(df: pd.DataFrame, trajectories: Mapping[str, Trajectory]) -> dict[str, pd.DataFrame]:
    """trajectories.csv, trajectories.parquet (the table) and trajectory_samples.parquet."""
    return {"table_csv": df, "table_parquet": df, "samples_parquet": samples_frame(trajectories)}


def write_comparison(df: pd.DataFrame, trajectories: Mapping[str, Trajectory], out_dir: str | Path) -> dict[str, Path]:
    return write_outputs(out_dir, comparison_tables(df, trajectories))


def spec_from_trajectory(
    scenario: Scenario, road: RoadGeometry, quintic: Trajectory, *, start: VehicleState | None = None
) -> LaneChangeSpec:
    """Boundary conditions of a planned lane change: its start (default the AV's), the plan's end."""
    from controller.baselines.quintic import av_start_state

    end = quintic.end_state()
    return LaneChangeSpec(
        start=av_start_state(scenario, road) if start is None else start,
        x_end_m=end.x_m,
        duration_s=float(quintic.t_s[-1]),
        y_end_m=end.y_m,
        v_end_mps=end.speed_mps,
        wheelbase_m=scenario.vehicle.wheelbase_m,
        limits=VehicleLimits.from_vehicle_config(scenario.vehicle),
    )


def plan_spec(
    scenario: Scenario,
    road: RoadGeometry,
    start: VehicleState | None = None,
    *,
    step_s: float = ComparisonConfig.step_s,
) -> tuple[LaneChangeSpec, Trajectory]:
    """Run the planner with no traffic from ``start`` (default: the AV's start, with the
    ramp end as the limit; another start has no limit); its chosen candidate as (spec,
    quintic trajectory)."""
    from controller.baselines.quintic import plan_without_traffic, trajectory_from_plan

    plan, solve_time_s = plan_without_traffic(scenario, road, start, x_limit_m=None if start is None else math.inf)
    quintic = trajectory_from_plan(plan, solve_time_s=solve_time_s, step_s=step_s)
    return spec_from_trajectory(scenario, road, quintic, start=start), quintic


def default_spec(scenario: Scenario, road: RoadGeometry) -> LaneChangeSpec:
    """The spec of the scenario's AV start and the planner's choice without traffic."""
    return plan_spec(scenario, road)[0]


# -- many start states: ranks with ties (Fig. 5) -----------------------------------------------
def tolerant_ranks(
    values: Sequence[float], *, rel_tol: float = TIE_REL_TOL, descending: bool = False
) -> tuple[list[int], list[bool]]:
    """Competition ranks (1 = lowest, or highest with ``descending``) in which a value only
    beats another by more than ``rel_tol`` of the larger magnitude: rank = 1 + the number
    of values clearly better. ``tied``: some other value lies within ``rel_tol``."""
    v = np.asarray(values, dtype=float)
    scale = np.maximum(np.abs(v)[:, None], np.abs(v)[None, :])
    diff = (v[None, :] - v[:, None]) * (-1.0 if descending else 1.0)  # [i, j] > 0: j is worse than i
    close = np.abs(diff) <= rel_tol * scale
    better = (diff < 0) & ~close  # [i, j]: j clearly better than i
    ranks = (1 + better.sum(axis=1)).astype(int).tolist()
    tied = (close.sum(axis=1) > 1).tolist()  # the diagonal is always close
    return ranks, tied


def with_ranks(per_state: pd.DataFrame) -> pd.DataFrame:
    """``per_state`` (one row per state and method) with ``<column>_rank`` and
    ``<column>_tied`` for each of :data:`RANKED_COLUMNS`, ranked within each state."""
    out = per_state.copy()
    for col in RANKED_COLUMNS:
        out[f"{col}_rank"], out[f"{col}_tied"] = 0, False
        for _, idx in out.groupby("state", sort=False).groups.items():
            ranks, tied = tolerant_ranks(out.loc[idx, col].to_numpy())
            out.loc[idx, f"{col}_rank"], out.loc[idx, f"{col}_tied"] = ranks, tied
    return out


def rank_summary(per_state: pd.DataFrame) -> pd.DataFrame:
    """Per ranked column and method: states, how often each rank, how often tied, the
    median value and the median ratio to the quintic of the same state."""
    rows = []
    n_methods = per_state["method"].nunique()
    for col in RANKED_COLUMNS:
        ref = per_state[per_state["method"] == "quintic"].set_index("state")[col]
        for method, r in per_state.groupby("method", sort=False):
            ranks = r[f"{col}_rank"]
            rows.append(
                {
                    "metric": col,
                    "method": method,
                    "states": len(r),
                    **{f"rank_{k}": int((ranks == k).sum()) for k in range(1, n_methods + 1)},
                    "tied": int(r[f"{col}_tied"].sum()),
                    "median_rank": float(ranks.median()),
                    "median": float(r[col].median()),
                    "median_ratio_to_quintic": float(np.median(r[col].to_numpy() / ref.reindex(r["state"]).to_numpy())),
                }
            )
    return pd.DataFrame(rows)


def compare_start_states(
    scenario: Scenario, road: RoadGeometry, states: Sequence[StartState], *, config: ComparisonConfig | None = None
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(per state and method: ``state`` then the table's columns and the ranks;
    per state: the start, the planner's end conditions and ``status``).

    A state where the planner finds no lane change, or a baseline fails, is kept in the
    second table with the reason as its status and left out of the ranks.
    """
    cfg = config or ComparisonConfig()
    tables = []
    infos = states_frame(list(states)).assign(x_end_m=math.nan, duration_s=math.nan, v_end_mps=math.nan, status="ok")
    for i, st in enumerate(states):
        try:
            spec, quintic = plan_spec(scenario, road, st.state, step_s=cfg.step_s)
            tables.append(comparison_table(build_trajectories(spec, config=cfg, quintic=quintic)).assign(state=st.name))
        except (TrajectoryError, ValueError) as exc:
            infos.loc[i, "status"] = f"skipped: {exc}"
            continue
        infos.loc[i, ["x_end_m", "duration_s", "v_end_mps"]] = (spec.x_end_m, spec.duration_s, spec.v_end_mps)
    if not tables:
        first = infos["status"].iloc[0] if len(infos) else "no start states"
        raise TrajectoryError(f"no start state gave a lane change ({first})")
    per_state = pd.concat(tables, ignore_index=True)
    per_state = per_state[["state", *(c for c in per_state.columns if c != "state")]]
    return with_ranks(per_state), infos


def state_tables(per_state: pd.DataFrame, states: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """start_states.parquet, trajectory_states.parquet and trajectory_ranks.csv/.parquet."""
    summary = rank_summary(per_state)
    return {"states_parquet": states, "per_state_parquet": per_state, "ranks_csv": summary, "ranks_parquet": summary}


def run_trajectories_command(
    scenario: Scenario,
    road: RoadGeometry,
    out_dir: str | Path,
    *,
    config: ComparisonConfig | None = None,
    sweep_dir: str | Path | None = None,
    max_states: int = DEFAULT_MAX_STATES,
    states: Sequence[StartState] | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """From the paper's start: plan, solve the four baselines on the same spec; then the
    same from every start state (``states``, else those of ``sweep_dir``'s proposed runs,
    else the grid). Writes the files; returns (the paper start's table, the rank summary)."""
    cfg = config or ComparisonConfig()
    if states is None:
        states = (
            sweep_start_states(Path(sweep_dir), scenario, road, max_states=max_states)
            if sweep_dir is not None
            else grid_start_states(scenario, road)
        )
    spec, quintic = plan_spec(scenario, road, step_s=cfg.step_s)
    trajectories = build_trajectories(spec, config=cfg, quintic=quintic)
    df = comparison_table(trajectories)
    per_state, infos = compare_start_states(scenario, road, states, config=cfg)
    write_outputs(out_dir, comparison_tables(df, trajectories) | state_tables(per_state, infos))
    return df, rank_summary(per_state)


def register_cli(sub: Any, scenario_args: Callable[[Any], None]) -> None:
    """``rampctl trajectories`` (picked up by :mod:`controller.cli`)."""
    p = add_command(
        sub, "trajectories", _cmd_trajectories, help="compare quintic, Bezier, B-spline, MPC and NMPC lane changes"
    )
    scenario_args(p)
    p.add_argument("--out", default=None, help="output directory (default: runs/<scenario>_trajectories)")
    p.add_argument(
        "--sweep",
        metavar="DIR",
        default=None,
        help="rank over the proposed method's lane-change start states in this sweep directory "
        "(default: a fixed grid of 25 start states, 10-26 m/s)",
    )
    p.add_argument(
        "--max-states",
        type=_count,
        default=DEFAULT_MAX_STATES,
        metavar="N",
        help=f"with --sweep: at most N start states, spread over the runs (0: all; default {DEFAULT_MAX_STATES})",
    )
    p.add_argument("--force", action="store_true", help="replace an earlier trajectories output at --out")


def _count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = -1
    if n < 0:
        raise InputError(f"--max-states: must be a whole number >= 0, got {text!r}")
    return n


def _cmd_trajectories(a: Any) -> int:
    from controller.config import load_scenario
    from controller.sumo.road import road_for

    sc = load_scenario(a.scenario, a.overrides)
    road = road_for(sc)
    out = Path(a.out) if a.out else Path("runs") / f"{sc.name}_trajectories"
    claim(out, TRAJECTORIES, force=a.force)
    try:
        df, ranks = run_trajectories_command(sc, road, out, sweep_dir=a.sweep, max_states=a.max_states)
    except TrajectoryError as exc:
        print(f"rampctl: trajectories failed: {exc}", file=sys.stderr)
        return 1
    with pd.option_context("display.width", 160, "display.float_format", "{:.4g}".format):
        print(df.to_string(index=False))
        print()
        print(ranks.to_string(index=False))
    print(f"output directory: {out}")
    return 0


__all__ = [
    "METHOD_NAMES",
    "TrajectoryError",
    "TABLE_COLUMNS",
    "ComparisonConfig",
    "RANKED_COLUMNS",
    "TIE_REL_TOL",
    "build_trajectories",
    "compare_start_states",
    "comparison_table",
    "compare_trajectories",
    "default_spec",
    "plan_spec",
    "run_trajectories_command",
    "samples_frame",
    "spec_from_trajectory",
    "rank_summary",
    "tolerant_ranks",
    "with_ranks",
    "write_comparison",
    "state_tables",
]
