"""The co-simulation step loop and the run directory it leaves.

``execute_run`` fills a given directory; ``run_to_dir`` wraps it so that a run
directory appears only when complete (written under a temporary name, renamed at
the end) and a failed run leaves a directory that says so, without a summary.
"""

from __future__ import annotations

import math
import os
import shutil
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import __version__
from .config import METHODS, Scenario, check_distance
from .demand import write_routes
from .errors import InputError, SimulationError
from .methods.base import Method
from .runlog import RunLog, write_json_atomic
from .hostile import HostileTraffic
from .run_safety import safety_summary
from .safety import Contact, ContactJudge, ttc_2d
from .sim import AV_ID, MAIN_LANE, RAMP_LANE, Sim, SimOutputs
from .state import Neighbour, Snapshot, VehicleState
from .sumo_tools import sumo_version

FV_ID, RV_ID = "fv", "rv"
FV_COLOR = (255, 200, 0, 255)
RV_COLOR = (120, 120, 255, 255)


@dataclass(frozen=True)
class RunSpec:
    """What makes one run: the scenario plus the sweep coordinates."""

    distance_m: float
    seed: int
    method: str = "proposed"
    backend: str = "libsumo"


def make_method(name: str, sc: Scenario) -> Method:
    if name == "proposed":
        from .methods.proposed import ProposedMethod

        return ProposedMethod(sc)
    if name == "apf":
        from .methods.apf import APFMethod

        return APFMethod(sc)
    if name == "sumo":
        from .methods.sumo_native import SumoMethod

        return SumoMethod(sc)
    raise InputError(f"method: unknown method {name!r} (known: {', '.join(METHODS)})")


def validate_spec(sc: Scenario, spec: RunSpec) -> None:
    check_distance(sc, spec.distance_m)
    if spec.method not in METHODS:
        raise InputError(f"method: unknown method {spec.method!r} (known: {', '.join(METHODS)})")
    if spec.backend not in ("libsumo", "traci"):
        raise InputError(f"backend: must be libsumo or traci, got {spec.backend!r}")
    if isinstance(spec.seed, bool) or not isinstance(spec.seed, int) or not 0 <= spec.seed < 2**31:
        raise InputError(f"seed: must be an integer in [0, 2^31), got {spec.seed!r}")


def _row(snap: Snapshot, method: Method, cmd_speed: float, overlap_ids: list[str]) -> dict[str, Any]:
    av = snap.av
    row: dict[str, Any] = {
        "time_s": snap.time_s, "t_rel_s": snap.t_rel_s,
        "av_x_m": av.x_m, "av_y_m": av.y_m, "av_speed_mps": av.speed_mps, "av_accel_mps2": av.accel_mps2,
        "av_heading_rad": av.heading_rad, "av_lane": snap.av_lane, "phase": method.phase,
        "cmd_speed_mps": cmd_speed, "c_av_s": math.nan, "c_vir_s": math.nan,
    }
    row.update(method.telemetry())
    lanes = (method.sc.road.ramp_lane_y_m, method.sc.road.main_lane_y_m)

    def ttc(nb: Neighbour) -> float:
        return ttc_2d(av, nb, av_length_m=snap.av_length_m, av_width_m=snap.av_width_m, lane_centres_y_m=lanes)

    in_range = {n.vid: ttc(n) for n in snap.neighbours}
    for tag, nb in (("fv", snap.fv), ("rv", snap.rv)):
        row[f"{tag}_x_m"] = nb.state.x_m if nb else math.nan
        row[f"{tag}_y_m"] = nb.state.y_m if nb else math.nan
        row[f"{tag}_speed_mps"] = nb.state.speed_mps if nb else math.nan
        row[f"ttc_{tag}_s"] = (in_range[nb.vid] if nb.vid in in_range else ttc(nb)) if nb else math.nan
    ttc_min, ttc_id = min(((v, k) for k, v in in_range.items()), default=(math.inf, ""))
    row["ttc_min_s"], row["ttc_min_id"] = ttc_min, ttc_id if math.isfinite(ttc_min) else ""  # any vehicle in range
    row["n_neighbours"] = len(snap.neighbours)
    row["overlap_ids"] = ",".join(overlap_ids)
    return row


