"""The gap rollouts one gap and one step at a time: the readable specification of
:func:`controller.planning.decision.evaluate_gaps`, which runs every gap at once on arrays.

This is the code the method ran before the rollouts were vectorised (docs/performance.md,
"Fleets"), kept as the oracle: plain floats, :class:`~controller.planning.decision.Car`'s own
motion (``at``, ``speed_at``, ``reacting``), the scalar
:func:`~controller.planning.decision.adapt_accel` and
:func:`~controller.planning.decision.ramp_leader_accel`. The vectorised rollouts must give the
same options, bit for bit (tests/unit/test_gap_rollouts.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from controller.planning.decision import _MIN_JERK_OVERLAP, Car, GapOption, GapRules, adapt_accel, ramp_leader_accel


def fits(rules: GapRules, t_s: float, x_m: float, speed_mps: float, leader: Car | None, follower: Car | None) -> bool:
    """The planner's gap rule at one instant: bumper to bumper at least ``safety_gap_m`` plus
    ``safety_time_gap_s`` times the speed of the one behind."""
    if follower is not None:
        rear_room = x_m - rules.length_m - follower.at(t_s)
        if rear_room < rules.safety_gap_m + rules.safety_time_gap_s * follower.speed_at(t_s):
            return False
    if leader is not None:
        front_room = leader.at(t_s) - leader.length_m - x_m
        if front_room < rules.safety_gap_m + rules.safety_time_gap_s * speed_mps:
            return False
    return True


def can_start(
    rules: GapRules,
    x_m: float,
    speed_mps: float,
    t_s: float,
    *,
    leader: Car | None,
    follower: Car | None,
    slot_speed_mps: float,
) -> bool:
    """Whether a lane change begun at ``t_s`` fits the gap (the rule of
    :func:`controller.planning.decision.start_fits`)."""
    if x_m > rules.last_start_x_m(speed_mps):
        return False
    band, duration = rules.end_speed_band_mps, rules.lane_change_time_s
    v_end = min(max(slot_speed_mps, speed_mps - band), speed_mps + band)

    def state(tau: float) -> tuple[float, float, float]:
        """(t, x, v) ``tau`` after the start."""
        ramp = min(tau, duration)
        x = x_m + speed_mps * ramp + 0.5 * (v_end - speed_mps) * ramp * ramp / duration
        return t_s + tau, x + v_end * (tau - ramp), speed_mps + (v_end - speed_mps) * ramp / duration

    checks = [state(_MIN_JERK_OVERLAP * duration)]
    if follower is None or rules.follower_reaction_s is None:
        checks.append(state(duration + rules.post_horizon_s))
    else:
        t_react = 0.5 * duration + rules.follower_reaction_s
        t_match = t_react + max(0.0, follower.speed_at(t_s + t_react) - v_end) / rules.follower_decel_mps2
        checks.append(state(max(t_match, duration)))
        follower = follower.reacting(t_s + t_react, v_end, rules.follower_decel_mps2)
    return all(fits(rules, t, x, v, leader, follower) for t, x, v in checks)


def rollout_gap(
    rules: GapRules, *, x_m: float, speed_mps: float, ramp_leader: Car | None, leader: Car | None, follower: Car | None
) -> GapOption:
    """Roll the AV out toward the gap between ``leader`` and ``follower``."""
    v_des, h, n = rules.desired_speed_mps, rules.step_s, max(1, round(rules.horizon_s / rules.step_s))
    slot_speed = v_des if leader is None else min(leader.speed_mps, v_des)
    x, v, cost, ready, first = x_m, speed_mps, 0.0, math.inf, math.nan
    for k in range(n):
        t = k * h
        if ready == math.inf and can_start(
            rules,
            x,
            v,
            t,
            leader=leader,
            follower=follower,
            slot_speed_mps=slot_speed if leader is None else min(leader.speed_at(t), v_des),
        ):
            ready = t
        on_ramp = ready == math.inf
        a = adapt_accel(rules, x_m=x, speed_mps=v, t_s=t, leader=leader, on_ramp=on_ramp)
        if on_ramp:  # and so does the ramp-lane leader
            a = max(min(a, ramp_leader_accel(rules, x, v, t, ramp_leader)), -rules.max_decel_mps2)
        if k == 0:
            first = a
        v_new = min(max(v + a * h, 0.0), v_des)
        cost += (1.0 - 0.5 * (v + v_new) / v_des) * h
        if not on_ramp and follower is not None:  # it slows to the AV's speed behind it
            cost += max(0.0, follower.speed_at(t) - 0.5 * (v + v_new)) / v_des * h
        x += 0.5 * (v + v_new) * h
        v = v_new
    feasible = ready < math.inf
    return GapOption(
        leader=leader,
        follower=follower,
        feasible=feasible,
        ready_s=ready,
        cost_s=cost if feasible else math.inf,
        accel_mps2=first,
        slot_speed_mps=slot_speed,
    )


def evaluate_gaps(
    rules: GapRules, *, x_m: float, speed_mps: float, ramp_leader: Car | None, main: Sequence[Car]
) -> list[GapOption]:
    """Every gap of the main lane ``main`` (any order): ahead of all, then behind each vehicle."""
    cars = sorted(main, key=lambda c: c.x_m, reverse=True)
    bounds: list[Car | None] = [None, *cars, None]
    return [
        rollout_gap(rules, x_m=x_m, speed_mps=speed_mps, ramp_leader=ramp_leader, leader=lead, follower=foll)
        for lead, foll in zip(bounds[:-1], bounds[1:], strict=True)
    ]
