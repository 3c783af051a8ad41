"""Prediction of the surrounding vehicles over the planning horizon (eq. 11's RV/FV).

The paper gives the FV a time index (``x_FV,j``) and the RV none, and does not say
how either moves. Here every obstacle is predicted over the same time samples as
the AV's candidate:

- ``"constant_velocity"`` (default): the vehicle keeps its current speed along its
  current heading, ``x = x0 + v cos(h) t``, ``y = y0 + v sin(h) t``. SUMO's
  background traffic keeps its lane and speed over a few seconds, and this model
  needs no acceleration signal (which SUMO reports with a one-step lag).
- ``"constant_acceleration"``: the current acceleration is held, clamped at speed
  >= 0 (a braking vehicle stops and stays stopped, it never reverses).
- ``"idm_follower"``: a driver, not a constant speed. Every vehicle is an IDM driver
  whose desired speed is its current speed and who has nobody to follow, so it keeps
  that speed (constant velocity), until the AV is in its lane ahead of it: once the
  AV's centre has been within ``follower.reacts_within_m`` of the vehicle's lateral
  position, with the AV's rear ahead of the vehicle's front, for ``follower.reaction_s``,
  the vehicle follows the AV's planned position by IDM, braking at most
  ``follower.max_decel_mps2``. This needs the AV's planned motion at the same times
  (``ego``); without it nobody has anything to react to and the model is constant
  velocity. Leaders never react (the AV is not ahead of them). A vehicle braking
  harder than ``follower.emergency_decel_mps2`` on its own (SUMO's humans' normal limit,
  4.5 m/s^2: beyond it an emergency) is predicted to go on braking, to a stop (an emergency
  is not assumed to end), unless it is behind the AV at the start (for a follower the
  cautious assumption is that it stops braking); without ``ego`` nobody is known to be
  behind the AV, and every such vehicle goes on braking. The margins of the model (a 1 s reaction where
  SUMO's drivers react within a 0.1 s step; at most 2 m/s^2 of braking where they
  can brake 4.5 m/s^2) are stated in ``scenarios/paper.toml`` and
  ``docs/paper-mapping.md``.

Times are relative to the moment of the neighbours' states.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.config import FollowerConfig
from controller.domain.state import Neighbour

MODELS = ("constant_velocity", "constant_acceleration", "idm_follower")
_DEFAULT_FOLLOWER = FollowerConfig()  # frozen: built once, not on every prediction
MAX_SUBSTEP_S = 0.1  # the IDM followers are integrated in steps of at most this (the simulation's step)


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class Prediction:
    """Predicted front-bumper positions and speeds, shape (num_obstacles, *times.shape)."""

    x_m: NDArray[np.float64]
    y_m: NDArray[np.float64]
    speed_mps: NDArray[np.float64]
    length_m: NDArray[np.float64]  # (num_obstacles,)
    width_m: NDArray[np.float64]  # (num_obstacles,)

    @property
    def count(self) -> int:
        return int(self.length_m.shape[0])


@dataclass(frozen=True, eq=False)  # holds arrays
class EgoMotion:
    """The AV's planned motion at the prediction times (what ``idm_follower`` reacts to).

    ``x_m``, ``y_m`` (front bumper) and ``speed_mps`` broadcast against the times: same
    shape, or the times' shape followed by more axes (e.g. one column per candidate).
    The front bumper's lateral position stands for the centre's (they differ by
    L/2 sin(heading), under 0.25 m at the 6 degrees of a lane change).
    """

    x_m: ArrayLike
    y_m: ArrayLike
    speed_mps: ArrayLike
    length_m: float


def predict(
    neighbours: Sequence[Neighbour],
    times_s: ArrayLike,
    *,
    model: str = "constant_velocity",
    ego: EgoMotion | None = None,
    follower: FollowerConfig | None = None,
) -> Prediction:
    """Predict every neighbour at ``times_s`` (any shape, seconds from now).

    ``ego`` and ``follower`` are used by ``"idm_follower"`` only (``follower`` defaults to
    :class:`FollowerConfig`'s values); with ``ego`` the times' first axis must be the
    time axis (non-decreasing along it) and the result has the shape of ``ego``'s arrays.
    """
    if model not in MODELS:
        raise ValueError(f"unknown prediction model {model!r} (known: {', '.join(MODELS)})")
    t = np.asarray(times_s, dtype=float)
    n = len(neighbours)
    st = _states(neighbours)
    f = follower or _DEFAULT_FOLLOWER
    if model == "idm_follower" and ego is not None and n > 0:
        return _idm_followers(st, t, ego, f)
    x0, y0, h, v0, a = st[:, :5].T.reshape((5, n) + (1,) * t.ndim)  # per obstacle, broadcast over time
    if model == "idm_follower":  # nobody to react to: constant velocity, hard braking goes on
        a = np.where(a < -f.emergency_decel_mps2, a, 0.0)
    if model != "constant_velocity":
        # time until a braking vehicle stops (inf when it does not brake)
        brakes = a < 0
        if brakes.any():
            tc = np.minimum(t, np.where(brakes, -v0 / np.where(brakes, a, -1.0), np.inf))
        else:  # nobody brakes: min(t, inf) is t
            tc = t
        dist = v0 * tc + 0.5 * a * tc * tc
        speed = np.maximum(v0 + a * tc, 0.0)
        vx, vy = np.cos(h), np.sin(h)  # displacement = distance along the heading
    else:
        dist = t
        speed = np.repeat(st[:, 3], t.size).reshape((n,) + t.shape)
        vx, vy = v0 * np.cos(h), v0 * np.sin(h)  # displacement = velocity * t
    return Prediction(
        x_m=x0 + vx * dist, y_m=y0 + vy * dist, speed_mps=speed, length_m=st[:, 5].copy(), width_m=st[:, 6].copy()
    )


def predict_blocks(
    neighbours: Sequence[Neighbour],
    times_s: ArrayLike,
    *,
    model: str,
    ego: EgoMotion,
    follower: FollowerConfig | None = None,
    rows: int = 10,
) -> Iterator[tuple[slice, Prediction]]:
    """:func:`predict`'s arrays with ``ego``, by consecutive blocks of at most ``rows`` time rows (the
    times' first axis): each block, with its slice of that axis, as soon as it is known, so a caller
    that has what it needs stops early and the rest is never integrated. Bit for bit the slices of
    :func:`predict`'s arrays (``idm_follower`` integrates row after row either way; the other
    models come as one block)."""
    t = np.asarray(times_s, dtype=float)
    if model != "idm_follower" or not neighbours:
        yield slice(0, t.shape[0] if t.ndim else 1), predict(neighbours, t, model=model, ego=ego, follower=follower)
        return
    yield from _idm_follower_blocks(_states(neighbours), t, ego, follower or _DEFAULT_FOLLOWER, rows)


def _states(neighbours: Sequence[Neighbour]) -> NDArray[np.float64]:
    """Per neighbour: x, y, heading, speed, acceleration, length, width."""
    return np.array(
        [
            (
                o.state.x_m,
                o.state.y_m,
                o.state.heading_rad,
                o.state.speed_mps,
                o.state.accel_mps2,
                o.length_m,
                o.width_m,
            )
            for o in neighbours
        ],
        dtype=float,
    ).reshape(len(neighbours), 7)


def _idm_followers(st: NDArray[np.float64], t: NDArray[np.float64], ego: EgoMotion, f: FollowerConfig) -> Prediction:
    """Integrate every neighbour as an IDM driver that follows the AV once it is in its lane."""
    ((_, pred),) = _idm_follower_blocks(st, t, ego, f, rows=max(1, t.shape[0] if t.ndim else 1))
    return pred


def _idm_follower_blocks(
    st: NDArray[np.float64], t: NDArray[np.float64], ego: EgoMotion, f: FollowerConfig, rows: int
) -> Iterator[tuple[slice, Prediction]]:
    """:func:`_idm_followers` by blocks of ``rows`` time rows (:func:`predict_blocks`).

    The same operations on the same values as the plain loop it replaced (tests/oracles/
    idm_follower_reference.py, bit for bit): what depends on the AV's motion alone (its position
    relative to each neighbour's start) is evaluated for every row at once, and what does not
    change (a neighbour's own braking, its limits) once."""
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
    braking = brake < 0.0
    own = brake / f.accel_mps2 if braking.any() else None  # its braking as IDM's term, when any brakes
    lowest = np.minimum(-f.max_decel_mps2, brake)
    cos_h, sin_h = np.cos(h), np.sin(h)
    inv_v2 = 1.0 / np.maximum(v0, 0.1) ** 2  # it wants the speed it has
    half_delta = 0.5 * f.delta
    c_dv = 1.0 / (2.0 * math.sqrt(f.accel_mps2 * f.comfort_decel_mps2))
    # a row's first substep starts from the previous row's ego state (the first row's: its own)
    rel_x = ex[:, None] - rear0  # (rows, n, ...): the AV's rear against each neighbour's start
    rel_y = ey[:, None] - y0
    s = np.zeros((n,) + shape[1:])  # distance driven along its heading
    v = np.broadcast_to(v0, s.shape).copy()
    entered = np.full(s.shape, math.inf)  # since when the AV has been in its lane ahead of it
    x_start, y_start, h_out = (st[:, i].reshape((n,) + (1,) * ndim) for i in range(3))  # against a block's rows
    cos_out, sin_out = np.cos(h_out), np.sin(h_out)
    t_prev = np.zeros(shape[1:])
    for k0 in range(0, shape[0], rows):
        k1 = min(k0 + rows, shape[0])
        out_s, out_v = np.empty((n, k1 - k0) + shape[1:]), np.empty((n, k1 - k0) + shape[1:])
        for k in range(k0, k1):
            p = max(k - 1, 0)
            span = tt[k] - t_prev
            subs = max(1, math.ceil(float(span.max(initial=0.0)) / MAX_SUBSTEP_S - 1e-9))
            dt = span / subs
            for j in range(subs):  # explicit: each substep from the states at its start
                w = j / subs
                t_now = t_prev + w * span
                if j == 0:
                    dx, dy, v_av = rel_x[p], rel_y[p], ev[p]
                else:
                    x_av, y_av, v_av = (q + w * (c - q) for q, c in ((ex[p], ex[k]), (ey[p], ey[k]), (ev[p], ev[k])))
                    dx, dy = x_av - rear0, y_av - y0
                gap = dx - s * cos_h  # the AV's rear to the neighbour's front
                inside = np.abs(dy - s * sin_h) < f.reacts_within_m
                inside &= gap > 0.0
                np.minimum(entered, t_now, out=entered)
                np.copyto(entered, math.inf, where=~inside)
                acc = 1.0 - (v * v * inv_v2) ** half_delta
                if own is not None:
                    acc = np.where(braking, own, acc)
                reacting = t_now - entered >= f.reaction_s - 1e-9
                if reacting.any():
                    s_star = f.min_gap_m + np.maximum(0.0, v * (f.time_headway_s + (v - v_av) * c_dv))
                    acc -= reacting * (s_star / np.maximum(gap, 0.1)) ** 2
                acc *= f.accel_mps2
                np.maximum(acc, lowest, out=acc)  # np.clip's order: the lower bound, then the upper
                np.minimum(acc, f.accel_mps2, out=acc)
                v_new = np.maximum(v + acc * dt, 0.0)
                s += 0.5 * (v + v_new) * dt
                v = v_new
            out_s[:, k - k0], out_v[:, k - k0] = s, v
            t_prev = tt[k]
        yield (
            slice(k0, k1),
            Prediction(
                x_m=x_start + out_s * cos_out,
                y_m=y_start + out_s * sin_out,
                speed_mps=out_v,
                length_m=st[:, 5].copy(),
                width_m=st[:, 6].copy(),
            ),
        )
