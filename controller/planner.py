"""Arrow-cluster planner: double-sampled quintic candidates and their losses (eqs 5-11).

Sampling (eqs 5-6): M = ``num_d`` end distances ``x_e = linspace(d_min, d_max, M)``
(so the paper's step is d_s = (d_max - d_min)/(M - 1)) and N = ``num_t`` durations
``T = linspace(T_min, T_max, N)`` (the paper's second ``t_s`` in eq. 6 is this time
step, not the start time). Positions are relative to the start: x_e is a distance,
T a duration.

Candidates (eq. 7): one y(x) quintic per m, from the state's (y_s, tan(phi),
curvature) to (y_target, 0, 0) at x_e(m) (so w = y_target - y_s, which lets a
replan mid-manoeuvre use the same code); one x(t) quintic per pair (m, n), from
(0, v cos(phi), x'') to (x_e(m), v_comfort, 0) at T(n). A candidate is the pair
(m, n): eq. 7 couples the samplings through the x-t end position x_e(m).

Losses (eqs 8-11), in closed form from the coefficients:
``U_yx = sum_r w_yx_r int_0^x_e (y^(r))^2 dx`` (r = 1, 2, 3), ``U_xt`` likewise with
``int (x' - V_des)^2 dt = int x'^2 dt - 2 V_des x_e + V_des^2 T``, and
``U_risk = sum_i 1 / (1 - exp(-d_i))`` with ``d_i = min_k p1 dy_ik^2 + p2 dx_ik^2``
over ``risk_samples`` times ``t_k = T s_k`` (s_k uniform in [0, 1]) for every given
obstacle i (the paper: RV without a time index and FV with one; here every
obstacle is predicted at the same t_k, see :mod:`controller.prediction`). d is
clipped at ``RISK_MIN_DISTANCE`` so the term stays finite.
``U_total = w_yx U_yx + w_xt U_xt + w_risk U_risk``.

Feasibility, one reason per candidate in the order of :data:`REASONS` (first
failing wins): the end beyond ``x_limit_m``; speed, tangential acceleration,
curvature (steering) and lateral acceleration limits at the samples
(:class:`controller.vehicle.Limits`); collision: at a sample (and ``post_samples``
more over ``post_horizon_s`` after T, at v_comfort on y_target) the AV and an
obstacle overlap laterally (|dy| < half-sum of widths + ``lateral_margin_m``) with
a bumper-to-bumper gap below ``safety_gap_m + safety_time_gap_s * v_behind``.
Positions are front bumpers (SUMO's convention); the small heading is ignored in
the overlap test, the lateral margin covers it.

Implementation: all M x N candidates at once. Everything that depends only on the
configuration (sample powers, per-T polynomial tables, Q matrices, buffers) is
built in ``__init__``; per call the samples come from two small matmuls (x(t) is
linear in x_e(m)), the y(x) values from one batched matmul over m, and the sample
arithmetic runs in ``sample_dtype`` (float32 by default: positions are relative
to the start and resolve to < 0.1 mm; coefficients and losses stay float64). The
planner keeps scratch buffers: one instance per thread.
:mod:`controller.planner_reference` is a per-candidate loop over the same
equations, used by the tests and the benchmark.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import math

import numpy as np
from numpy.typing import NDArray

from . import quintic
from .config import PlannerConfig, VehicleConfig
from .prediction import Prediction, predict
from .state import Neighbour, VehicleState
from .vehicle import Limits, motion_along_path, steer_from_curvature, xt_start, yx_start

REASONS = ("ok", "x_limit", "speed", "accel", "curvature", "lat_accel", "collision")
RISK_MIN_DISTANCE = 1e-6  # clip of d in 1/(1 - exp(-d)): the term is then <= ~1e6


def risk_term(d: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """``1 / (1 - exp(-d))`` of eq. 11 with d clipped at :data:`RISK_MIN_DISTANCE`."""
    return 1.0 / -np.expm1(-np.maximum(d, RISK_MIN_DISTANCE))


@dataclass(frozen=True)
class ClusterGrid:
    """The sampling of eqs 5-6 and the sample times, shared with the reference loop."""

    x_end_m: NDArray[np.float64]  # (M,) end distance x_e from the start
    t_end_s: NDArray[np.float64]  # (N,) duration T
    s: NDArray[np.float64]  # (K,) normalised risk/feasibility sample times in [0, 1]
    post_tau_s: NDArray[np.float64]  # (P,) times after T of the post-horizon check

    @classmethod
    def from_config(cls, cfg: PlannerConfig) -> "ClusterGrid":
        post = (np.arange(1, cfg.post_samples + 1) / cfg.post_samples * cfg.post_horizon_s
                if cfg.post_horizon_s > 0 else np.zeros(0))
        return cls(
            x_end_m=np.linspace(cfg.d_min_m, cfg.d_max_m, cfg.num_d),
            t_end_s=np.linspace(cfg.t_min_s, cfg.t_max_s, cfg.num_t),
            s=np.linspace(0.0, 1.0, cfg.risk_samples),
            post_tau_s=post,
        )


@dataclass(frozen=True)
class QuinticTrajectory:
    """One candidate: y(x - x0) with coefficients ``a`` and x(t - t0) - x0 with ``b``."""

    x0_m: float
    t0_s: float
    a: NDArray[np.float64]  # (6,) ascending in x - x0
    b: NDArray[np.float64]  # (6,) ascending in t - t0; b[0] = 0
    x_end_m: float  # x_e, relative to x0
    t_end_s: float  # T, duration
    v_end_mps: float  # speed kept after T (v_comfort)
    wheelbase_m: float

    def sample(self, t_rel_s: float) -> VehicleState:
        """State at ``t_rel_s`` after t0 (clamped at 0). Beyond T: the end state moving at v_end.

        Heading atan(y'); speed ``x' sqrt(1 + y'^2)`` (the path speed; signed like x');
        accel its time derivative; steer ``atan(L kappa)``.
        """
        t = max(float(t_rel_s), 0.0)
        if t >= self.t_end_s:
            y_end = float(quintic.evaluate(self.a, self.x_end_m))
            return VehicleState(x_m=self.x0_m + self.x_end_m + self.v_end_mps * (t - self.t_end_s),
                                y_m=y_end, heading_rad=0.0, speed_mps=self.v_end_mps)
        xr = float(quintic.evaluate(self.b, t))
        xd, xdd = (float(quintic.evaluate(self.b, t, order=r)) for r in (1, 2))
        y, yp, ypp = (float(quintic.evaluate(self.a, xr, order=r)) for r in (0, 1, 2))
        v, acc, kappa = motion_along_path(x_dot_mps=xd, x_ddot_mps2=xdd, slope=yp, slope_dx_per_m=ypp)
        return VehicleState(x_m=self.x0_m + xr, y_m=y, heading_rad=math.atan(yp), speed_mps=float(v),
                            accel_mps2=float(acc),
                            steer_rad=float(steer_from_curvature(kappa, wheelbase_m=self.wheelbase_m)))

    @property
    def t_end_abs_s(self) -> float:
        return self.t0_s + self.t_end_s


@dataclass(frozen=True)
class CandidateTable:
    """Every candidate of one plan, flattened row-major over (m, n): index = m * N + n."""

    m: NDArray[np.int64]
    n: NDArray[np.int64]
    x_end_m: NDArray[np.float64]
    t_end_s: NDArray[np.float64]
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

    COLUMNS = ("m", "n", "x_end_m", "t_end_s", "U_yx", "U_xt", "U_risk", "U_total", "feasible", "reason")

    def grid(self, name: str) -> NDArray:
        """A column as an (M, N) array (loss landscapes, Fig. 3)."""
        return getattr(self, name).reshape(self.shape)

    def to_frame(self):
        """All candidates as a pandas DataFrame (reason as its name)."""
        import pandas as pd  # lazy: the planner core does not need pandas

        data = {c: getattr(self, c) for c in self.COLUMNS}
        data["reason"] = pd.Categorical.from_codes(self.reason, categories=list(REASONS))
        return pd.DataFrame(data)


@dataclass(frozen=True)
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


def abort_trajectory(start: VehicleState, *, y_ramp_m: float, vehicle: VehicleConfig, duration_s: float,
                     end_speed_mps: float | None = None, t_now_s: float = 0.0) -> QuinticTrajectory:
    """A quintic from ``start`` back to the ramp-lane centre (y_ramp, level) in ``duration_s``.

    Same boundary conditions as eq. 7 with y_target = y_ramp; the x-t end speed is
    ``end_speed_mps`` (default: the current longitudinal speed) and the end distance
    the one a linear speed change covers, ``T (x'_s + v_end) / 2`` (at least 1 m),
    which keeps x(t) close to a constant acceleration. No safety check: prefer
    ``planner.plan(start, y_target_m=y_ramp, ...)`` and use this as the fallback.
    """
    L = vehicle.wheelbase_m
    y0, yp0, ypp0 = yx_start(start, wheelbase_m=L)
    _, xd0, xdd0 = xt_start(start, wheelbase_m=L)
    v_end = xd0 if end_speed_mps is None else end_speed_mps
    x_end = max(duration_s * (xd0 + v_end) / 2.0, 1.0)
    a = quintic.solve(p0=y0, v0=yp0, a0=ypp0, p1=y_ramp_m, v1=0.0, a1=0.0, T=x_end)
    b = quintic.solve(p0=0.0, v0=xd0, a0=xdd0, p1=x_end, v1=v_end, a1=0.0, T=duration_s)
    return QuinticTrajectory(x0_m=start.x_m, t0_s=t_now_s, a=a, b=b, x_end_m=x_end, t_end_s=duration_s,
                             v_end_mps=v_end, wheelbase_m=L)


def _unit_basis(**nonzero: float) -> NDArray[np.float64]:
    """Normalised quintic coefficients for one unit boundary value (the solve is linear)."""
    args = dict(p0=0.0, v0=0.0, a0=0.0, p1=0.0, v1=0.0, a1=0.0, T=1.0) | nonzero
    return quintic.solve_unit(**args)


class ArrowClusterPlanner:
    """Vectorised arrow cluster (eqs 5-11); see the module docstring."""

    _MOTION = ("speed", "curvature", "lat_accel", "accel")  # rows of the motion buffer

    def __init__(self, planner: PlannerConfig, vehicle: VehicleConfig, *,
                 sample_dtype: type = np.float32) -> None:
        if planner.d_max_m < planner.d_min_m or planner.t_max_s < planner.t_min_s:
            raise ValueError("planner: d_max_m >= d_min_m and t_max_s >= t_min_s required")
        self.cfg, self.vehicle = planner, vehicle
        self.grid = g = ClusterGrid.from_config(planner)
        self.limits = Limits.from_config(vehicle)
        self._bounds = self.limits.bounds()
        self._codes = np.arange(1, len(REASONS), dtype=np.int8)
        self._dt = np.dtype(sample_dtype)
        M, N, K = g.x_end_m.size, g.t_end_s.size, g.s.size
        self._shape = (M, N)
        xe, T, s = g.x_end_m, g.t_end_s, g.s
        # Risk metric p1 dy^2 + p2 dx^2 computed as scaled coordinates dx~^2 + dy~^2
        # (a zero weight keeps scale 1 and drops the term; the gap tests use the scale too).
        self._use_x, self._use_y = planner.p2 > 0, planner.p1 > 0
        self._sx = math.sqrt(planner.p2) if self._use_x else 1.0
        self._sy = math.sqrt(planner.p1) if self._use_y else 1.0

        # The solve is linear in the boundary values: with E_* the unit solutions,
        # y-x (normalised in u = (x - x_s)/x_e): alpha = y_s E_p0 + y_t E_h + y'_s x_e E_v + y''_s x_e^2 E_a
        e_p0, e_h = _unit_basis(p0=1.0), _unit_basis(p1=1.0)
        e_v, e_a = _unit_basis(v0=1.0), _unit_basis(a0=1.0)
        self._alpha_basis = np.stack([np.broadcast_to(e_p0, (M, 6)), np.broadcast_to(e_h, (M, 6)),
                                      xe[:, None] * e_v, (xe ** 2)[:, None] * e_a]).reshape(4, -1)
        # x-t: beta(m, n) = x_e E_h + T (v0 E_v0 + v1 E_v1) + a0 T^2 E_a0  (p0 = 0, a1 = 0)
        e_v1 = _unit_basis(v1=1.0)
        self._beta_basis = np.stack([
            np.broadcast_to(xe[:, None, None] * e_h, (M, N, 6)),
            np.broadcast_to(T[None, :, None] * e_v, (M, N, 6)),
            np.broadcast_to(T[None, :, None] * e_v1, (M, N, 6)),
            np.broadcast_to((T ** 2)[None, :, None] * e_a, (M, N, 6)),
        ]).reshape(4, -1)

        # Sample tables. x_r(s) / T^r-scaled derivatives at s_k, for r = 0, 1, 2:
        # x^(r)[k, n, m] = x_e[m] * H_r[k, n] + F_r[k, n], with F_r linear in (v0, v1, a0).
        pw = [np.stack([quintic.evaluate(np.eye(6)[j], s, order=r) for j in range(6)], axis=-1) for r in range(3)]
        tinv = [T ** -r for r in range(3)]  # d^r/dt^r = T^-r d^r/ds^r
        scale = [self._sx, 1.0, 1.0]  # x itself is kept in risk-scaled units
        h_tab = np.stack([scale[r] * np.outer(pw[r] @ e_h, tinv[r]) for r in range(3)])  # (3, K, N)
        f_tab = np.stack([  # (3 inputs, 3 orders, K, N)
            np.stack([scale[r] * np.outer(pw[r] @ e, T ** p * tinv[r]) for r in range(3)])
            for e, p in ((e_v, 1), (e_v1, 1), (e_a, 2))])
        dt = self._dt
        self._lhs = np.empty((2, 3 * K * N), dtype=dt)  # rows: H (fixed), F (per call)
        self._lhs[0] = h_tab.reshape(-1)
        self._f_tab = f_tab.reshape(3, -1).astype(dt)
        self._c_x = np.stack([xe, np.ones(M)]).astype(dt)  # (2, M): x_e * H + 1 * F
        # u = x / x_e = (H_0 + F_0 / x_e) / s_x, as an (M, 2) left factor
        self._c_u = np.stack([np.full(M, 1.0 / self._sx), 1.0 / (self._sx * xe)], axis=1).astype(dt)
        # y, y', y'' from alpha: rows alpha D_r scaled by (s_y, 1/x_e, 1/x_e^2); columns in
        # the power order of the buffer below, [u, u^2, u^3, u^4, u^5, 1].
        perm = [1, 2, 3, 4, 5, 0]
        self._d_cat = np.concatenate([quintic.derivative_matrix(r)[:, perm] for r in range(3)], axis=1)
        self._y_scale = np.stack([np.full(M, self._sy), 1.0 / xe, 1.0 / xe ** 2], axis=1)[:, :, None]
        self._q_unit = np.stack([quintic.q_matrix(1.0, r) for r in (1, 2, 3)])  # (3, 6, 6)

        # Buffers (sample layout (K, N, M): reductions over K run on contiguous rows).
        self._z = np.empty((3, K, N, M), dtype=dt)  # x~ (scaled), x', x''
        self._pow = np.empty((6, M, K * N), dtype=dt)
        self._pow[5] = 1.0
        self._y_mk = np.empty((M, 3, K * N), dtype=dt)
        self._y = np.empty((3, K, N, M), dtype=dt)  # y~ (scaled), y', y''
        self._q = np.empty((K, N, M), dtype=dt)
        self._r = np.empty((K, N, M), dtype=dt)
        self._t = np.empty((K, N, M), dtype=dt)
        self._mot = np.empty((4, K, N, M), dtype=dt)  # v, kappa, a_lat, a_t
        self._neg_tv = np.empty((K, N, M), dtype=dt)
        self._obs_cap = 0
        self._grow(4)
        # post-horizon AV positions (scaled), relative to the start: x_e + v_c tau
        self._post_x = (self._sx * (xe[None, None, :] + planner.v_comfort_mps * g.post_tau_s[:, None, None])).astype(dt)
        # sample times t_k = T_n s_k for the prediction, and T_n + tau_p after the end
        self._times = np.outer(s, T)  # (K, N)
        self._post_times = T[None, :] + g.post_tau_s[:, None]  # (P, N)
        self._pred_times = np.concatenate([self._times, self._post_times], axis=0)
        mi, ni = np.meshgrid(np.arange(M), np.arange(N), indexing="ij")
        self._m_idx, self._n_idx = mi.ravel(), ni.ravel()
        self._xe_col, self._t_col = xe[mi].ravel(), T[ni].ravel()
        for a in (self._m_idx, self._n_idx, self._xe_col, self._t_col):
            a.setflags(write=False)

    def _grow(self, count: int) -> None:
        """(Re)allocate the per-obstacle buffers for at least ``count`` obstacles."""
        if count <= self._obs_cap:
            return
        K, N, M = self._q.shape
        shape = (count, K, N, M)
        self._dx = np.empty(shape, dtype=self._dt)
        self._dy = np.empty(shape, dtype=self._dt)
        self._d = np.empty(shape, dtype=self._dt)
        self._b1 = np.empty(shape, dtype=bool)
        self._b2 = np.empty(shape, dtype=bool)
        self._obs_cap = count

    # ------------------------------------------------------------------ plan
    def plan(self, start: VehicleState, *, y_target_m: float, x_limit_m: float, obstacles: Sequence[Neighbour],
             desired_speed_mps: float, t_now_s: float = 0.0) -> Plan:
        """Build, score and check all M x N candidates from ``start``; pick the cheapest feasible.

        ``x_limit_m``: absolute x the manoeuvre must end by (x_s + x_e <= x_limit).
        ``obstacles``: every vehicle to avoid (FV, RV, leaders ...), predicted over the horizon.
        """
        vals = (start.x_m, start.y_m, start.heading_rad, start.speed_mps, start.accel_mps2, start.steer_rad,
                y_target_m, x_limit_m, desired_speed_mps, t_now_s)
        if not all(math.isfinite(v) for v in vals):
            raise ValueError("plan: start state and arguments must be finite")
        cfg, L = self.cfg, self.vehicle.wheelbase_m
        M, N = self._shape
        xe, T = self.grid.x_end_m, self.grid.t_end_s
        y_s, yp_s, ypp_s = yx_start(start, wheelbase_m=L)
        _, v0, a0 = xt_start(start, wheelbase_m=L)
        v1 = cfg.v_comfort_mps

        # coefficients (float64): alpha (M, 6) in u, beta (M, N, 6) in s = t/T
        alpha = np.dot([y_s, y_target_m, yp_s, ypp_s], self._alpha_basis).reshape(M, 6)
        beta = np.dot([1.0, v0, v1, a0], self._beta_basis).reshape(M, N, 6)

        # samples: x~, x', x'' in (K, N, M); u in (M, K*N); then y~, y', y''
        np.matmul(np.array([v0, v1, a0], dtype=self._dt), self._f_tab, out=self._lhs[1])
        np.matmul(self._lhs.T, self._c_x, out=self._z.reshape(-1, M))
        np.matmul(self._c_u, self._lhs[:, : self._pow.shape[2]], out=self._pow[0])
        p = self._pow
        np.multiply(p[0], p[0], out=p[1])
        np.multiply(p[1], p[0], out=p[2])
        np.multiply(p[1], p[1], out=p[3])
        np.multiply(p[3], p[0], out=p[4])
        a3 = ((alpha @ self._d_cat).reshape(M, 3, 6) * self._y_scale).astype(self._dt)
        np.matmul(a3, p.transpose(1, 0, 2), out=self._y_mk)
        K = self._q.shape[0]
        np.copyto(self._y, self._y_mk.reshape(M, 3, K, N).transpose(1, 2, 3, 0))

        feas_max, feas_min = self._motion()
        collision, d_min = self._traffic(start, y_target_m, obstacles)

        # losses (float64, (M, N))
        qa = np.einsum("mi,rij,mj->rm", alpha, self._q_unit, alpha)  # int over u in [0,1]
        u_yx = (cfg.w_yx_1 * qa[0] / xe + cfg.w_yx_2 * qa[1] / xe ** 3 + cfg.w_yx_3 * qa[2] / xe ** 5)
        qb = np.einsum("mni,rij,mnj->rmn", beta, self._q_unit, beta)
        vd = desired_speed_mps
        u_xt = (cfg.w_xt_1 * (qb[0] / T - 2.0 * vd * xe[:, None] + vd * vd * T)
                + cfg.w_xt_2 * qb[1] / T ** 3 + cfg.w_xt_3 * qb[2] / T ** 5)
        u_risk = risk_term(d_min.astype(float)).sum(axis=0).T if d_min is not None else np.zeros((M, N))
        u_total = cfg.w_yx * u_yx[:, None] + cfg.w_xt * u_xt + cfg.w_risk * u_risk

        fails = {"x_limit": np.broadcast_to((start.x_m + xe > x_limit_m)[:, None], (M, N)),
                 "collision": collision.T}
        for i, name in enumerate(self._MOTION):
            lo, hi = self._bounds[name]
            fails[name] = ((feas_min[i] < lo) | (feas_max[i] > hi)).T
        reason = np.select([fails[r] for r in REASONS[1:]], self._codes, 0).astype(np.int8).ravel()
        return self._result(start, t_now_s, alpha, beta, u_yx, u_xt, u_risk, u_total, reason)

    def _motion(self) -> tuple[NDArray, NDArray]:
        """Speed, curvature, lateral and tangential acceleration at the samples; max/min over K.

        Same formulas as :func:`controller.vehicle.motion_along_path`, in place.
        """
        xd, xdd = self._z[1], self._z[2]
        yp, ypp = self._y[1], self._y[2]
        q, r, t = self._q, self._r, self._t
        v, kap, alat, at = self._mot
        np.multiply(yp, yp, out=q)
        q += 1.0
        np.sqrt(q, out=r)
        np.multiply(xd, r, out=v)
        np.multiply(q, r, out=t)
        np.divide(ypp, t, out=kap)
        np.multiply(v, v, out=t)
        np.multiply(t, kap, out=alat)
        np.multiply(xdd, r, out=at)
        np.multiply(alat, yp, out=t)
        at += t
        return self._mot.max(axis=1), self._mot.min(axis=1)  # (4, N, M)

    def _traffic(self, start: VehicleState, y_target_m: float,
                 obstacles: Sequence[Neighbour]) -> tuple[NDArray[np.bool_], NDArray | None]:
        """Collision flags (N, M) and risk distances d_i (O, N, M) against the predicted obstacles."""
        K, N, M = self._q.shape
        O = len(obstacles)
        if O == 0:
            return np.zeros((N, M), dtype=bool), None
        cfg, veh = self.cfg, self.vehicle
        self._grow(O)
        sx, sy, dt = self._sx, self._sy, self._dt
        pred: Prediction = predict(obstacles, self._pred_times, model=cfg.prediction)
        xo = sx * (pred.x_m - start.x_m)  # (O, K + P, N), scaled, relative to the start
        yo, vo = pred.y_m, pred.speed_mps
        col = (O, 1, 1, 1)
        half_w = 0.5 * (veh.width_m + pred.width_m) + cfg.lateral_margin_m  # (O,)
        # gap rule: violation if -(L_o + gap + tg v_av) < dx < L_av + gap + tg v_o (front bumpers)
        hi = sx * (veh.length_m + cfg.safety_gap_m + cfg.safety_time_gap_s * vo)  # (O, K + P, N)
        rear = sx * (pred.length_m + cfg.safety_gap_m)  # (O,)

        dx, dy, d = self._dx[:O], self._dy[:O], self._d[:O]
        b1, b2 = self._b1[:O], self._b2[:O]
        np.subtract(self._z[0], xo[:, :K, :, None].astype(dt), out=dx)
        np.subtract(self._y[0], (sy * yo[:, :K, :, None]).astype(dt), out=dy)
        np.multiply(dy, dy, out=dy)  # dy~^2 from here on
        np.less(dy, ((sy * half_w) ** 2).reshape(col).astype(dt), out=b1)
        np.less(dx, hi[:, :K, :, None].astype(dt), out=b2)
        b1 &= b2
        np.multiply(self._mot[0], -sx * cfg.safety_time_gap_s, out=self._neg_tv)
        np.add(dx, rear.reshape(col).astype(dt), out=d)
        np.greater(d, self._neg_tv, out=b2)
        b1 &= b2
        hit = b1.any(axis=1)  # (O, N, M)
        if self._use_x:
            np.multiply(dx, dx, out=d)
            if self._use_y:
                d += dy
        elif self._use_y:
            np.copyto(d, dy)
        else:  # p1 = p2 = 0: no distance information, d = 0 everywhere
            d.fill(0.0)
        d_min = d.min(axis=1)  # (O, N, M)

        if self.grid.post_tau_s.size:
            # after T: AV on y_target at v_comfort (positions analytic, no lateral motion)
            xo_p, yo_p = xo[:, K:, :, None], yo[:, K:, :, None]  # (O, P, N, 1)
            lat = np.abs(y_target_m - yo_p) < half_w.reshape(col)
            dxp = self._post_x[:, None, :, :].reshape(1, -1, 1, M) - xo_p
            lo_p = -(rear + sx * cfg.safety_time_gap_s * cfg.v_comfort_mps).reshape(col)
            hit |= (lat & (dxp < hi[:, K:, :, None]) & (dxp > lo_p)).any(axis=1)
        return hit.any(axis=0), d_min

    def _result(self, start: VehicleState, t_now_s: float, alpha, beta, u_yx, u_xt, u_risk, u_total,
                reason) -> Plan:
        M, N = self._shape
        xe, T = self.grid.x_end_m, self.grid.t_end_s
        feasible = reason == 0
        total = u_total.ravel()
        counts = np.bincount(reason, minlength=len(REASONS))
        a = quintic.denormalise(alpha, xe)
        b = quintic.denormalise(beta, T[None, :]).reshape(M * N, 6)
        table = CandidateTable(
            m=self._m_idx, n=self._n_idx, x_end_m=self._xe_col, t_end_s=self._t_col,
            U_yx=np.repeat(u_yx, N), U_xt=u_xt.ravel(), U_risk=u_risk.ravel(), U_total=total,
            feasible=feasible, reason=reason, shape=(M, N), x0_m=start.x_m, t0_s=t_now_s,
            yx_coeffs=a, xt_coeffs=b)
        reasons = {name: int(c) for name, c in zip(REASONS, counts)}
        if not feasible.any():
            return Plan(ok=False, chosen=None, trajectory=None, candidates=table, reasons=reasons)
        chosen = int(np.argmin(np.where(feasible, total, np.inf)))
        m, n = divmod(chosen, N)
        traj = QuinticTrajectory(x0_m=start.x_m, t0_s=t_now_s, a=a[m], b=b[chosen], x_end_m=float(xe[m]),
                                 t_end_s=float(T[n]), v_end_mps=self.cfg.v_comfort_mps,
                                 wheelbase_m=self.vehicle.wheelbase_m)
        return Plan(ok=True, chosen=chosen, trajectory=traj, candidates=table, reasons=reasons)
