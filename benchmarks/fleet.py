"""Benchmark of the traffic experiment (docs/performance.md, "Fleets"): what a fleet of controlled AVs
costs against the same traffic without them, and the controller's time per step by the number of
AVs it drives.

1. ``scenarios/traffic.toml`` at a main flow of 1200 veh/h for its full 600 s window, with a 20 %
   share of proposed AVs and with none, side by side for each seed (the same arrivals): the wall
   time of each run and their ratio.
2. A dense fleet (every ramp vehicle an AV, ramp and main 1200 veh/h, 120 s window): the median
   controller time per step (``method.act`` of every AV, ``step_timing.parquet``) by the number of
   AVs acting in that step, over all steps and over the steps in which no AV waited (stood in the
   ramp lane: an AV that waits for a gap plans every step), and by the number of AVs waiting.
3. Per call, against the code it replaced (same invocation): the gap rollouts
   (``decision.evaluate_gaps``) against the step-by-step rollouts they replaced, kept as the tests'
   oracle (``tests/oracles/gap_reference.py``); ``QuinticTrajectory.sample``
   against the same quintic evaluated through numpy, and one plan of an AV standing 10 m before the
   ramp end among 20 main-lane vehicles, with the traffic stage skipped when nothing can be driven
   (``score_undrivable=False``, the control loop's) and without; the waiting AV's own plan (the
   short cluster, which can be driven from a stop) with the traffic stage in passes of
   ``OBSTACLE_CHUNK`` obstacles against all at once, and the same plan with the main lane queued
   beside the AV (it fails on traffic) as the method asks it (stopped after the first pass that
   leaves no candidate) against every pass; the ``idm_follower`` prediction of a merge's follower
   check against the plain integration it replaced (``tests/oracles/idm_follower_reference.py``),
   and a vehicle's lane coordinates against every segment ordered by distance
   (``tests/oracles/frenet_reference.py``).

Parts 1 and 2 run on this tree and, side by side in the same invocation, on ``--before`` (a git
revision, default 0d2868e: the tree before the exact savings of docs/performance.md, "Exact savings
in the follower check and the snapshot"; ``none`` to skip): that tree is extracted with
``git archive`` and this script runs there in a subprocess (``--measure``), one seed at a time
between this tree's runs, so both meet the same machine load.
Part 2 also gives the median over the steps with at least ``FLEET_TARGET_AVS`` AVs acting.

``--set KEY=VALUE`` (repeatable) applies a scenario key to this tree's runs of parts 1 and 2, the
0 % and the 20 % runs alike, not to ``--before``'s (which may not know it): with ``--before`` the
tree's own revision, the same code with and without the setting, side by side.

    .venv/bin/python -m benchmarks.fleet [--seeds 0 1 2] [--method proposed] [--before 0d2868e]
        [--set decision.gap_period_s=0.5 --set planner.search_period_s=0.5] [--skip-per-call]
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from controller.config import load_scenario
from controller.domain.bicycle import motion_along_path
from controller.domain.prediction import EgoMotion, predict
from controller.domain.state import Lane, Neighbour, VehicleState
from controller.methods.proposed import ProposedMethod
from controller.planning import arrow_cluster, quintic
from controller.planning.arrow_cluster import ArrowClusterPlanner, PlanRequest
from controller.planning.decision import Car, GapRules, evaluate_gaps
from controller.planning.plan import QuinticTrajectory
from controller.run.loop import run_to_dir
from controller.run.spec import RunSpec
from controller.sumo.road import road_for

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "traffic.toml"
FLEET_TARGET_AVS = 20  # issue 14: the controller's median time per step with this many AVs present


def side_by_side(seeds: list[int], method: str, tmp: Path, settings: tuple[str, ...] = ()) -> list[dict[str, Any]]:
    """Per seed: the wall and controller times of the run with 20 % AVs and without, their ratio,
    and a digest of the 20 % run's summary without its timing (equal digests: the same results);
    ``settings`` (``--set``) apply to both runs."""
    rows = []
    for seed in seeds:
        row: dict[str, Any] = {"seed": seed}
        for share in (0.0, 0.2):
            sc = load_scenario(SCENARIO, ["demand.main_veh_per_h=1200", f"fleet.av_share={share}", *settings])
            s = run_to_dir(sc, RunSpec(distance_m=0.0, seed=seed, method=method), tmp / f"s{seed}_{share}")
            row[f"wall_{share:g}_s"] = s["timing"]["wall_s"]
            row[f"controller_{share:g}_s"] = s["timing"]["controller_s"]
            row[f"avs_{share:g}"] = s["av_count"]
        results = {k: v for k, v in s.items() if k != "timing"}
        row["digest"] = hashlib.sha256(json.dumps(results, sort_keys=True, default=str).encode()).hexdigest()[:12]
        row["ratio"] = row["wall_0.2_s"] / row["wall_0_s"]
        rows.append(row)
    return rows


def dense_timing(method: str, tmp: Path, settings: tuple[str, ...] = ()) -> pd.DataFrame:
    """``step_timing.parquet`` of the dense fleet (with ``settings`` too)."""
    dense = ["demand.main_veh_per_h=1200", "demand.ramp_veh_per_h=1200", "fleet.av_share=1.0", "run.measure_s=120"]
    sc = load_scenario(SCENARIO, [*dense, *settings])
    run_to_dir(sc, RunSpec(distance_m=0.0, seed=0, method=method), tmp / "dense")
    return pd.read_parquet(tmp / "dense" / "step_timing.parquet")


def target_fleet(timing: pd.DataFrame) -> dict[str, float]:
    """Steps with at least FLEET_TARGET_AVS AVs acting, and their median controller ms per step."""
    many = timing.loc[timing["avs_acting"] >= FLEET_TARGET_AVS, "controller_ns"]
    return {"steps": float(many.size), "median_ms": float(many.median()) / 1e6 if many.size else math.nan}


def dense_fleet(timing: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Median controller time per step (us) by AVs acting (all steps; steps with none waiting), and
    by AVs waiting."""
    acting = timing[timing["avs_acting"] > 0]
    free = acting[acting["avs_waiting"] == 0]

    def medians(frame: pd.DataFrame, by: str) -> pd.DataFrame:
        return frame.groupby(by)["controller_ns"].agg(steps="size", median_us=lambda v: v.median() / 1e3)

    by_acting = medians(acting, "avs_acting").merge(
        medians(free, "avs_acting"), how="left", left_index=True, right_index=True, suffixes=("", "_none_waiting")
    )
    return by_acting, medians(acting, "avs_waiting")


