"""The project's own safety measures: body overlap and time to collision.

SUMO misses sideswipes while the AV's centre is still on the ramp lane and gives
SSM TTC only once both vehicles share a lane (DESIGN.md), so the merge phase needs
these. Positions are front bumpers; bodies are rectangles behind them.
"""

from __future__ import annotations

import math

import numpy as np

from .state import Neighbour, VehicleState


def body_corners(state: VehicleState, *, length_m: float, width_m: float) -> np.ndarray:
    """(4, 2) corners of the body whose front-bumper centre is at (x, y)."""
    c, s = math.cos(state.heading_rad), math.sin(state.heading_rad)
    fwd, left = np.array([c, s]), np.array([-s, c])
    front = np.array([state.x_m, state.y_m])
    rear = front - length_m * fwd
    hw = 0.5 * width_m * left
    return np.array([front + hw, front - hw, rear - hw, rear + hw])


def boxes_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test for two convex quadrilaterals given by their corners."""
    for poly in (a, b):
        for i in range(4):
            edge = poly[(i + 1) % 4] - poly[i]
            axis = np.array([-edge[1], edge[0]])
            pa, pb = a @ axis, b @ axis
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


def overlaps(av: VehicleState, other: Neighbour, *, length_m: float, width_m: float) -> bool:
    """True when the AV's body and ``other``'s body intersect (physical contact)."""
    if abs(av.x_m - other.state.x_m) > length_m + other.length_m or abs(av.y_m - other.state.y_m) > 2 * (width_m + other.width_m):
        return False  # cheap reject before the exact test
    return boxes_overlap(body_corners(av, length_m=length_m, width_m=width_m),
                         body_corners(other.state, length_m=other.length_m, width_m=other.width_m))


def _interval(d0: float, rate: float, half: float) -> tuple[float, float]:
    """Times tau with |d0 + rate * tau| < half (an open interval, possibly empty or unbounded)."""
    if abs(rate) < 1e-12:
        return (-math.inf, math.inf) if abs(d0) < half else (math.inf, -math.inf)
    a, b = (-half - d0) / rate, (half - d0) / rate
    return (min(a, b), max(a, b))


def ttc_2d(av: VehicleState, other: Neighbour, *, av_length_m: float, av_width_m: float) -> float:
    """Time to collision (s) in the plane, at constant velocity vectors.

    The first tau >= 0 at which the two bodies' footprints overlap in both x and y
    (rectangles aligned with the road: headings stay below ~10 degrees here, which
    changes a footprint's extent by under 2 %). 0 when they already overlap, ``inf``
    when their courses never meet. Unlike a lane-based TTC (SUMO's SSM device) it is
    defined while the AV is between lanes, which is when a merge is dangerous.
    """
    (ax, ay), (bx, by) = _centre(av, av_length_m), other.centre_xy()
    avx, avy = av.speed_mps * math.cos(av.heading_rad), av.speed_mps * math.sin(av.heading_rad)
    o = other.state
    bvx, bvy = o.speed_mps * math.cos(o.heading_rad), o.speed_mps * math.sin(o.heading_rad)
    x0, x1 = _interval(bx - ax, bvx - avx, 0.5 * (av_length_m + other.length_m))
    y0, y1 = _interval(by - ay, bvy - avy, 0.5 * (av_width_m + other.width_m))
    lo, hi = max(x0, y0, 0.0), min(x1, y1)
    return lo if lo < hi else math.inf


def _centre(state: VehicleState, length_m: float) -> tuple[float, float]:
    return (state.x_m - 0.5 * length_m * math.cos(state.heading_rad),
            state.y_m - 0.5 * length_m * math.sin(state.heading_rad))

