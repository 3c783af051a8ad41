"""A SUMO failure exits 1 and says so, the run directory says it failed; real runs at
random distances and seeds exit 0 (bad input, which stops before SUMO: tests/unit/test_cli_input.py)."""

from __future__ import annotations

import json
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controller.cli import main

ROOT = Path(__file__).resolve().parents[2]


def _scenario_on_a_net_sumo_refuses(root: Path, tmp_path: Path) -> Path:
    """A net sumolib reads (so the road geometry is fine) but SUMO refuses to load."""
    net = tmp_path / "broken.net.xml"
    good = (root / "sumo_net" / "ramp.net.xml").read_text()
    net.write_text(good.replace('type="dead_end" x="250.00"', 'type="bogus" x="250.00"'))
    scen = tmp_path / "s.toml"
    scen.write_text(
        (root / "scenarios" / "paper.toml")
        .read_text()
        .replace('net_file = "../sumo_net/ramp.net.xml"', f'net_file = "{net}"')
    )
    return scen


def test_sumo_failure_exit_1_run_dir_says_failed(root, tmp_path, capsys):
    scen = _scenario_on_a_net_sumo_refuses(root, tmp_path)
    out = tmp_path / "run"
    assert main(["run", str(scen), "--out", str(out), "--method", "sumo", "--set", "run.warmup_s=1.0"]) == 1
    err = capsys.readouterr().err
    assert "SUMO failed" in err and "is not a valid node type" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not (out / "summary.json").exists()
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "failed" and status["error"]


def test_failed_rerun_keeps_the_earlier_complete_run(root, paper_toml, tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(paper_toml), "--out", str(out), "--method", "sumo", "--set", "run.warmup_s=2.0"]) == 0
    before = (out / "summary.json").read_bytes()
    scen = _scenario_on_a_net_sumo_refuses(root, tmp_path)
    assert main(["run", str(scen), "--out", str(out), "--method", "sumo", "--force"]) == 1
    assert (out / "summary.json").read_bytes() == before
    assert json.loads((tmp_path / "run.failed" / "status.json").read_text())["status"] == "failed"


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(distance=st.integers(-15, 15), seed=st.integers(0, 2**31 - 1))
def test_real_runs_at_random_distances_and_seeds(capsys, tmp_path_factory, distance, seed):
    out = tmp_path_factory.mktemp("cli") / "run"
    capsys.readouterr()
    code = main(
        [
            "run",
            str(ROOT / "scenarios" / "paper.toml"),
            "--distance",
            str(distance),
            "--seed",
            str(seed),
            "--set",
            "run.warmup_s=5.0",
            "--out",
            str(out),
        ]
    )
    printed, err = capsys.readouterr()
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["distance_m"] == distance and summary["seed"] == seed and summary["status"] == "ok"
    assert json.loads(printed.splitlines()[0])["seed"] == seed
