"""Every driving method by name: the one place a new method is added.

The scenario's ``sweep.methods``, ``rampctl run --method`` and the figures' labels and
colours all come from :data:`METHODS`.
"""

from __future__ import annotations

from controller.config import Scenario
from controller.domain.road import RoadGeometry
from controller.errors import InputError
from controller.methods.apf import APFMethod
from controller.methods.base import Method
from controller.methods.proposed import ProposedMethod
from controller.methods.sumo_continuous import SumoLCMethod
from controller.methods.sumo_native import SumoMethod

METHODS: dict[str, type[Method]] = {cls.name: cls for cls in (ProposedMethod, APFMethod, SumoMethod, SumoLCMethod)}


def method_names() -> tuple[str, ...]:
    return tuple(METHODS)


def check_method(name: str, *, key: str = "method") -> None:
    if name not in METHODS:
        raise InputError(f"{key}: unknown method {name!r} (known: {', '.join(METHODS)})")


def make_method(name: str, sc: Scenario, road: RoadGeometry) -> Method:
    check_method(name)
    return METHODS[name](sc, road)
