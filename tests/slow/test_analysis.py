"""rampctl figures, the report and the notebooks on one small real sweep (built once).

The sweep: proposed, APF, SUMO and SUMO continuous at three initial distances, two trials,
5 s warm-up (24 runs), plus ``rampctl trajectories --sweep`` on it. Every headline number of
report.md is recomputed here from runs.parquet / trajectories.parquet with plain pandas, not
with analysis.metrics; every per-method row from the runs' own tables
(tests/oracles/report_reference.py); every run's summary against its steps; the data of
Figs 6, 7 and 9 against the runs.
"""

from __future__ import annotations

import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.collections import PathCollection

from analysis.figures import FIGURES, draw_figure, write_figures
from analysis.load import load_sweep
from analysis.metrics import TTC_CAP_S, merge_pet
from analysis.notebook_exec import NOTEBOOK_DIR, notebooks_for, run_notebook
from analysis.report import build_report
from analysis.run_metrics import METHOD_METRICS
from controller.cli import main
from controller.methods.registry import METHODS as REGISTRY
from controller.planning.decision import THRESHOLD_PRINCIPLE
from tests.oracles.report_reference import method_rows
from tests.oracles.run_reference import physics_violations, run_summary_mismatches

METHODS = ("proposed", "apf", "sumo", "sumo_lc")
SWEEP_SETTINGS = [
    "--set",
    f"sweep.methods={list(METHODS)!r}",
    "--set",
    "sweep.distances_m=[-10.0, 0.0, 10.0]",
    "--set",
    "sweep.trials=2",
    "--set",
    "run.warmup_s=5",
]
N_RUNS = len(METHODS) * 3 * 2


@pytest.fixture(scope="session")
def sweep(tmp_path_factory: pytest.TempPathFactory, paper_toml: Path) -> Path:
    """Every run of this sweep must complete: a failed run is a failure here, not something
    to tolerate (degraded sweeps are built on their own by the tests that need them)."""
    out = tmp_path_factory.mktemp("analysis") / "sweep"
    assert main(["sweep", str(paper_toml), "--out", str(out), *SWEEP_SETTINGS]) == 0
    runs = pd.read_parquet(out / "runs.parquet")
    assert len(runs) == N_RUNS and set(runs["method"]) == set(METHODS)
    failed = runs[runs["status"] != "ok"]
    assert failed.empty, failed[["run_id", "status", "error"]].to_string()
    assert main(["trajectories", str(paper_toml), "--sweep", str(out), "--out", str(out / "trajectories")]) == 0
    return out


@pytest.fixture(scope="session")
def figures(sweep: Path) -> Path:
    assert main(["figures", str(sweep)]) == 0
    return sweep


def runs_table(sweep: Path) -> pd.DataFrame:
    return pd.read_parquet(sweep / "runs.parquet")


# -- figures ----------------------------------------------------------------------------------
def test_every_figure_written_png_and_svg(figures: Path) -> None:
    """Every run is complete (the fixture checks it), so every figure must be drawn."""
    report = (figures / "report.md").read_text()
    for spec in (f for f in FIGURES if f.experiment == "paper"):  # a traffic sweep's: tests/slow/test_traffic_study.py
        assert f"{spec.title}: not drawn" not in report, spec.name
        for ext in ("png", "svg"):
            path = figures / "figures" / f"{spec.name}.{ext}"
            assert path.is_file() and path.stat().st_size > 1000, path
    assert (figures / "figures" / "fig2_trajectory.png").read_bytes()[:4] == b"\x89PNG"
    assert "<svg" in (figures / "figures" / "fig9_mean_speed.svg").read_text()[:2000]


def test_missing_trajectories_skip_figs_4_5_with_a_note(sweep: Path, tmp_path: Path) -> None:
    only = ("fig4_trajectories_curvature", "fig5_curvature_ranks")
    write_figures(load_sweep(sweep), tmp_path / "figs", formats=("png",), only=only)
    assert len(list((tmp_path / "figs").iterdir())) == 2
    data = load_sweep(sweep, trajectories_dir=tmp_path / "none")
    notes = {n.name: n for n in write_figures(data, tmp_path / "figs", formats=("png",), only=only)}
    assert set(notes) == set(only)
    for n in notes.values():
        assert not n.files and "rampctl trajectories" in n.note
    assert not any((tmp_path / "figs").iterdir())  # the earlier files would show data this sweep lacks
    claims = {c["key"]: c for c in build_report(data).numbers["claims"]}
    assert claims["quintic_mean_curvature_rank"]["verdict"] == "no data"


