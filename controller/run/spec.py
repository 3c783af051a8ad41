"""What makes one run besides the scenario: the sweep coordinates, checked once."""

from __future__ import annotations

from dataclasses import dataclass

from controller.config import Scenario, check_distance
from controller.errors import InputError
from controller.methods.registry import check_method

BACKENDS = ("libsumo", "traci")


@dataclass(frozen=True)
class RunSpec:
    distance_m: float  # x_FV - x_AV at the start (positive: the FV is ahead)
    seed: int  # SUMO --seed
    method: str = "proposed"  # a name of controller.methods.registry.METHODS
    backend: str = "libsumo"


def validate_spec(sc: Scenario, spec: RunSpec) -> None:
    check_distance(sc, spec.distance_m)
    check_method(spec.method)
    if spec.backend not in BACKENDS:
        raise InputError(f"backend: must be libsumo or traci, got {spec.backend!r}")
    if isinstance(spec.seed, bool) or not isinstance(spec.seed, int) or not 0 <= spec.seed < 2**31:
        raise InputError(f"seed: must be an integer in [0, 2^31), got {spec.seed!r}")
    if sc.experiment == "traffic":
        from controller.run.fleet import check_traffic  # fleet imports this module

        check_traffic(sc)
