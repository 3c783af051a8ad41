"""Each hostile behaviour of ``[hostile]`` does what it says in SUMO, and the proposed
method answers it: replans or aborts, stops before the ramp end, never causes a collision."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from controller.config import load_scenario
from controller.run.loop import run_to_dir
from controller.run.spec import RunSpec
from controller.sumo.road import road_for
from controller.sumo.sim import Sim
from controller.sweep.stress import STRESS_DIR

QUICK = ["run.warmup_s=10.0"]


def _run(name: str, tmp_path, *, distance_m: float, seed: int, overrides=(), on_step=None):
    sc = load_scenario(STRESS_DIR / f"{name}.toml", [*QUICK, *overrides])
    out = tmp_path / name
    summary = run_to_dir(sc, RunSpec(distance_m=distance_m, seed=seed), out, on_step=on_step)
    return sc, summary, pd.read_parquet(out / "steps.parquet"), pd.read_parquet(out / "events.parquet")


def _safe(summary) -> None:
    assert summary["av_caused_collisions"] == 0 and summary["ramp_overrun_m"] == 0.0


def test_fv_brakes_hard_when_the_lane_change_starts(tmp_path):
    sc, s, steps, events = _run("fv_brake", tmp_path, distance_m=5.0, seed=0)
    assert s["fv_brake_s"] == pytest.approx(s["lane_change_start_s"])
    hostile = events[events["kind"] == "hostile"]
    assert len(hostile) == 1 and hostile["t_rel_s"].iloc[0] == pytest.approx(s["lane_change_start_s"])
    after = steps[steps["t_rel_s"] > s["fv_brake_s"] + 0.05]
    decel = -np.diff(after["fv_speed_mps"].to_numpy()) / sc.run.step_s
    braking = decel[after["fv_speed_mps"].to_numpy()[1:] > 0.5][:10]
    assert braking == pytest.approx(sc.hostile.fv_brake_decel_mps2, abs=0.05)  # 8 m/s^2, harder than the AV can
    # the plan went bad: the AV replanned or gave up on it, and caused nothing
    assert set(events["kind"]) & {"replan", "abort", "commit"}
    _safe(s)


def test_rv_tailgates_from_the_start(tmp_path):
    sc, s, steps, _ = _run("rv_close", tmp_path, distance_m=0.0, seed=0)
    assert s["rv_close_s"] == 0.0
    on_ramp = steps[(steps["av_lane"] == 0) & (steps["t_rel_s"] > 1.0)]
    gap = on_ramp["av_x_m"] - sc.vehicle.length_m - on_ramp["rv_x_m"]
    headway = gap / on_ramp["rv_speed_mps"]
    assert headway.min() < 0.8 * sc.demand.tau_s  # closer than any other human follows
    _safe(s)


def test_no_gap_platoon_makes_the_av_stop_before_the_ramp_end(tmp_path):
    seen = {}

    def record(sim, snap, method):
        if snap.t_rel_s == 0.0:
            seen["main"] = sorted((n.state.x_m, n.vid) for n in snap.neighbours if n.lane == 1)

    sc, s, steps, events = _run("no_gap", tmp_path, distance_m=3.0, seed=0, on_step=record)
    xs = np.array([x for x, _ in seen["main"]])
    gaps = np.diff(xs) - sc.vehicle.length_m
    assert "fv" in {v for _, v in seen["main"]}
    assert gaps == pytest.approx(sc.hostile.main_platoon_gap_m, abs=0.3)  # no usable gap anywhere
    room = road_for(sc).ramp_length_m - s["ramp_stop_x_m"]
    assert sc.idm.ramp_end_stop_margin_m - 0.5 <= room <= sc.idm.ramp_end_stop_margin_m + 5.0
    # nothing merged into the platoon: the lane change starts only after its tail
    platoon_end_s = sc.hostile.main_platoon_feed_s
    assert s["lane_change_start_s"] > platoon_end_s
    assert s["merged"] is True
    _safe(s)


def test_fv_is_inserted_despite_a_crawling_leader(tmp_path, monkeypatch):
    """Sloppy dense traffic leaves slow vehicles where the FV goes: SUMO refuses to insert it
    behind them, so the loop removes them first (Sim.clear_unsafe); without that, SUMO
    refuses the FV and room is made after the refusal (controller/run/placement.py)."""
    sc = load_scenario(STRESS_DIR / "combined.toml")  # full warm-up: this seed has a crawler at x = 86 m
    spec = RunSpec(distance_m=0.0, seed=0)
    s = run_to_dir(sc, spec, tmp_path / "ok")
    assert s["status"] == "ok"
    assert "make_room" not in set(pd.read_parquet(tmp_path / "ok" / "events.parquet")["kind"])
    _safe(s)
    monkeypatch.setattr(Sim, "clear_unsafe", lambda self, **kw: [])
    assert run_to_dir(sc, spec, tmp_path / "refused")["status"] == "ok"
    room = pd.read_parquet(tmp_path / "refused" / "events.parquet").query("kind == 'make_room'")
    assert len(room) >= 1 and room["detail"].str.contains("SUMO refused fv").all()


def test_commit_keeps_the_path_when_no_way_back_is_safe(tmp_path):
    """Half in the main lane, the plan turned unsafe and no way back was left: the AV keeps its
    path and brakes instead of stopping across the lane line past the ramp end (which it did
    before the commit phase)."""
    # the combined stress (FV braking at 8 m/s^2, RV closing in) at -5 m: a run where it happens
    # with the gap-choosing method and the steering-rate check (before that check it was the run
    # at 0 m; with the paper's method an imperfect-driver run at 5 m)
    sc, s, steps, events = _run("combined", tmp_path, distance_m=-5.0, seed=0)
    assert "commit" in set(events["kind"]) and s["commits"] >= 1
    assert s["merged"] is True and s["end_reason"] == "road_end"
    _safe(s)
