"""The sweep grid and the sweep command's refusals, all before any run starts (no SUMO).

The sweeps themselves (real SUMO) are tests/slow/test_sweep.py.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from controller.cli import main
from controller.config import load_scenario
from controller.errors import InputError
from controller.sweep.grid import build_grid, run_id

SMALL = [
    "--set",
    "sweep.methods=['sumo']",
    "--set",
    "sweep.distances_m=[-5.0, 0.0, 5.0]",
    "--set",
    "sweep.trials=2",
    "--set",
    "run.warmup_s=5",
]


def sweep_cli(paper_toml: Path, out: Path, *extra: str) -> int:
    return main(["sweep", str(paper_toml), "--out", str(out), *extra])


def test_grid_order_ids_and_axes(paper_toml: Path) -> None:
    sc = load_scenario(
        paper_toml,
        [
            "sweep.methods=['sumo']",
            "sweep.distances_m=[-1.5, 0, 2]",
            "sweep.trials=2",
            "sweep.first_seed=7",
            'sweep.axes={"decision.threshold_s"=[0, 1]}',
        ],
    )
    grid = build_grid(sc)
    assert len(grid.points) == 1 * 2 * 3 * 2
    assert grid.points[0].run_id == "sumo_d-01.5_s7_decision.threshold_s=0"
    assert grid.points[-1].run_id == "sumo_d+02.0_s8_decision.threshold_s=1"
    assert grid.axes == (("decision.threshold_s", (0.0, 1.0)),)  # coerced by the scenario's rules
    assert [p.seed for p in grid.points[:2]] == [7, 8]
    assert len({p.run_id for p in grid.points}) == len(grid.points)


def test_run_id_keeps_precision_and_hashes_unsafe_values() -> None:
    assert run_id("sumo", 0.25, 0, ()) != run_id("sumo", 0.2, 0, ())
    assert run_id("sumo", -0.0 + 0.0, 3, ()) == "sumo_d+00.0_s3"
    hashed = run_id("sumo", 0.0, 0, (("road.net_file", "../other/net.xml"),))
    assert "/" not in hashed and "_axes-" in hashed


@pytest.mark.parametrize(
    "override, key",
    [
        ("sweep.distances_m=[0, 0]", "sweep.distances_m"),
        ("sweep.distances_m=[-100]", "off the main lane"),
        ('sweep.axes={"decision.threshold_s"=[-1]}', "decision.threshold_s"),
        ('sweep.axes={"planner.d_max_m"=[5]}', "planner.d_max_m"),
        ('sweep.axes={"av.start_x_m"=[15], "av.rv_gap_m"=[5]}', "off the main lane"),
    ],
)
def test_bad_grid_is_an_input_error(paper_toml: Path, override: str, key: str) -> None:
    with pytest.raises(InputError, match=key.replace(".", r"\.")):
        build_grid(load_scenario(paper_toml, [override]))


# -- bad input: exit 2, one line -------------------------------------------------------------------
@pytest.mark.parametrize(
    "args",
    [
        ["--set", "nope.key=1"],
        ["--set", 'sweep.axes={"nope.key"=[1, 2]}'],
        ["--workers", "0"],
        ["--workers", "two"],
        ["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
    ],
)
def test_bad_input_exits_2_with_one_line(
    args: list[str], paper_toml: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert sweep_cli(paper_toml, tmp_path / "out", *args) == 2
    err = capsys.readouterr().err
    assert err.startswith("rampctl: error:") and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_missing_scenario_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_non_sweep_directory_is_refused(paper_toml: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    assert sweep_cli(paper_toml, tmp_path, *SMALL) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(tmp_path) in err
    assert os.listdir(tmp_path) == ["notes.txt"]
