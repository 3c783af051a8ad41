"""One run: the co-simulation step loop, and the run directory it fills.

:func:`execute_run` fills a given directory; :func:`run_to_dir` publishes it atomically
through :func:`controller.run.rundir.produce`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from controller.config import Scenario
from controller.domain.footprint import ttc_2d
from controller.domain.ids import AV_ID, FV_ID, RV_ID
from controller.domain.sensing import Sensor
from controller.domain.state import Lane, Neighbour, Snapshot
from controller.files import write_json_atomic
from controller.methods.base import Method
from controller.methods.registry import make_method
from controller.methods.sumo_native import SumoMethod
from controller.run import rundir
from controller.run.contacts import Contact, ContactJudge
from controller.run.perturbations import enabled_perturbations, perturbation_summary_fields
from controller.run.perturbations.base import Perturbation
from controller.run.placement import place_vehicles
from controller.run.spec import RunSpec, validate_spec
from controller.run.steplog import RunLog
from controller.run.summary import RunSummary, SumoCollision, Timing, summarise
from controller.run.sumo_setup import make_sim
from controller.run.vehicle import NO_DISTURBANCE, AvVehicle, StepRecord
from controller.sumo.demand import write_routes
from controller.sumo.sim import Sim

OnStep = Callable[[Sim, Snapshot, Method], None]


def step_row(snap: Snapshot, method: Method, cmd_speed: float, overlap_ids: list[str]) -> dict[str, Any]:
    """One row of ``steps.parquet``."""
    av = snap.av
    row: dict[str, Any] = {
        "time_s": snap.time_s,
        "t_rel_s": snap.t_rel_s,
        "av_x_m": av.x_m,
        "av_y_m": av.y_m,
        "av_speed_mps": av.speed_mps,
        "av_accel_mps2": av.accel_mps2,
        "av_heading_rad": av.heading_rad,
        "av_lane": int(snap.av_lane),
        "phase": str(method.phase),
        "cmd_speed_mps": cmd_speed,
        "c_av_s": math.nan,
        "c_vir_s": math.nan,
    }
    row.update(method.telemetry())
    lanes = (method.road.ramp_lane_y_m, method.road.main_lane_y_m)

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
    # the target lane: the main lane's vehicles ahead of and behind the AV's front bumper
    main = [n for n in snap.neighbours if n.lane == Lane.MAIN]
    row["ttc_main_ahead_s"] = min((in_range[n.vid] for n in main if n.state.x_m > av.x_m), default=math.inf)
    row["ttc_main_behind_s"] = min((in_range[n.vid] for n in main if n.state.x_m <= av.x_m), default=math.inf)
    row["n_neighbours"] = len(snap.neighbours)
    row["overlap_ids"] = ",".join(overlap_ids)
    row.update(StepRecord().columns())  # filled once the step's command is executed
    return row


def read_snapshot(sim: Sim, t0: float, sc: Scenario) -> Snapshot | None:
    """What the method sees after the last step; None once the AV has left the network."""
    return vehicle_snapshot(sim, AV_ID, t0, sc, fv_id=FV_ID, rv_id=RV_ID)


def vehicle_snapshot(
    sim: Sim, vid: str, t0: float, sc: Scenario, *, fv_id: str | None = None, rv_id: str | None = None
) -> Snapshot | None:
    """What the method driving ``vid`` (controlled since SUMO time ``t0``) sees after the last step,
    with ``fv_id``/``rv_id`` as its designated front and rear vehicles (none: ``None``); None once
    ``vid`` has left the network."""
    av = sim.read_controlled(vid)
    if av is None:
        return None
    return Snapshot(
        time_s=round(sim.time_s, 6),
        t_rel_s=round(sim.time_s - t0, 6),
        av=av.state,
        av_lane=av.lane,
        av_length_m=sc.vehicle.length_m,
        av_width_m=sc.vehicle.width_m,
        fv=sim.read(fv_id) if fv_id is not None else None,
        rv=sim.read(rv_id) if rv_id is not None else None,
        neighbours=sim.surroundings_of(vid),
    )


@dataclass
class Recording:
    """What the step loop collects besides the method's own events."""

    log: RunLog = field(default_factory=RunLog)
    contacts: list[Contact] = field(default_factory=list)
    sumo_collisions: list[SumoCollision] = field(default_factory=list)
    controller_ns: list[int] = field(default_factory=list)
    sumo_ns: int = 0
    end_reason: str = "timeout"


