"""Lane coordinates (controller/domain/frenet.py) on plain polylines: exact on a straight
road, a round trip everywhere, offsets that are true distances on a curve, headings
measured from the lane."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from controller.domain.frenet import ReferenceLine

R_M = 60.0  # an arc of radius 60 m, turning left through 1.55 rad, one point per 0.05 rad
ARC = [(R_M * math.sin(a), R_M - R_M * math.cos(a)) for a in np.arange(0.0, 1.55 + 1e-9, 0.05)]
CHORD_M = 2.0 * R_M * math.sin(0.025)


def test_the_paper_road_is_the_identity_bit_for_bit():
    line = ReferenceLine([(0.0, 0.0), (180.0, 0.0), (250.0, 0.0)])  # E0_1 then E1_0
    assert line.points == ((0.0, 0.0), (250.0, 0.0))  # the collinear joint merged away
    for x, y, h in [(40.1, -3.5, 0.0), (123.456789, -1.2345678, 0.0123), (249.99, 0.0, -0.2), (0.1, 3.3, 0.0)]:
        p = line.to_lane(x, y, h)
        assert (p.s_m, p.d_m, p.heading_rad) == (x, y, h)
        assert line.to_world(x, y, h) == (x, y, h)


def test_a_shifted_straight_road_measures_from_its_own_centre_line():
    line = ReferenceLine([(0.0, -1.75), (250.0, -1.75)])  # default netconvert offsets
    p = line.to_lane(100.0, -5.25)
    assert (p.s_m, p.d_m) == (100.0, -3.5)


@given(s=st.floats(-20.0, 120.0), d=st.floats(-8.0, 8.0), h=st.floats(-0.5, 0.5))
def test_round_trip_on_a_curve(s, d, h):
    line = ReferenceLine(ARC)
    x, y, heading = line.to_world(s, d, h)
    back = line.to_lane(x, y, heading)
    assert back.s_m == pytest.approx(s, abs=1e-9)
    assert back.d_m == pytest.approx(d, abs=1e-9)
    assert back.heading_rad == pytest.approx(h, abs=1e-12)


def test_an_offset_on_a_curve_is_the_distance_to_the_centre_line():
    line = ReferenceLine(ARC)
    for s in (5.0, 33.3, 70.0, 90.0):
        for d in (-3.5, 3.5):
            x, y, _ = line.to_world(s, d)
            # the arc's centre is at (0, R): a lane beside it is a circle of radius R - d
            # (up to the chord's sagitta, R (1 - cos 0.025) = 0.019 m)
            assert math.hypot(x, y - R_M) == pytest.approx(R_M - d, abs=0.02)


def test_a_lane_beside_a_curve_has_no_gaps_or_jumps():
    line = ReferenceLine(ARC)
    ss = np.linspace(CHORD_M, line.length_m - CHORD_M, 4001)  # the end segments turn only at one end
    pts = np.array([line.to_world(float(s), -3.5)[:2] for s in ss])
    steps = np.hypot(*np.diff(pts, axis=0).T)
    ds = ss[1] - ss[0]
    # the outer lane is longer by the factor (R + 3.5) / R; no step jumps beyond that
    assert steps.max() == pytest.approx(ds * (R_M + 3.5) / R_M, rel=0.01)
    assert steps.min() == pytest.approx(ds * (R_M + 3.5) / R_M, rel=0.01)


def test_heading_is_measured_from_the_lane():
    line = ReferenceLine(ARC)
    x, y, heading = line.to_world(47.0, 0.0)
    assert heading == pytest.approx(47.0 / R_M, abs=0.05)  # the tangent turns 1 rad per R metres
    assert line.to_lane(x, y, heading).heading_rad == pytest.approx(0.0, abs=1e-12)
    # a vehicle pointing along the arc's last tangent is aligned with the lane there
    xe, ye, _ = line.to_world(line.length_m - 1.0, 0.0)
    assert line.to_lane(xe, ye, 1.55).heading_rad == pytest.approx(0.0, abs=0.03)
    assert line.to_lane(xe, ye, 1.55 + 2 * math.pi).heading_rad == pytest.approx(0.0, abs=0.03)  # wrapped


def test_curvature_of_an_arc_and_of_a_straight_line():
    arc = ReferenceLine(ARC)
    assert arc.curvature_at(40.0) == pytest.approx(1.0 / R_M, rel=1e-3)
    assert ReferenceLine([(0.0, 0.0), (10.0, 0.0)]).curvature_at(5.0) == 0.0
    right = ReferenceLine([(x, -y) for x, y in ARC])  # the mirror image turns right
    assert right.curvature_at(40.0) == pytest.approx(-1.0 / R_M, rel=1e-3)
    assert arc.max_abs_curvature_per_m(0.0, arc.length_m, window_m=10.0) == pytest.approx(1.0 / R_M, rel=1e-3)
    # a 5 cm sideways jog over 6 m turns back at once: over a 20 m window it is no curve
    wiggle = ReferenceLine([(0.0, 0.0), (100.0, 0.0), (102.0, 0.05), (104.0, 0.05), (106.0, 0.0), (200.0, 0.0)])
    sharpest = max(abs(wiggle.curvature_at(s)) for s in np.linspace(99.0, 105.0, 61))
    assert sharpest > 0.01
    # (at most its largest heading, 0.025 rad, over half the window, against 0.0125 1/m at a point)
    assert wiggle.max_abs_curvature_per_m(0.0, 200.0, window_m=20.0) <= math.atan2(0.05, 2.0) / 10.0


def test_beyond_the_ends_the_line_goes_on_straight():
    line = ReferenceLine(ARC)
    first = line.heading_at(0.0)  # the first chord's, 0.025 rad
    x, y, heading = line.to_world(-10.0, 1.0)
    assert (x, y, heading) == pytest.approx(
        (-10.0 * math.cos(first) - math.sin(first), -10.0 * math.sin(first) + math.cos(first), first)
    )
    p = line.to_lane(x, y)
    assert (p.s_m, p.d_m) == pytest.approx((-10.0, 1.0))


def test_a_single_point_is_no_line():
    with pytest.raises(ValueError, match="two distinct points"):
        ReferenceLine([(1.0, 1.0), (1.0, 1.0)])
