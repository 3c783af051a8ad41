"""Bad input to ``rampctl run`` exits 2 with one line and leaves nothing (SUMO is never started)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from controller.cli import main


def _run_cli(args: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "controller.cli", *args], capture_output=True, text=True)


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--set", "planner.bogus=1"], "unknown key 'planner.bogus'"),
        (["--distance", "-60"], "off the main lane"),
        (["--set", "demand.ramp_veh_per_h=-200"], "demand.ramp_veh_per_h: must be >= 0"),
        (["--seed", "abc"], "invalid int value: 'abc'"),
        (["--method", "teleport"], "invalid choice"),
        (["--set", "decision.gap_period_s=12"], "decision.gap_period_s: must be <= decision.gap_horizon_s"),
        (["--set", "planner.search_period_s=-0.1"], "planner.search_period_s: must be >= 0"),
    ],
)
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


def test_a_road_value_that_contradicts_the_net_exits_2_naming_both(paper_toml, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(paper_toml), "--set", "road.ramp_length_m=200", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "road.ramp_length_m: the scenario says 200 m" in err[0] and "has 180 m" in err[0]
    assert not out.exists() and list(tmp_path.iterdir()) == []
