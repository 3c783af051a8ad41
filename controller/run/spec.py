"""What makes one run besides the scenario: the sweep coordinates, checked once, on the net's road."""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.config import Scenario
from controller.domain.road import RoadGeometry
from controller.domain.state import Lane
from controller.errors import InputError
from controller.methods.registry import check_method
from controller.sumo.road import road_for

BACKENDS = ("libsumo", "traci")


@dataclass(frozen=True)
class RunSpec:
    distance_m: float  # x_FV - x_AV at the start (positive: the FV is ahead)
    seed: int  # SUMO --seed
    method: str = "proposed"  # a name of controller.methods.registry.METHODS
    backend: str = "libsumo"


def check_distance(sc: Scenario, road: RoadGeometry, distance_m: float, *, key: str = "distance") -> None:
    """The FV's whole body, front bumper at x_AV + distance, must lie on the main lane."""
    if not math.isfinite(distance_m):
        raise InputError(f"{key}: must be finite, got {distance_m!r}")
    lo, hi = road.main.start_x_m + sc.vehicle.length_m, road.main_length_m
    x_av = road.av_start_x_m(sc.av.start_x_m)
    x_fv = x_av + distance_m
    if not lo <= x_fv <= hi:
        raise InputError(
            f"{key}: {distance_m:g} m puts the FV at x={x_fv:g} m, off the main lane [{lo:g}, {hi:g}] m "
            f"(distances {lo - x_av:g} to {hi - x_av:g} m)"
        )
    _not_in_a_junction(road, Lane.MAIN, x_fv, key, "the FV")


def check_start(sc: Scenario, road: RoadGeometry) -> None:
    """The AV's whole body must start on the ramp lane (the RV's rear: controller.config)."""
    x_av = road.av_start_x_m(sc.av.start_x_m)
    hi = road.ramp_length_m - sc.vehicle.length_m
    if x_av >= hi:
        raise InputError(
            f"av.start_x_m: {sc.av.start_x_m:g} m puts the AV beyond the end of the ramp lane "
            f"(at x={x_av:g} m; it ends at x={road.ramp_length_m:g} m; the AV must start before x={hi:g} m)"
        )
    if x_av - sc.av.rv_gap_m < road.ramp.start_x_m + sc.vehicle.length_m:
        raise InputError(
            f"av.rv_gap_m: {sc.av.rv_gap_m:g} m puts the RV at x={x_av - sc.av.rv_gap_m:g} m, before the start of "
            f"the ramp lane (x={road.ramp.start_x_m:g} m) on {road.net_file}"
        )
    _not_in_a_junction(road, Lane.RAMP, x_av - sc.av.rv_gap_m, "av.rv_gap_m", "the RV")
    _not_in_a_junction(road, Lane.RAMP, x_av, "av.start_x_m", "the AV")


def _not_in_a_junction(road: RoadGeometry, lane: Lane, x_m: float, key: str, who: str) -> None:
    """SUMO places no vehicle on a junction-internal lane."""
    inside = next((p for p in road.lane(lane).pieces if p.internal and p.start_x_m < x_m < p.end_x_m), None)
    if inside is not None:
        raise InputError(
            f"{key}: puts {who} at x={x_m:g} m, inside junction lane {inside.lane_id} "
            f"({inside.start_x_m:g} to {inside.end_x_m:g} m), where SUMO places no vehicle"
        )


def validate_spec(sc: Scenario, spec: RunSpec) -> RoadGeometry:
    """Check the run against the scenario's net; returns the road it runs on."""
    road = road_for(sc)
    check_start(sc, road)
    check_distance(sc, road, spec.distance_m)
    check_method(spec.method)
    if spec.backend not in BACKENDS:
        raise InputError(f"backend: must be libsumo or traci, got {spec.backend!r}")
    if isinstance(spec.seed, bool) or not isinstance(spec.seed, int) or not 0 <= spec.seed < 2**31:
        raise InputError(f"seed: must be an integer in [0, 2^31), got {spec.seed!r}")
    if sc.experiment == "traffic":
        from controller.run.fleet import check_traffic  # fleet imports this module

        check_traffic(sc, road)
    return road
