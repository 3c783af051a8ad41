"""Result types of the arrow-cluster planner and what both implementations share.

:class:`ClusterGrid` is what the sampling of eqs 5-6 needs of the configuration (the
sample times, the dense durations of the kinematic band, the arc-length quadrature);
:func:`risk_term` the term of eq. 11; :class:`Plan` with its :class:`CandidateTable`
and :class:`QuinticTrajectory` is what
:meth:`controller.planning.arrow_cluster.ArrowClusterPlanner.plan` and the reference loop
(``tests/oracles/planner_reference.py``) return; :func:`remainder_is_safe` re-checks
an accepted plan against fresh predictions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.config import PlannerConfig, VehicleConfig
from controller.domain.bicycle import motion_along_path_scalar, steer_from_curvature
from controller.domain.prediction import predict
from controller.domain.state import Neighbour, VehicleState
from controller.planning import quintic

REASONS = ("ok", "x_limit", "speed", "accel", "curvature", "lat_accel", "steer_rate", "collision")
RISK_MIN_DISTANCE = 1e-6  # clip of d in 1/(1 - exp(-d)): the term is then <= ~1e6


def risk_term(d: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """``1 / (1 - exp(-d))`` of eq. 11 with d clipped at :data:`RISK_MIN_DISTANCE`."""
    return 1.0 / -np.expm1(-np.maximum(d, RISK_MIN_DISTANCE))


def gap_conflict(
    *,
    dx_m: ArrayLike,
    dy_m: ArrayLike,
    v_av_mps: ArrayLike,
    v_obs_mps: ArrayLike,
    length_obs_m: ArrayLike,
    width_obs_m: ArrayLike,
    vehicle: VehicleConfig,
    cfg: PlannerConfig,
) -> NDArray[np.bool_]:
    """The collision rule, elementwise: lateral overlap and a short bumper-to-bumper gap.

    ``dx``/``dy`` = AV minus obstacle, front bumpers. Overlap: |dy| < half the sum
    of the widths + ``lateral_margin_m``. Gap: AV ahead (dx >= 0) -> dx - L_AV,
    else -dx - L_obs; too short below ``safety_gap_m + safety_time_gap_s * v`` of
    the one behind.
    """
    dx, dy = np.asarray(dx_m, dtype=float), np.asarray(dy_m, dtype=float)
    overlap: NDArray[np.bool_] = np.abs(dy) < 0.5 * (vehicle.width_m + np.asarray(width_obs_m)) + cfg.lateral_margin_m
    if overlap.shape == dx.shape and not overlap.any():  # nobody alongside: the same all-False flags
        return overlap
    ahead = dx >= 0
    gap = np.where(ahead, dx - vehicle.length_m, -dx - np.asarray(length_obs_m))
    v_behind = np.where(ahead, v_obs_mps, v_av_mps)
    return overlap & (gap < cfg.safety_gap_m + cfg.safety_time_gap_s * v_behind)


def x_limit_fails(
    start: VehicleState,
    yx_coeffs: NDArray[np.float64],
    x_end_m: NDArray[np.float64],
    *,
    y_target_m: float,
    x_limit_m: float,
    clear_y_m: float | None,
) -> NDArray[np.bool_]:
    """Per end distance x_e(m): does the y-x curve break the road-end limit?

    Without ``clear_y_m``: the manoeuvre must end by ``x_limit_m`` (x_s + x_e <= x_limit).
    With it: the curve must have crossed ``clear_y_m`` toward its target at ``x_limit_m``
    (a ramp lane that ends only needs the AV's body to have left it, not to be on
    the main-lane centre). ``yx_coeffs`` (M, 6) are the coefficients of y(x - x_s).
    """
    room = x_limit_m - start.x_m
    late = x_end_m > room
    if clear_y_m is None or not late.any():
        return late
    y_at = quintic.evaluate(yx_coeffs, max(room, 0.0))
    toward = 1.0 if y_target_m >= start.y_m else -1.0
    return late & (toward * (y_at - clear_y_m) < 0.0)


ARC_LENGTH_NODES = 8  # Gauss-Legendre nodes of the arc length (eq. 9's "length"): error < 1e-5 (tests)
LIMIT_DISTANCES = 65  # dense end distances of the ramp-end bound: 4.8 % apart from 10 to 200 m


def crossing_bound(x_m: NDArray[np.float64], margin: NDArray[np.float64]) -> float:
    """The end distance where the ramp-end margin first turns negative, interpolated linearly on
    the increasing ``x_m``: inf when it never does, ``x_m[0]`` when it starts negative."""
    bad = np.flatnonzero(margin < 0.0)
    if bad.size == 0:
        return math.inf
    i = int(bad[0])
    if i == 0:
        return float(x_m[0])
    f0, f1 = float(margin[i - 1]), float(margin[i])
    return float(x_m[i - 1] + (x_m[i] - x_m[i - 1]) * f0 / (f0 - f1))


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class ClusterGrid:
    """What the sampling (eqs 5-6) and the checks need of the configuration alone.

    The candidates themselves depend on the start state (:func:`paper_grid` is the
    state-free grid of eq. 6 as printed, used when nothing can be driven); both
    implementations derive them from these tables.
    """

    shape: tuple[int, int]  # (M, N)
    s: NDArray[np.float64]  # (K,) normalised risk/feasibility sample times in [0, 1]
    post_tau_s: NDArray[np.float64]  # (P,) times after T of the post-horizon check
    band_t_s: NDArray[np.float64]  # (J,) dense durations T_min..T_max of the kinematic band
    limit_x_m: NDArray[np.float64]  # (L,) dense end distances d_min..d_max (geometric) of the ramp-end bound
    arc_u: NDArray[np.float64]  # (G,) Gauss-Legendre nodes on [0, 1] (x = x_e u)
    arc_w: NDArray[np.float64]  # (G,) their weights (sum 1)

    @classmethod
    def from_config(cls, cfg: PlannerConfig) -> ClusterGrid:
        post = (
            np.arange(1, cfg.post_samples + 1) / cfg.post_samples * cfg.post_horizon_s
            if cfg.post_horizon_s > 0
            else np.zeros(0)
        )
        span = cfg.t_max_s - cfg.t_min_s
        num_band = max(2, math.ceil(span / cfg.band_step_s - 1e-9) + 1) if span > 0 else 1
        nodes, weights = np.polynomial.legendre.leggauss(ARC_LENGTH_NODES)
        return cls(
            shape=(cfg.num_d, cfg.num_t),
            s=np.linspace(0.0, 1.0, cfg.risk_samples),
            post_tau_s=post,
            band_t_s=np.linspace(cfg.t_min_s, cfg.t_max_s, num_band),
            limit_x_m=np.geomspace(cfg.d_min_m, cfg.d_max_m, LIMIT_DISTANCES),
            arc_u=0.5 * (nodes + 1.0),
            arc_w=0.5 * weights,
        )


def paper_grid(cfg: PlannerConfig) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Eq. 6 as printed: x_e = linspace(d_min, d_max, M) (M,), T = linspace(T_min, T_max, N) for every m (M, N).

    The planner falls back to it when no duration of [T_min, T_max] admits any end
    distance (the start state is outside what the x-t quintic can drive); every
    candidate then fails, and the reasons say why.
    """
    x_e = np.linspace(cfg.d_min_m, cfg.d_max_m, cfg.num_d)
    t_e = np.broadcast_to(np.linspace(cfg.t_min_s, cfg.t_max_s, cfg.num_t), (cfg.num_d, cfg.num_t)).copy()
    return x_e, t_e


