"""``ReferenceLine.to_lane`` picks, of the segments whose band holds the point, the one with the
least |d|, and orders the segments by their distance to the point only on a tie or when no band
holds it (docs/performance.md, "Fleets": that order, numpy on a few elements, was computed for
every vehicle in every AV's range at every step). The same lane coordinates bit for bit as the
loop over the segments in that order with
each segment's numbers read from numpy element by element (tests/oracles/frenet_reference.py)."""

import math

import numpy as np
import pytest

from controller.domain.frenet import ReferenceLine
from tests.oracles.frenet_reference import by_distance_order, numpy_on_segment


def _lines(rng: np.random.Generator) -> list[ReferenceLine]:
    arc = [(100.0 * math.sin(a), 100.0 * (1.0 - math.cos(a))) for a in np.linspace(0.0, 1.0, 12)]
    zigzag = [(10.0 * k, float(rng.choice([-3.0, 0.0, 3.0]))) for k in range(8)]
    sharp = [(0.0, 0.0), (20.0, 0.0), (25.0, 15.0), (10.0, 20.0)]
    walk = np.cumsum(rng.normal(0.0, 8.0, size=(10, 2)) + [10.0, 0.0], axis=0)
    lines = [ReferenceLine([(0.0, 0.0), (180.0, 0.0), (250.0, 0.0)]), ReferenceLine(arc), ReferenceLine(zigzag)]
    return [*lines, ReferenceLine(sharp), ReferenceLine([(float(x), float(y)) for x, y in walk])]


@pytest.mark.parametrize("seed", range(6))
def test_to_lane_is_the_loop_in_distance_order(seed):
    rng = np.random.default_rng(seed)
    ties = fallbacks = 0
    for line in _lines(rng):
        pts = np.asarray(line.points)
        near = pts[rng.integers(0, len(pts), size=300)] + rng.normal(0.0, 4.0, size=(300, 2))
        anywhere = rng.uniform(pts.min(axis=0) - 30.0, pts.max(axis=0) + 30.0, size=(300, 2))
        for x, y in [*pts, *near, *anywhere]:
            x, y, h = float(x), float(y), float(rng.uniform(-math.pi, math.pi))
            got = line.to_lane(x, y, h)
            for i in range(len(line._len)):
                for clamp in (False, True):
                    assert line._on_segment(i, x, y, clamp=clamp) == numpy_on_segment(line, i, x, y, clamp=clamp)
            assert (got.s_m, got.d_m, got.heading_rad) == by_distance_order(line, x, y, h), (x, y)
            least = [abs(g[1]) for i in range(len(line._len)) if (g := line._on_segment(i, x, y)) is not None]
            ties += len(least) > 1 and least.count(min(least)) > 1
            fallbacks += not least
    assert ties > 0 and fallbacks > 0, (ties, fallbacks)
