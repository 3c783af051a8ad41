"""The project's collision and TTC checks against SUMO's own, on provoked conflicts.

A test-only method drives the AV on a fixed script (lateral speed, acceleration) so
that it rams the FV, sideswipes it, or stops for a reckless RV; the run's contacts,
summary and per-step TTC are compared with SUMO's ``collisions.xml`` and ``ssm.xml``
(clock alignment as in :func:`analysis.load.av_start_sumo_time_s`: SUMO labels a step
with its start time, ``steps.parquet`` with its end).
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.load import av_start_sumo_time_s
from analysis.sumo_xml import read_collisions
from controller.config import Scenario, apply_overrides
from controller.domain.state import Command, Snapshot, VehicleState
from controller.methods.base import Method
from controller.run.loop import run_to_dir
from controller.run.spec import RunSpec
from controller.sumo.road import road_for
from controller.sumo.sim import Sim

EMPTY_ROAD = ["run.warmup_s=5.0", "demand.ramp_veh_per_h=0", "demand.main_veh_per_h=0"]


class Scripted(Method):
    """Test only: moves sideways at ``lateral_mps`` until ``y_target_m``, accelerates at
    ``accel_mps2`` up to ``max_speed_mps``; it looks at nothing."""

    name = "scripted"

    def __init__(
        self, sc: Scenario, *, y_target_m: float, lateral_mps: float, accel_mps2: float, max_speed_mps: float = 33.0
    ) -> None:
        super().__init__(sc, road_for(sc))
        self.y_target_m, self.lateral_mps = y_target_m, lateral_mps
        self.accel_mps2, self.max_speed_mps = accel_mps2, max_speed_mps

    def start(self, av: VehicleState) -> None:
        self.x, self.y, self.v = av.x_m, av.y_m, av.speed_mps

    def act(self, snap: Snapshot) -> Command:
        v_new = min(max(self.v + self.accel_mps2 * self.dt, 0.0), self.max_speed_mps)
        a = (v_new - self.v) / self.dt
        self.x += 0.5 * (self.v + v_new) * self.dt
        self.v = v_new
        dy = self.y_target_m - self.y
        step = math.copysign(min(self.lateral_mps * self.dt, abs(dy)), dy) if dy else 0.0
        self.y += step
        vy = step / self.dt
        return Command(
            self.x, self.y, math.atan2(vy, self.v) if self.v > 0 else 0.0, math.hypot(self.v, vy), a, "scripted"
        )


def _run(
    quick: Scenario,
    tmp: Path,
    monkeypatch: pytest.MonkeyPatch,
    *,
    distance_m: float,
    script: dict,
    on_step=None,
    overrides: tuple[str, ...] = (),
) -> tuple[Path, dict]:
    sc = apply_overrides(quick, [*EMPTY_ROAD, *overrides])
    out = tmp / "run"
    summary = run_to_dir(
        sc, RunSpec(distance_m=distance_m, seed=1), out, method=Scripted(sc, **script), on_step=on_step
    )
    return out, summary


def _first_sumo_collision(out: Path, other: str) -> tuple[float, str, str]:
    """(t_rel_s, collider, victim) of SUMO's first collision between the AV and ``other``."""
    col = read_collisions(out / "collisions.xml")
    col = col[(col["collider"].isin(["av", other])) & (col["victim"].isin(["av", other]))].sort_values("time_s")
    assert len(col), "SUMO saw no collision"
    first = col.iloc[0]
    clock = av_start_sumo_time_s(out, 0.1)
    return round(float(first["time_s"]) - clock, 6), first["collider"], first["victim"]


def _contacts(out: Path) -> pd.DataFrame:
    return pd.read_parquet(out / "contacts.parquet")


def test_rear_end_seen_by_both_at_the_same_step(quick, tmp_path, monkeypatch):
    out, s = _run(
        quick, tmp_path, monkeypatch, distance_m=15.0, script=dict(y_target_m=0.0, lateral_mps=3.0, accel_mps2=3.0)
    )
    t_sumo, collider, victim = _first_sumo_collision(out, "fv")
    assert (collider, victim) == ("av", "fv")
    (c,) = _contacts(out).itertuples()
    assert (c.other, c.kind, c.av_at_fault) == ("fv", "av_rear_end", True)
    assert c.t_rel_s == pytest.approx(t_sumo, abs=1e-6)
    steps = pd.read_parquet(out / "steps.parquet")
    first_overlap = steps.loc[steps["overlap_ids"].str.contains("fv"), "t_rel_s"].min()
    assert first_overlap == pytest.approx(t_sumo, abs=1e-6)
    assert s["collisions"] == 1 and s["sumo_collisions"] == 1 and s["project_collisions"] == 1
    assert s["av_caused_collisions"] == 1 and s["sumo_av_collider"] == 1 and s["other_caused_collisions"] == 0
    assert s["min_ttc_fv_s"] == 0.0 and s["merged"] is False
    assert json.loads((out / "summary.json").read_text())["contact_kinds"] == ["av_rear_end"]


