"""``rampctl trajectories`` without a sweep: every one of the 25 grid start states gives a
lane change all five methods solve, and each method takes each rank a whole number of times."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from controller.baselines.compare import METHOD_NAMES, RANKED_COLUMNS
from controller.cli import main


def test_the_grid_compares_every_start_state(paper_toml: Path, tmp_path: Path) -> None:
    assert main(["trajectories", str(paper_toml), "--out", str(tmp_path)]) == 0
    states = pd.read_parquet(tmp_path / "start_states.parquet")
    assert len(states) == 25 and (states["source"] == "grid").all()
    assert (states["status"] == "ok").all(), states.loc[states["status"] != "ok", ["state", "status"]]
    assert states["speed_mps"].min() == 10.0 and states["speed_mps"].max() == 26.0
    per_state = pd.read_parquet(tmp_path / "trajectory_states.parquet")
    assert len(per_state) == 25 * len(METHOD_NAMES)
    ranks = pd.read_csv(tmp_path / "trajectory_ranks.csv")
    assert set(ranks["metric"]) == set(RANKED_COLUMNS)
    counts = ranks[[f"rank_{k}" for k in range(1, len(METHOD_NAMES) + 1)]].sum(axis=1)
    assert (counts == 25).all()
    for col in RANKED_COLUMNS:  # in every state some method is rank 1
        assert (per_state.groupby("state")[f"{col}_rank"].min() == 1).all()
