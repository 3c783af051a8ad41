"""Planner speed: vectorised arrow cluster vs the per-candidate reference loop.

Run: ``.venv/bin/python -m benchmarks.planner [--repeats N] [--loop-repeats N]``; with
``--sweep DIR`` it reports the first plans of a sweep's runs instead (:func:`first_plan_stats`:
feasible share, chosen strictly inside the grid, reasons, mean speed, merges; with ``--why``
also :func:`first_plan_bound_stats`: where the loss would choose without the ramp-end bound).
Scene: the AV mid-manoeuvre on the ramp (heading and steering non-zero, so the
general boundary conditions are exercised) with three obstacles (FV on the main
lane, RV and the ramp leader on the ramp), 50 risk samples, default weights.
Every configuration is timed in the same run, in blocks of consecutive plans that
take turns, and reported as the median (and 10th/90th percentile) of single-plan
wall times; "tilted" repeats the vectorised timing with the obstacles at a 0.01 rad
heading (lateral motion: the general, slower prediction path); "rate" with the steering-rate
check of the proposed method (``tracking.max_steer_rate_radps`` = 0.5 rad/s: the third derivative of y(x) and one more
motion row). ``--before REV`` adds the "rate" timing of ``controller/planning/arrow_cluster.py`` as it was at git
revision REV (that file only, run on this tree's other modules), in the same turns, after checking that it
gives the same candidate table bit for bit.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import statistics
import subprocess
import time
import types
from pathlib import Path

import numpy as np

from controller.config import PlannerConfig, VehicleConfig
from controller.domain.state import Neighbour, VehicleState
from controller.planning.arrow_cluster import ArrowClusterPlanner, PlanRequest
from tests.oracles.planner_reference import plan_reference

SIZES = (10, 20, 40)
BLOCK = 20  # consecutive plans per size and turn
ROOT = Path(__file__).resolve().parent.parent


def planner_at(rev: str) -> type[ArrowClusterPlanner]:
    """``ArrowClusterPlanner`` of ``controller/planning/arrow_cluster.py`` at git revision ``rev``, that file
    alone (it imports the rest from this tree), to time side by side with this tree's in the same run."""
    path = "controller/planning/arrow_cluster.py"
    src = subprocess.run(["git", "show", f"{rev}:{path}"], cwd=ROOT, check=True, capture_output=True, text=True)
    module = types.ModuleType(f"arrow_cluster_at_{rev}")
    exec(compile(src.stdout, f"{rev}:{path}", "exec"), module.__dict__)
    cls: type[ArrowClusterPlanner] = module.ArrowClusterPlanner
    return cls


def scene(*, heading_rad: float = 0.0) -> tuple[VehicleState, list[Neighbour], dict]:
    """Start state, obstacles and plan keywords; ``heading_rad`` tilts the obstacles."""
    start = VehicleState(x_m=60.0, y_m=-3.2, heading_rad=0.02, speed_mps=22.0, accel_mps2=0.3, steer_rad=0.003)
    obstacles = [
        Neighbour("fv", 1, VehicleState(x_m=85.0, y_m=0.0, heading_rad=heading_rad, speed_mps=22.0)),
        Neighbour("rv", 0, VehicleState(x_m=40.0, y_m=-3.5, heading_rad=heading_rad, speed_mps=21.0)),
        Neighbour("lead", 0, VehicleState(x_m=110.0, y_m=-3.5, heading_rad=heading_rad, speed_mps=20.0)),
    ]
    kwargs = dict(y_target_m=0.0, x_limit_m=180.0, obstacles=obstacles, desired_speed_mps=26.4)
    return start, obstacles, kwargs


def _percentiles(samples: list[float]) -> tuple[float, float, float]:
    q = np.percentile(samples, [10, 50, 90])
    return float(q[0]), float(q[1]), float(q[2])


