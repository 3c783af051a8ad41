"""The traffic experiment's demand (SUMO ``.rou.xml``): background flows and the fleet's flow.

Three flows, from ``t = 0`` to the end of the measurement window:

- ``main``: the main lane, ``demand.main_veh_per_h``, entering at the start of the main lane;
- ``ramp``: human ramp vehicles, ``(1 - fleet.av_share) x demand.ramp_veh_per_h``;
- ``av``: the fleet, ``fleet.av_share x demand.ramp_veh_per_h``, entering the ramp lane at
  ``av.start_speed_mps``. SUMO names its vehicles ``av.0``, ``av.1``, ...

With Poisson arrivals (``demand.arrivals``) the two ramp flows are the ramp's Poisson process
thinned: the same in distribution as choosing each ramp vehicle to be an AV with probability
``fleet.av_share``, and the run's seed decides which. Background drivers come from the vType
distribution ``human`` (``[background]``); the AVs' types (``av``, or ``av_sumo`` for a method
that lets SUMO drive) are those of the paper experiment (:mod:`controller.sumo.demand`).
"""

from __future__ import annotations

from pathlib import Path
from statistics import NormalDist

from controller.config import Scenario
from controller.domain.state import Lane
from controller.sumo.demand import AV_SUMO_TYPE, AV_TYPE, HUMAN_TYPE, _flow, _vtype
from controller.sumo.net_layout import MergeLayout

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


def _with_param(vtype_line: str, key: str, value: str) -> str:
    return f'{vtype_line[:-2]}>\n        <param key="{key}" value="{value}"/>\n    </vType>'


def background_types(sc: Scenario) -> list[str]:
    """The ``human`` vType distribution (see :class:`controller.config.BackgroundConfig`)."""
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
        lines.append("    " + _vtype(f"{HUMAN_TYPE}_{i}", sc, extra=attrs))
    lines.append("    </vTypeDistribution>")
    return lines


def traffic_routes_xml(sc: Scenario, layout: MergeLayout, *, sumo_drives: bool) -> str:
    """The routes file of one traffic run of ``sc`` (``sumo_drives``: the method lets SUMO drive)."""
    d, share = sc.demand, sc.fleet.av_share
    end_s = sc.run.warmup_s + sc.run.measure_s
    av_factor = f"{sc.vehicle.max_speed_mps / sc.road.speed_limit_mps:.6g}"  # as in the paper experiment
    sumo_factor = f"{sc.av.desired_speed_mps / sc.road.speed_limit_mps:.6g}"
    av_types = [
        _vtype(AV_TYPE, sc, extra={"sigma": "0", "speedFactor": av_factor, "lcStrategic": "-1", "color": "1,0,0"}),
        _vtype(AV_SUMO_TYPE, sc, extra={"sigma": "0", "speedFactor": sumo_factor, "color": "1,0,0"}),
    ]
    if not sc.measure.ssm_all_vehicles:  # else every vehicle has the device (controller.run.fleet)
        av_types = [_with_param(t, "has.ssm.device", "true") for t in av_types]
    flows = (
        (MAIN_FLOW, Lane.MAIN, d.main_veh_per_h, HUMAN_TYPE, "max"),
        (RAMP_FLOW, Lane.RAMP, (1.0 - share) * d.ramp_veh_per_h, HUMAN_TYPE, "max"),
        (AV_FLOW, Lane.RAMP, share * d.ramp_veh_per_h, AV_SUMO_TYPE if sumo_drives else AV_TYPE, "{start}"),
    )
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f"<!-- scenario {sc.name}, traffic experiment: main {d.main_veh_per_h:g} veh/h, ramp {d.ramp_veh_per_h:g} "
        f"veh/h of which a share {share:g} AVs, {d.arrivals} arrivals -->",
        "<routes>",
        *background_types(sc),
        *av_types,
        *(f'    <route id="{ROUTES[k]}" edges="{" ".join(layout.route(k))}"/>' for k in (Lane.MAIN, Lane.RAMP)),
        *(
            _flow(
                fid,
                layout.depart_lane(origin),
                rate,
                sc,
                end_s,
                vtype=vtype,
                route=ROUTES[origin],
                depart_speed=speed.format(start=f"{sc.av.start_speed_mps:g}"),
            )
            for fid, origin, rate, vtype, speed in flows
        ),
        "</routes>",
        "",
    ]
    return "\n".join(lines)


def write_traffic_routes(sc: Scenario, layout: MergeLayout, path: Path, *, sumo_drives: bool) -> Path:
    path = Path(path)
    path.write_text(traffic_routes_xml(sc, layout, sumo_drives=sumo_drives), encoding="utf-8")
    return path
