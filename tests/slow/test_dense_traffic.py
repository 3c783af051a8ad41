"""Every run starts at the densest traffic the project supports (main 1800 veh/h, ramp 800
veh/h), with and without the stress settings, anywhere the FV fits on the main lane.

Before room was made after a refusal, 26 of these 75 runs failed with "SUMO could not insert
fv"; the single refusals are in tests/sumo/test_placement.py.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from controller.config import load_scenario
from controller.sweep.runner import SweepOptions, run_sweep
from controller.sweep.stress import STRESS_DIR

GRID = [
    "demand.main_veh_per_h=1800",
    "demand.ramp_veh_per_h=800",
    "run.max_duration_s=1.0",
    "sweep.methods=['sumo']",
    "sweep.distances_m=[-15.0, 0.0, 5.0, 15.0, 150.0]",
    "sweep.trials=5",
]


@pytest.mark.parametrize("scenario", ["paper", "combined", "no_gap"])
def test_every_run_starts_in_dense_traffic(root: Path, tmp_path: Path, scenario: str) -> None:
    path = root / "scenarios" / "paper.toml" if scenario == "paper" else STRESS_DIR / f"{scenario}.toml"
    sc = load_scenario(path, GRID)
    result = run_sweep(sc, SweepOptions(out_dir=tmp_path / scenario, workers=2, progress=False))
    runs = pd.read_parquet(tmp_path / scenario / "runs.parquet")
    assert (result.n_ok, result.n_failed) == (25, 0), runs.loc[runs["status"] != "ok", "error"].tolist()
    kinds = pd.concat(pd.read_parquet(d / "events.parquet") for d in (tmp_path / scenario / "runs").iterdir())
    assert (kinds["kind"] == "make_room").any()  # the grid does reach the refusals
