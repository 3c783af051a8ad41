"""Clamped B-spline lane change (paper Fig. 4 baseline, ref. [9415170]).

A planar B-spline of degree k in time on a clamped uniform knot vector over
[0, T] (de Boor, *A Practical Guide to Splines*; evaluated with
``scipy.interpolate.BSpline``). Its control points C solve

    minimise  sum_i |C_{i+1} - 2 C_i + C_{i-1}|^2      (control-polygon bending)
    s.t.      P^(j)(0) = start_j,  P^(j)(T) = end_j,   j = 0, 1, 2

with the boundary position, velocity and acceleration of
:func:`~.common.boundary_derivatives` (eq. 7's conditions in Cartesian form).
With the default 6 control points the six conditions fix the curve (a C2
piecewise cubic with knots at T/3 and 2T/3, whose jerk jumps there); more
control points leave interior ones to the bending objective.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import BSpline

from controller.baselines import common
from controller.baselines.common import LaneChangeSpec, Stopwatch, Trajectory
from controller.baselines.settings import BSplineConfig


def clamped_knots(*, duration_s: float, degree: int, num_control_points: int) -> np.ndarray:
    interior = np.linspace(0.0, duration_s, num_control_points - degree + 1)
    return np.concatenate([np.zeros(degree), interior, np.full(degree, duration_s)])


def bspline_control_points(spec: LaneChangeSpec, *, knots: np.ndarray, degree: int) -> np.ndarray:
    """(n, 2) control points: the KKT system of the equality-constrained least squares."""
    n = len(knots) - degree - 1
    basis = BSpline(knots, np.eye(n), degree)  # column i = i-th basis function
    rows = [basis.derivative(j)(at) if j else basis(at) for at in (0.0, spec.duration_s) for j in range(3)]
    a_eq = np.vstack(rows)  # (6, n)
    start, end = common.boundary_derivatives(spec)
    b_eq = np.vstack([start, end])  # (6, 2), same row order as a_eq
    d2 = np.diff(np.eye(n), n=2, axis=0)  # second differences of the control polygon
    kkt = np.block([[2.0 * d2.T @ d2, a_eq.T], [a_eq, np.zeros((6, 6))]])
    rhs = np.vstack([np.zeros((n, 2)), b_eq])
    return np.linalg.solve(kkt, rhs)[:n]


def bspline_trajectory(
    spec: LaneChangeSpec, *, config: BSplineConfig | None = None, step_s: float = 0.05
) -> Trajectory:
    """Sample the B-spline lane change every ``step_s``."""
    cfg = config or BSplineConfig()
    with Stopwatch() as sw:
        knots = clamped_knots(duration_s=spec.duration_s, degree=cfg.degree, num_control_points=cfg.num_control_points)
        ctrl = bspline_control_points(spec, knots=knots, degree=cfg.degree)
        curve = BSpline(knots, ctrl, cfg.degree)
    t = common.sample_times(spec.duration_s, step_s=step_s)
    return common.trajectory_from_curve("bspline", t, curve, solve_time_s=sw.elapsed_s)
