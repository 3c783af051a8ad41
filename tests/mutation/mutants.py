"""The targeted mutants of ``make mutation``: plausible one-line bugs, each with the tests that
must catch it.

A mutant replaces ``original`` (which must occur exactly once in ``path``) by ``mutated``.
``tests`` are pytest arguments run from the repository root; keep them the fastest tests
that should fail. ``issue`` marks the six bugs that passed the whole suite before issue 16.
When the code a mutant quotes changes, update the snippet (the runner refuses a stale one).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Mutant:
    id: str
    path: str
    original: str
    mutated: str
    breaks: str  # what the bug does
    tests: tuple[str, ...]
    issue: bool = False


SUMMARY_UNIT = ("tests/unit/test_summary.py",)
CONFIG_UNIT = ("tests/unit/test_config.py",)
STORE_UNIT = ("tests/unit/test_sweep_store.py",)
DECISION_UNIT = ("tests/unit/test_decision.py",)
PLANNER_UNIT = ("tests/unit/test_planner.py",)
SAFETY_UNIT = ("tests/unit/test_safety.py",)
LOOP = ("tests/sumo/test_loop.py",)
RUNDIR_UNIT = ("tests/unit/test_rundir.py",)
REPORT_ROWS = ("tests/slow/test_analysis.py::test_every_per_method_row_equals_recomputation",)
FIGURES_DATA = ("tests/slow/test_analysis.py::test_figures_show_the_runs",)
STRESS_PERTURBATIONS = ("tests/slow/test_stress.py::test_slice_each_perturbation_happened",)
VEHICLE_UNIT = ("tests/unit/test_vehicle.py",)
TRACKING_RUNS = ("tests/sumo/test_tracking_runs.py",)

MUTANTS = (
    # -- the six bugs no test caught before issue 16 ------------------------------------------
    Mutant(
        "summary-mean-speed-of-the-rv",
        "controller/run/summary.py",
        "mean_speed_mps=float(speed.mean()),",
        'mean_speed_mps=float(steps["rv_speed_mps"].mean()),',
        "summary.json's mean speed from another vehicle's speed column",
        SUMMARY_UNIT,
        issue=True,
    ),
    Mutant(
        "config-no-upper-bound",
        "controller/config.py",
        "if hi is not None and value > hi:",
        "if False and hi is not None and value > hi:",
        "upper bounds of the scenario's ranges no longer checked",
        CONFIG_UNIT,
        issue=True,
    ),
    Mutant(
        "store-table-written-in-place",
        "controller/sweep/store.py",
        "pq.write_table(table, tmp)\n        os.replace(tmp, self.table_path)",
        "pq.write_table(table, self.table_path)",
        "runs.parquet written in place instead of a temporary file and a rename",
        STORE_UNIT,
        issue=True,
    ),
    Mutant(
        "c-vir-from-the-av",
        "controller/planning/decision.py",
        "self._c_vir += (1.0 - 0.5 * (v_vir0 + v_vir_mps) / self._v_des) * dt",
        "self._c_vir += (1.0 - 0.5 * (v_av0 + v_av_mps) / self._v_des) * dt",
        "C_vir (eq. 4) integrates the AV's own speed, not V_vir",
        DECISION_UNIT,
        issue=True,
    ),
    Mutant(
        "no-unsatisfaction-reset-at-the-merge",
        "controller/methods/proposed.py",
        "                    self.phase = Phase.MAIN\n                    self.unsat.reset()\n",
        "                    self.phase = Phase.MAIN\n",
        "C_AV and C_vir not reset when the merge completes",
        LOOP,
        issue=True,
    ),
    Mutant(
        "report-duration-over-the-start-column",
        "analysis/run_metrics.py",
        '"lane-change duration, mean", "s", "lane_change_duration_s", _mean)',
        '"lane-change duration, mean", "s", "lane_change_start_s", _mean)',
        'report row "lane-change duration, mean" computed over the wrong column',
        REPORT_ROWS,
        issue=True,
    ),
    # -- the weak spots of the loop tests -------------------------------------------------------
    Mutant(
        "movetoxy-angle-sign",
        "controller/sumo/sim.py",
        "return 90.0 - math.degrees(heading_rad)",
        "return 90.0 + math.degrees(heading_rad)",
        "moveToXY gets the mirrored heading",
        LOOP,
    ),
    Mutant(
        "fv-on-the-wrong-side",
        "controller/run/placement.py",
        "x_fv, x_rv = x_av + spec.distance_m, x_av - sc.av.rv_gap_m",
        "x_fv, x_rv = x_av - spec.distance_m, x_av - sc.av.rv_gap_m",
        "the FV placed behind the AV for a positive distance",
        LOOP,
    ),
    Mutant(
        "av-starts-standing",
        "controller/run/placement.py",
        "heading_rad=0.0, speed_mps=sc.av.start_speed_mps)",
        "heading_rad=0.0, speed_mps=0.0)",
        "the AV inserted at 0 m/s",
        LOOP,
    ),
    # -- decision (eqs 2-4) -----------------------------------------------------------------------
    Mutant(
        "c-av-sign",
        "controller/planning/decision.py",
        "self._c_av += (1.0 - 0.5 * (v_av0 + v_av_mps) / self._v_des) * dt",
        "self._c_av += (0.5 * (v_av0 + v_av_mps) / self._v_des - 1.0) * dt",
        "C_AV grows when the AV is faster than desired",
        DECISION_UNIT,
    ),
    Mutant(
        "mandatory-reversed",
        "controller/planning/decision.py",
        "cfg.mandatory_distance_m - distance_m)",
        "distance_m - cfg.mandatory_distance_m)",
        "the mandatory change fires far from the ramp end, not near it",
        DECISION_UNIT,
    ),
    Mutant(
        "gain-reversed",
        "controller/planning/decision.py",
        "c_av - c_vir - cfg.gain_threshold_s",
        "c_vir - c_av - cfg.gain_threshold_s",
        "the gain condition compares C_vir - C_AV",
        DECISION_UNIT,
    ),
    Mutant(
        "twin-unlimited",
        "controller/planning/decision.py",
        "a = min(max(a, self._limits[0]), self._limits[1])",
        "a = a + 0.0",
        "the virtual twin's speed changes beyond the vehicle limits",
        DECISION_UNIT,
    ),
    Mutant(
        "gap-without-hysteresis",
        "controller/planning/decision.py",
        "if kept is not None and kept.cost_s <= best.cost_s + rules.hysteresis_s:",
        "if kept is not None and kept.cost_s <= best.cost_s:",
        "the gap choice without hysteresis",
        DECISION_UNIT,
    ),
    Mutant(
        "gap-ignores-followers",
        "controller/planning/decision.py",
        "ramp_leader=ramp_leader, leader=lead, follower=foll)",
        "ramp_leader=ramp_leader, leader=lead, follower=None)",
        "the gaps are rolled out without their followers",
        DECISION_UNIT,
    ),
    Mutant(
        "decision-without-c-vir",
        "controller/methods/proposed.py",
        "t, self.state.speed_mps, self.twin.speed_mps, distance_to_ramp_end_m=self._ramp_room_m()",
        "t, self.state.speed_mps, self.sc.av.desired_speed_mps, distance_to_ramp_end_m=self._ramp_room_m()",
        "the method never feeds V_vir into eq. 4",
        DECISION_UNIT,
    ),
    # -- planner (eqs 5-11) -----------------------------------------------------------------------
    Mutant(
        "risk-clip-inverted",
        "controller/planning/plan.py",
        "return 1.0 / -np.expm1(-np.maximum(d, RISK_MIN_DISTANCE))",
        "return 1.0 / -np.expm1(-np.minimum(d, RISK_MIN_DISTANCE))",
        "every risk distance clipped to the minimum: U_risk constant",
        PLANNER_UNIT,
    ),
    Mutant(
        "gap-time-of-the-wrong-vehicle",
        "controller/planning/plan.py",
        "v_behind = np.where(ahead, v_obs_mps, v_av_mps)",
        "v_behind = np.where(ahead, v_av_mps, v_obs_mps)",
        "the time gap taken at the speed of the vehicle in front",
        PLANNER_UNIT,
    ),
    Mutant(
        "planner-gap-without-safety-gap",
        "controller/planning/arrow_cluster.py",
        "front = veh.length_m + cfg.safety_gap_m",
        "front = veh.length_m",
        "the vectorised gap rule forgets safety_gap_m ahead of the AV",
        PLANNER_UNIT,
    ),
    Mutant(
        "planner-curvature-power",
        "controller/planning/arrow_cluster.py",
        "np.divide(ypp, t, out=kap)",
        "np.divide(ypp, q, out=kap)",
        "curvature y''/(1+y'^2) instead of y''/(1+y'^2)^1.5",
        PLANNER_UNIT,
    ),
    Mutant(
        "planner-picks-the-dearest",
        "controller/planning/arrow_cluster.py",
        "chosen = int(np.argmin(np.where(feasible, u_total, np.inf)))",
        "chosen = int(np.argmax(np.where(feasible, u_total, -np.inf)))",
        "the most expensive feasible candidate chosen",
        PLANNER_UNIT,
    ),
    Mutant(
        "xt-loss-velocity-term",
        "controller/planning/arrow_cluster.py",
        "c = np.array([1.0, v0, v1, a0, v_des])",
        "c = np.array([1.0, v0, v1, a0, 0.0])",
        "U_xt without its V_des terms",
        PLANNER_UNIT,
    ),
    Mutant(
        "x-limit-boundary",
        "controller/planning/plan.py",
        "late = x_end_m > room",
        "late = x_end_m >= room",
        "a manoeuvre ending exactly at the limit refused",
        PLANNER_UNIT,
    ),
    Mutant(
        "sample-after-t-stands-still",
        "controller/planning/plan.py",
        "x_m=self.x0_m + self.x_end_m + self.v_end_mps * (t - self.t_end_s),",
        "x_m=self.x0_m + self.x_end_m,",
        "after T the sampled trajectory stops moving",
        PLANNER_UNIT,
    ),
    Mutant(
        "quintic-end-slope",
        "controller/planning/quintic.py",
        "rhs = np.stack([p1 - p0 - vs - 0.5 * as_, v1 * T - vs - as_, a1 * T * T - as_], axis=-1)",
        "rhs = np.stack([p1 - p0 - vs - 0.5 * as_, v1 * T - vs, a1 * T * T - as_], axis=-1)",
        "the quintic's end slope misses the start curvature term",
        ("tests/unit/test_quintic.py", *PLANNER_UNIT),
    ),
    # -- safety: bodies, TTC, who caused a contact ----------------------------------------------
    Mutant(
        "body-ahead-of-the-bumper",
        "controller/domain/footprint.py",
        "rear = front - length_m * fwd",
        "rear = front + length_m * fwd",
        "the body rectangle drawn ahead of the front bumper",
        SAFETY_UNIT,
    ),
    Mutant(
        "footprint-ignores-rotation",
        "controller/domain/footprint.py",
        "return cx, cy, 0.5 * (length_m * c + width_m * s), 0.5 * (length_m * s + width_m * c)",
        "return cx, cy, 0.5 * length_m, 0.5 * width_m",
        "the bounding box of a turned body not widened",
        SAFETY_UNIT,
    ),
    Mutant(
        "ttc-lateral-motion-forever",
        "controller/domain/footprint.py",
        "    if not ahead:\n        return 0.0\n",
        "    if not ahead:\n        return math.inf\n",
        "sideways motion toward no further lane never stops",
        SAFETY_UNIT,
    ),
    Mutant(
        "cut-in-window-reversed",
        "controller/run/contacts.py",
        'return "av_cut_in" if t_rel_s - pair.av_toward_s <= self.window_s + 1e-9 else "rear_ended_by_other"',
        'return "rear_ended_by_other" if t_rel_s - pair.av_toward_s <= self.window_s + 1e-9 else "av_cut_in"',
        "a cut-in blamed on the follower",
        SAFETY_UNIT,
    ),
    Mutant(
        "rear-end-direction",
        "controller/run/contacts.py",
        "if other_cx_m > body_centre(av, length_m=self.length_m)[0]:",
        "if other_cx_m < body_centre(av, length_m=self.length_m)[0]:",
        "the rear vehicle's fault attributed the wrong way round",
        SAFETY_UNIT,
    ),
    Mutant(
        "av-caused-misses-sumo",
        "controller/run/summary.py",
        "av_caused = {c.other for c in contacts if c.av_at_fault} | "
        "{c.victim for c in sumo_collisions if c.collider == vid}",
        "av_caused = {c.other for c in contacts if c.av_at_fault}",
        "a collision SUMO blames on the AV not counted as caused by it",
        SUMMARY_UNIT,
    ),
    # -- the loop and the run summary -----------------------------------------------------------------
    Mutant(
        "speed-not-reported",
        "controller/run/loop.py",
        "        if cmd is not None:\n            sim.report_av_speed()\n",
        "",
        "SUMO's displacement-derived speed recorded instead of the commanded one",
        LOOP,
    ),
    Mutant(
        "road-end-early",
        "controller/run/loop.py",
        ">= method.road.main_length_m - 0.5:",
        ">= method.road.main_length_m - 5.0:",
        "the run stops 5 m before the road end",
        LOOP,
    ),
    Mutant(
        "lane-change-end-loose",
        "controller/run/summary.py",
        "lc_end = _first_time(after & (np.abs(y - road.main_lane_y_m) <= done), t)",
        "lc_end = _first_time(after & (np.abs(y - road.main_lane_y_m) <= 10 * done), t)",
        "the lane change ends 1 m off the main-lane centre",
        SUMMARY_UNIT,
    ),
    Mutant(
        "speed-std-sample",
        "controller/run/summary.py",
        "std_speed_mps=float(speed.std(ddof=0)),",
        "std_speed_mps=float(speed.std()),",
        "the std of the AV's speed with ddof=1",
        SUMMARY_UNIT,
    ),
    Mutant(
        "merge-x-at-the-start",
        "controller/run/summary.py",
        "merge_x_m=float(x[np.flatnonzero(t == lc_end)[0]])",
        "merge_x_m=float(x[np.flatnonzero(t == lc_start)[0]])",
        "the merge position taken where the lane change started",
        SUMMARY_UNIT,
    ),
    Mutant(
        "fv-brake-late",
        "controller/run/perturbations/fv_brake.py",
        "return abs(snap.av.y_m - road.ramp_lane_y_m) > sc.planner.lateral_done_m",
        "return abs(snap.av.y_m - road.ramp_lane_y_m) > 3 * sc.planner.lateral_done_m",
        "the hostile FV brakes later than the lane-change start it is meant for",
        STRESS_PERTURBATIONS,
    ),
    # -- the sweep store and the run directory --------------------------------------------------------
    Mutant(
        "store-failed-is-ok",
        "controller/sweep/store.py",
        '"status": "ok" if rec.ok else "failed",',
        '"status": "ok",',
        "failed runs listed as ok in runs.parquet",
        STORE_UNIT,
    ),
    Mutant(
        "store-reversed-order",
        "controller/sweep/store.py",
        "for point in grid.points:",
        "for point in reversed(grid.points):",
        "runs.parquet not in grid order",
        STORE_UNIT,
    ),
    Mutant(
        "status-after-publish",
        "controller/run/rundir.py",
        "_write_status(tmp, dest, status)\n        publish(tmp, dest)",
        "publish(tmp, dest)\n        _write_status(dest, dest, status)",
        "a run directory becomes visible before its status.json",
        RUNDIR_UNIT,
    ),
    # -- analysis ---------------------------------------------------------------------------------------
    Mutant(
        "report-std-population",
        "analysis/run_metrics.py",
        "return float(v.std(ddof=1)) if v.size > 1 else math.nan",
        "return float(v.std(ddof=0)) if v.size > 1 else math.nan",
        "the report's stds with ddof=0",
        REPORT_ROWS,
    ),
    Mutant(
        "followers-ahead",
        "analysis/traffic.py",
        'behind = first[first["x_m"] < first["av_x_m"]]',
        'behind = first[first["x_m"] > first["av_x_m"]]',
        "the vehicles ahead of the AV counted as its followers",
        REPORT_ROWS,
    ),
    Mutant(
        "comfort-keeps-the-road-end",
        "analysis/metrics.py",
        'steps = steps[steps["av_x_m"] < road_end_x_m - ROAD_END_MARGIN_M]',
        "steps = steps",
        "SUMO's emergency stop at the road end counted as the method's jerk",
        ("tests/unit/test_analysis_units.py", *REPORT_ROWS),
    ),
    Mutant(
        "ttc-profile-uncapped",
        "analysis/metrics.py",
        'ttc=np.minimum(s["ttc_fv_s"], cap_s))',
        'ttc=s["ttc_fv_s"])',
        "Figs 7-8 average inf instead of the cap",
        FIGURES_DATA,
    ),
    # -- the tracking layer (issue 17) ----------------------------------------------------------
    Mutant(
        "method-integrates-its-own-state",
        "controller/methods/proposed.py",
        "self.state = snap.av  # the measured state: every plan and step starts from it",
        "pass",
        "the proposed method plans from its own integration, not from the state SUMO reports",
        TRACKING_RUNS,
    ),
    Mutant(
        "tracker-without-steering-rate-limit",
        "controller/domain/tracking.py",
        "steer = _clamp(steer, measured.steer_rad - rate, measured.steer_rad + rate)",
        "steer = steer",
        "the tracker steers as fast as it likes",
        VEHICLE_UNIT,
    ),
    Mutant(
        "push-to-the-right",
        "controller/run/vehicle.py",
        "y_m=state.y_m + d.lateral_push_m * math.cos(h),",
        "y_m=state.y_m - d.lateral_push_m * math.cos(h),",
        "a lateral push moves the AV the other way than configured",
        VEHICLE_UNIT,
    ),
    Mutant(
        "dropout-applies-the-command",
        "controller/run/vehicle.py",
        "if disturbance.dropout:",
        "if False:",
        "a dropped actuation step is executed anyway",
        VEHICLE_UNIT,
    ),
    Mutant(
        "summary-lateral-error-from-heading",
        "controller/run/summary.py",
        'max_lateral_error_m=_max_abs(steps["track_lat_err_m"]),',
        'max_lateral_error_m=_max_abs(steps["track_heading_err_rad"]),',
        "the summary's lateral tracking error from the heading error column",
        SUMMARY_UNIT,
    ),
)
