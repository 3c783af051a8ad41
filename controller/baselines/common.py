"""Shared types and helpers of the lane-change trajectory baselines (paper Figs 4-5).

Every baseline (quintic, Bezier, B-spline, MPC, NMPC) starts from the same
:class:`LaneChangeSpec` and returns the same :class:`Trajectory`; curvature,
lateral acceleration and jerk of all of them come from one function,
:func:`trajectory_profile`, which sees only the samples (t, x, y), so no method
is measured by its own formula.

Coordinates are the road frame of :mod:`controller.domain.state` (x along the road, y
lateral, heading from +x counter-clockwise). The bicycle model of eq. 1 is
applied to the trajectory's reference point, as the planner's eq. 7 does.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from time import perf_counter
from typing import TYPE_CHECKING, Protocol

import numpy as np

from controller.config import VehicleConfig
from controller.domain.state import VehicleState
from controller.fields import from_fields

if TYPE_CHECKING:
    import casadi as ca


class TrajectoryError(RuntimeError):
    """A baseline could not produce a trajectory (solver failure, infeasible spec)."""


# Not in VehicleConfig; a passenger car's road-wheel rate is ~0.3-0.6 rad/s.
MAX_STEER_RATE_RADPS = 0.4


@dataclass(frozen=True)
class VehicleLimits:
    """Actuator and speed limits the optimisation baselines respect."""

    max_steer_rad: float
    max_accel_mps2: float
    max_decel_mps2: float  # positive number: the largest braking magnitude
    min_speed_mps: float
    max_speed_mps: float
    max_steer_rate_radps: float = MAX_STEER_RATE_RADPS

    @classmethod
    def from_vehicle_config(cls, cfg: VehicleConfig) -> VehicleLimits:
        return from_fields(cls, cfg, max_steer_rate_radps=MAX_STEER_RATE_RADPS)


@dataclass(frozen=True)
class LaneChangeSpec:
    """Boundary conditions shared by all baselines.

    Start: the full state ``start`` (position, heading, speed, acceleration and
    steering angle, as in eq. 7's x = 0 / t = 0 conditions). End, at
    ``t = duration_s``: x = ``x_end_m`` (absolute), y = ``y_end_m``, heading 0,
    speed ``v_end_mps`` and no lateral or longitudinal acceleration (eq. 7's
    x = x_e / t = t_e conditions).
    """

    start: VehicleState
    x_end_m: float
    duration_s: float
    y_end_m: float
    v_end_mps: float
    wheelbase_m: float
    limits: VehicleLimits

    def __post_init__(self) -> None:
        if not self.duration_s > 0.0:
            raise ValueError(f"duration_s must be > 0, got {self.duration_s}")
        if not self.x_end_m > self.start.x_m:
            raise ValueError(f"x_end_m ({self.x_end_m}) must lie ahead of the start ({self.start.x_m})")
        if not self.wheelbase_m > 0.0:
            raise ValueError(f"wheelbase_m must be > 0, got {self.wheelbase_m}")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Time-sampled lane change of one method (arrays of equal length, t_s from 0).

    ``steer_rad``/``accel_mps2`` are the model inputs of the optimisation
    baselines, held over [t_k, t_k+1) (the last sample repeats the last input);
    ``None`` for the geometric methods.
    """

    method: str
    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray
    speed_mps: np.ndarray
    solve_time_s: float
    status: str = "ok"
    steer_rad: np.ndarray | None = None
    accel_mps2: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.t_s)
        arrays = {"x_m": self.x_m, "y_m": self.y_m, "heading_rad": self.heading_rad, "speed_mps": self.speed_mps}
        for name, arr in arrays.items():
            if len(arr) != n:
                raise ValueError(f"{self.method}: {name} has {len(arr)} samples, t_s has {n}")
        if n < 5:
            raise ValueError(f"{self.method}: needs at least 5 samples, got {n}")

    def end_state(self) -> VehicleState:
        return VehicleState(
            x_m=float(self.x_m[-1]),
            y_m=float(self.y_m[-1]),
            heading_rad=float(self.heading_rad[-1]),
            speed_mps=float(self.speed_mps[-1]),
        )


