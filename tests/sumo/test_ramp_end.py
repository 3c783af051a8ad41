"""No ramp-end stall, in real SUMO: the combined stress scenario's runs in which the proposed AV
used to stand for good where no merge from a stop can be driven (170-172.4 m of the 180 m ramp,
after an abort with no way back) now merge: it creeps out from where it stands, or, where lane
keeping would have stopped it too late, it keeps its committed path and waits on it.
Every place the AV stands in the ramp lane has a drivable merge (the planner's own checks)."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from controller.config import load_scenario
from controller.domain.state import Lane, Neighbour, Snapshot, VehicleState
from controller.methods.proposed import ProposedMethod
from controller.run.loop import run_to_dir
from controller.run.spec import RunSpec
from controller.sumo.road import road_for

# (distance, seed): on 7f9ac7a each stood until the run's 40 s timeout at the x given
STALLED = {(-10.0, 1): 172.13, (0.0, 2): 170.16, (10.0, 2): 172.35}
# lane keeping within the steering rate stops these past 167 m, where no 5 m/s merge fits: they creep out
CREEP = {(1.0, 1): 172.8, (2.0, 3): 172.9}
HOLD = (6.0, 2)  # committed, then a follower it would cut in front of: it holds on its path
# after a commit, a replan from the turned state dipped toward the ramp side past the ramp end
# (41.7 m of ramp overrun when plans were kept within both lanes at every x)
PAST_END = (10.0, 8)


@pytest.fixture(scope="module")
def combined(root: Path):
    return load_scenario(root / "scenarios" / "stress" / "combined.toml")


@pytest.fixture(scope="module")
def runs(combined, tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[float, int], Path]:
    base = tmp_path_factory.mktemp("ramp_end")
    out = {}
    for distance, seed in [*STALLED, *CREEP, HOLD, PAST_END]:
        d = base / f"d{distance:+.0f}_s{seed}"
        run_to_dir(combined, RunSpec(distance_m=distance, seed=seed, method="proposed"), d)
        out[distance, seed] = d
    return out


def _has_merge_from(method: ProposedMethod, road, row: pd.Series) -> bool:
    av = VehicleState(x_m=row.av_x_m, y_m=row.av_y_m, heading_rad=row.av_heading_rad, speed_mps=0.0)
    method.state = av
    snap = Snapshot(0.0, 0.0, av, Lane.RAMP, 4.5, 2.0, fv=None, rv=None, neighbours=tuple[Neighbour, ...]())
    return method._plan(snap, road.main_lane_y_m, road.ramp_length_m - 0.5 * method.sc.vehicle.width_m).ok


@pytest.mark.parametrize("key", [*STALLED, *CREEP, HOLD, PAST_END])
def test_the_av_that_stood_for_good_merges(runs, key):
    s = json.loads((runs[key] / "summary.json").read_text())
    assert s["merged"] and s["end_reason"] == "road_end"
    assert s["collisions"] == 0 and s["av_caused_collisions"] == 0


def test_where_the_av_stands_a_merge_can_be_driven(runs, combined):
    road = road_for(combined)
    method = ProposedMethod(combined, road)
    stood_past_fast_merges = 0
    for d in runs.values():
        steps = pd.read_parquet(d / "steps.parquet")
        standing = steps[(steps.av_speed_mps < 0.1) & (steps.av_y_m < road.lane_line_y_m)]
        for _, row in standing.drop_duplicates(["av_x_m", "av_y_m"]).iterrows():
            assert _has_merge_from(method, road, row), (d.name, row.t_rel_s, row.av_x_m)
        # past 167 m no end speed of 5 m/s can be driven from a stop (docs/traffic.md)
        stood_past_fast_merges += bool((standing.av_x_m > 167.0).any())
    assert stood_past_fast_merges >= len(CREEP)  # the runs that creep out


def test_a_committed_av_that_lane_keeping_would_strand_waits_on_its_path(runs):
    events = pd.read_parquet(runs[HOLD] / "events.parquet")
    kinds = events.kind.tolist()
    # committed (body over the line), then a follower it would cut in front of: lane keeping would
    # stop it where no merge is left; it brakes on its path instead, and merges from there
    assert "commit" in kinds and "hold" in kinds
    assert "abort" not in kinds[kinds.index("commit") :] and kinds[-1] == "merge"


def test_a_held_av_gives_way_to_lane_keeping_where_the_follower_could_not_pass(root: Path, tmp_path: Path):
    """fv_brake at +10 m, seed 3: committed, then a follower it would cut in front of; braking on
    its path would stop its body farther over the lane line than the follower's spare width
    (``ProposedMethod._leaves_room``), so it keeps its lane instead, and merges later. With the hold
    alone (fv_brake +7 m, seed 3, before lane keeping kept the steering rate) the FV touched it."""
    sc = load_scenario(root / "scenarios" / "stress" / "fv_brake.toml")
    run_to_dir(sc, RunSpec(distance_m=10.0, seed=3, method="proposed"), tmp_path)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["collisions"] == 0 and s["av_caused_collisions"] == 0 and s["merged"]
    kinds = pd.read_parquet(tmp_path / "events.parquet").kind.tolist()
    assert "commit" in kinds and kinds[kinds.index("commit") + 1] == "abort"


def test_what_is_driven_keeps_the_steering_rate(runs, combined):
    """Aborts, lane keeping, commits and replans from the measured state: the executed steering
    (steps.parquet) never changes faster than tracking.max_steer_rate_radps (6.5 rad/s on d36abeb,
    the step lane keeping began)."""
    rate = combined.tracking.max_steer_rate_radps
    for d in runs.values():
        steps = pd.read_parquet(d / "steps.parquet")
        assert steps.av_steer_rate_radps.abs().max() <= rate + 1e-9, d.name


def test_no_body_corner_runs_past_the_ramp_end_on_the_ramp_side(runs):
    """Past the ramp end only the main lane exists: a plan that leaves it there is not admissible."""
    for d in runs.values():
        assert json.loads((d / "summary.json").read_text())["ramp_overrun_m"] == 0.0, d.name
