"""Kinematic bicycle model (eq. 1), the boundary conditions it gives eq. 7, and limits.

Eq. 1: ``x' = v cos(phi)``, ``y' = v sin(phi)``, ``phi' = v tan(delta) / L`` with speed v
and steering angle delta as inputs and wheelbase L (``VehicleConfig.wheelbase_m``).
The paper does not say which point of the body the model describes; the project
applies it to the reference point of :class:`~controller.domain.state.VehicleState` (the front
bumper centre), which is the point SUMO's ``moveToXY`` places.

Path curvature and steering are tied by ``kappa = tan(delta) / L``. For a path
y(x) with slope y' = dy/dx the curvature is ``kappa = y'' / (1 + y'^2)^(3/2)``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.config import VehicleConfig
from controller.domain.state import VehicleState


def curvature_from_steer(steer_rad: ArrayLike, *, wheelbase_m: float) -> NDArray[np.float64] | float:
    """kappa = tan(delta) / L (1/m)."""
    return np.tan(steer_rad) / wheelbase_m


def steer_from_curvature(curvature_per_m: ArrayLike, *, wheelbase_m: float) -> NDArray[np.float64] | float:
    """delta = atan(L kappa) (rad), the inverse of :func:`curvature_from_steer`."""
    return np.arctan(wheelbase_m * np.asarray(curvature_per_m))


def rate_limited_steer(steer_rad: float, *, held_rad: float, max_rate_radps: float, dt_s: float) -> float:
    """``steer_rad`` as far as the actuator can turn from ``held_rad`` within ``dt_s`` at ``max_rate_radps``."""
    reach = max_rate_radps * dt_s
    return min(max(steer_rad, held_rad - reach), held_rad + reach)


def step(state: VehicleState, *, speed_mps: float, steer_rad: float, dt_s: float, wheelbase_m: float) -> VehicleState:
    """Advance eq. 1 by ``dt_s`` with speed and steering held constant.

    Exact integration: with constant v and delta the point moves on a circular arc
    (a straight line when delta = 0). The chord form ``v dt sinc(dphi/2)`` is
    stable as the curvature goes to zero. ``accel_mps2`` is the speed change over
    the step divided by ``dt_s``.
    """
    kappa = math.tan(steer_rad) / wheelbase_m
    dphi = speed_mps * kappa * dt_s
    half = 0.5 * dphi
    chord = speed_mps * dt_s * (math.sin(half) / half if abs(half) > 1e-12 else 1.0 - half * half / 6.0)
    mid = state.heading_rad + half
    return VehicleState(
        x_m=state.x_m + chord * math.cos(mid),
        y_m=state.y_m + chord * math.sin(mid),
        heading_rad=state.heading_rad + dphi,
        speed_mps=speed_mps,
        accel_mps2=(speed_mps - state.speed_mps) / dt_s,
        steer_rad=steer_rad,
    )


def yx_start(state: VehicleState, *, wheelbase_m: float) -> tuple[float, float, float]:
    """Start conditions of the y-x quintic (eq. 7): (y_s, y'_s, y''_s).

    ``y' = tan(phi)``; ``y'' = (1 + y'^2)^(3/2) tan(delta) / L`` because the path
    curvature y''/(1 + y'^2)^(3/2) equals the bicycle's tan(delta)/L. The paper's
    ``x = 0`` at the start means y is a function of x - x_s.
    """
    slope = math.tan(state.heading_rad)
    kappa = math.tan(state.steer_rad) / wheelbase_m
    return state.y_m, slope, (1.0 + slope * slope) ** 1.5 * kappa


def xt_start(state: VehicleState, *, wheelbase_m: float) -> tuple[float, float, float]:
    """Start conditions of the x-t quintic (eq. 7): (0, x'_s, x''_s).

    ``x' = v cos(phi)`` (eq. 1); differentiating it,
    ``x'' = a cos(phi) - v sin(phi) phi' = a cos(phi) - v^2 tan(delta) sin(phi) / L``.
    The paper prints ``+ v^2 tan(delta) sin(phi) / L``: a sign error (with the plus
    sign a replan from a state on a previous plan would not continue its x''). x is
    relative to x_s, hence 0.
    """
    phi, v = state.heading_rad, state.speed_mps
    kappa = math.tan(state.steer_rad) / wheelbase_m
    return 0.0, v * math.cos(phi), state.accel_mps2 * math.cos(phi) - v * v * kappa * math.sin(phi)


_Arrays3 = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]


def motion_along_path(
    *, x_dot_mps: ArrayLike, x_ddot_mps2: ArrayLike, slope: ArrayLike, slope_dx_per_m: ArrayLike
) -> _Arrays3:
    """(speed, tangential accel, curvature) of a motion given as y(x) and x(t).

    With x' = dx/dt, y' = dy/dx and q = 1 + y'^2: speed ``v = x' sqrt(q)`` (signed
    like x', so reversing shows as negative speed), curvature
    ``kappa = y'' / q^(3/2)``, and ``a = dv/dt = x'' sqrt(q) + v^2 kappa y'`` (the
    second term is the change of sqrt(q) along the path).
    """
    xd, xdd, yp, ypp = (np.asarray(v, dtype=float) for v in (x_dot_mps, x_ddot_mps2, slope, slope_dx_per_m))
    q = 1.0 + yp * yp
    root = np.sqrt(q)
    v = xd * root
    kappa = ypp / (q * root)
    return v, xdd * root + v * v * kappa * yp, kappa


def motion_along_path_scalar(
    *, x_dot_mps: float, x_ddot_mps2: float, slope: float, slope_dx_per_m: float
) -> tuple[float, float, float]:
    """:func:`motion_along_path` of one sample in plain floats: the same operations in the same
    order (IEEE double, and ``math.sqrt`` is correctly rounded as ``np.sqrt`` is), so the same
    numbers, without numpy's cost per call on 0-d arrays (one trajectory sample per control step)."""
    q = 1.0 + slope * slope
    root = math.sqrt(q)
    v = x_dot_mps * root
    kappa = slope_dx_per_m / (q * root)
    return v, x_ddot_mps2 * root + v * v * kappa * slope, kappa


def limits_on_curve(vehicle: VehicleConfig, *, curvature_per_m: float, speed_mps: float) -> VehicleConfig:
    """The vehicle's limits for a path planned in lane coordinates along a lane that itself
    turns with curvature up to ``|curvature_per_m|``.

    The path's curvature on the road is its curvature in lane coordinates plus the lane's
    (to first order in offset x lane curvature, a few per cent on any road curve a lane
    change is made on), so the steering limit of eq. 1, kappa = tan(delta) / L, leaves
    tan(delta_max) / L - |kappa_ref| to the manoeuvre, and the lateral acceleration
    v^2 kappa leaves a_lat_max - v^2 |kappa_ref| at speeds up to ``speed_mps``. A straight
    lane leaves the limits as they are (the same object). Raises ValueError when the curve
    alone uses them up.
    """
    k = abs(curvature_per_m)
    if k == 0.0:
        return vehicle
    k_left = math.tan(vehicle.max_steer_rad) / vehicle.wheelbase_m - k
    a_left = vehicle.max_lat_accel_mps2 - speed_mps * speed_mps * k
    if k_left <= 0.0 or a_left <= 0.0:
        raise ValueError(
            f"the lane's curvature {k:.4g} 1/m leaves no room within vehicle.max_steer_rad and "
            f"vehicle.max_lat_accel_mps2 at {speed_mps:g} m/s (radius {1.0 / k:.4g} m)"
        )
    return dataclasses.replace(
        vehicle, max_steer_rad=math.atan(k_left * vehicle.wheelbase_m), max_lat_accel_mps2=a_left
    )


def steer_rate_along_path(
    *,
    x_dot_mps: ArrayLike,
    slope: ArrayLike,
    slope_dx_per_m: ArrayLike,
    slope_dx2_per_m2: ArrayLike,
    wheelbase_m: float,
) -> NDArray[np.float64]:
    """The steering rate delta' (rad/s) that drives y(x) at x' = dx/dt on eq. 1.

    delta = atan(L kappa) (:func:`steer_from_curvature`), so ``delta' = L kappa' / (1 + (L kappa)^2)``
    with ``kappa' = (d kappa/dx) x'`` and, from kappa = y''/q^(3/2) with q = 1 + y'^2,
    ``d kappa/dx = (y''' q - 3 y' y''^2) / q^(5/2)`` (``slope_dx2_per_m2`` is y''').
    """
    xd, yp, ypp, yppp = (np.asarray(v, dtype=float) for v in (x_dot_mps, slope, slope_dx_per_m, slope_dx2_per_m2))
    q = 1.0 + yp * yp
    root = np.sqrt(q)
    lk = wheelbase_m * ypp / (q * root)
    rate: NDArray[np.float64] = wheelbase_m * xd * (yppp * q - 3.0 * yp * ypp * ypp) / (q * q * root) / (1.0 + lk * lk)
    return rate


# Reason codes shared by :meth:`Limits.violation` and the planner's candidate table.
LIMIT_REASONS = ("speed", "accel", "curvature", "lat_accel", "steer_rate")


@dataclass(frozen=True, slots=True)
class Limits:
    """Feasibility limits of a candidate trajectory, from :class:`VehicleConfig`.

    ``rel_tol`` widens every bound by that fraction of max(1, |bound|) so that a
    start state lying exactly on a limit is not rejected by rounding (the sample
    arithmetic of the planner may run in float32).
    """

    min_speed_mps: float
    max_speed_mps: float
    max_accel_mps2: float
    max_decel_mps2: float
    max_curvature_per_m: float
    max_lat_accel_mps2: float
    max_steer_rate_radps: float = math.inf  # inf: not checked (the planner then skips the rate)
    rel_tol: float = 1e-6

    @classmethod
    def from_config(cls, cfg: VehicleConfig, *, max_steer_rate_radps: float = math.inf) -> Limits:
        """``max_steer_rate_radps``: the steering actuator's rate limit (``tracking.max_steer_rate_radps``)."""
        return cls(
            min_speed_mps=cfg.min_speed_mps,
            max_speed_mps=cfg.max_speed_mps,
            max_accel_mps2=cfg.max_accel_mps2,
            max_decel_mps2=cfg.max_decel_mps2,
            # the steering limit is a curvature limit through kappa = tan(delta)/L
            max_curvature_per_m=math.tan(cfg.max_steer_rad) / cfg.wheelbase_m,
            max_lat_accel_mps2=cfg.max_lat_accel_mps2,
            max_steer_rate_radps=max_steer_rate_radps,
        )

    def _widen(self, bound: float, sign: float) -> float:
        return bound + sign * self.rel_tol * max(1.0, abs(bound))

    def bounds(self) -> dict[str, tuple[float, float]]:
        """Tolerance-widened (lo, hi) per reason of :data:`LIMIT_REASONS`."""
        return {
            "speed": (self._widen(self.min_speed_mps, -1), self._widen(self.max_speed_mps, 1)),
            "accel": (self._widen(-self.max_decel_mps2, -1), self._widen(self.max_accel_mps2, 1)),
            "curvature": (self._widen(-self.max_curvature_per_m, -1), self._widen(self.max_curvature_per_m, 1)),
            "lat_accel": (self._widen(-self.max_lat_accel_mps2, -1), self._widen(self.max_lat_accel_mps2, 1)),
            "steer_rate": (self._widen(-self.max_steer_rate_radps, -1), self._widen(self.max_steer_rate_radps, 1)),
        }

    def violation(
        self,
        *,
        speed_mps: ArrayLike,
        accel_mps2: ArrayLike,
        curvature_per_m: ArrayLike,
        steer_rate_radps: ArrayLike = 0.0,
    ) -> str | None:
        """First reason (in :data:`LIMIT_REASONS` order) any sample violates, else None.

        Speed is signed (negative = reversing, below any min speed >= 0); the
        lateral acceleration is ``v^2 kappa``; the steering rate as :func:`steer_rate_along_path` gives it.
        """
        values = {
            "speed": np.asarray(speed_mps),
            "accel": np.asarray(accel_mps2),
            "curvature": np.asarray(curvature_per_m),
            "lat_accel": np.asarray(speed_mps) ** 2 * np.asarray(curvature_per_m),
            "steer_rate": np.asarray(steer_rate_radps),
        }
        for name, (lo, hi) in self.bounds().items():
            v = values[name]
            if np.any(v < lo) or np.any(v > hi):
                return name
        return None
