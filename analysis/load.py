"""A sweep directory (``rampctl sweep --out DIR``) as pandas DataFrames.

:func:`load_sweep` reads ``runs.parquet`` and the manifest at once; the per-run tables
(steps, events, candidates, SUMO outputs) are read on first use and kept, each
concatenated over the complete runs with ``run_id`` and ``method`` columns in front.
Every time column of SUMO's outputs also gets ``t_rel_s``: seconds since the AV started,
the clock of ``steps.parquet``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.sumo_xml import READERS
from controller.config import AVConfig, RoadConfig, RunConfig, VehicleConfig
from controller.domain.ids import AV_ID
from controller.domain.road import RoadGeometry
from controller.errors import InputError
from controller.files import read_json_object
from controller.run import rundir
from controller.run.rundir import NET
from controller.run.summary import summary_columns
from controller.sumo.road import read_road
from controller.sumo.sim import FCD

# runs.parquet columns that are numbers; a failed run leaves them null (object dtype)
# column types come from the run-summary schema (timing_* wall times stay as they are)
NUMERIC_RUN_COLUMNS = tuple(
    c for c, t in summary_columns().items() if t in (int, float) and not c.startswith("timing_")
)
BOOL_RUN_COLUMNS = tuple(c for c, t in summary_columns().items() if t is bool)


@dataclass(frozen=True)
class Layout:
    """What the figures need of the scenario: road geometry (from the net, read on first
    use), vehicle size, time step."""

    net_file: Path | None  # None: the sweep names no net (then a figure needing the road is skipped)
    speed_limit_mps: float
    vehicle_length_m: float
    vehicle_width_m: float
    step_s: float
    av_start_x_m: float

    @classmethod
    def from_sweep(cls, root: Path, manifest: dict[str, Any]) -> Layout:
        """Lenient on purpose: an old sweep's scenario may lack keys added since (defaults fill in)."""
        sc = manifest.get("scenario", {})
        road, veh, run, av = (sc.get(k, {}) for k in ("road", "vehicle", "run", "av"))
        d_road, d_veh, d_run, d_av = RoadConfig(), VehicleConfig(), RunConfig(), AVConfig()
        return cls(
            net_file=_sweep_net(root, manifest),
            speed_limit_mps=float(road.get("speed_limit_mps", d_road.speed_limit_mps)),
            vehicle_length_m=float(veh.get("length_m", d_veh.length_m)),
            vehicle_width_m=float(veh.get("width_m", d_veh.width_m)),
            step_s=float(run.get("step_s", d_run.step_s)),
            av_start_x_m=float(av.get("start_x_m", d_av.start_x_m)),
        )

    @cached_property
    def road(self) -> RoadGeometry:
        if self.net_file is None:
            raise MissingData("the sweep names no net (no run directory holds one, no scenario file)")
        return read_road(self.net_file)


def _sweep_net(root: Path, manifest: dict[str, Any]) -> Path | None:
    """The net of a sweep: a run's copy (``runs/*/ramp.net.xml``), else the scenario's."""
    copies = sorted((root / "runs").glob(f"*/{NET}"))
    if copies:
        return copies[0]
    scenario_file = manifest.get("scenario_file")
    net_file = manifest.get("scenario", {}).get("road", {}).get("net_file", RoadConfig().net_file)
    return Path(str(scenario_file)).parent / str(net_file) if scenario_file else None


def _clean_runs(runs: pd.DataFrame) -> pd.DataFrame:
    runs = runs.copy()
    for c in NUMERIC_RUN_COLUMNS:  # present even when no run completed, so metrics need no special case
        runs[c] = pd.to_numeric(runs[c], errors="coerce").astype(float) if c in runs else np.nan
    for c in BOOL_RUN_COLUMNS:  # null (failed run) -> False
        runs[c] = runs[c].map(lambda v: v is True or v is np.True_).astype(bool) if c in runs else False
    runs["ok"] = runs["status"].eq("ok")
    return runs


