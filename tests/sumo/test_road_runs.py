"""Runs on the net's own geometry: a net from default netconvert, and the FV placed anywhere
on the main lane (beyond the ramp end too) exactly where the distance says."""

from __future__ import annotations

import json
import subprocess

import pandas as pd
import pytest

from controller.cli import main
from controller.sumo.tools import sumo_binary


@pytest.fixture(scope="module")
def default_net(root, tmp_path_factory):
    """``sumo_net/ramp.*.xml`` through netconvert with its defaults: offsets normalised (lane
    centres at y = -1.75 and -5.25) and junction-internal lanes kept."""
    out = tmp_path_factory.mktemp("net") / "default.net.xml"
    files = ["--node-files", "ramp.nod.xml", "--edge-files", "ramp.edg.xml", "--connection-files", "ramp.con.xml"]
    proc = subprocess.run(
        [sumo_binary("netconvert"), *files, "--output-file", str(out)],
        cwd=root / "sumo_net",
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert 'shape="0.00,-5.25 180.00,-5.25"' in out.read_text()
    return out


@pytest.mark.parametrize("distance", [-5.0, 5.0])
def test_a_default_netconvert_net_merges_on_its_own_lane_centres(default_net, tmp_path, capsys, distance):
    scen = tmp_path / "mine.toml"
    scen.write_text(f'[road]\nnet_file = "{default_net}"\n[run]\nwarmup_s = 10.0\n')
    out = tmp_path / "run"
    assert main(["run", str(scen), "--distance", str(distance), "--seed", "1", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["merged"] is True and s["collisions"] == 0
    steps = pd.read_parquet(out / "steps.parquet")
    assert steps["av_y_m"].iloc[0] == -5.25 and steps["av_y_m"].iloc[-1] == pytest.approx(-1.75, abs=1e-6)
    assert steps["fv_y_m"].iloc[0] == -1.75 and steps["rv_y_m"].iloc[0] == -5.25


def test_a_scenario_that_contradicts_the_net_is_refused_before_sumo(default_net, tmp_path, capsys):
    scen = tmp_path / "mine.toml"
    scen.write_text(f'[road]\nnet_file = "{default_net}"\nmain_lane_y_m = 0.0\nramp_lane_y_m = -3.5\n')
    assert main(["run", str(scen), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the scenario says 0 m but the net" in err[0] and "has -1.75 m" in err[0]
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("distance", [150.0, 205.0, 210.0])
def test_the_fv_starts_exactly_at_the_distance_beyond_the_ramp_end(paper_toml, tmp_path, distance):
    out = tmp_path / "run"
    args = ["--method", "sumo", "--set", "run.warmup_s=5", "--set", "run.max_duration_s=1"]
    assert main(["run", str(paper_toml), "--distance", str(distance), "--seed", "1", "--out", str(out), *args]) == 0
    first = pd.read_parquet(out / "steps.parquet").iloc[0]
    assert first["t_rel_s"] == 0.0
    assert first["fv_x_m"] - first["av_x_m"] == distance  # 40 m + distance, on E1 past the ramp end
    assert first["fv_y_m"] == 0.0
    assert json.loads((out / "summary.json").read_text())["distance_m"] == distance


def test_a_distance_off_the_main_lane_names_the_valid_range(paper_toml, tmp_path, capsys):
    assert main(["run", str(paper_toml), "--distance", "211", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "x=251 m, off the main lane [4.5, 250] m (distances -35.5 to 210 m)" in err
