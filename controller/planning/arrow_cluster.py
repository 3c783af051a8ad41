"""Arrow-cluster planner: double-sampled quintic candidates and their losses (eqs 5-11).

Sampling (eqs 5-6), fitted to the kinematics: a candidate is a pair (x_e(m), T(m, n)),
an end distance and a duration the x-t quintic of eq. 7 can drive from the start
state. For a duration T, x' and x'' of the x-t quintic are affine in x_e at every
sample time, so the end distances that keep speed in [v_min, v_max] and acceleration
in [-decel, accel] at the samples form one interval; it is found on the dense
durations ``ClusterGrid.band_t_s`` (T_min..T_max every ``band_step_s``), within the
outer bounds d_min..d_max of eq. 5 and no longer than the ramp end allows (``x_limit_m``,
or with ``clear_y_m`` where the y-x curve still crosses that line by it). The M end
distances are the bin centres of the union of these intervals; for each, the N
durations are the bin centres from the shortest duration that reaches it to the longest
that can stop short of it (crossings interpolated between the dense durations). So
every candidate is a lane change a car can drive, both a fast one (accelerating,
ending far ahead: the gap ahead of a main-lane vehicle) and a slow one (braking,
ending short: the gap behind it), and the loss and the checks pick among them.
Positions are relative to the start: x_e is a distance, T a duration. Nothing can be
driven (no dense duration admits any x_e): the grid of eq. 6 as printed
(:func:`controller.planning.plan.paper_grid`), and every candidate fails.

Candidates (eq. 7): one y(x) quintic per m, from the state's (y_s, tan(phi),
curvature) to (y_target, 0, 0) at x_e(m) (so w = y_target - y_s, which lets a
replan mid-manoeuvre use the same code); one x(t) quintic per pair (m, n), from
(0, v cos(phi), x'') to (x_e(m), v1, 0) at T(m, n), with v1 eq. 7's v_comfort (the
``v_end_mps`` of the call) or, with ``xt_end_speed = "free"``, ``2 x_e/T - v0 - a0 T/6``
(the minimum-jerk end speed: the end speed is then sampled with (x_e, T)).

Losses, U_total (8) of U_yx (9), U_xt (10) and U_risk (11):
``U_yx = w_yx_1 S + w_yx_2 int_0^x_e y''^2 dx + w_yx_3 int_0^x_e y'''^2 dx`` with S the
arc length int_0^x_e sqrt(1 + y'^2) dx (the paper's "length"; Gauss-Legendre, no closed
form), the other two closed-form quadratic forms; ``U_xt`` likewise with
``int (x' - V_des)^2 dt = int x'^2 dt - 2 V_des x_e + V_des^2 T``; and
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
more over ``post_horizon_s`` after T, at its end speed on y_target) the AV and an
obstacle overlap laterally (|dy| < half-sum of widths + ``lateral_margin_m``) with
a bumper-to-bumper gap below ``safety_gap_m + safety_time_gap_s * v_behind``.
Positions are front bumpers (SUMO's convention); the overlap test ignores the
bodies' rotation, which the lateral margin covers (0.5 m: a 4.5 m body at 6 deg).

Implementation: all M x N candidates at once, with everything that depends only on
the configuration built in ``__init__``. The solves are linear in the boundary
values: in normalised time s = t/T, ``beta = x_e E_p1 + T v0 E_v0 + T v1 E_v1 + T^2 a0 E_a0``
(fixed unit solutions E), so at the fixed sample times ``x^(r)(s_k) = T^-r (x_e h_k +
T g_k + T^2 g'_k)``: a (K, 3) matrix per call times three (M, N) columns per order, one
matmul (the obstacles' constant-velocity motion, affine in t = T s_k, folds into the
same product). The band is the same algebra on the dense durations; U_xt, its
integrals and the coefficients b are monomials x_e^q T^k (one precomputed map), U_yx's
curvature terms likewise in x_e, its arc length an 8-node Gauss-Legendre sum. The y-x side
depends on m only, as in the paper: ``alpha(m) = (y_s, y_t, x_e y'_s, x_e^2 y''_s) . E_y``
in u = x/x_e; y(x(t_k)) needs the powers of u and one batched matmul over m. The
sample arithmetic runs in ``sample_dtype`` (float32 by default: positions are relative
to the start and resolve to < 0.1 mm; the band, the coefficients and the losses stay
float64) on preallocated buffers laid out (sample, m, n), so the reductions over the
samples run on contiguous rows and give the candidate table's order. The steering rate
(14 operations a sample) is computed only when a bound from the motion stage's maxima says a
sample may break its limit. The traffic stage runs in passes of a few obstacles; with more
than one pass, dy^2 and the lateral overlap are computed once per lane (a fleet's AV sees many
vehicles on two lanes), and a plan asked with ``score_undrivable=False`` checks the obstacles
nearest the AV first and stops once no candidate is left. One planner
instance per thread (it owns the buffers). ``tests/oracles/planner_reference.py`` is
a per-candidate loop over the same equations, used by the tests and the benchmark.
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
    PlanRequest,
    QuinticTrajectory,
    crossing_bound,
    gap_conflict,
    paper_grid,
    remainder_is_safe,
    risk_term,
    spread,
    x_limit_fails,
)

__all__ = [
    "ArrowClusterPlanner",
    "CandidateTable",
    "ClusterGrid",
    "Plan",
    "PlanRequest",
    "QuinticTrajectory",
    "REASONS",
    "RISK_MIN_DISTANCE",
    "gap_conflict",
    "remainder_is_safe",
    "risk_term",
]

_MOTION = ("speed", "accel", "curvature", "lat_accel", "steer_rate")  # rows of the motion buffer, in REASONS order
# obstacles per pass of the traffic stage: each pass's arrays (a few obstacles x samples x
# candidates) stay near the L2 cache size; a fleet's AV can see 20 or more vehicles
OBSTACLE_CHUNK = 3
_F64 = NDArray[np.float64]
# the steering-rate bound's margin below the limit (_motion): far more than float32 rounding (~1e-6)
RATE_MARGIN = 1e-3
_FAR = 1e300  # "unreachable" in the running bounds of the band (finite: it enters an interpolation)


def _unit_basis(**nonzero: float) -> _F64:
    """Normalised quintic coefficients for one unit boundary value (the solve is linear)."""
    args = dict(p0=0.0, v0=0.0, a0=0.0, p1=0.0, v1=0.0, a1=0.0, T=1.0) | nonzero
    return quintic.solve_unit(**args)


def _yx_monomial_map(q: _F64, e_y: _F64, xe_pow: _F64) -> _F64:
    """(16, 2 * 8) map from c (x) c, c = (y_s, y_t, y'_s, y''_s), to the coefficients of the powers
    ``xe_pow`` of x_e in int y''^2 dx and int y'''^2 dx (eq. 9).

    alpha = (y_s, y_t, x_e y'_s, x_e^2 y''_s) . E_y in u = x/x_e, and int_0^x_e (y^(r))^2 dx =
    x_e^(1-2r) alpha^T Q_r(1) alpha: c_i c_j contributes (E_y Q_r E_y^T)_ij x_e^(p_i + p_j + 1 - 2r).
    """
    p = (0, 0, 1, 2)
    out = np.zeros((4, 4, 2, xe_pow.size))
    for row, r in enumerate((2, 3)):
        g = e_y @ q[r - 1] @ e_y.T
        for i in range(4):
            for j in range(4):
                out[i, j, row, int(np.flatnonzero(xe_pow == p[i] + p[j] + 1 - 2 * r)[0])] += g[i, j]
    return out.reshape(16, -1)


def _xt_monomial_map(q: _F64, bases: tuple[_F64, _F64, _F64, _F64], w_xt: tuple[float, float, float]) -> _F64:
    """The x-t side of eq. 10 and its coefficients as monomials x_e^q T^k (q = 0..2, k = -5..3).

    With c = (1, v0, v1, a0, V_des): beta = x_e E_p1 + T (v0 E_v0 + v1 E_v1) + T^2 a0 E_a0 =
    z . W with z = (x_e, T, T^2) and W linear in c, so each integral T^(1-2r) beta^T Q_r beta
    (plus -2 V x_e + V^2 T for the first) has monomial coefficients quadratic in c, and each
    coefficient b_j = beta_j / T^j linear in c, i.e. c_0 c with c_0 = 1. Returns the (5, 5 * 3 * 10 * 9)
    map G with ``c @ (c @ G)`` the coefficients (q, row, k) of 10 rows: I_xt_1..3, U_xt, b_0..b_5.
    """
    e_p1, e_v0, e_v1, e_a0 = bases
    w_of_c = np.zeros((5, 3, 6))  # W = sum_c c_c w_of_c[c]
    w_of_c[0, 0], w_of_c[1, 1], w_of_c[2, 1], w_of_c[3, 2] = e_p1, e_v0, e_v1, e_a0
    zq, zk = (1, 0, 0), (0, 1, 2)  # z_a = x_e^zq[a] T^zk[a]
    quad = np.zeros((5, 5, 4, 3, 9))  # (c, d, row, q, k + 5)
    for r in range(3):
        g = np.einsum("cai,ij,dbj->cdab", w_of_c, q[r], w_of_c)
        for a in range(3):
            for b in range(3):
                quad[:, :, r, zq[a] + zq[b], zk[a] + zk[b] + 1 - 2 * (r + 1) + 5] += g[:, :, a, b]
    quad[0, 4, 0, 1, 5] -= 2.0  # -2 V x_e
    quad[4, 4, 0, 0, 6] += 1.0  # V^2 T
    quad[:, :, 3] = np.einsum("r,cdrqk->cdqk", np.asarray(w_xt), quad[:, :, :3])
    lin = np.zeros((5, 6, 3, 9))  # (c, j, q, k + 5)
    for a in range(3):
        for j in range(6):
            lin[:, j, zq[a], zk[a] - j + 5] += w_of_c[:, a, j]
    out = np.zeros((5, 5, 3, 10, 9))  # (c, d, q, row, k + 5): the coefficients are c^T out c
    out[:, :, :, :4] = quad.transpose(0, 1, 3, 2, 4)
    out[0, :, :, 4:] = lin.transpose(0, 2, 1, 3)  # linear in c = c_0 c with c_0 = 1
    return out.reshape(5, -1)


class ArrowClusterPlanner:
    """Vectorised arrow cluster (eqs 5-11); see the module docstring."""

    def __init__(
        self,
        planner: PlannerConfig,
        vehicle: VehicleConfig,
        *,
        sample_dtype: DTypeLike = np.float32,
        max_steer_rate_radps: float = math.inf,
    ) -> None:
        """``max_steer_rate_radps``: the steering actuator's rate limit (``tracking.max_steer_rate_radps``);
        inf skips the rate check and its y^(3) row."""
        if planner.d_max_m < planner.d_min_m or planner.t_max_s < planner.t_min_s:
            raise ValueError("planner: d_max_m >= d_min_m and t_max_s >= t_min_s required")
        self.cfg, self.vehicle = planner, vehicle
        self.grid = g = ClusterGrid.from_config(planner)
        self.limits = Limits.from_config(vehicle, max_steer_rate_radps=max_steer_rate_radps)
        self._rate = math.isfinite(max_steer_rate_radps)
        motion = _MOTION if self._rate else _MOTION[:-1]
        R = self._orders = 4 if self._rate else 3  # y, y', y'' (and y^(3)) per sample
        bounds = self.limits.bounds()
        self._rate_safe = bounds["steer_rate"][1] * (1.0 - RATE_MARGIN)
        self._lo = np.array([bounds[r][0] for r in motion])[:, None, None]
        self._hi = np.array([bounds[r][1] for r in motion])[:, None, None]
        dt = self._dt = np.dtype(sample_dtype)
        s = g.s
        (M, N), K, P = g.shape, s.size, g.post_tau_s.size
        self._kx = kx = K + P  # x rows: the K samples, then P post-horizon samples
        # Risk metric p1 dy^2 + p2 dx^2 as scaled coordinates dx~^2 + dy~^2 (a zero
        # weight keeps scale 1 and drops the term; the gap tests use the same scale).
        self._use_x, self._use_y = planner.p2 > 0, planner.p1 > 0
        sx = self._sx = math.sqrt(planner.p2) if self._use_x else 1.0
        sy = self._sy = math.sqrt(planner.p1) if self._use_y else 1.0

        # --- unit solutions: y-x in u = x/x_e with values (y_s, y_t, x_e y'_s, x_e^2 y''_s),
        # x-t in s = t/T with values (x_e, T v0, T v1, T^2 a0)
        e_p0, e_p1, e_v0, e_a0, e_v1 = (_unit_basis(**{k: 1.0}) for k in ("p0", "p1", "v0", "a0", "v1"))
        self._e_y = np.stack([e_p0, e_p1, e_v0, e_a0])  # (4, 6)
        # the end speed: "comfort" (eq. 7) v1 given; "free" v1 = 2 x_e/T - v0 - a0 T/6, the speed
        # at which the minimum-jerk (quartic) profile covers x_e in T. v1 = (x_e/T, 1, T) . _v1_of
        self._free_end = planner.xt_end_speed == "free"
        if self._free_end:
            e_p1, e_v0, e_a0, e_v1 = e_p1 + 2.0 * e_v1, e_v0 - e_v1, e_a0 - e_v1 / 6.0, np.zeros(6)
        e_x = np.stack([e_p1, e_v0, e_v1, e_a0])  # (4, 6)
        # d^r/ds^r of the four x-t solutions at the samples: tab[r, k, basis]
        pw = [np.stack([quintic.evaluate(np.eye(6)[i], s, order=r) for i in range(6)], axis=-1) for r in range(3)]
        self._x_tab = np.stack([pw[r] @ e_x.T for r in range(3)])  # (3, K, 4)
        self._x_mix = np.zeros((4, 3))  # (1, v0, v1, a0) -> per-call (h, g, g') columns, set in plan()

        # --- the kinematic band: rows (order r, sample k) whose x^(r) depends on x_e
        # (interior samples; x'' not at s = 1/2), over the dense durations T_j:
        # x^(r)(s_k; T_j) = x_e H[row, j] + (v0, v1, a0) . F[:, row, j]; a bound b on x^(r) is the
        # bound (b - F)/H on x_e, stored as b/H - (v0, v1, a0) . F/H
        t_j = g.band_t_s
        orders, ks = np.nonzero(np.abs(self._x_tab[1:, :, 0]) > 1e-12)
        orders = orders + 1
        expo = orders[:, None].astype(float)
        tab = self._x_tab[orders, ks]  # (rows, 4)
        h = tab[:, :1] * t_j[None, :] ** -expo
        band_f = np.stack([tab[:, c, None] * t_j[None, :] ** (p - expo) for c, p in ((1, 1), (2, 1), (3, 2))])
        speed = (vehicle.min_speed_mps, vehicle.max_speed_mps)
        accel = (-vehicle.max_decel_mps2, vehicle.max_accel_mps2)
        low = np.where(orders == 1, speed[0], accel[0])[:, None]
        high = np.where(orders == 1, speed[1], accel[1])[:, None]
        # laid out (J, rows + 1): a reduction per duration over contiguous rows; the last column is
        # eq. 5's d_min / d_max (no dependence on the state)
        J = t_j.size
        band_lo = np.concatenate([(np.where(h > 0, low, high) / h).T, np.full((J, 1), planner.d_min_m)], axis=1)
        band_hi = np.concatenate([(np.where(h > 0, high, low) / h).T, np.full((J, 1), planner.d_max_m)], axis=1)
        self._band = np.stack([band_lo, band_hi])  # (2, J, rows + 1): the lower and the upper bounds
        f_t = np.concatenate([(band_f / h).transpose(0, 2, 1), np.zeros((3, J, 1))], axis=2)
        self._band_f = f_t.reshape(3, -1)  # (3, J * (rows + 1))
        self._band_shape = band_lo.shape
        self._t_ab = np.empty((M, 2))  # (T_a, T_b) per end distance
        xg = g.limit_x_m  # the ramp-end bound's dense end distances (_x_e_max): their powers 0..2
        self._limit_x_pow, self._six = np.stack([np.ones_like(xg), xg, xg * xg], axis=1), np.arange(6.0)
        # bin centres (plan.spread) as weights of (lo, hi): x_e across the band, T across each x_e's durations
        self._frac_m, self._frac_n = (np.stack([1.0 - f, f]) for f in (spread(0.0, 1.0, M), spread(0.0, 1.0, N)))
        self._frac_m = self._frac_m.T  # (M, 2)

        # --- losses (eqs 9-10) in closed form: int_0^D (p^(r))^2 = D^(1-2r) beta^T Q_r(1) beta
        q = np.stack([quintic.q_matrix(1.0, r) for r in (1, 2, 3)])  # (3, 6, 6)
        arc_d1 = np.stack([quintic.evaluate(np.eye(6)[i], g.arc_u, order=1) for i in range(6)])  # (6, G): d u^j/du
        self._w_yx = np.array([planner.w_yx_1, planner.w_yx_2, planner.w_yx_3])
        self._xe_pow = np.arange(2.0, -6.0, -1.0)  # x_e^2 .. x_e^-5
        self._yx_map = _yx_monomial_map(q, self._e_y, self._xe_pow)
        self._xt_map = _xt_monomial_map(q, (e_p1, e_v0, e_v1, e_a0), (planner.w_xt_1, planner.w_xt_2, planner.w_xt_3))
        # y~, y', y'' rows per m from alpha: alpha D_r scaled by (s_y, 1/x_e, 1/x_e^2), columns in the
        # power order of the buffer, [u, u^2, u^3, u^4, u^5, 1]
        perm = [1, 2, 3, 4, 5, 0]
        d_cat = np.stack([quintic.derivative_matrix(r)[:, perm] for r in range(R)])  # (R, 6, 6)
        d_cat[0] *= sy
        self._d_arc = np.concatenate([d_cat.transpose(1, 0, 2).reshape(6, 6 * R), arc_d1], axis=1)  # (6, 6 R + G)

        # --- buffers, sample layout (k, m, n) = (k, candidate). Buffers that are dead by the time
        # the next stage starts are reused (the working set stays near the L2 cache size):
        # pow (u powers) -> mot (motion) -> dx (obstacles), y_rmk (y per order and m) -> q, r, t -> -t_gap v,
        # kin (x', x'', y', y'') -> dy (obstacles).
        C = M * N
        E = K * C
        self._lhs = np.empty((3, K, 3), dtype=dt)  # per order: (h, g, g') at the samples
        self._rhs_d = np.empty((2, 3, M, N), dtype=dt)  # x': (x_e/T, 1, T); x'': (x_e/T^2, 1/T, 1)
        self._rhs_d[0, 1] = self._rhs_d[1, 2] = 1.0
        self._n_cols = 5 if self._free_end else 4  # x_e/T enters the post rows only with a free end speed
        self._rhs_o = np.empty((self._n_cols, M, N), dtype=dt)  # x and the obstacles: (x_e, T, T^2, 1[, x_e/T])
        self._rhs_o[3] = 1.0
        self._rhs_u = np.empty((M, 3, N), dtype=dt)  # u = x/x_e: (1, T/x_e, T^2/x_e)
        self._rhs_u[:, 0] = 1.0
        self._kin = np.empty((4, K, M, N), dtype=dt)  # x', x'', y', y'' (contiguous: reused for dy)
        self._xd_xdd, self._yd = self._kin[:2], self._kin[2:]
        self._pow = np.empty((6, M, K * N), dtype=dt)  # u^1..u^5, 1 per m over (k, n)
        self._pow[5] = 1.0
        self._mot = self._pow[: len(motion)].reshape(-1, K, M, N)  # rows of _MOTION: v, a_t, kappa, a_lat (, rate)
        # y~, y', y'' (, y^(3)) per m laid out (order, m, sample): the batched matmul over m writes each
        # m's (R, K N) block with the row stride M K N (BLAS's ldc, where the results go, not how they
        # are computed), so each order is one contiguous block and y^(3) needs no copy
        self._y_rmk = np.empty((R, M, K * N), dtype=dt)
        flat = self._y_rmk.reshape(-1)
        # q, r, t over y~, y', y'' once those are copied out; t is free again by the rate's scratch w
        self._q_buf, self._r_buf, self._t_buf = (flat[i * E : (i + 1) * E].reshape(K, M, N) for i in range(3))
        self._w_buf = self._t_buf
        # -s_x t_gap v_AV (after the motion stage); its own buffer when the post rows outnumber the spare
        self._neg_tv = flat[: kx * C].reshape(kx, M, N) if kx * C <= flat.size else np.empty((kx, M, N), dtype=dt)
        self._ys = np.empty((kx, M, N), dtype=dt)  # y~, post rows = y_target
        self._ys_target = math.nan  # the y_target the post rows hold
        self._pred_t = np.empty((kx, M, N))  # prediction times t_k = T s_k, then T + tau_p (predict())
        self._pred_t32 = np.empty((kx, M, N), dtype=dt)  # the same for obstacles moving sideways
        self._t_pow = np.ones((9, M, N))  # T^-5 .. T^3 per candidate (float64, the losses)
        # obstacle rows: dx~ + rear~ = lhs . (x_e, T, T^2, 1); the obstacle's speed enters
        # column 1 (times -s_x t/T) and its start gap column 3
        self._t_over_T = np.concatenate([-sx * s, np.full(P, -sx)])
        self._tau_col = np.concatenate([np.zeros(K), -sx * g.post_tau_s])
        self._sx_tau = sx * g.post_tau_s
        self._lhs_base = np.zeros((kx, self._n_cols))
        self._lhs_base[K:, 0] = sx

        self._fails = np.empty((len(REASONS), M, N), dtype=bool)  # REASONS[1:] rows, then "ok" = True
        self._fails[-1] = True
        self._fails[REASONS.index("steer_rate") - 1] = False  # row of REASONS[i + 1]; stays so without the rate check
        self._fail_tmp = np.empty((len(motion), M, N), dtype=bool)
        self._mot_max, self._mot_min = (np.empty((len(motion), M, N), dtype=dt) for _ in range(2))
        self._code_of_row = np.array(list(range(1, len(REASONS))) + [0], dtype=np.int8)
        self._obs_cap = 0
        self._grow(3)  # FV, RV and the ramp leader; more obstacles reallocate
        # per plan: the prediction times by dtype; the lanes' slots (obstacles on a fixed y) by y~0 and (y~0, w~^2)
        self._times_of: dict[str, NDArray[np.floating[Any]]] = {}
        self._lane_dy: dict[float, int] = {}
        self._lane_lat: dict[tuple[float, float], int] = {}
        self._lane_dy2: NDArray[np.floating[Any]] = np.empty((0, kx, M, N), dtype=dt)
        self._lane_overlap: NDArray[np.bool_] = np.empty((0, kx, M, N), dtype=bool)
        self._lane_cap = 0
        self._grow_lanes(2)  # the main lane and the ramp lane
        self._dist = np.empty((3, M, N), dtype=dt)  # risk distances per obstacle, in the order of the passes
        mi, ni = np.meshgrid(np.arange(M), np.arange(N), indexing="ij")
        self._m_idx, self._n_idx = mi.ravel(), ni.ravel()
        for a in (self._m_idx, self._n_idx):
            a.setflags(write=False)

    def _grow(self, count: int) -> None:
        """(Re)allocate the per-obstacle buffers for at least ``count`` obstacles."""
        if count <= self._obs_cap:
            return
        _, M, N = self._ys.shape
        shape = (count, self._kx, M, N)
        # dx and dy reuse the memory of u^1..u^5 / the motion rows (the row of ones stays) and
        # of the kinematics, free by then, unless there are too many obstacles
        size = math.prod(shape)
        self._dx, self._dy = (
            spare[:size].reshape(shape) if size <= spare.size else np.empty(shape, dtype=self._dt)
            for spare in (self._pow[:5].reshape(-1), self._kin.reshape(-1))
        )
        self._b1, self._b2 = (np.empty(shape, dtype=bool) for _ in range(2))
        self._obs_lhs = np.empty((count, self._kx, self._n_cols), dtype=self._dt)
        self._obs_cap = count

    def _grow_lanes(self, count: int) -> None:
        """(Re)allocate the per-lane buffers for at least ``count`` lanes (keeping those in use)."""
        if count <= self._lane_cap:
            return
        count = max(count, 2 * self._lane_cap)
        shape = (count, *self._ys.shape)
        dy2, lat = np.empty(shape, dtype=self._dt), np.empty(shape, dtype=bool)
        if self._lane_cap:
            dy2[: self._lane_cap], lat[: self._lane_cap] = self._lane_dy2, self._lane_overlap
        self._lane_dy2, self._lane_overlap, self._lane_cap = dy2, lat, count

    def _grow_dist(self, count: int) -> None:
        if count > self._dist.shape[0]:
            self._dist = np.empty((count, *self._dist.shape[1:]), dtype=self._dt)

    def plan(self, request: PlanRequest, *, score_undrivable: bool = True) -> Plan:
        """Sample, build, score and check all M x N candidates for ``request``; pick the cheapest feasible.

        ``score_undrivable=False``, for a caller that keeps only plans that succeed (the control loop):
        a plan that fails costs what it takes to know it fails. When no candidate passes the
        kinematic checks the traffic stage is skipped; when the obstacles checked so far (nearest the
        AV first) leave no candidate, the rest are. ``reasons``, ``feasible`` and every candidate's
        ``reason`` are then those of the full plan (each candidate the kinematic checks pass collides
        with some obstacle: "collision"), ``U_risk`` and ``U_total`` are NaN. A plan that succeeds is
        the full plan, bit for bit.
        """
        start, y_target_m, x_limit_m, clear_y_m = (
            request.start,
            request.y_target_m,
            request.x_limit_m,
            request.clear_y_m,
        )
        obstacles, desired_speed_mps, t_now_s = request.obstacles, request.desired_speed_mps, request.t_now_s
        v_end_mps = request.v_end_mps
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
        if not all(map(math.isfinite, vals)) or math.isnan(x_limit_m):
            raise ValueError("plan: start state and arguments must be finite (x_limit_m may be inf)")
        dt = self._dt
        M, N = self.grid.shape
        K = self._q_buf.shape[0]
        y_s, yp_s, ypp_s = yx_start(start, wheelbase_m=self.vehicle.wheelbase_m)
        _, v0, a0 = xt_start(start, wheelbase_m=self.vehicle.wheelbase_m)

        # 1. sample: x_e (M,), T (M, N); their powers
        c_y = np.array([[y_s, y_target_m, 0.0, 0.0], [0.0, 0.0, yp_s, 0.0], [0.0, 0.0, 0.0, ypp_s]])
        a_y = c_y @ self._e_y  # alpha = (1, x_e, x_e^2) @ a_y, normalised in u = x/x_e
        x_e_max = self._x_e_max(a_y, x_limit_m - start.x_m, clear_y_m, 1.0 if y_target_m >= y_s else -1.0)
        x_e, t_e = self._sample(v0, a0, v1, x_e_max)
        xp = x_e[:, None] ** self._xe_pow  # (M, 8): x_e^2 .. x_e^-5
        tp = self._t_pow  # (9, M, N): T^-5 .. T^3
        tp[6] = t_e
        np.multiply(t_e, t_e, out=tp[7])
        np.multiply(tp[7], t_e, out=tp[8])
        np.divide(1.0, t_e, out=tp[4])
        for k in range(3, -1, -1):  # T^-k = T^-(k-1) T^-1, k = 2..5 (an accumulate in place copies its input)
            np.multiply(tp[k + 1], tp[4], out=tp[k])
        xe_c, inv_xe = xp[:, 1:2], xp[:, 3:4]
        # 2. build: x' and x'' (k, m, n); u = x/x_e (m, k, n) and its powers; y~, y', y'' per m
        mix = self._x_mix
        mix[0, 0], mix[1, 1], mix[2, 1], mix[3, 2] = 1.0, v0, v1, a0
        np.matmul(self._x_tab, mix, out=self._lhs)
        rd, ro, ru = self._rhs_d, self._rhs_o, self._rhs_u
        np.multiply(xe_c, tp[4], out=rd[0, 0])
        if self._free_end:
            ro[4] = rd[0, 0]
        rd[0, 2] = t_e
        np.multiply(xe_c, tp[3], out=rd[1, 0])
        rd[1, 1] = tp[4]
        ro[0] = xe_c
        ro[1:3] = tp[6:8]
        np.multiply(tp[6:8].transpose(1, 0, 2), inv_xe[:, :, None], out=ru[:, 1:])
        np.matmul(self._lhs[1:], rd.reshape(2, 3, M * N), out=self._xd_xdd.reshape(2, K, M * N))
        p = self._pow
        np.matmul(self._lhs[0], ru, out=p[0].reshape(M, K, N))
        np.multiply(p[0], p[0], out=p[1])
        np.multiply(p[1], p[0:2], out=p[2:4])  # u^3, u^4
        np.multiply(p[3], p[0], out=p[4])
        alpha = xp[:, 2::-1] @ a_y  # (M, 6)
        R = self._orders
        rows_y = alpha @ self._d_arc  # (M, 6 R + G): the y, y', ... rows in the buffer's power order, y' at the nodes
        a3 = (rows_y[:, : 6 * R].reshape(M, R, 6) * xp[:, 2 : 2 + R, None]).astype(dt)
        np.matmul(a3, p.transpose(1, 0, 2), out=self._y_rmk.transpose(1, 0, 2))
        y_rmk = self._y_rmk.reshape(R, M, K, N)
        self._ys[:K] = y_rmk[0].transpose(1, 0, 2)
        self._yd[...] = y_rmk[1:3].transpose(0, 2, 1, 3)
        if y_target_m != self._ys_target:  # the post rows: the AV on the target lane's centre
            self._ys[K:], self._ys_target = self._sy * y_target_m, y_target_m

        # 4. check: motion, then traffic (the risk distances come out of the traffic stage); one
        # reason per candidate: the first failing row (REASONS order), "ok" when none
        mot_max, mot_min = self._motion()
        a_coef = alpha * xp[:, 2:]  # alpha_j / x_e^j
        fails = self._fails
        fails[0] = x_limit_fails(start, a_coef, x_e, y_target_m=y_target_m, x_limit_m=x_limit_m, clear_y_m=clear_y_m)[
            :, None
        ]
        rows = fails[1 : 1 + mot_min.shape[0]]
        np.less(mot_min, self._lo, out=rows)
        np.greater(mot_max, self._hi, out=self._fail_tmp)
        rows |= self._fail_tmp
        v1_of = (2.0, -v0, -a0 / 6.0) if self._free_end else (0.0, v1, 0.0)
        v_end = (2.0 * xe_c * tp[4] - v0 - a0 / 6.0 * t_e) if self._free_end else np.full((M, N), v1)
        # the traffic stage's flags come after the kinematic ones: when no candidate can be driven
        # they change no reason, and no risk picks a candidate
        kinematic: NDArray[np.bool_] = np.logical_or.reduce(fails[:-2], axis=0)
        drivable = score_undrivable or not kinematic.all()
        alive = None if score_undrivable else ~kinematic
        collision, d_min = self._traffic(start, obstacles, t_e, v_end, v1_of, alive) if drivable else (None, None)
        fails[-2] = False if collision is None else collision
        reason = self._code_of_row[fails.argmax(axis=0).ravel()]

        # 3. score: closed forms and the arc length (float64); U_risk NaN when not computed
        yx = self._yx_integrals(rows_y[:, 6 * R :], x_e, xp, np.array([y_s, y_target_m, yp_s, ypp_s]))  # (5, M)
        i_xt, u_xt, b_coef = self._xt_integrals(xp, v0, v1, a0, desired_speed_mps)
        if d_min is not None:
            u_risk = risk_term(d_min.astype(float)).sum(axis=0)
        else:
            u_risk = np.full((M, N), math.nan if obstacles else 0.0)  # not computed (the plan fails)
        return self._result(start, t_now_s, x_e, t_e, v_end, a_coef, b_coef, yx, i_xt, u_xt, u_risk, reason)

    def is_safe(self, trajectory: QuinticTrajectory, *, t_from_s: float, obstacles: Sequence[Neighbour]) -> bool:
        """Whether the rest of an accepted plan still keeps the collision rule (see
        :func:`controller.planning.plan.remainder_is_safe`); the loop replans when it does not."""
        return remainder_is_safe(
            trajectory, t_from_s=t_from_s, obstacles=obstacles, planner=self.cfg, vehicle=self.vehicle, grid=self.grid
        )

    def _x_e_max(self, a_y: _F64, room: float, clear_y: float | None, toward: float) -> float:
        """The longest end distance the ramp end allows (the reference's ``end_distance_limit``)."""
        if not math.isfinite(room):
            return math.inf
        if clear_y is None:
            return room
        xg = self.grid.limit_x_m
        u = np.minimum(max(room, 0.0), xg) / xg  # where the curve of end distance x is at the ramp end
        alpha = self._limit_x_pow @ a_y  # (L, 6)
        y_at = (alpha * u[:, None] ** self._six).sum(axis=1)
        return crossing_bound(xg, toward * (y_at - clear_y))

    def _sample(self, v0: float, a0: float, v1: float, x_e_max: float) -> tuple[_F64, _F64]:
        """Stage 1: x_e (M,) and T (M, N) in the kinematic band (module docstring), x_e <= ``x_e_max``."""
        cfg, t_j = self.cfg, self.grid.band_t_s
        self._band[1, :, -1] = min(cfg.d_max_m, x_e_max)
        f = (np.array([v0, v1, a0]) @ self._band_f).reshape(self._band_shape)
        bounds = self._band - f
        lo = np.maximum.reduce(bounds[0], axis=1)  # (J,) the end distances duration T_j can drive
        hi = np.minimum.reduce(bounds[1], axis=1)
        drivable = lo <= hi
        if not drivable.all():
            if not drivable.any():
                return paper_grid(cfg)
            lo, hi = np.where(drivable, lo, _FAR), np.where(drivable, hi, -_FAR)
        # farthest end of any duration up to T_j, nearest end of any duration from T_j on
        far = np.maximum.accumulate(hi)
        near = np.minimum.accumulate(lo[::-1])[::-1]
        x_e = self._frac_m @ np.array([near[0], far[-1]])  # bin centres of [near[0], far[-1]]
        t_ab = self._t_ab
        t_ab[:, 0] = np.interp(x_e, far, t_j)  # the shortest duration that reaches x_e
        t_ab[:, 1] = np.interp(x_e, near, t_j)  # the longest that can stop short of it
        return x_e, t_ab @ self._frac_n

    def _yx_integrals(self, dy_du: _F64, x_e: _F64, xp: _F64, c_y: _F64) -> _F64:
        """(x_e, U_yx, arc length, int y''^2 dx, int y'''^2 dx) per m, (5, M): the y-x side of the table.

        ``dy_du`` (M, G): dy/du at the arc-length nodes (u = x/x_e); ``c_y`` = (y_s, y_t, y'_s, y''_s). The two
        squared-derivative integrals are x_e^(1-2r) v^T G_r v with v = (y_s, y_t, x_e y'_s,
        x_e^2 y''_s): a Laurent polynomial in x_e whose coefficients are quadratic in c_y.
        """
        slope = dy_du * xp[:, 3:4]  # y' = (dy/du) / x_e at the quadrature nodes, (M, G)
        arc = x_e * (np.sqrt(1.0 + slope * slope) @ self.grid.arc_w)
        out = np.empty((5, x_e.size))
        out[0], out[2] = x_e, arc
        np.matmul(((c_y[:, None] * c_y).reshape(-1) @ self._yx_map).reshape(2, -1), xp.T, out=out[3:])
        np.matmul(self._w_yx, out[2:], out=out[1])  # eq. 9
        return out

    def _xt_integrals(self, xp: _F64, v0: float, v1: float, a0: float, v_des: float) -> tuple[_F64, _F64, _F64]:
        """The three integrals of eq. 10 (3, M, N), U_xt (M, N) and the coefficients b (M*N, 6).

        All are sums of monomials x_e^q T^k (:func:`_xt_monomial_map`): per m the coefficients,
        then one batched matmul against the powers of T.
        """
        _, M, N = self._t_pow.shape
        c = np.array([1.0, v0, v1, a0, v_des])
        g = c @ (c @ self._xt_map).reshape(5, -1)  # (3 * 10 * 9,) by x_e power
        rows = (xp[:, 2::-1] @ g.reshape(3, 90)).reshape(M, 10, 9) @ self._t_pow.transpose(1, 0, 2)  # (M, 10, N)
        losses = np.ascontiguousarray(rows[:, :4].transpose(1, 0, 2))
        return losses[:3], losses[3], rows[:, 4:].transpose(0, 2, 1).reshape(M * N, 6)

    def _rate_within_limit(
        self, q: NDArray[np.floating[Any]], mx: NDArray[np.floating[Any]], mn: NDArray[np.floating[Any]]
    ) -> bool:
        """Whether no sample can break the steering-rate limit, from maxima the motion stage has.

        In the rate formula of :meth:`_motion` q, r and 1 + (L kappa)^2 are >= 1, so
        |delta'| <= L |x'| (|y'''| + 3 |y'| y''^2), and with the largest values over every sample:
        |x'| <= |speed| (r >= 1), y'^2 = q - 1, |y''| = |kappa| q^(3/2), and |y'''| (``_y_rmk[3]``). Each
        is widened by the float32 rounding that recovers it; below the limit by :data:`RATE_MARGIN`
        (far more than the rounding of the formula's 14 operations) the computed rate cannot break
        it either, so the flags are those the full computation gives.
        """
        y3 = self._y_rmk[3]
        q_max, y3_max, y3_min = float(q.max()), float(y3.max()), float(y3.min())
        v_max, k_max = map(float, np.maximum.reduce(mx[0:3:2], axis=(1, 2)).tolist())  # speed and curvature rows
        v_min, k_min = map(float, np.minimum.reduce(mn[0:3:2], axis=(1, 2)).tolist())
        if not all(map(math.isfinite, (q_max, y3_max, y3_min, v_max, v_min, k_max, k_min))):
            return False
        grow = 1.0 + 2.0**-20  # a few float32 roundings
        y1 = math.sqrt(max(q_max * grow - 1.0, 0.0) * grow)
        y2 = max(k_max, -k_min) * q_max * math.sqrt(q_max) * grow
        bound = self.vehicle.wheelbase_m * max(v_max, -v_min) * grow * (max(y3_max, -y3_min) + 3.0 * y1 * y2 * y2)
        return bound <= self._rate_safe

    def _motion(self) -> tuple[NDArray[np.floating[Any]], NDArray[np.floating[Any]]]:
        """Speed, tangential accel, curvature, lateral accel (and steering rate) at the samples; max/min over them.

        The formulas of :func:`controller.domain.bicycle.motion_along_path` (and
        :func:`controller.domain.bicycle.steer_rate_along_path`), in place. The steering rate is
        computed only when some sample may break its limit (:meth:`_rate_within_limit`); else its
        max and min are 0.
        """
        yp, ypp = self._yd[:2]
        q, r, t = self._q_buf, self._r_buf, self._t_buf
        v, at, kap, alat = self._mot[:4]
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
        mx, mn = self._mot_max, self._mot_min
        np.maximum.reduce(self._mot[:4], axis=1, out=mx[:4])
        np.minimum.reduce(self._mot[:4], axis=1, out=mn[:4])
        if not self._rate:
            return mx, mn  # (4, M, N)
        wb = self.vehicle.wheelbase_m
        if self._rate_within_limit(q, mx, mn):
            mx[4] = mn[4] = 0.0
        else:  # delta' = L x' (y^(3) q - 3 y' y''^2) / q^(5/2) / (1 + (L kappa)^2)
            rate, w = self._mot[4], self._w_buf
            np.multiply(yp, ypp, out=w)
            w *= ypp
            w *= 3.0
            M, N = self.grid.shape
            np.multiply(self._y_rmk[3].reshape(M, -1, N).transpose(1, 0, 2), q, out=rate)  # y^(3) as (k, m, n)
            rate -= w
            rate *= self._xd_xdd[0]
            np.multiply(q, q, out=w)
            w *= r
            rate /= w
            np.multiply(kap, wb, out=w)
            w *= w
            w += 1.0
            rate /= w
            rate *= wb
            np.maximum.reduce(rate, axis=0, out=mx[4])
            np.minimum.reduce(rate, axis=0, out=mn[4])
        return mx, mn  # (5, M, N)

    def _traffic(
        self,
        start: VehicleState,
        obstacles: Sequence[Neighbour],
        t_e: _F64,
        v_end: _F64,
        v1_of: tuple[float, float, float],
        alive: NDArray[np.bool_] | None,
    ) -> tuple[NDArray[np.bool_] | None, NDArray[np.floating[Any]] | None]:
        """Collision flags (M, N) and risk distances d_i (O, M, N, in the request's order) against the
        predicted obstacles, nearest the AV first, up to :data:`OBSTACLE_CHUNK` obstacles a pass (an
        obstacle's numbers do not depend on its pass).

        ``v_end`` (M, N): each candidate's end speed, ``v1_of`` its coefficients on (x_e/T, 1, T).
        ``alive`` (M, N), the candidates the kinematic checks pass (changed in place), or None: given,
        the stage stops after the first pass that leaves none of them free of a collision, and
        returns the flags so far (each of those candidates flagged, so the reasons are the whole
        stage's) and no distances.
        """
        if not obstacles:
            return None, None
        K, M, N = self._q_buf.shape
        sx, tg = self._sx, self.cfg.safety_time_gap_s
        neg_tv = self._neg_tv  # -t_gap v_AV~, once: after this the motion buffer is free for dx
        np.multiply(self._mot[0], -sx * tg, out=neg_tv[:K])
        neg_tv[K:] = -sx * tg * v_end
        # the AV's part of every obstacle's rows: x_e + v1 tau after T, with v1 = (x_e/T, 1, T) . v1_of
        base = self._lhs_base
        base[:K, :3] = sx * self._lhs[0]
        tau = self._sx_tau
        base[K:, 1], base[K:, 3] = v1_of[2] * tau, v1_of[1] * tau
        if self._free_end:
            base[K:, 4] = v1_of[0] * tau
        self._times_of.clear()
        count = len(obstacles)
        self._grow_dist(count)
        dist = self._dist[:count]
        if count <= OBSTACLE_CHUNK:  # one pass: nothing to order, skip or share
            one = self._traffic_pass(start, obstacles, self._affine_group(obstacles), False, t_e, dist)
            return one, None if alive is not None and not np.greater(alive, one, out=alive).any() else dist
        self._lane_dy.clear()
        self._lane_lat.clear()
        order = list(range(count))
        if alive is not None:  # the nearest are the likeliest to block every candidate
            x0 = start.x_m
            order.sort(key=lambda i: abs(obstacles[i].state.x_m - x0))
        affine = self._affine(obstacles)
        hit: NDArray[np.bool_] | None = None
        i = 0
        while i < count:  # passes of obstacles on the same prediction path
            j = i + 1
            while j < count and j - i < OBSTACLE_CHUNK and affine[order[j]] == affine[order[i]]:
                j += 1
            part = self._traffic_pass(start, [obstacles[k] for k in order[i:j]], affine[order[i]], True, t_e, dist[i:j])
            hit = part if hit is None else np.logical_or(hit, part, out=hit)
            if alive is not None:
                np.greater(alive, part, out=alive)  # alive and not hit
                if not alive.any():
                    return hit, None
            i = j
        if alive is not None:
            dist = dist[np.argsort(order)]  # back to the request's order: the risk sum's order (eq. 11)
        return hit, dist

    def _affine(self, obstacles: Sequence[Neighbour]) -> list[bool]:
        """Per obstacle: does the affine constant-velocity path predict it (else :func:`predict`)?

        ``idm_follower`` without the AV's motion is constant velocity unless a vehicle brakes harder
        than an emergency (controller.domain.prediction); an obstacle takes :func:`predict` when one
        in its group of :data:`OBSTACLE_CHUNK` in the request's order does (the grouping the stage's
        numbers were first fixed with; both paths predict the same motion up to rounding).
        """
        out: list[bool] = []
        for i in range(0, len(obstacles), OBSTACLE_CHUNK):
            group = obstacles[i : i + OBSTACLE_CHUNK]
            out += [self._affine_group(group)] * len(group)
        return out

    def _affine_group(self, group: Sequence[Neighbour]) -> bool:
        cfg = self.cfg
        if cfg.prediction == "idm_follower":
            return all(o.state.accel_mps2 >= -cfg.follower.emergency_decel_mps2 for o in group)
        return cfg.prediction == "constant_velocity"

    def _times(self, t_e: _F64, dtype: DTypeLike) -> NDArray[np.floating[Any]]:
        """The prediction times t_k = T s_k, then T + tau_p (M, N each), once per plan and dtype."""
        key = np.dtype(dtype).name
        times = self._times_of.get(key)
        if times is None:
            K = self._q_buf.shape[0]
            times = self._pred_t if key == "float64" else self._pred_t32
            np.multiply(self.grid.s[:, None, None], t_e, out=times[:K])
            np.add(t_e, self.grid.post_tau_s[:, None, None], out=times[K:])
            self._times_of[key] = times
        return times

    def _lane(self, y0: float, w2: float, par_s: NDArray[np.floating[Any]]) -> tuple[int, int]:
        """Slots of dy~^2 = (y~ - y~0)^2 and of the lateral overlap dy~^2 < w~^2 of an obstacle on a fixed
        y (:attr:`_lane_dy2`, :attr:`_lane_overlap`), computed once per plan for all obstacles on it.
        ``y0``, ``w2``: the obstacle's y~0 and w~^2 (the keys); ``par_s`` its row of the pass's parameters
        in the sample dtype (the values)."""
        key = y0
        slot = self._lane_dy.get(key)
        if slot is None:
            slot = self._lane_dy[key] = len(self._lane_dy)
            self._grow_lanes(slot + 1)
            dy2 = self._lane_dy2[slot]
            np.subtract(self._ys, par_s[2], out=dy2)
            np.multiply(dy2, dy2, out=dy2)
        key2 = (key, w2)
        lat = self._lane_lat.get(key2)
        if lat is None:
            lat = self._lane_lat[key2] = len(self._lane_lat)
            self._grow_lanes(lat + 1)
            np.less(self._lane_dy2[slot], par_s[5], out=self._lane_overlap[lat])
        return slot, lat

    def _traffic_pass(
        self,
        start: VehicleState,
        obstacles: Sequence[Neighbour],
        affine: bool,
        lanes: bool,  # more than one pass: dy~^2 and the overlap once per lane (a fleet's AV sees many on two)
        t_e: _F64,
        out: NDArray[np.floating[Any]],
    ) -> NDArray[np.bool_]:
        """:meth:`_traffic` for a few obstacles (``_neg_tv`` and ``_lhs_base`` set): their collision
        flags (M, N); their risk distances into ``out`` (n_obs, M, N)."""
        n_obs = len(obstacles)
        K, M, N = self._q_buf.shape
        kx, cfg, veh, dt = self._kx, self.cfg, self.vehicle, self._dt
        sx, sy, tg = self._sx, self._sy, cfg.safety_time_gap_s
        self._grow(n_obs)
        # per-obstacle scalars in plain Python (a handful of obstacles: cheaper than numpy calls).
        # Gap rule, front bumpers: violation if -(L_o + gap + tg v_AV) < dx < L_AV + gap + tg v_o;
        # with dxr = dx + (L_o + gap) (scaled): dxr > -tg v_AV and dxr < hi + (L_o + gap).
        front = veh.length_m + cfg.safety_gap_m
        rows, lateral = [], False
        for o in obstacles:
            ob = o.state
            rear_o = sx * (o.length_m + cfg.safety_gap_m)
            vy = ob.speed_mps * math.sin(ob.heading_rad)
            lateral = lateral or vy != 0.0
            rows.append(
                (
                    ob.speed_mps * math.cos(ob.heading_rad),
                    rear_o - sx * (ob.x_m - start.x_m),
                    sy * ob.y_m,
                    sy * vy,
                    sx * (front + tg * ob.speed_mps) + rear_o,
                    (sy * (0.5 * (veh.width_m + o.width_m) + cfg.lateral_margin_m)) ** 2,
                    rear_o,
                )
            )
        par = np.array(rows)  # (n_obs, 7): vx, rear~ - x~0, y~0, vy~, hi, w~^2, rear~
        par_s = par.astype(dt)[:, :, None, None, None]  # each column as (n_obs, 1, 1, 1) in the sample dtype
        lhs = self._obs_lhs[:n_obs]
        lhs[:] = self._lhs_base
        y_obs: NDArray[np.floating[Any]] | None = None
        if affine:  # affine in t: dxr = lhs . (x_e, T, T^2, 1) with the obstacle's motion in lhs
            vx = par[:, 0, None]
            lhs[:, :, 1] += vx * self._t_over_T
            lhs[:, :, 3] += par[:, 1, None] + vx * self._tau_col
            hi, x_obs = par_s[:, 4], None
            if not lateral:
                y_obs = par_s[:, 2]
        else:
            pred = predict(obstacles, self._times(t_e, np.float64), model=cfg.prediction)
            lhs[:, :, 3] += par[:, 6, None]
            x_obs, y_obs = sx * (pred.x_m - start.x_m), sy * pred.y_m
            hi = (sx * (front + tg * pred.speed_mps) + par[:, 6, None, None, None]).astype(dt)

        dxr, b1, b2 = self._dx[:n_obs], self._b1[:n_obs], self._b2[:n_obs]
        np.matmul(lhs, self._rhs_o.reshape(-1, M * N), out=dxr.reshape(n_obs, kx, M * N))
        if x_obs is not None:
            dxr -= x_obs.astype(dt)
        np.less(dxr, hi, out=b1)
        np.greater(dxr, self._neg_tv, out=b2)
        b1 &= b2
        dy_all: NDArray[np.floating[Any]] | None  # every obstacle's dy~^2 at once (n_obs or 1, kx, M, N)
        dy_each: Sequence[NDArray[np.floating[Any]]] | NDArray[np.floating[Any]]  # per obstacle (n_obs, kx, M, N)
        if lanes and affine and not lateral:  # on fixed lanes: dy~^2 and the overlap once per lane and plan
            slots = [self._lane(row[2], row[5], par_s[i]) for i, row in enumerate(rows)]
            dy_each = [self._lane_dy2[s] for s, _ in slots]
            if len(set(slots)) == 1:
                b1 &= self._lane_overlap[slots[0][1]]
                dy_all = dy_each[0][None]
            else:
                for i, (_, lat) in enumerate(slots):
                    b1[i] &= self._lane_overlap[lat]
                dy_all = None
        else:
            dy = dy_all = dy_each = self._dy[:n_obs]
            if y_obs is None:  # dy~ = y~ - y~0 - vy~ t
                np.multiply(par_s[:, 3], self._times(t_e, dt), out=dy)
                np.subtract(self._ys, dy, out=dy)
                dy -= par_s[:, 2]
            else:
                np.subtract(self._ys, y_obs.astype(dt, copy=False), out=dy)
            np.multiply(dy, dy, out=dy)  # dy~^2 from here on
            np.less(dy, par_s[:, 5], out=b2)
            b1 &= b2
        hit: NDArray[np.bool_] = np.logical_or.reduce(b1.reshape(n_obs * kx, M * N), axis=0).reshape(M, N)
        # risk distance over the K samples only (the post rows serve the gap test), in place
        dx = dxr[:, :K]
        dx -= par_s[:, 6]
        if self._use_x:
            np.multiply(dx, dx, out=dx)
            if self._use_y and dy_all is not None:
                dx += dy_all[:, :K]
            elif self._use_y:
                for i, d in enumerate(dy_each):
                    dx[i] += d[:K]
            np.minimum.reduce(dx, axis=1, out=out)
        elif self._use_y:
            for i, d in enumerate(dy_each):
                np.minimum.reduce(d[:K], axis=0, out=out[i])
        else:
            out[...] = 0.0  # p1 = p2 = 0: no distance information, d = 0
        return hit

    def _result(
        self,
        start: VehicleState,
        t_now_s: float,
        x_e: _F64,
        t_e: _F64,
        v_end: _F64,
        a_coef: _F64,
        b_coef: _F64,
        yx: _F64,
        i_xt: _F64,
        u_xt: _F64,
        u_risk: _F64,
        reason: NDArray[np.int8],
    ) -> Plan:
        cfg = self.cfg
        M, N = self.grid.shape
        u_total = (cfg.w_yx * yx[1, :, None] + cfg.w_xt * u_xt + cfg.w_risk * u_risk).ravel()
        feasible = reason == 0
        by_m = np.repeat(yx, N, axis=1)  # the y-x side depends on m only
        table = CandidateTable(
            m=self._m_idx,
            n=self._n_idx,
            x_end_m=by_m[0],
            t_end_s=t_e.ravel(),
            v_end_mps=v_end.ravel(),
            U_yx=by_m[1],
            U_xt=u_xt.ravel(),
            U_risk=u_risk.ravel(),
            U_total=u_total,
            feasible=feasible,
            reason=reason,
            shape=(M, N),
            x0_m=start.x_m,
            t0_s=t_now_s,
            yx_coeffs=a_coef,
            xt_coeffs=b_coef,
            I_yx_1=by_m[2],
            I_yx_2=by_m[3],
            I_yx_3=by_m[4],
            I_xt_1=i_xt[0].ravel(),
            I_xt_2=i_xt[1].ravel(),
            I_xt_3=i_xt[2].ravel(),
        )
        reasons = dict(zip(REASONS, np.bincount(reason, minlength=len(REASONS)).tolist()))
        if reasons["ok"] == 0:
            return Plan(ok=False, chosen=None, trajectory=None, candidates=table, reasons=reasons)
        chosen = int(np.where(feasible, u_total, np.inf).argmin())
        m, n = divmod(chosen, N)
        traj = QuinticTrajectory(
            x0_m=start.x_m,
            t0_s=t_now_s,
            a=a_coef[m],
            b=b_coef[chosen],
            x_end_m=float(x_e[m]),
            t_end_s=float(t_e[m, n]),
            v_end_mps=float(v_end[m, n]),
            wheelbase_m=self.vehicle.wheelbase_m,
        )
        return Plan(ok=True, chosen=chosen, trajectory=traj, candidates=table, reasons=reasons)
