"""Linear time-varying MPC lane change (paper Fig. 4 baseline, ref. [9547835]).

LTV-MPC (Falcone et al., "Predictive active steering control for autonomous
vehicle systems", IEEE TCST 15(3), 2007) over the whole lane change (horizon
N = T / dt) on the kinematic bicycle of eq. 1 with state z = (x, y, phi, v) and
input u = (delta, a). The RK4 discretisation z+ = F(z, u) of
:func:`~.common.bicycle_step_function` is linearised along a reference
(z_ref, u_ref) that is a rollout of F, so on the deviations dz, du

    dz_{k+1} = A_k dz_k + B_k du_k,   A_k = dF/dz, B_k = dF/du at (z_ref_k, u_ref_k),

and the QP (solved with OSQP, Stellato et al., Math. Prog. Comp. 2020)

    min  dt sum_k  q_y (y_k - y_end)^2 + q_heading phi_k^2 + q_speed (v_k - v_end)^2
                 + r_steer delta_k^2 + r_accel a_k^2
                 + r_steer_rate ((delta_k - delta_{k-1})/dt)^2 + r_jerk ((a_k - a_{k-1})/dt)^2
    s.t. linearised dynamics, |delta_k| <= delta_max, -a_dec <= a_k <= a_acc,
         v_min <= v_k <= v_max, z_N = (x_end, y_end, 0, v_end), u_{N-1} = 0

tracks the lateral target y_end. The first reference is straight driving at
constant acceleration (:func:`~.common.nominal_inputs`); the reference is then
re-linearised along the nonlinear rollout of the last solution until the
inputs stop changing, so the reported trajectory (that rollout) is dynamically
exact and meets the end conditions within the QP tolerance.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import osqp
import scipy.sparse as sp

from controller.baselines import common
from controller.baselines.common import LaneChangeSpec, Stopwatch, Trajectory, TrajectoryError
from controller.baselines.settings import MPCConfig


def _linearisation(step: ca.Function, n_steps: int) -> ca.Function:
    z, u = ca.SX.sym("z", 4), ca.SX.sym("u", 2)
    zn = step(z, u)
    lin = ca.Function("lin", [z, u], [ca.jacobian(zn, z), ca.jacobian(zn, u)])
    return lin.map(n_steps)  # evaluates all N steps in one call


def _difference(n: int) -> sp.csc_matrix:
    """(n, n) first difference, row k: w_k - w_{k-1} (row 0: w_0 alone)."""
    return sp.eye(n, format="csc") - sp.eye(n, k=-1, format="csc")


class _QP:
    """Index bookkeeping of the decision vector w = [z_1 .. z_N, u_0 .. u_{N-1}]."""

    def __init__(self, n_steps: int) -> None:
        self.n = n_steps
        self.nz, self.nw = 4 * n_steps, 6 * n_steps

    def state(self, i: int) -> sp.csc_matrix:
        """Selects state component i of z_1..z_N."""
        cols = 4 * np.arange(self.n) + i
        return sp.csc_matrix((np.ones(self.n), (np.arange(self.n), cols)), shape=(self.n, self.nw))

    def inp(self, i: int) -> sp.csc_matrix:
        """Selects input component i of u_0..u_{N-1}."""
        cols = self.nz + 2 * np.arange(self.n) + i
        return sp.csc_matrix((np.ones(self.n), (np.arange(self.n), cols)), shape=(self.n, self.nw))


def _cost(qp: _QP, spec: LaneChangeSpec, cfg: MPCConfig, dt: float) -> tuple[sp.csc_matrix, np.ndarray]:
    n, s = qp.n, spec.start
    d = _difference(n)
    first = np.zeros(n)
    first[0] = 1.0
    # (selection matrix, target, weight): each term is weight * dt * |M w - target|^2
    terms = [
        (qp.state(1), np.full(n, spec.y_end_m), cfg.q_y_1pm2),
        (qp.state(2), np.zeros(n), cfg.q_heading_1prad2),
        (qp.state(3), np.full(n, spec.v_end_mps), cfg.q_speed_s2pm2),
        (qp.inp(0), np.zeros(n), cfg.r_steer_1prad2),
        (qp.inp(1), np.zeros(n), cfg.r_accel_s4pm2),
        (d @ qp.inp(0) / dt, first * s.steer_rad / dt, cfg.r_steer_rate_s2prad2),
        (d @ qp.inp(1) / dt, first * s.accel_mps2 / dt, cfg.r_jerk_s6pm2),
    ]
    p = sp.csc_matrix((qp.nw, qp.nw))
    q = np.zeros(qp.nw)
    for m, target, weight in terms:
        if weight:
            p = p + 2.0 * weight * dt * (m.T @ m)
            q = q - 2.0 * weight * dt * (m.T @ target)
    return sp.triu(p, format="csc"), q


def _dynamics(qp: _QP, a_k: np.ndarray, b_k: np.ndarray) -> sp.csc_matrix:
    """Rows dz_{k+1} - A_k dz_k - B_k du_k = 0 on deviations from the reference (dz_0 = 0).

    The reference is a rollout of the nonlinear model, so the affine term
    F(z_ref_k, u_ref_k) - z_ref_{k+1} vanishes.
    """
    n, nz = qp.n, qp.nz
    k = np.arange(n)[:, None, None]
    i = np.arange(4)[None, :, None]
    j4, j2 = np.arange(4)[None, None, :], np.arange(2)[None, None, :]
    blocks = [  # (rows, cols, values) of each block family, broadcast over the steps k
        (4 * k + i, 4 * k + j4, np.broadcast_to(np.eye(4), (n, 4, 4))),  # dz_{k+1}
        (4 * k[1:] + i, 4 * (k[1:] - 1) + j4, -a_k[1:]),  # -A_k dz_k (dz_0 = 0)
        (4 * k + i, nz + 2 * k + j2, -b_k),  # -B_k du_k
    ]
    rows, cols, vals = (np.concatenate([np.broadcast_to(blk[c], blk[2].shape).ravel() for blk in blocks])
                        for c in range(3))  # fmt: skip
    return sp.csc_matrix((vals, (rows, cols)), shape=(nz, qp.nw))


def _bounds(qp: _QP, spec: LaneChangeSpec) -> tuple[np.ndarray, np.ndarray]:
    lim, n = spec.limits, qp.n
    lo, hi = np.full(qp.nw, -np.inf), np.full(qp.nw, np.inf)
    lo[3 : qp.nz : 4], hi[3 : qp.nz : 4] = lim.min_speed_mps, lim.max_speed_mps
    lo[qp.nz :: 2], hi[qp.nz :: 2] = -lim.max_steer_rad, lim.max_steer_rad
    lo[qp.nz + 1 :: 2], hi[qp.nz + 1 :: 2] = -lim.max_decel_mps2, lim.max_accel_mps2
    last = slice(4 * (n - 1), 4 * n)
    lo[last] = hi[last] = common.terminal_state_vector(spec)
    lo[-2:] = hi[-2:] = 0.0  # last input straight, constant speed: eq. 7's zero end accelerations
    return lo, hi


def _variable_scale(qp: _QP, cfg: MPCConfig) -> np.ndarray:
    """w = diag(scale) w_scaled: brings heading and steering to O(1) so ADMM converges."""
    return np.concatenate(
        [np.tile([1.0, 1.0, cfg.heading_scale_rad, 1.0], qp.n), np.tile([cfg.steer_scale_rad, 1.0], qp.n)]
    )


def mpc_trajectory(spec: LaneChangeSpec, *, config: MPCConfig | None = None, step_s: float = 0.05) -> Trajectory:
    """Solve the LTV-MPC lane change; inputs are held for ``step_s`` (dt = T/N exactly)."""
    cfg = config or MPCConfig()
    t = common.sample_times(spec.duration_s, step_s=step_s)
    n, dt = len(t) - 1, float(t[1] - t[0])
    with Stopwatch() as sw:
        step = common.bicycle_step_function(wheelbase_m=spec.wheelbase_m, step_s=dt)
        lin = _linearisation(step, n)
        roll = common.rollout_function(step, n)
        qp = _QP(n)
        p_upper, q_abs = _cost(qp, spec, cfg, dt)
        p_full = p_upper + sp.triu(p_upper, k=1).T
        lo, hi = _bounds(qp, spec)
        d = _variable_scale(qp, cfg)
        p_scaled = sp.triu(sp.diags(d) @ p_full @ sp.diags(d), format="csc")
        z0 = common.start_state_vector(spec)
        u_ref = common.nominal_inputs(spec, n)
        dual = None
        for iteration in range(1, cfg.max_iterations + 1):
            z_ref = roll(z0, u_ref)
            w_ref = np.concatenate([z_ref[1:].ravel(), u_ref.ravel()])
            a_cat, b_cat = (np.asarray(v) for v in lin(z_ref[:-1].T, u_ref.T))
            a_k = a_cat.reshape(4, n, 4).transpose(1, 0, 2)  # casadi map concatenates horizontally
            b_k = b_cat.reshape(4, n, 2).transpose(1, 0, 2)
            a_eq = _dynamics(qp, a_k, b_k)
            solver = osqp.OSQP()
            solver.setup(
                p_scaled, d * (q_abs + p_full @ w_ref), sp.vstack([a_eq, sp.eye(qp.nw)], format="csc") @ sp.diags(d),
                np.concatenate([np.zeros(qp.nz), lo - w_ref]), np.concatenate([np.zeros(qp.nz), hi - w_ref]),
                verbose=False, eps_abs=cfg.eps_abs, eps_rel=cfg.eps_rel, polishing=True,
                max_iter=cfg.max_admm_iterations,
            )  # fmt: skip
            if dual is not None:  # the active set barely moves between linearisations
                solver.warm_start(x=np.zeros(qp.nw), y=dual)
            res = solver.solve(raise_error=False)  # status checked below
            if res.info.status_val != osqp.SolverStatus.OSQP_SOLVED:
                raise TrajectoryError(f"mpc: OSQP returned '{res.info.status}' at iteration {iteration}")
            dual = res.y
            du = (d * res.x)[qp.nz :].reshape(n, 2)
            u_ref = u_ref + du
            if float(np.abs(du).max()) < cfg.input_tol:
                break
        else:
            raise TrajectoryError(f"mpc: linearisation did not converge in {cfg.max_iterations} iterations")
        states = roll(z0, u_ref)
    return common.trajectory_from_states(
        "mpc", t, states, u_ref, solve_time_s=sw.elapsed_s, status=f"solved in {iteration} QPs"
    )