@dataclass
class SweepData:
    """One sweep directory. ``runs`` is ``runs.parquet`` with numeric columns as floats
    (null -> NaN) and an ``ok`` column; the other tables load lazily (cached properties)."""

    root: Path
    runs: pd.DataFrame
    manifest: dict[str, Any]
    layout: Layout
    trajectories_dir: Path

    # -- runs --------------------------------------------------------------------------
    @property
    def ok_runs(self) -> pd.DataFrame:
        return self.runs[self.runs["ok"]]

    @property
    def experiment(self) -> str:
        """``paper`` (one AV at a relative distance) or ``traffic`` (a fleet in flows: docs/traffic.md)."""
        return str(self.manifest.get("scenario", {}).get("experiment", "paper"))

    @property
    def axes(self) -> list[str]:
        """The sweep's extra axes (``sweep.axes`` keys), as columns of ``runs``."""
        return [k for k in self.manifest.get("grid", {}).get("axes", {}) if k in self.runs.columns]

    @property
    def methods(self) -> list[str]:
        """Methods in the grid's order (proposed first in the paper's scenario)."""
        grid = self.manifest.get("grid", {}).get("methods") or []
        seen = [m for m in grid if m in set(self.runs["method"])]
        return seen + [m for m in dict.fromkeys(self.runs["method"]) if m not in seen]

    def run_dir(self, run_id: str) -> Path:
        return self.root / "runs" / run_id

    # -- per-run tables ------------------------------------------------------------------
    def run_table(self, run_id: str, name: str) -> pd.DataFrame | None:
        """One run's ``<name>.parquet`` (steps, events, candidates, ...); None when absent."""
        return _read_parquet(self.run_dir(run_id) / f"{name}.parquet")

    def _concat(self, read: Callable[[Path], pd.DataFrame | None]) -> pd.DataFrame:
        parts = []
        for run_id, method in self.ok_runs[["run_id", "method"]].itertuples(index=False):
            df = read(self.run_dir(run_id))
            if df is not None and len(df.columns):
                parts.append(df.assign(run_id=run_id, method=method))
        frame = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=["run_id", "method"])
        lead = ["run_id", "method"]
        return frame[lead + [c for c in frame.columns if c not in lead]]

    @cached_property
    def steps(self) -> pd.DataFrame:
        """Every complete run's ``steps.parquet`` (one row per 0.1 s)."""
        return self._concat(lambda d: _read_parquet(d / rundir.STEPS))

    @cached_property
    def events(self) -> pd.DataFrame:
        return self._concat(lambda d: _read_parquet(d / rundir.EVENTS))

    @cached_property
    def candidates(self) -> pd.DataFrame:
        """The proposed method's first plan: M x N candidates per run (Fig. 3)."""
        return self._concat(lambda d: _read_parquet(d / rundir.CANDIDATES))

    @cached_property
    def candidate_paths(self) -> pd.DataFrame:
        """Sampled candidate curves of the first plan, long format (Fig. 2); may be absent."""
        return self._concat(lambda d: _read_parquet(d / rundir.CANDIDATE_PATHS))

    @cached_property
    def clocks(self) -> pd.Series:
        """SUMO time (s) at which each run's AV started, by run_id: t_rel_s = time_s - clock.
        In the traffic experiment: the start of the measurement window (the end of the warm-up)."""
        if self.experiment == "traffic":
            warmup = float(self.manifest.get("scenario", {}).get("run", {}).get("warmup_s", RunConfig().warmup_s))
            return pd.Series(warmup, index=self.ok_runs["run_id"].to_numpy(), dtype=float)
        return pd.Series(
            {rid: av_start_sumo_time_s(self.run_dir(rid), self.layout.step_s) for rid in self.ok_runs["run_id"]},
            dtype=float,
        )

    def _sumo(self, name: str, relative: dict[str, str]) -> pd.DataFrame:
        """``relative``: SUMO time column -> the same time on the AV's clock."""
        file_name, reader = READERS[name]
        frame = self._concat(lambda d: reader(d / file_name))
        offset = frame["run_id"].map(self.clocks).astype(float)
        for src, dst in relative.items():
            frame[dst] = frame[src] - offset if src in frame else np.nan
        return frame

    @cached_property
    def fcd(self) -> pd.DataFrame:
        """SUMO's floating-car data of every vehicle, with ``t_rel_s``."""
        return self._sumo("fcd", {"time_s": "t_rel_s"})

    @cached_property
    def ssm(self) -> pd.DataFrame:
        """SSM conflicts of the AV (min TTC, max DRAC, PET), with ``*_rel_s`` times."""
        return self._sumo("ssm", {"begin_s": "begin_rel_s", "min_ttc_time_s": "min_ttc_rel_s"})

    @cached_property
    def tripinfo(self) -> pd.DataFrame:
        """Completed trips (timeLoss etc.), with ``depart_rel_s`` and ``arrival_rel_s``."""
        return self._sumo("tripinfo", {"depart_s": "depart_rel_s", "arrival_s": "arrival_rel_s"})

    @cached_property
    def collisions(self) -> pd.DataFrame:
        """Collisions SUMO detected, with ``t_rel_s``."""
        return self._sumo("collisions", {"time_s": "t_rel_s"})

    # -- the traffic experiment (docs/traffic.md) ----------------------------------------------
    @cached_property
    def avs(self) -> pd.DataFrame:
        """Every complete traffic run's ``avs.parquet``: one row per controlled AV."""
        return self._concat(lambda d: _read_parquet(d / "avs.parquet"))

    @cached_property
    def loops(self) -> pd.DataFrame:
        """SUMO's induction loops (E1), one row per loop and bin, SUMO's attribute names."""
        return self._sumo("loops", {"begin": "begin_rel_s"})

    @cached_property
    def e2(self) -> pd.DataFrame:
        """SUMO's lane-area detectors (E2) over the merge zone, one row per detector and bin."""
        return self._sumo("e2", {"begin": "begin_rel_s"})

    @cached_property
    def edgedata(self) -> pd.DataFrame:
        """SUMO's edge measures, one row per edge and bin of the measurement window."""
        return self._sumo("edgedata", {"begin": "begin_rel_s"})

    @cached_property
    def lanedata(self) -> pd.DataFrame:
        """SUMO's lane measures, one row per lane and bin of the measurement window."""
        return self._sumo("lanedata", {"begin": "begin_rel_s"})

    @cached_property
    def edge_emissions(self) -> pd.DataFrame:
        """SUMO's emissions per edge and bin (HBEFA, mg)."""
        return self._sumo("edge_emissions", {"begin": "begin_rel_s"})

    def run_fcd(self, run_id: str) -> pd.DataFrame:
        """One run's FCD (a traffic run's is large: read it only for the runs you need)."""
        file_name, reader = READERS["fcd"]
        frame = reader(self.run_dir(run_id) / file_name)
        return frame.assign(t_rel_s=frame["time_s"] - float(self.clocks.get(run_id, 0.0)))

    # -- trajectory baselines (rampctl trajectories) ---------------------------------------
    @cached_property
    def trajectories(self) -> pd.DataFrame | None:
        """One row per trajectory method (curvature, jerk, ...), None when not computed."""
        return _read_parquet(self.trajectories_dir / "trajectories.parquet")

    @cached_property
    def trajectory_samples(self) -> pd.DataFrame | None:
        return _read_parquet(self.trajectories_dir / "trajectory_samples.parquet")

    @cached_property
    def trajectory_states(self) -> pd.DataFrame | None:
        """The same comparison from many start states: one row per state and method, with
        each ranked column's ``_rank`` and ``_tied`` (controller.baselines.compare)."""
        return _read_parquet(self.trajectories_dir / "trajectory_states.parquet")

    @cached_property
    def start_states(self) -> pd.DataFrame | None:
        """Those start states, where they came from and whether they were compared (``status``)."""
        return _read_parquet(self.trajectories_dir / "start_states.parquet")


