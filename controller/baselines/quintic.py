"""The proposed planner's quintic lane change as a baseline :class:`Trajectory` (eqs 5-7).

Two ways to get it, which agree when the spec came from the planner:

- :func:`trajectory_from_plan` samples the candidate the arrow-cluster planner
  chose (``plan.trajectory``), with the planner's wall time as solve time;
- :func:`quintic_trajectory` solves eq. 7 for the spec's end point and duration
  with the planner's own quintic core (:func:`controller.planning.quintic.solve`, start
  conditions :func:`controller.domain.bicycle.yx_start` / ``xt_start``): S_y-x, y of
  x - x_s on [0, x_e], and S_x-t, x - x_s of t on [0, T].

Both are sampled by the planner's ``QuinticTrajectory.sample`` (heading
atan(y'), speed x' sqrt(1 + y'^2)).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from controller.baselines.common import LaneChangeSpec, Stopwatch, Trajectory, TrajectoryError, sample_times
from controller.domain.bicycle import xt_start, yx_start
from controller.planning import quintic as quintic_core
from controller.planning.arrow_cluster import ArrowClusterPlanner, Plan, PlanRequest, QuinticTrajectory

if TYPE_CHECKING:
    from controller.config import Scenario
    from controller.domain.road import RoadGeometry
    from controller.domain.state import VehicleState


def sample_quintic(
    traj: QuinticTrajectory, *, solve_time_s: float, step_s: float = 0.05, status: str = ""
) -> Trajectory:
    """Sample a planner :class:`QuinticTrajectory` over [0, T] every ~``step_s``."""
    t = sample_times(float(traj.t_end_s), step_s=step_s)
    states = [traj.sample(float(ti)) for ti in t]
    return Trajectory(
        method="quintic",
        t_s=t,
        x_m=np.array([s.x_m for s in states]),
        y_m=np.array([s.y_m for s in states]),
        heading_rad=np.array([s.heading_rad for s in states]),
        speed_mps=np.array([s.speed_mps for s in states]),
        solve_time_s=solve_time_s,
        status=status,
    )


def quintic_trajectory(spec: LaneChangeSpec, *, step_s: float = 0.05) -> Trajectory:
    """Eq. 7 for the spec's (x_e, T, y_end, v_end); solve time is this one boundary solve."""
    s, wheelbase = spec.start, spec.wheelbase_m
    x_e = spec.x_end_m - s.x_m
    with Stopwatch() as sw:
        y0, slope0, curv0 = yx_start(s, wheelbase_m=wheelbase)
        _, xd0, xdd0 = xt_start(s, wheelbase_m=wheelbase)
        a = quintic_core.solve(p0=y0, v0=slope0, a0=curv0, p1=spec.y_end_m, v1=0.0, a1=0.0, T=x_e)
        b = quintic_core.solve(p0=0.0, v0=xd0, a0=xdd0, p1=x_e, v1=spec.v_end_mps, a1=0.0, T=spec.duration_s)
        traj = QuinticTrajectory(
            x0_m=s.x_m, t0_s=0.0, a=a, b=b, x_end_m=x_e, t_end_s=spec.duration_s,
            v_end_mps=spec.v_end_mps, wheelbase_m=wheelbase,
        )  # fmt: skip
    return sample_quintic(traj, solve_time_s=sw.elapsed_s, step_s=step_s, status="eq. 7 boundary solve")


def trajectory_from_plan(plan: Plan, *, solve_time_s: float, step_s: float = 0.05) -> Trajectory:
    """The planner's chosen candidate, with the planner's solve time."""
    if not plan.ok or plan.trajectory is None:
        raise TrajectoryError(f"quintic: the planner found no feasible candidate ({plan.reasons})")
    n = plan.candidates.shape[0] * plan.candidates.shape[1]
    return sample_quintic(
        plan.trajectory, solve_time_s=solve_time_s, step_s=step_s, status=f"arrow cluster, {n} candidates"
    )


def av_start_state(scenario: Scenario, road: RoadGeometry) -> VehicleState:
    """The scenario's AV at the start of control: ramp-lane centre, heading 0."""
    from controller.domain.state import VehicleState

    return VehicleState(
        x_m=road.av_start_x_m(scenario.av.start_x_m),
        y_m=road.ramp_lane_y_m,
        heading_rad=0.0,
        speed_mps=scenario.av.start_speed_mps,
    )


def end_speed_mps(scenario: Scenario, speed_mps: float) -> float:
    """Eq. 7's end speed: v_comfort within ``planner.v_end_band_mps`` of the start speed, as
    the proposed method plans it (docs/paper-mapping.md, "End speed and the ramp end")."""
    p = scenario.planner
    return min(max(p.v_comfort_mps, speed_mps - p.v_end_band_mps), speed_mps + p.v_end_band_mps)


def plan_without_traffic(
    scenario: Scenario, road: RoadGeometry, start: VehicleState | None = None, *, x_limit_m: float | None = None
) -> tuple[Plan, float]:
    """Run the arrow-cluster planner once from ``start`` (default the AV's start) with no
    obstacles, toward the main-lane centre; (plan, wall time).

    ``x_limit_m``: where the manoeuvre must end (default the ramp end). The planner is
    built first (its constructor precomputes the sampling tables, a one-off per scenario),
    so the time is one ``plan`` call, as in the loop.
    """
    start = av_start_state(scenario, road) if start is None else start
    planner = ArrowClusterPlanner(scenario.planner, scenario.vehicle)
    with Stopwatch() as sw:
        plan = planner.plan(
            PlanRequest(
                start,
                y_target_m=road.main_lane_y_m,
                x_limit_m=road.ramp_length_m if x_limit_m is None else x_limit_m,
                obstacles=(),
                desired_speed_mps=scenario.av.desired_speed_mps,
                v_end_mps=end_speed_mps(scenario, start.speed_mps),
            )
        )
    return plan, sw.elapsed_s