def test_figures_of_a_sweep_where_every_run_failed(sweep: Path, tmp_path: Path) -> None:
    broken = tmp_path / "broken"
    broken.mkdir()
    runs = runs_table(sweep)
    failed = runs[["run_id", "method", "distance_m", "seed"]].assign(status="failed", error="SUMO exploded")
    failed.to_parquet(broken / "runs.parquet")
    assert main(["figures", str(broken)]) == 0
    text = (broken / "report.md").read_text()
    assert "no data" in text and "SUMO exploded" in text
    drawn = sorted(p.stem for p in (broken / "figures").glob("*.png")) if (broken / "figures").exists() else []
    assert drawn == []  # every figure needs a complete run (and Figs 4-5 the trajectories output)


# -- report: numbers against an independent recomputation ------------------------------------------
def _cells(line: str) -> list[str]:
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]


def _headline_rows(report: str) -> dict[str, list[str]]:
    section = report.split("## Headline numbers", 1)[1].split("\n## ", 1)[0]
    rows = [_cells(line) for line in section.splitlines() if line.startswith("| ")]
    return {r[0]: r for r in rows[1:]}


def _method_rows(report: str, group: str) -> dict[str, list[str]]:
    section = report.split(f"### {group}", 1)[1].split("\n#", 1)[0]
    rows = [_cells(line) for line in section.splitlines() if line.startswith("| ")]
    return {r[0]: r[1:] for r in rows[1:]}


def _num(text: str) -> float:
    return math.nan if text == "n/a" else float(text)


def _close(shown: str, value: float, digits: int) -> bool:
    got = _num(shown)
    if math.isnan(value) or math.isinf(value):
        return (math.isnan(got) and math.isnan(value)) or got == value
    return abs(got - value) <= 0.5 * 10.0**-digits + 1e-9


def _modal_rank(per_state: pd.DataFrame, column: str, method: str, *, sharpest: bool) -> int:
    """The method's most frequent rank over the start states: 1 + the methods more than 2 %
    (of the larger) below it (above it when ``sharpest``)."""
    ranks = []
    for _, r in per_state.groupby("state"):
        v = r.set_index("method")[column]
        me, others = v[method], v.drop(method)
        gap = (others - me) if sharpest else (me - others)
        ranks.append(1 + int((gap > 0.02 * np.maximum(others.abs(), abs(me))).sum()))
    counts = pd.Series(ranks).value_counts()
    return int(min(counts[counts == counts.max()].index))


