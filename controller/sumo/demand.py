"""Background traffic and vehicle types for a run (SUMO ``.rou.xml``).

Ramp and main flows come from ``demand.*``: Poisson arrivals are SUMO's
``period="exp(rate_per_s)"``, fixed headways ``vehsPerHour``. The AV, FV and RV are
not in this file: the loop inserts them with ``vehicle.add`` after the warm-up.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

from controller.config import Scenario
from controller.domain.road import RoadGeometry

HUMAN_TYPE = "human"
AV_TYPE = "av"  # externally driven: SUMO's strategic lane changing off (docs/sumo-notes.md)
AV_SUMO_TYPE = "av_sumo"  # the `sumo` methods: SUMO's car following and LC2013 drive it
ROUTE_ID = "ramp_route"
RAMP_FLOW = "ramp"
MAIN_FLOW = "main"


def _vtype(vid: str, sc: Scenario, *, extra: dict[str, str]) -> str:
    v = sc.vehicle
    attrs = {
        "id": vid,
        "length": f"{v.length_m:g}",
        "width": f"{v.width_m:g}",
        "minGap": "2.5",
        "maxSpeed": f"{v.max_speed_mps:g}",
        "accel": "2.6",
        "decel": "4.5",
        "emergencyDecel": "9.0",
        "carFollowModel": "Krauss",
        "laneChangeModel": "LC2013",
        **extra,
    }
    body = " ".join(f"{k}={quoteattr(val)}" for k, val in attrs.items())
    return f"    <vType {body}/>"


def _flow(fid: str, lane: int, veh_per_h: float, sc: Scenario, end_s: float) -> str:
    if veh_per_h <= 0:
        return f"    <!-- flow {fid}: 0 veh/h -->"
    if sc.demand.arrivals == "poisson":
        rate = f'period="exp({veh_per_h / 3600.0:.10g})"'
    else:
        rate = f'vehsPerHour="{veh_per_h:.10g}"'
    return (
        f'    <flow id="{fid}" type="{HUMAN_TYPE}" route="{ROUTE_ID}" begin="0" end="{end_s:g}" '
        f'{rate} departLane="{lane}" departPos="base" departSpeed="max"/>'
    )


def instant_speed_lat_mps(sc: Scenario, road: RoadGeometry) -> float:
    """A lateral speed that crosses a lane within one step (twice as fast, against rounding)."""
    return 2.0 * road.main.width_m / sc.run.step_s


def routes_xml(sc: Scenario, road: RoadGeometry, *, av_lane_change_s: float | None = None) -> str:
    """The complete routes file for one run of ``sc``.

    ``av_lane_change_s``: the run turns on SUMO's continuous lane change, which is global
    (``--lanechange.duration``, :class:`~controller.sumo.sim.Sim`), for a SUMO-driven AV.
    The humans then get a ``maxSpeedLat`` that overrides that duration with one step, so
    their lane changes stay what they are without it (docs/sumo-notes.md).
    """
    d = sc.demand
    end_s = sc.run.warmup_s + sc.run.max_duration_s
    speed_factor = f"normc({d.speed_factor_mean:g},{d.speed_factor_dev:g},0.2,2.0)"
    # The AV's speed factor lets it reach vehicle.max_speed on the lane's limit:
    # its speed is the controller's, not SUMO's.
    av_factor = f"{sc.vehicle.max_speed_mps / sc.road.speed_limit_mps:.6g}"
    sumo_factor = f"{sc.av.desired_speed_mps / sc.road.speed_limit_mps:.6g}"
    instant = {} if av_lane_change_s is None else {"maxSpeedLat": f"{instant_speed_lat_mps(sc, road):g}"}
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f"<!-- scenario {sc.name}: ramp {d.ramp_veh_per_h:g} veh/h, main {d.main_veh_per_h:g} veh/h, "
        f"{d.arrivals} arrivals -->",
        "<routes>",
        _vtype(
            HUMAN_TYPE,
            sc,
            extra={
                "sigma": f"{d.sigma:g}",
                "tau": f"{d.tau_s:g}",
                "speedFactor": speed_factor,
                "color": "0.8,0.8,0.8",
                **instant,
            },
        ),
        _vtype(AV_TYPE, sc, extra={"sigma": "0", "speedFactor": av_factor, "lcStrategic": "-1", "color": "1,0,0"}),
        _vtype(AV_SUMO_TYPE, sc, extra={"sigma": "0", "speedFactor": sumo_factor, "color": "1,0,0"}),
        f'    <route id="{ROUTE_ID}" edges="{" ".join(road.route_edges)}"/>',
        _flow(RAMP_FLOW, road.ramp.pieces[0].index, d.ramp_veh_per_h, sc, end_s),
        _flow(MAIN_FLOW, road.main.pieces[0].index, d.main_veh_per_h, sc, end_s),
        "</routes>",
        "",
    ]
    return "\n".join(lines)


def write_routes(sc: Scenario, road: RoadGeometry, path: Path, *, av_lane_change_s: float | None = None) -> Path:
    path = Path(path)
    path.write_text(routes_xml(sc, road, av_lane_change_s=av_lane_change_s), encoding="utf-8")
    return path
