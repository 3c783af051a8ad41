"""The co-simulation loop in real SUMO (libsumo): placement, merge, physics, the summary and
the unsatisfactory levels against the steps, reproducibility.

Runs at distance 0 (seeds 3, 3 and 4) and, so that a placement or heading error shows, with
the FV 10 m ahead of and 10 m behind the AV."""

from __future__ import annotations

import importlib.metadata
import json
import math
import re
import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest

from analysis.sumo_xml import read_fcd
from controller.run.loop import run_to_dir
from controller.run.spec import RunSpec
from controller.run.summary import summary_columns
from controller.sumo.tools import sumo_version
from tests.oracles.run_reference import missing_outputs, physics_violations, run_summary_mismatches

DISTANCES = {"a": 0.0, "b": 0.0, "c": 0.0, "ahead": 10.0, "behind": -10.0}
SEEDS = {"a": 3, "b": 3, "c": 4, "ahead": 3, "behind": 3}
PLACED = ("behind", "a", "ahead")  # one run per distance


@pytest.fixture(scope="module")
def runs(quick, tmp_path_factory):
    base = tmp_path_factory.mktemp("loop")
    out = {}
    for key, distance in DISTANCES.items():
        d = base / key
        run_to_dir(quick, RunSpec(distance_m=distance, seed=SEEDS[key]), d)
        out[key] = d
    return out


def _steps(d) -> pd.DataFrame:
    return pd.read_parquet(d / "steps.parquet")


def test_merges_without_collision(runs):
    s = json.loads((runs["a"] / "summary.json").read_text())
    assert s["merged"] is True and s["collisions"] == 0
    assert s["sumo_collisions"] == 0 and s["project_collisions"] == 0
    assert 0 < s["decision_time_s"] <= s["lane_change_start_s"] < s["lane_change_end_s"]
    assert s["scenario_sha256"] and s["package_version"]
    # the SUMO that ran, as the installed package reports it: no version is pinned here
    assert s["sumo_version"] == sumo_version() == importlib.metadata.version("eclipse-sumo")
    assert re.fullmatch(r"\d+(\.\d+)+", s["sumo_version"]), s["sumo_version"]
    col = ET.parse(runs["a"] / "collisions.xml").getroot()
    assert [c for c in col.iter("collision") if "av" in (c.get("collider"), c.get("victim"))] == []


def test_av_ends_on_main_lane_centre(runs, paper_road):
    st = _steps(runs["a"])
    last = st.iloc[-1]
    assert last["av_y_m"] == pytest.approx(paper_road.main_lane_y_m, abs=1e-6)
    assert last["av_lane"] == 1 and last["phase"] == "main"
    assert last["av_x_m"] >= paper_road.main_length_m - 4.0


def test_reported_speed_equals_commanded(runs):
    st = _steps(runs["a"])
    np.testing.assert_allclose(st["av_speed_mps"], st["cmd_speed_mps"], rtol=0, atol=1e-9)


@pytest.mark.parametrize("key", list(DISTANCES))
def test_motion_is_physical(runs, quick, key):
    """Speed and its changes within the limits, displacement the trapezoid of the speeds (no
    teleports), sideways motion along the heading (tests/oracles/run_reference.py)."""
    assert physics_violations(_steps(runs[key]), quick.to_dict()) == []


@pytest.mark.parametrize("key", PLACED)
def test_the_av_fv_and_rv_start_where_the_scenario_puts_them(runs, quick, key):
    """At the AV's start (t_rel_s = 0), in steps.parquet and in SUMO's own FCD: the AV at its
    start x on the ramp-lane centre, the FV ``distance`` ahead of it on the main-lane centre,
    the RV ``av.rv_gap_m`` behind it on the ramp; each at its scenario speed, heading east."""
    av, road, distance = quick.av, quick.road, DISTANCES[key]
    expected = {
        "av": (av.start_x_m, road.ramp_lane_y_m, av.start_speed_mps),
        "fv": (av.start_x_m + distance, road.main_lane_y_m, av.fv_speed_mps),
        "rv": (av.start_x_m - av.rv_gap_m, road.ramp_lane_y_m, av.rv_speed_mps),
    }
    first = _steps(runs[key]).iloc[0]
    assert first["t_rel_s"] == 0.0 and first["av_heading_rad"] == 0.0
    for vid, (x, y, v) in expected.items():
        got = (first[f"{vid}_x_m"], first[f"{vid}_y_m"], first[f"{vid}_speed_mps"])
        assert got == pytest.approx((x, y, v), abs=1e-9), vid
    fcd = read_fcd(runs[key] / "fcd.xml")
    t0 = fcd.loc[fcd["vehicle_id"] == "av", "time_s"].min()
    at_start = fcd[fcd["time_s"] == t0].set_index("vehicle_id")
    for vid, (x, y, v) in expected.items():
        row = at_start.loc[vid]
        assert (row["x_m"], row["y_m"], row["speed_mps"]) == pytest.approx((x, y, v), abs=1e-3), vid
        assert row["angle_deg"] == pytest.approx(90.0, abs=1e-3), vid  # SUMO's navigational angle: east