def _read_parquet(path: Path) -> pd.DataFrame | None:
    return pd.read_parquet(path) if path.is_file() else None


def av_start_sumo_time_s(run_dir: Path, step_s: float) -> float:
    """SUMO time of the AV's first FCD record, which is the state of ``t_rel_s = 0``.

    FCD labels a step with its start time, ``steps.parquet``'s ``time_s`` with its end, so
    without an FCD record the clock is the first ``time_s`` minus one step.
    """
    fcd = run_dir / FCD
    if fcd.is_file():
        marker = f'<vehicle id="{AV_ID}" '
        time_s = math.nan
        with fcd.open(encoding="utf-8") as fh:  # a text scan: the AV appears early, no need to parse it all
            for line in fh:
                if "<timestep " in line:
                    time_s = float(line.split('time="', 1)[1].split('"', 1)[0])
                elif marker in line:
                    return time_s
    steps = _read_parquet(run_dir / rundir.STEPS)
    if steps is not None and len(steps):
        return float(steps["time_s"].iloc[0] - steps["t_rel_s"].iloc[0] - step_s)
    return math.nan


def load_sweep(sweep_dir: str | Path, *, trajectories_dir: str | Path | None = None) -> SweepData:
    """Open ``sweep_dir``; :class:`InputError` when it holds no ``runs.parquet``.

    ``trajectories_dir``: the ``rampctl trajectories`` output (default ``sweep_dir/trajectories``).
    """
    root = Path(sweep_dir)
    table = root / "runs.parquet"
    if not root.is_dir():
        raise InputError(f"{root}: not a directory")
    if not table.is_file():
        raise InputError(f"{root}: no runs.parquet, so not a sweep directory (make one with rampctl sweep)")
    try:
        runs = pd.read_parquet(table)
    except (OSError, ValueError) as exc:
        raise InputError(f"{table}: unreadable ({exc})") from None
    missing = {"run_id", "method", "status"} - set(runs.columns)
    if missing:
        raise InputError(f"{table}: missing columns {', '.join(sorted(missing))}")
    manifest = read_json_object(root / "manifest.json") or {}
    return SweepData(
        root=root,
        runs=_clean_runs(runs),
        manifest=manifest,
        layout=Layout.from_sweep(root, manifest),
        trajectories_dir=Path(trajectories_dir) if trajectories_dir else root / "trajectories",
    )


class MissingData(LookupError):
    """The sweep lacks what a figure or table needs (e.g. no proposed run planned)."""


def representative_run(data: SweepData, method: str, *, needs: tuple[str, ...] = ()) -> str:
    """The complete run of ``method`` to show as an example: merged if any merged, then the
    initial distance nearest 0, then the lowest seed. ``needs``: files the run must have."""
    r = data.ok_runs[data.ok_runs["method"] == method]
    r = r[[all((data.run_dir(rid) / f).is_file() for f in needs) for rid in r["run_id"]]]
    if r.empty:
        what = f" with {', '.join(needs)}" if needs else ""
        raise MissingData(f"no complete {method} run{what}")
    order = r.assign(_not_merged=~r["merged"], _abs_d=r["distance_m"].abs())
    return str(order.sort_values(["_not_merged", "_abs_d", "distance_m", "seed"])["run_id"].iloc[0])