def test_headline_numbers_equal_recomputation(figures: Path) -> None:
    runs = runs_table(figures)
    ok = runs[runs["status"] == "ok"]
    num = lambda df, c: pd.to_numeric(df[c], errors="coerce").astype(float)  # noqa: E731 (null -> NaN)
    prop, apf = ok[ok["method"] == "proposed"], ok[ok["method"] == "apf"]
    dt = num(prop, "decision_time_s").dropna()
    started = prop[num(prop, "lane_change_start_s").notna()]
    ttc0 = num(started, "ttc_at_lane_change_start_s").fillna(np.inf)  # null = inf = no collision course
    ttc = num(started, "min_ttc_lane_change_s").fillna(np.inf)
    lay = load_sweep(figures).layout  # PET: its algorithm is tested on known tracks (tests/unit); here the plumbing
    pet = merge_pet(
        load_sweep(figures).fcd, main_lane_y_m=0.0, ramp_lane_y_m=-3.5, vehicle_length_m=lay.vehicle_length_m
    )
    pet = pet[pet["run_id"].isin(started["run_id"])]["pet_s"].dropna()
    sp, sa = num(prop, "mean_speed_mps"), num(apf, "mean_speed_mps")
    per_state = pd.read_parquet(figures / "trajectories" / "trajectory_states.parquet")
    quintic_rank = _modal_rank(per_state, "mean_abs_curvature_1pm", "quintic", sharpest=False)
    bezier_rank = _modal_rank(per_state, "max_abs_curvature_1pm", "bezier", sharpest=True)
    expected = {  # label -> (value, digits shown)
        "Lane-change decision time, mean": (dt.mean(), 3),
        "Lane-change decision time, median": (dt.median(), 3),
        "Lane-change decision time, std": (dt.std(ddof=1), 3),
        "Lane-change decision time, min": (dt.min(), 3),
        "Lane-change decision time, max": (dt.max(), 3),
        "Runs with a collision (proposed)": (float((num(prop, "collisions") > 0).sum()), 0),
        "Smallest 2-D TTC to any neighbour at the lane-change start": (ttc0.min() if len(ttc0) else np.nan, 3),
        "Lane changes whose 2-D TTC to every neighbour stays > 3 s from start to end": (
            (ttc > 3).mean() * 100 if len(ttc) else np.nan,
            1,
        ),
        "Smallest 2-D TTC to any neighbour over the lane change": (ttc.min() if len(ttc) else np.nan, 3),
        "Merges with a PET >= 1 s (paper: 'safe'; the threshold is ours)": (
            (pet >= 1.0).mean() * 100 if len(pet) else np.nan,
            1,
        ),
        "Mean AV speed, Proposed, mean": (sp.mean(), 3),
        "Mean AV speed, Proposed, std": (sp.std(ddof=1), 3),
        "Mean AV speed, APF, mean": (sa.mean(), 3),
        "Mean AV speed, APF, std": (sa.std(ddof=1), 3),
        "Mean speed, proposed minus APF": (sp.mean() - sa.mean(), 3),
        "Rank of the quintic's mean |curvature| (1 = lowest)": (quintic_rank, 0),
        "Rank of Bezier's peak |curvature| (1 = sharpest)": (bezier_rank, 0),
    }
    report = (figures / "report.md").read_text()
    rows = _headline_rows(report)
    assert set(rows) == set(expected)
    for label, (value, digits) in expected.items():
        assert _close(rows[label][3], float(value), digits), (label, rows[label][3], value)
    # report.json holds the same numbers unrounded
    claims = {c["label"]: c for c in json.loads((figures / "report.json").read_text())["claims"]}
    for label, (value, _) in expected.items():
        got = claims[label]["measured"]
        got = math.nan if got is None else math.inf if got == "inf" else got
        assert got == pytest.approx(float(value), nan_ok=True), label
    # verdicts follow the stated rule
    assert claims["Runs with a collision (proposed)"]["verdict"] == (
        "agrees" if expected["Runs with a collision (proposed)"][0] == 0 else "differs"
    )
    mean_dt = expected["Lane-change decision time, mean"][0]
    assert claims["Lane-change decision time, mean"]["verdict"] == (
        "no data" if math.isnan(mean_dt) else "agrees" if abs(mean_dt - 1.24) <= 0.10 else "differs"
    )


def _json_number(v: object) -> float:
    """report.json writes NaN as null and infinities as text."""
    return math.nan if v is None else {"inf": math.inf, "-inf": -math.inf}.get(v, v)  # type: ignore[arg-type]


def test_every_per_method_row_equals_recomputation(figures: Path) -> None:
    """Every row of the per-method tables, for each method: report.json's value is the
    recomputation of tests/oracles/report_reference.py (from runs.parquet and each run's
    steps, FCD, SSM and tripinfo), and report.md shows it rounded."""
    runs = runs_table(figures)
    data = load_sweep(figures)  # the per-run tables; their parsing and clock: test_load_sweep_tables_and_clock
    numbers = json.loads((figures / "report.json").read_text())["methods"]
    report = (figures / "report.md").read_text()
    shown = {g: _method_rows(report, g) for g in ("Merge", "Safety", "Traffic behind the AV", "Comfort")}
    for i, method in enumerate(METHODS):
        ok = runs[(runs["status"] == "ok") & (runs["method"] == method)]
        expected = method_rows(
            ok,
            data.steps,
            data.fcd,
            data.ssm,
            data.tripinfo,
            step_s=data.layout.step_s,
            road_end_x_m=data.layout.road.main_length_m,
            main_lane_y_m=data.layout.road.main_lane_y_m,
            ramp_lane_y_m=data.layout.road.ramp_lane_y_m,
            vehicle_length_m=data.layout.vehicle_length_m,
        )
        assert set(numbers[method]) == set(expected) and len(expected) == len(METHOD_METRICS)
        for key, value in expected.items():
            assert _json_number(numbers[method][key]) == pytest.approx(value, rel=1e-9, nan_ok=True), (method, key)
            group, label = key.split(": ", 1)
            cell = shown[group][label][i]
            assert _close(cell, value, len(cell.partition(".")[2])), (method, key, cell, value)


