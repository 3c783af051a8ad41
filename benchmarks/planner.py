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
gives the same candidate table bit for bit, on the benchmark scene and on random scenes of several configurations
(:func:`same_plans`), and times the lane change's per-call pieces (:func:`per_call_us`: ``is_safe``,
``QuinticTrajectory.sample`` and ``motion``) in this tree and in REV's (a ``git archive`` of it, run in a
subprocess), checking that they return the same values.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
import types
from pathlib import Path

import numpy as np

from controller.config import PlannerConfig, VehicleConfig, load_scenario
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


def _random_request(rng: np.random.Generator) -> PlanRequest:
    """A start on either lane, up to 8 obstacles (some moving sideways, some braking hard, trucks among
    them), a ramp end or none, a crossing rule, an end speed: the branches of the planner."""
    start = VehicleState(
        x_m=rng.uniform(0.0, 150.0),
        y_m=rng.uniform(-3.5, 0.0),
        heading_rad=rng.uniform(-0.12, 0.12),
        speed_mps=0.0 if rng.random() < 0.1 else rng.uniform(5.0, 33.0),
        accel_mps2=rng.uniform(-3.0, 3.0),
        steer_rad=rng.uniform(-0.03, 0.03),
    )
    obstacles = []
    for i in range(int(rng.integers(0, 9))):
        lane = int(rng.integers(0, 2))
        state = VehicleState(
            x_m=rng.uniform(0.0, 250.0),
            y_m=(-3.5 if lane == 0 else 0.0) + (0.0 if rng.random() < 0.8 else rng.uniform(-0.5, 0.5)),
            heading_rad=0.0 if rng.random() < 0.7 else rng.uniform(-0.02, 0.02),
            speed_mps=rng.uniform(0.0, 30.0),
            accel_mps2=0.0 if rng.random() < 0.5 else rng.uniform(-7.0, 2.0),
        )
        size = [(4.5, 1.8), (5.0, 2.0), (12.0, 2.5)][int(rng.integers(0, 3))]
        obstacles.append(Neighbour(f"o{i}", lane, state, length_m=size[0], width_m=size[1]))
    return PlanRequest(
        start,
        y_target_m=0.0 if rng.random() < 0.9 else -3.5,
        x_limit_m=float(rng.choice([math.inf, 180.0, start.x_m + rng.uniform(5.0, 120.0)])),
        obstacles=obstacles,
        desired_speed_mps=rng.uniform(15.0, 30.0),
        t_now_s=rng.uniform(0.0, 30.0),
        v_end_mps=rng.uniform(0.0, 30.0) if rng.random() < 0.5 else None,
        clear_y_m=-0.75 if rng.random() < 0.4 else None,
    )


def same_plans(old: type[ArrowClusterPlanner], scenes: int, seed: int = 0) -> int:
    """Asserts that ``old`` and this tree's planner return the same plans bit for bit (every column of the
    candidate table, the coefficients, the choice, the reasons, the trajectory) on the benchmark scene
    and ``scenes`` random ones, for configurations that take every path of the planner (float32 and
    float64 samples, with and without the rate check, both end speeds, the three prediction models, no
    lateral or longitudinal risk weight, no post horizon), scoring undrivable plans or not. Returns the
    number of plans compared."""
    base, vehicle = PlannerConfig(), VehicleConfig()
    configs = [
        (dataclasses.replace(base, risk_samples=50), 0.5, np.float32),
        (base, math.inf, np.float32),
        (dataclasses.replace(base, num_d=9, num_t=7), 0.5, np.float64),
        (dataclasses.replace(base, xt_end_speed="free", num_d=8, num_t=9), 0.5, np.float32),
        (dataclasses.replace(base, prediction="idm_follower"), 0.5, np.float32),
        (dataclasses.replace(base, prediction="constant_acceleration", num_d=10, num_t=10), 0.02, np.float32),
        (dataclasses.replace(base, p1=0.0, num_d=6, num_t=5), 0.1, np.float32),
        (dataclasses.replace(base, p2=0.0, num_d=6, num_t=5), 0.1, np.float32),
        (dataclasses.replace(base, post_horizon_s=0.0, num_d=6, num_t=5), 0.1, np.float32),
    ]
    rng = np.random.default_rng(seed)
    start, _, kwargs = scene()
    requests = [PlanRequest(start, **kwargs)] + [_random_request(rng) for _ in range(scenes)]

    def same(a: object, b: object) -> bool:
        return np.asarray(a).dtype == np.asarray(b).dtype and np.array_equal(a, b, equal_nan=True)  # type: ignore[arg-type]

    count = 0
    for cfg, rate, dtype in configs:
        new_p = ArrowClusterPlanner(cfg, vehicle, sample_dtype=dtype, max_steer_rate_radps=rate)
        old_p = old(cfg, vehicle, sample_dtype=dtype, max_steer_rate_radps=rate)
        for i, request in enumerate(requests):
            for score in (True, False):
                a, b = new_p.plan(request, score_undrivable=score), old_p.plan(request, score_undrivable=score)
                where = (cfg, rate, i, score)
                assert (a.ok, a.chosen, a.reasons) == (b.ok, b.chosen, b.reasons), where
                for name in (*b.candidates.COLUMNS, "yx_coeffs", "xt_coeffs"):
                    assert same(getattr(a.candidates, name), getattr(b.candidates, name)), (name, *where)
                if a.trajectory is not None and b.trajectory is not None:
                    ta, tb = a.trajectory, b.trajectory
                    assert same(ta.a, tb.a) and same(ta.b, tb.b), where
                    assert (ta.x_end_m, ta.t_end_s, ta.v_end_mps) == (tb.x_end_m, tb.t_end_s, tb.v_end_mps), where
                count += 1
    return count


