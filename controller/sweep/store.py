"""A sweep's output directory: ``runs/<run_id>/``, ``runs.parquet`` and ``manifest.json``.

The run directories are the only source of truth; ``runs.parquet`` is rebuilt from them
(one row per grid point that has a run directory, in grid order) and written atomically,
so it can never hold a duplicate or a half-written row, whenever the sweep was killed.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from controller.errors import InputError
from controller.files import TEMP_PREFIX, read_json_object, write_json_atomic
from controller.sweep.grid import Grid, GridPoint

GRID_COLUMNS = ("run_id", "method", "distance_m", "seed")
TIMING_PREFIX = "timing_"  # wall-clock columns: the only ones that differ between identical sweeps
_SKIPPED_SUMMARY_KEYS = {"method", "seed", "distance_m", "status"}  # already grid or status columns


@dataclass(frozen=True)
class RunRecord:
    """What a run directory says about its grid point."""

    ok: bool
    error: str | None
    summary: dict[str, Any]
    elapsed_s: float | None


def flatten(data: dict[str, Any], prefix: str = "", *, sep: str = "_") -> dict[str, Any]:
    """Nested dicts become ``outer_inner`` columns (``sep`` between); lists become comma-separated text."""
    flat: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten(value, name + sep, sep=sep))
        elif isinstance(value, (list, tuple)):
            flat[name] = ",".join(map(str, value))
        else:
            flat[name] = value
    return flat


_SHOWN_KEYS = 5  # of the keys that differ, in a refusal
_UNSET = object()


def differing_keys(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Dotted keys whose values differ, each as ``key: <old> there, <new> now``."""
    a, b = flatten(old, sep="."), flatten(new, sep=".")
    return [
        f"{k}: {a.get(k, 'unset')!s} there, {b.get(k, 'unset')!s} now"
        for k in sorted(set(a) | set(b))
        if a.get(k, _UNSET) != b.get(k, _UNSET)
    ]


class SweepDir:
    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.runs = self.root / "runs"
        self.manifest_path = self.root / "manifest.json"
        self.table_path = self.root / "runs.parquet"
        self.workers_log = self.root / "workers.log"

    # -- safety --------------------------------------------------------------------
    @contextlib.contextmanager
    def locked(self) -> Iterator[None]:
        """Exclusive use of the directory; the kernel drops the lock if the sweep is killed."""
        self.root.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.root, os.O_RDONLY)  # a lock on the directory itself leaves no lock file behind
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise InputError(f"{self.root}: another sweep is writing to this directory") from None
            yield
        finally:
            os.close(fd)

    def read_manifest(self) -> dict[str, Any]:
        return read_json_object(self.manifest_path) or {}

    def check_continuable(self, manifest: dict[str, Any], scenario: dict[str, Any]) -> None:
        """Refuse to continue a sweep of another scenario, naming the keys that differ. The
        ``[sweep]`` table may differ: its grid points keep their run ids (so more trials,
        distances, methods or axis values only add runs)."""
        old = {k: v for k, v in (manifest.get("scenario") or {}).items() if k != "sweep"}
        new = {k: v for k, v in scenario.items() if k != "sweep"}
        keys = differing_keys(old, new)
        if keys:
            more = len(keys) - _SHOWN_KEYS
            shown = "; ".join(keys[:_SHOWN_KEYS]) + (f"; and {more} more" if more > 0 else "")
            raise InputError(
                f"{self.root}: holds a sweep of a different scenario ({shown}); "
                f"choose another --out, or --force to replace it"
            )

    def remove_sweep(self) -> None:
        """Delete what a sweep wrote (its runs, table, manifest, log); other files stay."""
        if self.runs.is_dir():
            doomed = self.root / f"{TEMP_PREFIX}runs.removed-{os.getpid()}"
            os.replace(self.runs, doomed)  # at once: no half-removed runs/ if this is interrupted
            shutil.rmtree(doomed)
        for path in (self.table_path, self.manifest_path, self.workers_log):
            path.unlink(missing_ok=True)

    def clean_temporaries(self) -> int:
        """Remove what killed runs left behind (only called while holding the lock)."""
        stale = [*self.root.glob(".runs.parquet.tmp-*"), *self.root.glob(f"{TEMP_PREFIX}runs.removed-*")]
        if self.runs.is_dir():
            stale += [p for p in self.runs.iterdir() if p.name.startswith(TEMP_PREFIX)]
        for p in stale:
            if p.is_dir():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
        return len(stale)

    # -- run directories ------------------------------------------------------------
    def record(self, run_id: str) -> RunRecord | None:
        """None when the point has no run directory yet."""
        run_dir = self.runs / run_id
        if not run_dir.is_dir():
            return None
        status = read_json_object(run_dir / "status.json") or {"status": "failed", "error": "status.json missing"}
        summary = read_json_object(run_dir / "summary.json") if status.get("status") == "ok" else None
        if status.get("status") == "ok" and summary is None:
            return RunRecord(False, "summary.json missing", {}, status.get("elapsed_s"))
        return RunRecord(status.get("status") == "ok", status.get("error"), summary or {}, status.get("elapsed_s"))

    def count_outside(self, grid: Grid) -> int:
        """Run directories of earlier sweeps that are not points of ``grid`` (they are kept)."""
        if not self.runs.is_dir():
            return 0
        ids = {p.run_id for p in grid.points}
        return sum(1 for p in self.runs.iterdir() if not p.name.startswith(TEMP_PREFIX) and p.name not in ids)

    def is_complete(self, run_id: str) -> bool:
        rec = self.record(run_id)
        return rec is not None and rec.ok

    # -- tables -----------------------------------------------------------------------
    def _row(self, point: GridPoint, rec: RunRecord) -> dict[str, Any]:
        row: dict[str, Any] = {
            "run_id": point.run_id,
            "method": point.method,
            "distance_m": point.distance_m,
            "seed": point.seed,
            **dict(point.axis_values),
            "status": "ok" if rec.ok else "failed",
            "error": None if rec.ok else rec.error,
        }
        summary = {k: v for k, v in rec.summary.items() if k not in _SKIPPED_SUMMARY_KEYS}
        row.update(flatten(summary))
        row[f"{TIMING_PREFIX}elapsed_s"] = rec.elapsed_s  # worker's whole run, file writing included
        return row

    def rebuild_table(self, grid: Grid) -> dict[str, int]:
        """Write ``runs.parquet`` from the run directories; returns counts of ok/failed/pending."""
        rows = []
        for point in grid.points:
            rec = self.record(point.run_id)
            if rec is not None:
                rows.append(self._row(point, rec))
        lead = [*GRID_COLUMNS, *grid.axis_keys, "status", "error"]
        rest = sorted({k for r in rows for k in r} - set(lead))
        timing = [k for k in rest if k.startswith(TIMING_PREFIX)]
        columns = lead + [k for k in rest if k not in timing] + timing
        table = pa.table({c: pa.array([r.get(c) for r in rows]) for c in columns})
        tmp = self.root / f".runs.parquet.tmp-{os.getpid()}"
        pq.write_table(table, tmp)
        os.replace(tmp, self.table_path)
        n_ok = sum(r["status"] == "ok" for r in rows)
        return {"ok": n_ok, "failed": len(rows) - n_ok, "pending": len(grid.points) - len(rows)}

    def write_manifest(self, manifest: dict[str, Any]) -> None:
        write_json_atomic(self.manifest_path, manifest)
