"""``rampctl sweep``: the scenario's ``[sweep]`` grid, headless, on local processes or Dask.

Layout of ``DIR`` (see sweep_store / sweep_worker for the guarantees):

- ``runs/<run_id>/``: one ``rampctl run`` directory per grid point, plus ``status.json``
  (ok, or failed with the error); it appears under its final name only when complete.
- ``runs.parquet``: one row per grid point that has a run directory, rebuilt from them.
- ``manifest.json``: scenario and its sha256, grid, versions, times, workers, scheduler.
- ``workers.log``: what local workers printed (SUMO warnings, crash reports), appended.

Results do not depend on the number of workers or on the scheduler: every run is seeded
by its grid point, and only the ``timing_*`` columns of ``runs.parquet`` hold wall times.
"""

from __future__ import annotations

import argparse
import os
import platform
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from tqdm import tqdm

from controller import __version__
from controller.config import Scenario, load_scenario
from controller.errors import InputError, Terminated
from controller.outputs import SWEEP, claim
from controller.subcommand import add_command
from controller.sumo.tools import sumo_version
from controller.sweep.grid import Grid, GridPoint, build_grid
from controller.sweep.pool import DaskPool, LocalPool, Pool, RunFn, Scheduler
from controller.sweep.store import SweepDir
from controller.sweep.worker import RunOutcome, RunTask, run_point


@dataclass(frozen=True)
class SweepOptions:
    out_dir: Path
    workers: int | None = None  # local worker processes; None: os.cpu_count()
    scheduler: str | None = None  # dask.distributed address; then no local pool
    resume: bool = False  # continue the sweep in out_dir (its [sweep] table may have grown)
    force: bool = False  # replace the sweep in out_dir
    progress: bool = True
    grace_s: float = 5.0  # after Ctrl-C or SIGTERM, how long running runs may still finish


@dataclass(frozen=True)
class SweepResult:
    n_runs: int  # grid points
    n_skipped: int  # already complete (--resume)
    n_ok: int  # over the whole grid, from the run directories
    n_failed: int
    n_pending: int  # no run directory yet (interrupted)
    wall_s: float
    stopped_by: str | None  # "interrupted" (Ctrl-C) or "terminated" (SIGTERM); None: ran to the end
    n_outside: int = 0  # earlier run directories that are not points of this grid (kept)

    @property
    def interrupted(self) -> bool:
        return self.stopped_by is not None


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _tasks(grid: Grid, todo: list[GridPoint], runs_dir: Path) -> list[RunTask]:
    as_dict = {combo: sc.to_dict() for combo, sc in grid.scenarios.items()}  # once per combination
    runs = str(runs_dir.resolve())  # absolute: a worker's working directory may differ (Dask, a later chdir)
    return [
        RunTask(
            run_id=p.run_id,
            scenario=as_dict[p.axis_values],
            base_dir=grid.scenario_for(p).base_dir,
            distance_m=p.distance_m,
            seed=p.seed,
            method=p.method,
            runs_dir=runs,
        )
        for p in todo
    ]


def _manifest(
    sc: Scenario, grid: Grid, opts: SweepOptions, previous: dict[str, Any] | None, source: dict[str, Any]
) -> dict[str, Any]:
    versions = {"package_version": __version__, "sumo_version": sumo_version(), "python": platform.python_version()}
    if opts.scheduler:
        import distributed

        versions["distributed"] = distributed.__version__  # type: ignore[attr-defined]  # missing from distributed.__all__
    start = _now()
    return {
        "scenario": sc.to_dict(),
        "scenario_sha256": sc.sha256(),
        **source,
        "grid": grid.to_dict(),
        "versions": versions,
        "first_start_time": (previous or {}).get("first_start_time", start),
        "start_time": start,
        "end_time": None,
        "state": "running",
        "resume": opts.resume,
        "workers": None,
        "scheduler": opts.scheduler,
    }


def _make_pool(opts: SweepOptions, n_todo: int, run_fn: RunFn, store: SweepDir) -> Pool:
    if opts.scheduler:
        return DaskPool(opts.scheduler, run_fn)  # its workers' output goes to the Dask worker logs
    return LocalPool(max(1, min(opts.workers or os.cpu_count() or 1, n_todo)), run_fn, log_path=store.workers_log)


_SHOWN_FAILURES = 10  # a sweep where every run fails should not bury the progress bar


