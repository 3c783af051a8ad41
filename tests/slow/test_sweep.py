"""rampctl sweep with real SUMO: layout, resume after kill -9 and Ctrl-C, failures, Dask.

Grids are small (3 distances x 2 seeds, 5 s warm-up); the kill and Ctrl-C tests use 244
``sumo`` runs of ~25 ms so that the sweep is still busy when it is stopped. The whole file
takes ~45 s on 2 cores. The grid and the refusals before any run: tests/unit/test_sweep_grid.py.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from controller.cli import main
from controller.config import load_scenario
from controller.errors import SimulationError
from controller.run.rundir import produce
from controller.sweep.grid import build_grid
from controller.sweep.pool import WORKER_DIED
from controller.sweep.runner import SweepOptions, run_sweep
from controller.sweep.store import TIMING_PREFIX
from controller.sweep.worker import RunOutcome, RunTask, run_point

SHORT = ["--set", "sweep.distances_m=[-5.0, 0.0, 5.0]", "--set", "sweep.trials=2", "--set", "run.warmup_s=5"]
SMALL = ["--set", "sweep.methods=['sumo']", *SHORT]  # SUMO's own driver: runs whatever the planner's state
N_SMALL = 3 * 2
BOTH = ["--set", "sweep.methods=['sumo', 'proposed']", *SHORT]


def table(out: Path) -> pd.DataFrame:
    return pd.read_parquet(out / "runs.parquet")


def without_timing(df: pd.DataFrame) -> pd.DataFrame:
    return df[[c for c in df.columns if not c.startswith(TIMING_PREFIX)]]


def run_dirs(out: Path) -> list[str]:
    return sorted(p.name for p in (out / "runs").iterdir())


def complete_inodes(out: Path) -> dict[str, int]:
    return {
        p.name: p.stat().st_ino
        for p in (out / "runs").iterdir()
        if not p.name.startswith(".") and (p / "summary.json").is_file()
    }


def sweep_cli(paper_toml: Path, out: Path, *extra: str) -> int:
    return main(["sweep", str(paper_toml), "--out", str(out), *extra])


# -- end to end through the command line ----------------------------------------------------------
@pytest.fixture(scope="module")
def sumo_sweep(paper_toml: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sweep") / "sumo"
    assert sweep_cli(paper_toml, out, "--workers", "2", *SMALL) == 0
    return out


@pytest.fixture(scope="module")
def two_workers(paper_toml: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Both methods; the pools must agree on every row, failed ones included."""
    out = tmp_path_factory.mktemp("sweep") / "two"
    assert sweep_cli(paper_toml, out, "--workers", "2", *BOTH) in (0, 1)  # 1: some run failed, see below
    df = table(out)
    assert len(df) == 2 * N_SMALL and set(df["method"]) == {"sumo", "proposed"}
    assert (df.loc[df["method"] == "sumo", "status"] == "ok").all()
    return out


def test_layout_table_and_manifest(sumo_sweep: Path, paper_toml: Path) -> None:
    out = sumo_sweep
    sc = load_scenario(paper_toml, SMALL[1::2])
    ids = [p.run_id for p in build_grid(sc).points]
    assert run_dirs(out) == sorted(ids)
    for rid in ids:
        assert json.loads((out / "runs" / rid / "status.json").read_text())["status"] == "ok"
        assert {"summary.json", "steps.parquet", "fcd.xml", "scenario.json"} <= set(os.listdir(out / "runs" / rid))
    df = table(out)
    assert list(df["run_id"]) == ids  # grid order, whatever order the runs finished in
    assert list(df.columns[:6]) == ["run_id", "method", "distance_m", "seed", "status", "error"]
    assert (df["status"] == "ok").all() and df["error"].isna().all()
    assert set(df["method"]) == {"sumo"} and set(df["seed"]) == {0, 1}
    assert {"merged", "collisions", "mean_speed_mps", "timing_wall_s", "timing_elapsed_s"} <= set(df.columns)
    timing = [i for i, c in enumerate(df.columns) if c.startswith(TIMING_PREFIX)]
    assert timing and timing == list(range(timing[0], len(df.columns)))  # wall times last, together
    m = json.loads((out / "manifest.json").read_text())
    assert m["scenario_sha256"] == sc.sha256() and m["scenario"] == sc.to_dict()
    assert m["grid"]["n_runs"] == N_SMALL and m["grid"]["distances_m"] == [-5.0, 0.0, 5.0]
    assert m["versions"]["sumo_version"] and m["versions"]["package_version"]
    assert m["workers"] == 2 and m["scheduler"] is None and m["state"] == "done" and m["start_method"] == "forkserver"
    assert m["start_time"] <= m["end_time"] and m["counts"]["ok"] == N_SMALL