@pytest.mark.parametrize("key", PLACED)
def test_sumo_reports_the_heading_of_the_path(runs, key):
    """The angle moveToXY gives SUMO is the direction the AV moves in: SUMO's FCD angle
    (navigational degrees: 0 north, clockwise) against the direction of each step's
    displacement, during the lane change too."""
    fcd = read_fcd(runs[key] / "fcd.xml")
    av = fcd[fcd["vehicle_id"] == "av"].sort_values("time_s")
    dx, dy = np.diff(av["x_m"]), np.diff(av["y_m"])
    moving = np.hypot(dx, dy) > 0.05
    travel_deg = np.degrees(np.arctan2(dx, dy))  # east of north
    angle = av["angle_deg"].to_numpy()[1:]
    assert np.abs(angle - 90.0).max() > 2.0  # the lane change turns the AV
    assert np.abs(angle - travel_deg)[moving].max() < 1.0


def test_same_seed_identical_steps(runs):
    assert (runs["a"] / "steps.parquet").read_bytes() == (runs["b"] / "steps.parquet").read_bytes()

    def body(path):  # SUMO stamps the file with the time it was written
        text = path.read_text()
        return text[text.index("<fcd-export") :]

    assert body(runs["a"] / "fcd.xml") == body(runs["b"] / "fcd.xml")


def test_other_seed_changes_background_traffic(runs):
    def background(d):
        root = ET.parse(d / "tripinfo.xml").getroot()
        return sorted(
            (t.get("id"), t.get("depart"), t.get("arrival"))
            for t in root.iter("tripinfo")
            if t.get("id") not in ("av", "fv", "rv")
        )

    assert background(runs["a"]) != background(runs["c"])


def test_outputs_present(runs):
    assert missing_outputs(runs["a"], "collisions.xml", "candidates.parquet") == []
    st = _steps(runs["a"])
    for col in (
        "time_s",
        "av_x_m",
        "av_y_m",
        "av_speed_mps",
        "av_accel_mps2",
        "av_heading_rad",
        "av_lane",
        "phase",
        "c_av_s",
        "c_vir_s",
        "fv_x_m",
        "fv_speed_mps",
        "rv_x_m",
        "rv_speed_mps",
        "ttc_fv_s",
    ):
        assert col in st.columns, col
    # fcd precision: at least 3 decimals on positions
    text = (runs["a"] / "fcd.xml").read_text()
    assert any(len(tok.split(".")[1].rstrip('"')) >= 3 for tok in text.split('x="')[1:20])


def test_summary_keys_are_the_declared_schema(runs):
    """summary.json holds exactly summary_columns(): RunSummary's fields with ``timing``
    flattened to ``timing_<key>``, and every perturbation's fields, nothing else."""
    s = json.loads((runs["a"] / "summary.json").read_text())
    assert isinstance(s["timing"], dict) and s["timing"]
    flat = [k for k in s if k != "timing"] + [f"timing_{k}" for k in s["timing"]]
    assert len(flat) == len(set(flat))
    assert set(flat) == set(summary_columns())


