"""Per-candidate reference loop over eqs 5-11: the readable specification of the planner.

Written for clarity, not speed, in the stages of PythonRobotics' Frenet planner:

1. **sample** (eqs 5-6): the (x_e, T) pairs the x-t quintic can drive from the start
   state. For every dense duration T_j of ``ClusterGrid.band_t_s`` the x-t speed and
   acceleration at each sample time are affine in x_e, so the end distances that keep
   both within the vehicle limits form an interval [lo_j, hi_j] (within d_min..d_max,
   and no longer than the ramp end allows).
   The M end distances are the bin centres of the union of these intervals; each one's
   N durations run from the first to the last T_j whose interval holds it (the edge
   crossings linearly interpolated between the T_j).
2. **build curves** (eq. 7): one y-x quintic per x_e(m), one x-t quintic per (m, n).
3. **score** (eqs 8-11): U_yx with the arc length as its "length" term (Gauss-Legendre
   quadrature), U_xt, U_risk against every predicted obstacle.
4. **check**: the end limit, the vehicle limits at every sample, the collision rule.
5. **argmin**: the feasible candidate of lowest U_total.

numpy is used only over one candidate's samples, with the generic
:mod:`controller.planning.quintic` solve, evaluation and integrals in un-normalised
coefficients, :func:`controller.domain.bicycle.motion_along_path`,
:meth:`controller.domain.bicycle.Limits.violation`, the obstacles predicted per
candidate and the gap rule :func:`controller.planning.plan.gap_conflict` per obstacle.
It shares with :class:`controller.planning.arrow_cluster.ArrowClusterPlanner` only the
configuration tables (:class:`~controller.planning.plan.ClusterGrid`), the risk term and
the result types, so agreement between the two checks the vectorisation.
"""

from __future__ import annotations

import math

import numpy as np

from controller.config import PlannerConfig, VehicleConfig
from controller.domain.bicycle import Limits, motion_along_path, steer_rate_along_path, xt_start, yx_start
from controller.domain.prediction import predict
from controller.planning import plan as rules  # the rules the oracle shares with the planner, by name
from controller.planning import quintic
from controller.planning.plan import REASONS, CandidateTable, ClusterGrid, Plan, PlanRequest, QuinticTrajectory


def end_speed(planner: PlannerConfig, *, x_e: float, T: float, v0: float, a0: float, v_end: float) -> float:
    """The x-t end speed x'(T) of a candidate: eq. 7's comfortable speed, or (``xt_end_speed = "free"``)
    the speed at which the minimum-jerk profile from (v0, a0) covers x_e in T (x'(T) = 2 x_e/T - v0 - a0 T/6:
    the quartic, whose fifth coefficient is then zero)."""
    return 2.0 * x_e / T - v0 - a0 * T / 6.0 if planner.xt_end_speed == "free" else v_end


def end_distance_limit(
    grid: ClusterGrid, *, y_start: tuple[float, float, float], y_target_m: float, room_m: float, clear_y_m: float | None
) -> float:
    """The longest end distance the ramp end allows (inf: none binds).

    Without ``clear_y_m`` the manoeuvre must end within ``room_m``. With it, the y-x curve of end
    distance x must have crossed ``clear_y_m`` at ``room_m``: its margin there is
    ``toward * (y(min(room, x)) - clear_y)``, evaluated on the dense ``grid.limit_x_m`` and
    crossed linearly (:func:`controller.planning.plan.crossing_bound`).
    """
    if not math.isfinite(room_m):
        return math.inf
    if clear_y_m is None:
        return room_m
    y_s, yp_s, ypp_s = y_start
    toward = 1.0 if y_target_m >= y_s else -1.0
    margin = []
    for x in grid.limit_x_m:
        a = quintic.solve(p0=y_s, v0=yp_s, a0=ypp_s, p1=y_target_m, v1=0.0, a1=0.0, T=float(x))
        margin.append(toward * (float(quintic.evaluate(a, min(max(room_m, 0.0), float(x)))) - clear_y_m))
    return rules.crossing_bound(grid.limit_x_m, np.array(margin))


