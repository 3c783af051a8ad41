"""Perturbations of the traffic around the AV: every module here defines one.

:func:`enabled_perturbations` finds them by importing this package's modules (sorted by
name, so the order is stable), so a new perturbation is one module plus its config
table; the loop names none of them.
"""

from __future__ import annotations

import importlib
import pkgutil

from controller.config import Scenario
from controller.domain.road import RoadGeometry
from controller.run.perturbations import base
from controller.run.perturbations.base import Perturbation


def perturbation_classes() -> list[type[Perturbation]]:
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        importlib.import_module(f"{__name__}.{info.name}")
    found: list[type[Perturbation]] = []
    stack = list(Perturbation.__subclasses__())
    while stack:
        cls = stack.pop(0)
        if cls.__module__ != base.__name__:  # base.py holds the abstract ones
            found.append(cls)
        stack.extend(cls.__subclasses__())
    return sorted(found, key=lambda c: (c.__module__, c.__name__))


def enabled_perturbations(sc: Scenario, road: RoadGeometry) -> list[Perturbation]:
    return [cls(sc, road) for cls in perturbation_classes() if cls.enabled(sc)]


def perturbation_summary_fields() -> dict[str, float]:
    """Every perturbation's summary keys with their not-fired values."""
    fields: dict[str, float] = {}
    for cls in perturbation_classes():
        fields.update(cls.summary_fields)
    return fields