@dataclass(frozen=True, eq=False)
class TrajectoryProfile:
    """Per-sample derived quantities (see :func:`trajectory_profile`)."""

    curvature_1pm: np.ndarray
    lat_accel_mps2: np.ndarray
    lon_accel_mps2: np.ndarray
    lat_jerk_mps3: np.ndarray
    lon_jerk_mps3: np.ndarray
    segment_length_m: np.ndarray  # polyline segment lengths, one fewer than samples


DERIVATIVE_WINDOW = 5  # samples per local fit: exact for quartics, short enough not to ring at input steps


def _stencil(position: int, order: int) -> np.ndarray:
    """Weights giving the ``order``-th derivative (unit step) at sample ``position`` of the
    polynomial through the window's samples: row ``order`` of the inverse Vandermonde."""
    offsets = np.arange(DERIVATIVE_WINDOW) - position
    vander = offsets[:, None] ** np.arange(DERIVATIVE_WINDOW)[None, :]
    weights: np.ndarray = np.linalg.inv(vander)[order] * math.factorial(order)
    return weights


def sample_derivative(values: np.ndarray, *, step_s: float, order: int) -> np.ndarray:
    """d^order/dt^order of uniformly sampled values by local polynomial interpolation.

    Each sample's derivative comes from the degree-4 polynomial through the 5
    samples centred on it (shifted inward at the two ends); a Savitzky-Golay
    filter of polyorder = window - 1, i.e. no smoothing. Nested ``numpy.gradient``
    would put an O(1) error on the third derivative at the ends; this is
    consistent for every order up to the last sample.
    """
    w, half, n = DERIVATIVE_WINDOW, DERIVATIVE_WINDOW // 2, len(values)
    out = np.empty(n)
    # interior: the centred stencil slid along (correlation, not convolution)
    out[half : n - half] = np.lib.stride_tricks.sliding_window_view(values, w) @ _stencil(half, order)
    for p in range(half):  # the ends: the first / last window, evaluated off-centre
        out[p] = values[:w] @ _stencil(p, order)
        out[n - 1 - p] = values[n - w :] @ _stencil(w - 1 - p, order)
    return out / step_s**order


def trajectory_profile(traj: Trajectory) -> TrajectoryProfile:
    """Curvature, body-frame accelerations and jerks from the samples (t, x, y) alone.

    With velocity v = (x1, y1), acceleration (x2, y2) and jerk (x3, y3) from
    :func:`sample_derivative` and s = |v|:

    - curvature        kappa = (x1 y2 - y1 x2) / s^3
    - lateral accel    a_lat = (x1 y2 - y1 x2) / s        (= s^2 kappa)
    - longitudinal     a_lon = (x1 x2 + y1 y2) / s
    - lateral jerk     d(a_lat)/dt = (x1 y3 - y1 x3) / s - a_lat a_lon / s
    - longitudinal     d(a_lon)/dt = (x2^2 + y2^2 + x1 x3 + y1 y3) / s - a_lon^2 / s

    Heading and speed arrays are not used, so no method is measured by its own
    parametrisation.
    """
    t, x, y = traj.t_s, traj.x_m, traj.y_m
    steps = np.diff(t)
    step = float(steps.mean())
    if np.ptp(steps) > 1e-9 * max(1.0, step):
        raise ValueError(f"{traj.method}: trajectory_profile needs uniformly spaced samples")
    x1, x2, x3 = (sample_derivative(x, step_s=step, order=k) for k in (1, 2, 3))
    y1, y2, y3 = (sample_derivative(y, step_s=step, order=k) for k in (1, 2, 3))
    s = np.hypot(x1, y1)
    if np.any(s <= 1e-9):
        raise TrajectoryError(f"{traj.method}: curvature undefined where the speed is zero")
    cross = x1 * y2 - y1 * x2
    a_lat = cross / s
    a_lon = (x1 * x2 + y1 * y2) / s
    return TrajectoryProfile(
        curvature_1pm=cross / s**3,
        lat_accel_mps2=a_lat,
        lon_accel_mps2=a_lon,
        lat_jerk_mps3=(x1 * y3 - y1 * x3) / s - a_lat * a_lon / s,
        lon_jerk_mps3=(x2**2 + y2**2 + x1 * x3 + y1 * y3) / s - a_lon**2 / s,
        segment_length_m=np.hypot(np.diff(x), np.diff(y)),
    )


