"""Bezier lane change (paper Fig. 4 baseline, ref. [10208112]).

A planar Bezier curve of degree n in time, P(t/T) = sum_i B_i^n(t/T) P_i, whose
control points come from the boundary conditions (Farin, *Curves and Surfaces
for CAGD*, ch. 5: the end derivatives of a Bezier curve are differences of its
end control points):

    P'(0)  = n (P_1 - P_0) / T                    -> P_1 = P_0 + T v_s / n
    P''(0) = n (n-1) (P_2 - 2 P_1 + P_0) / T^2    -> P_2 (degree 5 only)

and symmetrically at the end, with v_s, v_e the velocity vectors from the start
heading and speed and the end heading (0) and speed (eq. 7's end conditions, in
Cartesian form from eq. 1: :func:`~.common.boundary_derivatives`). Degree 3 (the usual
lane-change Bezier) matches position, heading and speed only, so its curvature
jumps at both ends; degree 5 also matches the accelerations.
"""

from __future__ import annotations

from math import comb, factorial

import numpy as np
from scipy.interpolate import BPoly

from controller.baselines import common
from controller.baselines.common import LaneChangeSpec, Stopwatch, Trajectory
from controller.baselines.settings import BezierConfig


def bezier_control_points(spec: LaneChangeSpec, *, degree: int) -> np.ndarray:
    """(degree+1, 2) control points matching the end derivatives up to order (degree-1)/2."""
    start, end = common.boundary_derivatives(spec)
    order = (degree - 1) // 2
    pts = np.empty((degree + 1, 2))
    for side, der, sign in ((slice(None), start, 1.0), (slice(None, None, -1), end, -1.0)):
        p = pts[side]  # a view: forward from P_0 or backward from P_n
        for k in range(order + 1):
            # k-th derivative at the end: n!/(n-k)! / T^k * (k-th forward difference of P);
            # solve it for the newest control point (reverse direction flips odd orders).
            scale = comb(degree, k) * factorial(k) / spec.duration_s**k
            diff = sum((-1) ** (k - j) * comb(k, j) * p[j] for j in range(k))
            p[k] = (sign**k) * der[k] / scale - diff
    return pts


def bezier_trajectory(spec: LaneChangeSpec, *, config: BezierConfig | None = None, step_s: float = 0.05) -> Trajectory:
    """Sample the Bezier lane change every ``step_s`` (time parameter u = t/T)."""
    cfg = config or BezierConfig()
    with Stopwatch() as sw:
        pts = bezier_control_points(spec, degree=cfg.degree)
        # scipy's BPoly coefficients are exactly Bezier control points on [0, T].
        curve = BPoly(pts[:, None, :], [0.0, spec.duration_s])
    t = common.sample_times(spec.duration_s, step_s=step_s)
    return common.trajectory_from_curve("bezier", t, curve, solve_time_s=sw.elapsed_s)