def step_loop(
    sim: Sim,
    sc: Scenario,
    method: Method,
    perturbations: list[Perturbation],
    t0: float,
    rec: Recording,
    on_step: OnStep | None,
    sensor: Sensor | None = None,
) -> None:
    """Every step: read, record, perturb, act, execute (controller/run/vehicle.py), move, step;
    until the road end, the time limit or the AV leaving. The method acts on what ``sensor``
    makes of the step's surroundings (default: the truth) and on the AV's measured state; the
    collision judge, the step log and the perturbations see the truth."""
    judge = ContactJudge(
        length_m=sc.vehicle.length_m, width_m=sc.vehicle.width_m, cut_in_window_s=sc.safety.cut_in_window_s
    )
    vehicle = AvVehicle(sc)
    rv_held = True
    cmd_speed = math.nan if method.sumo_drives else sc.av.start_speed_mps
    while (snap := read_snapshot(sim, t0, sc)) is not None:
        hits, new_contacts = judge.update(snap.t_rel_s, snap.av, snap.neighbours)
        rec.contacts.extend(new_contacts)
        row = step_row(snap, method, cmd_speed, hits)
        rec.log.append(row)
        for p in perturbations:
            for detail in p.update(sim, snap):
                method.log(snap.t_rel_s, "hostile", detail)
        if rv_held and (snap.av_lane == Lane.MAIN or snap.rv is None):
            if snap.rv is not None:
                sim.hold_lane(RV_ID, False)
            rv_held = False
        if on_step is not None:
            on_step(sim, snap, method)
        if snap.av.x_m + snap.av.speed_mps * sc.run.step_s >= method.road.main_length_m - 0.5:
            rec.end_reason = "road_end"  # the next step would leave the road
            return
        if snap.t_rel_s >= sc.run.max_duration_s - 1e-9:
            return
        c0 = time.perf_counter_ns()
        seen = snap if sensor is None else sensor.perceive(snap)
        measured = vehicle.measured(snap.av)  # what SUMO reports, plus the steering held
        cmd = method.act(dataclasses.replace(seen, av=measured))
        if cmd is not None:
            disturbance = NO_DISTURBANCE
            for p in perturbations:
                disturbance = disturbance.combine(p.disturbance(snap))
            cmd, record = vehicle.execute(measured, cmd, disturbance)
            row.update(record.columns())
        rec.controller_ns.append(time.perf_counter_ns() - c0)
        s0 = time.perf_counter_ns()
        if cmd is not None:
            sim.move_av(cmd)
            cmd_speed = cmd.speed_mps
        sim.step()
        if cmd is not None:
            sim.report_av_speed()
        rec.sumo_collisions += [SumoCollision(round(sim.time_s - t0, 6), *c) for c in sim.av_collisions()]
        rec.sumo_ns += time.perf_counter_ns() - s0
    rec.end_reason = "left"


def execute_run(
    sc: Scenario,
    spec: RunSpec,
    run_dir: Path,
    *,
    method: Method | None = None,
    gui: bool = False,
    delay_ms: float = 0.0,
    on_step: OnStep | None = None,
) -> dict[str, Any]:
    """Run one simulation into ``run_dir`` (which must exist) and return its summary.

    ``method``: the driving method (default: a new one of ``spec.method``); ``on_step(sim,
    snap, method)`` is called every step (the GUI replay draws with it).
    """
    road = validate_spec(sc, spec)
    if sc.experiment == "traffic":  # a fleet in real flows: its own loop (docs/traffic.md)
        from controller.run.fleet import execute_traffic_run

        return execute_traffic_run(sc, road, spec, run_dir, gui=gui, delay_ms=delay_ms)
    method = make_method(spec.method, sc, road) if method is None else method
    run_dir = Path(run_dir)
    _, demand = rundir.write_inputs(sc, run_dir)
    lane_change_s = method.lane_change_duration_s if isinstance(method, SumoMethod) else None
    routes = write_routes(sc, road, demand, av_lane_change_s=lane_change_s)
    perturbations = enabled_perturbations(sc, road)
    rec = Recording()
    wall0 = time.perf_counter()
    with make_sim(sc, road, spec, run_dir, routes, gui=gui, delay_ms=delay_ms, av_lane_change_s=lane_change_s) as sim:
        sim.run_until(sc.run.warmup_s)
        placed = place_vehicles(sim, sc, spec, perturbations, sumo_drives=method.sumo_drives)
        t0 = sim.time_s
        method.start(placed.start)
        for detail in placed.make_room:
            method.log(0.0, "make_room", detail)
        for detail in placed.hostile:
            method.log(0.0, "hostile", detail)
        sensor = Sensor(sc.sensing, step_s=sc.run.step_s, seed=spec.seed)
        step_loop(sim, sc, method, perturbations, t0, rec, on_step, sensor)
    sim.check_outputs()
    return write_results(sc, spec, run_dir, method, perturbations, rec, wall_s=time.perf_counter() - wall0)