def _snapshot(sim: Sim, t0: float, length: float, width: float) -> Snapshot | None:
    av = sim.read_av()
    if av is None:
        return None
    return Snapshot(time_s=round(sim.time_s, 6), t_rel_s=round(sim.time_s - t0, 6), av=av.state, av_lane=av.lane,
                    av_length_m=length, av_width_m=width, fv=sim.read(FV_ID), rv=sim.read(RV_ID),
                    neighbours=sim.surroundings())


def execute_run(sc: Scenario, spec: RunSpec, run_dir: Path, *, gui: bool = False, delay_ms: float = 0.0,
                on_step: Any = None) -> dict[str, Any]:
    """Run one simulation into ``run_dir`` (which must exist) and return its summary.

    ``on_step(sim, snap, method)`` is called every step (the GUI replay draws with it).
    """
    validate_spec(sc, spec)
    run_dir = Path(run_dir)
    shutil.copyfile(sc.net_path, run_dir / "ramp.net.xml")
    stored = {**sc.to_dict(), "road": {**sc.to_dict()["road"], "net_file": "ramp.net.xml"}}
    write_json_atomic(run_dir / "scenario.json", stored)
    routes = write_routes(sc, run_dir / "demand.rou.xml")
    outputs = SimOutputs.in_dir(run_dir)
    method = make_method(spec.method, sc)
    veh = sc.vehicle
    log = RunLog()
    sumo_collisions: list[dict[str, Any]] = []
    contacts: list[Contact] = []
    judge = ContactJudge(length_m=veh.length_m, width_m=veh.width_m, cut_in_window_s=sc.safety.cut_in_window_s)
    hostile = HostileTraffic(sc, fv_id=FV_ID, rv_id=RV_ID)
    controller_ns: list[int] = []
    sumo_ns = 0
    wall0 = time.perf_counter()
    end_reason = "timeout"
    with Sim(sc, routes=routes, outputs=outputs, seed=spec.seed, backend=spec.backend, gui=gui,
             delay_ms=delay_ms) as sim:
        sim.run_until(sc.run.warmup_s)
        x_av = sc.av.start_x_m
        placements = ((MAIN_LANE, x_av + spec.distance_m, sc.av.fv_speed_mps),
                      (RAMP_LANE, x_av - sc.av.rv_gap_m, sc.av.rv_speed_mps), (RAMP_LANE, x_av, sc.av.start_speed_mps))
        for lane, x, speed in placements:
            sim.clear_zone(lane=lane, x_m=x, ahead_m=sc.run.clear_zone_m,
                           behind_m=sc.run.clear_zone_m + speed * sc.run.clear_headway_s)
        setup_notes = hostile.setup(sim, fv_x_m=x_av + spec.distance_m)
        # slow leaders and fast followers (sloppy or dense traffic) would make SUMO refuse the FV/RV
        sim.clear_unsafe(lane=MAIN_LANE, x_m=x_av + spec.distance_m, speed_mps=sc.av.fv_speed_mps, vtype=hostile.fv_type)
        sim.clear_unsafe(lane=RAMP_LANE, x_m=x_av - sc.av.rv_gap_m, speed_mps=sc.av.rv_speed_mps)
        sim.add_vehicle(FV_ID, lane=MAIN_LANE, x_m=x_av + spec.distance_m, speed_mps=sc.av.fv_speed_mps,
                        vtype=hostile.fv_type, color=FV_COLOR)
        sim.add_vehicle(RV_ID, lane=RAMP_LANE, x_m=x_av - sc.av.rv_gap_m, speed_mps=sc.av.rv_speed_mps, color=RV_COLOR)
        # The paper's RV follows the AV in the ramp lane; LC2013 would move it to the main
        # lane at once (the ramp ends), so it is held there until the AV has left the ramp.
        sim.hold_lane(RV_ID, True)
        rv_held = True
        start = VehicleState(x_m=x_av, y_m=sc.road.ramp_lane_y_m, heading_rad=0.0, speed_mps=sc.av.start_speed_mps)
        sim.add_av(start, sumo_drives=method.sumo_drives)
        sim.step()
        sim.report_av_speed()
        present = sim.present()
        missing = [v for v in (AV_ID, FV_ID, RV_ID) if v not in present]
        if missing:
            raise SimulationError(f"SUMO could not insert {', '.join(missing)} at t={sim.time_s:.1f} s")
        sim.subscribe([FV_ID, RV_ID])  # results are available at once, no extra step
        hostile.start(sim)
        t0 = sim.time_s
        method.start(start)
        for detail in setup_notes:
            method.log(0.0, "hostile", detail)
        cmd_speed = math.nan if method.sumo_drives else start.speed_mps
        while True:
            snap = _snapshot(sim, t0, veh.length_m, veh.width_m)
            if snap is None:
                end_reason = "left"
                break
            hits, new_contacts = judge.update(snap.t_rel_s, snap.av, snap.neighbours)
            contacts.extend(new_contacts)
            log.append(_row(snap, method, cmd_speed, hits))
            for detail in hostile.update(sim, snap):
                method.log(snap.t_rel_s, "hostile", detail)
            if rv_held and (snap.av_lane == MAIN_LANE or snap.rv is None):
                if snap.rv is not None:
                    sim.hold_lane(RV_ID, False)
                rv_held = False
            if on_step is not None:
                on_step(sim, snap, method)
            if snap.av.x_m + snap.av.speed_mps * sc.run.step_s >= sc.road.main_length_m - 0.5:
                end_reason = "road_end"  # the next step would leave the road
                break
            if snap.t_rel_s >= sc.run.max_duration_s - 1e-9:
                break
            c0 = time.perf_counter_ns()
            cmd = method.act(snap)
            controller_ns.append(time.perf_counter_ns() - c0)
            s0 = time.perf_counter_ns()
            if cmd is not None:
                sim.move_av(cmd)
                cmd_speed = cmd.speed_mps
            sim.step()
            if cmd is not None:
                sim.report_av_speed()
            for collider, victim, kind in sim.av_collisions():
                sumo_collisions.append({"t_rel_s": round(sim.time_s - t0, 6), "collider": collider,
                                        "victim": victim, "type": kind})
            sumo_ns += time.perf_counter_ns() - s0
    wall = time.perf_counter() - wall0
    steps = log.write(run_dir / "steps.parquet")
    events = pd.DataFrame([e.__dict__ for e in method.events], columns=["t_rel_s", "kind", "detail"])
    events.to_parquet(run_dir / "events.parquet", index=False)
    for name, table in method.artifacts().items():
        table.to_parquet(run_dir / f"{name}.parquet", index=False)
    pd.DataFrame([{**c.__dict__, "av_at_fault": c.av_at_fault} for c in contacts],
                 columns=["t_rel_s", "other", "kind", "av_at_fault"]).to_parquet(run_dir / "contacts.parquet", index=False)
    summary = summarise(sc, spec, steps, method, sumo_collisions=sumo_collisions, contacts=contacts,
                        end_reason=end_reason)
    summary.update(safety_summary(sc, steps, contacts=contacts, sumo_collisions=sumo_collisions, av_id=AV_ID,
                                  event_kinds=[e.kind for e in method.events],
                                  fv_brake_s=hostile.fv_brake_s, rv_close_s=hostile.rv_close_s))
    summary["timing"] = {
        "wall_s": wall, "sumo_s": sumo_ns * 1e-9, "controller_s": sum(controller_ns) * 1e-9,
        "controller_median_us": float(np.median(controller_ns)) * 1e-3 if controller_ns else 0.0,
        "controller_p95_us": float(np.percentile(controller_ns, 95)) * 1e-3 if controller_ns else 0.0,
        "steps": len(controller_ns),
    }
    write_json_atomic(run_dir / "summary.json", summary)
    return summary


