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

Losses, U_total (8) of U_yx (9), U_xt (10) and U_risk (11), in closed form:
``U_yx = sum_r w_yx_r int_0^x_e (y^(r))^2 dx`` (r = 1, 2, 3), ``U_xt`` likewise with
``int (x' - V_des)^2 dt = int x'^2 dt - 2 V_des x_e + V_des^2 T``, and
``U_risk = sum_i 1 / (1 - exp(-d_i))`` with ``d_i = min_k p1 dy_ik^2 + p2 dx_ik^2``
over ``risk_samples`` times ``t_k = T s_k`` (s_k uniform in [0, 1]) for every given
obstacle i (the paper: RV without a time index and FV with one; here every
obstacle is predicted at the same t_k, see :mod:`controller.domain.prediction`). d is
clipped at ``RISK_MIN_DISTANCE`` so the term stays finite.
``U_total = w_yx U_yx + w_xt U_xt + w_risk U_risk``.

Feasibility, one reason per candidate in the order of :data:`REASONS` (first
failing wins): the end beyond ``x_limit_m``; speed, tangential acceleration,
curvature (steering) and lateral acceleration limits at the samples
(:class:`controller.domain.bicycle.Limits`); collision: at a sample (and ``post_samples``
more over ``post_horizon_s`` after T, at v_comfort on y_target) the AV and an
obstacle overlap laterally (|dy| < half-sum of widths + ``lateral_margin_m``) with
a bumper-to-bumper gap below ``safety_gap_m + safety_time_gap_s * v_behind``.
Positions are front bumpers (SUMO's convention); the overlap test ignores the
bodies' rotation, which the lateral margin covers (0.5 m: a 4.5 m body at 6 deg).

Implementation: all M x N candidates at once, with everything that depends only
on the configuration built in ``__init__``. The solves are linear in the boundary
values, so each coefficient set is a fixed basis times the per-call values:
``alpha = (y_s, y_t, y'_s, y''_s) . A`` and ``beta = (1, v0, v1, a0) . B``. Hence the
closed-form losses are quadratic forms in those few values with precomputed
matrices (U_yx: 4x4 per m, U_xt: 5x5 per (m, n), the velocity term included), and
the samples x(t_k) are linear in x_e(m) (one matmul). y(x(t_k)) needs the powers
of u = x/x_e and one batched matmul over m. Obstacles moving at constant velocity
are affine in time, so their dx comes out of the same matmul. The sample
arithmetic runs in ``sample_dtype`` (float32 by default: positions are relative to
the start and resolve to < 0.1 mm; coefficients and losses stay float64) on
preallocated buffers laid out (sample, n, m) so the reductions over the samples
run on contiguous rows. One planner instance per thread (it owns the buffers).
:mod:`controller.planner_reference` is a per-candidate loop over the same
equations, used by the tests and the benchmark.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import DTypeLike, NDArray

from controller.config import PlannerConfig, VehicleConfig
from controller.domain.bicycle import Limits, xt_start, yx_start
from controller.domain.prediction import predict
from controller.domain.state import Neighbour, VehicleState
from controller.planning import quintic
from controller.planning.plan import (
    REASONS,
    RISK_MIN_DISTANCE,
    CandidateTable,
    ClusterGrid,
    Plan,
    QuinticTrajectory,
    gap_conflict,
    remainder_is_safe,
    risk_term,
    x_limit_fails,
)

__all__ = [
    "ArrowClusterPlanner",
    "CandidateTable",
    "ClusterGrid",
    "Plan",
    "QuinticTrajectory",
    "REASONS",
    "RISK_MIN_DISTANCE",
    "gap_conflict",
    "remainder_is_safe",
    "risk_term",
]

_MOTION = ("speed", "accel", "curvature", "lat_accel")  # rows of the motion buffer, in REASONS order
# obstacles per pass of the traffic stage: each pass's arrays (a few obstacles x samples x
# candidates) stay near the L2 cache size; a fleet's AV can see 20 or more vehicles
OBSTACLE_CHUNK = 3


def _unit_basis(**nonzero: float) -> NDArray[np.float64]:
    """Normalised quintic coefficients for one unit boundary value (the solve is linear)."""
    args = dict(p0=0.0, v0=0.0, a0=0.0, p1=0.0, v1=0.0, a1=0.0, T=1.0) | nonzero
    return quintic.solve_unit(**args)


def _quadratic_forms(basis: NDArray[np.float64], weights: NDArray[np.float64]) -> NDArray[np.float64]:
    """G[..., i, j] = sum_r weights[r, ...] basis_i Q_r(1) basis_j, r = 1, 2, 3.

    ``basis`` (V, ..., 6) holds normalised coefficients per boundary value; the
    squared-derivative integral of ``sum_i c_i basis_i`` is then ``c^T G c``.
    """
    q = np.stack([quintic.q_matrix(1.0, r) for r in (1, 2, 3)])
    g = np.einsum("i...a,rab,j...b->r...ij", basis, q, basis)
    forms: NDArray[np.float64] = np.einsum("r...,r...ij->...ij", weights, g)
    return forms


class ArrowClusterPlanner:
    """Vectorised arrow cluster (eqs 5-11); see the module docstring."""

    def __init__(self, planner: PlannerConfig, vehicle: VehicleConfig, *, sample_dtype: DTypeLike = np.float32) -> None:
        if planner.d_max_m < planner.d_min_m or planner.t_max_s < planner.t_min_s:
            raise ValueError("planner: d_max_m >= d_min_m and t_max_s >= t_min_s required")
        self.cfg, self.vehicle = planner, vehicle
        self.grid = g = ClusterGrid.from_config(planner)
        self.limits = Limits.from_config(vehicle)
        bounds = self.limits.bounds()
        self._lo = np.array([bounds[r][0] for r in _MOTION])[:, None, None]
        self._hi = np.array([bounds[r][1] for r in _MOTION])[:, None, None]
        dt = self._dt = np.dtype(sample_dtype)
        xe, T, s = g.x_end_m, g.t_end_s, g.s
        M, N, K, P = xe.size, T.size, s.size, g.post_tau_s.size
        self._shape = (M, N)
        self._kx = kx = K + P  # x rows: the K samples, then P post-horizon samples
        # Risk metric p1 dy^2 + p2 dx^2 as scaled coordinates dx~^2 + dy~^2 (a zero
        # weight keeps scale 1 and drops the term; the gap tests use the same scale).
        self._use_x, self._use_y = planner.p2 > 0, planner.p1 > 0
        sx = self._sx = math.sqrt(planner.p2) if self._use_x else 1.0
        sy = self._sy = math.sqrt(planner.p1) if self._use_y else 1.0

        # --- coefficient bases (E_* = unit solutions of the normalised solve)
        e_p0, e_p1 = _unit_basis(p0=1.0), _unit_basis(p1=1.0)
        e_v0, e_a0, e_v1 = _unit_basis(v0=1.0), _unit_basis(a0=1.0), _unit_basis(v1=1.0)
        # y-x in u = (x - x_s)/x_e, values (y_s, y_t, y'_s, y''_s): slope scales by x_e, curvature by x_e^2
        a_basis = np.stack(
            [np.broadcast_to(e_p0, (M, 6)), np.broadcast_to(e_p1, (M, 6)), xe[:, None] * e_v0, (xe**2)[:, None] * e_a0]
        )  # (4, M, 6)
        # x-t in s = t/T, values (1, v0, v1, a0): beta = x_e E_p1 + T v0 E_v0 + T v1 E_v1 + T^2 a0 E_a0
        b_basis = np.stack(
            [
                np.broadcast_to(xe[:, None, None] * e_p1, (M, N, 6)),
                np.broadcast_to(T[None, :, None] * e_v0, (M, N, 6)),
                np.broadcast_to(T[None, :, None] * e_v1, (M, N, 6)),
                np.broadcast_to((T**2)[None, :, None] * e_a0, (M, N, 6)),
            ]
        )  # (4, M, N, 6)
        j = np.arange(6.0)
        self._a_table = (a_basis * xe[:, None] ** -j).reshape(4, -1)  # un-normalised a(m) for the table
        self._b_table = (b_basis * T[None, :, None] ** -j).reshape(4, -1)  # un-normalised b(m, n)

        # --- losses (eqs 9-10) as quadratic forms: int_0^D (p^(r))^2 = D^(1-2r) beta^T Q_r(1) beta
        r_pow = np.array([1.0, 3.0, 5.0])
        w_yx = np.array([planner.w_yx_1, planner.w_yx_2, planner.w_yx_3])
        self._g_yx = _quadratic_forms(a_basis, w_yx[:, None] / xe[None, :] ** r_pow[:, None]).reshape(M, 16)
        w_xt = np.array([planner.w_xt_1, planner.w_xt_2, planner.w_xt_3])
        w_xt_mn = np.broadcast_to((w_xt[:, None] / T[None, :] ** r_pow[:, None])[:, None, :], (3, M, N))
        g_xt = np.zeros((M, N, 5, 5))
        g_xt[..., :4, :4] = _quadratic_forms(b_basis, w_xt_mn)
        # int (x' - V)^2 = int x'^2 - 2 V x_e + V^2 T: cross terms of (1, V), value 5 = V_des
        g_xt[..., 0, 4] = g_xt[..., 4, 0] = -planner.w_xt_1 * xe[:, None]
        g_xt[..., 4, 4] = planner.w_xt_1 * T[None, :]
        self._g_xt = g_xt.reshape(M * N, 25)  # U = G . vec(c c^T)

        # --- sample tables: x^(r)[k, n, m] = x_e[m] H_r[k, n] + F_r[k, n], F_r linear in (v0, v1, a0)
        # (d^r/dt^r = T^-r d^r/ds^r); x in risk-scaled units with P post rows x_e + v1 tau_p.
        pw = [np.stack([quintic.evaluate(np.eye(6)[i], s, order=r) for i in range(6)], axis=-1) for r in range(3)]
        scale = [sx, 1.0, 1.0]
        h_rows = [scale[r] * np.outer(pw[r] @ e_p1, T**-r) for r in range(3)]
        f_rows = [
            [scale[r] * np.outer(pw[r] @ e, T ** (p - r)) for r in range(3)]
            for e, p in ((e_v0, 1), (e_v1, 1), (e_a0, 2))
        ]
        post_f = np.zeros((3, P, N))
        post_f[1] = sx * g.post_tau_s[:, None]  # v1 tau_p
        n_x = kx * N
        # rows of the left factor: H, F (per call), t and 1 (obstacle motion, x part only)
        self._lhs = np.zeros((4, n_x + 2 * K * N), dtype=dt)
        self._lhs[0] = np.concatenate([h_rows[0].ravel(), np.full(P * N, sx), h_rows[1].ravel(), h_rows[2].ravel()])
        self._pred_times = np.concatenate([np.outer(s, T), T[None, :] + g.post_tau_s[:, None]])  # (kx, N)
        self._lhs[2, :n_x] = self._pred_times.ravel()
        self._lhs[3, :n_x] = 1.0
        self._f_tab = np.stack(
            [
                np.concatenate([f[0].ravel(), post_f[i].ravel(), f[1].ravel(), f[2].ravel()])
                for i, f in enumerate(f_rows)
            ]
        ).astype(dt)
        self._c_x = np.stack([xe, np.ones(M)]).astype(dt)  # (2, M): x_e H + F
        self._c_u = np.stack([np.full(M, 1.0 / sx), 1.0 / (sx * xe)], axis=1).astype(dt)  # u = (H_0 + F_0/x_e)/s_x
        # y~, y', y'' rows per m: alpha D_r scaled by (s_y, 1/x_e, 1/x_e^2), columns in the power
        # order of the buffer, [u, u^2, u^3, u^4, u^5, 1]; linear in (y_s, y_t, y'_s, y''_s)
        perm = [1, 2, 3, 4, 5, 0]
        d_cat = np.stack([quintic.derivative_matrix(r)[:, perm] for r in range(3)])  # (3, 6, 6)
        y_scale = np.stack([np.full(M, sy), 1.0 / xe, 1.0 / xe**2], axis=1)  # (M, 3)
        self._y_tab = (np.einsum("vmi,rij->vmrj", a_basis, d_cat) * y_scale[None, :, :, None]).reshape(4, -1).astype(dt)

        # --- buffers, sample layout (k, n, m). Buffers that are dead by the time the next
        # stage starts are reused (the working set then stays near the L2 cache size):
        # pow (u powers) -> mot (motion) -> dx (obstacles), y_mk (y per m) -> q, r, t -> -t_gap v,
        # kin (x', x'', y', y'') -> dy (obstacles).
        E = K * N * M
        # x' and x'' at the samples; x~ itself is only needed against obstacles, where it
        # comes out of the obstacle matmul (rows [:n_x] of the left factor)
        self._n_x = n_x
        self._kin = np.empty((4, K, N, M), dtype=dt)  # x', x'', y', y'' (contiguous: reused for dy)
        self._xd_xdd, self._yd = self._kin[:2], self._kin[2:]
        self._pow = np.empty((6, M, K * N), dtype=dt)  # u^1..u^5, 1
        self._pow[5] = 1.0
        self._mot = self._pow[:4].reshape(4, K, N, M)  # rows of _MOTION: v, a_t, kappa, a_lat
        self._y_mk = np.empty((M, 3, K * N), dtype=dt)
        flat = self._y_mk.reshape(-1)
        self._q, self._r, self._t = (flat[i * E : (i + 1) * E].reshape(K, N, M) for i in range(3))
        self._neg_tv = flat[: kx * N * M].reshape(kx, N, M)  # -s_x t_gap v_AV (after the motion stage)
        self._ys = np.empty((kx, N, M), dtype=dt)  # y~, post rows = y_target

        self._fails = np.empty((len(REASONS), N, M), dtype=bool)  # REASONS[1:] rows, then "ok" = True
        self._fails[-1] = True
        self._fail_tmp = np.empty((4, N, M), dtype=bool)
        self._code_of_row = np.array(list(range(1, len(REASONS))) + [0], dtype=np.int8)
        self._obs_cap = 0
        self._grow(3)  # FV, RV and the ramp leader; more obstacles reallocate
        mi, ni = np.meshgrid(np.arange(M), np.arange(N), indexing="ij")
        self._m_idx, self._n_idx = mi.ravel(), ni.ravel()
        self._xe_col, self._t_col = xe[mi].ravel(), T[ni].ravel()
        for a in (self._m_idx, self._n_idx, self._xe_col, self._t_col):
            a.setflags(write=False)

    def _grow(self, count: int) -> None:
        """(Re)allocate the per-obstacle buffers for at least ``count`` obstacles."""
        if count <= self._obs_cap:
            return
        _, N, M = self._ys.shape
        shape = (count, self._kx, N, M)
        # dx and dy reuse the memory of u^1..u^5 / the motion rows (the row of ones stays) and
        # of the kinematics, free by then, unless there are too many obstacles
        size = math.prod(shape)
        self._dx, self._dy = (
            spare[:size].reshape(shape) if size <= spare.size else np.empty(shape, dtype=self._dt)
            for spare in (self._pow[:5].reshape(-1), self._kin.reshape(-1))
        )
        self._b1, self._b2 = (np.empty(shape, dtype=bool) for _ in range(2))
        self._obs_rhs = np.empty((count, 4, M), dtype=self._dt)  # (x_e, 1, -vx~, rear~ - x~0) per obstacle
        self._obs_rhs[:, :2] = self._c_x
        self._obs_cap = count

    def plan(
        self,
        start: VehicleState,
        *,
        y_target_m: float,
        x_limit_m: float,
        obstacles: Sequence[Neighbour],
        desired_speed_mps: float,
        t_now_s: float = 0.0,
        v_end_mps: float | None = None,
        clear_y_m: float | None = None,
        score_undrivable: bool = True,
    ) -> Plan:
        """Build, score and check all M x N candidates from ``start``; pick the cheapest feasible.

        ``x_limit_m``: absolute x the manoeuvre must end by (x_s + x_e <= x_limit; ``inf``: no limit).
        ``clear_y_m``: when given, a candidate need not end by ``x_limit_m``; it must only
        have crossed ``clear_y_m`` (toward ``y_target_m``) there, e.g. the AV's body is out
        of the ramp lane when that lane ends (see :func:`controller.planning.plan.x_limit_fails`).
        ``v_end_mps``: the x-t end speed (eq. 7's v_comfort; default the configured one).
        ``obstacles``: every vehicle to avoid (FV, RV, leaders ...), predicted over the horizon.
        ``score_undrivable=False``: when no candidate passes the kinematic checks, skip the traffic
        stage (the plan fails either way, with the same reasons; U_risk is then NaN). A caller that
        keeps only plans that succeed (the control loop) saves the obstacle work.
        """
        v1 = self.cfg.v_comfort_mps if v_end_mps is None else v_end_mps
        vals = (
            start.x_m,
            start.y_m,
            start.heading_rad,
            start.speed_mps,
            start.accel_mps2,
            start.steer_rad,
            y_target_m,
            desired_speed_mps,
            t_now_s,
            v1,
            0.0 if clear_y_m is None else clear_y_m,
        )
        if not all(math.isfinite(v) for v in vals) or math.isnan(x_limit_m):
            raise ValueError("plan: start state and arguments must be finite (x_limit_m may be inf)")
        cfg, dt = self.cfg, self._dt
        M, N = self._shape
        K = self._q.shape[0]
        c_y: tuple[float, ...] = yx_start(start, wheelbase_m=self.vehicle.wheelbase_m)
        c_y = (c_y[0], y_target_m, c_y[1], c_y[2])  # (y_s, y_t, y'_s, y''_s)
        _, v0, a0 = xt_start(start, wheelbase_m=self.vehicle.wheelbase_m)
        c_x = (1.0, v0, v1, a0, desired_speed_mps)  # (1, v0, v1, a0, V_des)
        self._neg_tv_post = -self._sx * cfg.safety_time_gap_s * v1  # post-horizon rows drive at v1

        # samples: x', x'' (k, n, m); u = x / x_e (m, k n) and its powers; y~, y', y''
        np.matmul(np.array(c_x[1:4], dtype=dt), self._f_tab, out=self._lhs[1])
        np.matmul(self._lhs[:2, self._n_x :].T, self._c_x, out=self._xd_xdd.reshape(-1, M))
        p = self._pow
        np.matmul(self._c_u, self._lhs[:2, : K * N], out=p[0])
        np.multiply(p[0], p[0], out=p[1])
        np.multiply(p[1], p[0:2], out=p[2:4])  # u^3, u^4
        np.multiply(p[3], p[0], out=p[4])
        a3 = np.dot(np.array(c_y, dtype=dt), self._y_tab).reshape(M, 3, 6)
        np.matmul(a3, p.transpose(1, 0, 2), out=self._y_mk)
        y_mk = self._y_mk.reshape(M, 3, K, N)
        np.copyto(self._ys[:K], y_mk[:, 0].transpose(1, 2, 0))
        np.copyto(self._yd, y_mk[:, 1:].transpose(1, 2, 3, 0))
        self._ys[K:] = self._sy * y_target_m

        # one reason per candidate: the first failing row (REASONS order), "ok" when none
        mot_max, mot_min = self._motion()
        fails = self._fails
        fails[0] = x_limit_fails(
            start, np.asarray(c_y), self._a_table, self.grid.x_end_m, x_limit_m=x_limit_m, clear_y_m=clear_y_m
        )[None, :]
        np.less(mot_min, self._lo, out=fails[1:5])
        np.greater(mot_max, self._hi, out=self._fail_tmp)
        fails[1:5] |= self._fail_tmp
        # the traffic stage's flags come after the kinematic ones: when no candidate can be driven
        # they change no reason, and no risk picks a candidate
        drivable = score_undrivable or not fails[:5].any(axis=0).all()
        collision, d_min = self._traffic(start, obstacles) if drivable else (None, None)
        fails[5] = False if collision is None else collision
        reason = self._code_of_row[fails.argmax(axis=0).T.ravel()]

        # losses: closed-form quadratic forms (float64), (M, N); U_risk NaN when not computed
        cy, cx = np.asarray(c_y), np.asarray(c_x)
        u_yx = self._g_yx @ (cy[:, None] * cy).ravel()
        u_xt = (self._g_xt @ (cx[:, None] * cx).ravel()).reshape(M, N)
        if d_min is not None:
            u_risk = risk_term(d_min.astype(float)).sum(axis=0).T
        else:
            u_risk = np.full((M, N), 0.0 if drivable or not obstacles else math.nan)
        return self._result(start, t_now_s, np.asarray(c_y), cx[:4], u_yx, u_xt, u_risk, reason, v1)

    def is_safe(self, trajectory: QuinticTrajectory, *, t_from_s: float, obstacles: Sequence[Neighbour]) -> bool:
        """Whether the rest of an accepted plan still keeps the collision rule (see
        :func:`controller.planning.plan.remainder_is_safe`); the loop replans when it does not."""
        return remainder_is_safe(
            trajectory, t_from_s=t_from_s, obstacles=obstacles, planner=self.cfg, vehicle=self.vehicle, grid=self.grid
        )

    def _motion(self) -> tuple[NDArray[np.floating[Any]], NDArray[np.floating[Any]]]:
        """Speed, tangential accel, curvature and lateral accel at the samples; max/min over them.

        The formulas of :func:`controller.domain.bicycle.motion_along_path`, in place.
        """
        yp, ypp = self._yd
        q, r, t = self._q, self._r, self._t
        v, at, kap, alat = self._mot
        np.multiply(yp, yp, out=q)
        q += 1.0
        np.sqrt(q, out=r)
        np.multiply(self._xd_xdd, r, out=self._mot[:2])  # v = x' r and the x'' r part of a_t
        np.multiply(q, r, out=t)
        np.divide(ypp, t, out=kap)
        np.multiply(v, v, out=t)
        np.multiply(t, kap, out=alat)
        np.multiply(alat, yp, out=t)
        at += t
        return self._mot.max(axis=1), self._mot.min(axis=1)  # (4, N, M)

    def _traffic(
        self, start: VehicleState, obstacles: Sequence[Neighbour]
    ) -> tuple[NDArray[np.bool_] | None, NDArray[np.floating[Any]] | None]:
        """Collision flags (N, M) and risk distances d_i (O, N, M) against the predicted obstacles,
        :data:`OBSTACLE_CHUNK` obstacles at a time (the same numbers as all at once)."""
        if not obstacles:
            return None, None
        K = self._q.shape[0]
        neg_tv = self._neg_tv  # -t_gap v_AV~, once: after this the motion buffer is free for dx
        np.multiply(self._mot[0], -self._sx * self.cfg.safety_time_gap_s, out=neg_tv[:K])
        neg_tv[K:] = self._neg_tv_post
        parts = [
            self._traffic_pass(start, obstacles[i : i + OBSTACLE_CHUNK])
            for i in range(0, len(obstacles), OBSTACLE_CHUNK)
        ]
        if len(parts) == 1:
            return parts[0]
        return np.logical_or.reduce([hit for hit, _ in parts]), np.concatenate([d for _, d in parts])

    def _traffic_pass(
        self, start: VehicleState, obstacles: Sequence[Neighbour]
    ) -> tuple[NDArray[np.bool_], NDArray[np.floating[Any]]]:
        """:meth:`_traffic` for a few obstacles (``_neg_tv`` set)."""
        n_obs = len(obstacles)
        K, N, M = self._q.shape
        kx, cfg, veh, dt = self._kx, self.cfg, self.vehicle, self._dt
        sx, sy, tg = self._sx, self._sy, cfg.safety_time_gap_s
        self._grow(n_obs)
        # per-obstacle scalars in plain Python (a handful of obstacles: cheaper than numpy calls).
        # Gap rule, front bumpers: violation if -(L_o + gap + tg v_AV) < dx < L_AV + gap + tg v_o;
        # with dxr = dx + (L_o + gap) (scaled): dxr > -tg v_AV and dxr < hi + (L_o + gap).
        front = veh.length_m + cfg.safety_gap_m
        rows = []
        for o in obstacles:
            ob = o.state
            rear_o = sx * (o.length_m + cfg.safety_gap_m)
            rows.append(
                (
                    -sx * ob.speed_mps * math.cos(ob.heading_rad),
                    rear_o - sx * (ob.x_m - start.x_m),
                    sy * ob.y_m,
                    sy * ob.speed_mps * math.sin(ob.heading_rad),
                    sx * (front + tg * ob.speed_mps) + rear_o,
                    (sy * (0.5 * (veh.width_m + o.width_m) + cfg.lateral_margin_m)) ** 2,
                    rear_o,
                )
            )
        par = np.array(rows)  # (n_obs, 7): -vx~, rear~ - x~0, y~0, vy~, hi, w~^2, rear~
        col = (n_obs, 1, 1, 1)
        rhs = self._obs_rhs[:n_obs]
        w2, rear = par[:, 5].reshape(col).astype(dt), par[:, 6].reshape(col)
        if cfg.prediction == "constant_velocity":  # affine in t: dxr = x_e H + F - vx~ t + (rear~ - x~0)
            rhs[:, 2:] = par[:, :2, None]
            lateral = par[:, 3].any()
            y_obs = (
                (par[:, 2:3, None] + par[:, 3:4, None] * self._pred_times)[..., None]
                if lateral
                else par[:, 2].reshape(col)
            )
            hi, x_obs = par[:, 4].reshape(col), None
        else:
            pred = predict(obstacles, self._pred_times, model=cfg.prediction)
            rhs[:, 2] = 0.0
            rhs[:, 3] = par[:, 6:7]
            x_obs, y_obs = sx * (pred.x_m - start.x_m), sy * pred.y_m[..., None]
            hi = (sx * (front + tg * pred.speed_mps) + par[:, 6, None, None])[..., None]

        neg_tv = self._neg_tv
        dxr, dy = self._dx[:n_obs], self._dy[:n_obs]
        b1, b2 = self._b1[:n_obs], self._b2[:n_obs]
        np.matmul(self._lhs[:, : kx * N].T, rhs, out=dxr.reshape(n_obs, kx * N, M))
        if x_obs is not None:
            dxr -= x_obs[..., None].astype(dt)
        np.subtract(self._ys, y_obs.astype(dt), out=dy)
        np.multiply(dy, dy, out=dy)  # dy~^2 from here on
        np.less(dy, w2, out=b1)
        np.less(dxr, hi.astype(dt), out=b2)
        b1 &= b2
        np.greater(dxr, neg_tv, out=b2)
        b1 &= b2
        hit = b1.reshape(n_obs * kx, N * M).any(axis=0).reshape(N, M)
        # risk distance over the K samples only (the post rows serve the gap test), in place
        dx, dyk = dxr[:, :K], dy[:, :K]
        dx -= rear.astype(dt)
        if self._use_x:
            np.multiply(dx, dx, out=dx)
            if self._use_y:
                dx += dyk
            return hit, dx.min(axis=1)  # (N, M), (n_obs, N, M)
        if self._use_y:
            return hit, dyk.min(axis=1)
        return hit, np.zeros((n_obs, N, M), dtype=dt)  # p1 = p2 = 0: no distance information, d = 0

    def _result(
        self,
        start: VehicleState,
        t_now_s: float,
        c_y: NDArray[np.float64],
        c_x: NDArray[np.float64],
        u_yx: NDArray[np.float64],
        u_xt: NDArray[np.float64],
        u_risk: NDArray[np.float64],
        reason: NDArray[np.int8],
        v_end_mps: float,
    ) -> Plan:
        cfg = self.cfg
        M, N = self._shape
        u_total = (cfg.w_yx * u_yx[:, None] + cfg.w_xt * u_xt + cfg.w_risk * u_risk).ravel()
        feasible = reason == 0
        a = (c_y @ self._a_table).reshape(M, 6)
        b = (c_x @ self._b_table).reshape(M * N, 6)
        table = CandidateTable(
            m=self._m_idx,
            n=self._n_idx,
            x_end_m=self._xe_col,
            t_end_s=self._t_col,
            U_yx=np.repeat(u_yx, N),
            U_xt=u_xt.ravel(),
            U_risk=u_risk.ravel(),
            U_total=u_total,
            feasible=feasible,
            reason=reason,
            shape=(M, N),
            x0_m=start.x_m,
            t0_s=t_now_s,
            yx_coeffs=a,
            xt_coeffs=b,
        )
        reasons = dict(zip(REASONS, np.bincount(reason, minlength=len(REASONS)).tolist()))
        if reasons["ok"] == 0:
            return Plan(ok=False, chosen=None, trajectory=None, candidates=table, reasons=reasons)
        chosen = int(np.argmin(np.where(feasible, u_total, np.inf)))
        m, n = divmod(chosen, N)
        traj = QuinticTrajectory(
            x0_m=start.x_m,
            t0_s=t_now_s,
            a=a[m],
            b=b[chosen],
            x_end_m=float(self._xe_col[chosen]),
            t_end_s=float(self._t_col[chosen]),
            v_end_mps=v_end_mps,
            wheelbase_m=self.vehicle.wheelbase_m,
        )
        return Plan(ok=True, chosen=chosen, trajectory=traj, candidates=table, reasons=reasons)
