"""What a sweep worker runs: one grid point into ``runs/<run_id>/``, published atomically.

``run_point`` is a module-level function of plain, picklable data, so the same function
runs in a local process pool and on a Dask worker. It never raises for a failed run: the
run directory then holds ``status.json`` with the error and no ``summary.json``.

Every temporary entry in ``runs/`` starts with a dot (``.<run_id>.partial-...`` while a run
is being written, ``.<run_id>.old-...`` for a moment while a redone run replaces an earlier
one), so a directory without a leading dot is always complete, whenever the sweep is killed.
"""

from __future__ import annotations

import os
import shutil
import socket
import time
import traceback
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .config import from_dict
from .errors import InputError, SimulationError
from .loop import RunSpec, execute_run
from .runlog import write_json_atomic

TEMP_PREFIX = "."


@dataclass(frozen=True)
class RunTask:
    """One grid point as plain data (pickles to any worker that has the package installed)."""

    run_id: str
    scenario: dict[str, Any]  # Scenario.to_dict() of this point's scenario (overrides and axis values applied)
    base_dir: str  # resolves road.net_file; workers need the same file system (true on one host)
    distance_m: float
    seed: int
    method: str
    runs_dir: str


@dataclass(frozen=True)
class RunOutcome:
    run_id: str
    ok: bool
    error: str | None
    elapsed_s: float


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _temp_dir(runs_dir: Path, run_id: str, kind: str) -> Path:
    return runs_dir / f"{TEMP_PREFIX}{run_id}.{kind}-{os.getpid()}-{uuid.uuid4().hex[:8]}"


def describe_error(exc: BaseException) -> str:
    """Our own errors speak for themselves; anything else gets its type name."""
    if isinstance(exc, (SimulationError, InputError)):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"


def publish(tmp: Path, final: Path) -> None:
    """Rename a finished temporary run directory to its final name, replacing an earlier run."""
    try:
        os.replace(tmp, final)
        return
    except OSError:
        if not final.exists():
            raise
    # os.replace cannot overwrite a non-empty directory: move the old one aside first
    old = _temp_dir(final.parent, final.name, "old")
    os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)


def _write_status(run_dir: Path, status: dict[str, Any], *, tmp: Path, final: Path) -> None:
    # messages must not mention the temporary name: the table is compared across sweeps
    text = {k: v.replace(str(tmp), str(final)) if isinstance(v, str) else v for k, v in status.items()}
    write_json_atomic(run_dir / "status.json", text)


def run_point(task: RunTask) -> RunOutcome:
    """Run one grid point into ``<runs_dir>/<run_id>/`` (ok or failed; never half-written)."""
    t0 = time.perf_counter()
    runs_dir = Path(task.runs_dir)
    final = runs_dir / task.run_id
    tmp = _temp_dir(runs_dir, task.run_id, "partial")
    tmp.mkdir(parents=True)
    status: dict[str, Any]
    try:
        sc = from_dict(task.scenario, base_dir=task.base_dir)
        execute_run(sc, RunSpec(distance_m=task.distance_m, seed=task.seed, method=task.method), tmp)
        status = {"status": "ok"}
    except Exception as exc:  # recorded, the sweep goes on; KeyboardInterrupt etc. leave a partial dir
        (tmp / "summary.json").unlink(missing_ok=True)
        status = {"status": "failed", "error": describe_error(exc), "traceback": traceback.format_exc()}
    elapsed = time.perf_counter() - t0
    status.update(elapsed_s=elapsed, worker=_worker_name())
    _write_status(tmp, status, tmp=tmp, final=final)
    publish(tmp, final)
    return RunOutcome(task.run_id, status["status"] == "ok", status.get("error"), elapsed)


def record_failure(runs_dir: Path, run_id: str, error: str) -> RunOutcome:
    """Publish a failed run directory for a point whose worker could not report (it died)."""
    final = runs_dir / run_id
    tmp = _temp_dir(runs_dir, run_id, "partial")
    tmp.mkdir(parents=True)
    _write_status(tmp, {"status": "failed", "error": error, "elapsed_s": None, "worker": None}, tmp=tmp, final=final)
    publish(tmp, final)
    return RunOutcome(run_id, False, error, 0.0)
