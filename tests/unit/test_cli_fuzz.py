"""Fuzzing every command's paths and options: never a traceback, and nothing outside the
command's output changes (controller/outputs.py).

Each example runs in a fresh sandbox holding what a user's disk holds: own files, a plain
file, an earlier run, an earlier sweep, an empty directory. Commands stop before SUMO or
any long work: the simulation, the sweep's pool, the trajectory solvers and the figure
drawing are replaced by stubs that write one small file the way the real ones write
their outputs (staged, then renamed into place), after every check the command makes
itself. The scenario values themselves are fuzzed in tests/unit/test_cli_properties.py.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from unittest import mock

import pandas as pd
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

import analysis.figures
import analysis.report
import controller.baselines.compare
import controller.run.loop
import controller.sweep.runner
from analysis.report import REPORT_TITLE
from controller.cli import main
from controller.files import staged_dir, write_text_atomic
from controller.run.spec import validate_spec

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper.toml"
FUZZ = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])

ENTRIES = ["mine", "mine/notes.txt", "file.txt", "earlier_run", "sweep", "sweep/runs", "empty", "new", "new/deeper"]


def _sandbox(root: Path) -> None:
    (root / "mine").mkdir()
    (root / "mine" / "notes.txt").write_text("my notes")
    (root / "file.txt").write_text("my file")
    (root / "earlier_run").mkdir()
    (root / "earlier_run" / "status.json").write_text('{"status": "ok"}')
    (root / "earlier_run" / "summary.json").write_text('{"status": "ok"}')
    (root / "sweep" / "runs" / "sumo_d+00.0_s0").mkdir(parents=True)
    (root / "sweep" / "runs" / "sumo_d+00.0_s0" / "status.json").write_text('{"status": "ok"}')
    (root / "sweep" / "manifest.json").write_text(json.dumps({"scenario_sha256": "x", "grid": {}, "scenario": {}}))
    pd.DataFrame({"run_id": ["sumo_d+00.0_s0"], "method": ["sumo"], "status": ["ok"]}).to_parquet(
        root / "sweep" / "runs.parquet"
    )
    (root / "empty").mkdir()


def _tree(root: Path) -> dict[str, str]:
    return {
        p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
        for p in sorted(root.rglob("*"))
    }


@contextlib.contextmanager
def _in_sandbox() -> Iterator[Path]:
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        _sandbox(root)
        os.chdir(root)  # default outputs (runs/..., results/...) land in the sandbox too
        try:
            yield root
        finally:
            os.chdir(cwd)


paths = st.one_of(
    st.sampled_from(ENTRIES),
    st.builds(lambda a, b: f"{a}/{b}", st.sampled_from(ENTRIES), st.sampled_from(ENTRIES)),
    st.text(st.characters(codec="utf-8", exclude_characters="\0/"), min_size=1, max_size=8),
    st.sampled_from(["/sys/fuzz", "file.txt/below", "", ".", "..", "mine/../file.txt", "nul\0name"]),
)


@st.composite
def commands(draw) -> list[str]:
    command = draw(st.sampled_from(["run", "sweep", "trajectories", "figures", "replay"]))
    args = [command]
    if command in ("run", "sweep", "trajectories"):
        args.append(str(PAPER))
    else:
        args.append(draw(paths))
    for _ in range(draw(st.integers(0, 4))):
        option = draw(st.sampled_from(["--out", "--out", "--force", "--resume", "--set", "--distance", "junk"]))
        if option == "--out":
            args += ["--out", draw(paths)]
        elif option == "--set":
            key = draw(st.sampled_from(["road.net_file", "road.ramp_length_m", "run.warmup_s", "nope.x"]))
            args += ["--set", f"{key}={draw(st.one_of(paths.map(json.dumps), st.sampled_from(['180.0', '-1', 'x'])))}"]
        elif option == "--distance":
            args += ["--distance", draw(st.sampled_from(["0", "210", "211", "-36", "nan", "x"]))]
        elif option == "junk":
            args.append(draw(st.text(max_size=6).filter(lambda t: not t.startswith("-"))))
        else:
            args.append(option)
    return args


def _outputs_of(args: list[str], root: Path) -> list[Path]:
    """Where the command may write when it succeeds (its --out, else its default)."""

    def where(p: str) -> Path:  # no resolve(): it refuses a NUL, which the command must refuse itself
        return Path(os.path.normpath(root / p))

    outs = [where(args[i + 1]) for i, a in enumerate(args[:-1]) if a == "--out"]
    if args[0] == "figures":
        sweep = where(args[1])
        return [outs[-1] if outs else sweep / "figures", sweep / "report.md", sweep / "report.json"]
    if outs:
        return outs[-1:]
    return {"run": [root / "runs"], "sweep": [root / "results"], "trajectories": [root / "runs"]}.get(args[0], [])


def _stub_simulation(sc, spec, run_dir, **kwargs):
    validate_spec(sc, spec)
    summary = {"method": spec.method, "seed": spec.seed, "distance_m": spec.distance_m}
    (Path(run_dir) / "summary.json").write_text(json.dumps(summary))
    return summary


def _stub_trajectories(sc, road, out_dir, **kwargs):
    with staged_dir(Path(out_dir)) as stage:
        (stage / "trajectories.csv").write_text("method\n")
    return pd.DataFrame(), pd.DataFrame()  # (the paper start's table, the rank summary)


def _stub_figures(data, out_dir=None, **kwargs):
    with staged_dir(Path(out_dir) if out_dir is not None else data.root / "figures") as stage:
        (stage / "fig9_mean_speed.png").write_bytes(b"png")
    return []


def _stub_report(data, notes=()):
    write_text_atomic(data.root / "report.md", f"{REPORT_TITLE}: x\n")
    return data.root / "report.md"


STUBS = (
    mock.patch.object(controller.run.loop, "execute_run", side_effect=_stub_simulation),
    mock.patch.object(controller.sweep.runner, "_execute", return_value=None),
    mock.patch.object(controller.baselines.compare, "run_trajectories_command", side_effect=_stub_trajectories),
    mock.patch.object(analysis.figures, "write_figures", side_effect=_stub_figures),
    mock.patch.object(analysis.report, "write_report", side_effect=_stub_report),
)
USERS = ("mine", "mine/notes.txt", "file.txt")  # never ours to change
OURS = ("earlier_run", "sweep")  # earlier outputs: changed only when asked to (--force, --resume)


@FUZZ
@given(args=commands())
@example(["run", str(PAPER), "--out", "new/deeper"])  # the outputs that must succeed, each once
@example(["run", str(PAPER), "--out", "earlier_run", "--force"])
@example(["run", str(PAPER), "--out", "mine", "--force"])
@example(["sweep", str(PAPER), "--out", "empty"])
@example(["trajectories", str(PAPER), "--out", "new"])
@example(["figures", "sweep", "--force"])
@example(["figures", "sweep", "--out", "mine"])
def test_any_command_line_is_one_line_or_a_result_and_touches_only_its_output(args):
    with _in_sandbox() as root, contextlib.ExitStack() as stack:
        for stub in STUBS:
            stack.enter_context(stub)
        before = _tree(root)
        out, err = tempfile.TemporaryFile("w+"), tempfile.TemporaryFile("w+")
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), mock.patch.dict(os.environ):
            os.environ.pop("DISPLAY", None)  # replay stops at the display check if it gets that far
            try:
                code = main(args)
            except SystemExit as exc:  # --help / --version
                code = int(exc.code or 0)
        err.seek(0)
        text = err.read()
        event(f"{args[0]}: exit {code}")
        assert "Traceback" not in text
        assert code in (0, 2), (args, code, text)
        if code == 2:
            lines = text.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("rampctl: error: "), (args, text)
        after = _tree(root)
        allowed = _outputs_of(args, root) if code == 0 else []
        changed = {k for k in set(before) | set(after) if before.get(k) != after.get(k)}

        def inside(k: str) -> bool:  # in an output, or a new directory on the way to one
            p = Path(os.path.normpath(root / k))
            made_for = k not in before and after[k] == "dir" and any(a.is_relative_to(p) for a in allowed)
            return made_for or any(p.is_relative_to(a) for a in allowed)

        outside = {k for k in changed if not inside(k)}
        assert outside == set(), (args, code, text, outside)
        altered = {k for k in changed if k in before}  # changed or gone (new entries are outputs, checked above)
        assert not altered & set(USERS), (args, altered)
        if not {"--force", "--resume"} & set(args):
            assert not {k for k in altered if k.split("/")[0] in OURS}, (args, altered)