class _Progress:
    """tqdm bar on stderr: rate and ETA from tqdm, done/failed/skipped counts in the postfix."""

    def __init__(self, total: int, skipped: int, enabled: bool) -> None:
        self.ok = self.failed = 0
        self.skipped = skipped
        self.bar = tqdm(
            total=total,
            unit="run",
            desc="sweep",
            file=sys.stderr,
            disable=not enabled,
            dynamic_ncols=True,
            smoothing=0.1,
        )
        self._postfix()

    def _postfix(self) -> None:
        counts = {"ok": self.ok, "failed": self.failed, "skipped": self.skipped}
        self.bar.set_postfix(ordered_dict=counts, refresh=False)

    def __call__(self, outcome: RunOutcome) -> None:
        if outcome.ok:
            self.ok += 1
        else:
            self.failed += 1
            self._tell_failure(outcome)
        self._postfix()
        self.bar.update(1)

    def _tell_failure(self, outcome: RunOutcome) -> None:
        if self.bar.disable or self.failed > _SHOWN_FAILURES + 1:
            return
        if self.failed > _SHOWN_FAILURES:
            self.bar.write("further failures are not shown; see the error column of runs.parquet", file=sys.stderr)
            return
        first_line = (outcome.error or "unknown error").strip().splitlines()[0]
        self.bar.write(f"run {outcome.run_id} failed: {first_line}", file=sys.stderr)


def run_sweep(
    sc: Scenario, opts: SweepOptions, *, source: dict[str, Any] | None = None, run_fn: RunFn = run_point
) -> SweepResult:
    """Run every grid point not already complete (with ``resume``) and rebuild the table.

    ``source`` (scenario file, overrides) goes into the manifest; ``run_fn`` is the
    worker function (tests substitute one that crashes its worker).
    """
    t0 = time.perf_counter()
    grid = build_grid(sc)
    store = SweepDir(opts.out_dir)
    _earlier_sweep(store, sc, opts)  # before creating anything in a directory we may refuse
    with store.locked():
        earlier, previous = _earlier_sweep(store, sc, opts)  # again: the lock makes it final
        if earlier and previous is None:
            store.remove_sweep()  # --force
        store.clean_temporaries()
        done = {p.run_id for p in grid.points if opts.resume and store.is_complete(p.run_id)}
        todo = [p for p in grid.points if p.run_id not in done]
        manifest = _manifest(sc, grid, opts, previous, source or {})
        store.write_manifest(manifest)  # first, so that DIR is recognisable as a sweep from now on
        store.runs.mkdir(exist_ok=True)
        state = "aborted"  # unless _execute returns
        try:
            stopped_by = _execute(grid, todo, opts, store, manifest, run_fn, skipped=len(done)) if todo else None
            state = stopped_by or "done"
        finally:  # whatever happened, the table and the manifest describe what is on disk
            counts = store.rebuild_table(grid)
            manifest.update(
                end_time=_now(),
                state=state,
                counts={**counts, "skipped": len(done), "attempted": len(todo)},
                timing_wall_s=round(time.perf_counter() - t0, 3),
            )
            store.write_manifest(manifest)
    return SweepResult(
        n_runs=len(grid.points),
        n_skipped=len(done),
        n_ok=counts["ok"],
        n_failed=counts["failed"],
        n_pending=counts["pending"],
        wall_s=time.perf_counter() - t0,
        stopped_by=stopped_by,
        n_outside=store.count_outside(grid),
    )


def _earlier_sweep(store: SweepDir, sc: Scenario, opts: SweepOptions) -> tuple[bool, dict[str, Any] | None]:
    """Whether ``out_dir`` holds an earlier sweep, and its manifest when it is to be continued
    (None: start afresh). Refuses what the options do not allow (controller.outputs)."""
    if opts.force and opts.resume:
        raise InputError("--force and --resume exclude each other: continue the sweep or replace it")
    if not claim(store.root, SWEEP, force=opts.force, resume=opts.resume):
        return False, None
    if opts.force:
        return True, None
    manifest = store.read_manifest()
    store.check_continuable(manifest, sc.to_dict())
    return True, manifest