def trajectory_metrics(traj: Trajectory) -> dict[str, float]:
    """The comparison-table numbers of one trajectory.

    Mean absolute curvature is arc-length weighted (trapezoid over the polyline),
    i.e. total absolute turning over length; the bending energy int kappa^2 ds the same
    trapezoid of kappa^2; max jerk is the largest magnitude of (lateral, longitudinal)
    jerk over the samples.
    """
    p = trajectory_profile(traj)
    abs_k = np.abs(p.curvature_1pm)
    length = float(p.segment_length_m.sum())

    def along(v: np.ndarray) -> float:  # trapezoid over the polyline's arc length
        return float(np.sum(0.5 * (v[1:] + v[:-1]) * p.segment_length_m))

    return {
        "mean_abs_curvature_1pm": along(abs_k) / length,
        "max_abs_curvature_1pm": float(abs_k.max()),
        "curvature_sq_integral_1pm": along(abs_k**2),
        "max_lat_accel_mps2": float(np.abs(p.lat_accel_mps2).max()),
        "max_jerk_mps3": float(np.hypot(p.lat_jerk_mps3, p.lon_jerk_mps3).max()),
        "length_m": length,
        "duration_s": float(traj.t_s[-1] - traj.t_s[0]),
        "solve_time_s": float(traj.solve_time_s),
    }


def sample_times(duration_s: float, *, step_s: float) -> np.ndarray:
    """Uniform times 0..duration_s with the step rounded so the end is a sample."""
    n = max(4, int(round(duration_s / step_s)))
    return np.linspace(0.0, duration_s, n + 1)


def boundary_derivatives(spec: LaneChangeSpec) -> tuple[np.ndarray, np.ndarray]:
    """(3, 2) arrays [position, velocity, acceleration] in (x, y) at t = 0 and t = T.

    Start acceleration from eq. 1 with the state's accel a and steering delta:
    d/dt (v cos phi, v sin phi) = a (cos, sin) + v^2 tan(delta)/L (-sin, cos).
    This is eq. 7's x-t start condition with the sign READING.md asks to check
    (minus on the sin term). The end is straight at constant speed.
    """
    s = spec.start
    c, si = np.cos(s.heading_rad), np.sin(s.heading_rad)
    turn = s.speed_mps**2 * np.tan(s.steer_rad) / spec.wheelbase_m
    start = np.array(
        [
            [s.x_m, s.y_m],
            [s.speed_mps * c, s.speed_mps * si],
            [s.accel_mps2 * c - turn * si, s.accel_mps2 * si + turn * c],
        ]
    )
    end = np.array([[spec.x_end_m, spec.y_end_m], [spec.v_end_mps, 0.0], [0.0, 0.0]])
    return start, end


class Curve(Protocol):
    """A time-parametrised curve with a derivative, as scipy's BPoly and BSpline."""

    def __call__(self, x: np.ndarray, /) -> np.ndarray: ...

    def derivative(self) -> Curve: ...


