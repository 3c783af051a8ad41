"""What a perturbation of the traffic implements, and how the loop finds them.

A perturbation changes the traffic around the AV (a braking FV, a tailgating RV, a
main-lane platoon) or the AV's own motion (a push, a speed error, a lost actuation). The
loop calls each enabled one at five points of a run and knows none by name; each
declares the scalar fields it adds to ``summary.json``.
"""

from __future__ import annotations

import math
from typing import ClassVar

from controller.config import Scenario
from controller.domain.road import RoadGeometry
from controller.domain.state import Snapshot
from controller.run.vehicle import NO_DISTURBANCE, Disturbance
from controller.sumo.sim import Sim


class Perturbation:
    """Does nothing; a subclass overrides what it needs and says when it is on.

    ``summary_fields``: the run-summary keys it fills, with their value when it never
    fired (NaN: "not reached"); they are in every run's summary, enabled or not.
    """

    summary_fields: ClassVar[dict[str, float]] = {}

    def __init__(self, sc: Scenario, road: RoadGeometry) -> None:
        self.sc = sc
        self.road = road

    @classmethod
    def enabled(cls, sc: Scenario) -> bool:
        raise NotImplementedError

    def fv_type(self) -> str | None:
        """The FV's SUMO vehicle type, when this perturbation needs its own."""
        return None

    def setup(self, sim: Sim, *, fv_x_m: float) -> list[str]:
        """Before the FV and RV are inserted; returns lines for the event log."""
        return []

    def start(self, sim: Sim) -> None:
        """Once the AV, FV and RV are on the road."""

    def update(self, sim: Sim, snap: Snapshot) -> list[str]:
        """Every step, with the fresh snapshot; returns lines for the event log."""
        return []

    def disturbance(self, snap: Snapshot) -> Disturbance:
        """Every step the AV is driven, after the method's command: what this does to the AV's
        motion over the step (controller/run/vehicle.py)."""
        return NO_DISTURBANCE

    def summary(self) -> dict[str, float]:
        return dict(self.summary_fields)


class OneShot(Perturbation):
    """Fires once, at the first step :meth:`fire` returns a line for the event log; its one
    summary field ``summary_key`` is the t_rel_s of that step (NaN: never fired)."""

    summary_key: ClassVar[str] = ""

    def __init__(self, sc: Scenario, road: RoadGeometry) -> None:
        super().__init__(sc, road)
        self.fired_s: float | None = None

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        cls.summary_fields = {cls.summary_key: math.nan}

    def fire(self, sim: Sim, snap: Snapshot) -> str | None:
        """Act now if the trigger holds; the event-log line, or None to wait."""
        raise NotImplementedError

    def update(self, sim: Sim, snap: Snapshot) -> list[str]:
        if self.fired_s is not None:
            return []
        line = self.fire(sim, snap)
        if line is None:
            return []
        self.fired_s = snap.t_rel_s
        return [line]

    def summary(self) -> dict[str, float]:
        return {self.summary_key: math.nan if self.fired_s is None else self.fired_s}
