"""The run directory: its file names, and the one way a run directory comes into being.

A run is written into a temporary sibling (``.<name>.partial-<pid>-<hex>``,
:func:`controller.files.temp_sibling`) and renamed into place when it is complete, ok or
failed, with ``status.json`` saying which; so a directory whose name has no leading dot
is always complete, whenever the process is killed. A file-system error (disk full, ...)
publishes nothing: the temporary directory is removed and the error raised.
``rampctl run`` and the sweep workers both go through :func:`produce`.
"""

from __future__ import annotations

import errno
import os
import shutil
import socket
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from controller.config import Scenario
from controller.errors import InputError, SimulationError
from controller.files import publish, temp_sibling, write_json_atomic

NET = "ramp.net.xml"  # the net the run used, copied in
SCENARIO = "scenario.json"  # the scenario as run (net_file pointing at NET)
DEMAND = "demand.rou.xml"
STATUS = "status.json"
SUMMARY = "summary.json"
STEPS = "steps.parquet"
EVENTS = "events.parquet"
CONTACTS = "contacts.parquet"
CANDIDATES = "candidates.parquet"  # the proposed method's first plan (Figs 2-3), when it planned
CANDIDATE_PATHS = "candidate_paths.parquet"


def write_inputs(sc: Scenario, run_dir: Path) -> tuple[Path, Path]:
    """Copy the net and store the scenario, so the directory alone reruns the run; returns
    (net, demand path to write)."""
    net = run_dir / NET
    shutil.copyfile(sc.net_path, net)
    stored = sc.to_dict()
    write_json_atomic(run_dir / SCENARIO, {**stored, "road": {**stored["road"], "net_file": NET}})
    return net, run_dir / DEMAND


def write_table(run_dir: Path, name: str, table: pd.DataFrame) -> None:
    """``name``: a file name of this module, or ``<method artifact>.parquet``."""
    path = run_dir / name
    try:
        table.to_parquet(path, index=False)
    except OSError as exc:  # pyarrow's errors name no file
        raise OSError(exc.errno or errno.EIO, exc.strerror or str(exc), str(path)) from None


def describe_error(exc: BaseException) -> str:
    """Our own errors speak for themselves; anything else gets its type name."""
    if isinstance(exc, (SimulationError, InputError)):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"


def _write_status(tmp: Path, final: Path, status: dict[str, Any]) -> None:
    # messages must not mention the temporary name: tables are compared across sweeps
    text = {k: v.replace(str(tmp), str(final)) if isinstance(v, str) else v for k, v in status.items()}
    write_json_atomic(tmp / STATUS, text)


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


@dataclass(frozen=True)
class Produced:
    """What :func:`produce` left: where, and the failure if the run failed."""

    path: Path
    elapsed_s: float
    error: BaseException | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


def produce(final: Path, work: Callable[[Path], object], *, failed_to: Path | None = None) -> Produced:
    """Run ``work(tmp)`` in a temporary sibling of ``final`` and publish it as ``final``.

    A failure (any Exception) is published too, at ``failed_to`` (default ``final``), with
    ``status.json`` naming the error and no ``summary.json``. An interruption (Ctrl-C,
    SystemExit) or a file-system error (OSError: the directory could not be written)
    removes the temporary directory and propagates: nothing half-written stays.
    """
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_sibling(final)
    tmp.mkdir()
    try:
        t0 = time.perf_counter()
        error: Exception | None = None
        try:
            work(tmp)
            status: dict[str, Any] = {"status": "ok"}
        except Exception as exc:
            if isinstance(exc, OSError) and not isinstance(exc, ConnectionError):
                # the file system failed (a socket to SUMO is not it): nothing sound to publish
                where = str(exc.filename).replace(str(tmp), str(final)) if exc.filename else None
                raise OSError(exc.errno, exc.strerror or str(exc), where) from None
            (tmp / SUMMARY).unlink(missing_ok=True)
            error = exc
            status = {"status": "failed", "error": describe_error(exc), "traceback": traceback.format_exc()}
        elapsed = time.perf_counter() - t0
        dest = final if error is None or failed_to is None else failed_to
        status.update(elapsed_s=elapsed, worker=worker_name())
        _write_status(tmp, dest, status)
        publish(tmp, dest)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)  # gone already when published
    return Produced(dest, elapsed, error)


def record_failure(final: Path, error: str) -> None:
    """Publish a failed run directory for a run whose worker could not report (it died)."""
    tmp = temp_sibling(final)
    tmp.mkdir(parents=True)
    try:
        _write_status(tmp, final, {"status": "failed", "error": error, "elapsed_s": None, "worker": None})
        publish(tmp, final)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
