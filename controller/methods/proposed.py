"""The paper's method: unsatisfaction decision (eqs 2-4) + arrow-cluster plan (eqs 5-11).

Phases:
- ``ramp``: every step the AV chooses a gap of the main lane by its cost and adapts its
  speed to it (:mod:`controller.planning.decision`: behind the ramp-lane leader, speed
  capped to stop before the ramp end); C_AV and C_vir (V_vir: the speed of a virtual
  twin in the chosen gap) accumulate; once the rule fires, a plan is sought every step (an AV
  standing in the ramp lane whose search failed: every ``WAIT_RETRY_S``, or when a vehicle
  enters or leaves its sensing range; a moving one whose search failed: every
  ``planner.search_period_s`` until the ramp end is near). The gaps are rolled out every
  ``decision.gap_period_s`` while the chosen one stays the same (:meth:`ProposedMethod._kept_gap`).
- ``lane_change``: the chosen quintic is the reference the AV follows (exactly, or
  through the tracking layer, controller/run/vehicle.py). Every
  ``planner.replan_period_s`` the rest of the plan is checked against fresh
  predictions (the main-lane vehicles behind the AV with ``planner.prediction``, as
  drivers reacting to it under ``idm_follower``); when it became unsafe, or the
  measured state is off the plan by more than ``tracking.replan_*``, a new plan is made
  from the measured state, and when none is safe the manoeuvre is aborted.
- ``abort``: a quintic back to the ramp-lane centre (or lane keeping when none is
  safe and the body is still within the ramp lane: the heading is straightened within
  the steering and lateral-acceleration limits); a main-lane plan is tried every step (standing:
  as in the ramp phase)
  and taken as soon as one is safe.
- ``commit``: no safe plan either way and the body already reaches into the main
  lane: the AV keeps the plan's path y(x) (which leaves the ramp lane before its end)
  and brakes per IDM behind whatever is ahead in the lanes that path covers; a new
  main-lane plan is taken as soon as one is safe (docs/safety.md).
- ``main``: IDM behind the main-lane leader at the desired speed.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from controller.config import FollowerConfig, Scenario
from controller.domain import bicycle
from controller.domain.footprint import footprint
from controller.domain.idm import idm_interaction_accel
from controller.domain.prediction import EgoMotion, predict_blocks
from controller.domain.road import RoadGeometry
from controller.domain.state import Command, Lane, Neighbour, Phase, Snapshot, VehicleState, body_centre
from controller.domain.tracking import tracking_error
from controller.methods.base import Method, vehicle_on_road
from controller.methods.plan_tables import candidate_paths_frame, candidates_frame
from controller.planning import quintic
from controller.planning.arrow_cluster import ArrowClusterPlanner
from controller.planning.decision import (
    Car,
    GapOption,
    GapRules,
    Unsatisfaction,
    VirtualTwin,
    adapt_accel,
    evaluate_gap,
    evaluate_gaps,
    ramp_leader_accel,
    select_gap,
)
from controller.planning.plan import Plan, PlanRequest, QuinticTrajectory

ACCEL_AVERAGE_S = 0.5  # neighbours' accelerations are averaged over this (Krauss dawdles every step)
# An AV standing in the ramp lane whose search for a plan failed seeks one again after this, or at
# once when a vehicle enters or leaves its sensing range (docs/performance.md, "Fleets": its search
# is ~3/4 of a waiting AV's cost, and from a standstill the gap it waits for is seconds away)
WAIT_RETRY_S = 0.5
STANDING_MPS = 0.1  # standing below this (the summaries' "stopped"; the STOP phase)
GAP_RULE_TOL_M = 0.01  # the pre-check of a broken gap rule keeps this far inside it (float32 in the planner)


def drivable(plan: Plan) -> bool:
    """Whether some candidate of ``plan`` passes every kinematic check (its reason is "ok" or
    "collision": the traffic stage's flag comes after the kinematic ones)."""
    return plan.reasons.get("ok", 0) + plan.reasons.get("collision", 0) > 0


def creep_speeds(top_mps: float, floor_mps: float) -> tuple[float, ...]:
    """The short cluster's end speeds below ``top_mps`` (``planner.slow_creep_mps``): each half the
    one before, down to ``floor_mps``. Halving the speed along a path of the same shape quarters its
    lateral acceleration (v^2 kappa) and halves its steering rate (v dkappa/ds), the limits that make
    a fast end speed undrivable close to the ramp end; the steering angle's limit does not depend
    on speed, so a slower creep than the floor gains little (docs/paper-mapping.md)."""
    speeds: list[float] = []
    v = 0.5 * top_mps
    while v >= floor_mps:
        speeds.append(v)
        v *= 0.5
    return tuple(speeds)


class KinematicVerdicts:
    """The planner's verdicts "no candidate can be driven", kept for the AV's current state.

    The kinematic checks see the request's start state, target, limits and end speed but no
    obstacle (with ``score_undrivable=False`` the traffic stage is skipped when they fail), so a
    request that failed them fails them again, whatever the traffic, until the state changes: an
    exact pre-check. It saves the repeats within a step (the second obstacle set) and, for an AV
    standing in the ramp lane (whose state stays the same), every retry's undrivable requests
    (the paper's cluster, the short cluster's faster end speeds)."""

    def __init__(self) -> None:
        self._state: VehicleState | None = None
        self._undrivable: dict[tuple[int, float, float, float | None, float | None, float], Plan] = {}

    def plan(self, planner: ArrowClusterPlanner, request: PlanRequest) -> Plan:
        if request.start != self._state:
            self._state = request.start
            self._undrivable.clear()
        key = (
            id(planner),
            request.y_target_m,
            request.x_limit_m,
            request.v_end_mps,
            request.clear_y_m,
            request.desired_speed_mps,
        )
        known = self._undrivable.get(key)
        if known is not None:
            return known
        plan = planner.plan(request, score_undrivable=False)
        if not drivable(plan):
            self._undrivable[key] = plan
        return plan


class ProposedMethod(Method):
    name = "proposed"
    label = "Proposed"
    color = "#d62728"

    def __init__(self, sc: Scenario, road: RoadGeometry) -> None:
        super().__init__(sc, road)
        # lane coordinates: the road's curves take their share of the steering and lateral limits
        self.vehicle = vehicle_on_road(sc, road)
        # the steering actuator's rate limit is a candidate check too (eq. 1: delta' from the path), so
        # no plan asks for steering the tracker cannot follow (docs/tracking.md)
        rate = sc.tracking.max_steer_rate_radps
        self.planner = ArrowClusterPlanner(sc.planner, self.vehicle, max_steer_rate_radps=rate)
        # A second, shorter cluster for merging slowly near the ramp end (or from a stop):
        # the paper's d_min..d_max assumes ramp speeds, and a stopped AV cannot reach them.
        p = sc.planner
        slow = dataclasses.replace(
            p,
            d_min_m=p.slow_d_min_m,
            d_max_m=max(p.slow_d_max_m, p.slow_d_min_m),
            t_max_s=max(p.slow_t_max_s, p.t_min_s),
            v_end_band_mps=p.slow_v_end_band_mps,
        )
        self.slow_planner = ArrowClusterPlanner(slow, self.vehicle, max_steer_rate_radps=rate)
        self.unsat = Unsatisfaction(sc.decision, desired_speed_mps=sc.av.desired_speed_mps)
        self.rules = GapRules.from_scenario(sc, road)
        self.gap: GapOption | None = None
        self._speeds: dict[str, float] = {}  # each neighbour's speed at the last step ...
        self._accel: dict[str, float] = {}  # ... and its averaged acceleration
        self.twin: VirtualTwin | None = None
        self.state: VehicleState | None = None
        self.plan: Plan | None = None
        self.plan_t0_s = 0.0
        self.first_plan: Plan | None = None  # its candidates are stored for Figs 2-3
        self._target: VehicleState | None = None  # the last command's state
        self._steps_since_check = 0
        self._replan_every = max(1, round(sc.planner.replan_period_s / self.dt))
        self._failed_search: tuple[float, frozenset[str]] | None = None  # when, and who was in range
        # re-judging periods in whole steps (1: every step, today's method exactly)
        self._gap_every = max(1, round(sc.decision.gap_period_s / self.dt))
        self._search_every = max(1, round(sc.planner.search_period_s / self.dt))
        self._rolled: tuple[int, GapOption, frozenset[tuple[str, Lane]]] | None = None  # step, choice, in range
        self._gap_step: int | None = None  # the step of the last gap choice
        self._moving_failed_step: int | None = None  # a moving AV's last failed search
        self.gap_rollouts = 0  # how often every gap was rolled out ...
        self.plan_searches = 0  # ... and a plan toward the main lane sought (docs/performance.md)
        self._kinematics = KinematicVerdicts()
        self._holding = False  # braking on the committed path for a follower (_commit_step)
        self._stop_verdicts = KinematicVerdicts()  # _keeping_strands's, from the stop it would reach

    def start(self, av: VehicleState) -> None:
        self.state = av
        veh = self.sc.vehicle
        self.twin = VirtualTwin(
            self.sc.idm, speed_mps=av.speed_mps, accel_mps2=veh.max_accel_mps2, decel_mps2=veh.max_decel_mps2
        )

    # -- phases ---------------------------------------------------------------------
    def act(self, snap: Snapshot) -> Command:
        assert self.state is not None and self.twin is not None, "start() first"
        self.state = snap.av  # the measured state: every plan and step starts from it
        t = snap.t_rel_s
        plan_before = self.plan
        self._track_accelerations(snap)
        if self.phase in (Phase.RAMP, Phase.ABORT):
            self.gap = self._choose_gap(snap)
            crossed = self.unsat.update(
                t, self.state.speed_mps, self.twin.speed_mps, distance_to_ramp_end_m=self._ramp_room_m()
            )
            self.twin.step(self.gap.slot_speed_mps, self.dt)
            if self.decision_time_s is None and crossed is not None:
                self.decision_time_s = crossed
                self.log(t, "decision", f"t={crossed:.4f} C_AV={self.unsat.c_av_s:.4f} C_vir={self.unsat.c_vir_s:.4f}")
            due = self._search_due(snap)
            search = toward_main = self.decision_time_s is not None and self._gap_open() and due
            if search and self._try_plan(snap, self.road.main_lane_y_m):
                self.phase = Phase.LANE_CHANGE
                self._failed_search = self._moving_failed_step = None
                self.log(t, "plan", self._plan_detail())
            elif self.phase == Phase.ABORT and self.plan is not None:
                self._check_back(snap)
            elif self.phase == Phase.ABORT and due:  # lane keeping: a way back may have become safe
                search = True
                back = self._back_plan(snap)
                if back.ok:
                    self.plan, self.plan_t0_s = back, t
                    self.log(t, "replan_back", "way back found")
            if search and self._standing():
                self._failed_search = (t, frozenset(n.vid for n in snap.neighbours))
            elif toward_main and self.phase != Phase.LANE_CHANGE:
                self._moving_failed_step = self._step(snap)
        elif self.phase == Phase.LANE_CHANGE:
            self._steps_since_check += 1
            off = self._off_plan(snap)
            if off or self._steps_since_check >= self._replan_every:
                self._steps_since_check = 0
                self._check_plan(snap, off_plan=off)
        elif self.phase == Phase.COMMIT:
            due = self._search_due(snap)  # every step, but holding on the path: as a standing AV
            if due and self._try_plan(snap, self.road.main_lane_y_m):
                self.phase, self._holding, self._failed_search = Phase.LANE_CHANGE, False, None
                self.log(t, "plan", self._plan_detail())
            elif due and self._standing():
                self._failed_search = (t, frozenset(n.vid for n in snap.neighbours))

        if self.phase in (Phase.LANE_CHANGE, Phase.ABORT) and self.plan is not None:
            t_next = t + self.dt - self.plan_t0_s
            assert self.plan.trajectory is not None  # stored plans are ok, so they have one
            nxt = self.plan.trajectory.sample(t_next)
            if t_next >= self.plan.trajectory.t_end_s - 1e-9:  # the quintic is done
                if self.phase == Phase.LANE_CHANGE:
                    self.phase = Phase.MAIN
                    self.unsat.reset()
                    self.log(t + self.dt, "merge", f"x={nxt.x_m:.2f}")
                else:
                    self.phase, self.plan = Phase.RAMP, None
        elif self.phase == Phase.COMMIT:
            nxt = self._commit_step(snap)
        elif self.phase == Phase.ABORT:  # no safe way back either: keep the lane, brake per IDM
            nxt = self._keep_lane_step(snap)
        elif self.phase == Phase.MAIN:
            nxt = self._main_step(snap)
        else:  # ramp: toward the chosen gap
            assert self.gap is not None  # chosen above in this phase
            # still behind the ramp-lane leader: a gap whose lane change may start now (ready_s = 0)
            # rolls out without that cap, but no plan was safe, so the AV stays in the ramp lane
            # (a fleet's AV rear-ended a stopped AV ahead without it: docs/traffic.md)
            lead = snap.leader(Lane.RAMP, x_m=self.state.x_m)
            behind = ramp_leader_accel(
                self.rules, self.state.x_m, self.state.speed_mps, 0.0, None if lead is None else self._car(lead)
            )
            accel = max(min(self.gap.accel_mps2, behind), -self.sc.vehicle.max_decel_mps2)
            x, v, a = self.advance(self.state, accel_mps2=accel, stop_at_x_m=self.road.ramp_length_m)
            # along the ramp-lane centre: from a measured state beside it (a push) the reference leads back
            nxt = VehicleState(x_m=x, y_m=self.road.ramp_lane_y_m, heading_rad=0.0, speed_mps=v, accel_mps2=a)
        # a plan made this step starts at the measured state: the reference now (controller/run/vehicle.py)
        now = snap.av if self.plan is not None and self.plan is not plan_before else None
        self.state = self._target = nxt
        phase = Phase.STOP if self.phase == Phase.RAMP and nxt.speed_mps < STANDING_MPS else self.phase
        return Command(nxt.x_m, nxt.y_m, nxt.heading_rad, nxt.speed_mps, nxt.accel_mps2, phase, nxt.steer_rad, now)

    def _standing(self) -> bool:
        """Standing in the ramp lane with no plan to follow (waiting, lane keeping after an abort, or
        holding on the committed path for a follower)."""
        assert self.state is not None, "start() first"
        no_plan = self.phase == Phase.RAMP or (self.phase == Phase.ABORT and self.plan is None)
        no_plan = no_plan or (self.phase == Phase.COMMIT and self._holding)
        return no_plan and self.state.speed_mps < STANDING_MPS

    def _step(self, snap: Snapshot) -> int:
        """The step number of ``snap`` (the periods are counted in whole steps)."""
        return round(snap.t_rel_s / self.dt)

    def _search_due(self, snap: Snapshot) -> bool:
        """Whether to seek a plan (and, lane keeping after an abort, a way back) this step: always,
        except for an AV standing in the ramp lane whose last search failed less than
        ``WAIT_RETRY_S`` ago with the same vehicles in range, and for an AV moving in the ramp lane
        (ramp phase or abort) whose last search failed less than ``planner.search_period_s`` ago
        while the ramp end is not yet near (``decision.mandatory_distance_m`` of :meth:`_ramp_room_m`:
        there it must act now)."""
        failed = self._failed_search
        if not self._standing():
            moving = self._moving_failed_step
            if moving is None or self._search_every == 1 or self.phase not in (Phase.RAMP, Phase.ABORT):
                return True
            if self._ramp_room_m() <= self.sc.decision.mandatory_distance_m:
                return True
            return self._step(snap) - moving >= self._search_every
        if failed is None:
            return True
        t_failed, in_range = failed
        return snap.t_rel_s - t_failed >= WAIT_RETRY_S - 1e-9 or in_range != {n.vid for n in snap.neighbours}

    def _off_plan(self, snap: Snapshot) -> str:
        """Why the measured state is no longer on the plan (``tracking.replan_*``), or "": a
        tracking error this large is replanned from where the AV is."""
        ref = self._target  # where the plan had the AV now: the last command, sampled from it
        assert ref is not None, "a lane change follows a command"
        lateral = tracking_error(snap.av, ref).lateral_m
        dv = snap.av.speed_mps - ref.speed_mps
        tr = self.sc.tracking
        if abs(lateral) > tr.replan_lateral_m or abs(dv) > tr.replan_speed_mps:
            return f"off the plan by {lateral:+.3f} m, {dv:+.3f} m/s: "
        return ""

    def _track_accelerations(self, snap: Snapshot) -> None:
        """Each neighbour's acceleration, averaged over ``ACCEL_AVERAGE_S`` from its speed changes
        (one step of a SUMO driver is dominated by its random dawdling, sigma)."""
        w = min(1.0, self.dt / ACCEL_AVERAGE_S)
        speeds = {n.vid: n.state.speed_mps for n in snap.neighbours}
        for vid, v in speeds.items():
            if vid in self._speeds:
                a = (v - self._speeds[vid]) / self.dt
                self._accel[vid] = self._accel.get(vid, a) + w * (a - self._accel.get(vid, a))
        self._speeds = speeds
        self._accel = {vid: a for vid, a in self._accel.items() if vid in speeds}

    def _choose_gap(self, snap: Snapshot) -> GapOption:
        """The main-lane gap the AV adapts its speed to: every gap in sensing range rolled out,
        the cheapest kept (:func:`controller.planning.decision.select_gap`); with
        ``decision.gap_period_s`` longer than a step, the last choice in between (:meth:`_kept_gap`)."""
        step = self._step(snap)
        kept = self._kept_gap(snap, step) if self._gap_every > 1 else None
        if kept is not None:
            return kept
        self.gap_rollouts += 1
        options = self.gap_options(snap)
        gap = select_gap(options, previous=None if self.gap is None else self.gap.key, rules=self.rules)
        if self._gap_every > 1:
            self._rolled = (step, gap, self._in_range(snap))
        self._gap_step = step
        return gap

    @staticmethod
    def _in_range(snap: Snapshot) -> frozenset[tuple[str, Lane]]:
        return frozenset((n.vid, n.lane) for n in snap.neighbours)

    def _kept_gap(self, snap: Snapshot, step: int) -> GapOption | None:
        """The last choice, rolled out again on its own, or None when every gap is to be rolled out.

        A driver re-judges the other gaps a few times a second, not at every glance, but sees at once
        when the own one closes: within ``decision.gap_period_s`` of the last rollouts of every gap,
        while a gap was chosen at every step since (the AV stayed in the ramp or abort phase), the
        chosen gap's leader and follower are still in the main lane in sensing range and no vehicle
        entered the range or another lane in it (a merge into the gap), only the chosen gap is rolled
        out (:func:`controller.planning.decision.evaluate_gap`: its option bit for bit what rolling
        out every gap gives for it), and kept while it is feasible. Eqs 2-4 still run every step, on
        its speed. What waits up to a period is a switch to another gap that became cheaper."""
        rolled = self._rolled
        self._gap_step, last = step, self._gap_step
        if rolled is None or last != step - 1:
            return None
        at, chosen, seen = rolled
        if not chosen.feasible or step - at >= self._gap_every or not self._in_range(snap) <= seen:
            return None
        by_vid = {n.vid: n for n in snap.neighbours if n.lane == Lane.MAIN}
        cars: list[Car | None] = []
        for car in (chosen.leader, chosen.follower):
            n = None if car is None else by_vid.get(car.vid)
            if car is not None and n is None:
                return None  # left the range (or the main lane)
            cars.append(None if n is None else self._car(n))
        assert self.state is not None, "start() first"
        ramp_lead = snap.leader(Lane.RAMP, x_m=self.state.x_m)
        gap = evaluate_gap(
            self.rules,
            x_m=self.state.x_m,
            speed_mps=self.state.speed_mps,
            ramp_leader=None if ramp_lead is None else self._car(ramp_lead),
            leader=cars[0],
            follower=cars[1],
        )
        return gap if gap.feasible else None  # closed: every gap is judged again now

    def gap_options(self, snap: Snapshot) -> list[GapOption]:
        """Every gap of the main lane in sensing range, rolled out from the AV's state."""
        assert self.state is not None, "start() first"

        lead = snap.leader(Lane.RAMP, x_m=self.state.x_m)
        return evaluate_gaps(
            self.rules,
            x_m=self.state.x_m,
            speed_mps=self.state.speed_mps,
            ramp_leader=None if lead is None else self._car(lead),
            main=[self._car(n) for n in snap.neighbours if n.lane == Lane.MAIN],
        )

    def _car(self, n: Neighbour) -> Car:
        """A neighbour for the gap rollouts: a vehicle speeding up is predicted to go on up to the
        lanes' speed limit, what its driver is given (SUMO: the lane's maxSpeed times the driver's
        speedFactor, mean 1); one already faster keeps its speed (Car caps at the larger of the two)."""
        limit = self.sc.road.speed_limit_mps
        return Car(n.vid, n.state.x_m, n.state.speed_mps, n.length_m, max(self._accel.get(n.vid, 0.0), 0.0), limit)

    def _ramp_room_m(self) -> float:
        """The ramp left beyond the point where the AV could stop at the ramp-end cap's
        deceleration: the mandatory decision comes ``decision.mandatory_distance_m`` before the
        cap would start to brake, whatever the AV's speed."""
        assert self.state is not None, "start() first"
        v = self.state.speed_mps
        return self.road.ramp_length_m - self.state.x_m - v * v / (2.0 * self.sc.idm.ramp_end_decel_mps2)

    def _gap_open(self) -> bool:
        """Whether to look for a plan now: a lane change begun now fits the chosen gap
        (the start rule of :func:`controller.planning.decision.evaluate_gaps`), or no gap is
        feasible, or the ramp end is near (the planner alone judges then)."""
        assert self.gap is not None and self.state is not None  # chosen this step
        near_end = self._ramp_room_m() <= self.sc.decision.mandatory_distance_m
        return near_end or not self.gap.feasible or self.gap.ready_s == 0.0

    def _slot_speed(self, snap: Snapshot) -> float:
        """The chosen gap's speed now: its leader's (at most V_des), V_des without one."""
        v_des = self.sc.av.desired_speed_mps
        key = None if self.gap is None else self.gap.key
        lead = next((n for n in snap.neighbours if n.vid == key), None)
        return v_des if lead is None else min(lead.state.speed_mps, v_des)

    def _plan(self, snap: Snapshot, y_target_m: float, x_limit_m: float) -> Plan:
        """The paper's cluster; near the ramp end or when slow, the short one if that fails.

        A plan must stay on the road, and toward the main lane also keep the gap to the main-lane
        vehicles behind the AV predicted by ``planner.prediction`` (:meth:`_admissible`). Under
        ``idm_follower`` those are drivers who react to the AV: when no plan is safe against them
        at constant speed (what a planner sees that is not given the AV's motion), the planner
        is asked again without them and its plan is judged against them as drivers.
        """
        assert self.state is not None, "start() first"
        slow = (
            self.state.speed_mps < self.sc.planner.slow_speed_mps
            or self.road.ramp_length_m - self.state.x_m < self.sc.decision.mandatory_distance_m
        )
        to_main = y_target_m > self.state.y_m
        followers = self._main_followers(snap) if to_main else []
        obstacles = self._merge_obstacles(snap) if to_main else list(snap.neighbours)
        sets = [obstacles]
        if followers and self.sc.planner.prediction == "idm_follower":
            sets.append([n for n in obstacles if n not in followers])
        plan: Plan | None = None
        for planner in (self.planner, self.slow_planner) if slow else (self.planner,):
            for obstacles in sets:
                plan = self._plan_with(planner, snap, y_target_m, x_limit_m, obstacles)
                if plan.ok:
                    plan = self._admissible(plan, followers)
                if plan.ok:
                    return plan
                if not drivable(plan):  # fewer obstacles change no kinematic verdict
                    break
        assert plan is not None  # at least one planner and one obstacle set
        return plan

    def _plan_with(
        self,
        planner: ArrowClusterPlanner,
        snap: Snapshot,
        y_target_m: float,
        x_limit_m: float,
        obstacles: list[Neighbour],
    ) -> Plan:
        p = planner.cfg
        assert self.state is not None, "start() first"
        v, v_slot = self.state.speed_mps, self._slot_speed(snap)
        # eq. 7's v_comfort: the speed of the gap the AV merges into; when no candidate reaches
        # it within the limits, that speed within the band around the AV's own
        banded = min(max(v_slot, v - p.v_end_band_mps), v + p.v_end_band_mps)
        # the short cluster creeps where faster end speeds cannot be driven (near the ramp end)
        creep = creep_speeds(banded, self.sc.planner.slow_creep_mps) if planner is self.slow_planner else ()
        plan: Plan | None = None
        for v_end in (*dict.fromkeys((v_slot, banded)), *creep):
            # a creep is asked only while the faster end speeds are undrivable
            if plan is not None and (plan.ok or (v_end < banded and drivable(plan))):
                break
            request = PlanRequest(
                self.state,
                y_target_m=y_target_m,
                x_limit_m=x_limit_m,
                obstacles=obstacles,
                desired_speed_mps=self.sc.av.desired_speed_mps,
                t_now_s=snap.t_rel_s,
                v_end_mps=v_end,
                clear_y_m=self._clear_y_m(self.state.y_m, y_target_m),
            )
            # only a plan that succeeds is kept (the first one for Figs 2-3)
            plan = self._kinematics.plan(planner, request)
        assert plan is not None  # the loop runs at least once
        return plan

    def _merge_x_limit_m(self) -> float:
        """Where a merge's body must have left the ramp lane: the clear rule holds the front bumper's
        corner line, and the turned body's front corner runs up to half a width ahead of the bumper."""
        return self.road.ramp_length_m - 0.5 * self.sc.vehicle.width_m

    def _clear_y_m(self, y_from_m: float, y_target_m: float) -> float | None:
        """Toward the main lane, the y the body must have reached by the ramp end (its right edge on
        the lane line); ``None`` (no rule) back toward the ramp lane."""
        side = 1.0 if y_target_m >= y_from_m else -1.0
        return self.road.lane_line_y_m + side * 0.5 * self.sc.vehicle.width_m if side > 0 else None

    def _try_plan(self, snap: Snapshot, y_target_m: float) -> bool:
        self.plan_searches += 1
        if self._gap_rule_broken_now(snap):
            return False
        plan = self._plan(snap, y_target_m, self._merge_x_limit_m())
        if not plan.ok:
            return False
        self.plan, self.plan_t0_s = plan, snap.t_rel_s
        self._steps_since_check = 0
        if self.first_plan is None:
            self.first_plan = plan
        return True

    def _merge_obstacles(self, snap: Snapshot) -> list[Neighbour]:
        """The obstacles of a plan toward the main lane: every neighbour but a vehicle standing
        behind the AV in the lane it leaves. The gap rule guards against a vehicle closing in (its
        time gap is the follower's speed); one that stands cannot close in on an AV that only moves
        forward, and the rule would only report the gap its queue left at the start (IDM's s0 is
        approached from either side), which no plan can change: a queued AV 1.96 m behind the head
        of a queue made every plan of the head fail for minutes (docs/traffic.md)."""
        return [n for n in snap.neighbours if not (self._origin_follower(n) and n.state.speed_mps < STANDING_MPS)]

    def _gap_rule_broken_now(self, snap: Snapshot) -> bool:
        """Whether the planner's gap rule is already broken at the plan's start with an obstacle of
        every obstacle set of a merge (:meth:`_merge_obstacles` but the main-lane followers): then every candidate
        of every cluster fails it at its first sample (t = 0, where each starts from the AV's state
        and each obstacle's prediction from its own), so no plan can succeed and none is sought.
        It is an exact pre-check, tested against the planner: a queued AV stands closer than the
        rule's gap behind the vehicle it queues behind (IDM's s0 is approached from either side).

        The rule (:mod:`controller.planning.arrow_cluster`, front bumpers, dx = x_AV - x_o): broken
        where the bodies overlap laterally (|dy| < half the widths + ``planner.lateral_margin_m``) and
        -(L_o + gap + t_g v_AV) < dx < L_AV + gap + t_g v_o; taken here without the speed terms and
        ``GAP_RULE_TOL_M`` inside, a smaller region, so rounding in the planner cannot matter."""
        st = self.state
        assert st is not None, "start() first"
        p, veh, tol = self.sc.planner, self.sc.vehicle, GAP_RULE_TOL_M
        followers = self._main_followers(snap)
        for o in self._merge_obstacles(snap):
            if o in followers:
                continue
            lateral = abs(st.y_m - o.state.y_m) < 0.5 * (veh.width_m + o.width_m) + p.lateral_margin_m - tol
            dx = st.x_m - o.state.x_m
            if lateral and -(o.length_m + p.safety_gap_m) + tol < dx < veh.length_m + p.safety_gap_m - tol:
                return True
        return False

    def _check_plan(self, snap: Snapshot, *, off_plan: str = "") -> None:
        """Keep the plan while its remainder is safe and the AV on it; otherwise replan or abort."""
        assert self.plan is not None
        assert self.plan.trajectory is not None  # stored plans are ok, so they have one
        if not off_plan and self._remainder_safe(snap, self.plan.trajectory, snap.t_rel_s - self.plan_t0_s):
            return
        t = snap.t_rel_s
        if self._try_plan(snap, self.road.main_lane_y_m):
            self.log(t, "replan", off_plan + self._plan_detail())
            return
        back = self._back_plan(snap)
        if not back.ok and not self._within_ramp_lane():
            self.phase = Phase.COMMIT  # half in the main lane: stopping there or turning back is worse
            self.log(
                t, "commit", f"{off_plan}no safe plan, body in the main lane: keep the path, brake for what is ahead"
            )
            return
        if not back.ok and self._keeping_strands(creeping_only=True):
            # lane keeping would stand the AV for good (and every vehicle queued behind it); the
            # committed path still holds its lane for a follower it would cut in front of
            self.phase = Phase.COMMIT
            self.log(t, "commit", f"{off_plan}no safe plan, lane keeping would stop where no merge fits: keep the path")
            return
        self.phase = Phase.ABORT
        self.plan = back if back.ok else None
        self.plan_t0_s = t
        self.log(t, "abort", off_plan + ("back to the ramp lane" if back.ok else "no safe way back: lane keeping"))

    def _remainder_safe(self, snap: Snapshot, tr: QuinticTrajectory, elapsed: float) -> bool:
        """The rest of the lane change against the traffic: the main-lane vehicles behind the AV
        with ``planner.prediction`` (drivers who react to it under ``idm_follower``), the others
        with the planner's own check."""
        assert self.state is not None, "start() first"
        behind = self._main_followers(snap)
        others = [n for n in snap.neighbours if n not in behind]
        if not self.planner.is_safe(tr, t_from_s=elapsed, obstacles=others):
            # a follower closing in on the lane the AV is leaving: braking or turning back would
            # only bring the two closer, so such a conflict alone keeps the plan (docs/safety.md)
            ahead_of_it = [n for n in others if not self._origin_follower(n)]
            if len(ahead_of_it) == len(others) or not self.planner.is_safe(tr, t_from_s=elapsed, obstacles=ahead_of_it):
                return False
        return self._followers_keep_gap(tr, elapsed, behind)

    def _main_followers(self, snap: Snapshot) -> list[Neighbour]:
        """The main-lane vehicles wholly behind the AV (their front behind its rear): those the
        follower prediction applies to; a vehicle alongside is the planner's to judge."""
        st = self.state
        assert st is not None, "start() first"
        rear = st.x_m - self.sc.vehicle.length_m * math.cos(st.heading_rad)
        return [n for n in snap.neighbours if n.lane == Lane.MAIN and n.state.x_m <= rear]

    def _settle_s(self, followers: list[Neighbour], v_end_mps: float) -> float:
        """How long after a lane change the followers are checked: until each has had time to
        react and brake to the AV's end speed, plus the planner's own post horizon (not a fixed
        constant-speed horizon)."""
        f = self.sc.planner.follower
        closing = max(0.0, max(n.state.speed_mps for n in followers) - v_end_mps)
        return self.sc.planner.post_horizon_s + f.reaction_s + closing / f.max_decel_mps2

    def _follower_conflicts(
        self,
        t: np.ndarray,
        x: np.ndarray,
        y: np.ndarray,
        v: np.ndarray,
        followers: list[Neighbour],
        driver: FollowerConfig | None = None,
    ) -> np.ndarray:
        """Per column of the AV's motion (x, y, v of shape (times, columns), ``t`` seconds from
        now): does it break the planner's gap rule with a follower predicted by
        ``planner.prediction`` (as a driver reacting to that motion under ``idm_follower``;
        ``driver``: another driver than ``planner.follower``)?"""
        p, veh = self.sc.planner, self.sc.vehicle
        ego = EgoMotion(x_m=x, y_m=y, speed_mps=v, length_m=veh.length_m)
        conflict = np.zeros(np.shape(x)[1], dtype=bool)
        # a block of times at a time: once every column has a conflict, the rest of the prediction
        # cannot change the answer and is not integrated (most searches that fail, fail early on)
        blocks = predict_blocks(followers, t, model=p.prediction, ego=ego, follower=driver or p.follower)
        for rows, pred in blocks:
            xs, ys, vs = x[rows], y[rows], v[rows]
            width, length = pred.width_m[:, None, None], pred.length_m[:, None, None]
            overlap = np.abs(ys - pred.y_m) < 0.5 * (veh.width_m + width) + p.lateral_margin_m
            av_ahead = xs >= pred.x_m
            gap = np.where(av_ahead, xs - veh.length_m - pred.x_m, pred.x_m - length - xs)
            need = p.safety_gap_m + p.safety_time_gap_s * np.where(av_ahead, pred.speed_mps, vs)
            conflict |= (overlap & (gap < need)).any(axis=(0, 1))
            if conflict.all():
                break
        return conflict

    def _followers_keep_gap(self, tr: QuinticTrajectory, elapsed: float, followers: list[Neighbour]) -> bool:
        """The rest of ``tr`` after ``elapsed`` against the predicted ``followers`` (:meth:`_settle_s`)."""
        if not followers:
            return True
        T = tr.t_end_s
        # at the simulation's step: what the followers do in between is in the prediction's integration
        tail = np.arange(0.0, self._settle_s(followers, tr.v_end_mps) + self.dt, self.dt)
        t = np.concatenate([np.arange(elapsed, T, self.dt), max(T, elapsed) + tail])
        x, y, v = tr.motion(t)
        return not bool(self._follower_conflicts(t - elapsed, x[:, None], y[:, None], v[:, None], followers)[0])

    def _admissible(self, plan: Plan, followers: list[Neighbour]) -> Plan:
        """The cheapest feasible candidate of ``plan`` (by U_total) that stays on the road and
        keeps the gap to ``followers`` predicted as drivers; ``plan`` not ok when none does.

        On the road: the path never leaves the lanes that exist where it is by more than the spare
        width of a lane, (lane width - vehicle width) / 2: both lanes along the ramp, the main lane
        alone past the ramp end (a quintic from a turned, curving state can overshoot the target
        lane's centre; the planner does not check that)."""
        c, tr = plan.candidates, plan.trajectory
        assert tr is not None  # called with an ok plan
        idx = np.flatnonzero(c.feasible)
        idx = idx[np.argsort(c.U_total[idx], kind="stable")]
        settle = self._settle_s(followers, tr.v_end_mps) if followers else 0.0
        t = np.arange(0.0, float(c.t_end_s[idx].max()) + settle + self.dt, self.dt)
        T, x_end = c.t_end_s[idx], c.x_end_m[idx]
        a, b = c.yx_coeffs[c.m[idx]], c.xt_coeffs[idx]
        tc = np.minimum(t[:, None], T)
        xr = quintic.evaluate(b, tc)
        v = quintic.evaluate(b, tc, 1) * np.sqrt(1.0 + quintic.evaluate(a, xr, 1) ** 2)
        y = quintic.evaluate(a, np.minimum(xr, x_end))
        # each lane's spare width from the net (the outer edge of the lower and the upper lane)
        low, high = sorted((self.road.main, self.road.ramp), key=lambda lane: lane.centre_y_m)
        main, width = self.road.main, self.sc.vehicle.width_m
        spare = 0.5 * (main.width_m - width)
        past_end = c.x0_m + xr > self.road.ramp_length_m
        lo = np.where(past_end, main.centre_y_m - spare, low.centre_y_m - 0.5 * (low.width_m - width))
        hi = np.where(past_end, main.centre_y_m + spare, high.centre_y_m + 0.5 * (high.width_m - width))
        ok = np.asarray(((y >= lo) & (y <= hi)).all(axis=0))
        if followers and ok.any():
            after = t[:, None] > T
            xr = np.where(after, x_end + tr.v_end_mps * (t[:, None] - T), xr)
            v = np.where(after, tr.v_end_mps, v)
            on_road = np.flatnonzero(ok)  # each column's check is its own: only those still in question
            ok[on_road] = ~self._follower_conflicts(t, c.x0_m + xr[:, on_road], y[:, on_road], v[:, on_road], followers)
        first = np.flatnonzero(ok)
        if not first.size:
            return dataclasses.replace(plan, ok=False, chosen=None, trajectory=None)
        k = int(idx[first[0]])
        if k == plan.chosen:
            return plan
        chosen = dataclasses.replace(
            tr, a=c.yx_coeffs[c.m[k]], b=c.xt_coeffs[k], x_end_m=float(c.x_end_m[k]), t_end_s=float(c.t_end_s[k])
        )
        return dataclasses.replace(plan, chosen=k, trajectory=chosen)

    def _back_plan(self, snap: Snapshot) -> Plan:
        """A way back to the ramp-lane centre. Back there the AV must still be able to stop
        before the ramp end, so it has to end short of the stop point by the braking
        distance at its speed."""
        assert self.state is not None, "start() first"
        idm = self.sc.idm
        v = self.state.speed_mps
        x_back = self.road.ramp_length_m - idm.ramp_end_stop_margin_m - v * v / (2.0 * idm.ramp_end_decel_mps2)
        return self._plan(snap, self.road.ramp_lane_y_m, x_back)

    def _keeping_strands(self, *, creeping_only: bool = False) -> bool:
        """Whether lane keeping from here would stop the AV where no merge from a stop can be driven.

        Lane keeping stops at the ramp-end stop point (``idm.ramp_end_stop_margin_m`` before the
        ramp end), or, past what braking allows, as early as the vehicle's braking limit allows;
        from there the short cluster's slowest end speed (:func:`creep_speeds`) must still have a
        drivable candidate (the planner's kinematic checks, no traffic)."""
        st, road = self.state, self.road
        assert st is not None, "start() first"
        v, x_stop = self._braking_stop()
        if x_stop <= road.ramp_length_m - self.sc.idm.ramp_end_stop_margin_m:
            return False
        # an abort from within the ramp lane is turned into a commit only for a creeping AV: it stops
        # within a few metres, so its committed path takes it little toward the main lane; a faster
        # one keeps searching while lane keeping slows it (committed at 22 m/s and braking on a path
        # into the main lane, an AV cut in front of a vehicle there: flow_x2)
        if creeping_only and v > self.sc.planner.slow_v_end_band_mps:
            return False
        p = self.sc.planner
        slowest = (p.slow_v_end_band_mps, *creep_speeds(p.slow_v_end_band_mps, p.slow_creep_mps))[-1]
        request = PlanRequest(  # as _try_plan's and _plan_with's
            VehicleState(x_m=x_stop, y_m=st.y_m, heading_rad=0.0, speed_mps=0.0),
            y_target_m=road.main_lane_y_m,
            x_limit_m=self._merge_x_limit_m(),
            obstacles=[],
            desired_speed_mps=self.sc.av.desired_speed_mps,
            v_end_mps=slowest,
            clear_y_m=self._clear_y_m(st.y_m, road.main_lane_y_m),
        )
        return not drivable(self._stop_verdicts.plan(self.slow_planner, request))  # holding: the same stop

    def _check_back(self, snap: Snapshot) -> None:
        """The way back is checked like a plan: when it became unsafe, a new one or lane keeping."""
        assert self.plan is not None and self.plan.trajectory is not None  # called with an ok way back
        if self.planner.is_safe(
            self.plan.trajectory, t_from_s=snap.t_rel_s - self.plan_t0_s, obstacles=snap.neighbours
        ):
            return
        back = self._back_plan(snap)
        self.plan, self.plan_t0_s = (back if back.ok else None), snap.t_rel_s
        self.log(snap.t_rel_s, "replan_back", "new way back" if back.ok else "way back unsafe: lane keeping")

    def _origin_follower(self, n: Neighbour) -> bool:
        """A ramp-lane vehicle entirely behind the AV's body (the lane the AV is leaving)."""
        st = self.state
        assert st is not None, "start() first"
        return n.lane == Lane.RAMP and n.state.x_m <= st.x_m - self.sc.vehicle.length_m * math.cos(st.heading_rad)

    def _within_ramp_lane(self) -> bool:
        """The AV's body (its rotated extent) is still entirely on the ramp lane's side of the line."""
        road, veh = self.road, self.sc.vehicle
        line = road.lane_line_y_m
        assert self.state is not None, "start() first"
        _, cy, _, half_y = footprint(self.state, length_m=veh.length_m, width_m=veh.width_m)
        return (cy + half_y <= line) if road.ramp_lane_y_m < line else (cy - half_y >= line)

    def _band_leader(self, snap: Snapshot, *, to_y_m: float) -> Neighbour | None:
        """Nearest vehicle ahead in the lateral band the AV's body sweeps from where it is to
        ``to_y_m`` (either lane: between lanes a ramp-lane leader is as real as a main-lane one)."""
        veh, margin = self.sc.vehicle, self.sc.planner.lateral_margin_m
        assert self.state is not None, "start() first"
        _, cy, _, half_y = footprint(self.state, length_m=veh.length_m, width_m=veh.width_m)
        lo, hi = min(cy, to_y_m) - half_y - margin, max(cy, to_y_m) + half_y + margin

        def in_band(n: Neighbour) -> bool:
            _, ny, _, n_half = footprint(n.state, length_m=n.length_m, width_m=n.width_m)
            return ny + n_half > lo and ny - n_half < hi

        ahead = [n for n in snap.neighbours if n.state.x_m > self.state.x_m and in_band(n)]
        return min(ahead, key=lambda n: n.state.x_m, default=None)

    def _main_step(self, snap: Snapshot) -> VehicleState:
        """Merged: the ramp's speed law toward the main-lane leader (toward V_des, closing to the
        planner's gap rule plus ``decision.gap_margin_m``), and IDM's braking (its interaction
        term, with the planner's gap rule as its s0 and T) when the leader comes closer."""
        st = self.state
        assert st is not None, "start() first"
        lead = snap.leader(Lane.MAIN, x_m=st.x_m)
        car = None if lead is None else Car(lead.vid, lead.state.x_m, lead.state.speed_mps, lead.length_m)
        a = adapt_accel(self.rules, x_m=st.x_m, speed_mps=st.speed_mps, t_s=0.0, leader=car, on_ramp=False)
        if lead is not None:
            idm, p = self.sc.idm, self.sc.planner
            a = min(
                a,
                idm_interaction_accel(
                    accel_mps2=idm.max_accel_mps2,
                    comfort_decel_mps2=idm.comfort_decel_mps2,
                    min_gap_m=p.safety_gap_m,
                    time_headway_s=p.safety_time_gap_s,
                    speed_mps=st.speed_mps,
                    gap_m=lead.state.x_m - lead.length_m - st.x_m,
                    leader_speed_mps=lead.state.speed_mps,
                ),
            )
        x, v, a_eff = self.advance(st, accel_mps2=a)
        return VehicleState(x_m=x, y_m=self.road.main_lane_y_m, heading_rad=0.0, speed_mps=v, accel_mps2=a_eff)

    def _brake_along(
        self,
        leader: Neighbour | None,
        *,
        stop_at_x_m: float | None = None,
        accel_mps2: float = math.inf,
        path_speed: bool = False,
    ) -> tuple[float, float]:
        """One IDM step (x, longitudinal speed) behind ``leader``, up to the hard-braking limit,
        and at most ``accel_mps2``. ``path_speed``: the step acts on the speed along the path
        (whose change the braking limit bounds) rather than on its x component."""
        st = self.state
        assert st is not None, "start() first"
        v0 = st.speed_mps if path_speed else st.speed_mps * math.cos(st.heading_rad)
        along = VehicleState(x_m=st.x_m, y_m=st.y_m, heading_rad=0.0, speed_mps=v0)
        a = min(self._idm_behind(along, leader, self.sc.av.desired_speed_mps), accel_mps2)
        x, v_x, _ = self.advance(along, accel_mps2=a, stop_at_x_m=stop_at_x_m)
        return x, v_x

    def _keep_lane_step(self, snap: Snapshot) -> VehicleState:
        """No safe way back, body within the ramp lane: toward the chosen gap like on the ramp,
        braking for what is ahead in either lane (stopping before the ramp end), and the heading
        straightened as fast as the steering angle, its rate and the lateral acceleration limits
        allow (holding y at once would be a kink in the driven path)."""
        st = self.state
        assert st is not None and self.gap is not None, "start() first; the gap is chosen in this phase"
        veh = self.vehicle  # the limits the road's curve leaves
        _, v = self._brake_along(
            self._band_leader(snap, to_y_m=st.y_m),
            stop_at_x_m=self.road.ramp_length_m,
            accel_mps2=self.gap.accel_mps2,
            path_speed=True,  # the AV drives on along its (straightening) path at this speed
        )
        travel = 0.5 * (st.speed_mps + v) * self.dt
        rate, L = self.sc.tracking.max_steer_rate_radps, veh.wheelbase_m
        held = st.steer_rad if math.isfinite(st.steer_rad) else 0.0
        kappa = 0.0
        if travel > 1e-9:
            k_max = min(math.tan(veh.max_steer_rad) / L, veh.max_lat_accel_mps2 / max(v, st.speed_mps) ** 2)
            # the heading the steering still turns while it unwinds to straight at its rate limit
            # (curvature falling linearly over the distance driven meanwhile): aiming past it, the
            # heading and the steering come to zero together instead of the heading overshooting
            unwind = 0.5 * math.tan(held) / L * st.speed_mps * abs(held) / rate
            kappa = min(max(-(st.heading_rad + unwind) / travel, -k_max), k_max)
        # eq. 1's steering within the actuator's rate (tracking.max_steer_rate_radps): what is driven keeps it
        steer = float(bicycle.steer_from_curvature(kappa, wheelbase_m=L))
        steer = bicycle.rate_limited_steer(steer, held_rad=held, max_rate_radps=rate, dt_s=self.dt)
        moved = bicycle.step(st, speed_mps=travel / self.dt, steer_rad=steer, dt_s=self.dt, wheelbase_m=L)
        return dataclasses.replace(moved, speed_mps=v, accel_mps2=(v - st.speed_mps) / self.dt)

    def _commit_step(self, snap: Snapshot) -> VehicleState:
        """Along the plan's path y(x), braking for the nearest vehicle in the band it sweeps.

        While the AV's centre is still on the ramp side of the lane line, a main-lane follower
        that going on along the path would cut in front of (:meth:`_follower_conflicts`, the
        AV at its speed along the path) makes it hold its lane instead (lane keeping, as after
        an abort): the follower passes beside a body that is at most partly over the line."""
        assert self.state is not None and self.plan is not None, "commit follows a lane-change plan"
        tr = self.plan.trajectory
        assert tr is not None  # stored plans are ok, so they have one
        hold = self._can_stop_on_the_ramp() and self._commit_cuts_in(snap, tr)
        # holding on the path is for an AV that lane keeping would strand, unless the path would stop
        # it too far over the line for the follower to pass beside while lane keeping would not
        too_far = not self._leaves_room(snap, self._path_stop(tr)) and self._leaves_room(snap, self.state)
        if hold and (too_far or not self._keeping_strands()):
            self.phase, self.plan = Phase.ABORT, None
            self.log(snap.t_rel_s, "abort", "committed path would cut in front of a follower: lane keeping")
            return self._keep_lane_step(snap)
        if hold != self._holding:
            # lane keeping would stand the AV where no merge fits: it brakes on the committed path
            # instead, from where the same path (its curvature independent of speed) drives on later
            self._holding = hold
            self.log(snap.t_rel_s, "hold" if hold else "resume", "on the committed path, for a follower")
        stop = -self.sc.vehicle.max_decel_mps2 if hold else self._steer_rate_accel(tr)
        x, v_x = self._brake_along(self._band_leader(snap, to_y_m=self.road.main_lane_y_m), accel_mps2=stop)
        xr = min(x - tr.x0_m, tr.x_end_m)
        y, slope, bend = (float(quintic.evaluate(tr.a, xr, order=r)) for r in (0, 1, 2))
        if x - tr.x0_m >= tr.x_end_m:
            self.phase, slope, bend, self._holding = Phase.MAIN, 0.0, 0.0, False
            self.unsat.reset()
            self.log(snap.t_rel_s + self.dt, "merge", f"x={x:.2f} (committed)")
        # the IDM step braked the x component; the path speed, whose heading changes within the
        # step, is held to the vehicle's limits as well (what is driven keeps them)
        veh, v0 = self.sc.vehicle, self.state.speed_mps
        speed = min(
            max(v_x * math.sqrt(1.0 + slope * slope), v0 - veh.max_decel_mps2 * self.dt),
            v0 + veh.max_accel_mps2 * self.dt,
        )
        kappa = bend / (1.0 + slope * slope) ** 1.5  # the path's curvature: the steering it takes (eq. 1)
        return VehicleState(
            x_m=x,
            y_m=y,
            heading_rad=math.atan(slope),
            speed_mps=speed,
            accel_mps2=(speed - self.state.speed_mps) / self.dt,
            steer_rad=float(bicycle.steer_from_curvature(kappa, wheelbase_m=veh.wheelbase_m)),
        )

    def _steer_rate_accel(self, tr: QuinticTrajectory) -> float:
        """The most x acceleration along the committed path that leaves room to slow, at the IDM's
        comfortable deceleration, to the x speed each point ahead can be driven at within the
        steering rate: x' <= tracking.max_steer_rate_radps / |d(steer)/dx| (the plan's own speeds
        kept it; the commit drives the path at the traffic's speed)."""
        st = self.state
        assert st is not None, "start() first"
        x_now = min(max(st.x_m - tr.x0_m, 0.0), tr.x_end_m)
        xr = np.linspace(x_now, tr.x_end_m, 64)
        slope, bend, twist = (quintic.evaluate(tr.a, xr, order=r) for r in (1, 2, 3))
        per_m = bicycle.steer_rate_along_path(  # at x' = 1 m/s: d(steer)/dx
            x_dot_mps=1.0,
            slope=slope,
            slope_dx_per_m=bend,
            slope_dx2_per_m2=twist,
            wheelbase_m=self.sc.vehicle.wheelbase_m,
        )
        v_cap = self.sc.tracking.max_steer_rate_radps / np.maximum(np.abs(per_m), 1e-9)
        v0 = st.speed_mps * math.cos(st.heading_rad)
        # the speed at the step's end, which is at least a step's travel on
        room = np.maximum(xr - x_now - v0 * self.dt, 0.0)
        v_x = float(np.min(np.sqrt(v_cap**2 + 2.0 * self.sc.idm.comfort_decel_mps2 * room)))
        return (min(v_x, 1e6) - v0) / self.dt

    def _path_stop(self, tr: QuinticTrajectory) -> VehicleState:
        """Where braking at the vehicle's limit along the committed path stops the AV."""
        xr = min(max(self._braking_stop()[1] - tr.x0_m, 0.0), tr.x_end_m)
        y, slope = (float(quintic.evaluate(tr.a, xr, order=r)) for r in (0, 1))
        return VehicleState(x_m=tr.x0_m + xr, y_m=y, heading_rad=math.atan(slope), speed_mps=0.0)

    def _leaves_room(self, snap: Snapshot, at: VehicleState) -> bool:
        """Whether the AV's body at ``at`` (road-aligned box) is over the lane line by no more than
        the main lane's spare width beside its widest follower, less ``planner.lateral_margin_m``:
        SUMO places a vehicle in a lane by its centre, so a follower there does not brake for a body
        over the line whose centre is not, and passes beside it (a fv_brake run: 0.81 m over, touched)."""
        road, veh = self.road, self.sc.vehicle
        _, cy, _, half_y = footprint(at, length_m=veh.length_m, width_m=veh.width_m)
        line = road.lane_line_y_m
        over = cy + half_y - line if road.main_lane_y_m > line else line - (cy - half_y)
        widest = max((n.width_m for n in self._main_followers(snap)), default=0.0)
        return over <= 0.5 * (road.main.width_m - widest) - self.sc.planner.lateral_margin_m

    def _can_stop_on_the_ramp(self) -> bool:
        """Whether braking at the vehicle's limit stops the AV before the ramp lane ends: holding the
        lane instead of committing is only a way out then (else it stops across the lane line past
        the ramp end, a standing obstacle half in the main lane: a flow_x2 run)."""
        return self._braking_stop()[1] <= self.road.ramp_length_m

    def _braking_stop(self) -> tuple[float, float]:
        """The AV's speed along the road (m/s) and where braking at the vehicle's limit stops it (x, m)."""
        st = self.state
        assert st is not None, "start() first"
        v = max(st.speed_mps * math.cos(st.heading_rad), 0.0)
        return v, st.x_m + v * v / (2.0 * self.sc.vehicle.max_decel_mps2)

    def _commit_cuts_in(self, snap: Snapshot, tr: QuinticTrajectory) -> bool:
        """Whether going on along the committed path would break the gap rule with a follower
        that reacts within a step and brakes at its normal limit (only while the AV's centre is
        on the ramp side of the lane line)."""
        st, road = self.state, self.road
        assert st is not None, "start() first"
        line = road.lane_line_y_m
        _, cy = body_centre(st, length_m=self.sc.vehicle.length_m)
        followers = self._main_followers(snap)
        if not followers or (cy - line) * (road.main_lane_y_m - line) > 0.0:
            return False
        v = max(st.speed_mps * math.cos(st.heading_rad), 0.0)
        t = np.arange(0.0, self._settle_s(followers, v) + self.dt, self.dt)
        x = st.x_m + v * t
        y = quintic.evaluate(tr.a, np.clip(x - tr.x0_m, 0.0, tr.x_end_m))
        # committed is a degraded mode already: only a conflict even with a follower that reacts
        # within a step and brakes as hard as it normally may (not the planning margins) holds it
        f = self.sc.planner.follower
        driver = dataclasses.replace(f, reaction_s=self.dt, max_decel_mps2=f.emergency_decel_mps2)
        motion = (x[:, None], y[:, None], np.full((t.size, 1), v))
        return bool(self._follower_conflicts(t, *motion, followers, driver)[0])

    def _plan_detail(self) -> str:
        assert self.plan is not None  # called after _try_plan stored an ok plan
        tr = self.plan.trajectory
        assert tr is not None
        return f"x_e={tr.x_end_m:.2f} T={tr.t_end_s:.2f} U_total={self.plan.losses['U_total']:.4f}"

    # -- records ----------------------------------------------------------------------
    def telemetry(self) -> dict[str, Any]:
        return {
            "c_av_s": self.unsat.c_av_s,
            "c_vir_s": self.unsat.c_vir_s,
            "v_vir_mps": math.nan if self.twin is None else self.twin.speed_mps,
            "gap_leader": "" if self.gap is None else self.gap.key,
        }

    def artifacts(self) -> dict[str, Any]:
        """The first plan's candidate table (Figs 2-3) and its sampled candidate paths."""
        if self.first_plan is None:
            return {}
        plan = self.first_plan
        table = candidates_frame(plan.candidates)
        table["chosen"] = table.index == plan.chosen
        return {"candidates": table, "candidate_paths": candidate_paths_frame(plan, num_points=40)}