def _execute(
    grid: Grid,
    todo: list[GridPoint],
    opts: SweepOptions,
    store: SweepDir,
    manifest: dict[str, Any],
    run_fn: RunFn,
    *,
    skipped: int,
) -> str | None:
    """Run ``todo``; "interrupted" (Ctrl-C) or "terminated" (SIGTERM) when stopped."""
    pool = _make_pool(opts, len(todo), run_fn, store)
    manifest.update(pool.describe())
    store.write_manifest(manifest)
    tasks = _tasks(grid, todo, store.runs)
    progress = _Progress(len(tasks), skipped, opts.progress)
    sched = Scheduler(pool, tasks, runs_dir=store.runs, on_outcome=progress)
    stopped_by: str | None = None
    try:
        sched.run()
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (controller.errors.Terminated)
        stopped_by = "terminated" if isinstance(exc, Terminated) else "interrupted"
        try:
            n_running = sched.cancel_pending()
            progress.bar.write(
                f"{stopped_by}: waiting up to {opts.grace_s:g} s for {n_running} running run(s) "
                f"(Ctrl-C again to stop now)",
                file=sys.stderr,
            )
            sched.drain(opts.grace_s)
        except KeyboardInterrupt:
            pass
    finally:
        progress.bar.close()
        pool.close(terminate=stopped_by is not None)
        if not opts.scheduler:
            # the local workers are gone now; any killed in the middle of a run left its
            # temporary directory behind (Dask workers may still be running theirs)
            store.clean_temporaries()
    return stopped_by


# -- command line ---------------------------------------------------------------------------
def _resume_command(a: argparse.Namespace, out: Path) -> str:
    cmd = ["rampctl", "sweep", a.scenario, "--out", str(out)]
    if a.workers is not None:
        cmd += ["--workers", str(a.workers)]
    if a.scheduler:
        cmd += ["--scheduler", a.scheduler]
    for o in a.overrides:
        cmd += ["--set", o]
    return shlex.join([*cmd, "--resume"])


def _cmd_sweep(a: argparse.Namespace) -> int:
    """Run every point of the scenario's [sweep] grid (distances x trials x methods x sweep.axes)
    into DIR/runs/<run_id>/, then DIR/runs.parquet and DIR/manifest.json. Exit 0: all ok; 1: some
    runs failed; 2: bad input; 130: interrupted (Ctrl-C); 143: terminated (SIGTERM)."""
    if a.workers is not None and a.workers < 1:
        raise InputError(f"--workers: must be >= 1, got {a.workers}")
    sc = load_scenario(a.scenario, a.overrides)
    out = Path(a.out) if a.out else Path("results") / sc.name
    opts = SweepOptions(out_dir=out, workers=a.workers, scheduler=a.scheduler, resume=a.resume, force=a.force)
    source = {"scenario_file": str(Path(a.scenario).resolve()), "overrides": list(a.overrides)}
    result = run_sweep(sc, opts, source=source)
    kept = f"; {result.n_outside} earlier runs outside this grid kept in runs/" if result.n_outside else ""
    print(
        f"{result.n_ok} ok, {result.n_failed} failed, {result.n_pending} pending of {result.n_runs} runs "
        f"({result.n_skipped} already complete) in {result.wall_s:.1f} s; table: {out / 'runs.parquet'}{kept}"
    )
    if result.stopped_by is not None:
        print(f"rampctl sweep: {result.stopped_by}; resume with: {_resume_command(a, out)}", file=sys.stderr)
        return 143 if result.stopped_by == "terminated" else 130
    return 1 if result.n_failed else 0


_EXAMPLES = """examples:
  rampctl sweep scenarios/paper.toml --out results/paper --resume
  rampctl sweep scenarios/paper.toml --set "sweep.methods=['proposed','sumo']" --set sweep.trials=20
  rampctl sweep scenarios/paper.toml --set 'sweep.axes={"decision.threshold_s"=[0.1,0.18,0.3]}'
  rampctl sweep scenarios/paper.toml --scheduler tcp://10.0.0.5:8786   # dask worker ... --nthreads 1
"""


def register_cli(sub: Any, scenario_args: Callable[[argparse.ArgumentParser], None]) -> None:
    p = add_command(
        sub,
        "sweep",
        _cmd_sweep,
        help="run the scenario's [sweep] grid headless (local processes or Dask)",
        examples=_EXAMPLES,
    )
    scenario_args(p)
    p.add_argument("--out", metavar="DIR", default=None, help="output directory (default: results/<scenario name>)")
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="local worker processes, one simulation each at a time (default: os.cpu_count())",
    )
    where.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on a dask.distributed cluster, e.g. tcp://127.0.0.1:8786 (workers: --nthreads 1)",
    )
    again = p.add_mutually_exclusive_group()
    again.add_argument(
        "--resume",
        action="store_true",
        help="continue the sweep in DIR: skip complete runs, redo failed and partial ones, add new grid points",
    )
    again.add_argument("--force", action="store_true", help="replace the sweep in DIR (nothing else)")