def end_distance_interval(
    planner: PlannerConfig,
    vehicle: VehicleConfig,
    grid: ClusterGrid,
    *,
    T: float,
    v0: float,
    a0: float,
    v_end: float,
    x_e_max: float,
) -> tuple[float, float]:
    """The x_e for which the x-t quintic of duration T keeps speed and acceleration within the limits.

    x^(r)(t) = f + x_e h at every sample (r = 1, 2; the end speed is affine in x_e too): solve
    once with x_e = 0 and once with x_e = 1. Where x^(r) does not depend on x_e (t = 0, x'' at
    t = T and T/2, x' at t = T unless the end speed is free) the sample sets no bound.
    """
    lo, hi = planner.d_min_m, min(planner.d_max_m, x_e_max)
    ends = [end_speed(planner, x_e=x, T=T, v0=v0, a0=a0, v_end=v_end) for x in (0.0, 1.0)]
    at_zero = quintic.solve(p0=0.0, v0=v0, a0=a0, p1=0.0, v1=ends[0], a1=0.0, T=T)
    at_one = quintic.solve(p0=0.0, v0=v0, a0=a0, p1=1.0, v1=ends[1], a1=0.0, T=T)
    limits = {1: (vehicle.min_speed_mps, vehicle.max_speed_mps), 2: (-vehicle.max_decel_mps2, vehicle.max_accel_mps2)}
    for s in grid.s:
        for order, (low, high) in limits.items():
            f = float(quintic.evaluate(at_zero, s * T, order))
            h = float(quintic.evaluate(at_one, s * T, order)) - f
            if abs(h) < 1e-9:
                continue
            a, b = (low - f) / h, (high - f) / h
            lo, hi = max(lo, min(a, b)), min(hi, max(a, b))
    return lo, hi