def _first_time(mask: np.ndarray, t: np.ndarray) -> float:
    idx = np.flatnonzero(mask)
    return float(t[idx[0]]) if idx.size else math.nan


def summarise(sc: Scenario, spec: RunSpec, steps: pd.DataFrame, method: Method, *,
              sumo_collisions: list[dict[str, Any]], contacts: list[Contact],
              end_reason: str) -> dict[str, Any]:
    t = steps["t_rel_s"].to_numpy()
    y = steps["av_y_m"].to_numpy()
    x = steps["av_x_m"].to_numpy()
    ramp_y, main_y = sc.road.ramp_lane_y_m, sc.road.main_lane_y_m
    done = sc.planner.lateral_done_m
    lc_start = _first_time(np.abs(y - ramp_y) > done, t)
    after = t >= (lc_start if math.isfinite(lc_start) else math.inf)
    lc_end = _first_time(after & (np.abs(y - main_y) <= done), t)
    ttc = steps["ttc_fv_s"].to_numpy(dtype=float)
    ttc_finite = ttc[np.isfinite(ttc)]
    i_start = np.flatnonzero(t == lc_start)
    others = sorted({c.other for c in contacts})
    collided_with = sorted({c["victim"] if c["collider"] == AV_ID else c["collider"] for c in sumo_collisions})
    n_sumo = len(collided_with)
    n_project = len(others)
    return {
        "status": "ok",
        "method": spec.method, "seed": spec.seed, "distance_m": spec.distance_m, "backend": spec.backend,
        "fv_id": FV_ID, "rv_id": RV_ID,
        "merged": bool(math.isfinite(lc_end)) and n_sumo == 0 and n_project == 0,
        "collisions": max(n_sumo, n_project),
        "sumo_collisions": n_sumo, "project_collisions": n_project,
        "collision_partners": sorted(set(others) | set(collided_with)),
        "decision_time_s": method.decision_time_s if method.decision_time_s is not None else math.nan,
        "lane_change_start_s": lc_start, "lane_change_end_s": lc_end,
        "lane_change_duration_s": lc_end - lc_start,
        "merge_x_m": float(x[np.flatnonzero(t == lc_end)[0]]) if math.isfinite(lc_end) else math.nan,
        "mean_speed_mps": float(steps["av_speed_mps"].mean()),
        "std_speed_mps": float(steps["av_speed_mps"].std(ddof=0)),
        "min_ttc_fv_s": float(ttc_finite.min()) if ttc_finite.size else math.inf,
        "ttc_fv_at_lane_change_start_s": float(ttc[i_start[0]]) if i_start.size else math.nan,
        "stopped_on_ramp": bool(((steps["av_speed_mps"] < 0.1) & (steps["av_lane"] == RAMP_LANE)).any()),
        "aborts": int(sum(e.kind == "abort" for e in method.events)),
        "replans": int(sum(e.kind == "replan" for e in method.events)),
        "end_reason": end_reason, "duration_s": float(t[-1]) if len(t) else 0.0,
        "sumo_version": sumo_version(), "package_version": __version__,
        "scenario": sc.name, "scenario_sha256": sc.sha256(),
    }


