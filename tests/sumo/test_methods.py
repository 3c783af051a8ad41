"""The driving methods in real SUMO: the baselines complete the paper scenario; the proposed method's
driven motion keeps the limits, it merges without stopping and its decision depends on the traffic."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from analysis.load import av_start_sumo_time_s
from analysis.metrics import comfort_metrics
from analysis.sumo_xml import read_fcd
from controller.cli import main
from controller.methods.sumo_continuous import SumoLCMethod
from controller.run.loop import run_to_dir
from controller.run.spec import RunSpec


@pytest.mark.parametrize("method", ["apf", "sumo", "sumo_lc"])
def test_baseline_merges_at_distance_0_without_collision(quick, paper_road, tmp_path, method):
    s = run_to_dir(quick, RunSpec(distance_m=0.0, seed=0, method=method), tmp_path / method)
    assert s["merged"] is True and s["collisions"] == 0
    steps = pd.read_parquet(tmp_path / method / "steps.parquet")
    last = steps.iloc[-1]
    assert last["av_lane"] == 1 and last["av_y_m"] == pytest.approx(paper_road.main_lane_y_m, abs=0.05)
    assert json.loads((tmp_path / method / "summary.json").read_text())["method"] == method


def test_apf_respects_the_vehicle_limits(quick, tmp_path):
    run_to_dir(quick, RunSpec(distance_m=5.0, seed=1, method="apf"), tmp_path / "apf")
    st = pd.read_parquet(tmp_path / "apf" / "steps.parquet")
    v, dt = st["av_speed_mps"].to_numpy(), quick.run.step_s
    assert v.min() >= 0.0 and v.max() <= quick.vehicle.max_speed_mps
    a = np.diff(v) / dt
    assert a.max() <= quick.vehicle.max_accel_mps2 + 1e-6 and a.min() >= -quick.vehicle.max_decel_mps2 - 1e-6
    # the heading never exceeds the APF's own bound toward the target lane
    assert np.abs(st["av_heading_rad"]).max() <= quick.apf.max_heading_rad + 0.05


def test_apf_steers_within_the_actuator_rate_when_creeping_at_the_ramp_end(paper, tmp_path):
    """Paper scenario at -14 m, seed 5: the APF AV stops at the ramp end and creeps; unbounded, its
    heading controller asked for 5.5 rad/s of steering rate there."""
    run_to_dir(paper, RunSpec(distance_m=-14.0, seed=5, method="apf"), tmp_path)
    st = pd.read_parquet(tmp_path / "steps.parquet")
    assert st["av_speed_mps"].min() < 1.0  # it crept (the case the rate bound is about)
    assert st["av_steer_rate_radps"].abs().max() <= paper.tracking.max_steer_rate_radps + 1e-9


def test_sumo_lc_moves_the_av_sideways_over_its_duration_and_leaves_the_humans_alone(paper, tmp_path):
    """The same seed and distance with the one-step LC2013 (`sumo`) and the continuous one:
    the AV crosses at a constant lateral speed over 3.5 s instead of jumping; the humans'
    positions and speeds during the warm-up (before the AV exists) are the same to the
    last digit, and their lane changes still take one step."""
    road, dt = paper.road, paper.run.step_s
    width = road.main_lane_y_m - road.ramp_lane_y_m
    summary, steps, fcd = {}, {}, {}
    for method in ("sumo", "sumo_lc"):
        out = tmp_path / method
        summary[method] = run_to_dir(paper, RunSpec(distance_m=0.0, seed=0, method=method), out)
        steps[method] = pd.read_parquet(out / "steps.parquet")
        fcd[method] = read_fcd(out / "fcd.xml").assign(start_s=av_start_sumo_time_s(out, dt))
    assert summary["sumo"]["merged"] and summary["sumo_lc"]["merged"]

    jump = np.abs(np.diff(steps["sumo"]["av_y_m"]))
    assert jump.max() == pytest.approx(width, abs=1e-3) and summary["sumo"]["lane_change_duration_s"] == 0.0
    y = steps["sumo_lc"]["av_y_m"].to_numpy()
    dy = np.diff(y)
    duration = SumoLCMethod.lane_change_duration_s
    assert dy.min() >= -1e-9 and dy.max() <= width * dt / duration + 1e-6  # never back, never faster
    between = (y > road.ramp_lane_y_m + 1e-3) & (y < road.main_lane_y_m - 1e-3)
    assert between.sum() * dt >= 1.0
    assert between.sum() * dt == pytest.approx(duration, abs=dt + 1e-9)
    done = paper.planner.lateral_done_m
    assert summary["sumo_lc"]["lane_change_duration_s"] == pytest.approx(duration * (width - 2 * done) / width, abs=dt)

    cols = ["time_s", "vehicle_id", "x_m", "y_m", "speed_mps", "accel_mps2", "lane"]
    warm = {m: f.loc[f["time_s"] < f["start_s"], cols].reset_index(drop=True) for m, f in fcd.items()}
    pd.testing.assert_frame_equal(warm["sumo"], warm["sumo_lc"])
    humans = fcd["sumo_lc"][fcd["sumo_lc"]["vehicle_id"] != "av"].sort_values(["vehicle_id", "time_s"])
    on_main = humans["y_m"] > road.ramp_lane_y_m + 1e-3
    changed = on_main & ~on_main.groupby(humans["vehicle_id"]).shift(fill_value=True)
    assert changed.sum() >= 3  # humans did change lanes, in the warm-up and after
    # ... each in one step: no human is ever seen between the lane centres
    mid = humans[(humans["y_m"] > road.ramp_lane_y_m + 1e-3) & (humans["y_m"] < road.main_lane_y_m - 1e-3)]
    assert mid.empty, mid.head()


# -- the proposed method over a small real sweep ----------------------------------------------------
GRID = ["sweep.methods=['proposed']", "sweep.distances_m=[-12.0, -4.0, 4.0, 12.0]", "sweep.trials=2", "run.warmup_s=10"]


@pytest.fixture(scope="module")
def proposed_sweep(paper_toml, tmp_path_factory):
    out = tmp_path_factory.mktemp("proposed_sweep")
    args = ["sweep", str(paper_toml), "--out", str(out), "--workers", "2"]
    assert main([*args, *(a for kv in GRID for a in ("--set", kv))]) == 0
    runs = pd.read_parquet(out / "runs.parquet")
    steps = {r: pd.read_parquet(out / "runs" / r / "steps.parquet") for r in runs["run_id"]}
    return runs, steps


def _menger_lateral(x: np.ndarray, y: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Curvature of the circle through each three consecutive driven positions, and v^2 kappa."""
    a = np.hypot(np.diff(x)[:-1], np.diff(y)[:-1])
    b = np.hypot(np.diff(x)[1:], np.diff(y)[1:])
    c = np.hypot(x[2:] - x[:-2], y[2:] - y[:-2])
    cross = (x[1:-1] - x[:-2]) * (y[2:] - y[1:-1]) - (y[1:-1] - y[:-2]) * (x[2:] - x[1:-1])
    moving = (a > 1e-3) & (b > 1e-3)
    kappa = np.where(moving, 2.0 * np.abs(cross) / np.where(moving, a * b * c, 1.0), 0.0)
    v = 0.5 * (a + b) / dt
    return kappa, v * v * kappa


