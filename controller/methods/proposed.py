"""The paper's method: unsatisfaction decision (eqs 2-4) + arrow-cluster plan (eqs 5-11).

Phases:
- ``ramp``: IDM behind the ramp-lane leader (speed capped to stop before the ramp
  end), C_AV and C_vir accumulate; once the rule fires, a plan is sought every step
  and, until one is safe, the AV falls in behind a main-lane vehicle that blocks it.
- ``lane_change``: the chosen quintic is tracked exactly (moveToXY). Every
  ``planner.replan_period_s`` the rest of the plan is checked against fresh
  predictions; when it became unsafe a new plan is made from the current state,
  and when none is safe the manoeuvre is aborted.
- ``abort``: a quintic back to the ramp-lane centre (or lane keeping when none is
  safe and the body is still within the ramp lane); a main-lane plan is tried every
  step and taken as soon as one is safe.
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

from controller.config import Scenario
from controller.domain.footprint import footprint
from controller.domain.road import RoadGeometry
from controller.domain.state import Command, Lane, Neighbour, Phase, Snapshot, VehicleState
from controller.methods.base import Method
from controller.methods.plan_tables import candidate_paths_frame, candidates_frame
from controller.planning import quintic
from controller.planning.arrow_cluster import ArrowClusterPlanner
from controller.planning.decision import Unsatisfaction
from controller.planning.plan import Plan


class ProposedMethod(Method):
    name = "proposed"
    label = "Proposed"
    color = "#d62728"

    def __init__(self, sc: Scenario, road: RoadGeometry) -> None:
        super().__init__(sc, road)
        self.planner = ArrowClusterPlanner(sc.planner, sc.vehicle)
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
        self.slow_planner = ArrowClusterPlanner(slow, sc.vehicle)
        self.unsat = Unsatisfaction(sc.decision, desired_speed_mps=sc.av.desired_speed_mps, step_s=self.dt)
        self.state: VehicleState | None = None
        self.plan: Plan | None = None
        self.plan_t0_s = 0.0
        self.first_plan: Plan | None = None  # its candidates are stored for Figs 2-3
        self._steps_since_check = 0
        self._replan_every = max(1, round(sc.planner.replan_period_s / self.dt))

    def start(self, av: VehicleState) -> None:
        self.state = av

    # -- phases ---------------------------------------------------------------------
    def act(self, snap: Snapshot) -> Command:
        assert self.state is not None, "start() first"
        t = snap.t_rel_s
        if self.phase in (Phase.RAMP, Phase.ABORT):
            self.unsat.update(self.state.speed_mps, self.virtual_main_speed(snap))
            if self.decision_time_s is None and self.unsat.should_change(
                distance_to_ramp_end_m=self.road.ramp_length_m - self.state.x_m
            ):
                self.decision_time_s = t
                self.log(t, "decision", f"C_AV={self.unsat.c_av_s:.4f} C_vir={self.unsat.c_vir_s:.4f}")
            if self.decision_time_s is not None and self._try_plan(snap, self.road.main_lane_y_m):
                self.phase = Phase.LANE_CHANGE
                self.log(t, "plan", self._plan_detail())
            elif self.phase == Phase.ABORT and self.plan is not None:
                self._check_back(snap)
        elif self.phase == Phase.LANE_CHANGE:
            self._steps_since_check += 1
            if self._steps_since_check >= self._replan_every:
                self._steps_since_check = 0
                self._check_plan(snap)
        elif self.phase == Phase.COMMIT and self._try_plan(snap, self.road.main_lane_y_m):
            self.phase = Phase.LANE_CHANGE
            self.log(t, "plan", self._plan_detail())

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
            nxt = self.follow(
                snap,
                self.state,
                lane=Lane.MAIN,
                y_m=self.road.main_lane_y_m,
                desired_speed_mps=self.sc.av.desired_speed_mps,
            )
        else:  # ramp
            gap_leader = self._gap_leader(snap) if self.decision_time_s is not None else None
            nxt = self.follow(
                snap,
                self.state,
                lane=Lane.RAMP,
                y_m=self.road.ramp_lane_y_m,
                desired_speed_mps=self.sc.av.desired_speed_mps,
                stop_at_x_m=self.road.ramp_length_m,
                gap_leader=gap_leader,
            )
        self.state = nxt
        phase = Phase.STOP if self.phase == Phase.RAMP and nxt.speed_mps < 0.1 else self.phase
        return Command(nxt.x_m, nxt.y_m, nxt.heading_rad, nxt.speed_mps, nxt.accel_mps2, phase)

    def _gap_leader(self, snap: Snapshot) -> Neighbour | None:
        """After the decision, while no plan is safe: the main-lane vehicle alongside or
        just ahead that blocks the merge, so the AV falls in behind it (gap alignment;
        the paper does not say how the AV waits for a gap)."""
        assert self.state is not None, "start() first"
        x, v, length = self.state.x_m, self.state.speed_mps, self.sc.vehicle.length_m
        p = self.sc.planner
        reach = length + p.safety_gap_m + p.safety_time_gap_s * v

        def blocks(n: Neighbour) -> bool:
            dx = n.state.x_m - x
            # alongside or just ahead, or behind but faster and about to come alongside
            return n.lane == Lane.MAIN and (
                -0.5 * length < dx < reach or (-reach < dx <= -0.5 * length and n.state.speed_mps > v)
            )

        return min((n for n in snap.neighbours if blocks(n)), key=lambda n: n.state.x_m, default=None)

    def _plan(self, snap: Snapshot, y_target_m: float, x_limit_m: float) -> Plan:
        """The paper's cluster; near the ramp end or when slow, the short one if that fails."""
        plan = self._plan_with(self.planner, snap, y_target_m, x_limit_m)
        assert self.state is not None, "start() first"
        slow = (
            self.state.speed_mps < self.sc.planner.slow_speed_mps
            or self.road.ramp_length_m - self.state.x_m < self.sc.decision.mandatory_distance_m
        )
        if plan.ok or not slow:
            return plan
        return self._plan_with(self.slow_planner, snap, y_target_m, x_limit_m)

    def _plan_with(self, planner: ArrowClusterPlanner, snap: Snapshot, y_target_m: float, x_limit_m: float) -> Plan:
        p, road = planner.cfg, self.road
        assert self.state is not None, "start() first"
        v = self.state.speed_mps
        v_end = min(max(p.v_comfort_mps, v - p.v_end_band_mps), v + p.v_end_band_mps)
        # the ramp lane ends at x_limit: by then the body must have left it (right edge on the line)
        line = road.lane_line_y_m
        side = 1.0 if y_target_m >= self.state.y_m else -1.0
        clear = line + side * 0.5 * self.sc.vehicle.width_m
        return planner.plan(
            self.state,
            y_target_m=y_target_m,
            x_limit_m=x_limit_m,
            obstacles=snap.neighbours,
            desired_speed_mps=self.sc.av.desired_speed_mps,
            t_now_s=snap.t_rel_s,
            v_end_mps=v_end,
            clear_y_m=clear if side > 0 else None,
            score_undrivable=False,  # only a plan that succeeds is kept (the first one for Figs 2-3)
        )

    def _try_plan(self, snap: Snapshot, y_target_m: float) -> bool:
        # the clear rule holds the front bumper's corner line; the turned body's front corner
        # runs up to half a width ahead of the bumper, so the line is crossed that much earlier
        plan = self._plan(snap, y_target_m, self.road.ramp_length_m - 0.5 * self.sc.vehicle.width_m)
        if not plan.ok:
            return False
        self.plan, self.plan_t0_s = plan, snap.t_rel_s
        self._steps_since_check = 0
        if self.first_plan is None:
            self.first_plan = plan
        return True

    def _check_plan(self, snap: Snapshot) -> None:
        """Keep the plan while its remainder is safe; otherwise replan or abort."""
        assert self.plan is not None
        assert self.plan.trajectory is not None  # stored plans are ok, so they have one
        elapsed = snap.t_rel_s - self.plan_t0_s
        if self.planner.is_safe(self.plan.trajectory, t_from_s=elapsed, obstacles=snap.neighbours):
            return
        # a follower closing in on the lane the AV is leaving: braking or turning back would
        # only bring the two closer, so such a conflict alone keeps the plan (docs/safety.md)
        ahead_of_it = [n for n in snap.neighbours if not self._origin_follower(n)]
        if len(ahead_of_it) < len(snap.neighbours) and self.planner.is_safe(
            self.plan.trajectory, t_from_s=elapsed, obstacles=ahead_of_it
        ):
            return
        t = snap.t_rel_s
        if self._try_plan(snap, self.road.main_lane_y_m):
            self.log(t, "replan", self._plan_detail())
            return
        back = self._back_plan(snap)
        if not back.ok and not self._within_ramp_lane():
            self.phase = Phase.COMMIT  # half in the main lane: stopping there or turning back is worse
            self.log(t, "commit", "no safe plan, body in the main lane: keep the path, brake for what is ahead")
            return
        self.phase = Phase.ABORT
        self.plan = back if back.ok else None
        self.plan_t0_s = t
        self.log(t, "abort", "back to the ramp lane" if back.ok else "no safe way back: lane keeping")

    def _back_plan(self, snap: Snapshot) -> Plan:
        """A way back to the ramp-lane centre. Back there the AV must still be able to stop
        before the ramp end, so it has to end short of the stop point by the braking
        distance at its speed."""
        assert self.state is not None, "start() first"
        idm = self.sc.idm
        v = self.state.speed_mps
        x_back = self.road.ramp_length_m - idm.ramp_end_stop_margin_m - v * v / (2.0 * idm.ramp_end_decel_mps2)
        return self._plan(snap, self.road.ramp_lane_y_m, x_back)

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

    def _brake_along(self, leader: Neighbour | None, *, stop_at_x_m: float | None = None) -> tuple[float, float]:
        """One IDM step (x, longitudinal speed) behind ``leader``, up to the hard-braking limit."""
        st = self.state
        assert st is not None, "start() first"
        along = VehicleState(x_m=st.x_m, y_m=st.y_m, heading_rad=0.0, speed_mps=st.speed_mps * math.cos(st.heading_rad))
        a = self._idm_behind(along, leader, self.sc.av.desired_speed_mps)
        x, v_x, _ = self.advance(along, accel_mps2=a, stop_at_x_m=stop_at_x_m)
        return x, v_x

    def _keep_lane_step(self, snap: Snapshot) -> VehicleState:
        """No safe way back, body within the ramp lane: hold y, brake for what is ahead, stop
        before the ramp end."""
        assert self.state is not None, "start() first"
        x, v = self._brake_along(self._band_leader(snap, to_y_m=self.state.y_m), stop_at_x_m=self.road.ramp_length_m)
        return VehicleState(
            x_m=x, y_m=self.state.y_m, heading_rad=0.0, speed_mps=v, accel_mps2=(v - self.state.speed_mps) / self.dt
        )

    def _commit_step(self, snap: Snapshot) -> VehicleState:
        """Along the plan's path y(x), braking for the nearest vehicle in the band it sweeps."""
        assert self.state is not None and self.plan is not None, "commit follows a lane-change plan"
        tr = self.plan.trajectory
        assert tr is not None  # stored plans are ok, so they have one
        x, v_x = self._brake_along(self._band_leader(snap, to_y_m=self.road.main_lane_y_m))
        xr = min(x - tr.x0_m, tr.x_end_m)
        y, slope = (float(quintic.evaluate(tr.a, xr, order=r)) for r in (0, 1))
        if x - tr.x0_m >= tr.x_end_m:
            self.phase, slope = Phase.MAIN, 0.0
            self.unsat.reset()
            self.log(snap.t_rel_s + self.dt, "merge", f"x={x:.2f} (committed)")
        speed = v_x * math.sqrt(1.0 + slope * slope)
        return VehicleState(
            x_m=x,
            y_m=y,
            heading_rad=math.atan(slope),
            speed_mps=speed,
            accel_mps2=(speed - self.state.speed_mps) / self.dt,
        )

    def _plan_detail(self) -> str:
        assert self.plan is not None  # called after _try_plan stored an ok plan
        tr = self.plan.trajectory
        assert tr is not None
        return f"x_e={tr.x_end_m:.2f} T={tr.t_end_s:.2f} U_total={self.plan.losses['U_total']:.4f}"

    # -- records ----------------------------------------------------------------------
    def telemetry(self) -> dict[str, Any]:
        return {"c_av_s": self.unsat.c_av_s, "c_vir_s": self.unsat.c_vir_s}

    def artifacts(self) -> dict[str, Any]:
        """The first plan's candidate table (Figs 2-3) and its sampled candidate paths."""
        if self.first_plan is None:
            return {}
        plan = self.first_plan
        table = candidates_frame(plan.candidates)
        table["chosen"] = table.index == plan.chosen
        return {"candidates": table, "candidate_paths": candidate_paths_frame(plan, num_points=40)}
