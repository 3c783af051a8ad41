"""The traffic experiment's demand (SUMO ``.rou.xml``): the background traffic and the fleet.

From ``t = 0`` to the end of the measurement window, arrivals at ``demand.main_veh_per_h`` on the
main lane (vehicles ``main.0``, ``main.1``, ...) and ``demand.ramp_veh_per_h`` on the ramp lane,
each ramp vehicle an AV with probability ``fleet.av_share`` (``av.0``, ``av.1``, ...; the others
``ramp.0``, ...). Poisson arrivals (``demand.arrivals``) make the AVs the ramp's Poisson process
thinned by the share: a Poisson stream of ``share x rate``, the same in distribution as two SUMO
flows of ``share x rate`` and ``(1 - share) x rate`` with ``period="exp(...)"``.

The arrivals are drawn here from the run's seed, in three independent streams (main arrivals,
ramp arrivals, which ramp vehicles are AVs), and written as vehicles: so runs of one seed have the
same arrival times whatever the share or the method, and a larger share turns more of the same ramp
vehicles into AVs (common random numbers: differences between shares and methods are measured on
the same traffic, docs/traffic.md). SUMO still draws each human driver's type from the vType
distribution ``human`` (``[background]``) and desired speed; the AVs' types (``av``, or
``av_sumo`` for a method that lets SUMO drive) are those of the paper experiment
(:mod:`controller.sumo.demand`). AVs enter at ``av.start_speed_mps``, humans at SUMO's "max".
"""

from __future__ import annotations

from pathlib import Path
from statistics import NormalDist

import numpy as np

from controller.config import Scenario
from controller.domain.road import RoadGeometry
from controller.domain.state import Lane
from controller.sumo.demand import AV_SUMO_TYPE, AV_TYPE, HUMAN_TYPE, _vtype, instant_speed_lat_mps

MAIN_FLOW, RAMP_FLOW, AV_FLOW = "main", "ramp", "av"
FLOW_ORIGIN = {MAIN_FLOW: Lane.MAIN, RAMP_FLOW: Lane.RAMP, AV_FLOW: Lane.RAMP}  # flow id -> where it enters
ROUTES = {Lane.MAIN: "main_route", Lane.RAMP: "ramp_route"}
AV_PREFIX = AV_FLOW + "."  # ids of the fleet's vehicles


def flow_of(vehicle_id: str) -> str:
    """The flow a vehicle came from: SUMO names flow vehicles ``<flow id>.<n>``."""
    return vehicle_id.rsplit(".", 1)[0]


def _quantiles(mean: float, dev: float, n: int, lo: float) -> list[float]:
    """The (i + 0.5) / n quantiles of N(mean, dev), at least ``lo``."""
    if dev <= 0:
        return [mean] * n
    dist = NormalDist(mean, dev)
    return [max(lo, dist.inv_cdf((i + 0.5) / n)) for i in range(n)]


def arrival_times(sc: Scenario, veh_per_h: float, rng: np.random.Generator) -> np.ndarray:
    """Arrival times (s) in [0, end of the window): Poisson at ``veh_per_h``, or every 3600 /
    ``veh_per_h`` s from t = 0 (as SUMO's ``vehsPerHour``) with ``demand.arrivals = "uniform"``."""
    end_s = sc.run.warmup_s + sc.run.measure_s
    if veh_per_h <= 0:
        return np.zeros(0)
    headway = 3600.0 / veh_per_h
    if sc.demand.arrivals == "uniform":
        return np.arange(0.0, end_s - 1e-9, headway)
    n = int(end_s / headway * 1.5 + 50)  # enough gaps, almost surely; topped up below if not
    t = np.cumsum(rng.exponential(headway, n))
    while t[-1] < end_s:
        t = np.concatenate([t, t[-1] + np.cumsum(rng.exponential(headway, n))])
    return t[t < end_s]


def arrivals(sc: Scenario, seed: int) -> list[tuple[float, str, Lane]]:
    """(depart time, vehicle id, origin) of every vehicle of the run, in departure order."""
    main_rng, ramp_rng, av_rng = (np.random.default_rng([seed, k]) for k in range(3))
    main = arrival_times(sc, sc.demand.main_veh_per_h, main_rng)
    ramp = arrival_times(sc, sc.demand.ramp_veh_per_h, ramp_rng)
    is_av = av_rng.random(len(ramp)) < sc.fleet.av_share
    out = [(float(t), f"{MAIN_FLOW}.{i}", Lane.MAIN) for i, t in enumerate(main)]
    counts = {AV_FLOW: 0, RAMP_FLOW: 0}
    for t, av in zip(ramp, is_av):
        flow = AV_FLOW if av else RAMP_FLOW
        out.append((float(t), f"{flow}.{counts[flow]}", Lane.RAMP))
        counts[flow] += 1
    return sorted(out, key=lambda a: (a[0], a[1]))