def test_proposed_drives_within_the_vehicle_limits(proposed_sweep, paper, paper_road):
    """What is driven (steps.parquet), not only what is planned, keeps the configured
    acceleration, lateral-acceleration and steering limits; the report's comfort numbers are
    the same v^2 kappa."""
    runs, steps = proposed_sweep
    veh, dt = paper.vehicle, paper.run.step_s
    kappa_max = math.tan(veh.max_steer_rad) / veh.wheelbase_m
    peaks = comfort_metrics(
        pd.concat([s.assign(run_id=r, method="proposed") for r, s in steps.items()]),
        step_s=dt,
        road_end_x_m=paper_road.main_length_m,
    ).set_index("run_id")
    for run_id, st in steps.items():
        st = st[st["av_x_m"] < paper_road.main_length_m - 1.0]  # SUMO stops the AV at its route's end
        v = st["av_speed_mps"].to_numpy()
        a = np.diff(v) / dt
        assert a.max() <= veh.max_accel_mps2 + 1e-6 and a.min() >= -veh.max_decel_mps2 - 1e-6, run_id
        acc = st["av_accel_mps2"].to_numpy()
        assert acc.max() <= veh.max_accel_mps2 + 1e-6 and acc.min() >= -veh.max_decel_mps2 - 1e-6, run_id
        kappa, lat = _menger_lateral(st["av_x_m"].to_numpy(), st["av_y_m"].to_numpy(), dt)
        # the planner checks its samples; between them, and for the 0.1 s sampling of the path, 1 %
        assert lat.max() <= 1.01 * veh.max_lat_accel_mps2, run_id
        assert kappa.max() <= 1.01 * kappa_max, run_id
        assert peaks.loc[run_id, "peak_lat_accel_mps2"] == pytest.approx(lat.max(), rel=1e-9)
    assert max(peaks["peak_lat_accel_mps2"]) > 0.5  # the lane changes are in there


def test_proposed_merges_without_stopping_and_decides_with_the_traffic(proposed_sweep):
    runs, _ = proposed_sweep
    assert (runs["status"] == "ok").all() and runs["merged"].all()
    assert not runs["stopped_on_ramp"].any() and (runs["av_caused_collisions"] == 0).all()
    t = runs["decision_time_s"].to_numpy(float)
    assert np.isfinite(t).all() and len(set(np.round(t, 6))) >= 3  # not one constant
    assert not np.allclose(t * 10.0, np.round(t * 10.0))  # interpolated, not on the 0.1 s grid
    assert (t <= runs["lane_change_start_s"].to_numpy(float)).all()
