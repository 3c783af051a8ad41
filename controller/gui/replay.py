"""``rampctl replay RUN_DIR``: watch a recorded run in sumo-gui.

Default: rerun the recording (its scenario.json, seed, distance and method) with
the controller driving, into a new directory (``--out``, or a temporary one that
is removed afterwards; RUN_DIR is never written), drawing through
:class:`controller.gui.overlay.GuiOverlay`, and finally check that the AV's path
equals the recorded ``steps.parquet``. ``--fcd``: play the recorded ``fcd.xml``
instead (:mod:`controller.gui.fcd_play`), for runs from another machine or SUMO
version; its check compares every vehicle of the playback's FCD with the recording.
A mismatch is a warning (exit 0): the replay still shows what SUMO does now.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from controller.config import Scenario, from_dict
from controller.domain.road import RoadGeometry
from controller.errors import InputError, SimulationError
from controller.files import staged_dir, write_json_atomic
from controller.gui.overlay import GuiOverlay, Shot, format_label
from controller.outputs import REPLAY, claim
from controller.run.spec import RunSpec
from controller.subcommand import add_command
from controller.sumo.display import require_display
from controller.sumo.road import road_for
from controller.sumo.sim import gui_backend
from controller.sumo.tools import sumo_version

if TYPE_CHECKING:
    from controller.gui.fcd_play import FcdStep

TOL_CONTROLLER_M = 1e-6  # same SUMO, seed and controller: the same floats
TOL_FCD_M = 1e-3  # fcd.xml holds positions to 4 decimals
DEFAULT_SIZE = "1600x500"
REPLAY_RECORD = "replay.json"  # written into --out; also marks the directory as a replay's


# -- the recording ---------------------------------------------------------------------
def _read_json(path: Path) -> dict[str, Any]:
    try:
        data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
        return data
    except FileNotFoundError:
        raise InputError(f"{path.parent}: no {path.name}: not a run directory of `rampctl run`") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: unreadable ({exc})") from None


@dataclass(frozen=True)
class RecordedRun:
    run_dir: Path
    scenario: Scenario
    road: RoadGeometry  # from the run's own copy of the net
    summary: dict[str, Any] | None  # None for --fcd of an incomplete run
    steps: pd.DataFrame | None

    @classmethod
    def load(cls, run_dir: Path, *, fcd: bool) -> RecordedRun:
        if not run_dir.is_dir():
            raise InputError(f"{run_dir}: no such run directory")
        sc = from_dict(_read_json(run_dir / "scenario.json"), base_dir=run_dir)
        if sc.experiment == "traffic":  # one overlay, one recorded AV path: the paper experiment's replay
            raise InputError(
                f"{run_dir}: a traffic-experiment run (a fleet of AVs); watch one live with "
                "rampctl run SCENARIO --gui --seed N --method M"
            )
        road = road_for(sc)
        summary = None if fcd and not (run_dir / "summary.json").is_file() else _read_json(run_dir / "summary.json")
        steps_file = run_dir / "steps.parquet"
        if not steps_file.is_file() and not fcd:
            raise InputError(f"{run_dir}: no steps.parquet to compare the replay with")
        steps = pd.read_parquet(steps_file) if steps_file.is_file() else None
        if fcd and not (run_dir / "fcd.xml").is_file():
            raise InputError(f"{run_dir}: no fcd.xml to play")
        return cls(run_dir, sc, road, summary, steps)

    def spec(self, backend: str) -> RunSpec:
        s = self.summary or {}
        try:
            return RunSpec(
                distance_m=float(s["distance_m"]), seed=int(s["seed"]), method=str(s["method"]), backend=backend
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{self.run_dir / 'summary.json'}: no usable {exc} for a replay") from None


def recorded_labels(steps: pd.DataFrame | None, step_s: float) -> Callable[[float], str]:
    """Label text per t_rel from the recorded phase and C_AV/C_vir (for the FCD playback)."""
    if steps is None or "phase" not in steps:
        return lambda t_rel_s: ""
    nan = pd.Series(math.nan, index=steps.index)
    table = {
        round(t / step_s): format_label(str(p), c_av_s=float(c), c_vir_s=float(v))
        for t, p, c, v in zip(steps["t_rel_s"], steps["phase"], steps.get("c_av_s", nan), steps.get("c_vir_s", nan))
    }
    return lambda t_rel_s: table.get(round(t_rel_s / step_s), "")


# -- the check --------------------------------------------------------------------------
@dataclass(frozen=True)
class PathComparison:
    """Recorded against replayed positions, joined on ``keys``."""

    keys: tuple[str, ...]
    n_recorded: int
    n_replayed: int
    n_common: int
    max_dev_m: float
    worst: dict[str, Any]  # key values and recorded x/y where the deviation is largest
    tol_m: float

    @property
    def matches(self) -> bool:
        return (
            self.n_common == self.n_recorded == self.n_replayed and self.n_common > 0 and self.max_dev_m <= self.tol_m
        )

    def describe(self) -> str:
        if self.matches:
            return f"replay matches the recording ({self.n_common} rows, largest deviation {self.max_dev_m:.3g} m)"
        parts = []
        if self.n_common:
            where = ", ".join(
                f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in self.worst.items() if k in self.keys
            )
            parts.append(
                f"largest deviation {self.max_dev_m:.3f} m at {where} "
                f"(recorded x={self.worst['x_m']:.3f} m, y={self.worst['y_m']:.3f} m)"
            )
        if not self.n_common == self.n_recorded == self.n_replayed:
            parts.append(f"{self.n_common} rows in common of {self.n_recorded} recorded and {self.n_replayed} replayed")
        return "replay differs from the recording: " + "; ".join(parts)


def compare_paths(
    recorded: pd.DataFrame, replayed: pd.DataFrame, *, keys: tuple[str, ...], tol_m: float
) -> PathComparison:
    """Join on ``keys`` and find the largest position deviation (columns x_m, y_m)."""
    both = recorded.merge(replayed, on=list(keys), suffixes=("", "_replay"))
    dev = ((both["x_m"] - both["x_m_replay"]) ** 2 + (both["y_m"] - both["y_m_replay"]) ** 2) ** 0.5
    worst: dict[str, Any] = {}
    max_dev = math.nan
    if len(both):
        i = int(dev.to_numpy().argmax())
        max_dev = float(dev.iloc[i])
        worst = {k: both[k].tolist()[i] for k in (*keys, "x_m", "y_m")}  # as Python scalars
    return PathComparison(
        keys=keys,
        n_recorded=len(recorded),
        n_replayed=len(replayed),
        n_common=len(both),
        max_dev_m=max_dev,
        worst=worst,
        tol_m=tol_m,
    )


def _av_path(steps: pd.DataFrame) -> pd.DataFrame:
    return steps[["t_rel_s", "av_x_m", "av_y_m"]].rename(columns={"av_x_m": "x_m", "av_y_m": "y_m"})


# -- the two modes ----------------------------------------------------------------------
def _replay_controller(rec: RecordedRun, dest: Path, a: argparse.Namespace, overlay: GuiOverlay) -> PathComparison:
    from controller.run.loop import run_to_dir

    spec = rec.spec(gui_backend(a.backend))
    print(
        f"replaying {rec.run_dir}: method {spec.method}, seed {spec.seed}, distance {spec.distance_m:g} m, "
        f"{spec.backend} + sumo-gui"
    )
    assert rec.steps is not None  # RecordedRun.load requires steps.parquet without --fcd
    recorded = rec.steps
    results: list[PathComparison] = []

    def check(run_dir: Path) -> None:  # before the replay directory is published, so it holds the check
        replayed = pd.read_parquet(run_dir / "steps.parquet")
        results.append(compare_paths(_av_path(recorded), _av_path(replayed), keys=("t_rel_s",), tol_m=TOL_CONTROLLER_M))
        _write_record(run_dir, rec, "controller", results[0])

    run_to_dir(rec.scenario, spec, dest, gui=True, delay_ms=a.delay, on_step=overlay.on_step, finish=check)
    return results[0]


def _replay_fcd(
    rec: RecordedRun, dest: Path, a: argparse.Namespace, overlay: GuiOverlay, steps: list[FcdStep]
) -> PathComparison:
    from controller.gui.fcd_play import fcd_frame, load_fcd, play_fcd

    sc = rec.scenario
    backend = gui_backend(a.backend)
    print(f"playing {rec.run_dir / 'fcd.xml'} ({len(steps)} timesteps) in {backend} + sumo-gui")
    step_s = sc.run.step_s

    def frame(fcd_steps: list[FcdStep]) -> pd.DataFrame:
        f = fcd_frame(fcd_steps, step_s)
        return f.assign(time_s=(f.pop("step") * step_s).round(6))

    with staged_dir(dest) as stage:  # published (replacing an earlier replay) only when complete
        play_fcd(
            sc,
            rec.road,
            steps,
            stage,
            backend=backend,
            delay_ms=a.delay,
            overlay=overlay,
            label_at=recorded_labels(rec.steps, sc.run.step_s),
        )
        played = load_fcd(stage / "fcd.xml", partial_ok=True)  # cut short if sumo-gui had to be ended
        result = compare_paths(frame(steps), frame(played), keys=("time_s", "vid"), tol_m=TOL_FCD_M)
        _write_record(stage, rec, "fcd", result)
    return result


def _write_record(dest: Path, rec: RecordedRun, mode: str, result: PathComparison) -> None:
    record: dict[str, Any] = {
        "run_dir": str(rec.run_dir.resolve()),
        "mode": mode,
        "sumo_version": sumo_version(),
        "status": "done",
        "matches": result.matches,
        "max_deviation_m": result.max_dev_m,
        "rows_compared": result.n_common,
    }
    write_json_atomic(dest / REPLAY_RECORD, record)


# -- the command ------------------------------------------------------------------------
def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--size: expected WIDTHxHEIGHT in pixels, e.g. {DEFAULT_SIZE}; got {text!r}") from None
    if not (100 <= w <= 8192 and 100 <= h <= 8192):
        raise InputError(f"--size: each side must be 100..8192 px, got {text!r}")
    return w, h


def _check_out(out: str | None, run_dir: Path, *, force: bool) -> Path | None:
    """--out must leave the recording as it is, and replace only an earlier replay (with --force)."""
    if out is None:
        return None
    o, r = Path(out).resolve(), run_dir.resolve()
    if o == r or o in r.parents or r in o.parents:
        raise InputError(f"--out {out}: must lie outside RUN_DIR and not contain it (the recording is kept as is)")
    claim(o, REPLAY, force=force)
    return o


def _shot(a: argparse.Namespace, step_s: float, last_t_rel_s: float) -> Shot | None:
    if (a.screenshot is None) != (a.at is None):
        raise InputError("--screenshot FILE and --at SECONDS go together")
    if a.screenshot is None:
        return None
    first = 2 * step_s  # the first step sizes the canvas (controller.gui.overlay)
    if not math.isfinite(a.at) or not first - 1e-9 <= a.at <= last_t_rel_s + 1e-9:
        raise InputError(
            f"--at: must be between {first:g} and {last_t_rel_s:g} s (time since the AV started, "
            f"t_rel_s of the recording), got {a.at:g}"
        )
    w, h = _parse_size(a.size)
    path = Path(a.screenshot).resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.unlink(missing_ok=True)  # so a missing picture is noticed
    return Shot(path=path, t_rel_s=round(a.at / step_s) * step_s, width_px=w, height_px=h)


def _cmd_replay(a: argparse.Namespace) -> int:
    """Rerun a run directory of `rampctl run` in sumo-gui with the controller driving (same
    scenario, seed, distance and method), the view following the AV, its candidate paths and
    chosen trajectory drawn, and the phase and C_AV shown; then check that the AV's path equals
    the recorded steps.parquet. --fcd plays the recorded fcd.xml without the controller. Needs a
    display: headless, use `xvfb-run -a rampctl replay ...`. Exit 0 (a mismatch is a warning),
    1 SUMO failed, 2 bad input or no display."""
    run_dir = Path(a.run_dir)
    gui_backend(a.backend)
    if a.delay < 0 or not math.isfinite(a.delay):
        raise InputError(f"--delay: must be >= 0 ms, got {a.delay:g}")
    rec = RecordedRun.load(run_dir, fcd=a.fcd)
    out = _check_out(a.out, run_dir, force=a.force)
    step_s = rec.scenario.run.step_s
    fcd_steps: list[FcdStep] = []
    if a.fcd:
        from controller.gui.fcd_play import av_times, load_fcd

        fcd_steps = load_fcd(run_dir / "fcd.xml")
        span = av_times(fcd_steps)
        last = span[1] - span[0] if span else 0.0
    else:
        assert rec.steps is not None  # RecordedRun.load requires steps.parquet without --fcd
        last = float(rec.steps["t_rel_s"].max())
    shot = _shot(a, step_s, last)
    require_display(f"rampctl replay {run_dir}{' --fcd' if a.fcd else ''} ...")  # before anything is written
    with tempfile.TemporaryDirectory(prefix="rampctl-replay-") as scratch:
        overlay = GuiOverlay(
            step_s=step_s, view_y_m=rec.road.lane_line_y_m, shot=shot, sizing_file=Path(scratch) / "sizing.png"
        )
        dest = out if out is not None else Path(scratch) / "replay"
        if a.fcd:
            result = _replay_fcd(rec, dest, a, overlay, fcd_steps)
        else:
            result = _replay_controller(rec, dest, a, overlay)
    _report(result, rec)
    if out is not None:
        print(f"replay directory: {out}")
    if shot is not None:
        if not shot.path.is_file():
            raise SimulationError(
                f"sumo-gui wrote no screenshot {shot.path} (the replay ended before t_rel={shot.t_rel_s:g} s?)"
            )
        print(f"screenshot: {shot.path} (t_rel={shot.t_rel_s:g} s)")
    return 0


def _report(result: PathComparison, rec: RecordedRun) -> None:
    if result.matches:
        print(result.describe())
        return
    recorded = (rec.summary or {}).get("sumo_version")
    note = (
        f"; recorded with SUMO {recorded}, replayed with {sumo_version()}"
        if recorded and recorded != sumo_version()
        else ""
    )
    print(f"rampctl: warning: {result.describe()}{note}", file=sys.stderr)


def register_cli(sub: Any, scenario_args: Callable[[argparse.ArgumentParser], None]) -> None:
    del scenario_args  # a replay takes its scenario from the run directory
    p = add_command(
        sub,
        "replay",
        _cmd_replay,
        help="watch a recorded run in sumo-gui (rerun with the controller, or play its fcd.xml)",
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run directory of `rampctl run` (never written)")
    p.add_argument("--fcd", action="store_true", help="play the recorded fcd.xml instead of rerunning the controller")
    p.add_argument(
        "--backend",
        choices=("libsumo", "traci"),
        default=None,
        help="sumo-gui always runs through traci, as a process of its own (ended if it hangs at shutdown)",
    )
    p.add_argument(
        "--delay", type=float, default=0.0, metavar="MS", help="sumo-gui delay per step in ms (100: real time)"
    )
    p.add_argument("--screenshot", metavar="FILE", default=None, help="save the view as FILE (.png, .jpg, .svg, ...)")
    p.add_argument(
        "--at",
        type=float,
        default=None,
        metavar="SECONDS",
        help="when to take the screenshot: seconds since the AV started (steps.parquet t_rel_s)",
    )
    p.add_argument(
        "--size", default=DEFAULT_SIZE, metavar="WxH", help=f"screenshot size in px (default {DEFAULT_SIZE})"
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="keep the replay's own run directory here (default: a temporary one, removed)",
    )
    p.add_argument("--force", action="store_true", help="replace an earlier replay directory at --out (nothing else)")
