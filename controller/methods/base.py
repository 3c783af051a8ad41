"""The interface every driving method implements, and what they share."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

from controller.config import Scenario, VehicleConfig
from controller.domain.bicycle import limits_on_curve
from controller.domain.idm import idm_accel, integrate_longitudinal, stop_cap_accel
from controller.domain.road import RoadGeometry
from controller.domain.state import Command, Lane, Neighbour, Phase, Snapshot, VehicleState
from controller.errors import InputError


@dataclass(frozen=True)
class Event:
    """Something a method did, for the run's event log (``events.parquet``)."""

    t_rel_s: float
    kind: str  # "decision", "plan", "replan", "abort", "merge", "plan_failed", ...
    detail: str = ""


CURVE_WINDOW_M = 20.0  # curvature of the road averaged over this length (docs/nets.md): our choice


def vehicle_on_road(sc: Scenario, road: RoadGeometry) -> VehicleConfig:
    """``sc.vehicle`` with the steering and lateral-acceleration room the road's curves leave
    (:func:`~controller.domain.bicycle.limits_on_curve`): the reference line's largest
    mean curvature over any ``CURVE_WINDOW_M`` from the AV's start to the ramp end (where
    every lane change is made; after it the AV keeps to the lane's centre line as SUMO's
    drivers do, whatever its shape), at the fastest speed a plan aims for
    (``av.desired_speed_mps`` or the planner's v_comfort plus its band, whichever is higher;
    our choice, docs/nets.md)."""
    x0 = road.av_start_x_m(sc.av.start_x_m)
    k = road.frame.max_abs_curvature_per_m(x0, road.ramp_length_m, window_m=CURVE_WINDOW_M)
    speed = max(sc.av.desired_speed_mps, sc.planner.v_comfort_mps + sc.planner.v_end_band_mps)
    try:
        return limits_on_curve(sc.vehicle, curvature_per_m=k, speed_mps=speed)
    except ValueError as exc:
        raise InputError(f"road.net_file: {road.net_file}: {exc}") from None


class Method(ABC):
    """A driving method: reads a :class:`Snapshot`, returns the AV's next :class:`Command`.

    ``sumo_drives`` methods return None and let SUMO move the AV.
    """

    name: str = ""  # the registry's key: --method, sweep.methods, runs.parquet's method column
    label: str = ""  # in figures and the report
    color: str = "#7f7f7f"  # in figures
    sumo_drives: bool = False

    def __init__(self, sc: Scenario, road: RoadGeometry) -> None:
        self.sc = sc
        self.road = road  # the net's lanes (controller.sumo.road)
        self.dt = sc.run.step_s
        self.decision_time_s: float | None = None
        self.events: list[Event] = []
        self.phase = Phase.RAMP
        self.state: VehicleState | None = None  # the AV's state as the method last saw or commanded it

    def start(self, av: VehicleState) -> None:
        """Called once, after the AV is inserted with state ``av``."""
        self.state = av

    @abstractmethod
    def act(self, snap: Snapshot) -> Command | None:
        """The AV's state at the end of the next step."""

    def telemetry(self) -> dict[str, Any]:
        """Extra per-step columns (units in the names)."""
        return {}

    def artifacts(self) -> dict[str, Any]:
        """Extra tables to store in the run directory: name -> pandas DataFrame."""
        return {}

    def log(self, t_rel_s: float, kind: str, detail: str = "") -> None:
        self.events.append(Event(t_rel_s, kind, detail))

    # -- shared helpers -----------------------------------------------------------
    def _idm_behind(self, state: VehicleState, leader: Neighbour | None, desired_speed_mps: float) -> float:
        gap = None if leader is None else leader.state.x_m - leader.length_m - state.x_m
        v_lead = None if leader is None else leader.state.speed_mps
        return idm_accel(
            self.sc.idm,
            speed_mps=state.speed_mps,
            desired_speed_mps=desired_speed_mps,
            gap_m=gap,
            leader_speed_mps=v_lead,
        )

    def follow(
        self,
        snap: Snapshot,
        state: VehicleState,
        *,
        lane: Lane,
        y_m: float,
        desired_speed_mps: float,
        stop_at_x_m: float | None = None,
    ) -> VehicleState:
        """One IDM step along ``lane`` at lateral position ``y_m`` (heading 0).

        ``stop_at_x_m``: the lane ends there (the ramp end); see :meth:`stop_cap_accel`.
        """
        a = self._idm_behind(state, snap.leader(lane, x_m=state.x_m), desired_speed_mps)
        x, speed, a_eff = self.advance(state, accel_mps2=a, stop_at_x_m=stop_at_x_m)
        return VehicleState(x_m=x, y_m=y_m, heading_rad=0.0, speed_mps=speed, accel_mps2=a_eff, steer_rad=0.0)

    def advance(
        self, state: VehicleState, *, accel_mps2: float, stop_at_x_m: float | None = None
    ) -> tuple[float, float, float]:
        """One longitudinal step (x, v, effective a) with the vehicle's limits and, when the
        lane ends at ``stop_at_x_m``, the ramp-end cap of :meth:`stop_cap_accel`."""
        a = accel_mps2
        if stop_at_x_m is not None:
            a = min(a, self.stop_cap_accel(state, stop_at_x_m=stop_at_x_m))
        v = self.sc.vehicle
        a = min(max(a, -v.max_decel_mps2), v.max_accel_mps2)
        return integrate_longitudinal(
            x_m=state.x_m, speed_mps=state.speed_mps, accel_mps2=a, dt_s=self.dt, max_speed_mps=v.max_speed_mps
        )

    def stop_cap_accel(self, state: VehicleState, *, stop_at_x_m: float) -> float:
        """Largest acceleration that still lets the AV stop ``idm.ramp_end_stop_margin_m``
        before ``stop_at_x_m`` at ``idm.ramp_end_decel_mps2`` (:func:`controller.domain.idm.stop_cap_accel`)."""
        idm = self.sc.idm
        return stop_cap_accel(
            state.x_m,
            state.speed_mps,
            stop_x_m=stop_at_x_m - idm.ramp_end_stop_margin_m,
            decel_mps2=idm.ramp_end_decel_mps2,
            dt_s=self.dt,
        )