def _with_param(vtype_line: str, key: str, value: str) -> str:
    return f'{vtype_line[:-2]}>\n        <param key="{key}" value="{value}"/>\n    </vType>'


def background_types(sc: Scenario, road: RoadGeometry, *, instant_lane_change: bool = False) -> list[str]:
    """The ``human`` vType distribution (see :class:`controller.config.BackgroundConfig`).

    ``instant_lane_change``: the run turns on SUMO's continuous lane change for its AVs (a method
    with a ``lane_change_duration_s``); the option is global, so the humans get a lateral speed that
    crosses a lane within one step, and change lanes as they do without it."""
    b, d = sc.background, sc.demand
    taus = _quantiles(b.tau_s, b.tau_dev_s, b.types, 0.1)
    accels = _quantiles(b.accel_mps2, b.accel_dev_mps2, b.types, 0.1)
    speed_factor = f"normc({d.speed_factor_mean:g},{d.speed_factor_dev:g},0.2,2.0)"
    lines = [f'    <vTypeDistribution id="{HUMAN_TYPE}">']
    for i, (tau, accel) in enumerate(zip(taus, accels)):
        attrs = {
            "length": f"{b.length_m:g}",
            "width": f"{b.width_m:g}",
            "minGap": f"{b.min_gap_m:g}",
            "maxSpeed": f"{b.max_speed_mps:g}",
            "accel": f"{accel:.4g}",
            "decel": f"{b.decel_mps2:g}",
            "emergencyDecel": f"{max(b.emergency_decel_mps2, b.decel_mps2):g}",
            "carFollowModel": b.car_follow_model,
            "sigma": f"{d.sigma:g}",
            "tau": f"{tau:.4g}",
            "speedFactor": speed_factor,
            "probability": f"{1.0 / b.types:.6g}",
            "color": "0.8,0.8,0.8",
        }
        if instant_lane_change:
            attrs["maxSpeedLat"] = f"{instant_speed_lat_mps(sc, road):g}"
        lines.append("    " + _vtype(f"{HUMAN_TYPE}_{i}", sc, extra=attrs))
    lines.append("    </vTypeDistribution>")
    return lines


def traffic_routes_xml(
    sc: Scenario, road: RoadGeometry, *, seed: int, sumo_drives: bool, instant_lane_change: bool = False
) -> str:
    """The routes file of one traffic run of ``sc`` with ``seed`` (``sumo_drives``: the method lets SUMO
    drive; ``instant_lane_change``: see :func:`background_types`)."""
    d, share = sc.demand, sc.fleet.av_share
    av_factor = f"{sc.vehicle.max_speed_mps / sc.road.speed_limit_mps:.6g}"  # as in the paper experiment
    sumo_factor = f"{sc.av.desired_speed_mps / sc.road.speed_limit_mps:.6g}"
    av_types = [
        _vtype(AV_TYPE, sc, extra={"sigma": "0", "speedFactor": av_factor, "lcStrategic": "-1", "color": "1,0,0"}),
        _vtype(AV_SUMO_TYPE, sc, extra={"sigma": "0", "speedFactor": sumo_factor, "color": "1,0,0"}),
    ]
    if not sc.measure.ssm_all_vehicles:  # else every vehicle has the device (controller.run.fleet)
        av_types = [_with_param(t, "has.ssm.device", "true") for t in av_types]
    av_type = AV_SUMO_TYPE if sumo_drives else AV_TYPE
    start = f"{sc.av.start_speed_mps:g}"
    vehicles = [
        f'    <vehicle id="{vid}" type="{av_type if vid.startswith(AV_PREFIX) else HUMAN_TYPE}" '
        f'route="{ROUTES[origin]}" depart="{t:.3f}" departLane="{road.lane(origin).pieces[0].index}" departPos="base" '
        f'departSpeed="{start if vid.startswith(AV_PREFIX) else "max"}"/>'
        for t, vid, origin in arrivals(sc, seed)
    ]
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f"<!-- scenario {sc.name}, traffic experiment: main {d.main_veh_per_h:g} veh/h, ramp {d.ramp_veh_per_h:g} "
        f"veh/h of which a share {share:g} AVs, {d.arrivals} arrivals -->",
        "<routes>",
        *background_types(sc, road, instant_lane_change=instant_lane_change),
        *av_types,
        *(f'    <route id="{ROUTES[k]}" edges="{" ".join(road.route(k))}"/>' for k in (Lane.MAIN, Lane.RAMP)),
        *vehicles,
        "</routes>",
        "",
    ]
    return "\n".join(lines)


def write_traffic_routes(
    sc: Scenario, road: RoadGeometry, path: Path, *, seed: int, sumo_drives: bool, instant_lane_change: bool = False
) -> Path:
    path = Path(path)
    xml = traffic_routes_xml(sc, road, seed=seed, sumo_drives=sumo_drives, instant_lane_change=instant_lane_change)
    path.write_text(xml, encoding="utf-8")
    return path
