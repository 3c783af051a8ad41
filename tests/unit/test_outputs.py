"""Outputs never replace what the command did not write (controller/outputs.py).

Every refusal here comes before any work (no SUMO may start in tests/unit): exit code 2,
one line naming the path and why, and nothing at the path (or next to it) changes. What
``--force`` replaces, and a full disk during a run: tests/sumo/test_output_replacing.py.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pandas as pd
import pytest

from controller.baselines.compare import OUTPUT_FILES
from controller.cli import main

MINE = {"notes.txt": "my notes", "data/results.csv": "a,b\n1,2\n"}


def _mine(d: Path) -> Path:
    for name, text in MINE.items():
        (d / name).parent.mkdir(parents=True, exist_ok=True)
        (d / name).write_text(text)
    return d


def _fake_sweep(d: Path) -> Path:
    """What a sweep directory looks like to a reader: manifest, table, a run."""
    (d / "runs" / "sumo_d+00.0_s0").mkdir(parents=True)
    (d / "runs" / "sumo_d+00.0_s0" / "status.json").write_text('{"status": "ok"}')
    (d / "manifest.json").write_text(json.dumps({"scenario_sha256": "ab", "grid": {}, "scenario": {}}))
    pd.DataFrame({"run_id": ["sumo_d+00.0_s0"], "method": ["sumo"], "status": ["ok"]}).to_parquet(d / "runs.parquet")
    return d


def _fake_run(d: Path) -> Path:
    d.mkdir(parents=True)
    (d / "status.json").write_text('{"status": "ok"}')
    (d / "summary.json").write_text('{"status": "ok"}')
    return d


def _refused(capsys: pytest.CaptureFixture[str], code: int, *fragments: str) -> str:
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rampctl: error: ") and "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def _run(paper_toml: Path, out: Path, *extra: str) -> int:
    return main(["run", str(paper_toml), "--out", str(out), *extra])


# -- rampctl run --------------------------------------------------------------------------------
@pytest.mark.parametrize("force", [[], ["--force"]])
@pytest.mark.parametrize(
    "make, held",
    [
        (lambda d: _mine(d / "mine"), "holds other files"),  # a directory of my own files
        (lambda d: _fake_sweep(d / "sweep"), "holds a sweep directory"),  # a whole sweep
    ],
)
def test_run_into_something_else_is_refused(paper_toml, tmp_path, capsys, force, make, held, tree_digest):
    out = make(tmp_path)
    before = tree_digest(tmp_path)
    _refused(capsys, _run(paper_toml, out, *force), str(out), f"{held}, not an earlier run directory")
    assert tree_digest(tmp_path) == before


def test_run_onto_a_file_leaves_it_and_hides_nothing(paper_toml, tmp_path, capsys, tree_digest):
    report = tmp_path / "results" / "paper" / "report.md"
    report.parent.mkdir(parents=True)
    report.write_text("# my report\n")
    before = tree_digest(tmp_path)
    _refused(capsys, _run(paper_toml, report), str(report), "is a file, not an earlier run directory")
    assert tree_digest(tmp_path) == before  # no directory in its place, no hidden .report.md.old-<pid>


def test_run_below_a_file_is_one_line(paper_toml, tmp_path, capsys):
    (tmp_path / "report.md").write_text("# my report\n")
    out = tmp_path / "report.md" / "run"
    _refused(capsys, _run(paper_toml, out), str(out), f"cannot be created, {tmp_path / 'report.md'} is a file")
    assert (tmp_path / "report.md").read_text() == "# my report\n"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /sys, which refuses new entries")
def test_run_where_nothing_can_be_created_is_one_line(paper_toml, capsys):
    _refused(capsys, _run(paper_toml, Path("/sys/rampctl-test/run")), "cannot write in /sys")


def test_an_earlier_run_is_replaced_only_with_force(paper_toml, tmp_path, capsys, tree_digest):
    out = _fake_run(tmp_path / "run")
    before = tree_digest(tmp_path)
    _refused(capsys, _run(paper_toml, out), str(out), "holds an earlier run directory; --force replaces it")
    assert tree_digest(tmp_path) == before


def test_a_foreign_failed_sibling_is_refused_before_replacing(paper_toml, tmp_path, capsys, tree_digest):
    out = _fake_run(tmp_path / "run")
    _mine(tmp_path / "run.failed")  # where a failure of the new run would go
    before = tree_digest(tmp_path)
    _refused(capsys, _run(paper_toml, out, "--force"), str(tmp_path / "run.failed"))
    assert tree_digest(tmp_path) == before


# -- the other commands ---------------------------------------------------------------------------
def test_sweep_into_my_files_or_an_unresumed_sweep_is_refused(paper_toml, tmp_path, capsys, tree_digest):
    for out, fragment in (
        (_mine(tmp_path / "mine"), "holds other files, not an earlier sweep directory"),
        (_fake_sweep(tmp_path / "sweep"), "holds an earlier sweep directory; --resume continues it, --force replaces"),
    ):
        before = tree_digest(tmp_path)
        _refused(capsys, main(["sweep", str(paper_toml), "--out", str(out)]), str(out), fragment)
        assert tree_digest(tmp_path) == before
    code = main(["sweep", str(paper_toml), "--out", str(out), "--resume", "--force"])
    _refused(capsys, code, "not allowed with argument")


def test_trajectories_into_my_files_is_refused(paper_toml, tmp_path, capsys, tree_digest):
    out = _mine(tmp_path / "mine")
    before = tree_digest(tmp_path)
    code = main(["trajectories", str(paper_toml), "--out", str(out), "--force"])
    _refused(capsys, code, str(out), "not an earlier trajectories directory")
    assert tree_digest(tmp_path) == before


def test_an_earlier_trajectories_output_needs_force(paper_toml, tmp_path, capsys, tree_digest):
    out = tmp_path / "t"
    assert main(["trajectories", str(paper_toml), "--out", str(out)]) == 0
    before = tree_digest(tmp_path)
    capsys.readouterr()
    _refused(capsys, main(["trajectories", str(paper_toml), "--out", str(out)]), "--force replaces it")
    assert tree_digest(tmp_path) == before
    assert main(["trajectories", str(paper_toml), "--out", str(out), "--force"]) == 0
    written = sorted(p.name for p in out.iterdir())
    assert written == sorted(OUTPUT_FILES.values())
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize(
    "prepare, args, fragment",
    [
        (lambda s: _mine(s / "figures"), [], "holds other files, not an earlier figures directory"),
        (lambda s: (s / "report.md").write_text("# my own notes\n"), [], "is not an earlier report of ours"),
        (lambda s: (s / "report.md").write_text("# my own notes\n"), ["--force"], "is not an earlier report of ours"),
        (lambda s: (s / "report.md").write_text("# Paper versus measured: x\n"), [], "earlier report; --force"),
        (lambda s: _mine(s / "elsewhere"), ["--out", "{s}/elsewhere", "--force"], "not an earlier figures directory"),
    ],
)
def test_figures_replace_only_earlier_figures_and_reports(tmp_path, capsys, prepare, args, fragment, tree_digest):
    sweep = _fake_sweep(tmp_path / "sweep")
    prepare(sweep)
    before = tree_digest(tmp_path)
    code = main(["figures", str(sweep), *[a.format(s=sweep) for a in args]])
    _refused(capsys, code, fragment)
    assert tree_digest(tmp_path) == before