def spread(lo: NDArray[np.float64] | float, hi: NDArray[np.float64] | float, count: int) -> NDArray[np.float64]:
    """``count`` bin centres of [lo, hi] along a new last axis (the middle for ``count = 1``).

    The candidates keep half a step inside the kinematic band: at its edges a limit holds
    with equality, where float rounding alone would decide the check.
    """
    frac = (np.arange(count, dtype=float) + 0.5) / count
    lo_a, hi_a = np.asarray(lo, dtype=float)[..., None], np.asarray(hi, dtype=float)[..., None]
    out: NDArray[np.float64] = lo_a + (hi_a - lo_a) * frac
    return out


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class QuinticTrajectory:
    """One candidate: y(x - x0) with coefficients ``a`` and x(t - t0) - x0 with ``b``."""

    x0_m: float
    t0_s: float
    a: NDArray[np.float64]  # (6,) ascending in x - x0
    b: NDArray[np.float64]  # (6,) ascending in t - t0; b[0] = 0
    x_end_m: float  # x_e, relative to x0
    t_end_s: float  # T, duration
    v_end_mps: float  # the x-t end speed x'(T), kept after T
    wheelbase_m: float

    def sample(self, t_rel_s: float) -> VehicleState:
        """State at ``t_rel_s`` after t0 (clamped at 0). Beyond T: the end state moving at v_end.

        Heading atan(y'); speed ``x' sqrt(1 + y'^2)`` (the path speed; signed like x');
        accel its time derivative; steer ``atan(L kappa)``.
        """
        t = max(float(t_rel_s), 0.0)
        a, b = self.a.tolist(), self.b.tolist()  # plain floats: one sample per control step
        if t >= self.t_end_s:
            y_end = quintic.evaluate_scalar(a, self.x_end_m)
            return VehicleState(
                x_m=self.x0_m + self.x_end_m + self.v_end_mps * (t - self.t_end_s),
                y_m=y_end,
                heading_rad=0.0,
                speed_mps=self.v_end_mps,
            )
        xr, xd, xdd = (quintic.evaluate_scalar(b, t, order=r) for r in (0, 1, 2))
        y, yp, ypp = (quintic.evaluate_scalar(a, xr, order=r) for r in (0, 1, 2))
        v, acc, kappa = motion_along_path_scalar(x_dot_mps=xd, x_ddot_mps2=xdd, slope=yp, slope_dx_per_m=ypp)
        return VehicleState(
            x_m=self.x0_m + xr,
            y_m=y,
            heading_rad=math.atan(yp),
            speed_mps=v,
            accel_mps2=acc,
            steer_rad=float(steer_from_curvature(kappa, wheelbase_m=self.wheelbase_m)),
        )

    @cached_property
    def _slopes(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The coefficients of x'(t) and y'(x): ``quintic.evaluate``'s own ``c @ derivative_matrix(1)``,
        computed once, with the unused top coefficient set to +0, so that evaluating them as order 0
        (Horner's first step: +0 s + 0 = +0 for finite s, the +0 it starts from) is the same sequence
        of products and sums as evaluating the trajectory's coefficients with ``order=1``."""
        d1 = quintic.derivative_matrix(1)
        xd, yd = (np.asarray(c, dtype=float) @ d1 for c in (self.b, self.a))
        xd[5] = yd[5] = 0.0
        return xd, yd

    def motion(self, t_rel_s: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Vectorised (x, y, speed) at ``t_rel_s`` after t0, with the same clamping as :meth:`sample`."""
        t = np.maximum(np.asarray(t_rel_s, dtype=float), 0.0)  # what np.clip(t, 0, None) calls
        tc = np.minimum(t, self.t_end_s)
        xd, yd = self._slopes
        xr = quintic.evaluate(self.b, tc)
        v = quintic.evaluate(xd, tc) * np.sqrt(1.0 + quintic.evaluate(yd, xr) ** 2)
        after = t > self.t_end_s
        xr = np.where(after, self.x_end_m + self.v_end_mps * (t - self.t_end_s), xr)
        y = quintic.evaluate(self.a, np.minimum(xr, self.x_end_m))
        return self.x0_m + xr, y, np.where(after, self.v_end_mps, v)

    @property
    def t_end_abs_s(self) -> float:
        return self.t0_s + self.t_end_s


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class CandidateTable:
    """Every candidate of one plan, flattened row-major over (m, n): index = m * N + n.

    m indexes the end distance x_e(m), n the duration T(m, n): the durations a candidate
    may take depend on its end distance (the kinematic band, eqs 5-6).
    """

    m: NDArray[np.int64]
    n: NDArray[np.int64]
    x_end_m: NDArray[np.float64]
    t_end_s: NDArray[np.float64]
    v_end_mps: NDArray[np.float64]  # x-t end speed x'(T), kept after T
    U_yx: NDArray[np.float64]
    U_xt: NDArray[np.float64]
    U_risk: NDArray[np.float64]
    U_total: NDArray[np.float64]
    feasible: NDArray[np.bool_]
    reason: NDArray[np.int8]  # index into REASONS
    shape: tuple[int, int]  # (M, N)
    x0_m: float
    t0_s: float
    yx_coeffs: NDArray[np.float64] = field(repr=False)  # (M, 6) a(m), ascending in x - x0
    xt_coeffs: NDArray[np.float64] = field(repr=False)  # (M*N, 6) b(m, n), ascending in t - t0
    # the unweighted integrals of eqs 9-10: U_yx = sum_r w_yx_r I_yx_r, U_xt = sum_r w_xt_r I_xt_r
    I_yx_1: NDArray[np.float64] = field(repr=False)  # arc length of y(x) over [0, x_e] [m] ("length")
    I_yx_2: NDArray[np.float64] = field(repr=False)  # int y''^2 dx [1/m] ("curvature")
    I_yx_3: NDArray[np.float64] = field(repr=False)  # int y'''^2 dx [1/m^3] ("curvature variation")
    I_xt_1: NDArray[np.float64] = field(repr=False)  # int (x' - V_des)^2 dt [m^2/s]
    I_xt_2: NDArray[np.float64] = field(repr=False)  # int x''^2 dt [m^2/s^3]
    I_xt_3: NDArray[np.float64] = field(repr=False)  # int x'''^2 dt [m^2/s^5]

    INTEGRALS = ("I_yx_1", "I_yx_2", "I_yx_3", "I_xt_1", "I_xt_2", "I_xt_3")
    COLUMNS = (
        "m",
        "n",
        "x_end_m",
        "t_end_s",
        "U_yx",
        "U_xt",
        "U_risk",
        "U_total",
        "feasible",
        "reason",
        "v_end_mps",
        *INTEGRALS,
    )

    def grid(self, name: str) -> NDArray[Any]:
        """A column as an (M, N) array (loss landscapes, Fig. 3)."""
        column: NDArray[Any] = getattr(self, name)
        return column.reshape(self.shape)


@dataclass(frozen=True)
class PlanRequest:
    """What one plan is asked: a lane change from ``start`` onto the lane centred at
    ``y_target_m`` (eqs 5-11), among ``obstacles``."""

    start: VehicleState
    y_target_m: float
    x_limit_m: float  # absolute x the manoeuvre must end by (x_s + x_e <= x_limit; inf: no limit)
    obstacles: Sequence[Neighbour]  # every vehicle to avoid (FV, RV, leaders ...), predicted over the horizon
    desired_speed_mps: float  # eq. 10's V_des
    t_now_s: float = 0.0  # the time the plan starts at (its trajectory's t = 0)
    v_end_mps: float | None = None  # the x-t end speed (eq. 7's v_comfort; None: the configured one)
    # When given, a candidate need not end by x_limit_m; it must only have crossed this y (toward
    # y_target_m) there, e.g. the AV's body is out of the ramp lane when that lane ends (x_limit_fails).
    clear_y_m: float | None = None


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class Plan:
    """Result of :meth:`ArrowClusterPlanner.plan`."""

    ok: bool
    chosen: int | None  # index into the candidate table, None when nothing is feasible
    trajectory: QuinticTrajectory | None
    candidates: CandidateTable
    reasons: dict[str, int]  # candidates per reason code (sums to M * N)

    @property
    def losses(self) -> dict[str, float]:
        """Loss terms of the chosen candidate (empty when not ok)."""
        if self.chosen is None:
            return {}
        c = self.candidates
        return {k: float(getattr(c, k)[self.chosen]) for k in ("U_yx", "U_xt", "U_risk", "U_total")}

    def candidate_paths(self, num_points: int = 50) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(x, y), each (M, N, num_points): every candidate sampled uniformly over its T."""
        c = self.candidates
        mm, nn = c.shape
        t = c.t_end_s.reshape(mm, nn, 1) * np.linspace(0.0, 1.0, num_points)
        xr = quintic.evaluate(c.xt_coeffs.reshape(mm, nn, 1, 6), t)
        y = quintic.evaluate(c.yx_coeffs[:, None, None, :], xr)
        return c.x0_m + xr, y


def remainder_is_safe(
    trajectory: QuinticTrajectory,
    *,
    t_from_s: float,
    obstacles: Sequence[Neighbour],
    planner: PlannerConfig,
    vehicle: VehicleConfig,
    grid: ClusterGrid,
) -> bool:
    """True when the rest of ``trajectory`` after ``t_from_s`` keeps the collision rule.

    The obstacles' states are taken as "now" = ``t_from_s`` into the trajectory and
    predicted as in the planner; the remainder is sampled at ``risk_samples`` times
    up to T, then ``post_samples`` times over ``post_horizon_s`` at v_end on the end
    lane (the sample times of ``grid``, the planner's). Only traffic is checked: the kinematics
    of an accepted plan do not change.
    """
    if not obstacles:
        return True
    T = trajectory.t_end_s
    t = np.concatenate(
        [t_from_s + (T - t_from_s) * grid.s if t_from_s < T else np.zeros(0), max(T, t_from_s) + grid.post_tau_s]
    )
    x, y, v = trajectory.motion(t)
    pred = predict(obstacles, t - t_from_s, model=planner.prediction)
    hit = gap_conflict(
        dx_m=x - pred.x_m,
        dy_m=y - pred.y_m,
        v_av_mps=v,
        v_obs_mps=pred.speed_mps,
        length_obs_m=pred.length_m[:, None],
        width_obs_m=pred.width_m[:, None],
        vehicle=vehicle,
        cfg=planner,
    )
    return not bool(hit.any())