def first_plan_stats(sweep_dir: str, method: str = "proposed") -> dict[str, float]:
    """The first plan of every run of a sweep (each run's ``candidates.parquet``): the median share
    of feasible candidates, the share of runs whose chosen candidate lies strictly inside the grid
    (neither the first nor the last index of m or of n), the median count per reason, and the
    runs' mean speed and merge count."""
    from analysis.load import load_sweep  # pandas: only for this mode

    data = load_sweep(sweep_dir)
    runs = data.ok_runs[data.ok_runs["method"] == method]
    cands = data.candidates
    cands = cands[cands["run_id"].isin(runs["run_id"])]
    by_run = cands.groupby("run_id")
    M, N = by_run["m"].max() + 1, by_run["n"].max() + 1
    chosen = cands[cands["chosen"].astype(bool)].set_index("run_id")
    inside = (
        (chosen["m"] > 0)
        & (chosen["m"] < M[chosen.index] - 1)
        & (chosen["n"] > 0)
        & (chosen["n"] < N[chosen.index] - 1)
    )
    counts = cands.groupby(["run_id", "reason"], observed=False).size().unstack(fill_value=0)
    out = {
        "runs": float(len(runs)),
        "first_plans": float(by_run.ngroups),
        "feasible_share_median": float(by_run["feasible"].mean().median()),
        "chosen_inside_share": float(inside.mean()),
        "mean_speed_mps": float(runs["mean_speed_mps"].mean()),
        "merged": float(runs["merged"].sum()),
        "collisions": float(runs["collisions"].sum()),
    }
    out |= {f"reason_{r}_median": float(counts[r].median()) for r in counts.columns}
    return out


