"""Nonlinear MPC lane change (paper Fig. 4 baseline, ref. [ismael2024nonlinear]).

Multiple-shooting NLP over the whole lane change (Diehl et al., "Fast direct
multiple shooting algorithms for optimal robot control", 2006) on the
nonlinear kinematic bicycle of eq. 1 (RK4, :func:`~.common.bicycle_step_function`),
built with casadi and solved with IPOPT (Waechter & Biegler, Math. Prog. 2006):

    min  dt sum_k  w_steer_rate ((delta_k - delta_{k-1})/dt)^2 + w_jerk ((a_k - a_{k-1})/dt)^2
                 + w_accel a_k^2 + w_lat_accel (v_k^2 tan(delta_k) / L)^2
    s.t. z_0 = start, z_{k+1} = F(z_k, u_k),
         |delta_k| <= delta_max, |delta_k - delta_{k-1}| <= rate_max dt, -a_dec <= a_k <= a_acc,
         v_min <= v_k <= v_max,
         z_N = (x_end, y_end, 0, v_end), u_{N-1} = 0     (terminal conditions, IPOPT tolerance)

with delta_{-1}, a_{-1} the start state's steering and acceleration. Unlike the
LTV-MPC (which tracks y_end), the objective is comfort only: the terminal
constraints alone define the manoeuvre.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .common import (
    LaneChangeSpec,
    Stopwatch,
    Trajectory,
    TrajectoryError,
    bicycle_step_function,
    nominal_inputs,
    rollout,
    sample_times,
    start_state_vector,
    terminal_state_vector,
    trajectory_from_states,
)


@dataclass(frozen=True)
class NMPCConfig:
    w_steer_rate_s2prad2: float = 3.0e4
    w_jerk_s6pm2: float = 1.0
    w_accel_s4pm2: float = 1.0
    w_lat_accel_s4pm2: float = 1.0
    tol: float = 1e-9  # IPOPT convergence and constraint-violation tolerance
    max_iterations: int = 500


def _solver(spec: LaneChangeSpec, cfg: NMPCConfig, *, n_steps: int, dt: float) -> tuple[ca.Function, int]:
    step = bicycle_step_function(wheelbase_m=spec.wheelbase_m, step_s=dt)
    z = ca.SX.sym("z", 4, n_steps + 1)
    u = ca.SX.sym("u", 2, n_steps)
    s = spec.start
    steer_prev = ca.horzcat(s.steer_rad, u[0, :-1])
    accel_prev = ca.horzcat(s.accel_mps2, u[1, :-1])
    steer_rate = (u[0, :] - steer_prev) / dt
    lat_accel = z[3, :-1] ** 2 * ca.tan(u[0, :]) / spec.wheelbase_m
    cost = dt * ca.sum2(
        cfg.w_steer_rate_s2prad2 * steer_rate**2
        + cfg.w_jerk_s6pm2 * ((u[1, :] - accel_prev) / dt) ** 2
        + cfg.w_accel_s4pm2 * u[1, :] ** 2
        + cfg.w_lat_accel_s4pm2 * lat_accel**2
    )
    shooting = step.map(n_steps)(z[:, :-1], u) - z[:, 1:]
    g = ca.vertcat(ca.vec(shooting), steer_rate.T)
    nlp = {"x": ca.vertcat(ca.vec(z), ca.vec(u)), "f": cost, "g": g}
    opts = {
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",  # no banner
        "print_time": False,
        "ipopt.tol": cfg.tol,
        "ipopt.constr_viol_tol": cfg.tol,
        "ipopt.max_iter": cfg.max_iterations,
    }
    return ca.nlpsol("nmpc", "ipopt", nlp, opts), 4 * n_steps


def _variable_bounds(spec: LaneChangeSpec, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    lim = spec.limits
    z_lo = np.tile([-np.inf, -np.inf, -np.inf, lim.min_speed_mps], (n_steps + 1, 1))
    z_hi = np.tile([np.inf, np.inf, np.inf, lim.max_speed_mps], (n_steps + 1, 1))
    z_lo[0] = z_hi[0] = start_state_vector(spec)
    z_lo[-1] = z_hi[-1] = terminal_state_vector(spec)
    u_lo = np.tile([-lim.max_steer_rad, -lim.max_decel_mps2], (n_steps, 1))
    u_hi = np.tile([lim.max_steer_rad, lim.max_accel_mps2], (n_steps, 1))
    u_lo[-1] = u_hi[-1] = 0.0  # end straight at constant speed (eq. 7's zero end accelerations)
    # casadi's vec() is column-major: z[:, k] contiguous, i.e. our row-major (k, i) ravel.
    return np.concatenate([z_lo.ravel(), u_lo.ravel()]), np.concatenate([z_hi.ravel(), u_hi.ravel()])


def nmpc_trajectory(spec: LaneChangeSpec, *, config: NMPCConfig | None = None, step_s: float = 0.05) -> Trajectory:
    """Solve the NMPC lane change; inputs are held for ``step_s`` (dt = T/N exactly)."""
    cfg = config or NMPCConfig()
    t = sample_times(spec.duration_s, step_s=step_s)
    n, dt = len(t) - 1, float(t[1] - t[0])
    rate = spec.limits.max_steer_rate_radps
    with Stopwatch() as sw:
        solver, n_shooting = _solver(spec, cfg, n_steps=n, dt=dt)
        lbx, ubx = _variable_bounds(spec, n)
        guess_u = nominal_inputs(spec, n)
        guess_z = rollout(bicycle_step_function(wheelbase_m=spec.wheelbase_m, step_s=dt), start_state_vector(spec), guess_u)
        res = solver(
            x0=np.concatenate([guess_z.ravel(), guess_u.ravel()]),
            lbx=lbx,
            ubx=ubx,
            lbg=np.concatenate([np.zeros(n_shooting), np.full(n, -rate)]),
            ubg=np.concatenate([np.zeros(n_shooting), np.full(n, rate)]),
        )
        stats = solver.stats()
    if not stats["success"]:
        raise TrajectoryError(f"nmpc: IPOPT returned '{stats['return_status']}'")
    w = np.asarray(res["x"]).ravel()
    states = w[: 4 * (n + 1)].reshape(n + 1, 4)
    inputs = w[4 * (n + 1) :].reshape(n, 2)
    return trajectory_from_states(
        "nmpc", t, states, inputs, solve_time_s=sw.elapsed_s,
        status=f"{stats['return_status']} in {stats['iter_count']} iterations",
    )  # fmt: skip
