"""Lane coordinates: station s along a reference line and offset d across it ("Frenet").

The planner, decision, prediction and safety checks work in a frame where the target lane
runs straight along +x (eqs 5-11 take "x along the lane, y across"). :class:`ReferenceLine`
maps between that frame and SUMO's x-y plane, built from a lane's centre-line polyline as
sumolib gives it (junction-internal lanes included). s is 0 at the polyline's first point
or at the foot of a given point (the road gives the point where the ramp starts to run
beside the main lane, so that stations upstream of it are negative), d is positive to the left of the
driving direction, and a heading in lane coordinates is
measured from the direction of the segment it lies beside (a vehicle that keeps its lane
has heading 0 in lane coordinates).

The map is continuous across the polyline's vertices: the normal at each vertex bisects
the two segments, and within a segment the normal blends linearly from one vertex normal
to the next, so an offset line (a lane beside the reference at constant d) has no gaps or
kinks where the reference bends. On a straight stretch both normals are the same and the
map is exact arithmetic (for the paper's road along +x from x = 0: s = x, d = y bit for
bit; on a straight road along +x with station 0 at x = 0, upstream too: the origin is a
vertex and a segment is measured from its end nearer the origin). Beyond either end the
end segments are extended straight.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

_SAME_POINT_M = 1e-9  # consecutive points this close are one point


@dataclass(frozen=True, slots=True)
class LanePoint:
    """A pose in lane coordinates: station, offset and heading relative to the line."""

    s_m: float
    d_m: float
    heading_rad: float = 0.0


class ReferenceLine:
    """A polyline reference line with the continuous (s, d) map described in the module."""

    def __init__(self, points: Sequence[tuple[float, float]], *, origin_xy: tuple[float, float] | None = None) -> None:
        """``origin_xy``: station 0 is the foot of this point on the nearest segment (default:
        the first point). A vertex of no turn is put there, so the point is on its normal."""
        pts = _simplified([(float(x), float(y)) for x, y in points])
        if len(pts) < 2:
            raise ValueError(f"a reference line needs two distinct points, got {len(points)}")
        pts, origin = (pts, 0) if origin_xy is None else _with_vertex_at(pts, _foot_along(pts, origin_xy))
        self.points: tuple[tuple[float, float], ...] = tuple(pts)
        p = np.asarray(pts, dtype=np.float64)
        seg = np.diff(p, axis=0)
        self._p = p
        self._len = np.hypot(seg[:, 0], seg[:, 1])
        self._t = seg / self._len[:, None]  # unit tangents of the segments
        along = np.concatenate(([0.0], np.cumsum(self._len)))
        self._s = along - along[origin]  # station of each vertex
        # each segment is measured from its vertex nearer station 0 (exact arithmetic there)
        self._anchor = np.arange(len(self._len)) + (self._s[1:] <= 0.0)
        self._theta = np.arctan2(self._t[:, 1], self._t[:, 0])  # segment headings
        turn = _wrap(np.diff(self._theta))
        half = np.concatenate(([0.0], 0.5 * turn, [0.0]))  # half the turn at each vertex
        # vertex normals bisect the turn and are scaled by 1/cos(half the turn) (a mitre
        # join), so the line at constant d is the polyline offset by exactly d
        vtheta = np.concatenate(([self._theta[0]], self._theta[1:] - 0.5 * turn, [self._theta[-1]]))
        self._n = np.stack((-np.sin(vtheta), np.cos(vtheta)), axis=1) / np.cos(half)[:, None]
        self._straight = np.all(self._n[:-1] == self._n[1:], axis=1)  # the map is exact arithmetic there
        self._kappa = (half[:-1] + half[1:]) / self._len  # each vertex's turn shared by its two segments
        # the same numbers as Python floats for _on_segment, which runs per vehicle and step: reading
        # numpy's elements one at a time costs more than its arithmetic
        self._vertex = [(float(x), float(y), float(st)) for (x, y), st in zip(p, self._s, strict=True)]
        self._segment = [
            (float(tx), float(ty), float(length), bool(straight), int(a), float(nx), float(ny))
            for (tx, ty), length, straight, a, (nx, ny) in zip(
                self._t, self._len, self._straight, self._anchor, self._n[:-1], strict=True
            )
        ]

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ReferenceLine) and self.points == other.points

    def __hash__(self) -> int:
        return hash(self.points)

    def __repr__(self) -> str:
        return f"ReferenceLine({len(self.points)} points, {self.length_m:.2f} m)"

    @property
    def length_m(self) -> float:
        return float(self._s[-1] - self._s[0])

    @property
    def start_s_m(self) -> float:
        """Station of the polyline's first point (0, or negative upstream of the origin)."""
        return float(self._s[0])

    @property
    def end_s_m(self) -> float:
        return float(self._s[-1])

    def _segment_of_s(self, s_m: float) -> int:
        return int(np.clip(np.searchsorted(self._s, s_m, side="right") - 1, 0, len(self._len) - 1))

    # -- lane -> world ---------------------------------------------------------------
    def to_world(self, s_m: float, d_m: float, heading_rad: float = 0.0) -> tuple[float, float, float]:
        """(x, y, heading) of the lane-coordinate pose (s, d, heading relative to the line)."""
        i = self._segment_of_s(s_m)
        a = int(self._anchor[i])
        along = s_m - float(self._s[a])
        x0, y0 = float(self._p[a, 0]), float(self._p[a, 1])
        tx, ty = float(self._t[i, 0]), float(self._t[i, 1])
        if self._straight[i]:
            nx, ny = float(self._n[i, 0]), float(self._n[i, 1])
        else:
            u = min(max((s_m - float(self._s[i])) / float(self._len[i]), 0.0), 1.0)  # beyond an end: its normal
            nx, ny = ((1.0 - u) * self._n[i] + u * self._n[i + 1]).tolist()
        return x0 + along * tx + d_m * nx, y0 + along * ty + d_m * ny, heading_rad + float(self._theta[i])

    # -- world -> lane ---------------------------------------------------------------
    def to_lane(self, x_m: float, y_m: float, heading_rad: float = 0.0) -> LanePoint:
        """The lane coordinates of the world pose (x, y, heading): of the segments whose
        band (between its two vertex normals) holds the point, the one it is nearest."""
        held = [(got[0], got[1], i) for i in range(len(self._len)) if (got := self._on_segment(i, x_m, y_m))]
        least = min((abs(d) for _, d, _ in held), default=math.inf)
        nearest = [h for h in held if abs(h[1]) == least]
        best: tuple[float, float, int] | None = nearest[0] if len(nearest) == 1 else None  # (s, d, segment)
        if len(nearest) > 1:  # a tie: the segment nearest the point (the distances' order is costly)
            rank = {int(i): r for r, i in enumerate(self._by_distance(x_m, y_m))}
            best = min(nearest, key=lambda h: rank[h[2]])
        if best is None:  # a point in no band (behind a sharp inner corner): the nearest segment
            i = int(self._by_distance(x_m, y_m)[0])
            s, d = self._on_segment(i, x_m, y_m, clamp=True) or (0.0, 0.0)
            best = (s, d, i)
        s, d, i = best
        return LanePoint(s_m=s, d_m=d, heading_rad=_wrap_angle(heading_rad - float(self._theta[i])))

    def _by_distance(self, x_m: float, y_m: float) -> NDArray[np.intp]:
        """Segments ordered by the point's distance to them, nearest first."""
        r = np.stack((x_m - self._p[:-1, 0], y_m - self._p[:-1, 1]), axis=1)
        along = np.clip(np.einsum("ij,ij->i", r, self._t), 0.0, self._len)
        foot = self._p[:-1] + along[:, None] * self._t
        return np.argsort(np.hypot(foot[:, 0] - x_m, foot[:, 1] - y_m), kind="stable")

    def _on_segment(self, i: int, x_m: float, y_m: float, *, clamp: bool = False) -> tuple[float, float] | None:
        """(s, d) if the point lies in segment i's band (the end segments extend for ever)."""
        x0, y0, s_i = self._vertex[i]
        tx, ty, length, straight, a, nx, ny = self._segment[i]
        rx, ry = x_m - x0, y_m - y0
        if straight:
            xa, ya, s_a = self._vertex[a]
            rx, ry = x_m - xa, y_m - ya
            s = s_a + (rx * tx + ry * ty)
            d = (rx * nx + ry * ny) / (nx * nx + ny * ny)  # exact when the line runs along an axis
            u = (s - s_i) / length
        else:
            a, b = self._n[i], self._n[i + 1] - self._n[i]
            ex, ey = length * tx, length * ty
            # the point is at P(u) + d N(u): cross(r - u e, a + u b) = 0, a quadratic in u
            c2 = -(ex * b[1] - ey * b[0])
            c1 = (rx * b[1] - ry * b[0]) - (ex * a[1] - ey * a[0])
            c0 = rx * a[1] - ry * a[0]
            u = _root_nearest_unit(float(c2), float(c1), float(c0))
            if u < 0.0 and i == 0 or u > 1.0 and i == len(self._len) - 1:
                # beyond an end the line goes on straight, with that end's (perpendicular) normal
                end = self._n[0] if i == 0 else self._n[-1]
                along = rx * tx + ry * ty
                return float(self._s[i]) + along, float(rx * end[0] + ry * end[1])
            nx, ny = (a + u * b).tolist()
            px, py = rx - u * ex, ry - u * ey
            d = (px * nx + py * ny) / (nx * nx + ny * ny)
            s = float(self._s[i]) + u * length
        lo = -math.inf if i == 0 else -1e-9
        hi = math.inf if i == len(self._len) - 1 else 1.0 + 1e-9
        if not clamp and not lo <= u <= hi:
            return None
        return s, d

    # -- the line's own shape ---------------------------------------------------------
    def heading_at(self, s_m: float) -> float:
        """The line's heading (rad, CCW from +x) beside station s."""
        return float(self._theta[self._segment_of_s(s_m)])

    def curvature_at(self, s_m: float) -> float:
        """Curvature (1/m, positive turning left) at station s: each vertex's turn spread
        over the two segments beside it (0 beyond the ends)."""
        if s_m < self._s[0] or s_m > self._s[-1]:
            return 0.0
        return float(self._kappa[self._segment_of_s(s_m)])

    def max_abs_curvature_per_m(self, s0_m: float, s1_m: float, *, window_m: float) -> float:
        """Largest |mean curvature| over any ``window_m`` of stations inside [s0, s1]: the
        heading change across the window over its length (sampled every metre). A window
        keeps the short S-bends of SUMO's junction shapes (a few centimetres sideways over a
        few metres, turning back at once) from counting as curves."""
        lo, hi = min(s0_m, s1_m) + 0.5 * window_m, max(s0_m, s1_m) - 0.5 * window_m
        if hi < lo:  # a stretch shorter than the window: the one window over it
            lo = hi = 0.5 * (s0_m + s1_m)
        centres = np.linspace(lo, hi, max(2, int(math.ceil(hi - lo)) + 1))
        # the heading through the segments' midpoints, linear in between (so that the
        # window does not count whole segments' turns)
        mids = 0.5 * (self._s[:-1] + self._s[1:])
        theta = np.unwrap(self._theta)
        ends = np.interp(centres[:, None] + [-0.5 * window_m, 0.5 * window_m], mids, theta)
        return float(np.abs(ends[:, 1] - ends[:, 0]).max() / window_m)