def test_resume_of_a_complete_sweep_runs_nothing(
    sumo_sweep: Path, paper_toml: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before, df_before = complete_inodes(sumo_sweep), table(sumo_sweep)
    assert sweep_cli(paper_toml, sumo_sweep, "--workers", "2", "--resume", *SMALL) == 0
    assert f"({N_SMALL} already complete)" in capsys.readouterr().out
    assert complete_inodes(sumo_sweep) == before
    pd.testing.assert_frame_equal(table(sumo_sweep), df_before)


def test_one_worker_gives_the_same_table(two_workers: Path, paper_toml: Path, tmp_path: Path) -> None:
    assert sweep_cli(paper_toml, tmp_path / "one", "--workers", "1", *BOTH) in (0, 1)
    pd.testing.assert_frame_equal(without_timing(table(tmp_path / "one")), without_timing(table(two_workers)))


# -- interruptions ---------------------------------------------------------------------------------
# sumo runs take ~25 ms: a few hundred of them keep a sweep busy for a few seconds
LONG = [
    "--set",
    "sweep.methods=['sumo']",
    "--set",
    "sweep.distances_m={start=-15, stop=15, step=0.5}",
    "--set",
    "sweep.trials=4",
    "--set",
    "run.warmup_s=5",
]
N_LONG = 61 * 4


def _start_sweep(paper_toml: Path, out: Path) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "controller.cli", "sweep", str(paper_toml), "--out", str(out), "--workers", "2", *LONG]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for_complete(out: Path, n: int, proc: subprocess.Popen[str], timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if (out / "runs").is_dir() and len(complete_inodes(out)) >= n:
            return
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        time.sleep(0.05)
    pytest.fail(f"fewer than {n} runs completed in {timeout_s} s")


def _live_session_members(sid: int) -> list[int]:
    live = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rpartition(")")[2].split()
            except OSError:
                continue
            if int(fields[3]) == sid and fields[0] != "Z":  # fields: state ppid pgrp session ...
                live.append(int(entry.name))
    return live


def _assert_every_run_once_and_ok(out: Path) -> None:
    df = table(out)
    assert len(df) == N_LONG and df["run_id"].is_unique and (df["status"] == "ok").all()
    assert run_dirs(out) == sorted(df["run_id"])  # no temporaries, no duplicates


def test_kill_9_midway_then_resume(paper_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "killed"
    proc = _start_sweep(paper_toml, out)
    try:
        _wait_for_complete(out, 10, proc)
        os.kill(proc.pid, signal.SIGKILL)  # the sweep process only: its workers must notice and exit
        proc.wait(timeout=10)
        deadline = time.monotonic() + 10
        while _live_session_members(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _live_session_members(proc.pid) == [], "workers outlived the killed sweep"
    finally:
        if _live_session_members(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
    survived = complete_inodes(out)
    assert 10 <= len(survived) < N_LONG
    visible = [p for p in (out / "runs").iterdir() if not p.name.startswith(".")]
    for run in visible:  # a run directory is visible only once complete: status first, ok ones with a summary
        status = json.loads((run / "status.json").read_text())["status"]
        assert status in ("ok", "failed"), run.name
        assert (status == "ok") == (run / "summary.json").is_file(), run.name
    assert {p.name for p in visible} >= set(survived)
    assert sweep_cli(paper_toml, out, "--workers", "2", "--resume", *LONG) == 0
    _assert_every_run_once_and_ok(out)
    after = complete_inodes(out)
    assert {k: after[k] for k in survived} == survived  # complete runs were kept, not redone


def test_ctrl_c_stops_cleanly_and_says_how_to_resume(paper_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "interrupted"
    proc = _start_sweep(paper_toml, out)
    try:
        _wait_for_complete(out, 10, proc)
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal does: the whole process group
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130
    assert "--resume" in err.splitlines()[-1] and str(out) in err.splitlines()[-1]
    assert not [n for n in os.listdir(out / "runs") if n.startswith(".")]  # running runs finished or were removed
    m = json.loads((out / "manifest.json").read_text())
    assert m["state"] == "interrupted" and m["counts"]["pending"] > 0
    assert sweep_cli(paper_toml, out, "--workers", "2", "--resume", *LONG) == 0
    _assert_every_run_once_and_ok(out)


def test_sigterm_stops_cleanly_and_says_how_to_resume(paper_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "terminated"
    proc = _start_sweep(paper_toml, out)
    try:
        _wait_for_complete(out, 10, proc)
        os.kill(proc.pid, signal.SIGTERM)  # as `kill PID`, a batch system or a CI timeout does: the sweep only
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 143, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("rampctl sweep: terminated; resume with: ") and "--resume" in last and str(out) in last
    assert not [n for n in os.listdir(out / "runs") if n.startswith(".")]  # no stray temporary folders
    assert not [n for n in os.listdir(out) if n.startswith(".")]
    m = json.loads((out / "manifest.json").read_text())
    assert m["state"] == "terminated" and m["counts"]["pending"] > 0
    assert sweep_cli(paper_toml, out, "--workers", "2", "--resume", *LONG) == 0
    _assert_every_run_once_and_ok(out)


def run_that_stalls(task: RunTask) -> RunOutcome:
    """A run that never ends once its temporary directory exists (module level: it must pickle)."""

    def work(tmp: Path) -> None:
        (tmp / "started").write_text(task.run_id)
        time.sleep(600)

    produce(Path(task.runs_dir) / task.run_id, work)
    raise AssertionError("unreachable")


STALLING_SWEEP = """
import sys
from pathlib import Path
from controller.config import load_scenario
from controller.sweep.runner import SweepOptions, run_sweep
from tests.slow.test_sweep import run_that_stalls
sc = load_scenario(sys.argv[1], ["sweep.methods=['sumo']", "sweep.distances_m=[0.0]", "sweep.trials=2"])
result = run_sweep(sc, SweepOptions(Path(sys.argv[2]), workers=2, progress=False, grace_s=0.5), run_fn=run_that_stalls)
print("interrupted" if result.interrupted else "ran to the end")
"""


def test_runs_killed_at_the_end_of_the_grace_period_leave_no_temporary_folder(
    root: Path, paper_toml: Path, tmp_path: Path
) -> None:
    """The cause of the Ctrl-C test's stray ``.partial`` folder, made certain: a run still
    going when the grace period ends is killed with its worker between the mkdir of its
    temporary directory and its publish."""
    out = tmp_path / "stalled"
    cmd = [sys.executable, "-c", STALLING_SWEEP, str(paper_toml), str(out)]
    proc = subprocess.Popen(cmd, cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while len(list(out.glob("runs/.*/started"))) < 2:  # both workers inside a run
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read() if proc.stderr else ""
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGINT)
        printed, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0 and printed.strip() == "interrupted", err
    assert os.listdir(out / "runs") == []  # killed mid-run: removed, not left as .partial


# -- growing and replacing a sweep ------------------------------------------------------------------
def test_resume_with_more_trials_distances_and_methods_runs_only_the_new_points(
    sumo_sweep: Path, paper_toml: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "grown"
    shutil.copytree(sumo_sweep, out)
    before = complete_inodes(out)
    grown = [
        "--set",
        "sweep.methods=['sumo', 'apf']",
        "--set",
        "sweep.distances_m=[-5.0, 0.0, 5.0, 10.0]",
        "--set",
        "sweep.trials=3",
        "--set",
        "run.warmup_s=5",
    ]
    assert sweep_cli(paper_toml, out, "--workers", "2", "--resume", *grown) == 0
    assert f"24 ok, 0 failed, 0 pending of 24 runs ({N_SMALL} already complete)" in capsys.readouterr().out
    after = complete_inodes(out)
    assert {k: after[k] for k in before} == before  # the old runs were kept, not redone
    df = table(out)
    assert len(df) == 24 and df["run_id"].is_unique and (df["status"] == "ok").all()
    assert set(df["seed"]) == {0, 1, 2} and set(df["distance_m"]) == {-5.0, 0.0, 5.0, 10.0}
    m = json.loads((out / "manifest.json").read_text())
    assert m["grid"]["n_runs"] == 24 and m["counts"]["skipped"] == N_SMALL and m["counts"]["attempted"] == 18


def test_force_replaces_a_sweep_and_keeps_other_files(sumo_sweep: Path, paper_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "replaced"
    shutil.copytree(sumo_sweep, out)
    (out / "figures").mkdir()
    (out / "figures" / "fig9_mean_speed.png").write_bytes(b"png")
    assert sweep_cli(paper_toml, out, "--workers", "2", "--force", *SMALL[:-2], "--set", "run.warmup_s=6") == 0
    df = table(out)
    assert len(df) == N_SMALL and (df["status"] == "ok").all()
    assert json.loads((out / "manifest.json").read_text())["scenario"]["run"]["warmup_s"] == 6.0
    assert (out / "figures" / "fig9_mean_speed.png").read_bytes() == b"png"
    assert not [n for n in os.listdir(out) if n.startswith(".")]


# -- failures --------------------------------------------------------------------------------------
def test_failing_runs_are_recorded_and_resume_redoes_them(root: Path, paper_toml: Path, tmp_path: Path) -> None:
    # a net whose geometry is fine but which SUMO refuses to load: a real failure inside the run
    bad_net = tmp_path / "bad.net.xml"
    good_net = root / "sumo_net" / "ramp.net.xml"
    bad_net.write_text(good_net.read_text().replace('type="dead_end" x="250.00"', 'type="bogus" x="250.00"'))
    grid = [
        "--set",
        "sweep.methods=['sumo']",
        "--set",
        "sweep.distances_m=[-5.0, 5.0]",
        "--set",
        "sweep.trials=1",
        "--set",
        "run.warmup_s=5",
        "--set",
        f'sweep.axes={{"road.net_file"=["{good_net}", "{bad_net}"]}}',
    ]
    out = tmp_path / "failing"
    assert sweep_cli(paper_toml, out, "--workers", "2", *grid) == 1
    df = table(out)
    assert len(df) == 4
    ok, failed = df[df["road.net_file"] == str(good_net)], df[df["road.net_file"] == str(bad_net)]
    assert (ok["status"] == "ok").all() and ok["error"].isna().all()
    assert (failed["status"] == "failed").all()
    assert failed["error"].str.contains("not a valid node type").all()
    assert failed["merged"].isna().all()
    before = complete_inodes(out)
    failed_inodes = {r: (out / "runs" / r).stat().st_ino for r in failed["run_id"]}
    assert sweep_cli(paper_toml, out, "--workers", "2", "--resume", *grid) == 1
    assert complete_inodes(out) == before
    assert all((out / "runs" / r).stat().st_ino != ino for r, ino in failed_inodes.items())  # redone
    pd.testing.assert_frame_equal(without_timing(table(out)), without_timing(df))


def crash_worker_on_seed_1_at_0m(task: RunTask) -> RunOutcome:
    """A run function whose worker process dies on one grid point (module level: it must pickle)."""
    if task.seed == 1 and task.distance_m == 0.0:
        print(f"killing the worker of {task.run_id}", file=sys.stderr, flush=True)
        os._exit(3)
    return run_point(task)


def test_a_run_that_kills_its_worker_is_isolated_and_recorded(paper_toml: Path, tmp_path: Path) -> None:
    sc = load_scenario(
        paper_toml, ["sweep.methods=['sumo']", "sweep.distances_m=[-5.0, 0.0, 5.0]", "sweep.trials=2", "run.warmup_s=5"]
    )
    result = run_sweep(
        sc, SweepOptions(out_dir=tmp_path / "crash", workers=2, progress=False), run_fn=crash_worker_on_seed_1_at_0m
    )
    assert (result.n_ok, result.n_failed, result.n_pending) == (5, 1, 0)
    df = table(tmp_path / "crash").set_index("run_id")
    assert df.loc["sumo_d+00.0_s1", "status"] == "failed"
    assert df.loc["sumo_d+00.0_s1", "error"] == WORKER_DIED
    assert "killing the worker of sumo_d+00.0_s1" in (tmp_path / "crash" / "workers.log").read_text()


def crash_every_worker(task: RunTask) -> RunOutcome:
    os._exit(3)


def test_workers_that_always_die_stop_the_sweep(paper_toml: Path, tmp_path: Path) -> None:
    sc = load_scenario(paper_toml, ["sweep.methods=['sumo']", "sweep.distances_m=[-5.0, 0.0, 5.0]", "sweep.trials=4"])
    with pytest.raises(SimulationError, match="died"):
        run_sweep(sc, SweepOptions(out_dir=tmp_path / "dying", workers=2, progress=False), run_fn=crash_every_worker)
    m = json.loads((tmp_path / "dying" / "manifest.json").read_text())
    assert m["state"] == "aborted" and m["counts"]["ok"] == 0 and m["counts"]["pending"] > 0
    assert (table(tmp_path / "dying")["error"] == WORKER_DIED).all()


# -- Dask ------------------------------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    distributed = pytest.importorskip("distributed")
    dask_cli = Path(sys.executable).with_name("dask")
    if not dask_cli.is_file():
        pytest.skip("the dask command line is not installed next to this Python")
    address = f"tcp://127.0.0.1:{_free_port()}"
    cwd = tmp_path_factory.mktemp("dask")
    common = {"cwd": cwd, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [
        subprocess.Popen(
            [str(dask_cli), "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1], "--no-dashboard"],
            **common,
        )
    ]
    try:
        procs.append(
            subprocess.Popen(
                [
                    str(dask_cli),
                    "worker",
                    address,
                    "--nthreads",
                    "1",
                    "--nworkers",
                    "2",
                    "--no-dashboard",
                    "--memory-limit",
                    "0",
                ],
                **common,
            )
        )
        with distributed.Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()


def test_dask_gives_the_local_pool_results(
    dask_cluster: str, two_workers: Path, paper_toml: Path, tmp_path: Path
) -> None:
    out = tmp_path / "dask"
    assert sweep_cli(paper_toml, out, "--scheduler", dask_cluster, *BOTH) in (0, 1)
    assert run_dirs(out) == run_dirs(two_workers)
    pd.testing.assert_frame_equal(without_timing(table(out)), without_timing(table(two_workers)))
    m = json.loads((out / "manifest.json").read_text())
    assert m["scheduler"] == dask_cluster and m["workers"] == 2


@pytest.mark.parametrize(
    "resume, fragment",
    [
        ([], "holds an earlier sweep directory; --resume continues it, --force replaces it"),
        (["--resume"], "different scenario (run.warmup_s: 5.0 there, 6.0 now)"),
    ],
)
def test_directory_of_another_scenario_is_refused(
    sumo_sweep: Path, paper_toml: Path, resume: list[str], fragment: str, capsys: pytest.CaptureFixture[str]
) -> None:
    before = complete_inodes(sumo_sweep)
    assert sweep_cli(paper_toml, sumo_sweep, *SMALL, "--set", "run.warmup_s=6", *resume) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(sumo_sweep) in err and fragment in err, err
    assert complete_inodes(sumo_sweep) == before
