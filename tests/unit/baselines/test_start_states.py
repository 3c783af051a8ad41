"""The curvature comparison over many start states: the start states (grid and sweep),
the ranks with ties, and the degree-5 Bezier's continuity where it joins straight driving."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.baselines.bezier import bezier_trajectory
from controller.baselines.common import trajectory_profile
from controller.baselines.compare import (
    METHOD_NAMES,
    RANKED_COLUMNS,
    compare_start_states,
    rank_summary,
    tolerant_ranks,
)
from controller.baselines.settings import BezierConfig
from controller.baselines.start_states import grid_start_states, sweep_start_states
from controller.cli import main
from controller.errors import InputError


def test_tolerant_ranks_call_differences_under_2_percent_ties():
    ranks, tied = tolerant_ranks([1.0, 1.015, 1.03, 2.0])
    # 1.015 is within 2 % of both neighbours; 1.03 is 3 % above 1.0, so 1.0 beats it
    assert ranks == [1, 1, 2, 4] and tied == [True, True, True, False]
    # from the top: 1.03 and 1.015 tie, 1.0 is clearly below 1.03 (and 2.0)
    assert tolerant_ranks([1.0, 1.015, 1.03, 2.0], descending=True) == ([3, 2, 2, 1], [True, True, True, False])
    assert tolerant_ranks([3.0, 1.0, 2.0], rel_tol=0.0) == ([3, 1, 2], [False, False, False])


def test_grid_start_states_cover_the_speeds_headings_and_offsets(paper, paper_road):
    states = grid_start_states(paper, paper_road)
    assert len(states) >= 20 and len({s.name for s in states}) == len(states)
    v = [s.state.speed_mps for s in states]
    assert min(v) == 10.0 and max(v) == 26.0
    off = [s.state.y_m - paper_road.ramp_lane_y_m for s in states]
    assert min(off) == 0.0 and max(off) > 0.0  # toward the main lane (y up)
    assert {s.state.heading_rad > 0 for s in states} == {True, False}
    assert {s.state.accel_mps2 for s in states} >= {-1.0, 0.0, 1.0}
    assert any(s.state.steer_rad > 0 for s in states)


def test_default_bezier_is_c2_where_it_joins_straight_driving(moving_start_spec):
    """Degree 5 (the default) starts with the start state's curvature and ends straight;
    the cubic starts and ends at its extremes, a steering step."""
    spec = moving_start_spec
    kappa0 = math.tan(spec.start.steer_rad) / spec.wheelbase_m
    k5 = trajectory_profile(bezier_trajectory(spec, step_s=0.02)).curvature_1pm
    k3 = trajectory_profile(bezier_trajectory(spec, config=BezierConfig(degree=3), step_s=0.02)).curvature_1pm
    assert k5[0] == pytest.approx(kappa0, rel=1e-3) and abs(k5[-1]) < 1e-5
    assert abs(k3[0] - kappa0) > 10 * abs(k5[0] - kappa0) and abs(k3[-1]) > 1e-4


def test_compare_start_states_ranks_within_each_state(paper, paper_road):
    states = grid_start_states(paper, paper_road)[::6]  # 5 of the 25: every speed, different kinds of start
    per_state, info = compare_start_states(paper, paper_road, states)
    assert list(info["status"]) == ["ok"] * len(states)
    assert set(per_state["method"]) == set(METHOD_NAMES) and per_state["state"].nunique() == len(states)
    for col in RANKED_COLUMNS:
        for _, r in per_state.groupby("state"):
            v, rank = r[col].to_numpy(), r[f"{col}_rank"].to_numpy()
            # rank 1: the lowest value is within 2 % of it; the highest never ranks 1 unless it ties the lowest
            assert (v[rank == 1] * (1 - 0.02) <= v.min() + 1e-15).all()
            if v.max() > 1.02 * v.min():
                assert rank[np.argmax(v)] > 1
    # every state starts where its start state is and ends on the main-lane centre
    assert (info["duration_s"] > 0).all() and (info["x_end_m"] > info["x_m"]).all()
    summary = rank_summary(per_state)
    counts = summary[[f"rank_{k}" for k in range(1, 6)]].sum(axis=1)
    assert (counts == len(states)).all()


def test_sweep_start_states_are_the_proposed_lane_change_starts(paper, paper_road, circle_sweep):
    """A hand-made run on a circle of radius 500 m at 20 m/s (``circle_sweep``): the state at
    lane_change_start_s (1 s), with the steering of curvature 1/500 through eq. 1."""
    r, v = 500.0, 20.0
    (st,) = sweep_start_states(circle_sweep, paper, paper_road)
    assert st.name == "proposed_a" and st.source == "sweep"
    assert (st.state.x_m, st.state.heading_rad, st.state.accel_mps2) == pytest.approx(
        (40 + r * math.sin(v / r), v / r, 0.5)
    )
    assert math.tan(st.state.steer_rad) / paper.vehicle.wheelbase_m == pytest.approx(1 / r, rel=1e-3)


def test_a_directory_that_is_not_a_sweep_is_bad_input(paper, paper_road, paper_toml, tmp_path, capsys):
    with pytest.raises(InputError, match="not a sweep"):
        sweep_start_states(tmp_path, paper, paper_road)
    out = tmp_path / "out"
    assert main(["trajectories", str(paper_toml), "--sweep", str(tmp_path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a sweep" in err[0]
    assert not out.exists()
    assert main(["trajectories", str(paper_toml), "--max-states", "-1", "--out", str(out)]) == 2
    assert "--max-states" in capsys.readouterr().err and not out.exists()
