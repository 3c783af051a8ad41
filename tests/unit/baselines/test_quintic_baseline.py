"""The quintic row is the planner's chosen candidate; the default spec and the command."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from controller.baselines.compare import RANKED_COLUMNS, default_spec, plan_spec, run_trajectories_command
from controller.baselines.quintic import quintic_trajectory
from controller.baselines.start_states import grid_start_states
from controller.cli import main


def test_default_spec_is_the_av_start_and_the_planner_choice(paper, paper_road):
    spec, quintic = plan_spec(paper, paper_road)
    assert spec == default_spec(paper, paper_road)
    s = spec.start
    assert (s.x_m, s.y_m, s.heading_rad, s.speed_mps) == (
        paper.av.start_x_m,
        paper_road.ramp_lane_y_m,
        0.0,
        paper.av.start_speed_mps,
    )
    assert spec.y_end_m == pytest.approx(paper_road.main_lane_y_m, abs=1e-9)
    assert spec.v_end_mps == pytest.approx(paper.planner.v_comfort_mps)
    assert paper.planner.d_min_m <= spec.x_end_m - s.x_m <= paper.planner.d_max_m
    assert paper.planner.t_min_s <= spec.duration_s <= paper.planner.t_max_s
    assert spec.x_end_m <= paper_road.ramp_length_m
    assert spec.wheelbase_m == paper.vehicle.wheelbase_m
    # Eq. 7 solved for the chosen (x_e, T) reproduces the planner's candidate.
    again = quintic_trajectory(spec, step_s=0.05)
    for name in ("t_s", "x_m", "y_m", "heading_rad", "speed_mps"):
        assert getattr(again, name) == pytest.approx(getattr(quintic, name), abs=1e-9), name
    assert quintic.solve_time_s > 0.0 and quintic.status.startswith("arrow cluster")


def test_run_trajectories_command_writes_the_table(paper, paper_road, tmp_path):
    states = grid_start_states(paper, paper_road)[:2]
    df, ranks = run_trajectories_command(paper, paper_road, tmp_path / "t", states=states)
    assert list(df["method"]) == ["quintic", "bezier", "bspline", "mpc", "nmpc"]
    assert set(ranks["metric"]) == set(RANKED_COLUMNS) and (ranks["states"] == 2).all()
    per_state = pd.read_parquet(tmp_path / "t" / "trajectory_states.parquet")
    assert list(dict.fromkeys(per_state["state"])) == [s.name for s in states]
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "t" / "trajectory_ranks.csv"), ranks, check_dtype=False)
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "t" / "trajectories.parquet"), df)
    samples = pd.read_parquet(tmp_path / "t" / "trajectory_samples.parquet")
    assert set(samples["method"]) == set(df["method"])
    assert df["duration_s"].to_numpy() == pytest.approx(np.full(5, default_spec(paper, paper_road).duration_s))


def test_cli_trajectories(paper_toml, circle_sweep, tmp_path, capsys):
    """With --sweep (one run: tests/slow has the 25-state grid without it)."""
    assert main(["trajectories", str(paper_toml), "--sweep", str(circle_sweep), "--out", str(tmp_path / "cli")]) == 0
    out = capsys.readouterr().out
    assert "nmpc" in out and "median_ratio_to_quintic" in out and (tmp_path / "cli" / "trajectories.csv").is_file()
    states = pd.read_parquet(tmp_path / "cli" / "start_states.parquet")
    assert list(states["state"]) == ["proposed_a"] and list(states["status"]) == ["ok"]


def test_cli_trajectories_without_a_feasible_plan_exits_1(paper_toml, tmp_path, capsys):
    # 3.5 m over 30 m needs a curvature of ~0.016 1/m, more than 0.03 rad of steering allows.
    args = ["--set", "planner.d_min_m=30.0", "--set", "planner.d_max_m=30.0", "--set", "vehicle.max_steer_rad=0.03"]
    assert main(["trajectories", str(paper_toml), "--out", str(tmp_path / "x"), *args]) == 1
    err = capsys.readouterr().err
    assert "no feasible candidate" in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()