def _median_us(fn: Callable[[], object], repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        fn()
        times.append(time.perf_counter_ns() - t0)
    return statistics.median(times) * 1e-3


def _array_sample(tr: QuinticTrajectory, t: float) -> tuple[float, ...]:
    """The sample's quintic through numpy's array evaluation (the code before quintic.evaluate_scalar)."""
    xr = float(quintic.evaluate(tr.b, t))
    xd, xdd = (float(quintic.evaluate(tr.b, t, order=r)) for r in (1, 2))
    y, yp, ypp = (float(quintic.evaluate(tr.a, xr, order=r)) for r in (0, 1, 2))
    v, acc, kappa = motion_along_path(x_dot_mps=xd, x_ddot_mps2=xdd, slope=yp, slope_dx_per_m=ypp)
    return xr, y, float(v), float(acc), float(kappa)


def per_call(repeats: int = 300) -> list[tuple[str, float, float]]:
    """(what, us, us of the baseline) per call."""
    sc = load_scenario(SCENARIO)
    planner = ArrowClusterPlanner(sc.planner, sc.vehicle)
    start = VehicleState(x_m=40.0, y_m=-3.5, heading_rad=0.0, speed_mps=22.0)
    kw = {"y_target_m": 0.0, "x_limit_m": 177.0, "desired_speed_mps": sc.av.desired_speed_mps}
    tr = planner.plan(PlanRequest(start, obstacles=[], **kw)).trajectory
    assert tr is not None
    main_lane = [
        Neighbour(
            f"m{i}", Lane.MAIN, VehicleState(x_m=-80.0 + 9.0 * i, y_m=0.0, heading_rad=0.0, speed_mps=8.0), 5.0, 1.8
        )
        for i in range(20)
    ]
    stopped = VehicleState(x_m=165.0, y_m=-3.5, heading_rad=0.0, speed_mps=0.0)
    lean = planner.plan(PlanRequest(stopped, obstacles=main_lane, **kw), score_undrivable=False)
    assert not lean.ok and lean.reasons["collision"] == 0  # nothing drivable: the case the skip is for
    road = road_for(sc)
    slow = ProposedMethod(sc, road).slow_planner  # the waiting AV's cluster: drivable, so it meets traffic
    half_width_m = 0.5 * sc.vehicle.width_m  # the method's ramp-end rule: the body off the ramp lane by its end
    slow_kw = {
        **kw,
        "x_limit_m": road.ramp_length_m - half_width_m,
        "clear_y_m": road.lane_line_y_m + half_width_m,
        "v_end_mps": sc.planner.slow_v_end_band_mps,
    }
    assert slow.plan(PlanRequest(stopped, obstacles=[], **slow_kw)).ok
    # the main lane queued beside the waiting AV: every candidate its kinematics allow collides
    queue = [dataclasses.replace(v, state=dataclasses.replace(v.state, x_m=v.state.x_m + 185.0)) for v in main_lane]
    blocked = PlanRequest(stopped, obstacles=queue, **slow_kw)
    lean_fail = slow.plan(blocked, score_undrivable=False)
    assert not lean_fail.ok and lean_fail.reasons["collision"] > 0

    def in_one_pass() -> object:
        chunk, arrow_cluster.OBSTACLE_CHUNK = arrow_cluster.OBSTACLE_CHUNK, len(main_lane)
        try:
            return slow.plan(PlanRequest(stopped, obstacles=main_lane, **slow_kw))
        finally:
            arrow_cluster.OBSTACLE_CHUNK = chunk

    from tests.oracles import gap_reference  # here: --measure runs this script on trees without them

    rules = GapRules.from_scenario(sc, road_for(sc))
    cars = [Car(f"m{i}", 100.0 + 30.0 * i, 20.0, 4.5, 0.1, sc.road.speed_limit_mps) for i in range(5)]

    def gaps(rollouts: Callable[..., object], x: float, v: float) -> Callable[[], object]:
        return lambda: rollouts(rules, x_m=x, speed_mps=v, ramp_leader=None, main=cars)

    from tests.oracles.frenet_reference import by_distance_order
    from tests.oracles.idm_follower_reference import full_follower_check, idm_followers

    # a merge's follower check: 3 main-lane vehicles behind the AV, 150 times, 300 candidates
    t = np.arange(150) * 0.1
    x = 150.0 + np.linspace(5.0, 15.0, 300) * t[:, None]
    u = np.clip(t[:, None] / np.linspace(3.0, 8.0, 300), 0.0, 1.0)
    y = road.ramp_lane_y_m + (road.main_lane_y_m - road.ramp_lane_y_m) * u**3 * (10.0 - 15.0 * u + 6.0 * u * u)
    ego = EgoMotion(x_m=x, y_m=y, speed_mps=np.gradient(x, t, axis=0), length_m=sc.vehicle.length_m)
    behind = main_lane[5:8]
    states = np.array([[n.state.x_m, n.state.y_m, 0.0, n.state.speed_mps, 0.0, n.length_m, n.width_m] for n in behind])
    frame = road.frame
    # the same check where every candidate conflicts early: two vehicles close behind the AV
    close = [
        dataclasses.replace(v, state=dataclasses.replace(v.state, x_m=x0, speed_mps=20.0))
        for v, x0 in zip(main_lane[:2], (140.0, 128.0), strict=True)
    ]
    method = ProposedMethod(sc, road)
    method.start(VehicleState(x_m=150.0, y_m=road.ramp_lane_y_m, heading_rad=0.0, speed_mps=10.0))
    motion = (t, x, y, np.asarray(ego.speed_mps))
    assert method._follower_conflicts(*motion, close).all()
    return [
        (
            "follower check, 2 close followers, 150 times x 300 candidates: stops once all conflict",
            _median_us(lambda: method._follower_conflicts(*motion, close), 30),
            _median_us(lambda: full_follower_check(method, *motion, close), 30),
        ),
        (
            "idm_follower prediction, 3 followers, 150 times x 300 candidates (by blocks, hoisted)",
            _median_us(lambda: predict(behind, t, model="idm_follower", ego=ego, follower=sc.planner.follower), 30),
            _median_us(lambda: idm_followers(states, t, ego, sc.planner.follower), 30),
        ),
        (
            "lane coordinates of a vehicle (ReferenceLine.to_lane) vs every segment by distance",
            _median_us(lambda: frame.to_lane(120.0, 1.0, 0.0), repeats),
            _median_us(lambda: by_distance_order(frame, 120.0, 1.0, 0.0), repeats),
        ),
        (
            "gap rollouts, 6 gaps, AV at 60 m, 18 m/s",
            _median_us(gaps(evaluate_gaps, 60.0, 18.0), 30),
            _median_us(gaps(gap_reference.evaluate_gaps, 60.0, 18.0), 30),
        ),
        (
            "gap rollouts, 6 gaps, AV standing at 165 m",
            _median_us(gaps(evaluate_gaps, 165.0, 0.0), 30),
            _median_us(gaps(gap_reference.evaluate_gaps, 165.0, 0.0), 30),
        ),
        (
            f"slow plan, 20 obstacles, {arrow_cluster.OBSTACLE_CHUNK} a pass vs all",
            _median_us(lambda: slow.plan(PlanRequest(stopped, obstacles=main_lane, **slow_kw)), repeats),
            _median_us(in_one_pass, repeats),
        ),
        (
            "slow plan that fails on traffic, 20 obstacles: stops after the first pass that leaves no candidate"
            " (score_undrivable=False) vs every pass",
            _median_us(lambda: slow.plan(blocked, score_undrivable=False), repeats),
            _median_us(lambda: slow.plan(blocked), repeats),
        ),
        (
            "QuinticTrajectory.sample",
            _median_us(lambda: tr.sample(1.23), repeats),
            _median_us(lambda: _array_sample(tr, 1.23), repeats),
        ),
        (
            "plan, stopped AV, 20 obstacles",
            _median_us(
                lambda: planner.plan(PlanRequest(stopped, obstacles=main_lane, **kw), score_undrivable=False), repeats
            ),
            _median_us(lambda: planner.plan(PlanRequest(stopped, obstacles=main_lane, **kw)), repeats),
        ),
    ]


class Before:
    """This script on another revision's tree, in a subprocess (``--measure``)."""

    def __init__(self, rev: str, tmp: Path) -> None:
        self.rev, self.tree = rev, tmp / f"before-{rev}"
        self.tree.mkdir()
        archive = subprocess.run(["git", "archive", rev], cwd=ROOT, check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(self.tree)], input=archive, check=True)
        shutil.copy(Path(__file__), self.tree / "benchmarks" / "fleet.py")

    def measure(self, what: str, method: str, seed: int = 0) -> dict[str, object]:
        env = {**os.environ, "PYTHONPATH": str(self.tree)}  # its controller package, not this tree's
        cmd = [sys.executable, "-m", "benchmarks.fleet", "--measure", what, "--method", method, "--seeds", str(seed)]
        out = subprocess.run(cmd, cwd=self.tree, env=env, check=True, capture_output=True, text=True).stdout
        return dict(json.loads(out.strip().splitlines()[-1]))