def _wrap(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angles to (-pi, pi]."""
    return np.asarray(np.arctan2(np.sin(a), np.cos(a)), dtype=np.float64)


def _wrap_angle(a: float) -> float:
    """An angle to (-pi, pi], left untouched (bit for bit) when it already is."""
    return a if -math.pi < a <= math.pi else math.atan2(math.sin(a), math.cos(a))


def _root_nearest_unit(c2: float, c1: float, c0: float) -> float:
    """The root of c2 u^2 + c1 u + c0 nearest the unit interval [0, 1]."""
    if abs(c2) <= 1e-12 * abs(c1):
        return -c0 / c1
    disc = math.sqrt(max(c1 * c1 - 4.0 * c2 * c0, 0.0))
    q = -0.5 * (c1 + math.copysign(disc, c1))  # the numerically stable pair of roots
    roots = [q / c2] + ([c0 / q] if q != 0.0 else [])
    return min(roots, key=lambda u: max(-u, u - 1.0, 0.0))


def _foot_along(pts: list[tuple[float, float]], xy: tuple[float, float]) -> float:
    """Distance along the polyline from its first point to the foot of ``xy`` on the segment
    nearest it."""
    best = (math.inf, 0.0)  # (distance to the segment, along the polyline)
    done = 0.0
    for a, b in zip(pts, pts[1:]):
        seg = math.dist(a, b)
        tx, ty = (b[0] - a[0]) / seg, (b[1] - a[1]) / seg
        along = min(max((xy[0] - a[0]) * tx + (xy[1] - a[1]) * ty, 0.0), seg)
        dist = math.hypot(a[0] + along * tx - xy[0], a[1] + along * ty - xy[1])
        if dist < best[0]:
            best = (dist, done + along)
        done += seg
    return best[1]


def _with_vertex_at(pts: list[tuple[float, float]], along_m: float) -> tuple[list[tuple[float, float]], int]:
    """The polyline with a vertex ``along_m`` from its first point (the nearest end beyond
    it), and that vertex's index. A vertex of no turn leaves the map's offset lines as they
    were (the mitre offset of a straight segment is the parallel line either way)."""
    done = 0.0
    for i, (a, b) in enumerate(zip(pts, pts[1:])):
        seg = math.dist(a, b)
        if along_m - done <= _SAME_POINT_M:
            return pts, i
        if along_m - done < seg - _SAME_POINT_M:
            ahead = along_m - done  # times the unit tangent (exact along an axis)
            at = (a[0] + ahead * ((b[0] - a[0]) / seg), a[1] + ahead * ((b[1] - a[1]) / seg))
            return [*pts[: i + 1], at, *pts[i + 1 :]], i + 1
        done += seg
    return pts, len(pts) - 1


def _simplified(pts: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Repeated points dropped, and a point between two segments of exactly the same
    direction (a straight lane continued by the next edge) merged away, so that a straight
    road is one segment and its map exact."""
    out: list[tuple[float, float]] = []
    for p in pts:
        if out and math.hypot(p[0] - out[-1][0], p[1] - out[-1][1]) <= _SAME_POINT_M:
            continue
        if len(out) >= 2:
            (ax, ay), (bx, by) = out[-2], out[-1]
            u, v = (bx - ax, by - ay), (p[0] - bx, p[1] - by)
            if u[0] * v[1] - u[1] * v[0] == 0.0 and u[0] * v[0] + u[1] * v[1] > 0.0:
                out[-1] = p
                continue
        out.append(p)
    return out
