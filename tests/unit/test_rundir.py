"""The one way a run directory comes into being (controller.run.rundir.produce), without SUMO:
whenever a run directory is visible it is complete and says so in status.json."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from controller.errors import SimulationError
from controller.files import TEMP_PREFIX
from controller.run import rundir


@pytest.fixture
def published(monkeypatch: pytest.MonkeyPatch) -> list[tuple[list[str], dict]]:
    """What each temporary directory held the moment it was renamed into place."""
    seen: list[tuple[list[str], dict]] = []
    real_publish = rundir.publish

    def watch(tmp: Path, final: Path) -> None:
        seen.append((sorted(p.name for p in tmp.iterdir()), json.loads((tmp / rundir.STATUS).read_text())))
        real_publish(tmp, final)

    monkeypatch.setattr(rundir, "publish", watch)
    return seen


def _visible(runs: Path) -> list[str]:
    return sorted(p.name for p in runs.iterdir() if not p.name.startswith(TEMP_PREFIX))


def test_a_run_directory_is_complete_when_it_becomes_visible(tmp_path: Path, published) -> None:
    runs = tmp_path / "runs"

    def ok(tmp: Path) -> None:
        (tmp / rundir.STEPS).write_bytes(b"rows")
        (tmp / rundir.SUMMARY).write_text("{}")

    def failing(tmp: Path) -> None:
        (tmp / rundir.SUMMARY).write_text("{}")  # a summary written before the failure is not kept
        raise SimulationError(f"SUMO failed reading {tmp / 'fcd.xml'}")

    assert rundir.produce(runs / "good", ok).ok
    bad = rundir.produce(runs / "bad", failing)
    assert isinstance(bad.error, SimulationError)
    (ok_files, ok_status), (bad_files, bad_status) = published
    assert ok_files == [rundir.STATUS, rundir.STEPS, rundir.SUMMARY] and ok_status["status"] == "ok"
    assert bad_files == [rundir.STATUS] and bad_status["status"] == "failed"
    assert bad_status["error"] == f"SUMO failed reading {runs / 'bad' / 'fcd.xml'}"  # the final name, not the temporary
    assert _visible(runs) == ["bad", "good"] and sorted(p.name for p in runs.iterdir()) == ["bad", "good"]


def test_an_interrupted_run_leaves_nothing(tmp_path: Path, published) -> None:
    runs = tmp_path / "runs"

    def interrupted(tmp: Path) -> None:
        (tmp / rundir.STEPS).write_bytes(b"half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        rundir.produce(runs / "r", interrupted)
    assert published == [] and list(runs.iterdir()) == []
