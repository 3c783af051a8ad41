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

Times are relative to the moment of the neighbours' states.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .state import Neighbour

MODELS = ("constant_velocity", "constant_acceleration")


@dataclass(frozen=True)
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


def predict(neighbours: Sequence[Neighbour], times_s: ArrayLike, *, model: str = "constant_velocity") -> Prediction:
    """Predict every neighbour at ``times_s`` (any shape, seconds from now)."""
    if model not in MODELS:
        raise ValueError(f"unknown prediction model {model!r} (known: {', '.join(MODELS)})")
    t = np.asarray(times_s, dtype=float)
    n = len(neighbours)
    col = (n,) + (1,) * t.ndim  # per-obstacle scalars broadcast over the time axes

    def per_obstacle(values: list[float]) -> NDArray[np.float64]:
        return np.asarray(values, dtype=float).reshape(col)

    x0 = per_obstacle([o.state.x_m for o in neighbours])
    y0 = per_obstacle([o.state.y_m for o in neighbours])
    h = per_obstacle([o.state.heading_rad for o in neighbours])
    v0 = per_obstacle([o.state.speed_mps for o in neighbours])
    if model == "constant_velocity":
        dist = v0 * t
        speed = np.broadcast_to(v0, (n,) + t.shape).copy()
    else:
        a = per_obstacle([o.state.accel_mps2 for o in neighbours])
        # time until a braking vehicle stops (inf when it does not brake)
        t_stop = np.where(a < 0, -v0 / np.where(a < 0, a, -1.0), np.inf)
        tc = np.minimum(t, t_stop)
        dist = v0 * tc + 0.5 * a * tc * tc
        speed = np.maximum(v0 + a * tc, 0.0)
    return Prediction(
        x_m=x0 + dist * np.cos(h),
        y_m=y0 + dist * np.sin(h),
        speed_mps=speed,
        length_m=np.asarray([o.length_m for o in neighbours], dtype=float),
        width_m=np.asarray([o.width_m for o in neighbours], dtype=float),
    )
