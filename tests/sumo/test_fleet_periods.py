"""The opt-in re-judging periods (``decision.gap_period_s``, ``planner.search_period_s``) in a real
traffic run: with both at 0.5 s the fleet merges without an AV-caused collision while rolling out
every gap and seeking plans far less often than with the defaults (every step), counted by the
methods themselves (``ProposedMethod.gap_rollouts``, ``plan_searches``) on the same arrivals (a
kept gap's own rollout between them is not counted: it is one gap's, not every gap's)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from controller.config import load_scenario
from controller.methods.proposed import ProposedMethod
from controller.methods.registry import make_method
from controller.run import fleet
from controller.run.loop import run_to_dir
from controller.run.spec import RunSpec

SETTINGS = [
    "run.warmup_s=60.0",
    "run.measure_s=180.0",
    "demand.main_veh_per_h=1200.0",
    "demand.ramp_veh_per_h=300.0",
    "fleet.av_share=0.5",
]
PERIODS = ["decision.gap_period_s=0.5", "planner.search_period_s=0.5"]


def _run(
    root: Path, out: Path, extra: list[str], monkeypatch: pytest.MonkeyPatch
) -> tuple[dict[str, Any], list[ProposedMethod]]:
    """One run and the method of each of its AVs (kept as the fleet's loop makes them)."""
    made: list[ProposedMethod] = []

    def keep(*args: object) -> object:
        method = make_method(*args)  # type: ignore[arg-type]
        made.append(method)  # type: ignore[arg-type]
        return method

    monkeypatch.setattr(fleet, "make_method", keep)
    sc = load_scenario(root / "scenarios" / "traffic.toml", [*SETTINGS, *extra])
    summary = run_to_dir(sc, RunSpec(distance_m=0.0, seed=1, method="proposed"), out)
    monkeypatch.undo()
    return summary, made


def test_the_periods_merge_safely_with_fewer_rollouts_and_searches(
    root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    every, every_methods = _run(root, tmp_path / "every", [], monkeypatch)
    periodic, periodic_methods = _run(root, tmp_path / "periodic", PERIODS, monkeypatch)
    assert every["av_count"] == periodic["av_count"] >= 5  # the same arrivals
    for s in (every, periodic):
        assert s["av_caused_collisions"] == 0
    avs = pd.read_parquet(tmp_path / "periodic" / "avs.parquet")
    done = avs[avs["end_reason"] == "road_end"]
    assert len(done) >= 5 and done["merged"].all() and (done["ramp_overrun_m"] == 0.0).all()
    assert periodic["av_merged"] >= every["av_merged"] - 1

    def per_ramp_step(methods: list[ProposedMethod], run_dir: Path, what: str) -> float:
        steps = pd.read_parquet(run_dir / "steps.parquet")
        ramp_steps = int(steps["phase"].isin(["ramp", "stop", "abort"]).sum())
        return float(sum(getattr(m, what) for m in methods)) / ramp_steps

    runs = ((every_methods, "every"), (periodic_methods, "periodic"))
    rollouts = [per_ramp_step(methods, tmp_path / d, "gap_rollouts") for methods, d in runs]
    searches = [sum(m.plan_searches for m in ms) for ms in (every_methods, periodic_methods)]
    assert rollouts[0] == pytest.approx(1.0, abs=0.02)  # every step an AV is in the ramp or abort phase
    # at 0.5 s every fifth step, more often when the range changes or the AV leaves and re-enters the
    # ramp phase (measured: 0.23 per ramp-lane step)
    assert rollouts[1] < 0.4 * rollouts[0], rollouts
    assert searches[1] < 0.9 * searches[0], searches  # the lane changes' replans are not retries (77 -> 50)
