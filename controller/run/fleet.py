"""The traffic experiment: a fleet of controlled AVs in real flows, measured by SUMO (docs/traffic.md).

SUMO inserts every vehicle from the flows of :mod:`controller.sumo.traffic_demand`; each AV
(``av.0``, ``av.1``, ...) is taken over after the step that inserted it, or, where the ramp
begins with an approach that is not beside the main lane (a loop, a slip road: docs/nets.md),
once SUMO has driven it onto the ramp lane beside the main lane; it gets its own method
instance and :class:`~controller.run.contacts.ContactJudge`. Every step, for every AV
in insertion order: its :class:`~controller.domain.state.Snapshot` (``fv``/``rv`` None, every
vehicle in its sensing range as a neighbour, the other AVs included), one row of
``steps.parquet`` (:func:`controller.run.loop.step_row` and ``av_id``), its method's command;
then one SUMO step for all. An AV whose next step would leave the road is handed back to SUMO
(as the paper's run ends there). The run ends ``run.measure_s`` after the warm-up.

The run directory holds what a paper run has, with ``steps``, ``events`` and ``contacts`` of
every AV (an ``av_id`` column), plus ``avs.parquet`` (one row per AV), SUMO's measurements
(:mod:`controller.sumo.measure`) and ``step_timing.parquet`` (controller and SUMO wall time per
step, the only file that differs between identical runs).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from controller.config import Scenario
from controller.domain.road import RoadGeometry
from controller.domain.state import Lane
from controller.errors import InputError
from controller.files import write_json_atomic
from controller.methods.base import Method
from controller.methods.registry import METHODS, make_method
from controller.methods.sumo_native import SumoMethod
from controller.run import rundir
from controller.run.contacts import Contact, ContactJudge
from controller.run.loop import step_row, vehicle_snapshot
from controller.run.perturbations import enabled_perturbations, perturbation_summary_fields
from controller.run.spec import RunSpec
from controller.run.steplog import RunLog
from controller.run.summary import STOP_SPEED_MPS, RunSummary, SumoCollision, Timing, av_measures
from controller.run.sumo_setup import make_sim
from controller.run.traffic_summary import aggregate_avs, traffic_measures
from controller.sumo.measure import device_options, loops, write_additional
from controller.sumo.sim import Sim, SimOutputs
from controller.sumo.traffic_demand import AV_PREFIX, write_traffic_routes

AVS = "avs.parquet"
AT_INSERTION = "overlap_at_insertion"  # a contact kind of its own: not the AV's fault (docs/traffic.md)
STEP_TIMING = "step_timing.parquet"


def check_traffic(sc: Scenario, road: RoadGeometry) -> None:
    """What a traffic run needs of the scenario and its net (:func:`controller.run.spec.validate_spec`
    checked the road), before anything is written."""
    if enabled_perturbations(sc, road):
        raise InputError("hostile: the perturbations of the paper experiment are not available in the traffic one")
    loops(sc, road)  # each on its lane


@dataclass
class FleetAV:
    """One controlled vehicle of the fleet."""

    vid: str
    method: Method
    judge: ContactJudge
    t0_s: float  # SUMO time its control began (the step after its insertion)
    cmd_speed: float
    contacts: list[Contact] = field(default_factory=list)
    sumo_collisions: list[SumoCollision] = field(default_factory=list)
    end_reason: str = "run_end"  # "road_end": handed back to SUMO at the road end; "left": gone from the net
    end_s: float = math.nan
    at_insertion: bool = True  # taken over in the step SUMO inserted it (else after its approach)
    # its last command's steering: SUMO has none, and the method starts plans and lane keeping from
    # the steering held (as the single AV's vehicle layer reports it, controller/run/vehicle.py)
    steer_rad: float = 0.0


@dataclass
class FleetRecording:
    log: RunLog = field(default_factory=RunLog)
    avs: dict[str, FleetAV] = field(default_factory=dict)  # in insertion order
    active: list[str] = field(default_factory=list)
    approaching: list[str] = field(default_factory=list)  # inserted AVs SUMO drives along the ramp's approach
    # time, AVs acting, of which waiting (standing in the ramp lane), controller ns, SUMO ns
    timing_rows: list[tuple[float, int, int, int, int]] = field(default_factory=list)

    def take_over(self, sim: Sim, sc: Scenario, spec: RunSpec, departed: list[str]) -> None:
        """Adopt the AVs just inserted and those that have reached the ramp lane beside the main
        lane (an AV is controlled there, in lane coordinates, never along an approach)."""
        self.approaching += [vid for vid in departed if vid.startswith(AV_PREFIX)]
        if not self.approaching:
            return
        present = sim.present()
        for vid in list(self.approaching):
            if vid not in present:  # gone before it reached the ramp lane
                self.approaching.remove(vid)
                continue
            piece = sim.road.piece(sim.lane_id(vid))
            if piece is not None and piece.beside and not piece.internal:
                self.approaching.remove(vid)
                self.adopt(sim, sc, spec, vid, at_insertion=vid in departed)

    def adopt(self, sim: Sim, sc: Scenario, spec: RunSpec, vid: str, *, at_insertion: bool = True) -> None:
        method = make_method(spec.method, sc, sim.road)
        sim.take_control(vid, sumo_drives=method.sumo_drives)
        sim.subscribe_around(vid)
        state = sim.read_controlled(vid)
        if state is None:  # inserted and gone within one step: nothing to control
            return
        method.start(state.state)
        judge = ContactJudge(
            length_m=sc.vehicle.length_m, width_m=sc.vehicle.width_m, cut_in_window_s=sc.safety.cut_in_window_s
        )
        speed = math.nan if method.sumo_drives else state.state.speed_mps
        self.avs[vid] = FleetAV(vid, method, judge, sim.time_s, speed, at_insertion=at_insertion)
        self.active.append(vid)

    def finish(self, av: FleetAV, reason: str, time_s: float) -> None:
        av.end_reason, av.end_s = reason, time_s
        self.active.remove(av.vid)


def fleet_loop(sim: Sim, sc: Scenario, spec: RunSpec, rec: FleetRecording) -> None:
    """From t = 0 to the end of the measurement window: adopt new AVs, read, record, act, step."""
    t_end = sc.run.warmup_s + sc.run.measure_s
    road_end = sim.road.main_length_m - 0.5
    dt = sc.run.step_s
    while True:
        rec.take_over(sim, sc, spec, sim.departed())
        last = sim.time_s >= t_end - 1e-9
        moved, acting, waiting, ctrl_ns = [], 0, 0, 0
        for vid in list(rec.active):
            av = rec.avs[vid]
            snap = vehicle_snapshot(sim, vid, av.t0_s, sc)
            if snap is None:
                rec.finish(av, "left", sim.time_s)
                continue
            hits, new_contacts = av.judge.update(snap.t_rel_s, snap.av, snap.neighbours)
            if snap.t_rel_s == 0.0 and av.at_insertion:  # SUMO inserted it overlapping a vehicle: nobody drove
                new_contacts = [Contact(c.t_rel_s, c.other, AT_INSERTION) for c in new_contacts]
            av.contacts.extend(new_contacts)
            rec.log.append({"av_id": vid, **step_row(snap, av.method, av.cmd_speed, hits)})
            if snap.av.x_m + snap.av.speed_mps * dt >= road_end:  # the next step would leave the road
                sim.release(vid)
                rec.finish(av, "road_end", sim.time_s)
                continue
            if last:
                continue
            snap = dataclasses.replace(snap, av=dataclasses.replace(snap.av, steer_rad=av.steer_rad))
            c0 = time.perf_counter_ns()
            cmd = av.method.act(snap)
            ctrl_ns += time.perf_counter_ns() - c0
            acting += 1
            waiting += snap.av_lane == Lane.RAMP and snap.av.speed_mps < STOP_SPEED_MPS
            if cmd is not None:
                sim.move_vehicle(vid, cmd)
                av.cmd_speed, av.steer_rad = cmd.speed_mps, cmd.steer_rad
                moved.append(vid)
        if last:
            return
        s0 = time.perf_counter_ns()
        sim.step()
        for vid in moved:
            sim.report_vehicle_speed(vid)
        if rec.active:
            for collider, victim, kind in sim.collisions_involving(set(rec.active)):
                for vid in {collider, victim} & set(rec.active):
                    av = rec.avs[vid]
                    av.sumo_collisions.append(SumoCollision(round(sim.time_s - av.t0_s, 6), collider, victim, kind))
        rec.timing_rows.append((sim.time_s, acting, waiting, ctrl_ns, time.perf_counter_ns() - s0))


def execute_traffic_run(
    sc: Scenario, road: RoadGeometry, spec: RunSpec, run_dir: Path, *, gui: bool = False, delay_ms: float = 0.0
) -> dict[str, Any]:
    """Run one traffic simulation on ``road`` (checked by :func:`controller.run.spec.validate_spec`)
    into ``run_dir`` (which must exist) and return its summary."""
    run_dir = Path(run_dir)
    _, demand = rundir.write_inputs(sc, run_dir)
    method_cls = METHODS[spec.method]
    # a SUMO-driven method whose lane change takes time (SUMO's continuous lane change, a global option)
    lane_change_s = method_cls.lane_change_duration_s if issubclass(method_cls, SumoMethod) else None
    routes = write_traffic_routes(
        sc,
        road,
        demand,
        seed=spec.seed,
        sumo_drives=method_cls.sumo_drives,
        instant_lane_change=lane_change_s is not None,
    )
    additional = write_additional(sc, road, run_dir)
    rec = FleetRecording()
    wall0 = time.perf_counter()
    sim = make_sim(
        sc,
        road,
        spec,
        run_dir,
        routes,
        gui=gui,
        delay_ms=delay_ms,
        av_lane_change_s=lane_change_s,
        own_additional=(additional,),
        replace=device_options(sc),
    )
    with sim:
        fleet_loop(sim, sc, spec, rec)
    sim.check_outputs()
    return write_traffic_results(sc, road, spec, run_dir, rec, wall_s=time.perf_counter() - wall0)


def _per_av(sc: Scenario, road: RoadGeometry, spec: RunSpec, rec: FleetRecording, steps: pd.DataFrame) -> pd.DataFrame:
    """``avs.parquet``: one row per AV, the per-vehicle fields of the run summary and its times."""
    w0, w1 = sc.run.warmup_s, sc.run.warmup_s + sc.run.measure_s
    rows = []
    by_av = dict(tuple(steps.groupby("av_id", sort=False))) if len(steps) else {}
    for vid, av in rec.avs.items():
        own = by_av.get(vid)
        if own is None:
            continue
        fields = av_measures(
            sc,
            road,
            spec,
            own,
            vid=vid,
            decision_time_s=av.method.decision_time_s,
            event_kinds=[e.kind for e in av.method.events],
            contacts=av.contacts,
            sumo_collisions=av.sumo_collisions,
        )
        last = own.iloc[-1]
        rows.append(
            {
                "av_id": vid,
                "method": spec.method,
                "control_start_s": av.t0_s,
                "control_end_s": av.end_s if math.isfinite(av.end_s) else float(last["time_s"]),
                "in_window": bool(w0 - 1e-9 <= av.t0_s < w1),
                "end_reason": av.end_reason,
                "steps": len(own),
                "end_x_m": float(last["av_x_m"]),
                "on_ramp_at_end": bool(av.end_reason == "run_end" and last["av_lane"] == Lane.RAMP),
                **{k: ",".join(v) if isinstance(v, list) else v for k, v in fields.items()},
            }
        )
    return pd.DataFrame.from_records(rows, columns=None if rows else ["av_id", "method"])


def write_traffic_results(
    sc: Scenario, road: RoadGeometry, spec: RunSpec, run_dir: Path, rec: FleetRecording, *, wall_s: float
) -> dict[str, Any]:
    steps = rec.log.frame()
    rundir.write_table(run_dir, rundir.STEPS, steps)
    events = pd.DataFrame(
        [{"av_id": vid, **e.__dict__} for vid, av in rec.avs.items() for e in av.method.events],
        columns=["av_id", "t_rel_s", "kind", "detail"],
    )
    rundir.write_table(run_dir, rundir.EVENTS, events)
    contacts = pd.DataFrame(
        [{"av_id": v, **c.__dict__, "av_at_fault": c.av_at_fault} for v, av in rec.avs.items() for c in av.contacts],
        columns=["av_id", "t_rel_s", "other", "kind", "av_at_fault"],
    )
    rundir.write_table(run_dir, rundir.CONTACTS, contacts)
    avs = _per_av(sc, road, spec, rec, steps)
    rundir.write_table(run_dir, AVS, avs)
    timing_table = pd.DataFrame(
        rec.timing_rows, columns=["time_s", "avs_acting", "avs_waiting", "controller_ns", "sumo_ns"]
    )
    rundir.write_table(run_dir, STEP_TIMING, timing_table)
    acting = timing_table[timing_table["avs_acting"] > 0]["controller_ns"].to_numpy()
    timing = Timing(
        wall_s=wall_s,
        sumo_s=float(timing_table["sumo_ns"].sum()) * 1e-9,
        controller_s=float(timing_table["controller_ns"].sum()) * 1e-9,
        controller_median_us=float(np.median(acting)) * 1e-3 if acting.size else 0.0,
        controller_p95_us=float(np.percentile(acting, 95)) * 1e-3 if acting.size else 0.0,
        steps=len(timing_table),
    )
    summary: RunSummary = aggregate_avs(
        sc, road, spec, avs, timing=timing, measures=traffic_measures(sc, SimOutputs.in_dir(run_dir), run_dir)
    )
    data = summary.to_dict(perturbation_summary_fields())
    write_json_atomic(run_dir / rundir.SUMMARY, data)
    return data
