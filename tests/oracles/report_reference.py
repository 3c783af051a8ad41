"""An independent reference for the report's per-method tables ("What the paper does not
report"): every row recomputed from the report's Definitions section, one run at a time in
plain Python, from ``runs.parquet`` and each run's recorded tables, without
:mod:`analysis.run_metrics`, :mod:`analysis.metrics` or :mod:`analysis.traffic`.

The keys are report.json's: ``"<group>: <label> [<unit>]"``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import pandas as pd

from analysis.metrics import PET_WARN_S, TTC_SAFE_S, merge_pet

SETTLE_S = 0.5  # followers are measured from this long after the AV's start
MIN_REF_SPEED_MPS = 1.0  # a follower's reference speed is at least this
HARD_BRAKE_MPS2 = -3.0
LATERAL_JUMP_M = 1.0  # a lateral move this large in one step: SUMO's instant lane change
ROAD_END_MARGIN_M = 1.0  # the step this close to the road end is SUMO's emergency stop


def _values(values: Iterable[object]) -> list[float]:
    return [math.nan if v is None else float(v) for v in values]  # null: no value


def mean_finite(values: Iterable[object]) -> float:
    v = [x for x in _values(values) if math.isfinite(x)]
    return sum(v) / len(v) if v else math.nan


def std_finite(values: Iterable[object]) -> float:
    v = [x for x in _values(values) if math.isfinite(x)]
    if len(v) < 2:
        return math.nan
    m = sum(v) / len(v)
    return math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1))


def min_present(values: Iterable[object]) -> float:
    v = [x for x in _values(values) if not math.isnan(x)]  # inf is a value: never on a collision course
    return min(v) if v else math.nan


def median_present(values: Iterable[object]) -> float:
    v = sorted(x for x in _values(values) if not math.isnan(x))
    if not v:
        return math.nan
    mid = len(v) // 2
    return v[mid] if len(v) % 2 else 0.5 * (v[mid - 1] + v[mid])


def max_finite(values: Iterable[object]) -> float:
    v = [x for x in _values(values) if math.isfinite(x)]
    return max(v) if v else math.nan


def share_pct(values: Iterable[object]) -> float:
    v = _values(values)
    return 100.0 * sum(1 for x in v if x > 0) / len(v) if v else math.nan


def ssm_of_run(ssm: pd.DataFrame) -> dict[str, float]:
    """SUMO's SSM conflicts of one run: how many, smallest TTC and PET, largest DRAC."""
    rows = ssm.to_dict("records")
    return {
        "ssm_conflicts": float(len(rows)),
        "ssm_min_ttc_s": min_present(r["min_ttc_s"] for r in rows),
        "ssm_min_pet_s": min_present(r["pet_s"] for r in rows),
        "ssm_max_drac_mps2": max(
            (r["max_drac_mps2"] for r in rows if not math.isnan(r["max_drac_mps2"])), default=math.nan
        ),
    }


def followers_of_run(fcd: pd.DataFrame, tripinfo: pd.DataFrame, step_s: float) -> dict[str, float]:
    """The vehicles behind the AV in one run: those upstream of the AV when first seen from
    SETTLE_S on; their time lost against their first-seen speed, hardest braking, and SUMO's
    timeLoss of those whose trip ended."""
    seen = fcd[fcd["t_rel_s"] >= SETTLE_S - 1e-9]
    k_of = lambda t: int(round(t / step_s))  # noqa: E731
    av_x = {k_of(t): x for t, x in seen.loc[seen["vehicle_id"] == "av", ["t_rel_s", "x_m"]].itertuples(index=False)}
    last_k = max(av_x)
    lost, braking = {}, {}
    for vid, rows in seen[seen["vehicle_id"] != "av"].groupby("vehicle_id"):
        rows = rows[[k_of(t) <= last_k for t in rows["t_rel_s"]]].sort_values("t_rel_s")
        if rows.empty:
            continue
        first = rows.iloc[0]
        if first["x_m"] >= av_x[k_of(first["t_rel_s"])]:
            continue  # ahead of the AV
        ref = max(first["speed_mps"], MIN_REF_SPEED_MPS)
        lost[vid] = sum(max(0.0, 1.0 - v / ref) * step_s for v in rows["speed_mps"])
        braking[vid] = float(rows["accel_mps2"].min())
    arrived = [t for v, t in tripinfo[["vehicle_id", "time_loss_s"]].itertuples(index=False) if v in lost]
    return {
        "followers": float(len(lost)),
        "time_lost_s": sum(lost.values()),
        "min_accel_mps2": min(braking.values(), default=math.nan),
        "hard_brakers": float(sum(1 for a in braking.values() if a < HARD_BRAKE_MPS2)),
        "mean_timeloss_s": sum(arrived) / len(arrived) if arrived else math.nan,
    }


