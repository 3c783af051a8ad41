"""A slice of the stress sweep: every stress scenario at three distances and two seeds
(the scenario files, the report and ``make stress``'s options: tests/unit/test_stress_scenarios.py).

Besides the per-scenario counts, every one of the 54 runs is checked on its own: its summary
against its steps, the AV's physics, its contacts, and that the scenario's perturbation
really happened in SUMO.
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pandas as pd
import pytest

from controller.sweep.stress import run_stress, stress_scenarios, summarise
from tests.oracles.run_reference import physics_violations, run_summary_mismatches

GRID = ["sweep.distances_m=[-12, 0, 9]", "sweep.trials=2"]


@pytest.fixture(scope="module")
def slice_root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("stress")


@pytest.fixture(scope="module")
def slice_runs(slice_root):
    """Every stress scenario at three distances and two seeds (the full grid is `make stress`)."""
    return run_stress(stress_scenarios(), slice_root, overrides=GRID, workers=2, progress=False)


def _run_dirs(slice_root: Path, runs: pd.DataFrame) -> list[tuple[pd.Series, Path]]:
    return [(r, slice_root / r["scenario"] / "runs" / r["run_id"]) for _, r in runs.iterrows()]


def test_slice_no_collision_caused_by_the_av(slice_runs):
    stats = summarise(slice_runs)
    assert len(stats) == 9  # imperfect has three sigma values
    for g in stats:
        assert g.runs == 6 and g.failed == 0, g
        assert g.av_caused_runs == 0, (g.group, g.av_caused_run_ids)
        assert g.ramp_overrun_runs == 0, g.group


def test_slice_behaviour(slice_runs):
    by = {g.group: g for g in summarise(slice_runs)}
    assert by["no_gap"].ramp_stop_runs == 6  # no gap: every run stops before the ramp end
    assert by["fv_brake"].abort_runs + by["fv_brake"].replans + by["fv_brake"].commits > 0
    ok = slice_runs[slice_runs["status"] == "ok"]
    assert ok["merged"].astype(bool).mean() > 0.9  # stops are waits, not give-ups: the AV merges later


def test_slice_every_run_summary_physics_and_contacts(slice_root, slice_runs):
    """Each run: summary.json equals its steps.parquet, the AV's motion is physical, and the
    contacts table names the summary's project collisions."""
    problems = {}
    for r, d in _run_dirs(slice_root, slice_runs):
        mismatches = run_summary_mismatches(d)
        physics = physics_violations(
            pd.read_parquet(d / "steps.parquet"), json.loads((d / "scenario.json").read_text())
        )
        contacts = pd.read_parquet(d / "contacts.parquet")
        summary = json.loads((d / "summary.json").read_text())
        if contacts["other"].nunique() != summary["project_collisions"]:
            physics.append(f"contacts with {sorted(set(contacts['other']))}, summary {summary['project_collisions']}")
        if mismatches or physics:
            problems[f"{r['scenario']}/{r['run_id']}"] = (mismatches, physics)
    assert problems == {}


def _speed_after(steps: pd.DataFrame, col: str, t_s: float, later_s: float) -> tuple[float, float]:
    at = steps.set_index(steps["t_rel_s"].round(6))[col]
    return float(at.loc[round(t_s, 6)]), float(at.loc[round(t_s + later_s, 6)])


def _flow_rates_veh_per_h(demand: Path) -> dict[str, float]:
    out = {}
    for flow in ET.parse(demand).getroot().iter("flow"):
        rate = re.fullmatch(r"exp\((.+)\)", flow.get("period", ""))
        out[flow.get("id")] = float(rate.group(1)) * 3600.0 if rate else float(flow.get("vehsPerHour"))
    return out


def test_slice_each_perturbation_happened(slice_root, slice_runs):
    """What each stress scenario changes, seen in every one of its runs: the FV brakes at its
    rate when the lane change starts, the RV closes in (from the start or the lane change),
    the platoon replaces the main lane, the flows and driver imperfection are SUMO's demand."""
    for r, d in _run_dirs(slice_root, slice_runs):
        sc = json.loads((d / "scenario.json").read_text())
        h, name = sc["hostile"], f"{r['scenario']}/{r['run_id']}"
        steps = pd.read_parquet(d / "steps.parquet")
        hostile = pd.read_parquet(d / "events.parquet").query("kind == 'hostile'")["detail"].tolist()
        if h["fv_brake_at_lane_change"]:
            assert r["fv_brake_s"] == r["lane_change_start_s"], name
            v0, v1 = _speed_after(steps, "fv_speed_mps", r["fv_brake_s"], 1.0)
            assert v0 - v1 == pytest.approx(min(v0, h["fv_brake_decel_mps2"]), abs=0.2), name
            assert any(line.startswith("fv brakes") for line in hostile), name
        else:
            assert pd.isna(r["fv_brake_s"]), name
        if h["rv_close_gap"]:
            assert r["rv_close_s"] == (0.0 if h["rv_trigger"] == "start" else r["lane_change_start_s"]), name
            assert any(line.startswith("rv closes") for line in hostile), name
            if h["rv_trigger"] == "start":  # nothing ahead of it but the AV, 30 m on: at its rate at first
                # (over 0.5 s: later it may be held by the AV, which slows for a gap behind the FV)
                v0, v1 = _speed_after(steps, "rv_speed_mps", 0.0, 0.5)
                assert v1 - v0 == pytest.approx(0.5 * h["rv_accel_mps2"], abs=0.2), name
        else:
            assert pd.isna(r["rv_close_s"]), name
        assert h["main_platoon"] == any("replaced by a platoon" in line for line in hostile), name
        rates = _flow_rates_veh_per_h(d / "demand.rou.xml")
        demand = sc["demand"]
        flows = {"ramp": demand["ramp_veh_per_h"], "main": demand["main_veh_per_h"]}
        assert rates == pytest.approx({k: v for k, v in flows.items() if v > 0}), name  # no_gap: no main flow
        human = next(t for t in ET.parse(d / "demand.rou.xml").getroot().iter("vType") if t.get("id") == "human")
        mean, dev = (float(v) for v in re.findall(r"[\d.]+", human.get("speedFactor"))[:2])  # normc(mean, dev, ...)
        assert (float(human.get("sigma")), mean, dev) == (
            demand["sigma"],
            demand["speed_factor_mean"],
            demand["speed_factor_dev"],
        ), name
        if "demand.sigma=" in r["group"]:
            assert demand["sigma"] == float(r["group"].split("demand.sigma=")[1].rstrip(")")), name
