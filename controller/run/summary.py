"""The run summary (``summary.json``, one row of ``runs.parquet``): its schema, declared
once, and the one place every per-run scalar is computed from the run's records.

Cross-run and FCD-derived measures belong in ``analysis.metrics``; a new per-run scalar
is a field of :class:`RunSummary` computed in :func:`summarise`. NaN (``null`` in JSON)
means "not reached / not defined".
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, get_type_hints

import numpy as np
import pandas as pd

from controller import __version__
from controller.config import Scenario, VehicleConfig
from controller.domain.ids import AV_ID, FV_ID, RV_ID
from controller.domain.road import RoadGeometry
from controller.domain.state import Lane
from controller.run.contacts import Contact
from controller.run.perturbations import perturbation_summary_fields
from controller.run.spec import RunSpec
from controller.sumo.tools import sumo_version

STOP_SPEED_MPS = 0.1  # "stopped" below this


@dataclass(frozen=True)
class SumoCollision:
    """One collision SUMO reported with the AV involved."""

    t_rel_s: float
    collider: str
    victim: str
    type: str


@dataclass(frozen=True)
class Timing:
    """Wall-clock figures: the only summary values that differ between identical runs."""

    wall_s: float
    sumo_s: float  # in SUMO's step and the AV's placement
    controller_s: float  # in method.act
    controller_median_us: float  # per step
    controller_p95_us: float
    steps: int


@dataclass(frozen=True)
class RunSummary:
    status: str  # "ok": a summary exists only for a complete run
    method: str
    seed: int
    distance_m: float
    backend: str
    fv_id: str
    rv_id: str
    merged: bool  # ended centred in the main lane without any collision
    collisions: int  # partners, the larger of SUMO's and the project's count
    sumo_collisions: int
    project_collisions: int
    collision_partners: list[str]
    decision_time_s: float  # the method's lane-change decision, from the AV's start
    lane_change_start_s: float  # the AV first more than planner.lateral_done_m off the ramp centre
    lane_change_end_s: float  # ... then within it of the main-lane centre
    lane_change_duration_s: float
    merge_x_m: float  # AV front bumper at lane_change_end_s
    mean_speed_mps: float  # of the AV over the run
    std_speed_mps: float
    min_ttc_fv_s: float  # 2-D TTC (controller.domain.footprint.ttc_2d), inf when never finite
    ttc_fv_at_lane_change_start_s: float
    stopped_on_ramp: bool
    aborts: int
    replans: int
    end_reason: str  # "road_end", "timeout" or "left"
    duration_s: float
    sumo_version: str
    package_version: str
    scenario: str
    scenario_sha256: str
    # safety (docs/safety.md)
    min_ttc_rv_s: float
    min_ttc_s: float  # to any vehicle in range
    min_ttc_partner: str
    av_caused_collisions: int  # partners of a contact the AV caused, or of a SUMO collision with the AV as collider
    other_caused_collisions: int
    contact_kinds: list[str]
    sumo_av_collider: int  # partners of SUMO collisions with the AV as collider
    ramp_stop_x_m: float  # where the AV first stood in the ramp lane
    ramp_stop_room_m: float  # ramp length left there
    ramp_overrun_m: float  # see ramp_overrun_m()
    commits: int  # fallbacks that kept the path into the main lane
    # 2-D TTC to every vehicle in range (inf: none on a collision course), at the lane-change
    # start and its minimum from there to the lane-change end (or the run's end without one)
    ttc_at_lane_change_start_s: float
    ttc_main_ahead_at_lane_change_start_s: float  # main-lane vehicles ahead of the AV only
    ttc_main_behind_at_lane_change_start_s: float  # ... and behind it
    min_ttc_lane_change_s: float
    min_ttc_lane_change_partner: str
    min_ttc_main_ahead_lane_change_s: float
    min_ttc_main_behind_lane_change_s: float
    # the tracking layer (controller/run/vehicle.py): how the commands were executed, and the
    # largest |error| of the measured state against the reference, |steering| executed, its
    # |rate|, and the acceleration and deceleration (NaN: the AV never got a command)
    tracking: str  # tracking.mode
    max_lateral_error_m: float
    max_heading_error_rad: float
    max_steer_rad: float
    max_steer_rate_radps: float
    max_accel_mps2: float  # of av_accel_mps2 (SUMO's report), over the whole run
    max_decel_mps2: float  # ... its largest negative value, as a positive number
    timing: Timing
    # the traffic experiment (docs/traffic.md): a paper run has one AV and no traffic measures (NaN)
    experiment: str = "paper"
    av_count: int = 1  # AVs the run controlled
    av_merged: int = 0  # ... of which merged (``merged`` for each)
    av_ramp_stops: int = 0  # ... of which stood in the ramp lane (``stopped_on_ramp``)
    av_on_ramp_at_end: int = 0  # ... of which were still in the ramp lane when the run ended
    av_ttc_conflicts: int = 0  # (AV, vehicle) pairs whose 2-D TTC fell below measure.ttc_conflict_s
    measure_s: float = math.nan  # the measurement window (after the warm-up)
    inflow_veh_per_h: float = math.nan  # upstream and ramp loops, over the window
    throughput_veh_per_h: float = math.nan  # downstream loop, over the window
    main_delay_s_per_veh: float = math.nan  # mean timeLoss (tripinfo) of main-lane trips that ended in the window
    ramp_delay_s_per_veh: float = math.nan  # ... of ramp trips (human and AV)
    main_trips: int = 0  # the trips of those means
    ramp_trips: int = 0
    co2_g_per_km: float = math.nan  # every vehicle's CO2 per km driven in the window (edge emissions)
    ssm_conflicts: int = 0  # SUMO's SSM conflicts with a TTC below measure.ttc_conflict_s that began in the window

    def to_dict(self, perturbations: dict[str, float]) -> dict[str, Any]:
        return {**dataclasses.asdict(self), **perturbations}


def summary_columns() -> dict[str, type]:
    """Every key of ``summary.json`` (``timing`` flattened to ``timing_*``) with its Python type:
    :class:`RunSummary`'s fields and each perturbation's fields (floats)."""
    cols: dict[str, type] = {}
    for name, tp in get_type_hints(RunSummary).items():
        if tp is Timing:
            cols.update({f"timing_{k}": t for k, t in get_type_hints(Timing).items()})
        else:
            cols[name] = getattr(tp, "__origin__", tp)
    cols.update({k: float for k in perturbation_summary_fields()})
    return cols


def _first_time(mask: np.ndarray, t: np.ndarray) -> float:
    idx = np.flatnonzero(mask)
    return float(t[idx[0]]) if idx.size else math.nan


def _min_finite(values: pd.Series) -> float:
    v = values.to_numpy(dtype=float)
    v = v[~np.isnan(v)]
    return float(v.min()) if v.size else math.inf


def _max_abs(values: pd.Series) -> float:
    """Largest |value| ignoring NaN; NaN when there is none."""
    v = np.abs(values.to_numpy(dtype=float))
    v = v[~np.isnan(v)]
    return float(v.max()) if v.size else math.nan


def ramp_overrun_m(road: RoadGeometry, veh: VehicleConfig, steps: pd.DataFrame) -> float:
    """How far (m) any corner of the AV's body got past the ramp end while still on the
    ramp-lane side of the lane line; 0 when it never did (the merge was not forced)."""
    x, y, h = (steps[c].to_numpy(dtype=float) for c in ("av_x_m", "av_y_m", "av_heading_rad"))
    c, s = np.cos(h), np.sin(h)
    line = road.lane_line_y_m
    ramp_side = 1.0 if road.ramp_lane_y_m > line else -1.0
    worst = 0.0
    for back in (0.0, veh.length_m):  # front and rear corners
        for lat in (-0.5 * veh.width_m, 0.5 * veh.width_m):
            cx, cy = x - back * c - lat * s, y - back * s + lat * c
            past = cx[ramp_side * (cy - line) > 0] - road.ramp_length_m
            if past.size:
                worst = max(worst, float(past.max()))
    return worst


def summarise(
    sc: Scenario,
    road: RoadGeometry,
    spec: RunSpec,
    steps: pd.DataFrame,
    *,
    decision_time_s: float | None,
    event_kinds: Sequence[str],
    contacts: Sequence[Contact],
    sumo_collisions: Sequence[SumoCollision],
    end_reason: str,
    timing: Timing,
    vid: str = AV_ID,
) -> RunSummary:
    """The run's summary; ``vid``: the controlled vehicle (a fleet's AV: :func:`av_measures`)."""
    t = steps["t_rel_s"].to_numpy()
    y = steps["av_y_m"].to_numpy()
    x = steps["av_x_m"].to_numpy()
    speed = steps["av_speed_mps"]
    done = sc.planner.lateral_done_m
    lc_start = _first_time(np.abs(y - road.ramp_lane_y_m) > done, t)
    after = t >= (lc_start if math.isfinite(lc_start) else math.inf)
    lc_end = _first_time(after & (np.abs(y - road.main_lane_y_m) <= done), t)
    ttc = steps["ttc_fv_s"].to_numpy(dtype=float)
    ttc_finite = ttc[np.isfinite(ttc)]
    i_start = np.flatnonzero(t == lc_start)
    others = sorted({c.other for c in contacts})
    collided_with = sorted({c.victim if c.collider == vid else c.collider for c in sumo_collisions})
    av_caused = {c.other for c in contacts if c.av_at_fault} | {c.victim for c in sumo_collisions if c.collider == vid}
    not_av = (
        {c.other for c in contacts if not c.av_at_fault} | {c.collider for c in sumo_collisions if c.victim == vid}
    ) - av_caused
    stopped = (speed < STOP_SPEED_MPS) & (steps["av_lane"] == Lane.RAMP)
    first_stop = np.flatnonzero(stopped.to_numpy())
    stop_x = float(steps["av_x_m"].iloc[first_stop[0]]) if first_stop.size else math.nan
    min_ttc = _min_finite(steps["ttc_min_s"])
    i_min = steps["ttc_min_s"].astype(float).idxmin() if steps["ttc_min_s"].notna().any() else None
    conflict = steps["ttc_min_s"].to_numpy(dtype=float) < sc.measure.ttc_conflict_s
    merged = bool(math.isfinite(lc_end)) and not collided_with and not others
    manoeuvre = steps[(t >= lc_start) & (t <= (lc_end if math.isfinite(lc_end) else math.inf))]
    lc_ttc = _min_finite(manoeuvre["ttc_min_s"])
    i_lc = manoeuvre["ttc_min_s"].astype(float).idxmin() if math.isfinite(lc_ttc) else None

    def at_start(column: str) -> float:
        return float(steps[column].iloc[i_start[0]]) if i_start.size else math.nan

    def over_manoeuvre(column: str) -> float:
        return _min_finite(manoeuvre[column]) if len(manoeuvre) else math.nan

    return RunSummary(
        status="ok",
        method=spec.method,
        seed=spec.seed,
        distance_m=spec.distance_m,
        backend=spec.backend,
        fv_id=FV_ID,
        rv_id=RV_ID,
        merged=merged,
        collisions=max(len(collided_with), len(others)),
        sumo_collisions=len(collided_with),
        project_collisions=len(others),
        collision_partners=sorted(set(others) | set(collided_with)),
        decision_time_s=decision_time_s if decision_time_s is not None else math.nan,
        lane_change_start_s=lc_start,
        lane_change_end_s=lc_end,
        lane_change_duration_s=lc_end - lc_start,
        merge_x_m=float(x[np.flatnonzero(t == lc_end)[0]]) if math.isfinite(lc_end) else math.nan,
        mean_speed_mps=float(speed.mean()),
        std_speed_mps=float(speed.std(ddof=0)),
        min_ttc_fv_s=float(ttc_finite.min()) if ttc_finite.size else math.inf,
        ttc_fv_at_lane_change_start_s=float(ttc[i_start[0]]) if i_start.size else math.nan,
        stopped_on_ramp=bool(stopped.any()),
        aborts=sum(k == "abort" for k in event_kinds),
        replans=sum(k == "replan" for k in event_kinds),
        end_reason=end_reason,
        duration_s=float(t[-1]) if len(t) else 0.0,
        sumo_version=sumo_version(),
        package_version=__version__,
        scenario=sc.name,
        scenario_sha256=sc.sha256(),
        min_ttc_rv_s=_min_finite(steps["ttc_rv_s"]),
        min_ttc_s=min_ttc,
        min_ttc_partner=str(steps.at[i_min, "ttc_min_id"]) if i_min is not None and math.isfinite(min_ttc) else "",
        av_caused_collisions=len(av_caused),
        other_caused_collisions=len(not_av),
        contact_kinds=sorted({c.kind for c in contacts}),
        sumo_av_collider=len({c.victim for c in sumo_collisions if c.collider == vid}),
        ramp_stop_x_m=stop_x,
        ramp_stop_room_m=road.ramp_length_m - stop_x,
        ramp_overrun_m=ramp_overrun_m(road, sc.vehicle, steps),
        commits=sum(k == "commit" for k in event_kinds),
        ttc_at_lane_change_start_s=at_start("ttc_min_s"),
        ttc_main_ahead_at_lane_change_start_s=at_start("ttc_main_ahead_s"),
        ttc_main_behind_at_lane_change_start_s=at_start("ttc_main_behind_s"),
        min_ttc_lane_change_s=lc_ttc if len(manoeuvre) else math.nan,
        min_ttc_lane_change_partner=str(steps.at[i_lc, "ttc_min_id"]) if i_lc is not None else "",
        min_ttc_main_ahead_lane_change_s=over_manoeuvre("ttc_main_ahead_s"),
        min_ttc_main_behind_lane_change_s=over_manoeuvre("ttc_main_behind_s"),
        tracking=sc.tracking.mode,
        max_lateral_error_m=_max_abs(steps["track_lat_err_m"]),
        max_heading_error_rad=_max_abs(steps["track_heading_err_rad"]),
        max_steer_rad=_max_abs(steps["av_steer_rad"]),
        max_steer_rate_radps=_max_abs(steps["av_steer_rate_radps"]),
        max_accel_mps2=float(steps["av_accel_mps2"].max()),
        max_decel_mps2=float(-steps["av_accel_mps2"].min()),
        timing=timing,
        av_merged=int(merged),
        av_ramp_stops=int(stopped.any()),
        av_ttc_conflicts=len(set(steps["ttc_min_id"].to_numpy()[conflict])),
    )


# RunSummary fields that describe the run rather than its controlled vehicle, and the traffic
# experiment's own: the rest are the per-AV fields of a fleet's avs.parquet
RUN_FIELDS = frozenset(
    {"status", "method", "seed", "distance_m", "backend", "fv_id", "rv_id", "end_reason", "sumo_version"}
    | {"package_version", "scenario", "scenario_sha256", "timing", "experiment", "av_count", "av_merged"}
    | {"av_ramp_stops", "av_on_ramp_at_end", "measure_s", "inflow_veh_per_h", "throughput_veh_per_h"}
    | {"main_delay_s_per_veh", "ramp_delay_s_per_veh", "main_trips", "ramp_trips", "co2_g_per_km", "ssm_conflicts"}
)
_NO_TIMING = Timing(0.0, 0.0, 0.0, 0.0, 0.0, 0)


def av_fields() -> list[str]:
    """The per-vehicle fields of :class:`RunSummary`, in its order."""
    return [f.name for f in dataclasses.fields(RunSummary) if f.name not in RUN_FIELDS]


def av_measures(
    sc: Scenario,
    road: RoadGeometry,
    spec: RunSpec,
    steps: pd.DataFrame,
    *,
    vid: str,
    decision_time_s: float | None,
    event_kinds: Sequence[str],
    contacts: Sequence[Contact],
    sumo_collisions: Sequence[SumoCollision],
) -> dict[str, Any]:
    """The per-vehicle fields of :func:`summarise` for one controlled vehicle ``vid`` of a fleet
    (its rows of ``steps.parquet``, its method's decision and events, its contacts and SUMO collisions)."""
    summary = summarise(
        sc,
        road,
        spec,
        steps,
        decision_time_s=decision_time_s,
        event_kinds=event_kinds,
        contacts=contacts,
        sumo_collisions=sumo_collisions,
        end_reason="",
        timing=_NO_TIMING,
        vid=vid,
    )
    return {name: getattr(summary, name) for name in av_fields()}


def run_identity(sc: Scenario, spec: RunSpec) -> dict[str, Any]:
    """The :class:`RunSummary` fields that say which run this is, and with what."""
    return {
        "status": "ok",
        "method": spec.method,
        "seed": spec.seed,
        "distance_m": spec.distance_m,
        "backend": spec.backend,
        "sumo_version": sumo_version(),
        "package_version": __version__,
        "scenario": sc.name,
        "scenario_sha256": sc.sha256(),
    }