MIN_CHORD_M = 1e-3  # a step shorter than this has no direction: no curvature there


def comfort_of_run(steps: pd.DataFrame, step_s: float, road_end_x_m: float) -> dict[str, float]:
    """Peak |jerk| of the AV's acceleration and peak v^2 kappa of the driven path (kappa of the
    circle through three consecutive positions: 1/R = sin(angle at the middle one) * 2 / the
    chord from the first to the last, v their mean speed), the road-end step left out; no
    lateral value for a run that jumped lanes."""
    st = steps[steps["av_x_m"] < road_end_x_m - ROAD_END_MARGIN_M].sort_values("t_rel_s")
    a, y = st["av_accel_mps2"].to_numpy(float), st["av_y_m"].to_numpy(float)
    x = st["av_x_m"].to_numpy(float)
    jerk = max(abs(a[i + 1] - a[i]) / step_s for i in range(len(a) - 1))
    jumped = any(abs(y[i + 1] - y[i]) > LATERAL_JUMP_M for i in range(len(y) - 1))
    lats = []
    for i in range(len(y) - 2):
        (x0, y0), (x1, y1), (x2, y2) = (x[i], y[i]), (x[i + 1], y[i + 1]), (x[i + 2], y[i + 2])
        first, second = math.dist((x0, y0), (x1, y1)), math.dist((x1, y1), (x2, y2))
        if first <= MIN_CHORD_M or second <= MIN_CHORD_M:
            continue
        turn = math.atan2(y2 - y1, x2 - x1) - math.atan2(y1 - y0, x1 - x0)  # the heading change at the middle
        kappa = 2.0 * abs(math.sin(turn)) / math.dist((x0, y0), (x2, y2))
        speed = 0.5 * (first + second) / step_s
        lats.append(speed * speed * kappa)
    return {"jerk": jerk, "lat": math.nan if jumped or not lats else max(lats)}


def lane_change_ttc_of_run(steps: pd.DataFrame, start_s: float, end_s: float) -> dict[str, float]:
    """From the run's steps: the smallest 2-D TTC to any neighbour at the lane-change start
    and over [start, end], and over it to the main lane ahead and behind (NaN: no lane change)."""
    if not math.isfinite(start_s):
        return dict.fromkeys(("start", "over", "ahead", "behind"), math.nan)
    rows = steps.to_dict("records")
    at = [r for r in rows if r["t_rel_s"] == start_s]
    during = [r for r in rows if start_s <= r["t_rel_s"] <= (end_s if math.isfinite(end_s) else math.inf)]
    low = lambda key: min((float(r[key]) for r in during), default=math.inf)  # noqa: E731
    return {
        "start": float(at[0]["ttc_min_s"]),
        "over": low("ttc_min_s"),
        "ahead": low("ttc_main_ahead_s"),
        "behind": low("ttc_main_behind_s"),
    }


