"""The project's own safety measures: body overlap and time to collision.

SUMO misses sideswipes while the AV's centre is still on the ramp lane and gives
SSM TTC only once both vehicles share a lane (DESIGN.md), so the merge phase needs
these. Positions are front bumpers; bodies are rectangles behind them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .state import Neighbour, VehicleState, body_centre

_LATERAL_EPS_MPS = 0.05  # lateral speeds below this are lane keeping (heading noise)


def body_corners(state: VehicleState, *, length_m: float, width_m: float) -> np.ndarray:
    """(4, 2) corners of the body whose front-bumper centre is at (x, y)."""
    c, s = math.cos(state.heading_rad), math.sin(state.heading_rad)
    fwd, left = np.array([c, s]), np.array([-s, c])
    front = np.array([state.x_m, state.y_m])
    rear = front - length_m * fwd
    hw = 0.5 * width_m * left
    return np.array([front + hw, front - hw, rear - hw, rear + hw])


def boxes_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test for two convex quadrilaterals given by their corners (interiors intersect)."""
    for poly in (a, b):
        for i in range(4):
            edge = poly[(i + 1) % 4] - poly[i]
            axis = np.array([-edge[1], edge[0]])
            pa, pb = a @ axis, b @ axis
            if pa.max() <= pb.min() or pb.max() <= pa.min():  # touching is not a collision (SUMO: gap < 0)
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


def footprint(state: VehicleState, *, length_m: float, width_m: float) -> tuple[float, float, float, float]:
    """(centre x, centre y, half extent in x, half extent in y) of the body's road-aligned
    bounding box: the rotated rectangle behind the front bumper fits inside it."""
    c, s = abs(math.cos(state.heading_rad)), abs(math.sin(state.heading_rad))
    cx, cy = body_centre(state, length_m=length_m)
    return cx, cy, 0.5 * (length_m * c + width_m * s), 0.5 * (length_m * s + width_m * c)


def _lateral_stop_s(state: VehicleState, vy_mps: float, lane_centres_y_m: Sequence[float]) -> float:
    """When a vehicle moving sideways reaches the next lane centre in its direction (inf
    when it is not moving sideways, 0 when there is no further lane)."""
    if abs(vy_mps) < _LATERAL_EPS_MPS or not lane_centres_y_m:
        return math.inf
    ahead = [c for c in lane_centres_y_m if (c - state.y_m) * vy_mps > 1e-9]
    if not ahead:
        return 0.0
    target = min(ahead, key=lambda c: abs(c - state.y_m))
    return (target - state.y_m) / vy_mps


def ttc_2d(av: VehicleState, other: Neighbour, *, av_length_m: float, av_width_m: float,
           lane_centres_y_m: Sequence[float] = ()) -> float:
    """Time to collision (s) in the plane, at constant velocity vectors (docs/safety.md).

    The first tau >= 0 at which the two bodies' road-aligned bounding boxes
    (:func:`footprint`) overlap in both x and y when each keeps its velocity vector
    (speed along its heading), except that a vehicle moving sideways stops doing so at
    the next of ``lane_centres_y_m`` (a lane change ends in a lane, it does not carry
    on across the road). 0 when they already overlap (so whenever :func:`overlaps`
    holds), ``inf`` when their courses never meet. On one lane with both headings 0
    it is SUMO's SSM TTC, gap / closing speed; unlike that, it is also defined while
    the AV is between lanes, which is when a merge is dangerous.
    """
    ax, ay, ahx, ahy = footprint(av, length_m=av_length_m, width_m=av_width_m)
    o = other.state
    bx, by, bhx, bhy = footprint(o, length_m=other.length_m, width_m=other.width_m)
    avx, avy = av.speed_mps * math.cos(av.heading_rad), av.speed_mps * math.sin(av.heading_rad)
    bvx, bvy = o.speed_mps * math.cos(o.heading_rad), o.speed_mps * math.sin(o.heading_rad)
    x0, x1 = _interval(bx - ax, bvx - avx, ahx + bhx)
    if x0 >= x1 or x1 <= 0.0:
        return math.inf
    # the lateral gap is piecewise linear: it changes rate when either stops moving sideways
    ta, tb = _lateral_stop_s(av, avy, lane_centres_y_m), _lateral_stop_s(o, bvy, lane_centres_y_m)
    cuts = sorted({0.0, ta, tb, math.inf})
    for t0, t1 in zip(cuts, cuts[1:]):
        if t0 >= x1:
            break
        dy0 = (by + bvy * min(t0, tb)) - (ay + avy * min(t0, ta))
        rate = (bvy if t0 < tb else 0.0) - (avy if t0 < ta else 0.0)
        y0, y1 = _interval(dy0, rate, ahy + bhy)
        lo, hi = max(x0, t0 + y0, t0), min(x1, t0 + y1, t1)
        if lo < hi:
            return lo
    return math.inf


