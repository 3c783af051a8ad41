"""Accumulated unsatisfactory level (eqs 2-4) and the lane-change trigger.

Eq. 3: ``C_AV += (V_des - v_AV) / V_des * dt`` every step; eq. 4 the same for the
virtual main-lane vehicle, ``C_vir += (V_des - V_vir) / V_des * dt``. Eq. 2 prints
``* t`` (the time point), which would weight late steps more and makes the units
inconsistent with eqs 3-4; the per-step ``dt`` form is used. Both sums are seconds
of "time lost at the desired speed"; driving faster than V_des lowers them.

Trigger rule (the paper only says "exceeds a predefined threshold"): change lanes
when

    C_AV >= threshold_s  and  C_AV - C_vir >= gain_threshold_s

that is, the AV has lost enough time on the ramp *and* the main lane is not worse
than the ramp (this is how C_vir enters: a congested main lane, whose virtual
vehicle is as unsatisfied as the AV, holds the decision back) -- or mandatorily
when the distance to the ramp end is at most ``mandatory_distance_m``.

Reset: only :meth:`Unsatisfaction.reset` clears the sums (the loop calls it when
the merge completes). An aborted lane change does not reset them, so the decision
fires again as soon as the planner finds a safe candidate.
"""

from __future__ import annotations

import math

from controller.config import DecisionConfig, Scenario
from controller.domain.state import Lane, Snapshot

# Slack on the threshold comparisons so float summation of n equal steps triggers
# at the step the exact arithmetic gives (see :func:`decision_time_s`).
_TOL = 1e-9


class Unsatisfaction:
    """Per-step accumulator of C_AV and C_vir (eqs 3-4) with the trigger rule."""

    def __init__(self, cfg: DecisionConfig, *, desired_speed_mps: float, step_s: float) -> None:
        if desired_speed_mps <= 0 or step_s <= 0:
            raise ValueError("desired_speed_mps and step_s must be > 0")
        self._cfg = cfg
        self._v_des = desired_speed_mps
        self._dt = step_s
        self._c_av = 0.0
        self._c_vir = 0.0

    @property
    def c_av_s(self) -> float:
        """C_AV (eq. 3), seconds."""
        return self._c_av

    @property
    def c_vir_s(self) -> float:
        """C_vir (eq. 4), seconds."""
        return self._c_vir

    def update(self, v_av_mps: float, v_vir_mps: float | None) -> None:
        """Add one step of eqs 3-4. ``v_vir_mps=None`` (empty main-lane window) counts as V_des."""
        v_vir = self._v_des if v_vir_mps is None else v_vir_mps
        self._c_av += (self._v_des - v_av_mps) / self._v_des * self._dt
        self._c_vir += (self._v_des - v_vir) / self._v_des * self._dt

    def should_change(self, *, distance_to_ramp_end_m: float) -> bool:
        """The trigger rule of the module docstring."""
        if distance_to_ramp_end_m <= self._cfg.mandatory_distance_m:
            return True
        return (
            self._c_av >= self._cfg.threshold_s - _TOL and self._c_av - self._c_vir >= self._cfg.gain_threshold_s - _TOL
        )

    def reset(self) -> None:
        """Clear both sums (merge completed)."""
        self._c_av = 0.0
        self._c_vir = 0.0


def virtual_main_speed(snap: Snapshot, sc: Scenario) -> float:
    """V_vir of eq. 4 (m/s): the speed a vehicle in the main lane beside the AV would have.

    Contract (tests/unit/test_decision.py holds it; a new V_vir keeps this signature):

    - the vehicle is the nearest of ``snap.neighbours`` on ``Lane.MAIN`` whose front bumper
      is ahead of the AV's rear, ``x > snap.av.x_m - sc.vehicle.length_m`` (alongside or
      ahead); ramp-lane vehicles never count, whatever their position or speed;
    - it counts only within the window: its front bumper at most
      ``sc.decision.vir_lookahead_m`` ahead of the AV's (the boundary included);
    - V_vir is its speed capped at ``sc.av.desired_speed_mps`` (V_des); V_des when the
      window holds no main-lane vehicle (an empty main lane costs nothing, so C_vir stays
      0 and the gain condition of the trigger rule reduces to C_AV >= gain_threshold_s).
    """
    v_des = sc.av.desired_speed_mps
    lead = snap.leader(Lane.MAIN, x_m=snap.av.x_m - sc.vehicle.length_m)
    if lead is None or lead.state.x_m - snap.av.x_m > sc.decision.vir_lookahead_m:
        return v_des
    return min(lead.state.speed_mps, v_des)


def decision_time_s(
    *,
    threshold_s: float,
    gain_threshold_s: float,
    desired_speed_mps: float,
    speed_mps: float,
    step_s: float,
    vir_speed_mps: float | None = None,
) -> float:
    """Analytic time of the (non-mandatory) trigger at constant speeds.

    After k updates C_AV = k r dt with r = (V_des - v)/V_des, and C_AV - C_vir =
    k g dt with g = r - r_vir. The decision time is k* dt for the first k* >= 1 with
    ``k r dt >= threshold`` and ``k g dt >= gain`` (same slack as
    :meth:`Unsatisfaction.should_change`); for a positive rate that is
    ``k >= threshold / (r dt)``, i.e. ``threshold / r`` rounded up to the step.
    Returns inf when no k satisfies both.
    """
    v_vir = desired_speed_mps if vir_speed_mps is None else vir_speed_mps
    r_av = (desired_speed_mps - speed_mps) / desired_speed_mps
    r_gain = r_av - (desired_speed_mps - v_vir) / desired_speed_mps
    k_lo, k_hi = 1, math.inf
    for need, rate in ((threshold_s, r_av), (gain_threshold_s, r_gain)):
        bound = (need - _TOL) / (rate * step_s) if rate != 0 else None
        if rate > 0:
            assert bound is not None  # rate != 0
            k_lo = max(k_lo, math.ceil(bound))
        elif rate < 0:
            assert bound is not None  # rate != 0
            k_hi = min(k_hi, math.floor(bound))
        elif need - _TOL > 0:
            return math.inf
    return k_lo * step_s if k_lo <= k_hi else math.inf
