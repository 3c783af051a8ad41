"""The AV's effect on the vehicles behind it, from SUMO's FCD and tripinfo.

A *follower* is a background vehicle (or the FV/RV) that, when first seen after the AV
started, is upstream of the AV (its x below the AV's): the RV, main-lane vehicles behind,
and everything inserted later. Over the run, from :data:`SETTLE_S` after the AV's start to
its last step:

- ``time_lost_s``: ``sum max(0, 1 - v / v_ref) dt`` with ``v_ref`` the vehicle's speed when
  first seen, i.e. the time it lost against keeping that speed (SUMO's ``timeLoss`` measures
  against the desired speed, but only for trips that ended before the run did, so it is
  reported beside this one, for those vehicles);
- ``min_accel_mps2``: its hardest braking; a follower *brakes hard* below
  :data:`HARD_BRAKE_MPS2` (~0.3 g, a common harsh-braking threshold in naturalistic data).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from analysis.metrics import per_run
from controller.domain.ids import AV_ID

HARD_BRAKE_MPS2 = -3.0
# The RV is inserted 15.5 m (net) behind the AV at 22 m/s, inside Krauss's safe gap, so it
# brakes at 4.5 m/s^2 for the first 0.3 s of every run whatever the method: left out.
SETTLE_S = 0.5
MIN_REF_SPEED_MPS = 1.0  # a vehicle first seen (nearly) standing has no meaningful speed to lose

FOLLOWER_COLUMNS = [
    "run_id",
    "method",
    "vehicle_id",
    "first_t_rel_s",
    "first_x_m",
    "ref_speed_mps",
    "min_speed_mps",
    "min_accel_mps2",
    "time_lost_s",
]


def followers(fcd: pd.DataFrame, *, step_s: float, settle_s: float = SETTLE_S) -> pd.DataFrame:
    """One row per (run, follower): columns :data:`FOLLOWER_COLUMNS`."""
    if fcd.empty:
        return pd.DataFrame(columns=FOLLOWER_COLUMNS)
    window = fcd[fcd["t_rel_s"] >= settle_s - 1e-9].assign(k=lambda f: np.rint(f["t_rel_s"] / step_s).astype(int))
    av = window.loc[window["vehicle_id"] == AV_ID, ["run_id", "k", "x_m"]].rename(columns={"x_m": "av_x_m"})
    av_end = av.groupby("run_id")["k"].max()
    others = window[window["vehicle_id"] != AV_ID]
    others = others[others["k"] <= others["run_id"].map(av_end)].sort_values(["run_id", "vehicle_id", "k"])
    first = others.groupby(["run_id", "vehicle_id"], sort=False).head(1).merge(av, on=["run_id", "k"])
    behind = first[first["x_m"] < first["av_x_m"]]
    if behind.empty:
        return pd.DataFrame(columns=FOLLOWER_COLUMNS)
    ids = pd.MultiIndex.from_frame(behind[["run_id", "vehicle_id"]])
    rows = others.set_index(["run_id", "vehicle_id"]).loc[ids].reset_index()
    ref = rows.groupby(["run_id", "vehicle_id"])["speed_mps"].transform("first").clip(lower=MIN_REF_SPEED_MPS)
    rows["lost_s"] = np.maximum(0.0, 1.0 - rows["speed_mps"] / ref) * step_s
    g = rows.groupby(["run_id", "vehicle_id"], sort=False)
    out = pd.DataFrame(
        {
            "method": g["method"].first(),
            "first_t_rel_s": g["t_rel_s"].first(),
            "first_x_m": g["x_m"].first(),
            "ref_speed_mps": g["speed_mps"].first(),
            "min_speed_mps": g["speed_mps"].min(),
            "min_accel_mps2": g["accel_mps2"].min(),
            "time_lost_s": g["lost_s"].sum(),
        }
    ).reset_index()
    return out[FOLLOWER_COLUMNS]


FOLLOWERS_PER_RUN = {  # follower_metrics' column: (column of followers(), aggregation over the run's followers)
    "followers": ("run_id", "size"),
    "followers_time_lost_s": ("time_lost_s", "sum"),
    "follower_mean_time_lost_s": ("time_lost_s", "mean"),
    "followers_min_accel_mps2": ("min_accel_mps2", "min"),
    "followers_hard_braking": ("min_accel_mps2", lambda a: int((a < HARD_BRAKE_MPS2).sum())),
}
ARRIVED_PER_RUN = {"followers_arrived": ("run_id", "size"), "follower_mean_timeloss_s": ("time_loss_s", "mean")}


def follower_metrics(follow: pd.DataFrame, tripinfo: pd.DataFrame, run_ids: pd.Series) -> pd.DataFrame:
    """Per run: followers, their total and mean time lost, hardest braking, hard brakers,
    and SUMO's mean timeLoss over the followers whose trip ended within the run."""
    out = per_run(run_ids, follow, FOLLOWERS_PER_RUN)
    if not tripinfo.empty and not follow.empty:
        trips = tripinfo.merge(follow[["run_id", "vehicle_id"]], on=["run_id", "vehicle_id"])
        arrived = per_run(run_ids, trips, ARRIVED_PER_RUN)
        out = out.merge(arrived, on="run_id", how="left")
    else:
        out = out.assign(followers_arrived=0, follower_mean_timeloss_s=math.nan)
    for c in ("followers", "followers_hard_braking", "followers_arrived"):
        out[c] = out[c].fillna(0).astype(int)
    out["followers_time_lost_s"] = out["followers_time_lost_s"].fillna(0.0)
    return out


def time_space(fcd: pd.DataFrame, run_id: str) -> pd.DataFrame:
    """FCD of one run from the AV's start on (t_rel_s, vehicle_id, x_m, y_m, speed_mps,
    accel_mps2), for a time-space diagram."""
    r = fcd[(fcd["run_id"] == run_id) & (fcd["t_rel_s"] >= -1e-9)]
    return r[["t_rel_s", "vehicle_id", "x_m", "y_m", "speed_mps", "accel_mps2"]].reset_index(drop=True)
