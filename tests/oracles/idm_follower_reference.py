"""The ``idm_follower`` prediction as it was integrated before it was sped up: the oracle of
:func:`controller.domain.prediction._idm_followers` (docs/performance.md, "Fleets"), which must give
the same arrays bit for bit (tests/unit/test_prediction_blocks.py). Each substep from the states at
its start, every operation on the full (neighbours, *times[1:]) arrays. And the proposed method's
follower check on it as it was, over every time (no early stop).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controller.config import FollowerConfig
from controller.domain.prediction import MAX_SUBSTEP_S, EgoMotion, Prediction, predict


def idm_followers(st: NDArray[np.float64], t: NDArray[np.float64], ego: EgoMotion, f: FollowerConfig) -> Prediction:
    """Every neighbour integrated as an IDM driver that follows the AV once it is in its lane."""
    arrays = [np.asarray(a, dtype=float) for a in (ego.x_m, ego.y_m, ego.speed_mps)]
    if t.ndim == 0 or any(0 < a.ndim < t.ndim for a in arrays):
        raise ValueError("idm_follower: the times need a time axis, and the ego motion the times' axes first")
    ndim = max(t.ndim, *(a.ndim for a in arrays))
    shape = np.broadcast_shapes(t.shape + (1,) * (ndim - t.ndim), *(a.shape for a in arrays))
    tt = np.broadcast_to(t.reshape(t.shape + (1,) * (ndim - t.ndim)), shape)
    ex, ey, ev = (np.broadcast_to(a, shape) for a in arrays)
    n = st.shape[0]
    col = (n,) + (1,) * (ndim - 1)  # a neighbour's constants against one time row
    x0, y0, h, v0, a0 = (st[:, i].reshape(col) for i in range(5))
    rear0 = x0 + ego.length_m  # the AV's rear is ahead of the neighbour's front when x_AV > this + s cos(h)
    # its own emergency braking goes on, to a stop; not a follower's (behind the AV at the
    # start): that it stops braking is the cautious assumption about a vehicle behind
    brake = np.where((a0 < -f.emergency_decel_mps2) & (ex[0] - rear0 <= 0.0), a0, 0.0)
    cos_h, sin_h = np.cos(h), np.sin(h)
    inv_v2 = 1.0 / np.maximum(v0, 0.1) ** 2  # it wants the speed it has
    half_delta = 0.5 * f.delta
    c_dv = 1.0 / (2.0 * math.sqrt(f.accel_mps2 * f.comfort_decel_mps2))
    s = np.zeros((n,) + shape[1:])  # distance driven along its heading
    v = np.broadcast_to(v0, s.shape).copy()
    entered = np.full(s.shape, math.inf)  # since when the AV has been in its lane ahead of it
    out_s, out_v = np.empty((n,) + shape), np.empty((n,) + shape)
    t_prev, e_prev = np.zeros(shape[1:]), (ex[0], ey[0], ev[0])  # the AV holds its first state until t[0]
    for k in range(shape[0]):
        span = tt[k] - t_prev
        subs = max(1, math.ceil(float(span.max(initial=0.0)) / MAX_SUBSTEP_S - 1e-9))
        dt = span / subs
        for j in range(subs):  # explicit: each substep from the states at its start
            w = j / subs
            t_now = t_prev + w * span
            if j == 0:
                x_av, y_av, v_av = e_prev
            else:
                x_av, y_av, v_av = (p + w * (c - p) for p, c in zip(e_prev, (ex[k], ey[k], ev[k]), strict=True))
            gap = x_av - rear0 - s * cos_h  # the AV's rear to the neighbour's front
            inside = (np.abs(y_av - y0 - s * sin_h) < f.reacts_within_m) & (gap > 0.0)
            np.minimum(entered, t_now, out=entered)
            entered[~inside] = math.inf
            acc = np.where(brake < 0.0, brake / f.accel_mps2, 1.0 - (v * v * inv_v2) ** half_delta)
            reacting = t_now - entered >= f.reaction_s - 1e-9
            if reacting.any():
                s_star = f.min_gap_m + np.maximum(0.0, v * (f.time_headway_s + (v - v_av) * c_dv))
                acc -= reacting * (s_star / np.maximum(gap, 0.1)) ** 2
            acc = np.clip(f.accel_mps2 * acc, np.minimum(-f.max_decel_mps2, brake), f.accel_mps2)
            v_new = np.maximum(v + acc * dt, 0.0)
            s += 0.5 * (v + v_new) * dt
            v = v_new
        out_s[:, k], out_v[:, k] = s, v
        t_prev, e_prev = tt[k], (ex[k], ey[k], ev[k])
    x0, y0, h = (st[:, i].reshape((n,) + (1,) * ndim) for i in range(3))
    return Prediction(
        x_m=x0 + out_s * np.cos(h),
        y_m=y0 + out_s * np.sin(h),
        speed_mps=out_v,
        length_m=st[:, 5].copy(),
        width_m=st[:, 6].copy(),
    )


def full_follower_check(method: Any, t: Any, x: Any, y: Any, v: Any, followers: Any) -> np.ndarray:
    """``ProposedMethod._follower_conflicts`` as it was: the whole prediction, then the planner's gap
    rule at every time (no early stop)."""
    p, veh = method.sc.planner, method.sc.vehicle
    ego = EgoMotion(x_m=x, y_m=y, speed_mps=v, length_m=veh.length_m)
    pred = predict(followers, t, model=p.prediction, ego=ego, follower=p.follower)
    width, length = pred.width_m[:, None, None], pred.length_m[:, None, None]
    overlap = np.abs(y - pred.y_m) < 0.5 * (veh.width_m + width) + p.lateral_margin_m
    av_ahead = x >= pred.x_m
    gap = np.where(av_ahead, x - veh.length_m - pred.x_m, pred.x_m - length - x)
    need = p.safety_gap_m + p.safety_time_gap_s * np.where(av_ahead, pred.speed_mps, v)
    return np.asarray((overlap & (gap < need)).any(axis=(0, 1)))
