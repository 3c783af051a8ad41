"""Every run starts: when SUMO refuses to insert the FV or the RV, room is made, recorded, and
the three are placed exactly where the scenario says (controller/run/placement.py).

The cases are ones SUMO refused at the highest flows the project supports (main 1800 veh/h,
ramp 800 veh/h): a ramp vehicle changing into the main lane in front of the FV during the
insertion step, and a platoon whose members wait for insertion on the FV's edge.
"""

from __future__ import annotations

import pandas as pd
import pytest

from controller.config import load_scenario
from controller.run.loop import run_to_dir
from controller.run.spec import RunSpec
from controller.sweep.stress import STRESS_DIR

DENSE = ["demand.main_veh_per_h=1800", "demand.ramp_veh_per_h=800", "run.max_duration_s=1.0"]


@pytest.mark.parametrize(
    "scenario, distance, seed",
    [
        ("paper", 5.0, 1),  # a ramp vehicle cuts in front of the FV as it is inserted
        ("paper", 15.0, 4),
        ("stress/no_gap", -15.0, 1),  # platoon members wait on the FV's edge
        ("stress/combined", -5.0, 0),
    ],
)
def test_a_refused_insertion_makes_room_and_places_exactly(root, tmp_path, scenario, distance, seed):
    path = root / "scenarios" / f"{scenario}.toml" if scenario == "paper" else STRESS_DIR / f"{scenario[7:]}.toml"
    sc = load_scenario(path, DENSE)
    runs = []
    for name in ("a", "b"):
        out = tmp_path / name
        summary = run_to_dir(sc, RunSpec(distance_m=distance, seed=seed, method="sumo"), out)
        assert summary["status"] == "ok"
        runs.append((pd.read_parquet(out / "steps.parquet"), pd.read_parquet(out / "events.parquet")))
    (steps, events), (steps_b, events_b) = runs
    room = events[events["kind"] == "make_room"]
    assert len(room) >= 1 and (room["t_rel_s"] == 0.0).all()
    assert room["detail"].str.contains("SUMO refused fv; removed ").all()
    first = steps.iloc[0]
    assert first["t_rel_s"] == 0.0
    where = (sc.av.start_x_m, sc.av.start_x_m + distance, sc.av.start_x_m - sc.av.rv_gap_m)
    assert (first["av_x_m"], first["fv_x_m"], first["rv_x_m"]) == pytest.approx(where, abs=1e-9)
    assert first["time_s"] > sc.run.warmup_s + sc.run.step_s  # placed again one step later per attempt
    # the room is made from the simulation's state alone: the same seed gives the same run
    pd.testing.assert_frame_equal(steps, steps_b)
    pd.testing.assert_frame_equal(events, events_b)