def test_ttc_to_the_target_lane_and_over_the_lane_change(paper, tmp_path):
    """No background traffic, the FV 12 m behind on the main lane and faster (25 m/s): while
    the RV is still on the ramp the FV is the only main-lane vehicle, so the TTC to the
    main lane behind is the TTC to the FV and none is ahead; the summary's lane-change
    TTCs are the per-step minima at the start and over [start, end]."""
    sc = paper.with_values({"demand.main_veh_per_h": 0.0, "demand.ramp_veh_per_h": 0.0, "av.fv_speed_mps": 25.0})
    s = run_to_dir(sc, RunSpec(distance_m=-12.0, seed=0, method="sumo_lc"), tmp_path / "r")
    st = pd.read_parquet(tmp_path / "r" / "steps.parquet")
    assert (st["ttc_main_ahead_s"] >= st["ttc_min_s"]).all() and (st["ttc_main_behind_s"] >= st["ttc_min_s"]).all()
    alone = st[(st["rv_y_m"] < -1.75) & (st["fv_x_m"] <= st["av_x_m"])]
    assert len(alone) > 10
    assert alone["ttc_main_behind_s"].to_numpy() == pytest.approx(alone["ttc_fv_s"].to_numpy())
    assert np.isinf(alone["ttc_main_ahead_s"]).all()
    window = st[(st["t_rel_s"] >= s["lane_change_start_s"]) & (st["t_rel_s"] <= s["lane_change_end_s"])]
    finite = window["ttc_min_s"][np.isfinite(window["ttc_min_s"])]
    assert len(finite) > 0  # the RV, merging behind the AV, closes in: a finite minimum to check
    assert s["min_ttc_lane_change_s"] == pytest.approx(finite.min())
    assert s["min_ttc_lane_change_partner"] == window.loc[finite.idxmin(), "ttc_min_id"]
    assert s["min_ttc_main_behind_lane_change_s"] == pytest.approx(window["ttc_main_behind_s"].min())
    start = st[st["t_rel_s"] == s["lane_change_start_s"]].iloc[0]
    got = s["ttc_at_lane_change_start_s"]
    assert (math.inf if got is None else got) == start["ttc_min_s"]  # summary.json: inf is null


@pytest.mark.parametrize("key", list(DISTANCES))
def test_summary_equals_the_steps(runs, key):
    """Mean and std of the AV's speed, lane-change times, merge position, TTCs, stop: each
    summary.json value recomputed from steps.parquet (tests/oracles/run_reference.py)."""
    assert run_summary_mismatches(runs[key]) == {}


@pytest.mark.parametrize("key", PLACED)
def test_unsatisfactory_levels_follow_eq_3_and_reset_at_the_merge(runs, quick, key):
    """C_AV in steps.parquet is eq. 3 integrated with the trapezoid rule over the samples before
    (in the ramp and abort phases, with the AV's speed; a row holds the sums before its own
    sample, and the first sample only starts them); the decision time is where C_AV, linear
    between two samples, reaches the threshold (when the gain condition holds there), not a
    multiple of the step; after the merge event C_AV and C_vir are 0."""
    st, events = _steps(runs[key]), pd.read_parquet(runs[key] / "events.parquet")
    v_des = quick.av.desired_speed_mps
    t_merge = events.loc[events["kind"] == "merge", "t_rel_s"].iloc[0]
    before = st[st["t_rel_s"] < t_merge - 1e-9]
    expected, c, last = [], 0.0, None
    for t, v, phase in before[["t_rel_s", "av_speed_mps", "phase"]].itertuples(index=False):
        expected.append(c)
        if phase in ("ramp", "abort"):
            if last is not None:
                c += (1.0 - 0.5 * (last[1] + v) / v_des) * (t - last[0])
            last = (t, v)
    np.testing.assert_allclose(before["c_av_s"], expected, rtol=0, atol=1e-12)
    c_av, c_vir, t = (before[k].to_numpy(float) for k in ("c_av_s", "c_vir_s", "t_rel_s"))
    k = int(np.flatnonzero(c_av >= quick.decision.threshold_s)[0])  # row k: the sums after sample k - 1
    f = (quick.decision.threshold_s - c_av[k - 1]) / (c_av[k] - c_av[k - 1])
    crossing = t[k - 2] + f * (t[k - 1] - t[k - 2])
    decided = json.loads((runs[key] / "summary.json").read_text())["decision_time_s"]
    gain = c_av[k - 1 : k + 1] - c_vir[k - 1 : k + 1] - quick.decision.gain_threshold_s
    if (gain >= 0.0).all():
        assert decided == pytest.approx(crossing, abs=1e-9)
    else:
        assert decided >= crossing - 1e-9
    assert not np.isclose(decided * 10.0, round(decided * 10.0), atol=1e-6)  # not on the step grid
    assert before["c_av_s"].iloc[-1] > quick.decision.threshold_s
    after = st[st["t_rel_s"] >= t_merge - 1e-9]
    assert len(after) > 5 and (after["c_av_s"] == 0.0).all() and (after["c_vir_s"] == 0.0).all()
