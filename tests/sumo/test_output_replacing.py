"""``--force`` replaces an earlier run, and a file system that fails during a run (a full disk)
gives one line, exit 1, and no half-written output; the refusals before any work are in
tests/unit/test_outputs.py.

A full disk is made with RLIMIT_FSIZE in the child (SIGXFSZ ignored): every write past the
limit fails with EFBIG, as a full disk fails with ENOSPC, for SUMO's writes and Python's alike.
"""

from __future__ import annotations

import json
import resource
import signal
import subprocess
import sys

import pytest

from controller.cli import main

CLI = [sys.executable, "-m", "controller.cli"]
QUICK = ["--set", "run.warmup_s=5"]


def test_force_replaces_an_earlier_run_and_leaves_nothing_beside(paper_toml, tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(paper_toml), "--out", str(out), "--method", "sumo", "--seed", "1", *QUICK]) == 0
    assert main(["run", str(paper_toml), "--out", str(out), "--method", "sumo", "--seed", "2", *QUICK, "--force"]) == 0
    assert json.loads((out / "summary.json").read_text())["seed"] == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no .run.old-<pid>, no .partial


def _limit_file_size(limit_bytes: int):
    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails instead of killing
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    return limit


@pytest.mark.parametrize(
    "method, limit_bytes, file_name",
    [
        ("sumo", 40_000, "fcd.xml"),  # SUMO's own output: SUMO goes on and leaves it cut short
        ("proposed", 120_000, "candidate_paths.parquet"),  # one of the run's tables
    ],
)
def test_a_full_disk_during_a_run_is_one_line_and_publishes_nothing(
    paper_toml, tmp_path, tree_digest, method, limit_bytes, file_name
):
    earlier = tmp_path / "run"
    assert main(["run", str(paper_toml), "--out", str(earlier), "--method", "sumo", *QUICK]) == 0
    before = tree_digest(tmp_path)
    for out, extra in ((tmp_path / "new", []), (earlier, ["--force"])):
        cmd = [*CLI, "run", str(paper_toml), "--out", str(out), "--method", method, *QUICK, *extra]
        proc = subprocess.run(cmd, capture_output=True, text=True, preexec_fn=_limit_file_size(limit_bytes))
        assert proc.returncode == 1, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
        assert lines[0].startswith(f"rampctl: error: cannot write {out / file_name}"), lines[0]
        assert tree_digest(tmp_path) == before  # nothing new, no temporaries, the earlier run untouched
