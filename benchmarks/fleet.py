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

    .venv/bin/python -m benchmarks.fleet [--seeds 0 1 2] [--method proposed]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

import pandas as pd

from controller.config import load_scenario
from controller.run.loop import run_to_dir
from controller.run.spec import RunSpec

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "traffic.toml"


def side_by_side(seeds: list[int], method: str, tmp: Path) -> list[dict[str, float]]:
    rows = []
    for seed in seeds:
        row: dict[str, float] = {"seed": seed}
        for share in (0.0, 0.2):
            sc = load_scenario(SCENARIO, ["demand.main_veh_per_h=1200", f"fleet.av_share={share}"])
            s = run_to_dir(sc, RunSpec(distance_m=0.0, seed=seed, method=method), tmp / f"s{seed}_{share}")
            row[f"wall_{share:g}_s"] = s["timing"]["wall_s"]
            row[f"controller_{share:g}_s"] = s["timing"]["controller_s"]
            row[f"avs_{share:g}"] = s["av_count"]
        row["ratio"] = row["wall_0.2_s"] / row["wall_0_s"]
        rows.append(row)
    return rows


def dense_fleet(method: str, tmp: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Median controller time per step (us) by AVs acting (all steps; steps with none waiting), and
    by AVs waiting."""
    settings = ["demand.main_veh_per_h=1200", "demand.ramp_veh_per_h=1200", "fleet.av_share=1.0", "run.measure_s=120"]
    sc = load_scenario(SCENARIO, settings)
    run_to_dir(sc, RunSpec(distance_m=0.0, seed=0, method=method), tmp / "dense")
    timing = pd.read_parquet(tmp / "dense" / "step_timing.parquet")
    acting = timing[timing["avs_acting"] > 0]
    free = acting[acting["avs_waiting"] == 0]

    def medians(frame: pd.DataFrame, by: str) -> pd.DataFrame:
        return frame.groupby(by)["controller_ns"].agg(steps="size", median_us=lambda v: v.median() / 1e3)

    by_acting = medians(acting, "avs_acting").join(medians(free, "avs_acting"), rsuffix="_none_waiting")
    return by_acting, medians(acting, "avs_waiting")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--method", default="proposed")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        rows = side_by_side(args.seeds, args.method, tmp)
        print(f"600 s at 1200 veh/h, {args.method}: wall time with 20 % AVs against none (same arrivals)")
        print(f"{'seed':>4s} {'0 % s':>8s} {'20 % s':>8s} {'AVs':>4s} {'ctrl 20 % s':>12s} {'ratio':>6s}")
        for r in rows:
            print(
                f"{r['seed']:4.0f} {r['wall_0_s']:8.2f} {r['wall_0.2_s']:8.2f} {r['avs_0.2']:4.0f} "
                f"{r['controller_0.2_s']:12.2f} {r['ratio']:6.2f}"
            )
        print(f"median ratio {statistics.median(r['ratio'] for r in rows):.2f}")
        by_acting, by_waiting = dense_fleet(args.method, tmp)
        print(f"\ndense fleet ({args.method} drives every ramp vehicle): controller time per step by AVs acting")
        print(by_acting.to_string(float_format=lambda v: f"{v:.1f}"))
        print("\n... by AVs waiting (standing in the ramp lane)")
        print(by_waiting.to_string(float_format=lambda v: f"{v:.1f}"))


if __name__ == "__main__":
    main()
