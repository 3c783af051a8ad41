"""A SUMO that does not exit after the last step (sumo-gui 1.28 under Xvfb, now and then) is
ended after a timeout, and the run still completes and reports.

The hang is made on purpose: the SUMO process is stopped (SIGSTOP) at the run's last step,
so it neither answers the close nor exits. Each case runs in a child process with a
deadline, so a close that waits for ever fails the test instead of hanging pytest.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

XVFB_RUN = shutil.which("xvfb-run")
DEADLINE_S = 90  # the run takes a few seconds, the shutdown timeout 10 s

# The child: a run whose SUMO (a child process of it, found in /proc) is frozen at the last step.
PROGRAM = textwrap.dedent(
    """
    import json, os, signal, sys
    from pathlib import Path
    from controller.config import load_scenario
    from controller.run.loop import run_to_dir
    from controller.run.spec import RunSpec

    def sumo_children():
        pids = []
        for entry in Path("/proc").iterdir():
            if entry.name.isdigit():
                try:
                    stat = (entry / "stat").read_text()
                except OSError:
                    continue
                comm, rest = stat[stat.index("(") + 1 : stat.rindex(")")], stat[stat.rindex(")") + 2 :].split()
                if comm.startswith("sumo") and int(rest[1]) == os.getpid():
                    pids.append(int(entry.name))
        return pids

    frozen = []

    def freeze_at_the_end(sim, snap, method):
        road_end = 250.0 - 0.5  # the loop's own end test (controller/run/loop.py)
        if not frozen and snap.av.x_m + snap.av.speed_mps * 0.1 >= road_end:
            frozen.extend(sumo_children())
            for pid in frozen:
                os.kill(pid, signal.SIGSTOP)

    sc = load_scenario(sys.argv[1], ["run.warmup_s=5"])
    out = Path(sys.argv[2])
    gui = sys.argv[3] == "gui"
    summary = run_to_dir(sc, RunSpec(0.0, 3, "proposed", "traci"), out, gui=gui, on_step=freeze_at_the_end)
    alive = [pid for pid in frozen if Path(f"/proc/{pid}").exists()]  # an ended child is also reaped
    print(json.dumps({"frozen": frozen, "alive": alive, "merged": summary["merged"]}))
    """
)


def _run(cmd: list[str]) -> subprocess.CompletedProcess:
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=DEADLINE_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the child and the SUMO it froze
        proc.communicate()
        pytest.fail(f"the run did not return within {DEADLINE_S} s: SUMO's hang at shutdown was not ended")
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def _check(proc: subprocess.CompletedProcess, out: Path, name: str) -> None:
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["frozen"] and report["alive"] == [], report  # it was frozen, and it was ended
    assert report["merged"] is True
    assert f"rampctl: warning: {name} did not exit within 10 s after the last step and was ended" in proc.stderr
    assert json.loads((out / "status.json").read_text())["status"] == "ok"
    assert (out / "summary.json").is_file() and (out / "steps.parquet").is_file()


def test_a_hung_sumo_is_ended_and_the_run_completes(paper_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = _run([sys.executable, "-c", PROGRAM, str(paper_toml), str(out), "headless"])
    _check(proc, out, "sumo")


@pytest.mark.gui
@pytest.mark.skipif(XVFB_RUN is None, reason="xvfb-run not found: `make sysdeps` installs xvfb and xauth")
def test_a_sumo_gui_that_hangs_at_shutdown_is_ended_and_the_run_reported(paper_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    xvfb = [str(XVFB_RUN), "-a", "-s", "-screen 0 1600x900x24"]
    proc = _run([*xvfb, sys.executable, "-c", PROGRAM, str(paper_toml), str(out), "gui"])
    _check(proc, out, "sumo-gui")
