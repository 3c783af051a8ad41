"""Nonlinear MPC lane change (paper Fig. 4 baseline, ref. [ismael2024nonlinear]).

Direct multiple-shooting NLP over the whole lane change (Bock & Plitt, "A multiple
shooting algorithm for direct solution of optimal control problems", IFAC 1984) on the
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

import dataclasses

import casadi as ca
import numpy as np

from controller.baselines import common
from controller.baselines.common import LaneChangeSpec, Stopwatch, Trajectory, TrajectoryError
from controller.baselines.settings import NMPCConfig


class NMPCProblem:
    """The NLP for one horizon (``n_steps`` x ``step_s``) and wheelbase, built once.

    Everything that varies between lane changes enters at solve time: start and
    end states and the limits as bounds, the start steering and acceleration as
    the NLP parameters (they appear in the rate terms), so a receding-horizon
    use re-solves without rebuilding.
    """

    def __init__(self, *, wheelbase_m: float, n_steps: int, step_s: float, config: NMPCConfig | None = None) -> None:
        cfg = config or NMPCConfig()
        self.wheelbase_m, self.n_steps, self.step_s = wheelbase_m, n_steps, step_s
        self._step = common.bicycle_step_function(wheelbase_m=wheelbase_m, step_s=step_s)
        self._roll = common.rollout_function(self._step, n_steps)  # initial guesses
        n, dt = n_steps, step_s
        z = ca.SX.sym("z", 4, n + 1)
        u = ca.SX.sym("u", 2, n)
        prev = ca.SX.sym("prev", 2)  # steering and acceleration before the first step
        steer_rate = (u[0, :] - ca.horzcat(prev[0], u[0, :-1])) / dt
        jerk = (u[1, :] - ca.horzcat(prev[1], u[1, :-1])) / dt
        lat_accel = z[3, :-1] ** 2 * ca.tan(u[0, :]) / wheelbase_m
        cost = dt * ca.sum2(
            cfg.w_steer_rate_s2prad2 * steer_rate**2
            + cfg.w_jerk_s6pm2 * jerk**2
            + cfg.w_accel_s4pm2 * u[1, :] ** 2
            + cfg.w_lat_accel_s4pm2 * lat_accel**2
        )
        shooting = self._step.map(n)(z[:, :-1], u) - z[:, 1:]
        nlp = {"x": ca.vertcat(ca.vec(z), ca.vec(u)), "p": prev, "f": cost,
               "g": ca.vertcat(ca.vec(shooting), steer_rate.T)}  # fmt: skip
        opts: dict[str, bool | int | float | str] = {
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",  # no banner
            "print_time": False,
            "ipopt.tol": cfg.tol,
            "ipopt.constr_viol_tol": cfg.tol,
            "ipopt.max_iter": cfg.max_iterations,
        }
        self._solver = ca.nlpsol("nmpc", "ipopt", nlp, opts)

    def _bounds(self, spec: LaneChangeSpec) -> dict[str, np.ndarray]:
        lim, n = spec.limits, self.n_steps
        z_lo = np.tile([-np.inf, -np.inf, -np.inf, lim.min_speed_mps], (n + 1, 1))
        z_hi = np.tile([np.inf, np.inf, np.inf, lim.max_speed_mps], (n + 1, 1))
        z_lo[0] = z_hi[0] = common.start_state_vector(spec)
        z_lo[-1] = z_hi[-1] = common.terminal_state_vector(spec)
        u_lo = np.tile([-lim.max_steer_rad, -lim.max_decel_mps2], (n, 1))
        u_hi = np.tile([lim.max_steer_rad, lim.max_accel_mps2], (n, 1))
        u_lo[-1] = u_hi[-1] = 0.0  # end straight at constant speed (eq. 7's zero end accelerations)
        rate = lim.max_steer_rate_radps
        # casadi's vec() is column-major: z[:, k] contiguous, i.e. our row-major (k, i) ravel.
        return {
            "lbx": np.concatenate([z_lo.ravel(), u_lo.ravel()]),
            "ubx": np.concatenate([z_hi.ravel(), u_hi.ravel()]),
            "lbg": np.concatenate([np.zeros(4 * n), np.full(n, -rate)]),
            "ubg": np.concatenate([np.zeros(4 * n), np.full(n, rate)]),
        }

    def solve(self, spec: LaneChangeSpec) -> Trajectory:
        """Solve for ``spec`` (its duration must be ``n_steps * step_s``); time = this call."""
        n = self.n_steps
        if abs(spec.duration_s - n * self.step_s) > 1e-9 * spec.duration_s or spec.wheelbase_m != self.wheelbase_m:
            raise ValueError("nmpc: spec does not match the problem's horizon or wheelbase")
        with Stopwatch() as sw:
            guess_u = common.nominal_inputs(spec, n)
            guess_z = self._roll(common.start_state_vector(spec), guess_u)
            res = self._solver(
                x0=np.concatenate([guess_z.ravel(), guess_u.ravel()]),
                p=[spec.start.steer_rad, spec.start.accel_mps2],
                **self._bounds(spec),
            )
            stats = self._solver.stats()
        if not stats["success"]:
            raise TrajectoryError(f"nmpc: IPOPT returned '{stats['return_status']}'")
        w = np.asarray(res["x"]).ravel()
        states = w[: 4 * (n + 1)].reshape(n + 1, 4)
        inputs = w[4 * (n + 1) :].reshape(n, 2)
        t = np.linspace(0.0, spec.duration_s, n + 1)
        return common.trajectory_from_states(
            "nmpc", t, states, inputs, solve_time_s=sw.elapsed_s,
            status=f"{stats['return_status']} in {stats['iter_count']} iterations",
        )  # fmt: skip


def nmpc_trajectory(spec: LaneChangeSpec, *, config: NMPCConfig | None = None, step_s: float = 0.05) -> Trajectory:
    """Build and solve the NMPC lane change (inputs held for dt = T/N ~ ``step_s``).

    ``solve_time_s`` covers both: building the NLP and IPOPT's solve.
    """
    n = len(common.sample_times(spec.duration_s, step_s=step_s)) - 1
    with Stopwatch() as sw:
        traj = NMPCProblem(wheelbase_m=spec.wheelbase_m, n_steps=n, step_s=spec.duration_s / n, config=config).solve(
            spec
        )
    return dataclasses.replace(traj, solve_time_s=sw.elapsed_s)
