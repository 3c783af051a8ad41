"""Benchmark of the lane-change trajectory methods: solve time per trajectory.

Builds the default spec of the paper scenario (the planner's choice with no
traffic), then times each method ``--repeats`` times after one warm-up call and
prints the median, minimum and maximum wall time per trajectory, plus the
comparison table. The quintic row is one ``ArrowClusterPlanner.plan`` call (all
M x N candidates, planner built once); "eq. 7 only" is the single boundary solve
for the chosen (x_e, T). NMPC time includes building the casadi NLP and IPOPT
solver, shown separately as "NMPC build".

    .venv/bin/python -m benchmarks.trajectories [--repeats 30] [--step 0.05]
"""

from __future__ import annotations

import argparse
import platform
import statistics
from collections.abc import Callable
from pathlib import Path
from time import perf_counter

import casadi
import osqp
import pandas as pd
import scipy

from controller.baselines.bezier import bezier_trajectory
from controller.baselines.bspline import bspline_trajectory
from controller.baselines.common import LaneChangeSpec, sample_times
from controller.baselines.compare import ComparisonConfig, build_trajectories, comparison_table, plan_spec
from controller.baselines.mpc import mpc_trajectory
from controller.baselines.nmpc import NMPCProblem, nmpc_trajectory
from controller.baselines.quintic import av_start_state, quintic_trajectory
from controller.config import load_scenario
from controller.planning.arrow_cluster import ArrowClusterPlanner, PlanRequest
from controller.sumo.road import road_for

ROOT = Path(__file__).resolve().parent.parent


def _repeat(fn: Callable[[], float], repeats: int) -> list[float]:
    fn()  # warm-up: imports, casadi/IPOPT/OSQP first-call costs
    return [fn() for _ in range(repeats)]


def _timed(fn: Callable[[], object]) -> Callable[[], float]:
    def run() -> float:
        t0 = perf_counter()
        fn()
        return perf_counter() - t0

    return run


def measure(spec: LaneChangeSpec, scenario, *, repeats: int, step_s: float) -> dict[str, list[float]]:
    sc = scenario
    planner = ArrowClusterPlanner(sc.planner, sc.vehicle)
    road = road_for(sc)
    start = av_start_state(sc, road)

    def plan() -> object:
        return planner.plan(
            PlanRequest(
                start,
                y_target_m=road.main_lane_y_m,
                x_limit_m=road.ramp_length_m,
                obstacles=(),
                desired_speed_mps=sc.av.desired_speed_mps,
            )
        )

    n = len(sample_times(spec.duration_s, step_s=step_s)) - 1
    nlp = NMPCProblem(wheelbase_m=spec.wheelbase_m, n_steps=n, step_s=spec.duration_s / n)
    # Method rows use each Trajectory's own solve_time_s (the time inside the method).
    return {
        "quintic (arrow cluster plan)": _repeat(_timed(plan), repeats),
        "quintic (eq. 7 only)": _repeat(lambda: quintic_trajectory(spec, step_s=step_s).solve_time_s, repeats),
        "bezier": _repeat(lambda: bezier_trajectory(spec, step_s=step_s).solve_time_s, repeats),
        "bspline": _repeat(lambda: bspline_trajectory(spec, step_s=step_s).solve_time_s, repeats),
        "mpc": _repeat(lambda: mpc_trajectory(spec, step_s=step_s).solve_time_s, repeats),
        "nmpc (NLP build + IPOPT)": _repeat(lambda: nmpc_trajectory(spec, step_s=step_s).solve_time_s, repeats),
        "nmpc (NLP prebuilt, IPOPT only)": _repeat(lambda: nlp.solve(spec).solve_time_s, repeats),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--step", type=float, default=ComparisonConfig.step_s, help="sample / MPC step in s")
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper.toml"))
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    spec, quintic = plan_spec(sc, road_for(sc), step_s=args.step)
    n = len(sample_times(spec.duration_s, step_s=args.step)) - 1
    print(
        f"# {platform.python_version()} on {platform.machine()} ({platform.processor() or 'cpu'}), "
        f"casadi {casadi.__version__}, osqp {osqp.__version__}, scipy {scipy.__version__}"
    )
    print(
        f"# spec: x {spec.start.x_m:g} -> {spec.x_end_m:.2f} m, y {spec.start.y_m:g} -> {spec.y_end_m:.2f} m, "
        f"T = {spec.duration_s:.3f} s, v {spec.start.speed_mps:g} -> {spec.v_end_mps:g} m/s; "
        f"{n} steps of {spec.duration_s / n:.4f} s; {args.repeats} repeats after a warm-up"
    )
    print(f"| {'method':32s} | median ms | min ms | max ms |")
    print(f"|{'-' * 34}|----------:|-------:|-------:|")
    for name, times in measure(spec, sc, repeats=args.repeats, step_s=args.step).items():
        ms = [1e3 * t for t in times]
        print(f"| {name:32s} | {statistics.median(ms):9.3f} | {min(ms):6.3f} | {max(ms):6.2f} |")
    df = comparison_table(build_trajectories(spec, config=ComparisonConfig(step_s=args.step), quintic=quintic))
    with pd.option_context("display.width", 200, "display.float_format", "{:.4g}".format):
        print()
        print(df.to_string(index=False))


if __name__ == "__main__":
    main()