def measure(what: str, method: str, seed: int) -> dict[str, object]:
    """One part on this tree, as JSON-able numbers (what ``Before`` runs on the other tree)."""
    with tempfile.TemporaryDirectory() as d:
        if what == "side":
            return side_by_side([seed], method, Path(d))[0]
        timing = dense_timing(method, Path(d))
        return {"target": target_fleet(timing), "timing": timing.to_dict(orient="list")}


def _print_side(rows: list[dict[str, Any]], label: str, method: str) -> None:
    print(f"\n600 s at 1200 veh/h, {method}, {label}: wall time with 20 % AVs against none (same arrivals)")
    print(f"{'seed':>4s} {'0 % s':>8s} {'20 % s':>8s} {'AVs':>4s} {'ctrl 20 % s':>12s} {'ratio':>6s}  results")
    for r in rows:
        print(
            f"{r['seed']:4.0f} {r['wall_0_s']:8.2f} {r['wall_0.2_s']:8.2f} {r['avs_0.2']:4.0f} "
            f"{r['controller_0.2_s']:12.2f} {r['ratio']:6.2f}  {r['digest']}"
        )
    print(f"median ratio {statistics.median(r['ratio'] for r in rows):.2f}")


def _print_dense(timing: pd.DataFrame, label: str, method: str) -> None:
    by_acting, by_waiting = dense_fleet(timing)
    target = target_fleet(timing)
    print(f"\ndense fleet ({method} drives every ramp vehicle), {label}: controller time per step by AVs acting")
    print(by_acting.to_string(float_format=lambda v: f"{v:.1f}"))
    print("\n... by AVs waiting (standing in the ramp lane)")
    print(by_waiting.to_string(float_format=lambda v: f"{v:.1f}"))
    print(
        f"{label}: median controller time per step with >= {FLEET_TARGET_AVS} AVs acting: "
        f"{target['median_ms']:.2f} ms over {target['steps']:.0f} steps"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--method", default="proposed")
    ap.add_argument("--before", default="0d2868e", help="git revision measured side by side ('none': skip)")
    ap.add_argument("--skip-dense", action="store_true", help="leave out part 2 (the dense fleet)")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a scenario key for this tree's runs of parts 1 and 2 (not --before's), e.g. decision.gap_period_s=0.5",
    )
    ap.add_argument("--skip-per-call", action="store_true", help="leave out part 3 (per call)")
    ap.add_argument("--measure", choices=["side", "dense"], help=argparse.SUPPRESS)  # one part, as JSON
    args = ap.parse_args()
    if args.measure:
        print(json.dumps(measure(args.measure, args.method, args.seeds[0])))
        return
    settings = tuple(args.set)
    if not args.skip_per_call:
        print("per call, median us (baseline: the array code it replaced, same invocation)")
        for what, us, base in per_call():
            print(f"{what:32s} {us:9.1f} {base:9.1f}  x{base / us:.1f}")
    label = "this tree" + "".join(f", {s}" for s in settings)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        before = None if args.before == "none" else Before(args.before, tmp)
        now, then = [], []
        for seed in args.seeds:  # alternating, so that both meet the same load
            now += side_by_side([seed], args.method, tmp / f"now{seed}", settings)
            if before is not None:
                then.append(before.measure("side", args.method, seed))
        _print_side(now, label, args.method)
        if before is not None:
            _print_side(then, f"before ({before.rev})", args.method)
            same = [r["seed"] for r, b in zip(now, then, strict=True) if r["digest"] == b["digest"]]
            print(f"seeds with the same results (summary without timing) as before: {same or 'none'}")
        if args.skip_dense:
            return
        _print_dense(dense_timing(args.method, tmp / "dense_now", settings), label, args.method)
        if before is not None:
            timing = pd.DataFrame(before.measure("dense", args.method)["timing"])  # type: ignore[call-overload]
            _print_dense(timing, f"before ({before.rev})", args.method)


if __name__ == "__main__":
    main()
