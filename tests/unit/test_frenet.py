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


def test_station_0_inside_a_straight_road_is_exact_upstream_too():
    # the traffic road: the main lane from x = -500, station 0 where the ramp starts (x = 0)
    line = ReferenceLine([(-500.0, 0.0), (0.0, 0.0), (680.0, 0.0)], origin_xy=(0.0, -3.5))
    assert line.points == ((-500.0, 0.0), (0.0, 0.0), (680.0, 0.0))  # a vertex at station 0
    assert (line.start_s_m, line.end_s_m, line.length_m) == (-500.0, 680.0, 1180.0)
    assert (-0.1 + 500.0) - 500.0 != -0.1  # what measuring from the line's first point would give
    for x in (-499.9, -250.3, -0.1, 0.0, 0.1, 123.456789, 679.9):
        for y, h in ((-3.5, 0.0), (0.0, 0.01), (1.2345678, -0.2)):
            p = line.to_lane(x, y, h)
            assert (p.s_m, p.d_m, p.heading_rad) == (x, y, h)
            assert line.to_world(x, y, h) == (x, y, h)
    assert line.curvature_at(-100.0) == 0.0


def test_moving_station_0_along_a_curve_shifts_the_stations_and_keeps_the_lanes():
    plain = ReferenceLine(ARC)
    origin = 37.3  # inside a segment: it gets a vertex of no turn
    moved = ReferenceLine(ARC, origin_xy=plain.to_world(origin, 0.0)[:2])
    assert len(moved.points) == len(plain.points) + 1
    assert moved.start_s_m == pytest.approx(-origin, abs=1e-12) and moved.length_m == pytest.approx(plain.length_m)
    for s in np.linspace(-10.0, plain.length_m + 10.0, 97):
        x, y, h = plain.to_world(float(s), 0.0)
        assert moved.to_world(float(s) - origin, 0.0) == pytest.approx((x, y, h), abs=1e-9)
        for d in (-3.5, 3.5):  # a lane beside the line is where it was, at the same offset
            p = moved.to_lane(*plain.to_world(float(s), d)[:2])
            assert p.d_m == pytest.approx(d, abs=1e-9)
            # stations along it: exact but in the split segment, where the normals blend
            # to the new vertex's instead of the next one's (by at most d tan(0.025 rad))
            split = abs(float(s) - origin) < CHORD_M
            assert p.s_m == pytest.approx(float(s) - origin, abs=abs(d) * math.tan(0.025) if split else 1e-9)