def trajectory_from_curve(method: str, t_s: np.ndarray, curve: Curve, *, solve_time_s: float) -> Trajectory:
    """Sample a time-parametrised planar curve (a scipy BPoly/BSpline with 2 outputs)."""
    pos, vel = curve(t_s), curve.derivative()(t_s)
    return Trajectory(
        method=method,
        t_s=t_s,
        x_m=pos[:, 0],
        y_m=pos[:, 1],
        heading_rad=np.arctan2(vel[:, 1], vel[:, 0]),
        speed_mps=np.hypot(vel[:, 0], vel[:, 1]),
        solve_time_s=solve_time_s,
    )


class Stopwatch:
    """``with Stopwatch() as sw: ...; sw.elapsed_s`` (wall clock, perf_counter)."""

    def __enter__(self) -> Stopwatch:
        self._t0 = perf_counter()
        self.elapsed_s = 0.0
        return self

    def __exit__(self, *exc: object) -> None:
        self.elapsed_s = perf_counter() - self._t0


# --- kinematic bicycle (eq. 1), shared by the MPC and NMPC baselines -------------------
# state z = (x_m, y_m, heading_rad, speed_mps), input u = (steer_rad, accel_mps2) held over a step


def bicycle_step_function(*, wheelbase_m: float, step_s: float) -> ca.Function:
    """Discrete eq. 1 with the speed as a state (v' = a): one RK4 step of ``step_s``.

    Returns a casadi Function ``F(z[4], u[2]) -> z_next[4]``; symbolic for the
    NMPC, numeric and differentiable (``jacobian``) for the LTV-MPC.
    """
    import casadi as ca  # loads on first use: rampctl imports this package for every command

    z, u = ca.SX.sym("z", 4), ca.SX.sym("u", 2)

    def rhs(zz: ca.SX) -> ca.SX:
        return ca.vertcat(zz[3] * ca.cos(zz[2]), zz[3] * ca.sin(zz[2]), zz[3] * ca.tan(u[0]) / wheelbase_m, u[1])

    k1 = rhs(z)
    k2 = rhs(z + 0.5 * step_s * k1)
    k3 = rhs(z + 0.5 * step_s * k2)
    k4 = rhs(z + step_s * k3)
    z_next = z + step_s / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("bicycle_rk4", [z, u], [z_next], ["z", "u"], ["z_next"])


def start_state_vector(spec: LaneChangeSpec) -> np.ndarray:
    s = spec.start
    return np.array([s.x_m, s.y_m, s.heading_rad, s.speed_mps])


def terminal_state_vector(spec: LaneChangeSpec) -> np.ndarray:
    """End conditions on z: x_end, y_end, heading 0, v_end."""
    return np.array([spec.x_end_m, spec.y_end_m, 0.0, spec.v_end_mps])


def rollout_function(step: ca.Function, n_steps: int) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """``roll(z0, inputs (N, 2)) -> states (N+1, 4)``: the horizon as one casadi call."""
    sim = step.mapaccum("rollout", n_steps)

    def roll(z0: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        return np.vstack([z0, np.asarray(sim(z0, inputs.T)).T])

    return roll


def nominal_inputs(spec: LaneChangeSpec, n_steps: int) -> np.ndarray:
    """Straight driving with the constant acceleration from v_start to v_end.

    The linearisation reference of the LTV-MPC and the initial guess of the NMPC.
    """
    accel = (spec.v_end_mps - spec.start.speed_mps) / spec.duration_s
    return np.column_stack([np.zeros(n_steps), np.full(n_steps, accel)])


def trajectory_from_states(
    method: str, t_s: np.ndarray, states: np.ndarray, inputs: np.ndarray, *, solve_time_s: float, status: str
) -> Trajectory:
    held = np.vstack([inputs, inputs[-1:]])  # zero-order hold: last input repeated at the end sample
    return Trajectory(
        method=method,
        t_s=t_s,
        x_m=states[:, 0].copy(),
        y_m=states[:, 1].copy(),
        heading_rad=states[:, 2].copy(),
        speed_mps=states[:, 3].copy(),
        solve_time_s=solve_time_s,
        status=status,
        steer_rad=held[:, 0].copy(),
        accel_mps2=held[:, 1].copy(),
    )
