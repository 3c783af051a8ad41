"""The traffic study end to end on one small real sweep (built once): main flows 600 and 1200 veh/h x
AV shares 0 and 0.2 x proposed and SUMO-driven AVs x 2 seeds, a 60 s warm-up and a 180 s window;
the same sweep on a Dask cluster, rampctl figures (report, figures) and the traffic notebook.

The report's numbers are recomputed here from runs.parquet with plain pandas."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.load import load_sweep
from analysis.notebook_exec import NOTEBOOK_DIR, notebooks_for, run_notebook
from controller.cli import main
from tests.slow.test_sweep import dask_cluster  # noqa: F401 (the fixture: a local scheduler and two workers)

FLOWS, SHARES, METHODS, SEEDS = (600.0, 1200.0), (0.0, 0.2), ("proposed", "sumo_lc"), 2
SETTINGS = [
    "--set",
    "run.warmup_s=60",
    "--set",
    "run.measure_s=180",
    "--set",
    f"sweep.trials={SEEDS}",
    "--set",
    f"sweep.methods={list(METHODS)!r}",
    "--set",
    f'sweep.axes={{"demand.main_veh_per_h"={list(FLOWS)!r},"fleet.av_share"={list(SHARES)!r}}}',
]
N_RUNS = len(FLOWS) * len(SHARES) * len(METHODS) * SEEDS


def _sweep(root: Path, out: Path, *extra: str) -> int:
    return main(["sweep", str(root / "scenarios" / "traffic.toml"), "--out", str(out), *SETTINGS, *extra])


@pytest.fixture(scope="module")
def study(root: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("traffic") / "sweep"
    assert _sweep(root, out, "--workers", "2") == 0
    assert main(["figures", str(out)]) == 0
    return out


def _runs(out: Path) -> pd.DataFrame:
    return pd.read_parquet(out / "runs.parquet")


def _without_timing(df: pd.DataFrame) -> pd.DataFrame:
    return df[[c for c in df.columns if not c.startswith("timing_")]]


def test_every_run_ok_and_the_columns_are_there(study: Path) -> None:
    runs = _runs(study)
    assert len(runs) == N_RUNS and (runs["status"] == "ok").all()
    assert (runs["av_caused_collisions"] == 0).all()
    for col in (
        "throughput_veh_per_h",
        "inflow_veh_per_h",
        "main_delay_s_per_veh",
        "ramp_delay_s_per_veh",
        "av_count",
        "av_merged",
        "av_ramp_stops",
        "av_caused_collisions",
        "co2_g_per_km",
        "demand.main_veh_per_h",
        "fleet.av_share",
    ):
        assert col in runs and pd.api.types.is_numeric_dtype(runs[col]), col
    with_avs = runs[runs["fleet.av_share"] > 0]
    assert (with_avs["av_count"] > 0).all() and (runs.loc[runs["fleet.av_share"] == 0, "av_count"] == 0).all()
    for rid in runs["run_id"]:
        avs = pd.read_parquet(study / "runs" / rid / "avs.parquet")
        assert len(avs) == runs.set_index("run_id").loc[rid, "av_count"]


def test_runs_of_one_seed_share_their_traffic(study: Path) -> None:
    """Runs without AVs are the same simulation for every method; with AVs, the same arrivals."""
    runs = _runs(study).set_index("run_id")
    cols = [c for c in runs.columns if not c.startswith("timing_") and c not in ("method",)]
    a = runs.loc["proposed_s0_demand.main_veh_per_h=600_fleet.av_share=0", cols]
    b = runs.loc[f"{METHODS[1]}_s0_demand.main_veh_per_h=600_fleet.av_share=0", cols]
    pd.testing.assert_series_equal(a, b, check_names=False)
    assert (
        runs.loc["proposed_s1_demand.main_veh_per_h=1200_fleet.av_share=0.2", "inflow_veh_per_h"]
        == runs.loc[f"{METHODS[1]}_s1_demand.main_veh_per_h=1200_fleet.av_share=0.2", "inflow_veh_per_h"]
    )


def test_dask_gives_the_local_tables(study: Path, root: Path, tmp_path: Path, dask_cluster: str) -> None:  # noqa: F811
    out = tmp_path / "dask"
    assert _sweep(root, out, "--scheduler", dask_cluster) == 0
    local, remote = _runs(study), _runs(out)
    pd.testing.assert_frame_equal(_without_timing(remote), _without_timing(local))
    for rid in local["run_id"][:4]:
        for name in ("steps.parquet", "avs.parquet", "events.parquet"):
            assert (out / "runs" / rid / name).read_bytes() == (study / "runs" / rid / name).read_bytes(), (rid, name)


def test_report_numbers_are_the_runs_means(study: Path) -> None:
    report = (study / "report.md").read_text()
    numbers = json.loads((study / "report.json").read_text())
    assert numbers["checks"]["complete"] == N_RUNS and numbers["checks"]["av_caused_collisions"] == 0
    runs = _runs(study)
    runs = runs[(runs["fleet.av_share"] > 0) | (runs["method"] == METHODS[0])]  # no AVs: kept once
    for cell in numbers["cells"]:
        flow = cell["demand.main_veh_per_h"]
        if cell["group"] == "no AVs":
            sel = runs[(runs["demand.main_veh_per_h"] == flow) & (runs["fleet.av_share"] == 0)]
        else:
            method = "proposed" if cell["group"].startswith("Proposed") else METHODS[1]
            sel = runs[
                (runs["demand.main_veh_per_h"] == flow) & (runs["fleet.av_share"] > 0) & (runs["method"] == method)
            ]
        assert len(sel) == SEEDS
        for v in ("throughput_veh_per_h", "main_delay_s_per_veh", "av_merged"):
            assert cell[f"{v}_mean"] == pytest.approx(sel[v].mean()), (cell["group"], flow, v)
            assert cell[f"{v}_n"] == SEEDS
    assert "## Every cell of the sweep" in report and "## What a share of AVs does at 1200 veh/h" in report
    row = next(line for line in report.splitlines() if line.startswith("| 600 | no AVs |"))
    sel = runs[(runs["demand.main_veh_per_h"] == 600.0) & (runs["fleet.av_share"] == 0)]
    assert f"{sel['throughput_veh_per_h'].mean():.0f} ± " in row


def test_figures_are_the_traffic_ones(study: Path) -> None:
    figs = sorted(p.stem for p in (study / "figures").glob("*.png"))
    assert figs == ["traffic_conflicts", "traffic_delay", "traffic_speed_field", "traffic_throughput"]
    assert all((study / "figures" / f"{f}.svg").stat().st_size > 1000 for f in figs)


def test_figures_again_replace_the_report_only_with_force(study: Path, tmp_path: Path) -> None:
    """The traffic report is recognised as ours: a second ``rampctl figures`` refuses without
    --force (exit 2, report untouched) and replaces it with --force (the same report)."""
    copy = tmp_path / "again"
    shutil.copytree(study, copy)
    before = (copy / "report.md").read_bytes()
    assert main(["figures", str(copy)]) == 2
    assert (copy / "report.md").read_bytes() == before
    assert main(["figures", str(copy), "--force"]) == 0
    assert (copy / "report.md").read_text().replace(str(copy), str(study)).encode() == before


def test_tables_load_with_numbers_as_numbers(study: Path) -> None:
    data = load_sweep(study)
    assert data.experiment == "traffic" and data.axes == ["demand.main_veh_per_h", "fleet.av_share"]
    for name in ("tripinfo", "ssm", "loops", "e2", "edgedata", "lanedata", "edge_emissions"):
        frame = getattr(data, name)
        numeric = [c for c in frame.columns if c not in ("run_id", "method")]
        text = {c for c in numeric if frame[c].dtype.kind not in "fi"}
        assert text <= {
            "vehicle_id",
            "vehicle_type",
            "depart_lane",
            "arrival_lane",
            "ego",
            "foe",
            "id",
            "edge",
            "lane",
            "interval_id",
            "vType",
            "departLane",
            "arrivalLane",
            "devices",
            "vaporized",
        }, name
    assert data.tripinfo["time_loss_s"].dtype.kind == "f" and data.ssm["min_ttc_s"].dtype.kind == "f"
    window = data.loops[data.loops["begin_rel_s"] >= 0]
    down = window[window["id"] == "downstream"].groupby("run_id")["nVehContrib"].sum() * 3600.0 / 180.0
    runs = data.ok_runs.set_index("run_id")["throughput_veh_per_h"]
    np.testing.assert_allclose(down.reindex(runs.index).to_numpy(), runs.to_numpy())


@pytest.mark.parametrize("name", notebooks_for("traffic"))
def test_traffic_notebook_executes(study: Path, name: str) -> None:
    nb = run_notebook(NOTEBOOK_DIR / name, sweep_dir=study, timeout_s=300)  # raises on a failing cell
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.output_type == "error"]
    assert sum("image/png" in o.get("data", {}) for o in outputs) >= 4
    text = "".join(str(o.get("data", {}).get("text/markdown", "")) for o in outputs)
    assert re.search(r"At \*\*1200 veh/h\*\* with \*\*20%\*\* of the ramp vehicles driven by `proposed`", text)