def method_rows(
    runs: pd.DataFrame,
    steps: pd.DataFrame,
    fcd: pd.DataFrame,
    ssm: pd.DataFrame,
    tripinfo: pd.DataFrame,
    *,
    step_s: float,
    road_end_x_m: float,
    main_lane_y_m: float,
    ramp_lane_y_m: float,
    vehicle_length_m: float,
) -> dict[str, float]:
    """Every row of the per-method tables for the complete runs ``runs`` of one method
    (straight from runs.parquet); the other tables hold at least those runs' rows."""
    ids = list(runs["run_id"])
    by_run = lambda df: {rid: df[df["run_id"] == rid] for rid in ids}  # noqa: E731
    s, f, t, c = by_run(ssm), by_run(fcd), by_run(tripinfo), by_run(steps)
    sm = [ssm_of_run(s[r]) for r in ids]
    fo = [followers_of_run(f[r], t[r], step_s) for r in ids]
    co = [comfort_of_run(c[r], step_s, road_end_x_m) for r in ids]
    lc = [
        lane_change_ttc_of_run(c[r], float(a), float(b))
        for r, a, b in zip(ids, runs["lane_change_start_s"].astype(float), runs["lane_change_end_s"].astype(float))
    ]
    changed = [x for x in lc if not math.isnan(x["over"])]
    # PET from SUMO's FCD: analysis.metrics.merge_pet (its own unit test: test_merge_pet_of_constant_speeds)
    pet = merge_pet(
        fcd[fcd["run_id"].isin(ids)],
        main_lane_y_m=main_lane_y_m,
        ramp_lane_y_m=ramp_lane_y_m,
        vehicle_length_m=vehicle_length_m,
    )
    pets = [float(v) for v in pet["pet_s"]]
    min_ttc = [math.inf if v is None or np.isnan(v) else v for v in runs["min_ttc_fv_s"]]  # null: never
    merge, safety, traffic = "Merge", "Safety", "Traffic behind the AV"
    return {
        f"{merge}: complete runs": float(len(ids)),
        f"{merge}: merged [%]": share_pct(runs["merged"].astype(float)),
        f"{merge}: stopped on the ramp [%]": share_pct(runs["stopped_on_ramp"].astype(float)),
        f"{merge}: merge position x, mean [m]": mean_finite(runs["merge_x_m"]),
        f"{merge}: merge position x, std [m]": std_finite(runs["merge_x_m"]),
        f"{merge}: lane-change start, mean [s]": mean_finite(runs["lane_change_start_s"]),
        f"{merge}: lane-change duration, mean [s]": mean_finite(runs["lane_change_duration_s"]),
        f"{safety}: runs with a collision [%]": share_pct(runs["collisions"]),
        f"{safety}: 2-D TTC to the FV, smallest [s]": min_present(min_ttc),
        f"{safety}: 2-D TTC to the FV, median of run minima [s]": median_present(min_ttc),
        f"{safety}: 2-D TTC to any neighbour at the lane-change start, smallest [s]": min_present(
            x["start"] for x in lc
        ),
        f"{safety}: 2-D TTC to any neighbour over the lane change, smallest [s]": min_present(x["over"] for x in lc),
        f"{safety}: ... median of run minima [s]": median_present(x["over"] for x in lc),
        f"{safety}: ... to the main lane ahead, smallest [s]": min_present(x["ahead"] for x in lc),
        f"{safety}: ... to the main lane behind, smallest [s]": min_present(x["behind"] for x in lc),
        f"{safety}: lane changes with a TTC below {TTC_SAFE_S:g} s [%]": (
            100.0 * sum(x["over"] < TTC_SAFE_S for x in changed) / len(changed) if changed else math.nan
        ),
        f"{safety}: lane changes never on a collision course (TTC inf throughout) [%]": (
            100.0 * sum(math.isinf(x["over"]) for x in changed) / len(changed) if changed else math.nan
        ),
        f"{safety}: PET at the merge, smallest [s]": min_present(pets),
        f"{safety}: PET at the merge, median [s]": median_present(pets),
        f"{safety}: ... to the main-lane leader, median [s]": median_present(float(v) for v in pet["pet_lead_s"]),
        f"{safety}: ... to the main-lane follower, median [s]": median_present(float(v) for v in pet["pet_follow_s"]),
        f"{safety}: merges with a PET below {PET_WARN_S:g} s [%]": (
            100.0 * sum(v < PET_WARN_S for v in pets if not math.isnan(v)) / sum(not math.isnan(v) for v in pets)
            if any(not math.isnan(v) for v in pets)
            else math.nan
        ),
        f"{safety}: runs with an SSM conflict [%]": share_pct(x["ssm_conflicts"] for x in sm),
        f"{safety}: SSM TTC, smallest [s]": min_present(x["ssm_min_ttc_s"] for x in sm),
        f"{safety}: SSM PET, smallest [s]": min_present(x["ssm_min_pet_s"] for x in sm),
        f"{safety}: SSM DRAC, largest [m/s^2]": max_finite(x["ssm_max_drac_mps2"] for x in sm),
        f"{traffic}: followers per run": mean_finite(x["followers"] for x in fo),
        f"{traffic}: time lost per run, mean [s]": mean_finite(x["time_lost_s"] for x in fo),
        f"{traffic}: time lost per run, max [s]": max_finite(x["time_lost_s"] for x in fo),
        f"{traffic}: SUMO timeLoss per arrived follower [s]": mean_finite(x["mean_timeloss_s"] for x in fo),
        f"{traffic}: hardest follower braking [m/s^2]": min_present(x["min_accel_mps2"] for x in fo),
        f"{traffic}: runs with a follower braking below {HARD_BRAKE_MPS2:g} m/s^2 [%]": share_pct(
            x["hard_brakers"] for x in fo
        ),
        "Comfort: peak |jerk|, median [m/s^3]": median_present(x["jerk"] for x in co),
        "Comfort: peak |jerk|, max [m/s^3]": max_finite(x["jerk"] for x in co),
        "Comfort: peak |lateral accel|, median [m/s^2]": median_present(x["lat"] for x in co),
        "Comfort: peak |lateral accel|, max [m/s^2]": max_finite(x["lat"] for x in co),
    }