def first_plan_bound_stats(sweep_dir: str, method: str = "proposed") -> dict[str, float]:
    """Why the first plans choose where they do: each run's first plan is made again from the
    AV's recorded state at that step with the chosen end speed and no obstacles (the risk term
    barely moves the choice: 456 per obstacle far away, eq. 11), once with the ramp-end bound
    and once without it. Reports the share of chosen candidates on m's last index (the bound),
    the share whose choice without the bound lies beyond it, the median end distance chosen
    without the bound against the bound, and the median speed gain the lane change must make
    (end speed minus start speed), with the shares the same replans would choose strictly
    inside if the end speed were the start speed."""
    import json
    from pathlib import Path

    import pandas as pd

    from controller.config import load_scenario
    from controller.run import rundir
    from controller.sumo.road import road_for

    root = Path(sweep_dir)
    manifest = json.loads((root / "manifest.json").read_text())
    sc = load_scenario(Path(manifest["scenario_file"]), manifest.get("overrides", []))
    road = road_for(sc)
    planner = ArrowClusterPlanner(sc.planner, sc.vehicle, max_steer_rate_radps=sc.tracking.max_steer_rate_radps)
    runs = pd.read_parquet(root / "runs.parquet")
    runs = runs[(runs["method"] == method) & (runs["status"] == "ok")]
    kw = dict(
        y_target_m=road.main_lane_y_m,
        obstacles=[],
        desired_speed_mps=sc.av.desired_speed_mps,
        clear_y_m=road.lane_line_y_m + 0.5 * sc.vehicle.width_m,
    )
    bound_x = road.ramp_length_m - 0.5 * sc.vehicle.width_m  # as the method plans (ProposedMethod._try_plan)
    rows = []
    for run_id in runs["run_id"]:
        d = root / "runs" / run_id
        if not (d / rundir.CANDIDATES).is_file():
            continue
        c = pd.read_parquet(d / rundir.CANDIDATES)
        events = pd.read_parquet(d / "events.parquet")
        t_plan = float(events.loc[events["kind"] == "plan", "t_rel_s"].iloc[0])
        steps = pd.read_parquet(d / "steps.parquet")
        r = steps.loc[(steps["t_rel_s"] - t_plan).abs().idxmin()]
        start = VehicleState(
            x_m=r["av_x_m"],
            y_m=r["av_y_m"],
            heading_rad=r["av_heading_rad"],
            speed_mps=r["av_speed_mps"],
            accel_mps2=r["av_accel_mps2"],
        )
        chosen = c[c["chosen"].astype(bool)].iloc[0]
        v_end = float(chosen["v_end_mps"])
        free = planner.plan(PlanRequest(start, x_limit_m=np.inf, v_end_mps=v_end, **kw))
        same = planner.plan(PlanRequest(start, x_limit_m=bound_x, v_end_mps=start.speed_mps, **kw))
        M, N = int(c["m"].max()) + 1, int(c["n"].max()) + 1
        fm, fn = (int(same.candidates.m[same.chosen]), int(same.candidates.n[same.chosen])) if same.ok else (-1, -1)
        rows.append(
            {
                "last_m": int(chosen["m"]) == M - 1,
                "far_m": float(c["x_end_m"].max()),
                "free_x_e_m": float(free.candidates.x_end_m[free.chosen]) if free.ok else np.nan,
                "gain_mps": v_end - start.speed_mps,
                "same_inside": same.ok and 0 < fm < M - 1 and 0 < fn < N - 1,
            }
        )
    df = pd.DataFrame(rows)
    return {
        "first_plans": float(len(df)),
        "chosen_on_last_m_share": float(df["last_m"].mean()),
        "free_choice_beyond_bound_share": float((df["free_x_e_m"] > df["far_m"] + 1e-6).mean()),
        "free_x_e_median_m": float(df["free_x_e_m"].median()),
        "bound_x_e_median_m": float(df["far_m"].median()),
        "speed_gain_median_mps": float(df["gain_mps"].median()),
        "inside_share_if_end_speed_is_start_speed": float(df["same_inside"].mean()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2000, help="timed plans per size (vectorised)")
    ap.add_argument("--loop-repeats", type=int, default=5, help="timed plans per size (reference loop)")
    ap.add_argument(
        "--sweep", metavar="DIR", help="instead of timing: the first plans of a sweep's runs (first_plan_stats)"
    )
    ap.add_argument("--why", action="store_true", help="with --sweep: where the choice lies (first_plan_bound_stats)")
    ap.add_argument("--before", metavar="REV", help="also time the steering-rate planner of this git revision")
    args = ap.parse_args()
    if args.sweep:
        stats = first_plan_stats(args.sweep) | (first_plan_bound_stats(args.sweep) if args.why else {})
        for key, value in stats.items():
            print(f"{key:>40}: {value:.4g}")
        return
    vehicle = VehicleConfig()
    start, _, kwargs = scene()
    cfgs = {n: dataclasses.replace(PlannerConfig(), num_d=n, num_t=n, risk_samples=50) for n in SIZES}
    planners = {n: ArrowClusterPlanner(cfgs[n], vehicle) for n in SIZES}
    tilted = {n: ArrowClusterPlanner(cfgs[n], vehicle) for n in SIZES}
    rated = {n: ArrowClusterPlanner(cfgs[n], vehicle, max_steer_rate_radps=0.5) for n in SIZES}
    old = planner_at(args.before) if args.before else None
    before = {n: old(cfgs[n], vehicle, max_steer_rate_radps=0.5) for n in SIZES} if old else {}
    _, _, kwargs_tilted = scene(heading_rad=0.01)

    # warm-up (buffers, BLAS threads, caches) and a correctness cross-check
    for n in SIZES:
        for _ in range(50):
            planners[n].plan(PlanRequest(start, **kwargs))
            tilted[n].plan(PlanRequest(start, **kwargs_tilted))
            rated[n].plan(PlanRequest(start, **kwargs))
            if before:
                before[n].plan(PlanRequest(start, **kwargs))
    for n, planner in before.items():  # the same table bit for bit, or the comparison means nothing
        a, b = (
            rated[n].plan(PlanRequest(start, **kwargs)).candidates,
            planner.plan(PlanRequest(start, **kwargs)).candidates,
        )
        for name in b.COLUMNS:
            assert np.array_equal(getattr(a, name), getattr(b, name)), (n, name)
    vec: dict[int, list[float]] = {n: [] for n in SIZES}
    vec_tilted: dict[int, list[float]] = {n: [] for n in SIZES}
    vec_rated: dict[int, list[float]] = {n: [] for n in SIZES}
    vec_before: dict[int, list[float]] = {n: [] for n in SIZES}
    # blocks of BLOCK consecutive plans (a loop replanning every step), the sizes taking
    # turns so that machine noise hits every size alike
    for _ in range(max(1, args.repeats // BLOCK)):
        for n in SIZES:
            turns = (
                (planners[n], kwargs, vec[n]),
                (tilted[n], kwargs_tilted, vec_tilted[n]),
                (rated[n], kwargs, vec_rated[n]),
                *([(before[n], kwargs, vec_before[n])] if before else []),
            )
            for planner, kw, out in turns:
                for _ in range(BLOCK):
                    t0 = time.perf_counter()
                    planner.plan(PlanRequest(start, **kw))
                    out.append(time.perf_counter() - t0)
    loop: dict[int, list[float]] = {n: [] for n in SIZES}
    for _ in range(args.loop_repeats):
        for n in SIZES:
            t0 = time.perf_counter()
            plan_reference(cfgs[n], vehicle, PlanRequest(start, **kwargs))
            loop[n].append(time.perf_counter() - t0)
    for n in SIZES:  # same answer, or the timing means nothing
        for planner, rate in ((planners[n], math.inf), (rated[n], 0.5)):
            a = planner.plan(PlanRequest(start, **kwargs))
            r = plan_reference(cfgs[n], vehicle, PlanRequest(start, **kwargs), max_steer_rate_radps=rate)
            assert a.chosen == r.chosen and np.array_equal(a.candidates.reason, r.candidates.reason), (n, rate)

    print(
        f"planner benchmark: {len(kwargs['obstacles'])} obstacles, 50 risk samples, "
        f"{args.repeats} vectorised / {args.loop_repeats} loop plans per size, numpy {np.__version__}, "
        f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}"
    )
    print(
        f"{'cluster':>8} {'cands':>6} | {'vec p10':>8} {'median':>8} {'p90':>8} {'plans/s':>8} {'us/cand':>8}"
        f" | {'tilted':>8} {'rate':>8} | {'loop med':>9} {'plans/s':>8} {'us/cand':>8} | {'speed-up':>8}"
    )
    for n in SIZES:
        c = n * n
        p10, med, p90 = _percentiles(vec[n])
        med_t, med_r = _percentiles(vec_tilted[n])[1], _percentiles(vec_rated[n])[1]
        lmed = statistics.median(loop[n])
        print(
            f"{n:>3}x{n:<4} {c:>6} | {p10 * 1e3:>6.3f}ms {med * 1e3:>6.3f}ms {p90 * 1e3:>6.3f}ms {1 / med:>8.0f}"
            f" {med / c * 1e6:>8.3f} | {med_t * 1e3:>6.3f}ms {med_r * 1e3:>6.3f}ms"
            f" | {lmed * 1e3:>7.1f}ms {1 / lmed:>8.1f} {lmed / c * 1e6:>8.1f} | {lmed / med:>7.0f}x"
        )
    med20, loop20 = _percentiles(vec[20])[1], statistics.median(loop[20])
    rate20 = _percentiles(vec_rated[20])[1]
    print(
        f"20x20 median {med20 * 1e3:.3f} ms per plan ({med20 / 400 * 1e6:.2f} us per candidate), "
        f"{loop20 / med20:.0f}x faster than the per-candidate loop ({loop20 * 1e3:.1f} ms); "
        f"with the steering-rate check {rate20 * 1e3:.3f} ms"
    )
    for n in before:
        old_med = _percentiles(vec_before[n])[1]
        new_med = _percentiles(vec_rated[n])[1]
        print(
            f"{n}x{n} with the steering-rate check: {new_med * 1e3:.3f} ms against {old_med * 1e3:.3f} ms at "
            f"{args.before} in the same run (ratio {new_med / old_med:.3f})"
        )


if __name__ == "__main__":
    main()