def test_ttc_equals_ssm_on_one_lane(quick, tmp_path, monkeypatch):
    """Same lane, constant AV speed: the 2-D TTC is SUMO's SSM TTC, step by step."""
    plain = Sim.command_line
    monkeypatch.setattr(Sim, "command_line", lambda self: plain(self) + ["--device.ssm.trajectories", "true"])
    out, _ = _run(
        quick,
        tmp_path,
        monkeypatch,
        distance_m=15.0,
        script=dict(y_target_m=0.0, lateral_mps=3.0, accel_mps2=3.0, max_speed_mps=30.0),
    )
    (conflict,) = [c for c in ET.parse(out / "ssm.xml").getroot().iter("conflict") if c.get("foe") == "fv"]
    times = [float(v) for v in conflict.find("timeSpan").get("values").split()]
    ttcs = [math.nan if v == "NA" else float(v) for v in conflict.find("TTCSpan").get("values").split()]
    clock = av_start_sumo_time_s(out, 0.1)
    ssm = pd.Series(ttcs, index=np.round(np.array(times) - clock, 6))
    steps = pd.read_parquet(out / "steps.parquet")
    steps.index = np.round(steps["t_rel_s"].to_numpy(), 6)
    # SSM uses SUMO's speed of the step (mean over it), ours the commanded one (its end):
    # they agree once the AV holds its speed
    steady = steps[
        (steps["av_lane"] == 1)
        & (steps["av_y_m"].abs() < 1e-9)
        & (steps["av_accel_mps2"].abs() < 1e-9)
        & (steps["ttc_fv_s"] > 0)
        & np.isfinite(steps["ttc_fv_s"])
    ]
    both = steady.index.intersection(ssm.dropna().index)
    assert len(both) >= 5
    np.testing.assert_allclose(steady.loc[both, "ttc_fv_s"], ssm[both], rtol=2e-3, atol=2e-3)
    assert (ssm[ssm.index >= min(both)].dropna() < 3.0).any()  # the comparison covers the conflict


def test_sideswipe_the_project_sees_before_sumo(quick, tmp_path, monkeypatch):
    """The AV moves into the FV alongside: contact begins while the AV's centre is still on
    the ramp lane, which SUMO cannot see (docs/sumo-notes.md); SUMO reports it a step later, with the
    FV as collider, since it then finds the FV's front behind the AV's."""
    out, s = _run(
        quick, tmp_path, monkeypatch, distance_m=-1.0, script=dict(y_target_m=0.0, lateral_mps=2.0, accel_mps2=0.0)
    )
    (c,) = _contacts(out).itertuples()
    assert (c.other, c.kind) == ("fv", "av_sideswipe")
    steps = pd.read_parquet(out / "steps.parquet").set_index("t_rel_s")
    assert steps.loc[c.t_rel_s, "av_lane"] == 0  # centre on the ramp lane
    t_sumo, collider, _ = _first_sumo_collision(out, "fv")
    assert t_sumo > c.t_rel_s + 1e-6 and steps.loc[t_sumo, "av_lane"] == 1
    assert s["av_caused_collisions"] == 1 and s["other_caused_collisions"] == 0  # not the FV's, whatever SUMO says


def test_rv_rear_ending_a_stopped_av_is_not_the_avs_collision(quick, tmp_path, monkeypatch):
    def reckless_rv(sim, snap, method):
        if snap.t_rel_s == 0.0:  # test only: the RV ignores the AV ahead
            sim.k.vehicle.setSpeedMode("rv", 0)
            sim.k.vehicle.setSpeed("rv", 20.0)

    out, s = _run(
        quick,
        tmp_path,
        monkeypatch,
        distance_m=15.0,
        script=dict(y_target_m=-3.5, lateral_mps=0.0, accel_mps2=-6.0),
        on_step=reckless_rv,
    )
    t_sumo, collider, victim = _first_sumo_collision(out, "rv")
    assert (collider, victim) == ("rv", "av")
    (c,) = _contacts(out).itertuples()
    assert (c.other, c.kind, c.av_at_fault) == ("rv", "rear_ended_by_other", False)
    assert c.t_rel_s == pytest.approx(t_sumo, abs=1e-6)
    assert s["av_caused_collisions"] == 0 and s["other_caused_collisions"] == 1 and s["collisions"] == 1
    assert s["min_ttc_rv_s"] == 0.0 and s["ramp_stop_x_m"] is not None
