"""Solver settings of the trajectory baselines (typed, frozen, units in names).

Kept apart from the solvers so that :mod:`.compare` (imported by ``rampctl`` for
every command) can name them without loading scipy, OSQP or casadi. The
formulations are in each method's module and in docs/baselines.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class BezierConfig:
    # 5: position, velocity and acceleration at each end (C2 where it joins straight driving,
    # the quintic's boundary conditions); 3: without acceleration, so curvature jumps at both ends
    degree: int = 5

    def __post_init__(self) -> None:
        if self.degree not in (3, 5):
            raise ValueError(f"Bezier degree must be 3 or 5, got {self.degree}")


@dataclass(frozen=True)
class BSplineConfig:
    degree: int = 3
    num_control_points: int = 6  # 6 = the boundary conditions alone fix the curve

    def __post_init__(self) -> None:
        if self.degree < 3:
            raise ValueError(f"B-spline degree must be >= 3 (acceleration conditions), got {self.degree}")
        if self.num_control_points < max(6, self.degree + 1):
            raise ValueError(f"B-spline needs >= max(6, degree+1) control points, got {self.num_control_points}")


@dataclass(frozen=True)
class MPCConfig:
    """Weights of the LTV-MPC cost (each term integrated over time) and QP settings."""

    q_y_1pm2: float = 1.0  # lateral tracking of y_end, per m^2 of error
    q_heading_1prad2: float = 0.0
    q_speed_s2pm2: float = 0.1  # tracking of v_end
    r_steer_1prad2: float = 0.0
    r_accel_s4pm2: float = 0.1
    r_steer_rate_s2prad2: float = 3.0e4  # the smoothing term; ~ (v^2/L)^2 makes it a lateral-jerk weight of ~1
    r_jerk_s6pm2: float = 1.0
    max_iterations: int = 15  # re-linearisations
    input_tol: float = 1e-7  # converged when no input moves more than this between iterations
    eps_abs: float = 1e-4  # OSQP's ADMM stops early; its polishing step then solves
    eps_rel: float = 1e-4  # the active-set KKT system exactly (1e-6 stalls on this scaling)
    max_admm_iterations: int = 20000
    heading_scale_rad: float = 0.05  # QP variable scaling: typical magnitudes
    steer_scale_rad: float = 0.01


@dataclass(frozen=True)
class NMPCConfig:
    """Weights of the NMPC comfort cost (each term integrated over time) and IPOPT settings."""

    w_steer_rate_s2prad2: float = 3.0e4
    w_jerk_s6pm2: float = 1.0
    w_accel_s4pm2: float = 1.0
    w_lat_accel_s4pm2: float = 1.0
    tol: float = 1e-9  # IPOPT convergence and constraint-violation tolerance
    max_iterations: int = 500


@dataclass(frozen=True)
class ComparisonConfig:
    step_s: float = 0.05  # sample step of the curves and discretisation step of MPC/NMPC (T/N exactly)
    bezier: BezierConfig = field(default_factory=BezierConfig)
    bspline: BSplineConfig = field(default_factory=BSplineConfig)
    mpc: MPCConfig = field(default_factory=MPCConfig)
    nmpc: NMPCConfig = field(default_factory=NMPCConfig)