def per_call_us(repeats: int) -> dict[str, tuple[float, str]]:
    """Median microseconds per call of the lane change's per-step pieces (issue 14 item 7) and a digest
    of what they return: ``is_safe`` (the replanning check, paper scenario's planner with its
    ``idm_follower`` prediction) against the benchmark scene's three obstacles and against the FV alone,
    ``QuinticTrajectory.sample`` within the manoeuvre and after it, ``motion`` at 60 times; on the
    trajectory the paper scenario's planner chooses in the benchmark scene with the FV only."""
    sc = load_scenario(ROOT / "scenarios" / "paper.toml", [])
    planner = ArrowClusterPlanner(sc.planner, sc.vehicle, max_steer_rate_radps=sc.tracking.max_steer_rate_radps)
    start, obstacles, kwargs = scene()
    plan = planner.plan(PlanRequest(start, **(kwargs | {"obstacles": obstacles[:1]})))
    tr = plan.trajectory
    assert tr is not None
    t = np.linspace(0.0, tr.t_end_s + 2.0, 60)
    calls = {
        "is_safe, 3 obstacles": lambda: planner.is_safe(tr, t_from_s=1.0, obstacles=obstacles),
        "is_safe, the FV": lambda: planner.is_safe(tr, t_from_s=1.0, obstacles=obstacles[:1]),
        "QuinticTrajectory.sample": lambda: tr.sample(1.3),
        "QuinticTrajectory.sample after T": lambda: tr.sample(tr.t_end_s + 1.0),
        "QuinticTrajectory.motion, 60 times": lambda: tr.motion(t),
    }
    out = {}
    for name, call in calls.items():
        for _ in range(200):
            result = call()
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            call()
            times.append(time.perf_counter() - t0)
        exact = (
            b"".join(np.asarray(r).tobytes() for r in result) if isinstance(result, tuple) else repr(result).encode()
        )
        out[name] = (statistics.median(times) * 1e6, hashlib.sha256(exact).hexdigest()[:12])
    return out


def per_call_at(rev: str, repeats: int) -> dict[str, tuple[float, str]]:
    """:func:`per_call_us` on the tree of git revision ``rev`` (a ``git archive`` of it, in a subprocess
    whose imports resolve to it)."""
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "archive", rev], cwd=ROOT, check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        code = f"import json, runpy; print(json.dumps(runpy.run_path({__file__!r})['per_call_us']({repeats})))"
        env = os.environ | {"PYTHONPATH": tmp}
        done = subprocess.run(
            [sys.executable, "-c", code], cwd=tmp, env=env, check=True, capture_output=True, text=True
        )
    return {name: (float(us), digest) for name, (us, digest) in json.loads(done.stdout).items()}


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
    ap.add_argument("--check-scenes", type=int, default=100, help="with --before: random scenes compared (same_plans)")
    ap.add_argument("--call-repeats", type=int, default=3000, help="timed calls of each per-call piece (per_call_us)")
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
    compared = same_plans(old, args.check_scenes) if old else 0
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
    print(f"{'cluster':>8} {'configuration':>14} | {'p10 ms':>7} {'median':>7} {'p90':>7}")
    for n in SIZES:
        for label, times in (("no rate", vec), ("tilted", vec_tilted), ("rate", vec_rated), (args.before, vec_before)):
            if times[n]:
                p10, med, p90 = _percentiles(times[n])
                print(f"{n:>3}x{n:<4} {label:>14} | {p10 * 1e3:>7.3f} {med * 1e3:>7.3f} {p90 * 1e3:>7.3f}")
    for n in before:
        old_med = _percentiles(vec_before[n])[1]
        new_med = _percentiles(vec_rated[n])[1]
        print(
            f"{n}x{n} with the steering-rate check: {new_med * 1e3:.3f} ms against {old_med * 1e3:.3f} ms at "
            f"{args.before} in the same run (ratio {new_med / old_med:.3f})"
        )
    if args.before:
        print(f"{compared} plans identical bit for bit to {args.before}'s (same_plans)")
    now_calls = per_call_us(args.call_repeats)
    then_calls = per_call_at(args.before, args.call_repeats) if args.before else {}
    print(f"{'per call':>36} | {'us':>7}" + (f" | {args.before:>9} us {'ratio':>6}" if then_calls else ""))
    for name, (us, digest) in now_calls.items():
        line = f"{name:>36} | {us:>7.1f}"
        if name in then_calls:
            then_us, then_digest = then_calls[name]
            assert digest == then_digest, (name, "returns something else than at", args.before)
            line += f" | {then_us:>12.1f} {us / then_us:>6.3f}"
        print(line)


if __name__ == "__main__":
    main()