def run_to_dir(sc: Scenario, spec: RunSpec, out_dir: Path, **kwargs: Any) -> dict[str, Any]:
    """Run into a temporary sibling of ``out_dir`` and rename it when complete.

    On a SUMO failure the directory is kept as ``out_dir`` (or ``out_dir.failed`` when
    ``out_dir`` already holds an earlier run, which is left untouched) with
    ``status.json`` saying why, and no summary.
    """
    validate_spec(sc, spec)
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_dir.with_name(f".{out_dir.name}.partial-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        summary = execute_run(sc, spec, tmp, **kwargs)
    except BaseException as exc:
        (tmp / "summary.json").unlink(missing_ok=True)
        reason = str(exc) if isinstance(exc, (SimulationError, InputError)) else f"{type(exc).__name__}: {exc}"
        write_json_atomic(tmp / "status.json", {"status": "failed", "error": reason,
                                                "traceback": traceback.format_exc()})
        dest = out_dir if not out_dir.exists() else out_dir.with_name(out_dir.name + ".failed")
        shutil.rmtree(dest, ignore_errors=True)
        os.replace(tmp, dest)
        raise
    write_json_atomic(tmp / "status.json", {"status": "ok"})
    if out_dir.exists():
        old = out_dir.with_name(f".{out_dir.name}.old-{os.getpid()}")
        os.replace(out_dir, old)
        os.replace(tmp, out_dir)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, out_dir)
    return summary
