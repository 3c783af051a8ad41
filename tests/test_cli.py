"""Bad input exits 2 with one line and leaves nothing; a SUMO failure exits 1 and says so."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from controller.cli import main


def _run_cli(args: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "controller.cli", *args], capture_output=True, text=True)


@pytest.mark.parametrize("extra, fragment", [
    (["--set", "planner.bogus=1"], "unknown key 'planner.bogus'"),
    (["--distance", "-60"], "off the main lane"),
    (["--set", "demand.ramp_veh_per_h=-200"], "demand.ramp_veh_per_h: must be >= 0"),
    (["--seed", "abc"], "invalid int value: 'abc'"),
    (["--method", "teleport"], "invalid choice"),
])
def test_bad_input_exit_2_one_line_no_dir(paper_toml, tmp_path, extra, fragment):
    out = tmp_path / "run"
    proc = _run_cli(["run", str(paper_toml), "--out", str(out), *extra])
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()
    assert not any(tmp_path.iterdir())


def test_missing_and_malformed_scenario(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "r")]) == 2
    assert "not found" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[run]\nstep_s = = 1\n")
    assert main(["run", str(bad), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "malformed TOML" in err[0]
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("net_text, message", [
    ('<?xml version="1.0"?>\n<net version="1.20">\n<edge id="E0">\n</net>\n', "expected end of tag 'edge'"),
    ("<net>", "sumo exited with code"),  # SUMO 1.28 crashes on this one without a message
])
def test_sumo_failure_exit_1_run_dir_says_failed(root, tmp_path, capsys, net_text, message):
    net = tmp_path / "broken.net.xml"
    net.write_text(net_text)
    scen = tmp_path / "s.toml"
    scen.write_text((root / "scenarios" / "paper.toml").read_text().replace(
        'net_file = "../sumo_net/ramp.net.xml"', f'net_file = "{net}"'))
    out = tmp_path / "run"
    assert main(["run", str(scen), "--out", str(out), "--method", "sumo", "--set", "run.warmup_s=1.0"]) == 1
    err = capsys.readouterr().err
    assert "SUMO failed" in err and message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not (out / "summary.json").exists()
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "failed" and status["error"]


def test_failed_rerun_keeps_the_earlier_complete_run(root, paper_toml, tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(paper_toml), "--out", str(out), "--method", "sumo", "--set", "run.warmup_s=2.0"]) == 0
    before = (out / "summary.json").read_bytes()
    net = tmp_path / "broken.net.xml"
    net.write_text("<net>")
    scen = tmp_path / "s.toml"
    shutil.copy(paper_toml, scen)
    scen.write_text(paper_toml.read_text().replace('net_file = "../sumo_net/ramp.net.xml"', f'net_file = "{net}"'))
    assert main(["run", str(scen), "--out", str(out), "--method", "sumo"]) == 1
    assert (out / "summary.json").read_bytes() == before
    assert json.loads((tmp_path / "run.failed" / "status.json").read_text())["status"] == "failed"
