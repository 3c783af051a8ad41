"""The tracking layer and the AV disturbance in real SUMO (libsumo): perfect placement measures
no error, Stanley tracking stays on the plan within the actuator limits, and a push at the
lane-change start makes the method replan from the pushed state."""

from __future__ import annotations

import json
import math

import pandas as pd
import pytest

from controller.methods.proposed import ProposedMethod
from controller.run.loop import run_to_dir
from controller.run.spec import RunSpec
from controller.sumo.road import road_for
from tests.oracles.run_reference import physics_violations, run_summary_mismatches

SEED, DISTANCE = 3, 0.0


def _run(sc, d, method=None):
    run_to_dir(sc, RunSpec(distance_m=DISTANCE, seed=SEED), d, method=method)
    return json.loads((d / "summary.json").read_text()), pd.read_parquet(d / "steps.parquet")


def test_perfect_placement_is_measured_exactly(quick, tmp_path):
    s, st = _run(quick, tmp_path / "perfect")
    assert s["tracking"] == "perfect" and s["merged"]
    # the measured state is the placed one (the heading after SUMO's degrees, see vehicle.py)
    assert s["max_lateral_error_m"] == 0.0 and s["max_heading_error_rad"] == 0.0
    assert st["track_lat_err_m"].iloc[1:-1].notna().all()  # the first step has no reference, the last no command


def test_stanley_follows_the_plan_within_the_limits(quick, tmp_path):
    sc = quick.with_values({"tracking.mode": "stanley"})
    s, st = _run(sc, tmp_path / "stanley")
    assert s["tracking"] == "stanley" and s["merged"] and s["av_caused_collisions"] == 0
    assert 0.0 < s["max_lateral_error_m"] <= 0.2  # errors exist (it is not placed) and stay small
    assert s["max_steer_rad"] <= sc.vehicle.max_steer_rad
    assert s["max_steer_rate_radps"] <= sc.tracking.max_steer_rate_radps + 1e-9
    assert s["max_accel_mps2"] <= sc.vehicle.max_accel_mps2 + 1e-9
    assert s["max_decel_mps2"] <= sc.vehicle.max_decel_mps2 + 1e-9
    assert st["av_steer_rad"].abs().max() > 0.0  # it steered
    # the motion eq. 1 gives is physical (no teleports, sideways only along the heading), and
    # the summary is its steps'
    d = tmp_path / "stanley"
    assert physics_violations(st, json.loads((d / "scenario.json").read_text())) == []
    assert run_summary_mismatches(d) == {}


class _Recording(ProposedMethod):
    """The proposed method, noting the measured state and the new plan at every plan."""

    def __init__(self, sc, road):
        super().__init__(sc, road)
        self.plans = []

    def _try_plan(self, snap, y_target_m):
        ok = super()._try_plan(snap, y_target_m)
        if ok:
            self.plans.append((snap.t_rel_s, snap.av, self.plan.trajectory))
        return ok


@pytest.mark.parametrize("mode", ["stanley", "perfect"])
def test_a_push_at_the_lane_change_start_is_replanned_from(quick, tmp_path, mode):
    push = 0.3
    sc = quick.with_values(
        {"tracking.mode": mode, "disturbance.kind": "lateral_push", "disturbance.lateral_push_m": push}
    )
    method = _Recording(sc, road_for(sc))
    s, st = _run(sc, tmp_path / mode, method)
    assert s["merged"] and s["av_caused_collisions"] == 0
    t_push = s["disturbance_s"]
    assert math.isclose(t_push, s["lane_change_start_s"])
    # the next step the AV is the push away from where the command wanted it, and the method
    # sees it: it replans or, finding no safe plan from there, aborts (docs/safety.md)
    after = st[st["t_rel_s"] > t_push + 1e-9].iloc[0]
    assert after["track_lat_err_m"] == pytest.approx(push, abs=0.02)
    events = pd.read_parquet(tmp_path / mode / "events.parquet")
    reaction = events[events["t_rel_s"] == after["t_rel_s"]]
    offsets = reaction["detail"].str.extract(r"^off the plan by ([+-][0-9.]+) m")[0].dropna().astype(float)
    assert len(offsets) == 1 and offsets.iloc[0] == pytest.approx(push, abs=0.02), events
    # the first plan after the push starts from the measured state of its step, which is the
    # pushed one: beside where the plan before the push would have had the AV
    t0, _, before = [p for p in method.plans if p[0] <= t_push][-1]
    t_new, av, plan = next(p for p in method.plans if p[0] > t_push)
    row = st[st["t_rel_s"] == t_new].iloc[0]
    assert (av.x_m, av.y_m, av.speed_mps) == (row["av_x_m"], row["av_y_m"], row["av_speed_mps"])
    start = plan.sample(0.0)
    assert start.x_m == pytest.approx(av.x_m, abs=1e-9) and start.y_m == pytest.approx(av.y_m, abs=1e-9)
    assert start.speed_mps == pytest.approx(av.speed_mps, abs=1e-6)
    assert start.y_m - before.sample(t_new - t0).y_m > 0.8 * push
    # from then on the AV is on its new plan again
    later = st[st["t_rel_s"] > t_new + 1e-9]
    assert later["track_lat_err_m"].abs().max() < 0.1
