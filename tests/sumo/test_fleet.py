"""The traffic experiment in real SUMO: a fleet of AVs in low flows, 60 s warm-up and a 240 s window.

Every number of the summary is recomputed here from SUMO's own files with the standard
library's XML parser (not with controller.sumo.measure), and the AVs' motion is checked
against the commands, as tests/sumo/test_loop.py does for the paper's single AV.
"""

from __future__ import annotations

import json
import math
import re
import statistics
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from controller.config import Scenario, load_scenario
from controller.domain.state import Lane
from controller.run.loop import run_to_dir
from controller.run.spec import RunSpec
from controller.run.summary import summary_columns
from tests.oracles.run_reference import missing_outputs

WARMUP_S, MEASURE_S = 60.0, 240.0
SETTINGS = [
    f"run.warmup_s={WARMUP_S}",
    f"run.measure_s={MEASURE_S}",
    "demand.main_veh_per_h=600.0",
    "demand.ramp_veh_per_h=300.0",
    "fleet.av_share=0.5",
]


@pytest.fixture(scope="module")
def traffic(root: Path) -> Scenario:
    return load_scenario(root / "scenarios" / "traffic.toml", SETTINGS)


@pytest.fixture(scope="module")
def runs(traffic: Scenario, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("fleet")
    out = {}
    for key, seed, method in (("a", 2, "proposed"), ("b", 2, "proposed"), ("sumo", 2, "sumo"), ("apf", 3, "apf")):
        run_to_dir(traffic, RunSpec(distance_m=0.0, seed=seed, method=method), base / key)
        out[key] = base / key
    return out


def _summary(d: Path) -> dict:
    return json.loads((d / "summary.json").read_text())


def _window(begin: float, end: float) -> bool:
    return begin >= WARMUP_S - 1e-6 and end <= WARMUP_S + MEASURE_S + 1e-6


def test_outputs_and_schema(runs: dict[str, Path]) -> None:
    more = ("avs.parquet", "contacts.parquet", "step_timing.parquet", "measure.add.xml")
    detectors = ("loops.xml", "e2.xml", "edgedata.xml", "lanedata.xml", "edge_emissions.xml")
    assert missing_outputs(runs["a"], *more, *detectors) == []
    s = _summary(runs["a"])
    flat = [k for k in s if k != "timing"] + [f"timing_{k}" for k in s["timing"]]
    assert set(flat) == set(summary_columns())
    assert s["experiment"] == "traffic" and s["end_reason"] == "window_end"


def test_av_ids_rows_and_per_av_table(runs: dict[str, Path]) -> None:
    steps = pd.read_parquet(runs["a"] / "steps.parquet")
    avs = pd.read_parquet(runs["a"] / "avs.parquet")
    assert len(avs) >= 10
    assert all(re.fullmatch(r"av\.\d+", v) for v in avs["av_id"])
    assert list(avs["av_id"]) == sorted(avs["av_id"], key=lambda v: int(v.split(".")[1]))  # insertion order
    per_av = steps.groupby("av_id").size()
    assert per_av.to_dict() == dict(zip(avs["av_id"], avs["steps"]))
    # one row per step of control: t_rel_s runs 0, 0.1, ... without a gap
    for vid, own in steps.groupby("av_id"):
        k = np.rint(own["t_rel_s"].to_numpy() / 0.1)
        assert k[0] == 0 and (np.diff(k) == 1).all(), vid
    s = _summary(runs["a"])
    assert s["av_count"] == len(avs)
    assert s["av_merged"] == int(avs["merged"].sum())
    assert s["av_ramp_stops"] == int(avs["stopped_on_ramp"].sum())


def test_step_timing_counts_the_avs_acting_and_waiting(runs: dict[str, Path], traffic: Scenario) -> None:
    """Each step's AVs acting are its rows of steps.parquet (the step before), less those handed back at
    the road end; those waiting stand in the ramp lane (the controller's cost of a stalled AV)."""
    steps = pd.read_parquet(runs["a"] / "steps.parquet")
    timing = pd.read_parquet(runs["a"] / "step_timing.parquet")
    avs = pd.read_parquet(runs["a"] / "avs.parquet")
    assert len(timing) == round((WARMUP_S + MEASURE_S) / traffic.run.step_s)
    handed_back = {(r.av_id, round(r.control_end_s, 6)) for r in avs.itertuples() if r.end_reason == "road_end"}
    acting = steps[[(a, round(t, 6)) not in handed_back for a, t in zip(steps["av_id"], steps["time_s"])]]
    acting = acting[acting["time_s"] < WARMUP_S + MEASURE_S - 1e-6]
    at = np.round(timing["time_s"].to_numpy() - traffic.run.step_s, 6)
    by_step = acting.groupby(np.round(acting["time_s"], 6))
    assert (by_step.size().reindex(at, fill_value=0).to_numpy() == timing["avs_acting"].to_numpy()).all()
    stood = by_step.apply(lambda g: int(((g["av_lane"] == Lane.RAMP) & (g["av_speed_mps"] < 0.1)).sum()))
    assert (stood.reindex(at, fill_value=0).to_numpy() == timing["avs_waiting"].to_numpy()).all()
    assert (timing["avs_waiting"] <= timing["avs_acting"]).all() and (timing["controller_ns"] >= 0).all()


def test_every_av_merges_without_collision_in_low_flows(runs: dict[str, Path]) -> None:
    # not apf: its field has no car following, and in flows it can rear-end a slower leader after the
    # merge (docs/traffic.md, "What the traffic experiment shows")
    for key in ("a", "sumo"):
        s = _summary(runs[key])
        avs = pd.read_parquet(runs[key] / "avs.parquet")
        assert s["av_caused_collisions"] == 0 and s["collisions"] == 0, key
        done = avs[avs["end_reason"] == "road_end"]
        assert len(done) >= 5 and done["merged"].all(), key
        assert (done["end_x_m"] > 670.0).all()
        assert (done["ramp_overrun_m"] == 0.0).all(), key  # every body left the ramp lane before its end


def test_commanded_motion_is_what_sumo_reports(runs: dict[str, Path], traffic: Scenario) -> None:
    steps = pd.read_parquet(runs["a"] / "steps.parquet")
    dt = traffic.run.step_s
    for _vid, own in steps.groupby("av_id"):
        own = own.iloc[1:]  # the first row is SUMO's insertion, before any command
        np.testing.assert_allclose(own["av_speed_mps"], own["cmd_speed_mps"], rtol=0, atol=1e-9)
        v = own["av_speed_mps"].to_numpy()
        assert v.min() >= 0 and v.max() <= traffic.vehicle.max_speed_mps
        ds = np.hypot(np.diff(own["av_x_m"]), np.diff(own["av_y_m"]))
        np.testing.assert_allclose(ds, 0.5 * (v[1:] + v[:-1]) * dt, rtol=0.02, atol=0.01)
    sumo = pd.read_parquet(runs["sumo"] / "steps.parquet")
    assert sumo["cmd_speed_mps"].isna().all()  # SUMO drives: never moved by the controller


def test_avs_see_each_other(runs: dict[str, Path], traffic: Scenario) -> None:
    """Whenever two AVs are within the sensing range, each counts the other among its neighbours."""
    steps = pd.read_parquet(runs["a"] / "steps.parquet")
    both = steps.merge(steps, on="time_s", suffixes=("", "_o"))
    both = both[both["av_id"] != both["av_id_o"]]
    close = both[np.hypot(both["av_x_m"] - both["av_x_m_o"], both["av_y_m"] - both["av_y_m_o"]) < 50.0]
    assert len(close) > 0
    assert (close["n_neighbours"] >= 1).all()


def _loop_counts(run_dir: Path) -> dict[str, float]:
    counts: dict[str, float] = {}
    for iv in ET.parse(run_dir / "loops.xml").getroot().iter("interval"):
        if _window(float(iv.get("begin")), float(iv.get("end"))):
            counts[iv.get("id")] = counts.get(iv.get("id"), 0.0) + float(iv.get("nVehContrib"))
    return counts


def test_throughput_is_the_downstream_loop_count(runs: dict[str, Path]) -> None:
    for key in ("a", "sumo"):
        counts = _loop_counts(runs[key])
        s = _summary(runs[key])
        assert s["throughput_veh_per_h"] == pytest.approx(counts["downstream"] * 3600.0 / MEASURE_S)
        assert s["measure_s"] == MEASURE_S
        # no queue at these flows: what comes in goes out, within the window's edge effects
        assert s["throughput_veh_per_h"] == pytest.approx(s["inflow_veh_per_h"], rel=0.1)
        assert counts["merge"] == pytest.approx(counts["downstream"], abs=3)
        assert counts["upstream"] + counts["ramp"] == pytest.approx(counts["merge"], rel=0.1)


def test_inflow_is_the_flows_departures(runs: dict[str, Path]) -> None:
    departed = 0.0
    for iv in ET.parse(runs["a"] / "edgedata.xml").getroot().iter("interval"):
        departed += sum(float(e.get("departed")) for e in iv.iter("edge"))
    assert _summary(runs["a"])["inflow_veh_per_h"] == pytest.approx(departed * 3600.0 / MEASURE_S)


def test_delay_by_origin_is_the_tripinfo_time_loss(runs: dict[str, Path]) -> None:
    for key in ("a", "apf"):
        by: dict[str, list[float]] = {"main": [], "ramp": []}
        for t in ET.parse(runs[key] / "tripinfo.xml").getroot().iter("tripinfo"):
            if WARMUP_S < float(t.get("arrival")) <= WARMUP_S + MEASURE_S:
                origin = "main" if t.get("id").startswith("main.") else "ramp"  # ramp.N and av.N
                by[origin].append(float(t.get("timeLoss")))
        s = _summary(runs[key])
        assert s["main_trips"] == len(by["main"]) > 20 and s["ramp_trips"] == len(by["ramp"]) > 10
        assert s["main_delay_s_per_veh"] == pytest.approx(statistics.mean(by["main"]))
        assert s["ramp_delay_s_per_veh"] == pytest.approx(statistics.mean(by["ramp"]))


def test_co2_per_km_from_sumos_edge_measures(runs: dict[str, Path]) -> None:
    co2_mg = sum(float(e.get("CO2_abs")) for e in ET.parse(runs["a"] / "edge_emissions.xml").getroot().iter("edge"))
    dist_m = sum(float(e.get("distance")) for e in ET.parse(runs["a"] / "edgedata.xml").getroot().iter("edge"))
    s = _summary(runs["a"])
    assert s["co2_g_per_km"] == pytest.approx(co2_mg / dist_m)
    assert 50.0 < s["co2_g_per_km"] < 400.0  # a passenger car: ~120-250 g/km


def test_same_seed_same_run(runs: dict[str, Path]) -> None:
    assert (runs["a"] / "steps.parquet").read_bytes() == (runs["b"] / "steps.parquet").read_bytes()
    assert (runs["a"] / "avs.parquet").read_bytes() == (runs["b"] / "avs.parquet").read_bytes()
    sa, sb = _summary(runs["a"]), _summary(runs["b"])
    assert {k: v for k, v in sa.items() if k != "timing"} == {k: v for k, v in sb.items() if k != "timing"}


def test_fleet_is_the_ramp_flow_thinned(runs: dict[str, Path]) -> None:
    """About half of the ramp vehicles are AVs (share 0.5), the rest human, all from the ramp flows."""
    ids = [t.get("id") for t in ET.parse(runs["a"] / "tripinfo.xml").getroot().iter("tripinfo")]
    avs, humans = sum(i.startswith("av.") for i in ids), sum(i.startswith("ramp.") for i in ids)
    assert avs + humans > 15
    assert 0.25 < avs / (avs + humans) < 0.75
    assert math.isfinite(_summary(runs["a"])["mean_speed_mps"])


def test_the_fair_sumo_baseline_changes_lanes_continuously(traffic: Scenario, tmp_path: Path) -> None:
    """``sumo_lc`` (SUMO's continuous lane change, ``lane_change_duration_s``) moves its AVs sideways
    over seconds, while the humans keep their lane changes within one step."""
    from controller.methods.sumo_continuous import SumoLCMethod
    from controller.sumo.road import road_for

    sc = traffic.with_values({"run.measure_s": 60.0})
    run_to_dir(sc, RunSpec(distance_m=0.0, seed=2, method=SumoLCMethod.name), tmp_path / "c")
    steps = pd.read_parquet(tmp_path / "c" / "steps.parquet")
    between = steps[(steps["av_y_m"] > -3.4) & (steps["av_y_m"] < -0.1)]
    per_av = between.groupby("av_id").size()
    # ~3.5 s of lateral motion each, not one step
    assert len(per_av) >= 2 and (per_av >= 20).all()
    routes = ET.parse(tmp_path / "c" / "demand.rou.xml").getroot()
    humans = routes.find("vTypeDistribution").findall("vType")
    width = road_for(sc).main.width_m
    assert {float(t.get("maxSpeedLat")) for t in humans} == {2.0 * width / sc.run.step_s}
    assert _summary(tmp_path / "c")["av_caused_collisions"] == 0