def sample(
    planner: PlannerConfig,
    vehicle: VehicleConfig,
    grid: ClusterGrid,
    *,
    v0: float,
    a0: float,
    v_end: float,
    x_e_max: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Stage 1: end distances x_e (M,) and durations T (M, N) that fit the kinematics (and end
    distances up to ``x_e_max``, what the ramp end allows)."""
    M, N = grid.shape
    t_j = [float(T) for T in grid.band_t_s]
    J = len(t_j)
    bands = [
        end_distance_interval(planner, vehicle, grid, T=T, v0=v0, a0=a0, v_end=v_end, x_e_max=x_e_max) for T in t_j
    ]
    drivable = [lo <= hi for lo, hi in bands]
    if not any(drivable):
        return rules.paper_grid(planner)
    # far[j]: the farthest end distance of any drivable duration <= T_j;
    # near[j]: the nearest end distance of any drivable duration >= T_j
    far, near = [-np.inf] * J, [np.inf] * J
    for j in range(J):
        far[j] = max(far[j - 1] if j else -np.inf, bands[j][1] if drivable[j] else -np.inf)
    for j in reversed(range(J)):
        near[j] = min(near[j + 1] if j < J - 1 else np.inf, bands[j][0] if drivable[j] else np.inf)
    x_end = rules.spread(near[0], far[-1], M)
    t_end = np.empty((M, N))
    for m, x_e in enumerate(x_end):
        # the shortest duration that reaches x_e (far crosses it) ...
        j = next(j for j in range(J) if far[j] >= x_e)
        t_a = t_j[j] if j == 0 or far[j - 1] == -np.inf else _between(t_j[j - 1], t_j[j], far[j - 1], far[j], x_e)
        # ... and the longest that can still stop short of it (near crosses it)
        j = next(j for j in reversed(range(J)) if near[j] <= x_e)
        t_b = t_j[j] if j == J - 1 else _between(t_j[j], t_j[j + 1], near[j], near[j + 1], x_e)
        t_end[m] = rules.spread(t_a, t_b, N)
    return x_end, t_end


def _between(t0: float, t1: float, f0: float, f1: float, f: float) -> float:
    """The t at which the line through (t0, f0) and (t1, f1) takes the value f (t0 when f0 = f1)."""
    return t0 if f1 == f0 else t0 + (t1 - t0) * (f - f0) / (f1 - f0)


def candidate_motion(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """(x - x_s, y, speed, tangential acceleration, curvature) of the candidate y(x) = ``a``,
    x(t) = ``b`` at the times ``t``."""
    xr = quintic.evaluate(b, t)
    v, acc, kappa = motion_along_path(
        x_dot_mps=quintic.evaluate(b, t, 1),
        x_ddot_mps2=quintic.evaluate(b, t, 2),
        slope=quintic.evaluate(a, xr, 1),
        slope_dx_per_m=quintic.evaluate(a, xr, 2),
    )
    return xr, quintic.evaluate(a, xr), v, acc, kappa


def candidate_steer_rate(a: np.ndarray, b: np.ndarray, t: np.ndarray, *, wheelbase_m: float) -> np.ndarray:
    """The steering rate (rad/s, eq. 1) the candidate y(x) = ``a``, x(t) = ``b`` needs at ``t``."""
    xr = quintic.evaluate(b, t)
    return steer_rate_along_path(
        x_dot_mps=quintic.evaluate(b, t, 1),
        slope=quintic.evaluate(a, xr, 1),
        slope_dx_per_m=quintic.evaluate(a, xr, 2),
        slope_dx2_per_m2=quintic.evaluate(a, xr, 3),
        wheelbase_m=wheelbase_m,
    )


def arc_length(a: np.ndarray, x_e: float, grid: ClusterGrid) -> float:
    """int_0^x_e sqrt(1 + y'(x)^2) dx by Gauss-Legendre quadrature on x = x_e u."""
    slope = quintic.evaluate(a, x_e * grid.arc_u, 1)
    return float(x_e * np.sum(grid.arc_w * np.sqrt(1.0 + slope**2)))


def plan_reference(
    planner: PlannerConfig,
    vehicle: VehicleConfig,
    request: PlanRequest,
    *,
    samples: tuple[np.ndarray, np.ndarray] | None = None,
    max_steer_rate_radps: float = math.inf,
) -> Plan:
    """Same contract as :meth:`controller.planning.arrow_cluster.ArrowClusterPlanner.plan`.

    ``samples``: stage 1's (x_e (M,), T (M, N)) given rather than computed, so that the later
    stages can be compared on the very candidates another planner sampled (the risk term of
    a candidate passing an obstacle is ill-conditioned: a 1e-12 s difference in T moves it by
    1e-9 relative)."""
    start, y_target_m, x_limit_m, clear_y_m = request.start, request.y_target_m, request.x_limit_m, request.clear_y_m
    obstacles, desired_speed_mps, t_now_s, v_end_mps = (
        request.obstacles,
        request.desired_speed_mps,
        request.t_now_s,
        request.v_end_mps,
    )
    grid = ClusterGrid.from_config(planner)
    limits = Limits.from_config(vehicle, max_steer_rate_radps=max_steer_rate_radps)
    L, vd = vehicle.wheelbase_m, desired_speed_mps
    vc = planner.v_comfort_mps if v_end_mps is None else v_end_mps
    y_s, yp_s, ypp_s = yx_start(start, wheelbase_m=L)
    _, v0, a0 = xt_start(start, wheelbase_m=L)
    w_yx = (planner.w_yx_1, planner.w_yx_2, planner.w_yx_3)
    w_xt = (planner.w_xt_1, planner.w_xt_2, planner.w_xt_3)

    x_e_max = end_distance_limit(  # 1. sample
        grid, y_start=(y_s, yp_s, ypp_s), y_target_m=y_target_m, room_m=x_limit_m - start.x_m, clear_y_m=clear_y_m
    )
    if samples is None:
        x_end, t_end = sample(planner, vehicle, grid, v0=v0, a0=a0, v_end=vc, x_e_max=x_e_max)
    else:
        x_end, t_end = samples
    M, N = grid.shape
    cols: dict[str, list] = {c: [] for c in CandidateTable.COLUMNS}
    a_all, b_all = [], []
    for m, x_e in enumerate(x_end):
        x_e = float(x_e)
        a = quintic.solve(p0=y_s, v0=yp_s, a0=ypp_s, p1=y_target_m, v1=0.0, a1=0.0, T=x_e)  # 2. build y-x
        a_all.append(a)
        i_yx = (  # 3. score y-x (eq. 9)
            arc_length(a, x_e, grid),
            float(quintic.integral_sq_derivative(a, x_e, 2)),
            float(quintic.integral_sq_derivative(a, x_e, 3)),
        )
        u_yx = sum(w * i for w, i in zip(w_yx, i_yx))
        for n in range(N):
            T = float(t_end[m, n])
            v1 = end_speed(planner, x_e=x_e, T=T, v0=v0, a0=a0, v_end=vc)
            b = quintic.solve(p0=0.0, v0=v0, a0=a0, p1=x_e, v1=v1, a1=0.0, T=T)  # 2. build x-t
            b_all.append(b)
            i_xt = (  # 3. score x-t (eq. 10)
                float(quintic.integral_sq_derivative(b, T, 1)) - 2 * vd * x_e + vd * vd * T,
                float(quintic.integral_sq_derivative(b, T, 2)),
                float(quintic.integral_sq_derivative(b, T, 3)),
            )
            u_xt = sum(w * i for w, i in zip(w_xt, i_xt))
            t = T * grid.s
            xr, y, v, acc, kappa = candidate_motion(a, b, t)
            rate = candidate_steer_rate(a, b, t, wheelbase_m=L)
            u_risk, hit = 0.0, False  # 3. score risk (eq. 11) and 4. the collision rule
            if obstacles:
                pred = predict(obstacles, t, model=planner.prediction)
                post = predict(obstacles, T + grid.post_tau_s, model=planner.prediction)
                x_post = start.x_m + x_e + v1 * grid.post_tau_s
                for i in range(len(obstacles)):
                    dx = start.x_m + xr - pred.x_m[i]
                    dy = y - pred.y_m[i]
                    u_risk += float(rules.risk_term(np.min(planner.p1 * dy**2 + planner.p2 * dx**2)))
                    common = dict(
                        length_obs_m=pred.length_m[i], width_obs_m=pred.width_m[i], vehicle=vehicle, cfg=planner
                    )
                    # the candidate's samples, then post_horizon_s at its end speed on the target lane
                    hit = hit or bool(
                        rules.gap_conflict(dx_m=dx, dy_m=dy, v_av_mps=v, v_obs_mps=pred.speed_mps[i], **common).any()
                    )
                    hit = hit or bool(
                        rules.gap_conflict(
                            dx_m=x_post - post.x_m[i],
                            dy_m=y_target_m - post.y_m[i],
                            v_av_mps=v1,
                            v_obs_mps=post.speed_mps[i],
                            **common,
                        ).any()
                    )
            room = x_limit_m - start.x_m  # 4. check
            late = x_e > room
            if late and clear_y_m is not None:  # only the crossing of clear_y_m must happen by x_limit
                crossed = float(quintic.evaluate(a, max(room, 0.0))) - clear_y_m
                late = crossed * (1.0 if y_target_m >= y_s else -1.0) < 0.0
            if late:
                reason = "x_limit"
            else:
                violated = limits.violation(speed_mps=v, accel_mps2=acc, curvature_per_m=kappa, steer_rate_radps=rate)
                reason = violated or ("collision" if hit else "ok")
            u_total = planner.w_yx * u_yx + planner.w_xt * u_xt + planner.w_risk * u_risk
            row = dict(m=m, n=n, x_end_m=x_e, t_end_s=T, v_end_mps=v1)
            row |= dict(U_yx=u_yx, U_xt=u_xt, U_risk=u_risk, U_total=u_total)
            row |= dict(feasible=reason == "ok", reason=REASONS.index(reason))
            row |= {f"I_yx_{r + 1}": i_yx[r] for r in range(3)} | {f"I_xt_{r + 1}": i_xt[r] for r in range(3)}
            for key, val in row.items():
                cols[key].append(val)
    arr = {k: np.asarray(v) for k, v in cols.items()}
    table = CandidateTable(
        **{k: arr[k] for k in CandidateTable.COLUMNS if k not in ("feasible", "reason")},
        feasible=arr["feasible"].astype(bool),
        reason=arr["reason"].astype(np.int8),
        shape=(M, N),
        x0_m=start.x_m,
        t0_s=t_now_s,
        yx_coeffs=np.asarray(a_all),
        xt_coeffs=np.asarray(b_all),
    )
    reasons = {r: int(np.sum(table.reason == i)) for i, r in enumerate(REASONS)}
    if not table.feasible.any():
        return Plan(ok=False, chosen=None, trajectory=None, candidates=table, reasons=reasons)
    chosen = int(np.argmin(np.where(table.feasible, table.U_total, np.inf)))  # 5. argmin
    m, n = divmod(chosen, N)
    traj = QuinticTrajectory(
        x0_m=start.x_m,
        t0_s=t_now_s,
        a=table.yx_coeffs[m],
        b=table.xt_coeffs[chosen],
        x_end_m=float(x_end[m]),
        t_end_s=float(t_end[m, n]),
        v_end_mps=float(table.v_end_mps[chosen]),
        wheelbase_m=L,
    )
    return Plan(ok=True, chosen=chosen, trajectory=traj, candidates=table, reasons=reasons)
