"""The project's own safety checks without SUMO: overlap, 2-D TTC, who caused a contact."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.domain.footprint import body_corners, footprint, overlaps, ttc_2d
from controller.domain.state import Neighbour, VehicleState
from controller.run.contacts import ContactJudge
from controller.run.summary import ramp_overrun_m

L, W = 4.5, 2.0


def car(x: float, y: float, v: float = 0.0, h: float = 0.0) -> VehicleState:
    return VehicleState(x_m=x, y_m=y, heading_rad=h, speed_mps=v)


def other(vid: str, x: float, y: float, v: float = 0.0, h: float = 0.0) -> Neighbour:
    return Neighbour(vid=vid, lane=1 if y > -1.75 else 0, state=car(x, y, v, h), length_m=L, width_m=W)


# -- overlap (front-bumper reference, body behind it) -------------------------------------
def test_overlap_uses_the_front_bumper_convention():
    av = car(100.0, 0.0)
    assert overlaps(av, other("a", 104.4, 0.0), length_m=L, width_m=W)  # its rear at 99.9 < our front
    assert not overlaps(av, other("b", 104.6, 0.0), length_m=L, width_m=W)  # 0.1 m ahead of our bumper
    assert overlaps(av, other("c", 95.6, 0.0), length_m=L, width_m=W)  # its front 0.1 m into our rear
    assert not overlaps(av, other("d", 95.4, 0.0), length_m=L, width_m=W)
    assert overlaps(av, other("e", 100.0, 1.9), length_m=L, width_m=W)  # side by side, 0.1 m overlap
    assert not overlaps(av, other("f", 100.0, 2.1), length_m=L, width_m=W)


def test_overlap_sees_the_rotated_corner():
    # level, the AV's left edge is 0.1 m clear of the other's right edge; turned 6 degrees
    # about its front bumper, its rear corner swings ~0.47 m into the other's side
    av_level, av_turned = car(100.0, -2.1), car(100.0, -2.1, h=math.radians(-6.0))
    o = other("o", 98.0, 0.0)
    assert not overlaps(av_level, o, length_m=L, width_m=W)
    assert overlaps(av_turned, o, length_m=L, width_m=W)


@given(h=st.floats(-0.3, 0.3), x=st.floats(-50, 50), y=st.floats(-5, 5))
def test_footprint_holds_the_rotated_body(h, x, y):
    s = car(x, y, h=h)
    cx, cy, hx, hy = footprint(s, length_m=L, width_m=W)
    corners = body_corners(s, length_m=L, width_m=W)
    assert np.all(np.abs(corners[:, 0] - cx) <= hx + 1e-9) and np.all(np.abs(corners[:, 1] - cy) <= hy + 1e-9)


# -- 2-D TTC ---------------------------------------------------------------------------------
def test_ttc_same_lane_is_gap_over_closing_speed():
    av = car(100.0, 0.0, v=25.0)
    lead = other("fv", 120.0, 0.0, v=20.0)  # bumper-to-bumper gap 20 - 4.5 = 15.5 m, closing 5 m/s
    assert ttc_2d(av, lead, av_length_m=L, av_width_m=W) == pytest.approx(15.5 / 5.0)
    follower = other("rv", 80.0, 0.0, v=33.0)  # its front 15.5 m behind our rear, closing 8 m/s
    assert ttc_2d(av, follower, av_length_m=L, av_width_m=W) == pytest.approx(15.5 / 8.0)


def test_ttc_inf_when_courses_never_meet_and_zero_when_touching():
    av = car(100.0, 0.0, v=25.0)
    assert ttc_2d(av, other("a", 120.0, 0.0, v=30.0), av_length_m=L, av_width_m=W) == math.inf  # pulls away
    assert ttc_2d(av, other("b", 110.0, 3.5, v=20.0), av_length_m=L, av_width_m=W) == math.inf  # next lane
    assert ttc_2d(av, other("c", 104.0, 0.0, v=30.0), av_length_m=L, av_width_m=W) == 0.0


def test_ttc_of_a_merge_counts_the_lateral_motion():
    # side by side at equal speeds, the AV drifting toward the other lane at 1 m/s
    h = math.atan2(1.0, 22.0)
    av = car(100.0, -3.5, v=math.hypot(22.0, 1.0), h=h)
    fv = other("fv", 101.0, 0.0, v=22.0)
    _, cy, _, half_y = footprint(av, length_m=L, width_m=W)
    expected = (0.0 - cy - half_y - 0.5 * W) / 1.0  # until the lateral extents meet
    assert ttc_2d(av, fv, av_length_m=L, av_width_m=W) == pytest.approx(expected, rel=1e-9)


def test_ttc_lateral_motion_ends_at_the_next_lane_centre():
    # nearly in the main lane, still moving sideways at 1 m/s, 5 m/s faster than the leader
    h = math.atan2(1.0, 25.0)
    av = car(100.0, -0.5, v=math.hypot(25.0, 1.0), h=h)
    lead = other("fv", 120.0, 0.0, v=20.0)
    # kept up, the sideways motion carries the AV across the leader's lane before it arrives
    assert ttc_2d(av, lead, av_length_m=L, av_width_m=W) == math.inf
    ax, _, ahx, _ = footprint(av, length_m=L, width_m=W)
    bx, _, bhx, _ = footprint(lead.state, length_m=L, width_m=W)
    x_gap_closed = (bx - ax - ahx - bhx) / (25.0 - 20.0)
    lanes = (-3.5, 0.0)
    assert ttc_2d(av, lead, av_length_m=L, av_width_m=W, lane_centres_y_m=lanes) == pytest.approx(x_gap_closed)
    # a sideways move toward no further lane stops at once
    beside = other("b", 100.0, 3.0, v=25.0)
    assert (
        ttc_2d(car(100.0, 0.0, v=25.0, h=0.1), beside, av_length_m=L, av_width_m=W, lane_centres_y_m=lanes) == math.inf
    )


@settings(max_examples=300)
@given(
    ax=st.floats(0, 50),
    ay=st.floats(-4, 4),
    ah=st.floats(-0.15, 0.15),
    av_v=st.floats(0, 35),
    bx=st.floats(0, 50),
    by=st.floats(-4, 4),
    bh=st.floats(-0.15, 0.15),
    bv=st.floats(0, 35),
)
def test_ttc_zero_whenever_bodies_overlap_and_boxes_touch_at_ttc(ax, ay, ah, av_v, bx, by, bh, bv):
    a, b = car(ax, ay, av_v, ah), other("b", bx, by, bv, bh)
    ttc = ttc_2d(a, b, av_length_m=L, av_width_m=W)
    eps = 1e-6  # bodies shrunk by this overlap for sure, not by a rounding error on the boundary
    small_b = Neighbour(vid="b", lane=b.lane, state=b.state, length_m=L - eps, width_m=W - eps)
    if overlaps(a, small_b, length_m=L - eps, width_m=W - eps):
        assert ttc == 0.0
    if math.isfinite(ttc) and ttc > 0:

        def moved(s: VehicleState, t: float) -> VehicleState:
            return car(
                s.x_m + s.speed_mps * math.cos(s.heading_rad) * t,
                s.y_m + s.speed_mps * math.sin(s.heading_rad) * t,
                s.speed_mps,
                s.heading_rad,
            )

        fa = footprint(moved(a, ttc), length_m=L, width_m=W)
        fb = footprint(moved(b.state, ttc), length_m=L, width_m=W)
        gap_x = abs(fa[0] - fb[0]) - (fa[2] + fb[2])
        gap_y = abs(fa[1] - fb[1]) - (fa[3] + fb[3])
        assert max(gap_x, gap_y) == pytest.approx(0.0, abs=1e-6)  # the boxes just touch


# -- who caused it ----------------------------------------------------------------------------
def _judge(window_s: float = 1.0) -> ContactJudge:
    return ContactJudge(length_m=L, width_m=W, cut_in_window_s=window_s)


def _drive(judge: ContactJudge, frames):
    """frames: (t, av_state, [neighbours]); returns every contact."""
    out = []
    for t, av, ns in frames:
        hits, new = judge.update(t, av, ns)
        assert set(c.other for c in new) <= set(hits)
        out += new
    return out


def test_av_rear_ending_a_leader_is_the_avs_fault():
    frames = [
        (0.1 * k, car(100.0 + 3.0 * k, 0.0, v=30.0), [other("fv", 110.0 + 2.0 * k, 0.0, v=20.0)]) for k in range(12)
    ]
    (c,) = _drive(_judge(), frames)
    assert c.other == "fv" and c.kind == "av_rear_end" and c.av_at_fault


def test_follower_rear_ending_a_stopped_av_is_not_the_avs_fault():
    frames = [(0.1 * k, car(100.0, -3.5), [other("rv", 85.0 + 2.0 * k, -3.5, v=20.0)]) for k in range(12)]
    (c,) = _drive(_judge(), frames)
    assert c.kind == "rear_ended_by_other" and not c.av_at_fault


def test_sideswipes_blame_the_one_moving_sideways():
    h = math.atan2(1.0, 20.0)
    moving_av = [
        (0.1 * k, car(100.0 + 2.0 * k, -3.5 + 0.1 * k, v=20.0, h=h), [other("fv", 101.0 + 2.0 * k, 0.0, v=20.0)])
        for k in range(20)
    ]
    (c,) = _drive(_judge(), moving_av)
    assert c.kind == "av_sideswipe" and c.av_at_fault
    moving_other = [
        (0.1 * k, car(100.0 + 2.0 * k, -3.5, v=20.0), [other("x", 101.0 + 2.0 * k, -0.1 * k, v=20.0, h=-h)])
        for k in range(20)
    ]
    (c,) = _drive(_judge(), moving_other)
    assert c.kind == "sideswiped_by_other" and not c.av_at_fault


def _cut_in(window_s: float, brake_at: int):
    """The AV moves into the main lane 8 m ahead of a follower, then brakes hard."""
    h, frames, x_av, v_av = math.atan2(1.5, 20.0), [], 100.0, 20.0
    for k in range(60):
        y = min(-3.5 + 0.15 * k, 0.0)
        moving = y < 0.0
        if k >= brake_at:
            v_av = max(v_av - 0.9, 0.0)
        x_av += v_av * 0.1
        frames.append(
            (0.1 * k, car(x_av, y, v=v_av, h=h if moving else 0.0), [other("m", 100.0 - 8.0 + 2.0 * k, 0.0, v=20.0)])
        )
    return _drive(_judge(window_s), frames)


def test_a_follower_hitting_the_av_right_after_it_moved_in_is_a_cut_in():
    (c,) = _cut_in(window_s=1.0, brake_at=22)
    assert c.kind == "av_cut_in" and c.av_at_fault
    (c,) = _cut_in(window_s=0.0, brake_at=22)  # no window: the follower's rear-end
    assert c.kind == "rear_ended_by_other"


def test_a_contact_counts_once_while_it_lasts():
    frames = [(0.1 * k, car(100.0, 0.0), [other("o", 104.0, 0.0)]) for k in range(5)]
    judge = _judge()
    contacts = _drive(judge, frames)
    assert len(contacts) == 1
    hits, new = judge.update(0.6, car(100.0, 0.0), [other("o", 104.0, 0.0)])
    assert hits == ["o"] and new == []


# -- ramp end -----------------------------------------------------------------------------------
def test_ramp_overrun_measures_the_body_left_on_the_ramp_side(paper, paper_road):
    def steps(xs, ys):
        return pd.DataFrame({"av_x_m": xs, "av_y_m": ys, "av_heading_rad": np.zeros(len(xs))})

    end = paper_road.ramp_length_m

    def overrun(xs, ys):
        return ramp_overrun_m(paper_road, paper.vehicle, steps(xs, ys))

    assert overrun([end - 1.0, end + 20.0], [-3.5, 0.0]) == 0.0  # merged in time
    assert overrun([end + 3.0], [-3.5]) == pytest.approx(3.0)  # ran off the ramp
    # straddling: the right edge (y - 1) is on the ramp side of the line at -1.75
    assert overrun([end + 2.0], [-1.0]) == pytest.approx(2.0)
    assert overrun([end + 2.0], [-0.7]) == 0.0
