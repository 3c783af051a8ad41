"""The run summary from hand-made step rows (no SUMO): every per-run scalar equals its
definition on the rows (tests/oracles/run_reference.py); the same check on real runs is in
tests/sumo/test_loop.py and the slow sweeps."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from controller.config import load_scenario
from controller.run.contacts import Contact
from controller.run.spec import RunSpec
from controller.run.summary import SumoCollision, Timing, summarise
from controller.sumo.road import road_for
from tests.oracles.run_reference import Geometry, summary_mismatches

DT = 0.1
SC = load_scenario(Path(__file__).resolve().parents[2] / "scenarios" / "paper.toml")
ROAD = road_for(SC)
GEOMETRY = Geometry(ROAD.ramp_lane_y_m, ROAD.main_lane_y_m, ROAD.ramp_length_m, SC.planner.lateral_done_m)
TIMING = Timing(wall_s=1.0, sumo_s=0.5, controller_s=0.1, controller_median_us=1.0, controller_p95_us=2.0, steps=3)


def _steps(speed: np.ndarray, y: np.ndarray) -> pd.DataFrame:
    """Step rows of an AV with these speeds and lateral positions; the FV and RV drive at
    other speeds, so a summary taken from their columns is wrong."""
    t = np.round(np.arange(speed.size) * DT, 6)
    x = 40.0 + np.r_[0.0, np.cumsum(0.5 * (speed[1:] + speed[:-1]) * DT)]
    heading = np.r_[0.0, np.arctan2(np.diff(y), np.diff(x))]
    ttc_fv = np.where(t < 3.0, np.inf, 12.0 - t)  # finite from 3 s on, smallest at the end
    ttc_fv[::7] = np.nan  # FV out of range now and then
    ttc_rv = 4.0 + np.abs(t - 5.0)  # smallest at 5 s
    # tracking columns: no reference at the first step, the largest |error| a negative one
    lat_err = np.r_[np.nan, -0.05 * np.sin(t[1:])]
    steer = 0.01 * np.cos(t)
    return pd.DataFrame(
        {
            "av_accel_mps2": np.r_[0.0, np.diff(speed) / DT],
            "track_lat_err_m": lat_err,
            "track_heading_err_rad": 0.5 * lat_err,
            "av_steer_rad": steer,
            "av_steer_rate_radps": np.r_[0.0, np.diff(steer) / DT],
            "t_rel_s": t,
            "av_x_m": x,
            "av_y_m": y,
            "av_speed_mps": speed,
            "av_heading_rad": heading,
            "av_lane": np.where(y > -1.75, 1, 0),
            "fv_speed_mps": 25.0 + 2.0 * np.sin(t),
            "rv_speed_mps": 18.0 + t,
            "ttc_fv_s": ttc_fv,
            "ttc_rv_s": ttc_rv,
            "ttc_min_s": np.fmin(ttc_fv, ttc_rv),
            "ttc_min_id": np.where(np.fmin(ttc_fv, ttc_rv) == ttc_rv, "rv", "fv"),
            "ttc_main_ahead_s": np.full(speed.size, np.inf),  # nobody ahead on the main lane
            "ttc_main_behind_s": ttc_fv,  # the FV behind
        }
    )


def _summarise(steps: pd.DataFrame, *, events=(), contacts=(), sumo=()):
    return summarise(
        SC,
        ROAD,
        RunSpec(distance_m=0.0, seed=1),
        steps,
        decision_time_s=1.2,
        event_kinds=list(events),
        contacts=list(contacts),
        sumo_collisions=list(sumo),
        end_reason="road_end",
        timing=TIMING,
    )


def test_a_merge_summary_equals_its_steps():
    t = np.arange(91) * DT
    speed = 22.0 - 1.5 * np.minimum(t, 3.0) + 0.8 * np.maximum(t - 4.0, 0.0)  # 22 -> 17.5, then up to 21.5
    y = np.minimum(-3.5 + 0.6 * np.maximum(t - 2.0, 0.0), 0.0)  # 0.6 m/s sideways from 2 s
    steps = _steps(speed, y)
    s = _summarise(steps, events=["decision", "plan", "replan", "abort", "abort", "commit"])
    assert summary_mismatches(dataclasses.asdict(s), steps, GEOMETRY) == {}
    # the definitions by hand: 0.12 m off the ramp centre at 2.2 s, within 0.1 m of the main one at 7.7 s
    assert s.mean_speed_mps == pytest.approx(speed.mean()) and s.std_speed_mps == pytest.approx(speed.std())
    assert (s.lane_change_start_s, s.lane_change_end_s) == (2.2, 7.7)
    assert s.lane_change_duration_s == pytest.approx(5.5)
    assert s.merge_x_m == steps["av_x_m"].iloc[77]
    assert s.min_ttc_fv_s == pytest.approx(12.0 - 9.0) and s.ttc_fv_at_lane_change_start_s == math.inf
    assert s.min_ttc_rv_s == 4.0 and s.min_ttc_s == 3.0 and s.min_ttc_partner == "fv"
    assert (s.replans, s.aborts, s.commits) == (1, 2, 1)
    assert s.merged and not s.stopped_on_ramp and math.isnan(s.ramp_stop_x_m)
    assert s.ramp_overrun_m == 0.0 and s.duration_s == 9.0


def test_a_stop_on_the_ramp_summary_equals_its_steps():
    t = np.arange(101) * DT
    speed = np.clip(22.0 - 4.0 * t, 0.0, None) + np.clip(2.0 * (t - 7.0), 0.0, None)  # stands from 5.5 s to 7 s
    steps = _steps(speed, np.full(t.size, -3.5))
    s = _summarise(steps)
    assert summary_mismatches(dataclasses.asdict(s), steps, GEOMETRY) == {}
    first_stop = int(np.flatnonzero(speed < 0.1)[0])
    assert s.stopped_on_ramp and s.ramp_stop_x_m == steps["av_x_m"].iloc[first_stop]
    assert s.ramp_stop_room_m == pytest.approx(ROAD.ramp_length_m - s.ramp_stop_x_m)
    assert math.isnan(s.lane_change_start_s) and math.isnan(s.merge_x_m) and not s.merged


def test_collisions_are_counted_per_partner_and_attributed():
    t = np.arange(91) * DT
    steps = _steps(np.full(t.size, 22.0), np.minimum(-3.5 + 0.6 * np.maximum(t - 2.0, 0.0), 0.0))
    contacts = [Contact(3.0, "fv", "av_sideswipe"), Contact(4.0, "rv", "rear_ended_by_other")]
    sumo = [SumoCollision(3.1, "fv", "av", "collision"), SumoCollision(5.0, "av", "x.1", "collision")]
    s = _summarise(steps, contacts=contacts, sumo=sumo)
    assert (s.project_collisions, s.sumo_collisions, s.collisions) == (2, 2, 2)
    assert s.collision_partners == ["fv", "rv", "x.1"]
    assert (s.av_caused_collisions, s.other_caused_collisions, s.sumo_av_collider) == (2, 1, 1)  # fv, x.1 / rv
    assert s.contact_kinds == ["av_sideswipe", "rear_ended_by_other"] and not s.merged