def test_every_run_summary_equals_its_steps(sweep: Path) -> None:
    """The 24 runs behind the report: summary.json against steps.parquet, and the AV's physics
    for the methods that drive it (not those SUMO drives)."""
    for run_id, method in runs_table(sweep)[["run_id", "method"]].itertuples(index=False):
        d = sweep / "runs" / run_id
        assert run_summary_mismatches(d) == {}, run_id
        if not REGISTRY[method].sumo_drives:  # SUMO's own lane change is not the controller's physics
            sc = json.loads((d / "scenario.json").read_text())
            assert physics_violations(pd.read_parquet(d / "steps.parquet"), sc) == [], run_id


def test_figures_show_the_runs(figures: Path) -> None:
    """The data drawn in Figs 6, 7 and 9 is the runs': decision times and mean speeds from
    runs.parquet, the mean TTC curve recomputed from each run's steps.parquet."""
    data = load_sweep(figures)
    runs = runs_table(figures)
    ok = runs[runs["status"] == "ok"]
    labels = dict(zip(METHODS, ("Proposed", "APF", "SUMO LC2013", "SUMO LC2013, continuous")))
    per_method, by_distance = draw_figure("fig9_mean_speed", data).axes[:2]
    scatters = [c for c in per_method.collections if isinstance(c, PathCollection)]
    lines = {line.get_label(): line.get_xydata() for line in by_distance.lines}
    assert len(scatters) == len(METHODS)
    for method, scatter in zip(METHODS, scatters):
        speeds = ok.loc[ok["method"] == method, "mean_speed_mps"]
        assert sorted(scatter.get_offsets()[:, 1]) == pytest.approx(sorted(speeds))
        mean = ok[ok["method"] == method].groupby("distance_m")["mean_speed_mps"].mean()
        assert lines[labels[method]][:, 0] == pytest.approx(mean.index.to_numpy())
        assert lines[labels[method]][:, 1] == pytest.approx(mean.to_numpy())
    (one_run,) = [c for c in draw_figure("fig6_decision_time", data).axes[1].collections if c.get_label() == "one run"]
    shown = one_run.get_offsets()[:, 1]
    decided = pd.to_numeric(ok.loc[ok["method"] == "proposed", "decision_time_s"], errors="coerce").dropna()
    assert len(decided) and sorted(shown[np.isfinite(shown)]) == pytest.approx(sorted(decided))
    curves = {line.get_label(): line.get_xydata() for line in draw_figure("fig7_ttc_from_start", data).axes[0].lines}
    for method in METHODS:
        capped: dict[int, list[float]] = {}
        for run_id in ok.loc[ok["method"] == method, "run_id"]:
            st = pd.read_parquet(figures / "runs" / run_id / "steps.parquet")
            for t, ttc in st[["t_rel_s", "ttc_fv_s"]].itertuples(index=False):
                if not math.isnan(ttc):
                    capped.setdefault(round(t / data.layout.step_s), []).append(min(ttc, TTC_CAP_S))
        expected = sorted((k * data.layout.step_s, sum(v) / len(v)) for k, v in capped.items() if len(v) >= 2)
        assert curves[f"{labels[method]}: mean"] == pytest.approx(np.array(expected)), method