# -- who caused a contact ----------------------------------------------------------------
AV_FAULT_KINDS = ("av_rear_end", "av_cut_in", "av_sideswipe")
OTHER_FAULT_KINDS = ("rear_ended_by_other", "sideswiped_by_other")


@dataclass(frozen=True)
class Contact:
    """The first step of a body overlap between the AV and ``other``, and who caused it.

    ``kind`` (docs/safety.md): a sideswipe when the bodies' lateral extents began to
    overlap at this step (the one moving sideways toward the other is at fault); else a
    rear-end, the rear vehicle's fault, except that a follower hitting the AV within
    ``cut_in_window_s`` of the AV moving sideways toward it is the AV's cut-in.
    """

    t_rel_s: float
    other: str
    kind: str  # one of AV_FAULT_KINDS + OTHER_FAULT_KINDS

    @property
    def av_at_fault(self) -> bool:
        return self.kind in AV_FAULT_KINDS


def _toward(state: VehicleState, other_y_m: float) -> float:
    """Lateral speed of ``state`` toward ``other_y_m`` (m/s, negative: away)."""
    side = 1.0 if other_y_m >= state.y_m else -1.0
    return side * state.speed_mps * math.sin(state.heading_rad)


@dataclass
class _Pair:
    lateral: bool = False  # lateral extents overlapped at the previous step
    touching: bool = False  # bodies overlapped at the previous step
    av_toward_s: float = -math.inf  # last time the AV moved sideways toward it


class ContactJudge:
    """Every step: which neighbours the AV's body overlaps (:func:`overlaps`), and, for each
    overlap that begins, a :class:`Contact` saying who caused it. One per run."""

    def __init__(self, *, length_m: float, width_m: float, cut_in_window_s: float) -> None:
        self.length_m, self.width_m, self.window_s = length_m, width_m, cut_in_window_s
        self._pairs: dict[str, _Pair] = {}

    def update(self, t_rel_s: float, av: VehicleState,
               neighbours: Sequence[Neighbour]) -> tuple[list[str], list[Contact]]:
        """(ids overlapping now, contacts that began now)."""
        _, ay, _, ahy = footprint(av, length_m=self.length_m, width_m=self.width_m)
        hits, new = [], []
        pairs = {}
        for n in neighbours:
            pair = self._pairs.get(n.vid) or _Pair()
            pairs[n.vid] = pair
            bx, by, _, bhy = footprint(n.state, length_m=n.length_m, width_m=n.width_m)
            av_in = _toward(av, by)
            if av_in > _LATERAL_EPS_MPS:
                pair.av_toward_s = t_rel_s
            lateral = abs(by - ay) < ahy + bhy
            touching = overlaps(av, n, length_m=self.length_m, width_m=self.width_m)
            if touching:
                hits.append(n.vid)
                if not pair.touching:
                    new.append(Contact(t_rel_s, n.vid, self._kind(t_rel_s, av, n, bx, pair, av_in)))
            pair.lateral, pair.touching = lateral, touching
        self._pairs = pairs  # a vehicle out of range is forgotten
        return hits, new

    def _kind(self, t_rel_s: float, av: VehicleState, other: Neighbour, other_cx_m: float, pair: _Pair,
              av_in_mps: float) -> str:
        if not pair.lateral:  # the sides met this step: whoever moved sideways more
            av_cy = body_centre(av, length_m=self.length_m)[1]
            return "av_sideswipe" if av_in_mps >= _toward(other.state, av_cy) else "sideswiped_by_other"
        if other_cx_m > body_centre(av, length_m=self.length_m)[0]:
            return "av_rear_end"
        return "av_cut_in" if t_rel_s - pair.av_toward_s <= self.window_s + 1e-9 else "rear_ended_by_other"