def write_results(
    sc: Scenario,
    spec: RunSpec,
    run_dir: Path,
    method: Method,
    perturbations: list[Perturbation],
    rec: Recording,
    *,
    wall_s: float,
) -> dict[str, Any]:
    """The run's tables and ``summary.json`` (written last: its presence means complete)."""
    steps = rec.log.frame()
    rundir.write_table(run_dir, rundir.STEPS, steps)
    events = pd.DataFrame([e.__dict__ for e in method.events], columns=["t_rel_s", "kind", "detail"])
    rundir.write_table(run_dir, rundir.EVENTS, events)
    for name, table in method.artifacts().items():
        rundir.write_table(run_dir, f"{name}.parquet", table)
    contacts = pd.DataFrame(
        [{**c.__dict__, "av_at_fault": c.av_at_fault} for c in rec.contacts],
        columns=["t_rel_s", "other", "kind", "av_at_fault"],
    )
    rundir.write_table(run_dir, rundir.CONTACTS, contacts)
    ns = rec.controller_ns
    timing = Timing(
        wall_s=wall_s,
        sumo_s=rec.sumo_ns * 1e-9,
        controller_s=sum(ns) * 1e-9,
        controller_median_us=float(np.median(ns)) * 1e-3 if ns else 0.0,
        controller_p95_us=float(np.percentile(ns, 95)) * 1e-3 if ns else 0.0,
        steps=len(ns),
    )
    summary: RunSummary = summarise(
        sc,
        method.road,
        spec,
        steps,
        decision_time_s=method.decision_time_s,
        event_kinds=[e.kind for e in method.events],
        contacts=rec.contacts,
        sumo_collisions=rec.sumo_collisions,
        end_reason=rec.end_reason,
        timing=timing,
    )
    fields = perturbation_summary_fields()
    for p in perturbations:
        fields.update(p.summary())
    data = summary.to_dict(fields)
    write_json_atomic(run_dir / rundir.SUMMARY, data)
    return data


def run_to_dir(
    sc: Scenario, spec: RunSpec, out_dir: Path, *, finish: Callable[[Path], None] | None = None, **kwargs: Any
) -> dict[str, Any]:
    """Run into ``out_dir``, published only when complete; ``finish(dir)`` may add to the
    complete directory before it is published (the replay's check).

    On a failure the directory is published with ``status.json`` saying why and no
    summary (at ``out_dir.failed`` when ``out_dir`` holds an earlier run, which is left
    untouched), and the error is raised. Whether ``out_dir`` may be written at all is the
    caller's to check (:func:`controller.outputs.claim`).
    """
    validate_spec(sc, spec)
    out_dir = Path(out_dir)
    result: dict[str, Any] = {}

    def work(tmp: Path) -> None:
        result.update(execute_run(sc, spec, tmp, **kwargs))
        if finish is not None:
            finish(tmp)

    earlier = out_dir.is_dir() and any(out_dir.iterdir())
    failed_to = out_dir.with_name(out_dir.name + ".failed") if earlier else out_dir
    produced = rundir.produce(out_dir, work, failed_to=failed_to)
    if produced.error is not None:
        raise produced.error
    return result
