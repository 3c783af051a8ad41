"""The merging measures of one or more sweep directories, side by side (a "before/after" table).

Run: ``.venv/bin/python -m benchmarks.merge_claims DIR [DIR ...] [--method proposed]``

Per directory and method: runs, merged, ramp stops, AV-caused collisions (the project's
check and SUMO's), mean speed over runs and its std, decision time mean and std; for a
method with a first plan (``candidates.parquet``): the median feasible share of the first
plan's candidates and the share of first plans whose chosen candidate is strictly inside
the grid (neither index on the first or last row of its sampling dimension). Diagnostics of
the unmet floors (docs/planner-results.md): the seed with the lowest mean speed, the std over
runs without it, the share of runs deciding within 1 ms of the most common decision time, and
the largest executed steering rate.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from controller.run import rundir


def first_plan_measures(root: Path, run_ids: list[str]) -> tuple[float, float, int]:
    """(median feasible share, share chosen strictly inside, plans read)."""
    shares, inside = [], []
    for run_id in run_ids:
        path = root / "runs" / run_id / rundir.CANDIDATES
        if not path.is_file():
            continue
        c = pd.read_parquet(path, columns=["m", "n", "feasible", "chosen"])
        shares.append(float(c["feasible"].mean()))
        chosen = c[c["chosen"]]
        if len(chosen):
            m, n = int(chosen["m"].iloc[0]), int(chosen["n"].iloc[0])
            inside.append(0 < m < c["m"].max() and 0 < n < c["n"].max())
    median = float(pd.Series(shares).median()) if shares else float("nan")
    return median, (sum(inside) / len(inside) if inside else float("nan")), len(shares)


def measures(root: Path, method: str) -> dict[str, object]:
    runs = pd.read_parquet(root / "runs.parquet")
    r = runs[runs["method"] == method]
    ok = r[r["status"] == "ok"]
    speed = ok["mean_speed_mps"].astype(float)
    decision = ok["decision_time_s"].astype(float).dropna()
    feasible, inside, plans = first_plan_measures(root, list(ok["run_id"]))
    by_seed = ok.groupby("seed")["mean_speed_mps"].mean()
    worst = by_seed.idxmin() if len(by_seed) else None
    others = speed[ok["seed"] != worst]
    modal = decision.round(3).mode()
    modal_share = float((abs(decision - modal.iloc[0]) <= 1e-3).mean()) if len(modal) else float("nan")
    return {
        "sweep": str(root),
        "method": method,
        "runs": len(r),
        "ok": len(ok),
        "merged": int(ok["merged"].astype(bool).sum()),
        "ramp_stops": int(ok["stopped_on_ramp"].astype(bool).sum()),
        "av_caused_collisions": int(ok["av_caused_collisions"].astype(float).sum()),
        "sumo_av_collider": int(ok["sumo_av_collider"].astype(float).sum()),
        "mean_speed_mps": round(float(speed.mean()), 2),
        "std_speed_over_runs_mps": round(float(speed.std(ddof=1)), 2),
        "decision_mean_s": round(float(decision.mean()), 3) if len(decision) else float("nan"),
        "decision_std_s": round(float(decision.std(ddof=1)), 3) if len(decision) > 1 else float("nan"),
        "first_plans": plans,
        "feasible_share_median": round(feasible, 4),
        "chosen_inside_share": round(inside, 3),
        "slowest_seed": worst,
        "slowest_seed_mean_speed_mps": round(float(by_seed.min()), 2) if len(by_seed) else float("nan"),
        "std_speed_without_slowest_seed_mps": round(float(others.std(ddof=1)), 2) if len(others) > 1 else float("nan"),
        "decision_at_modal_time_share": round(modal_share, 3),
        "max_steer_rate_radps": round(float(ok["max_steer_rate_radps"].astype(float).max()), 3),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sweeps", nargs="+", type=Path)
    p.add_argument("--method", action="append", default=None, help="default: every method of each sweep")
    a = p.parse_args(argv)
    rows = []
    for root in a.sweeps:
        methods = a.method or list(pd.read_parquet(root / "runs.parquet", columns=["method"])["method"].unique())
        rows += [measures(root, m) for m in methods]
    print(pd.DataFrame(rows).set_index(["sweep", "method"]).T.to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
