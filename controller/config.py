"""Typed, validated scenario configuration loaded from TOML.

Every field carries its unit in its name and its valid range in its metadata;
``load_scenario`` rejects unknown keys, wrong types and out-of-range values with
an :class:`InputError` naming the dotted key. ``--set KEY=VALUE`` overrides go
through the same validation (:func:`apply_overrides`).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import math
import tomllib
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from types import NoneType, UnionType
from typing import Any, cast, get_args, get_origin, get_type_hints

from controller.errors import InputError


def _f(default: Any, lo: float | None = None, hi: float | None = None, *, choices: tuple[Any, ...] = ()) -> Any:
    """Field with a default and an inclusive valid range (or a set of choices)."""
    return field(default=default, metadata={"lo": lo, "hi": hi, "choices": choices})


@dataclass(frozen=True)
class RunConfig:
    step_s: float = _f(0.1, 0.01, 1.0)
    warmup_s: float = _f(30.0, 0.0, 3600.0)  # background traffic only, so the road is populated
    max_duration_s: float = _f(40.0, 1.0, 3600.0)  # after the AV starts; the run ends earlier at the road end
    seed: int = _f(0, 0, 2**31 - 1)
    sensing_range_m: float = _f(100.0, 5.0, 1000.0)
    clear_zone_m: float = _f(8.0, 0.0, 100.0)  # background vehicles this close to a placed vehicle are removed
    clear_headway_s: float = _f(1.5, 0.0, 10.0)  # ... and behind it within this time gap at its speed
    measure_s: float = _f(600.0, 1.0, 86400.0)  # traffic experiment: the measurement window after the warm-up


@dataclass(frozen=True)
class RoadConfig:
    """The net file and the speed limit. The geometry comes from the net (controller/sumo/road.py);
    the optional geometry keys only state what the net must say, and a net that says
    otherwise is refused, naming both numbers (None: whatever the net has)."""

    net_file: str = "../sumo_net/ramp.net.xml"  # relative to the scenario file
    # the merge, by SUMO lane id: the lane that ends and the lane beside it that it merges
    # into (None: found in the net, which must then have exactly one; docs/nets.md)
    ramp_lane: str | None = None
    main_lane: str | None = None
    ramp_length_m: float | None = _f(None, 10.0, 10000.0)
    main_length_m: float | None = _f(None, 10.0, 10000.0)
    lane_width_m: float | None = _f(None, 2.0, 6.0)
    main_lane_y_m: float | None = _f(None, -100.0, 100.0)
    ramp_lane_y_m: float | None = _f(None, -100.0, 100.0)
    speed_limit_mps: float = _f(25.0, 1.0, 60.0)  # set on every lane at start (traci lane.setMaxSpeed)


@dataclass(frozen=True)
class VehicleConfig:
    length_m: float = _f(4.5, 1.0, 20.0)
    width_m: float = _f(2.0, 0.5, 4.0)
    wheelbase_m: float = _f(2.7, 0.5, 10.0)  # paper's L: not given; a mid-size car
    min_speed_mps: float = _f(0.0, 0.0, 100.0)
    max_speed_mps: float = _f(33.0, 1.0, 100.0)
    max_accel_mps2: float = _f(3.0, 0.1, 15.0)
    max_decel_mps2: float = _f(6.0, 0.1, 15.0)
    max_steer_rad: float = _f(0.5, 0.01, 1.5)
    max_lat_accel_mps2: float = _f(4.0, 0.1, 15.0)


@dataclass(frozen=True)
class DemandConfig:
    ramp_veh_per_h: float = _f(200.0, 0.0, 3600.0)
    main_veh_per_h: float = _f(100.0, 0.0, 3600.0)
    arrivals: str = _f("poisson", choices=("poisson", "uniform"))
    speed_factor_mean: float = _f(1.0, 0.2, 2.0)
    speed_factor_dev: float = _f(0.1, 0.0, 1.0)
    sigma: float = _f(0.5, 0.0, 1.0)  # Krauss driver imperfection of background traffic
    tau_s: float = _f(1.0, 0.1, 5.0)


@dataclass(frozen=True)
class AVConfig:
    # AV front bumper when control starts, this far after the ramp lane begins to run beside
    # the main lane (the paper's road: from its start; controller.domain.road.RoadGeometry.av_start_x_m)
    start_x_m: float = _f(40.0, 0.0, 10000.0)
    start_speed_mps: float = _f(22.0, 0.0, 100.0)  # paper: 22 m/s
    desired_speed_mps: float = _f(26.4, 0.1, 100.0)  # paper: "26,4" m/s
    fv_speed_mps: float = _f(22.0, 0.0, 100.0)  # FV's insertion speed
    rv_gap_m: float = _f(30.0, 0.0, 1000.0)  # RV's front bumper this far behind the AV's
    rv_speed_mps: float = _f(22.0, 0.0, 100.0)


@dataclass(frozen=True)
class IDMConfig:
    """Car following on the ramp before the decision (Treiber's IDM)."""

    max_accel_mps2: float = _f(1.5, 0.1, 10.0)  # Treiber's a
    comfort_decel_mps2: float = _f(2.0, 0.1, 10.0)  # b
    time_headway_s: float = _f(1.2, 0.1, 5.0)  # T
    min_gap_m: float = _f(2.0, 0.0, 20.0)  # s0, the gap kept at a standstill
    delta: float = _f(4.0, 1.0, 10.0)  # the acceleration exponent
    ramp_end_stop_margin_m: float = _f(
        15.0, 0.5, 100.0
    )  # where the AV stops short of the ramp end: room to merge from a stop
    ramp_end_decel_mps2: float = _f(4.0, 0.1, 15.0)  # the AV keeps the ability to stop before the ramp end at this


@dataclass(frozen=True)
class DecisionConfig:
    """Eqs 2-4, the trigger rule and the gap the AV adapts its speed to (see docs/paper-mapping.md)."""

    threshold_s: float = _f(0.17, 0.0, 100.0)  # C_AV threshold: one car length lost against V_des (4.5 / 26.4 s)
    gain_threshold_s: float = _f(-0.17, -100.0, 100.0)  # require C_AV - C_vir >= this
    mandatory_distance_m: float = _f(40.0, 0.0, 1000.0)  # trigger regardless this close to the ramp end
    gap_horizon_s: float = _f(9.5, 0.5, 600.0)  # the gaps' rollouts and their time-lost cost cover this long
    gap_hysteresis_s: float = _f(0.17, 0.0, 100.0)  # another gap is taken only when it loses this much less time
    gap_margin_m: float = _f(2.0, 0.0, 100.0)  # the AV aims this far inside the gap's safe window
    # how the AV approaches its slot before the lane change (docs/paper-mapping.md, "The gap"): at the
    # comfort limit, or the least-acceleration profile that is level with the slot at its speed in time
    approach: str = _f("comfort_limit", choices=("comfort_limit", "least_acceleration"))
    # every gap is rolled out at most this often while the chosen gap's leader and follower stay and no
    # vehicle enters the sensing range; in between the chosen gap alone, kept while it is feasible
    # (docs/paper-mapping.md, "Re-judging gaps"); counted in whole steps, every step up to 1.5 steps
    gap_period_s: float = _f(0.1, 0.0, 60.0)


@dataclass(frozen=True)
class FollowerConfig:
    """The driver behind the AV in the ``idm_follower`` prediction (controller/domain/prediction.py).

    An IDM driver who starts reacting to the AV ``reaction_s`` after the AV's centre came
    within ``reacts_within_m`` of its own lateral position ahead of it, and who is assumed
    to brake at most ``max_decel_mps2``.
    """

    reaction_s: float = _f(1.0, 0.0, 10.0)  # from the AV entering its lane to its first reaction
    reacts_within_m: float = _f(1.75, 0.0, 10.0)  # lateral distance of the AV's centre that counts as "in its lane"
    max_decel_mps2: float = _f(2.0, 0.1, 15.0)  # the hardest braking the prediction allows it
    emergency_decel_mps2: float = _f(4.5, 0.1, 15.0)  # braking harder than this on its own goes on, to a stop
    accel_mps2: float = _f(1.5, 0.1, 10.0)  # IDM a
    comfort_decel_mps2: float = _f(2.0, 0.1, 10.0)  # IDM b
    time_headway_s: float = _f(1.0, 0.1, 5.0)  # IDM T
    min_gap_m: float = _f(2.5, 0.0, 20.0)  # IDM s0
    delta: float = _f(4.0, 1.0, 10.0)  # IDM exponent


@dataclass(frozen=True)
class PlannerConfig:
    """Arrow-cluster sampling (eqs 5-7) and losses (eqs 8-11); docs/paper-mapping.md has the reasons."""

    d_min_m: float = _f(10.0, 1.0, 1000.0)  # outer bounds of x_e; the kinematic band decides within them
    d_max_m: float = _f(200.0, 1.0, 1000.0)
    num_d: int = _f(20, 1, 400)  # M: end distances across the band
    t_min_s: float = _f(3.0, 0.1, 60.0)  # durations: lane changes take 3-6 s in naturalistic data
    t_max_s: float = _f(6.0, 0.1, 60.0)
    num_t: int = _f(20, 1, 400)  # N: durations per end distance
    band_step_s: float = _f(0.25, 0.001, 10.0)  # spacing of the dense durations the kinematic band is found on
    v_comfort_mps: float = _f(24.0, 0.0, 100.0)
    xt_end_speed: str = _f(
        "comfort", choices=("comfort", "free")
    )  # x'(T): "comfort" eq. 7's v_comfort (plan's v_end_mps); "free" what x_e in T implies (minimum jerk)
    v_end_band_mps: float = _f(3.0, 0.0, 100.0)  # x-t end speed = v_comfort clamped to start speed +- this
    slow_speed_mps: float = _f(12.0, 0.0, 100.0)  # below this (or near the ramp end) the short cluster is tried too
    slow_d_min_m: float = _f(5.0, 1.0, 1000.0)  # the short cluster's end distances ...
    slow_d_max_m: float = _f(45.0, 1.0, 1000.0)
    slow_t_max_s: float = _f(6.0, 0.1, 60.0)  # ... and longest duration (same T_min, M, N)
    slow_v_end_band_mps: float = _f(5.0, 0.0, 100.0)  # a stopped AV may plan to reach 5 m/s
    # where an end speed is undrivable the short cluster is asked for half of it, down to this creep
    # (halving the speed of a path quarters its lateral acceleration and halves its steering rate)
    slow_creep_mps: float = _f(0.5, 0.01, 100.0)
    risk_samples: int = _f(50, 2, 1000)
    replan_period_s: float = _f(0.1, 0.0, 100.0)
    # a decided AV moving in the ramp lane whose search for a plan failed searches again at most this
    # often, every step once the ramp end is near (decision.mandatory_distance_m); whole steps
    search_period_s: float = _f(0.1, 0.0, 60.0)
    # weights: the nominal lane change (3.5 m in 4.5 s, 22 -> 24 m/s, V_des 26.4 m/s) is the stationary
    # point of U_yx (in x_e) and of U_xt (along T), each equal to 1 there; see the TOML comments
    w_yx: float = _f(1.0, 0.0, 1e9)
    w_xt: float = _f(1.0, 0.0, 1e9)
    w_risk: float = _f(456.0, 0.0, 1e9)
    w_yx_1: float = _f(0.00763, 0.0, 1e9)  # per metre of arc length
    w_yx_2: float = _f(694.0, 0.0, 1e9)
    w_yx_3: float = _f(1.06e5, 0.0, 1e9)
    w_xt_1: float = _f(0.0111, 0.0, 1e9)
    w_xt_2: float = _f(0.281, 0.0, 1e9)
    w_xt_3: float = _f(0.190, 0.0, 1e9)
    p1: float = _f(0.5, 0.0, 1e6)  # lateral weight in d_risk (1/m^2)
    p2: float = _f(0.02, 0.0, 1e6)  # longitudinal weight in d_risk (1/m^2)
    safety_gap_m: float = _f(2.0, 0.0, 100.0)  # bumper-to-bumper gap kept with lateral overlap
    safety_time_gap_s: float = _f(0.5, 0.0, 10.0)  # plus this times the follower's speed
    post_horizon_s: float = _f(2.0, 0.0, 30.0)  # safety checked this long after the lane change ends
    lateral_done_m: float = _f(0.1, 0.0, 2.0)  # lane change complete within this of the main-lane centre
    post_samples: int = _f(10, 1, 1000)  # samples of the post_horizon_s safety check (the paper has none)
    lateral_margin_m: float = _f(
        0.5, 0.0, 5.0
    )  # overlap = |dy| < half-sum of widths + this: the test ignores body rotation, 4.5 m * sin(6 deg) = 0.47 m
    prediction: str = _f(
        "idm_follower", choices=("constant_velocity", "constant_acceleration", "idm_follower")
    )  # how RV/FV move (paper: unspecified); idm_follower is constant velocity unless given the AV's motion
    follower: FollowerConfig = field(default_factory=FollowerConfig)  # the idm_follower model's driver


@dataclass(frozen=True)
class APFConfig:
    """Artificial potential field baseline (docs/baselines.md)."""

    k_lane: float = _f(1.5, 0.0, 1e6)
    k_speed: float = _f(0.5, 0.0, 1e6)
    k_rep: float = _f(40.0, 0.0, 1e9)
    sigma_x_m: float = _f(12.0, 0.1, 1e3)
    sigma_y_m: float = _f(1.8, 0.1, 1e3)
    heading_tau_s: float = _f(0.5, 0.05, 10.0)  # time constant of the heading controller
    max_heading_rad: float = _f(0.15, 0.01, 1.0)  # steepest heading toward the target lane (~8.6 deg)
    lateral_gain_1ps: float = _f(1.0, 0.0, 100.0)  # desired lateral speed per unit lateral force


@dataclass(frozen=True)
class HostileConfig:
    """Hostile FV/RV behaviour for the stress scenarios (scenarios/stress/, docs/safety.md); off by default.

    "Lane change starts" is the first step the AV is more than ``planner.lateral_done_m``
    off the ramp-lane centre (the run's ``lane_change_start_s``), so it is the same
    moment for every method and what a human driver beside the AV can see.
    """

    fv_brake_at_lane_change: bool = _f(False)  # the FV brakes hard when the AV's lane change starts
    fv_brake_decel_mps2: float = _f(
        6.0, 0.1, 15.0
    )  # its deceleration (SUMO's emergency limit is raised to it if lower)
    fv_brake_to_speed_mps: float = _f(5.0, 0.0, 100.0)  # down to this speed; then SUMO's car following drives it again
    rv_close_gap: bool = _f(False)  # the RV accelerates toward the AV to close the gap it would merge back into
    rv_trigger: str = _f("lane_change", choices=("start", "lane_change"))  # from the AV's start or its lane change
    rv_accel_mps2: float = _f(3.0, 0.1, 15.0)  # the RV's acceleration while closing
    rv_target_speed_mps: float = _f(
        30.0, 0.0, 100.0
    )  # it speeds up to this (above the limit); SUMO still keeps its safe gap in its own lane
    rv_headway_s: float = _f(
        0.5, 0.1, 5.0
    )  # ... but that gap shrinks: it tailgates at this headway (SUMO's tau; humans 1 s)
    main_platoon: bool = _f(
        False
    )  # the main lane becomes one platoon with no usable gap (the FV is in it); set demand.main_veh_per_h = 0
    main_platoon_gap_m: float = _f(
        10.0, 0.5, 100.0
    )  # bumper to bumper: the AV's gap rule needs 2 m + 0.5 s x speed on each side
    main_platoon_speed_mps: float = _f(22.0, 0.0, 100.0)  # every platoon vehicle (the FV too) holds this speed
    main_platoon_feed_s: float = _f(
        12.0, 0.0, 3600.0
    )  # new platoon vehicles enter at the lane start until this long after the AV's start


@dataclass(frozen=True)
class TrackingConfig:
    """How the AV executes its method's command (controller/run/vehicle.py, docs/paper-mapping.md, eq. 1).

    ``perfect``: placed exactly where the command says (the paper's setting). ``stanley``: the
    command is the reference of a Stanley steering and along-track speed law
    (controller/domain/tracking.py) driving the kinematic bicycle model with the vehicle's
    steering, steering-rate and acceleration limits.
    """

    mode: str = _f("perfect", choices=("perfect", "stanley"))
    k_lat_1ps: float = _f(2.0, 0.0, 100.0)  # Stanley gain on the lateral error
    k_heading: float = _f(1.0, 0.0, 100.0)  # on the heading error
    soft_speed_mps: float = _f(1.0, 0.01, 100.0)  # keeps the lateral term finite at standstill
    k_position_1ps: float = _f(0.5, 0.0, 100.0)  # on the along-track error (1 / its time constant)
    max_steer_rate_radps: float = _f(0.5, 0.01, 10.0)  # at the road wheels; the angle limit is vehicle.max_steer_rad
    replan_lateral_m: float = _f(
        0.15, 0.01, 10.0
    )  # the proposed method replans from the measured state this far off its plan
    replan_speed_mps: float = _f(0.5, 0.01, 50.0)  # ... or this far off the plan's speed


@dataclass(frozen=True)
class DisturbanceConfig:
    """One disturbance of the AV itself (controller/run/perturbations/disturbance.py); off by default."""

    kind: str = _f("none", choices=("none", "lateral_push", "speed_error", "dropout"))
    trigger: str = _f("lane_change", choices=("lane_change", "time"))  # at the lane-change start or at at_s
    at_s: float = _f(0.0, 0.0, 3600.0)  # with trigger = "time": this long after the AV's start
    lateral_push_m: float = _f(0.3, -5.0, 5.0)  # the AV ends the step this far left of its heading (negative: right)
    speed_error_mps: float = _f(1.0, -20.0, 20.0)  # ... or this much faster (negative: slower)
    dropout_steps: int = _f(1, 1, 100)  # ... or this many steps' actuation is lost (steering and acceleration held)


@dataclass(frozen=True)
class SensingConfig:
    """What the AV's sensors make of its surroundings (controller/domain/sensing.py); perfect
    by default. The project's collision judge and steps.parquet keep the true states."""

    range_m: float | None = _f(None, 1.0, 1000.0)  # around the AV's front bumper (None: all of run.sensing_range_m)
    position_noise_m: float = _f(0.0, 0.0, 10.0)  # std of Gaussian noise on each vehicle's x and y
    speed_noise_mps: float = _f(0.0, 0.0, 10.0)  # std of Gaussian noise on each vehicle's speed
    latency_s: float = _f(0.0, 0.0, 5.0)  # the method sees the surroundings this long ago (whole steps)


@dataclass(frozen=True)
class SafetyConfig:
    """How the project attributes a collision (controller/run/contacts.py, docs/safety.md)."""

    cut_in_window_s: float = _f(
        1.0, 0.0, 10.0
    )  # a follower hitting the AV within this of the AV moving into its path: the AV cut in (its fault)


@dataclass(frozen=True)
class SweepConfig:
    distances_m: tuple[float, ...] = field(default=tuple(float(d) for d in range(-15, 16)))
    trials: int = _f(10, 1, 100000)
    methods: tuple[str, ...] = ("proposed",)
    first_seed: int = _f(0, 0, 2**31 - 1)
    axes: dict[str, tuple[Any, ...]] = field(default_factory=dict)  # extra axes: dotted scenario key -> values


@dataclass(frozen=True)
class FleetConfig:
    """The traffic experiment's controlled vehicles (docs/traffic.md)."""

    av_share: float = _f(0.0, 0.0, 1.0)  # share of the ramp flow driven by the method: ids av.0, av.1, ...


@dataclass(frozen=True)
class MeasureConfig:
    """SUMO's own measurements of a traffic run (docs/traffic.md): detectors, edge and lane data.

    Positions are x in the road frame (0 at the start of the ramp lane); each must lie on a lane of
    the net. ``bin_s`` must divide ``run.warmup_s`` and ``run.measure_s``, so that the bins tile the
    measurement window.
    """

    bin_s: float = _f(60.0, 1.0, 3600.0)  # aggregation period of the loops, the lane-area detectors, edge/lane data
    upstream_loop_x_m: float = _f(-250.0, -1e5, 1e5)  # main lane, upstream of the merge
    ramp_loop_x_m: float = _f(2.0, -1e5, 1e5)  # ramp lane, under a ramp vehicle as it enters (counted on insertion)
    merge_loop_x_m: float = _f(185.0, -1e5, 1e5)  # main lane, just after the ramp end
    downstream_loop_x_m: float = _f(580.0, -1e5, 1e5)  # main lane, after the merge: the throughput
    fcd_period_s: float = _f(1.0, 0.0, 60.0)  # fcd.xml every this many seconds (0: every step)
    ttc_conflict_s: float = _f(3.0, 0.1, 30.0)  # a conflict: TTC below this (SUMO's SSM and the project's 2-D TTC)
    ssm_all_vehicles: bool = _f(True)  # SUMO's SSM device on every vehicle (else on the AVs only)


@dataclass(frozen=True)
class BackgroundConfig:
    """The traffic experiment's background drivers: a SUMO vType distribution (vType ``human``).

    ``types`` members, equally likely, each a driver of ``car_follow_model`` whose headway and
    acceleration are the (i + 0.5) / types quantiles of normal distributions (mean, dev); their
    desired speeds keep ``demand.speed_factor_*`` and their imperfection ``demand.sigma``. The
    AVs' vehicle types keep ``vehicle.*`` (the controlled vehicle). The paper experiment's
    vehicles all keep ``vehicle.*`` and ``demand.*`` (docs/traffic.md).
    """

    car_follow_model: str = _f("Krauss", choices=("Krauss", "IDM", "EIDM", "KraussPS", "ACC", "W99"))
    types: int = _f(5, 1, 100)
    length_m: float = _f(4.5, 1.0, 20.0)
    width_m: float = _f(2.0, 0.5, 4.0)
    min_gap_m: float = _f(2.5, 0.0, 20.0)
    max_speed_mps: float = _f(33.0, 1.0, 100.0)
    tau_s: float = _f(1.0, 0.1, 5.0)  # mean headway
    tau_dev_s: float = _f(0.2, 0.0, 2.0)
    accel_mps2: float = _f(2.6, 0.1, 10.0)  # mean maximum acceleration
    accel_dev_mps2: float = _f(0.4, 0.0, 5.0)
    decel_mps2: float = _f(4.5, 0.1, 15.0)
    emergency_decel_mps2: float = _f(9.0, 0.1, 15.0)


@dataclass(frozen=True)
class SumoConfig:
    """What a scenario adds to SUMO's command line (every experiment)."""

    additional_files: tuple[str, ...] = ()  # relative to the scenario file; copied into the run directory
    options: tuple[str, ...] = ()  # e.g. ["--lanechange.duration", "2"]; options the controller owns are refused


@dataclass(frozen=True)
class Scenario:
    name: str = "paper"
    description: str = ""
    run: RunConfig = field(default_factory=RunConfig)
    road: RoadConfig = field(default_factory=RoadConfig)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    demand: DemandConfig = field(default_factory=DemandConfig)
    av: AVConfig = field(default_factory=AVConfig)
    idm: IDMConfig = field(default_factory=IDMConfig)
    decision: DecisionConfig = field(default_factory=DecisionConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    apf: APFConfig = field(default_factory=APFConfig)
    hostile: HostileConfig = field(default_factory=HostileConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    sensing: SensingConfig = field(default_factory=SensingConfig)
    sweep: SweepConfig = field(default_factory=SweepConfig)
    base_dir: str = "."  # directory of the scenario file; relative paths resolve against it
    experiment: str = _f("paper", choices=("paper", "traffic"))  # docs/traffic.md
    fleet: FleetConfig = field(default_factory=FleetConfig)
    measure: MeasureConfig = field(default_factory=MeasureConfig)
    sumo: SumoConfig = field(default_factory=SumoConfig)
    background: BackgroundConfig = field(default_factory=BackgroundConfig)

    @property
    def net_path(self) -> Path:
        return (Path(self.base_dir) / self.road.net_file).resolve()

    @property
    def additional_paths(self) -> tuple[Path, ...]:
        """``sumo.additional_files``, resolved against the scenario's directory."""
        return tuple((Path(self.base_dir) / f).resolve() for f in self.sumo.additional_files)

    def to_dict(self) -> dict[str, Any]:
        """Plain, TOML-compatible dict (``base_dir`` and unset optional keys excluded)."""
        d: dict[str, Any] = _plain(self)
        d.pop("base_dir", None)
        return d

    def sha256(self) -> str:
        """Stable digest of the effective configuration (after overrides)."""
        import json

        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()

    def with_values(self, values: dict[str, Any]) -> Scenario:
        """A copy with dotted-key values applied and validated."""
        raw = self.to_dict()
        for key, value in values.items():
            _set_dotted(raw, key, value)
        return from_dict(raw, base_dir=self.base_dir)


def _plain(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj):
        values = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
        return {k: _plain(v) for k, v in values.items() if v is not None}  # TOML has no null
    if isinstance(obj, tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    return obj


def _set_dotted(raw: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    node = raw
    for p in parts[:-1]:
        if not isinstance(node.get(p), dict):
            raise InputError(f"unknown key '{key}'")
        node = node[p]
    if parts[-1] not in node and not (len(parts) >= 2 and parts[-2] == "axes") and not _is_field(parts):
        raise InputError(f"unknown key '{key}'")
    node[parts[-1]] = value


def _is_field(parts: list[str]) -> bool:
    """A key of the Scenario's dataclasses (one whose default is None is not in the TOML form)."""
    cls: Any = Scenario
    for p in parts:
        if not (dataclasses.is_dataclass(cls) and p in {f.name for f in dataclasses.fields(cls)}):
            return False
        cls = get_type_hints(cls)[p]
    return True


def _coerce(key: str, tp: Any, value: Any, meta: dict[str, Any]) -> Any:
    origin = get_origin(tp)
    if origin is UnionType:  # an optional key: ``T | None``
        (tp,) = (t for t in get_args(tp) if t is not NoneType)
        if value is None:
            return None
        origin = get_origin(tp)
    if tp is bool:  # before the numbers: bool is an int in Python
        if not isinstance(value, bool):
            raise InputError(f"{key}: expected true or false, got {value!r}")
    elif tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{key}: expected a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise InputError(f"{key}: must be finite, got {value!r}")
    elif tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise InputError(f"{key}: expected an integer, got {value!r}")
    elif tp is str:
        if not isinstance(value, str):
            raise InputError(f"{key}: expected a string, got {value!r}")
        if "\0" in value:  # no path or name may hold it (Python's file functions raise ValueError)
            raise InputError(f"{key}: contains a NUL character, got {value!r}")
    elif origin is tuple:
        (inner, *_rest) = get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise InputError(f"{key}: expected a list, got {value!r}")
        return tuple(_coerce(f"{key}[{i}]", inner, v, {}) for i, v in enumerate(value))
    elif origin is dict:
        if not isinstance(value, dict):
            raise InputError(f"{key}: expected a table, got {value!r}")
        return dict(value)
    lo, hi, choices = meta.get("lo"), meta.get("hi"), meta.get("choices") or ()
    if choices and value not in choices:
        raise InputError(f"{key}: must be one of {', '.join(map(str, choices))}, got {value!r}")
    if lo is not None and value < lo:
        raise InputError(f"{key}: must be >= {lo}, got {value!r}")
    if hi is not None and value > hi:
        raise InputError(f"{key}: must be <= {hi}, got {value!r}")
    return value


@cache
def _hints(cls: type) -> dict[str, Any]:
    """Resolved field types per class (resolving them costs ~ms per scenario load)."""
    return get_type_hints(cls)


def _build(cls: type, raw: Any, prefix: str) -> Any:
    if not isinstance(raw, dict):
        raise InputError(f"{prefix or 'scenario'}: expected a table, got {raw!r}")
    hints = _hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(raw) - set(fields))
    if unknown:
        raise InputError(f"unknown key '{prefix}{unknown[0]}'")
    kwargs: dict[str, Any] = {}
    for name, value in raw.items():
        tp = hints[name]
        key = f"{prefix}{name}"
        if dataclasses.is_dataclass(tp):
            kwargs[name] = _build(cast(type, tp), value, key + ".")
        else:
            kwargs[name] = _coerce(key, tp, value, dict(fields[name].metadata))
    return cls(**kwargs)


def _sweep_from_raw(raw: dict[str, Any]) -> dict[str, Any]:
    """Accept ``distances_m = {start, stop, step}`` (inclusive stop) as well as a list."""
    d = raw.get("distances_m")
    if isinstance(d, dict):
        try:
            start, stop, step = float(d["start"]), float(d["stop"]), float(d["step"])
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError("sweep.distances_m: needs numeric start, stop and step") from exc
        if step <= 0 or stop < start:
            raise InputError("sweep.distances_m: needs step > 0 and stop >= start")
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        raw = {**raw, "distances_m": [round(start + i * step, 9) for i in range(n)]}
    return raw


def from_dict(raw: dict[str, Any], *, base_dir: str | Path = ".") -> Scenario:
    raw = dict(raw)
    if isinstance(raw.get("sweep"), dict):
        raw["sweep"] = _sweep_from_raw(raw["sweep"])
    raw["base_dir"] = str(base_dir)
    sc: Scenario = _build(Scenario, raw, "")
    _check_consistency(sc)
    return sc


def _check_consistency(sc: Scenario) -> None:
    p, v = sc.planner, sc.vehicle
    if p.d_max_m < p.d_min_m:
        raise InputError("planner.d_max_m: must be >= planner.d_min_m")
    if p.t_max_s < p.t_min_s:
        raise InputError("planner.t_max_s: must be >= planner.t_min_s")
    if sc.decision.gap_period_s > sc.decision.gap_horizon_s:
        raise InputError("decision.gap_period_s: must be <= decision.gap_horizon_s (the rollouts it keeps cover that)")
    if v.max_speed_mps < v.min_speed_mps:
        raise InputError("vehicle.max_speed_mps: must be >= vehicle.min_speed_mps")
    # the RV's place on the ramp lane is checked against the net (controller/run/spec.py)
    for key in ("start_speed_mps", "fv_speed_mps", "rv_speed_mps"):  # SUMO refuses to insert faster
        speed = getattr(sc.av, key)
        if speed > v.max_speed_mps:
            raise InputError(f"av.{key}: {speed:g} m/s is above vehicle.max_speed_mps ({v.max_speed_mps:g} m/s)")
    check_sumo_options(sc.sumo.options)
    if sc.experiment == "traffic":
        _check_traffic_experiment(sc)
    for key in sc.sweep.axes:
        if key.startswith("sweep."):
            raise InputError(f"sweep.axes.{key}: cannot sweep over the sweep table itself")
        try:
            _set_dotted(sc.to_dict(), key, None)
        except InputError:
            raise InputError(f"sweep.axes: unknown scenario key '{key}'") from None


# SUMO options the controller sets itself (controller/sumo/sim.py, controller/run/fleet.py): a scenario may not
# change them, because the loop, the collision check or the run directory's outputs depend on them
CONTROLLER_OPTIONS = (
    "net-file",
    "route-files",
    "additional-files",
    "step-length",
    "seed",
    "begin",
    "end",
    "collision.",
    "fcd-output",
    "device.fcd.",
    "device.ssm.",
    "device.emissions.",
    "tripinfo-output",
    "collision-output",
    "log",
    "time-to-teleport",
    "precision",
    "start",
    "quit-on-end",
    "configuration-file",
    "save-configuration",
    "remote-port",
    "num-clients",
)


def check_sumo_options(options: tuple[str, ...]) -> None:
    """``sumo.options``: SUMO long options and their values; those the controller owns are refused by name."""
    for i, opt in enumerate(options):
        if not opt.startswith("-") or _is_number(opt):
            continue  # the value of the option before it
        name = opt.lstrip("-").split("=", 1)[0]
        if not opt.startswith("--") or not name:
            raise InputError(f"sumo.options[{i}]: {opt!r}: write SUMO's long option names (--name)")
        if name == "c" or any(name == o or (o.endswith(".") and name.startswith(o)) for o in CONTROLLER_OPTIONS):
            raise InputError(f"sumo.options[{i}]: {opt} is set by the controller and cannot be changed")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _check_traffic_experiment(sc: Scenario) -> None:
    """The measurement bins must tile the window [warm-up, warm-up + measure]; the fleet's AVs are
    placed as commanded and see the truth (its loop has no tracking layer, AV disturbance or
    sensor model yet)."""
    if sc.tracking.mode != "perfect":
        raise InputError(
            f"tracking.mode: {sc.tracking.mode!r} is for experiment = 'paper'; a fleet is tracked perfectly"
        )
    if sc.disturbance.kind != "none":
        raise InputError(f"disturbance.kind: {sc.disturbance.kind!r} is for experiment = 'paper' (one AV)")
    perfect = SensingConfig()
    for f in dataclasses.fields(SensingConfig):
        if getattr(sc.sensing, f.name) != getattr(perfect, f.name):
            value = getattr(sc.sensing, f.name)
            raise InputError(
                f"sensing.{f.name}: {value!r} is for experiment = 'paper' (one AV); a fleet senses perfectly"
            )
    b = sc.measure.bin_s
    for key, value in (("run.warmup_s", sc.run.warmup_s), ("run.measure_s", sc.run.measure_s)):
        if abs(value / b - round(value / b)) > 1e-9:
            raise InputError(f"{key}: {value:g} s is not a multiple of measure.bin_s ({b:g} s)")


def add_set_option(p: argparse.ArgumentParser, *, help: str) -> None:
    """The ``--set KEY=VALUE`` option every command with a scenario takes (see :func:`apply_overrides`)."""
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help=help)


def parse_override(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` with a TOML value (bare words are taken as strings)."""
    if "=" not in text:
        raise InputError(f"--set {text!r}: expected KEY=VALUE")
    key, _, value_text = text.partition("=")
    key = key.strip()
    if not key:
        raise InputError(f"--set {text!r}: empty key")
    try:
        value = tomllib.loads(f"v = {value_text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = value_text.strip()
    return key, value


def apply_overrides(sc: Scenario, overrides: list[str] | tuple[str, ...]) -> Scenario:
    if not overrides:
        return sc
    return sc.with_values(dict(parse_override(o) for o in overrides))


def load_scenario(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Read, validate and override a scenario TOML file."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"scenario file {str(p)!r}: not found")
    try:
        raw = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"scenario file {str(p)!r}: malformed TOML ({exc})") from None
    raw.setdefault("name", p.stem)
    sc = from_dict(raw, base_dir=p.resolve().parent)
    sc = apply_overrides(sc, list(overrides))
    if not sc.net_path.is_file():
        raise InputError(f"road.net_file: {str(sc.net_path)!r} not found")
    for i, path in enumerate(sc.additional_paths):
        if not path.is_file():
            raise InputError(f"sumo.additional_files[{i}]: {str(path)!r} not found")
    return sc