def test_report_states_definitions_and_coverage(figures: Path) -> None:
    report = (figures / "report.md").read_text()
    for needle in (
        "## Definitions",
        "**TTC**",
        "ttc_2d",
        "inf",
        "## What the paper does not report",
        "### Safety",
        "SSM PET",
        "SSM DRAC",
        "### Traffic behind the AV",
        "### Comfort",
        "## Runs",
        "## Figures",
        "## Choices behind the numbers",
        "`decision.threshold_s`",
        "## Decision time: the paper's distribution and the measured one",
        THRESHOLD_PRINCIPLE,  # the threshold named as a choice beside the distribution
        "## Distributions per method",
        "fig12_distributions.png",
        "**PET**",
        "## Curvature of the trajectory methods (Figs 4-5)",
    ):
        assert needle in report, needle
    runs = runs_table(figures)
    cov = {
        r[0]: r[1:]
        for r in (
            _cells(line)
            for line in report.split("## Runs", 1)[1].split("\n## ", 1)[0].splitlines()
            if line.startswith("| ")
        )
    }
    for label, method in (
        ("Proposed", "proposed"),
        ("APF", "apf"),
        ("SUMO LC2013", "sumo"),
        ("SUMO LC2013, continuous", "sumo_lc"),
    ):
        r = runs[runs["method"] == method]
        assert int(cov[label][0]) == len(r) and int(cov[label][1]) == int((r["status"] == "ok").sum())


# -- the module API ----------------------------------------------------------------------------------
def test_load_sweep_tables_and_clock(sweep: Path) -> None:
    data = load_sweep(sweep)
    ok = data.ok_runs
    assert len(data.runs) == len(runs_table(sweep)) and data.methods == list(METHODS)
    n_steps = sum(len(pd.read_parquet(sweep / "runs" / r / "steps.parquet")) for r in ok["run_id"])
    assert len(data.steps) == n_steps and {"run_id", "method", "ttc_fv_s"} <= set(data.steps.columns)
    for frame, cols in (
        (data.fcd, {"time_s", "t_rel_s", "x_m", "speed_mps", "accel_mps2"}),
        (data.ssm, {"min_ttc_s", "max_drac_mps2", "pet_s"}),
        (data.tripinfo, {"time_loss_s", "depart_rel_s"}),
        (data.collisions, {"t_rel_s", "victim"}),
    ):
        assert cols <= set(frame.columns)
    # t_rel_s of SUMO's FCD is the clock of steps.parquet: the AV is at its start at 0
    av0 = data.fcd[(data.fcd["vehicle_id"] == "av") & np.isclose(data.fcd["t_rel_s"], 0.0)]
    assert len(av0) == len(ok)
    assert av0["x_m"].to_numpy() == pytest.approx(data.layout.av_start_x_m, abs=1e-3)
    steps0 = data.steps[np.isclose(data.steps["t_rel_s"], 1.0)].set_index("run_id")["av_x_m"]
    fcd1 = data.fcd[(data.fcd["vehicle_id"] == "av") & np.isclose(data.fcd["t_rel_s"], 1.0)].set_index("run_id")["x_m"]
    assert fcd1.reindex(steps0.index).to_numpy() == pytest.approx(steps0.to_numpy(), abs=1e-3)  # precision 4


# -- notebooks --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", notebooks_for("paper"))
def test_notebook_executes(sweep: Path, tmp_path: Path, name: str) -> None:
    nb = run_notebook(NOTEBOOK_DIR / name, sweep_dir=sweep, timeout_s=300)  # raises on a failing cell
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.output_type == "error"]
    assert any("image/png" in o.get("data", {}) for o in outputs)
    injected = [c for c in nb.cells if "injected-parameters" in c.metadata.get("tags", [])]
    assert len(injected) == 1 and str(sweep.resolve()) in injected[0].source


def test_figures_rerun_is_idempotent(figures: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(figures, copy, ignore=shutil.ignore_patterns("figures", "report.*"))
    assert main(["figures", str(copy), "--no-report", "--only", "fig9_mean_speed", "--format", "svg"]) == 0
    first = (copy / "figures" / "fig9_mean_speed.svg").read_bytes()
    assert main(["figures", str(copy), "--no-report", "--only", "fig9_mean_speed", "--format", "svg", "--force"]) == 0
    assert (copy / "figures" / "fig9_mean_speed.svg").read_bytes() == first  # no dates, fixed jitter
    assert not (copy / "report.md").exists()
