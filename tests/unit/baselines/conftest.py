"""Lane-change specs shared by the trajectory-baseline tests (no SUMO, no planner)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from controller.baselines.common import LaneChangeSpec, VehicleLimits
from controller.config import VehicleConfig
from controller.domain.state import VehicleState


@pytest.fixture
def spec() -> LaneChangeSpec:
    """A paper-like merge: ramp centre to main centre over 70 m in 3 s, 22 -> 24 m/s."""
    return LaneChangeSpec(
        start=VehicleState(x_m=40.0, y_m=-3.5, heading_rad=0.0, speed_mps=22.0),
        x_end_m=110.0,
        duration_s=3.0,
        y_end_m=0.0,
        v_end_mps=24.0,
        wheelbase_m=2.7,
        limits=VehicleLimits.from_vehicle_config(VehicleConfig()),
    )


@pytest.fixture
def moving_start_spec(spec: LaneChangeSpec) -> LaneChangeSpec:
    """The same lane change begun mid-manoeuvre: heading, steering and acceleration nonzero."""
    start = VehicleState(x_m=40.0, y_m=-3.3, heading_rad=0.03, speed_mps=21.0, accel_mps2=0.8, steer_rad=0.004)
    return dataclasses.replace(spec, start=start)


@pytest.fixture
def circle_sweep(tmp_path: Path) -> Path:
    """A sweep directory with one proposed run on a circle of radius 500 m at 20 m/s,
    accelerating at 0.5 m/s^2 (as recorded), whose lane change starts at 1 s; and an APF run."""
    t = np.arange(0, 2.0, 0.1)
    r, v = 500.0, 20.0
    phi = v * t / r
    steps = pd.DataFrame(
        {
            "t_rel_s": t,
            "av_x_m": 40 + r * np.sin(phi),
            "av_y_m": -3.5 + r * (1 - np.cos(phi)),
            "av_heading_rad": phi,
            "av_speed_mps": v,
            "av_accel_mps2": 0.5,
        }
    )
    root = tmp_path / "sweep"
    (root / "runs" / "proposed_a").mkdir(parents=True)
    steps.to_parquet(root / "runs" / "proposed_a" / "steps.parquet")
    pd.DataFrame(
        {
            "run_id": ["proposed_a", "apf_a"],
            "method": ["proposed", "apf"],
            "status": "ok",
            "distance_m": 0.0,
            "seed": 0,
            "lane_change_start_s": [1.0, 0.3],
        }
    ).to_parquet(root / "runs.parquet")
    return root
