"""Baseline: an artificial potential field (APF) lane change (Khatib 1986; for lane
changes e.g. Wolf & Burdick 2008, and the paper's reference [yao2020path]).

The AV feels, per unit mass:
- attraction to the main-lane centre, F_y = -k_lane (y - y_main), and to the desired
  speed, F_x = k_speed (V_des - v);
- a Gaussian repulsion from every vehicle within range and from the end of the ramp
  lane while it is on it: U_i = k_rep exp(-(dx^2/sx^2 + dy^2/sy^2)) between body
  centres, F_i = -grad U_i.
F_x is the acceleration command; F_y, scaled by ``lateral_gain_1ps``, is a desired
lateral speed that gives a desired heading (clipped to ``max_heading_rad``), which a
first-order heading controller turns into a steering angle. The state is integrated
through the kinematic bicycle model (eq. 1) with the vehicle's limits. There is no
separate decision: the field decides when the lateral motion starts. On the ramp
lane the speed is capped by what can still stop before the lane end, since a bounded
field gradient cannot guarantee that.
"""

from __future__ import annotations

import math

from controller.domain.bicycle import rate_limited_steer
from controller.domain.bicycle import step as bicycle_step
from controller.domain.state import Command, Phase, Snapshot, VehicleState, body_centre
from controller.methods.base import Method


class APFMethod(Method):
    name = "apf"
    label = "APF"
    color = "#1f77b4"

    def forces(self, snap: Snapshot) -> tuple[float, float]:
        """(F_x, F_y) in m/s^2 at the AV's current state."""
        assert self.state is not None
        p, road, st = self.sc.apf, self.road, self.state
        fx = p.k_speed * (self.sc.av.desired_speed_mps - st.speed_mps)
        fy = -p.k_lane * (st.y_m - road.main_lane_y_m)
        half = 0.5 * self.sc.vehicle.length_m
        cx, cy = body_centre(st, length_m=self.sc.vehicle.length_m)
        sources = [n.centre_xy() for n in snap.neighbours]
        if st.y_m < road.lane_line_y_m:  # the ramp end repels too
            sources.append((road.ramp_length_m + half, road.ramp_lane_y_m))
        for ox, oy in sources:
            dx, dy = cx - ox, cy - oy
            u = p.k_rep * math.exp(-(dx * dx / p.sigma_x_m**2 + dy * dy / p.sigma_y_m**2))
            fx += u * 2.0 * dx / p.sigma_x_m**2
            fy += u * 2.0 * dy / p.sigma_y_m**2
        return fx, fy

    def act(self, snap: Snapshot) -> Command:
        assert self.state is not None
        self.state = snap.av  # the measured state
        p, v, road, st = self.sc.apf, self.sc.vehicle, self.road, self.state
        fx, fy = self.forces(snap)
        accel = fx
        boundary = road.lane_line_y_m
        if st.y_m - 0.5 * v.width_m < boundary:
            # a field alone cannot stop the AV at the lane end (its gradient is bounded);
            # the cap still lets it creep and steer out
            accel = min(accel, self.stop_cap_accel(st, stop_at_x_m=road.ramp_length_m))
        accel = min(max(accel, -v.max_decel_mps2), v.max_accel_mps2)
        speed = min(max(st.speed_mps + accel * self.dt, v.min_speed_mps), v.max_speed_mps)
        lat_speed = p.lateral_gain_1ps * fy
        # no lateral motion beyond the two lane centres
        if st.y_m >= road.main_lane_y_m and lat_speed > 0 or st.y_m <= road.ramp_lane_y_m and lat_speed < 0:
            lat_speed = 0.0
        heading_des = math.atan2(lat_speed, max(speed, 1.0))
        heading_des = min(max(heading_des, -p.max_heading_rad), p.max_heading_rad)
        yaw_rate = (heading_des - st.heading_rad) / p.heading_tau_s
        if speed > 0.1:
            # yaw rate v kappa, bounded by the steering and lateral-acceleration limits
            kappa_max = min(math.tan(v.max_steer_rad) / v.wheelbase_m, v.max_lat_accel_mps2 / speed**2)
            kappa = min(max(yaw_rate / speed, -kappa_max), kappa_max)
        else:
            kappa = 0.0
        # the same steering actuator as the proposed method's (eq. 1 within tracking.max_steer_rate_radps)
        held = st.steer_rad if math.isfinite(st.steer_rad) else 0.0
        rate = self.sc.tracking.max_steer_rate_radps
        steer = rate_limited_steer(math.atan(v.wheelbase_m * kappa), held_rad=held, max_rate_radps=rate, dt_s=self.dt)
        nxt = bicycle_step(st, speed_mps=speed, steer_rad=steer, dt_s=self.dt, wheelbase_m=v.wheelbase_m)
        # settle exactly on the main-lane centre instead of oscillating around it
        if abs(nxt.y_m - road.main_lane_y_m) < 0.02 and abs(nxt.heading_rad) < 0.01:
            nxt = VehicleState(nxt.x_m, road.main_lane_y_m, 0.0, nxt.speed_mps, nxt.accel_mps2, 0.0)
        self.state = nxt
        self._update_phase(snap.t_rel_s, nxt)
        return Command(nxt.x_m, nxt.y_m, nxt.heading_rad, nxt.speed_mps, nxt.accel_mps2, self.phase, nxt.steer_rad)

    def _update_phase(self, t_rel_s: float, st: VehicleState) -> None:
        road, done = self.road, self.sc.planner.lateral_done_m
        if self.phase == Phase.RAMP and abs(st.y_m - road.ramp_lane_y_m) > done:
            self.phase = Phase.LANE_CHANGE
            self.log(t_rel_s, "lane_change", f"x={st.x_m:.2f}")
        elif self.phase == Phase.LANE_CHANGE and abs(st.y_m - road.main_lane_y_m) <= done:
            self.phase = Phase.MAIN
            self.log(t_rel_s, "merge", f"x={st.x_m:.2f}")
