"""``runs.parquet`` from the run directories (no SUMO): its rows are what the run directories
say, and a failure while it is being written never costs the previous table."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

import controller.sweep.store as store_module
from controller.config import apply_overrides
from controller.sweep.grid import Grid, GridPoint, build_grid
from controller.sweep.store import SweepDir


@pytest.fixture
def grid(paper) -> Grid:
    return build_grid(
        apply_overrides(paper, ["sweep.methods=['proposed']", "sweep.distances_m=[-5.0, 0.0, 5.0]", "sweep.trials=1"])
    )


def _publish(store: SweepDir, point: GridPoint, status: dict, summary: dict | None = None) -> None:
    d = store.runs / point.run_id
    d.mkdir(parents=True)
    (d / "status.json").write_text(json.dumps(status))
    if summary is not None:
        (d / "summary.json").write_text(json.dumps(summary))


OK_SUMMARY = {
    "status": "ok",
    "method": "proposed",
    "merged": True,
    "mean_speed_mps": 21.5,
    "collision_partners": ["fv", "rv"],
    "timing": {"wall_s": 1.25},
}


def test_the_table_is_what_the_run_directories_say(grid: Grid, tmp_path: Path) -> None:
    store = SweepDir(tmp_path / "sweep")
    p_ok, p_failed, _pending = grid.points
    _publish(store, p_ok, {"status": "ok", "elapsed_s": 2.5}, OK_SUMMARY)
    _publish(store, p_failed, {"status": "failed", "error": "SUMO exploded", "elapsed_s": 0.5})
    assert store.rebuild_table(grid) == {"ok": 1, "failed": 1, "pending": 1}
    df = pd.read_parquet(store.table_path).set_index("run_id")
    assert list(df.index) == [p_ok.run_id, p_failed.run_id]  # grid order, the pending point absent
    ok, failed = df.loc[p_ok.run_id], df.loc[p_failed.run_id]
    assert (ok["status"], ok["merged"], ok["mean_speed_mps"]) == ("ok", True, 21.5) and pd.isna(ok["error"])
    assert ok["collision_partners"] == "fv,rv" and ok["timing_wall_s"] == 1.25 and ok["timing_elapsed_s"] == 2.5
    assert (ok["distance_m"], ok["seed"], ok["method"]) == (p_ok.distance_m, p_ok.seed, p_ok.method)
    assert (failed["status"], failed["error"]) == ("failed", "SUMO exploded") and pd.isna(failed["merged"])


def test_a_failure_while_writing_leaves_the_previous_table(
    grid: Grid, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    store = SweepDir(tmp_path / "sweep")
    first, second, _ = grid.points
    _publish(store, first, {"status": "ok", "elapsed_s": 1.0}, OK_SUMMARY)
    store.rebuild_table(grid)
    before = store.table_path.read_bytes()
    _publish(store, second, {"status": "ok", "elapsed_s": 1.0}, OK_SUMMARY)
    real_write = store_module.pq.write_table

    def half_then_fail(table, where, *args, **kwargs):  # the disk fills up half-way through the file
        real_write(table, where, *args, **kwargs)
        data = Path(where).read_bytes()
        Path(where).write_bytes(data[: len(data) // 2])
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(store_module.pq, "write_table", half_then_fail)
    with pytest.raises(OSError, match="No space left"):
        store.rebuild_table(grid)
    assert store.table_path.read_bytes() == before
    assert list(pd.read_parquet(store.table_path)["run_id"]) == [first.run_id]  # intact and readable
    monkeypatch.undo()
    assert store.clean_temporaries() == 1  # the next sweep removes the half-written temporary
    assert store.rebuild_table(grid)["ok"] == 2
    assert list(pd.read_parquet(store.table_path)["run_id"]) == [first.run_id, second.run_id]
