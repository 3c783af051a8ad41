"""Lane coordinates as ``ReferenceLine.to_lane`` computed them before it was sped up: every
segment in the order of its distance to the point, each segment's numbers read from numpy element
by element. The oracle of tests/unit/test_frenet_nearest.py (bit for bit) and the baseline of
``benchmarks.fleet``'s per-call part."""

import math

from controller.domain.frenet import ReferenceLine, _root_nearest_unit, _wrap_angle


def numpy_on_segment(self, i, x_m, y_m, *, clamp=False):
    """``ReferenceLine._on_segment`` as it was, reading numpy's elements one at a time."""
    x0, y0 = float(self._p[i, 0]), float(self._p[i, 1])
    tx, ty = float(self._t[i, 0]), float(self._t[i, 1])
    length = float(self._len[i])
    rx, ry = x_m - x0, y_m - y0
    if self._straight[i]:
        a = int(self._anchor[i])
        rx, ry = x_m - float(self._p[a, 0]), y_m - float(self._p[a, 1])
        nx, ny = float(self._n[i, 0]), float(self._n[i, 1])
        s = float(self._s[a]) + (rx * tx + ry * ty)
        d = (rx * nx + ry * ny) / (nx * nx + ny * ny)  # exact when the line runs along an axis
        u = (s - float(self._s[i])) / length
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


def by_distance_order(line: ReferenceLine, x: float, y: float, heading: float) -> tuple[float, float, float]:
    """The conversion as it was: every segment in the order of its distance to the point, the
    first with the least |d| kept (the nearest segment when no band holds the point)."""
    best = None
    for i in line._by_distance(x, y):
        got = numpy_on_segment(line, int(i), x, y)
        if got is not None and (best is None or abs(got[1]) < abs(best[1])):
            best = (got[0], got[1], int(i))
    if best is None:
        i = int(line._by_distance(x, y)[0])
        s, d = numpy_on_segment(line, i, x, y, clamp=True) or (0.0, 0.0)
        best = (s, d, i)
    s, d, i = best
    return s, d, _wrap_angle(heading - float(line._theta[i]))
