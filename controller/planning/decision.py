"""The decision: accumulated unsatisfactory levels (eqs 2-4), the trigger, V_vir, and the gap.

**Unsatisfaction.** Eq. 3: ``C_AV = integral of (V_des - v_AV) / V_des dt``; eq. 4 the
same for the virtual main-lane vehicle, ``C_vir = integral of (V_des - V_vir) / V_des dt``.
Eq. 2 prints ``* t`` (the time point), which would weight late steps more and makes the
units inconsistent with eqs 3-4; the per-step form is used, integrated with the
trapezoid rule between the samples (exact for the AV, whose speed changes linearly
within a step). Both levels are seconds of "time lost at the desired speed"; driving
faster than V_des lowers them.

**Trigger** (the paper only says "exceeds a predefined threshold"): change lanes when

    C_AV >= threshold_s  and  C_AV - C_vir >= gain_threshold_s

or mandatorily when the distance to the ramp end is at most ``mandatory_distance_m``.
The time of the decision is where the rule becomes true between two samples, the
levels and the distance interpolated linearly within the step: it is not a multiple of
the step. :data:`THRESHOLD_PRINCIPLE` states how the threshold is chosen.

**V_vir** is the speed of a virtual twin of the AV in the main lane (:class:`VirtualTwin`):
it starts at the AV's speed and drives by IDM's free-road law toward the speed of the
gap the AV has chosen (the speed of the gap's leader, the FV when the AV goes behind
it; V_des in a gap with nobody ahead). Its speed is integrated, so V_vir is continuous
whatever the traffic does. C_vir enters the rule through the gain: a main lane whose
twin has lost clearly more time than the AV holds the decision back.

**Gap** (:func:`evaluate_gaps`, :func:`select_gap`): every gap of the main lane in sensing
range (behind each main-lane vehicle, and ahead of them all) is rolled out over
``gap_horizon_s`` with the law by which the AV adapts its speed to it, the traffic at
constant speed. A gap is feasible when the AV is inside its safe window (the planner's
gap rule to its leader and follower, with a faster follower's closing over the lane
change) at a point from which a lane change still clears the ramp lane before it ends.
Its cost is the time lost against V_des over the horizon by the AV and by the follower
it merges in front of (everyone's time counts the same). The AV takes the cheapest and
changes its choice only when another gap costs ``gap_hysteresis_s`` less.

Reset: only :meth:`Unsatisfaction.reset` clears the sums (the method calls it when the
merge completes). An aborted lane change does not reset them, so the decision stays on.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controller.config import DecisionConfig, IDMConfig, Scenario
from controller.domain.idm import idm_accel, stop_cap_accel
from controller.domain.road import RoadGeometry

THRESHOLD_PRINCIPLE = (
    "The decision threshold is a choice, not the paper's: the AV decides once it has lost one car "
    "length (4.5 m) of travel against its desired speed, threshold = L / V_des = 4.5 / 26.4 = 0.17 s; "
    "the decision time then follows from the traffic through the AV's speed."
)

# Minimum-jerk lane change y = w (10 u^3 - 15 u^4 + 6 u^5), u = x / x_e: peak of y'' x_e^2 / w ...
_MIN_JERK_PEAK = 5.7735
_MIN_JERK_OVERLAP = 0.37  # ... and the fraction u where the AV has moved 1 m of the 3.5 m (lateral overlap)


def _true_from(g0: float, g1: float) -> tuple[float, float] | None:
    """Where a quantity going linearly from g0 to g1 over [0, 1] is >= 0 (an interval or None)."""
    if g0 >= 0.0 and g1 >= 0.0:
        return 0.0, 1.0
    if g0 < 0.0 <= g1:
        return g0 / (g0 - g1), 1.0
    if g1 < 0.0 <= g0:
        return 0.0, g0 / (g0 - g1)
    return None


def _both(a: tuple[float, float] | None, b: tuple[float, float] | None) -> tuple[float, float] | None:
    if a is None or b is None or max(a[0], b[0]) > min(a[1], b[1]):
        return None
    return max(a[0], b[0]), min(a[1], b[1])


class Unsatisfaction:
    """C_AV and C_vir (eqs 3-4) accumulated over time-stamped samples, with the trigger rule."""

    def __init__(self, cfg: DecisionConfig, *, desired_speed_mps: float) -> None:
        if desired_speed_mps <= 0:
            raise ValueError("desired_speed_mps must be > 0")
        self._cfg = cfg
        self._v_des = desired_speed_mps
        self._c_av = 0.0
        self._c_vir = 0.0
        self._last: tuple[float, float, float, float] | None = None  # t, v_av, v_vir, distance

    @property
    def c_av_s(self) -> float:
        """C_AV (eq. 3), seconds."""
        return self._c_av

    @property
    def c_vir_s(self) -> float:
        """C_vir (eq. 4), seconds."""
        return self._c_vir

    def _margins(self, c_av: float, c_vir: float, distance_m: float) -> tuple[float, float, float]:
        cfg = self._cfg
        return (c_av - cfg.threshold_s, c_av - c_vir - cfg.gain_threshold_s, cfg.mandatory_distance_m - distance_m)

    def update(self, t_s: float, v_av_mps: float, v_vir_mps: float, *, distance_to_ramp_end_m: float) -> float | None:
        """Add the sample at ``t_s`` (eqs 3-4 from the previous one) and return the time at which
        the rule became true since the previous sample, interpolated within the step (None
        when it did not; the first sample only starts the sums and can trigger at ``t_s``)."""
        last = self._last
        self._last = (t_s, v_av_mps, v_vir_mps, distance_to_ramp_end_m)
        if last is None:
            ok = self._margins(self._c_av, self._c_vir, distance_to_ramp_end_m)
            return t_s if ok[2] >= 0.0 or (ok[0] >= 0.0 and ok[1] >= 0.0) else None
        t0, v_av0, v_vir0, d0 = last
        dt = t_s - t0
        if dt <= 0.0:
            raise ValueError("samples must come in increasing time")
        before = self._margins(self._c_av, self._c_vir, d0)
        self._c_av += (1.0 - 0.5 * (v_av0 + v_av_mps) / self._v_des) * dt
        self._c_vir += (1.0 - 0.5 * (v_vir0 + v_vir_mps) / self._v_des) * dt
        after = self._margins(self._c_av, self._c_vir, distance_to_ramp_end_m)
        spans = [_true_from(b, a) for b, a in zip(before, after, strict=True)]
        starts = [s[0] for s in (_both(spans[0], spans[1]), spans[2]) if s is not None]
        return t0 + min(starts) * dt if starts else None

    def reset(self) -> None:
        """Clear both sums (merge completed); the next sample starts them again."""
        self._c_av = 0.0
        self._c_vir = 0.0
        self._last = None


def decision_time_s(
    *,
    threshold_s: float,
    gain_threshold_s: float,
    desired_speed_mps: float,
    speed_mps: float,
    vir_speed_mps: float | None = None,
) -> float:
    """Analytic time of the (non-mandatory) trigger at constant speeds, from C = 0 at t = 0.

    C_AV = r t with r = (V_des - v)/V_des, C_AV - C_vir = g t with g = r - r_vir: the first
    t >= 0 with ``r t >= threshold`` and ``g t >= gain``; inf when there is none.
    """
    v_vir = desired_speed_mps if vir_speed_mps is None else vir_speed_mps
    r_av = (desired_speed_mps - speed_mps) / desired_speed_mps
    r_gain = r_av - (desired_speed_mps - v_vir) / desired_speed_mps
    lo, hi = 0.0, math.inf
    for need, rate in ((threshold_s, r_av), (gain_threshold_s, r_gain)):
        if rate > 0:
            lo = max(lo, need / rate)
        elif rate < 0:
            hi = min(hi, need / rate)
        elif need > 0:
            return math.inf
    return lo if lo <= hi else math.inf


class VirtualTwin:
    """The virtual main-lane vehicle of eq. 4: its speed is V_vir.

    It starts at the AV's speed and drives by IDM's free-road law toward a reference speed
    (the chosen gap's), within the vehicle's acceleration limits, so its speed is continuous.
    """

    def __init__(self, idm: IDMConfig, *, speed_mps: float, accel_mps2: float, decel_mps2: float) -> None:
        self._idm = idm
        self._limits = (-decel_mps2, accel_mps2)
        self.speed_mps = speed_mps

    def step(self, reference_speed_mps: float, dt_s: float) -> float:
        """Advance by ``dt_s`` toward ``reference_speed_mps``; returns the new speed."""
        a = idm_accel(
            self._idm,
            speed_mps=self.speed_mps,
            desired_speed_mps=reference_speed_mps,
            gap_m=None,
            leader_speed_mps=None,
        )
        a = min(max(a, self._limits[0]), self._limits[1])
        self.speed_mps = max(self.speed_mps + a * dt_s, 0.0)
        return self.speed_mps


# -- the gap ---------------------------------------------------------------------------------
def _brake_to(
    x_r: float, v_r: float, react_at_s: float, speed_mps: float, decel_mps2: float, t_s: float
) -> tuple[float, float]:
    """(front bumper, speed) at ``t_s`` > ``react_at_s`` of a car that was at (``x_r``, ``v_r``) at
    ``react_at_s`` and from then on brakes at ``decel_mps2`` down to ``speed_mps`` (when faster)."""
    braking = max(0.0, v_r - speed_mps) / decel_mps2
    tb = min(t_s - react_at_s, braking)
    x = x_r + v_r * tb - 0.5 * decel_mps2 * tb * tb
    v = v_r - decel_mps2 * tb
    return x + v * (t_s - react_at_s - tb), v


@dataclass(frozen=True)
class Car:
    """A vehicle on one lane, longitudinally: front bumper, speed, length; the acceleration it is
    predicted to keep up to ``speed_cap_mps`` (0: constant speed); and, from ``react_at_s`` on
    (:meth:`reacting`), braking at ``react_decel_mps2`` down to ``react_speed_mps``."""

    vid: str
    x_m: float
    speed_mps: float
    length_m: float
    accel_mps2: float = 0.0
    speed_cap_mps: float = math.inf
    react_at_s: float = math.inf
    react_speed_mps: float = 0.0
    react_decel_mps2: float = 1.0

    def _free(self, t_s: float) -> tuple[float, float]:
        """(front bumper, speed) ``t_s`` from now, before any reaction."""
        a, v, cap = self.accel_mps2, self.speed_mps, max(self.speed_cap_mps, self.speed_mps)
        if a <= 0.0:
            return self.x_m + v * t_s, v
        t_cap = (cap - v) / a
        if t_s <= t_cap:
            return self.x_m + v * t_s + 0.5 * a * t_s * t_s, v + a * t_s
        return self.x_m + v * t_cap + 0.5 * a * t_cap * t_cap + cap * (t_s - t_cap), cap

    def _state(self, t_s: float) -> tuple[float, float]:
        if t_s <= self.react_at_s:
            return self._free(t_s)
        x_r, v_r = self._free(self.react_at_s)
        return _brake_to(x_r, v_r, self.react_at_s, self.react_speed_mps, self.react_decel_mps2, t_s)

    def at(self, t_s: float) -> float:
        """Front bumper ``t_s`` from now."""
        return self._state(t_s)[0]

    def speed_at(self, t_s: float) -> float:
        """Speed ``t_s`` from now."""
        return self._state(t_s)[1]

    def reacting(self, t_react_s: float, speed_mps: float, decel_mps2: float) -> Car:
        """This car as a driver who, from ``t_react_s`` on, brakes at ``decel_mps2`` down to
        ``speed_mps`` (when faster) and then keeps its speed."""
        return replace(self, react_at_s=t_react_s, react_speed_mps=speed_mps, react_decel_mps2=decel_mps2)


@dataclass(frozen=True)
class GapRules:
    """Everything the gap rollouts use, from the scenario (:meth:`from_scenario`)."""

    desired_speed_mps: float
    accel_mps2: float  # the AV adapts its speed within [-decel, accel] ...
    decel_mps2: float
    max_decel_mps2: float  # ... and brakes harder only for the ramp-lane leader and the ramp end
    approach_decel_mps2: float  # comfort_limit: it closes a distance at most this fast (relative deceleration)
    position_time_s: float  # and closes a small distance error with this time constant
    approach: str  # the approach law (decision.approach): "comfort_limit" or "least_acceleration"
    length_m: float
    safety_gap_m: float  # the planner's gap rule: gap + time gap x the speed of the one behind
    safety_time_gap_s: float
    end_speed_band_mps: float  # the planner's end-speed band ...
    post_horizon_s: float  # ... and how long after it its gap rule is checked
    follower_reaction_s: float | None  # idm_follower: a follower reacts this long after the AV entered its lane ...
    follower_decel_mps2: float  # ... and brakes at this
    margin_m: float
    horizon_s: float
    step_s: float
    hysteresis_s: float
    stop_x_m: float  # the AV can always stop here (the ramp-end cap) ...
    stop_decel_mps2: float  # ... at this
    clear_x_m: float  # a lane change must have cleared the ramp lane here
    clear_fraction: float  # fraction of a minimum-jerk lane change at which its body has left the ramp lane
    min_lane_change_m: float  # the shortest lane change the steering limit allows
    lane_change_time_s: float  # the shortest lane change the lateral acceleration limit allows, in time
    idm: IDMConfig

    @classmethod
    def from_scenario(cls, sc: Scenario, road: RoadGeometry) -> GapRules:
        """The rules for scenario ``sc`` on the net's ``road`` (its lanes, their centre lines and the ramp end)."""
        veh, p, d = sc.vehicle, sc.planner, sc.decision
        w = abs(road.main_lane_y_m - road.ramp_lane_y_m)
        # the body has left the ramp lane when its near edge is on the lane line: y = w/2 + width/2
        clear = min(1.0, (0.5 * w + 0.5 * veh.width_m) / w)
        kappa_max = math.tan(veh.max_steer_rad) / veh.wheelbase_m
        lc_time = math.sqrt(_MIN_JERK_PEAK * w / veh.max_lat_accel_mps2)  # v^2 y'' <= a_lat: x_e >= v t
        return cls(
            desired_speed_mps=sc.av.desired_speed_mps,
            accel_mps2=veh.max_accel_mps2,
            decel_mps2=sc.idm.comfort_decel_mps2,
            max_decel_mps2=veh.max_decel_mps2,
            approach_decel_mps2=sc.idm.comfort_decel_mps2,
            position_time_s=sc.idm.time_headway_s,
            approach=d.approach,
            length_m=veh.length_m,
            safety_gap_m=p.safety_gap_m,
            safety_time_gap_s=p.safety_time_gap_s,
            end_speed_band_mps=p.v_end_band_mps,
            post_horizon_s=p.post_horizon_s,
            follower_reaction_s=p.follower.reaction_s if p.prediction == "idm_follower" else None,
            follower_decel_mps2=p.follower.max_decel_mps2,
            margin_m=d.gap_margin_m,
            horizon_s=d.gap_horizon_s,
            step_s=sc.run.step_s,
            hysteresis_s=d.gap_hysteresis_s,
            stop_x_m=road.ramp_length_m - sc.idm.ramp_end_stop_margin_m,
            stop_decel_mps2=sc.idm.ramp_end_decel_mps2,
            clear_x_m=road.ramp_length_m - 0.5 * veh.width_m,
            clear_fraction=_min_jerk_fraction(clear),
            min_lane_change_m=math.sqrt(_MIN_JERK_PEAK * w / kappa_max),
            lane_change_time_s=lc_time,
            idm=sc.idm,
        )

    @property
    def start_lead_s(self) -> float:
        """How long the shortest lane change takes to reach the main lane (lateral overlap): a
        lane change may begin that long before the AV is inside its gap."""
        return _MIN_JERK_OVERLAP * self.lane_change_time_s

    def slot_edge_m(self, lead_x_m: float, lead_length_m: float, slot_speed_mps: float) -> float:
        """Where the AV's front bumper aims behind a leader whose front bumper is at ``lead_x_m``: the
        planner's gap rule at the slot's speed, ``margin_m`` inside."""
        rule = self.safety_gap_m + self.safety_time_gap_s * slot_speed_mps
        return lead_x_m - lead_length_m - rule - self.margin_m

    def last_start_x_m(self, speed_mps: float) -> float:
        """The last front-bumper x from which a lane change at ``speed_mps`` still clears the ramp lane."""
        length = max(self.min_lane_change_m, self.lane_change_time_s * speed_mps)
        return self.clear_x_m - self.clear_fraction * length


def _min_jerk_fraction(y_frac: float) -> float:
    """u in [0, 1] where the minimum-jerk profile 10u^3 - 15u^4 + 6u^5 reaches ``y_frac`` (bisection)."""
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mid**3 * (10.0 - 15.0 * mid + 6.0 * mid * mid) < y_frac:
            lo = mid
        else:
            hi = mid
    return hi


@dataclass(frozen=True)
class GapOption:
    """One gap of the main lane and what its rollout found."""

    leader: Car | None  # the main-lane vehicle the AV would follow (None: ahead of everyone)
    follower: Car | None  # the one it would merge in front of (None: behind everyone in range)
    feasible: bool  # the AV gets inside the safe window while a lane change still clears the ramp
    ready_s: float  # when (inf: never within the horizon)
    cost_s: float  # time lost against V_des over the horizon, by the AV and the follower
    accel_mps2: float  # the AV's acceleration now, toward this gap
    slot_speed_mps: float  # the gap's speed: the leader's (at most V_des), V_des without one

    @property
    def key(self) -> str:
        """Identifies the gap from one step to the next: the vehicle it lies behind ("" for
        the gap ahead of everyone)."""
        return "" if self.leader is None else self.leader.vid


def two_phase_accel(
    gain_m: float, speed_gain_mps: float, tau_s: float, lo_mps2: float, hi_mps2: float, step_s: float = 0.0
) -> float:
    """The mean acceleration over the next ``step_s`` (0: the acceleration now) of the
    least-acceleration two-phase profile that, ``tau_s`` from now, has moved ``gain_m`` further
    than at constant speed and is ``speed_gain_mps`` faster.

    Two phases at constant accelerations a1 then a2 (fall back or catch up, then match the speed):
    ``a1 t1 + a2 t2 = W`` and ``a1 t1^2 / 2 + a1 t1 t2 + a2 t2^2 / 2 = D`` with ``t1 + t2 = tau``.
    The least peak |a| has a2 = -a1 (``q^2 tau^2 + q (2 tau W - 4 D) - W^2 = 0``, the root whose
    t1 lies in [0, tau]); a phase beyond [``lo``, ``hi``] is held at its limit and the other one
    solved (``t1 = (2 D - W tau) / (a1 tau - W)``, ``t2 = (2 D - W tau) / (W - a2 tau)``). When no
    profile within the limits matches both, the position alone is met, with the first phase at its
    limit and the second at the opposite one (the speed then differs from the one asked), or, when
    not even that can be done, the first phase's limit throughout."""
    a1, t1, a2 = _two_phase(gain_m, speed_gain_mps, tau_s, lo_mps2, hi_mps2)
    if step_s <= 0.0:
        return a1 if t1 > 0.0 else a2
    first = min(max(t1, 0.0), step_s)  # the switch within the step: its mean, not a step late
    return (a1 * first + a2 * (step_s - first)) / step_s


def _two_phase(D: float, W: float, tau: float, lo: float, hi: float) -> tuple[float, float, float]:
    """(a1, t1, a2) of :func:`two_phase_accel`'s profile."""
    b = 2.0 * tau * W - 4.0 * D
    root = math.sqrt(b * b + 4.0 * tau * tau * W * W)
    if root == 0.0:
        return 0.0, tau, 0.0
    q = (-b - math.copysign(root, b)) / (2.0 * tau * tau)
    if lo <= q <= hi and lo <= -q <= hi:
        return q, 0.5 * (tau + W / q), -q
    a1, a2 = min(max(q, lo), hi), min(max(-q, lo), hi)
    lead = 2.0 * D - W * tau
    if a1 != q and a1 * tau != W:  # the first phase at its limit, the second solved
        t1 = lead / (a1 * tau - W)
        if 0.0 <= t1 < tau and lo <= (W - a1 * t1) / (tau - t1) <= hi:
            return a1, t1, (W - a1 * t1) / (tau - t1)
    if a2 != -q and W != a2 * tau:  # the second phase at its limit, the first solved
        t2 = lead / (W - a2 * tau)
        if 0.0 <= t2 < tau and lo <= (W - a2 * t2) / (tau - t2) <= hi:
            return (W - a2 * t2) / (tau - t2), tau - t2, a2
    # the position only: a1 for t1, then a2, k t1^2 - 2 k tau t1 + a2 tau^2 / 2 - D = 0
    k = 0.5 * (a2 - a1)
    disc = tau * tau - (0.5 * a2 * tau * tau - D) / k if k != 0.0 else -1.0
    if disc < 0.0:
        return a1, tau, a2
    return a1, tau - math.sqrt(disc), a2


def adapt_accel(
    rules: GapRules, *, x_m: float, speed_mps: float, t_s: float, leader: Car | None, on_ramp: bool
) -> float:
    """The AV's acceleration at ``t_s`` toward the slot behind ``leader`` (free toward V_des without
    one), by the approach law ``rules.approach``: :func:`_accel_toward` (``comfort_limit``) or
    :func:`_least_acceleration` (``least_acceleration``)."""
    if rules.approach == "least_acceleration":
        return _least_acceleration(rules, x_m, speed_mps, t_s, leader, on_ramp)
    now = None if leader is None else (leader.at(t_s), leader.speed_at(t_s), leader.length_m)
    return _accel_toward(rules, x_m, speed_mps, now, on_ramp)


def _accel_toward(
    rules: GapRules, x_m: float, speed_mps: float, leader: tuple[float, float, float] | None, on_ramp: bool
) -> float:
    """The ``comfort_limit`` approach, from the leader's front bumper, speed and length at that instant.

    The slot's front edge is the planner's gap rule behind the leader, ``gap_margin_m``
    inside; the AV's reference speed is the leader's plus what closes the distance to that
    edge, linearly (``position_time_s``) for small distances and at ``approach_decel_mps2``
    for large ones, within [0, V_des]; the acceleration tracks it with a quarter of that time
    constant (the two loops are then critically damped), within the adaptation limits.
    """
    v_des = rules.desired_speed_mps
    if leader is None:
        v_ref = v_des
    else:
        lead_x, lead_v, lead_length = leader
        edge = lead_x - lead_length - rules.safety_gap_m - rules.safety_time_gap_s * speed_mps
        e = edge - rules.margin_m - x_m
        v_lead = min(lead_v, v_des)
        dv = math.copysign(min(abs(e) / rules.position_time_s, math.sqrt(2.0 * rules.approach_decel_mps2 * abs(e))), e)
        v_ref = v_lead + dv
        if on_ramp and e < 0.0:
            # the slot is behind: no slower than lets it come level half-way to the last point
            # from which a lane change still clears the ramp (the other half is the margin)
            room = 0.5 * (rules.last_start_x_m(speed_mps) - x_m)
            if room > 0.0:
                v_ref = max(v_ref, v_lead * room / (room - e))
        v_ref = min(max(v_ref, 0.0), v_des)
    a = (v_ref - speed_mps) / max(0.25 * rules.position_time_s, rules.step_s)
    return _adaptation_limits(rules, x_m, speed_mps, a, on_ramp)


def _least_acceleration(
    rules: GapRules, x_m: float, speed_mps: float, t_s: float, leader: Car | None, on_ramp: bool
) -> float:
    """The ``least_acceleration`` approach: level with the slot at its speed when it must be.

    The slot's front edge is the planner's gap rule behind the leader at the slot's speed (the
    leader's, at most V_des), ``gap_margin_m`` inside. A lane change begun at
    :meth:`GapRules.last_start_x_m` (the latest that clears the ramp lane) brings the body into
    the main lane ``start_lead_s`` later; by then the AV must be in its slot. So the AV plans to
    be at the edge, at the slot's speed, ``tau`` from now: the time the edge needs to reach the
    last start point at the leader's speed now, plus ``start_lead_s``; the leader moves as
    predicted (:class:`Car`). The plan is the two-phase profile (fall back or catch up, then match
    the speed) with the least peak acceleration within the adaptation limits
    (:func:`two_phase_accel`); replanned every step, it is the same plan while the traffic does
    what was predicted, and its acceleration varies continuously with the leader's distance and
    speed. ``tau`` is at least ``position_time_s`` (the slot is then held: a car-following law)
    and at most ``horizon_s`` (how far the traffic is predicted); in the main lane there is no
    deadline and ``tau`` is ``position_time_s``. The result never drives beyond [0, V_des].
    """
    v_des = rules.desired_speed_mps
    track = max(0.25 * rules.position_time_s, rules.step_s)  # how fast a speed is taken up
    if leader is None:
        a = (v_des - speed_mps) / track
    else:
        lead_x, lead_v = leader._state(t_s)
        tau = rules.position_time_s
        if on_ramp and lead_v > 0.0:
            v_slot = min(lead_v, v_des)
            to_go = rules.last_start_x_m(v_slot) - rules.slot_edge_m(lead_x, leader.length_m, v_slot)
            tau = min(max(tau, to_go / lead_v + rules.start_lead_s), rules.horizon_s)
        elif on_ramp:  # a standing slot: no deadline from its motion
            tau = rules.horizon_s
        lead_x, lead_v = leader._state(t_s + tau)
        v_slot = min(lead_v, v_des)
        lead_gain = rules.slot_edge_m(lead_x, leader.length_m, v_slot) - x_m - speed_mps * tau
        a = two_phase_accel(lead_gain, v_slot - speed_mps, tau, -rules.decel_mps2, rules.accel_mps2, rules.step_s)
        a = min(max(a, -speed_mps / track), (v_des - speed_mps) / track)
    return _adaptation_limits(rules, x_m, speed_mps, a, on_ramp)


def _adaptation_limits(rules: GapRules, x_m: float, speed_mps: float, a: float, on_ramp: bool) -> float:
    """An approach law's ``a`` within the adaptation limits; in the ramp lane the ramp-end cap
    brakes as hard as it has to."""
    a = min(max(a, -rules.decel_mps2), rules.accel_mps2)
    if on_ramp:
        cap = stop_cap_accel(
            x_m, speed_mps, stop_x_m=rules.stop_x_m, decel_mps2=rules.stop_decel_mps2, dt_s=rules.step_s
        )
        a = max(min(a, cap), -rules.max_decel_mps2)
    return a


def ramp_leader_accel(rules: GapRules, x: float, v: float, t: float, ramp_leader: Car | None) -> float:
    """IDM behind the ramp-lane leader at ``t`` (inf without one): the cap while the AV is in the ramp lane."""
    if ramp_leader is None:
        return math.inf
    return idm_accel(
        rules.idm,
        speed_mps=v,
        desired_speed_mps=rules.desired_speed_mps,
        gap_m=ramp_leader.at(t) - ramp_leader.length_m - x,
        leader_speed_mps=ramp_leader.speed_at(t),
    )


# -- the rollouts ------------------------------------------------------------------------------
# The cars' motion over a rollout does not depend on the AV: it is evaluated on arrays, every step
# and gap at once (CarColumns, the same operations as Car's, tested bit for bit); each gap's own
# recursion runs on floats (numpy over the ~5 gaps in sensing range costs more per step than it
# saves: docs/performance.md, "Gap rollouts and standing AVs").
Floats = NDArray[np.floating[Any]]
Bools = NDArray[np.bool_]
_ABSENT = Car("", 0.0, 0.0, 0.0)  # stands in for a missing leader or follower (masked out)


@dataclass(frozen=True, eq=False)  # holds arrays
class CarColumns:
    """The fields of one :class:`Car` per gap (the last axis), with ``present`` False where the
    gap has none; :meth:`state` is :meth:`Car.at` and :meth:`Car.speed_at` on arrays."""

    present: Bools
    x_m: Floats
    speed_mps: Floats
    length_m: Floats
    accel_mps2: Floats
    speed_cap_mps: Floats
    react_at_s: Floats
    react_speed_mps: Floats
    react_decel_mps2: Floats

    @classmethod
    def of(cls, cars: Sequence[Car | None]) -> CarColumns:
        rows = [_ABSENT if c is None else c for c in cars]
        fields = (
            "x_m",
            "speed_mps",
            "length_m",
            "accel_mps2",
            "speed_cap_mps",
            "react_at_s",
            "react_speed_mps",
            "react_decel_mps2",
        )
        cols = {f: np.array([getattr(c, f) for c in rows], dtype=float) for f in fields}
        return cls(present=np.array([c is not None for c in cars], dtype=bool), **cols)

    def free(self, t_s: Floats) -> tuple[Floats, Floats]:
        """(front bumper, speed) ``t_s`` from now before any reaction (:meth:`Car._free`)."""
        a, v = self.accel_mps2, self.speed_mps
        cap = np.maximum(self.speed_cap_mps, v)
        moving = a > 0.0
        a = np.where(moving, a, 1.0)  # the branch it guards is not taken
        t_cap = (cap - v) / a
        before = t_s <= t_cap
        x_acc = self.x_m + v * t_s + 0.5 * a * t_s * t_s
        x_cap = self.x_m + v * t_cap + 0.5 * a * t_cap * t_cap + cap * (t_s - t_cap)
        x = np.where(moving, np.where(before, x_acc, x_cap), self.x_m + v * t_s)
        speed = np.where(moving, np.where(before, v + a * t_s, cap), v)
        return x, speed

    def state(self, t_s: Floats) -> tuple[Floats, Floats]:
        """(front bumper, speed) ``t_s`` from now (:meth:`Car._state`)."""
        x, v = self.free(t_s)
        later = t_s > self.react_at_s
        if not later.any():
            return x, v
        x_r, v_r = self.free(self.react_at_s)
        xb, vb = _brake_to_arrays(x_r, v_r, self.react_at_s, self.react_speed_mps, self.react_decel_mps2, t_s)
        return np.where(later, xb, x), np.where(later, vb, v)


def _brake_to_arrays(
    x_r: Floats, v_r: Floats, react_at_s: Floats | float, speed_mps: Floats, decel_mps2: Floats | float, t_s: Floats
) -> tuple[Floats, Floats]:
    """A car at (``x_r``, ``v_r``) at ``react_at_s`` that brakes down to ``speed_mps``: its state at
    ``t_s`` > ``react_at_s`` (the reaction branch of :meth:`Car._state`)."""
    braking = np.maximum(0.0, v_r - speed_mps) / decel_mps2
    tb = np.minimum(t_s - react_at_s, braking)
    x = x_r + v_r * tb - 0.5 * decel_mps2 * tb * tb
    v = v_r - decel_mps2 * tb
    return x + v * (t_s - react_at_s - tb), v


def evaluate_gaps(
    rules: GapRules, *, x_m: float, speed_mps: float, ramp_leader: Car | None, main: Sequence[Car]
) -> list[GapOption]:
    """Every gap of the main lane ``main`` (any order), ahead of all, then behind each vehicle,
    rolled out over ``horizon_s`` at ``step_s`` with the law by which the AV adapts its speed to
    it (:func:`adapt_accel`; in the ramp lane also IDM behind ``ramp_leader``, :func:`ramp_leader_accel`).

    A gap is ready at the first step from which a lane change fits it: the shortest one the
    lateral-acceleration limit allows (a minimum-jerk ``lane_change_time_s``), begun before
    :meth:`GapRules.last_start_x_m`, the AV's speed going linearly to the gap's (within the
    planner's end-speed band of its own) over it and staying there; the AV keeps the planner's
    gap rule (bumper to bumper ``safety_gap_m`` plus ``safety_time_gap_s`` times the speed of the
    one behind) to both cars when its body reaches the main lane, and when the check ends:
    ``post_horizon_s`` after the lane change for a follower at constant speed, or once a
    follower predicted as a driver (it reacts ``follower_reaction_s`` after the AV's centre is in
    its lane, half-way) has braked to the AV's speed. From then on the AV is in the main lane: no
    ramp caps, and the follower's time lost behind it counts in the cost.

    The cars' own motion does not depend on the AV, so it is evaluated for every step and gap at
    once (:class:`CarColumns`); each gap's recursion then runs on plain floats, with the same
    operations in the same order as the step-by-step reference (tests/oracles/gap_reference.py),
    whose options it returns bit for bit. A gap is left as soon as the AV is beyond the last start
    point of the shortest lane change at any speed: it can never be ready, so it is infeasible
    whatever the rest of its rollout (only its first acceleration is used).
    """
    cars = sorted(main, key=lambda c: c.x_m, reverse=True)
    leaders: list[Car | None] = [None, *cars]
    followers: list[Car | None] = [*cars, None]
    paths = _CarPaths(rules, leaders, followers, ramp_leader)
    pairs = enumerate(zip(leaders, followers, strict=True))
    return [_option(rules, paths, g, x_m, speed_mps, lead, foll) for g, (lead, foll) in pairs]


def evaluate_gap(
    rules: GapRules, *, x_m: float, speed_mps: float, ramp_leader: Car | None, leader: Car | None, follower: Car | None
) -> GapOption:
    """The one gap between ``leader`` and ``follower`` (None: none) rolled out as
    :func:`evaluate_gaps` rolls out each of its gaps: that gap's option bit for bit, at a gap's share
    of the cost (a gap's rollout reads only its two cars and the ramp-lane leader)."""
    paths = _CarPaths(rules, [leader], [follower], ramp_leader)
    return _option(rules, paths, 0, x_m, speed_mps, leader, follower)


def _option(
    rules: GapRules, paths: _CarPaths, g: int, x_m: float, speed_mps: float, lead: Car | None, foll: Car | None
) -> GapOption:
    """Gap ``g``'s option from its rollout."""
    ready, cost, first = _rollout(rules, paths, g, x_m, speed_mps, lead, foll)
    v_des = rules.desired_speed_mps
    return GapOption(
        leader=lead,
        follower=foll,
        feasible=ready < math.inf,
        ready_s=ready,
        cost_s=cost if ready < math.inf else math.inf,
        accel_mps2=first,
        slot_speed_mps=v_des if lead is None else min(lead.speed_mps, v_des),
    )


class _CarPaths:
    """Each gap's leader and follower (and the ramp-lane leader) at the instants a rollout reads,
    for every step k (t = k step_s), as lists [gap][k]."""

    def __init__(
        self, rules: GapRules, leaders: list[Car | None], followers: list[Car | None], ramp_leader: Car | None
    ) -> None:
        n = max(1, round(rules.horizon_s / rules.step_s))
        times = (np.arange(n) * rules.step_s)[:, None]  # k h, as the loop's t
        duration, reaction = rules.lane_change_time_s, rules.follower_reaction_s
        self.tau_in = _MIN_JERK_OVERLAP * duration  # the body reaches the main lane
        self.tau_end = duration + rules.post_horizon_s  # the check's end with a follower at constant speed
        lead, foll = CarColumns.of(leaders), CarColumns.of(followers)

        def rows(xv: tuple[Floats, Floats]) -> tuple[list[list[float]], list[list[float]]]:
            return xv[0].T.tolist(), xv[1].T.tolist()

        with np.errstate(all="ignore"):  # the branches np.where does not take (absent cars, no cap)
            self.lead_x, self.lead_v = rows(lead.state(times))
            self.lead_in_x = rows(lead.state(times + self.tau_in))[0]
            self.lead_end_x = rows(lead.state(times + self.tau_end))[0]
            self.foll_v = rows(foll.state(times))[1]
            if reaction is None:
                self.foll_in_x, self.foll_in_v = rows(foll.state(times + self.tau_in))
                self.foll_end_x, self.foll_end_v = rows(foll.state(times + self.tau_end))
            else:
                self.t_react = 0.5 * duration + reaction
                self.foll_in_x, self.foll_in_v = rows(foll.free(times + self.tau_in))  # before its reaction
                self.foll_react_v = rows(foll.state(times + self.t_react))[1]
                self.foll_r_x, self.foll_r_v = rows(foll.free(times + self.t_react))  # where it starts to react
            self.ramp_rear: list[float] | None = None  # the ramp-lane leader's rear, and its speed
            self.ramp_v: list[float] = []
            if ramp_leader is not None:
                x, v = (c[:, 0] for c in CarColumns.of([ramp_leader]).state(times))
                self.ramp_rear, self.ramp_v = (x - ramp_leader.length_m).tolist(), v.tolist()


def _rollout(
    rules: GapRules, paths: _CarPaths, g: int, x_m: float, speed_mps: float, lead: Car | None, foll: Car | None
) -> tuple[float, float, float]:
    """(ready time, cost, first acceleration) of gap ``g``; see :func:`evaluate_gaps`."""
    v_des, h, n = rules.desired_speed_mps, rules.step_s, max(1, round(rules.horizon_s / rules.step_s))
    duration, band, reaction = rules.lane_change_time_s, rules.end_speed_band_mps, rules.follower_reaction_s
    gap0, time_gap, length = rules.safety_gap_m, rules.safety_time_gap_s, rules.length_m
    tau_in, tau_end = paths.tau_in, paths.tau_end
    ramp_in = min(tau_in, duration)
    never = rules.clear_x_m - rules.clear_fraction * rules.min_lane_change_m  # no start beyond, at any speed
    lx, lv, lx_in, lx_end = (paths.lead_x[g], paths.lead_v[g], paths.lead_in_x[g], paths.lead_end_x[g])
    fv_now, fx_in, fv_in = paths.foll_v[g], paths.foll_in_x[g], paths.foll_in_v[g]
    llen = 0.0 if lead is None else lead.length_m
    reacting = reaction is not None and foll is not None
    ramp_rear = paths.ramp_rear
    least = rules.approach == "least_acceleration"
    x, v, cost, ready, first = x_m, speed_mps, 0.0, math.inf, math.nan
    for k in range(n):
        t = k * h
        if ready == math.inf:
            if k > 0 and x > never:
                break  # never ready: infeasible, whatever the rest
            if x <= rules.last_start_x_m(v):
                slot = v_des if lead is None else min(lv[k], v_des)
                v_end = min(max(slot, v - band), v + band)
                # when its body reaches the main lane
                xc = x + v * ramp_in + 0.5 * (v_end - v) * ramp_in * ramp_in / duration
                xc, vc = xc + v_end * (tau_in - ramp_in), v + (v_end - v) * ramp_in / duration
                ok = (foll is None or not xc - length - fx_in[k] < gap0 + time_gap * fv_in[k]) and (
                    lead is None or not lx_in[k] - llen - xc < gap0 + time_gap * vc
                )
                if ok:  # and when the check ends
                    if reacting:
                        t_react = paths.t_react
                        t_match = t_react + max(0.0, paths.foll_react_v[g][k] - v_end) / rules.follower_decel_mps2
                        tau = max(t_match, duration)
                        react_at, t_check = t + t_react, t + tau
                        fx, fv = paths.foll_r_x[g][k], paths.foll_r_v[g][k]
                        if t_check > react_at:
                            fx, fv = _brake_to(fx, fv, react_at, v_end, rules.follower_decel_mps2, t_check)
                        lead_x = None if lead is None else lead.at(t_check)
                    else:
                        tau = tau_end
                        if foll is not None:
                            fx, fv = paths.foll_end_x[g][k], paths.foll_end_v[g][k]
                        lead_x = None if lead is None else lx_end[k]
                    ramp_end = min(tau, duration)
                    xc = x + v * ramp_end + 0.5 * (v_end - v) * ramp_end * ramp_end / duration
                    xc, vc = xc + v_end * (tau - ramp_end), v + (v_end - v) * ramp_end / duration
                    ok = (foll is None or not xc - length - fx < gap0 + time_gap * fv) and (
                        lead_x is None or not lead_x - llen - xc < gap0 + time_gap * vc
                    )
                    if ok:
                        ready = t
        on_ramp = ready == math.inf
        if least:  # its plan reads the leader's predicted motion, not only its state now
            a = _least_acceleration(rules, x, v, t, lead, on_ramp)
        else:
            a = _accel_toward(rules, x, v, None if lead is None else (lx[k], lv[k], llen), on_ramp)
        if on_ramp and ramp_rear is not None:  # and so does the ramp-lane leader (ramp_leader_accel)
            behind = idm_accel(
                rules.idm,
                speed_mps=v,
                desired_speed_mps=v_des,
                gap_m=ramp_rear[k] - x,
                leader_speed_mps=paths.ramp_v[k],
            )
            a = max(min(a, behind), -rules.max_decel_mps2)
        if k == 0:
            first = a
        v_new = min(max(v + a * h, 0.0), v_des)
        cost += (1.0 - 0.5 * (v + v_new) / v_des) * h
        if not on_ramp and foll is not None:  # it slows to the AV's speed behind it
            cost += max(0.0, fv_now[k] - 0.5 * (v + v_new)) / v_des * h
        x += 0.5 * (v + v_new) * h
        v = v_new
    return ready, cost, first


def select_gap(options: Sequence[GapOption], *, previous: str | None, rules: GapRules) -> GapOption:
    """The cheapest feasible gap, keeping the previous choice unless another is
    ``hysteresis_s`` cheaper. With no feasible gap: the one behind the rear-most vehicle
    (slow down and let everything in range pass)."""
    if not options:
        raise ValueError("no gap to choose from (there is always the one ahead of everyone)")
    feasible = [o for o in options if o.feasible]
    if not feasible:
        return options[-1]
    best = min(feasible, key=lambda o: o.cost_s)
    kept = next((o for o in feasible if o.key == previous), None)
    if kept is not None and kept.cost_s <= best.cost_s + rules.hysteresis_s:
        return kept
    return best
