"""The opt-in re-judging periods of the proposed method (controller/methods/proposed.py):
``planner.search_period_s`` (a moving decided AV whose search failed searches again at most this
often, every step near the ramp end) and ``decision.gap_period_s`` (every gap rolled out at most
this often while the chosen gap's cars stay and nobody enters the range; in between the chosen
gap's first step, exactly)."""

from controller.config import Scenario
from controller.domain.state import Lane, Neighbour, Snapshot, VehicleState
from controller.methods.proposed import ProposedMethod

DT = 0.1
PERIODS = {"decision.gap_period_s": 0.5, "planner.search_period_s": 0.5}


class Counting(ProposedMethod):
    """The proposed method, recording the steps at which it seeks a plan and rolls out every gap."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.search_steps: list[int] = []
        self.rollout_steps: list[int] = []

    def _try_plan(self, snap, y_target_m):
        self.search_steps.append(round(snap.t_rel_s / DT))
        return super()._try_plan(snap, y_target_m)

    def gap_options(self, snap):
        self.rollout_steps.append(round(snap.t_rel_s / DT))
        return super().gap_options(snap)


def _platoon(road, k: int, count: int) -> tuple[Neighbour, ...]:
    """Main-lane vehicles 11 m apart at 20 m/s beside the AV: no gap to merge into."""
    return tuple(
        Neighbour(f"m{i}", Lane.MAIN, VehicleState(-60.0 + 11.0 * i + 20.0 * k * DT, road.main_lane_y_m, 0.0, 20.0))
        for i in range(count)
    )


def _drive(road, sc: Scenario, x0_m: float, entering_at: int | None = None, steps: int = 16) -> Counting:
    """An AV moving at 10 m/s along the ramp lane from ``x0_m`` beside the platoon (its measured
    state keeps that speed): it decides within a few steps, and no plan is safe."""
    method = Counting(sc, road)
    speed = 10.0
    av = VehicleState(x_m=x0_m, y_m=road.ramp_lane_y_m, heading_rad=0.0, speed_mps=speed)
    method.start(av)
    for k in range(steps):
        others = _platoon(road, k, 21 if entering_at is not None and k >= entering_at else 20)
        method.act(Snapshot(k * DT, k * DT, av, Lane.RAMP, 4.5, 2.0, fv=None, rv=None, neighbours=others))
        assert method.phase.value == "ramp"
        av = VehicleState(x_m=x0_m + speed * (k + 1) * DT, y_m=av.y_m, heading_rad=0.0, speed_mps=speed)
    return method


def test_a_moving_av_retries_its_failed_search_every_period(paper, paper_road):
    every = _drive(paper_road, paper, 30.0)
    assert every.decision_time_s is not None
    first = every.search_steps[0]
    assert every.search_steps == list(range(first, first + 7))  # the default: every step its gap is open
    assert every.plan_searches == len(every.search_steps)
    periodic = _drive(paper_road, paper.with_values(PERIODS), 30.0)
    # the same first search, then every 0.5 s while the gap is open
    assert periodic.search_steps == [k for k in every.search_steps if (k - first) % 5 == 0] == [first, first + 5]


def test_near_the_ramp_end_it_searches_every_step(paper, paper_road):
    """From x = 120 m at 10 m/s the ramp room (_ramp_room_m) falls within the mandatory distance:
    the AV must act now."""
    method = _drive(paper_road, paper.with_values(PERIODS), 120.0)
    braking_m = 10.0**2 / (2 * paper.idm.ramp_end_decel_mps2)
    room = [paper_road.ramp_length_m - (120.0 + 1.0 * k) - braking_m for k in range(16)]
    near = [k for k, r in enumerate(room) if r <= paper.decision.mandatory_distance_m]
    assert near and set(near) <= set(method.search_steps)


def _cruise(road, sc: Scenario, entering_at: int | None = None, steps: int = 16) -> Counting:
    """An AV at 15 m/s along the ramp lane that does not decide (a threshold it does not reach, so
    no search) beside main-lane vehicles 40 m apart at 24 m/s: gaps it can merge into, rolled out
    at every step by default."""
    sc = sc.with_values({"decision.threshold_s": 100.0})
    method = Counting(sc, road)
    speed = 15.0
    for k in range(steps):
        av = VehicleState(x_m=30.0 + speed * k * DT, y_m=road.ramp_lane_y_m, heading_rad=0.0, speed_mps=speed)
        if k == 0:
            method.start(av)
        count = 5 if entering_at is not None and k >= entering_at else 4
        others = tuple(
            Neighbour(f"m{i}", Lane.MAIN, VehicleState(-40.0 + 40.0 * i + 24.0 * k * DT, road.main_lane_y_m, 0.0, 24.0))
            for i in range(count)
        )
        method.act(Snapshot(k * DT, k * DT, av, Lane.RAMP, 4.5, 2.0, fv=None, rv=None, neighbours=others))
        assert method.phase.value == "ramp" and method.decision_time_s is None and method.gap.feasible
    return method


def test_the_gaps_are_rolled_out_every_period_or_when_a_vehicle_enters(paper, paper_road):
    every = _cruise(paper_road, paper)
    assert every.rollout_steps == list(range(16)) and every.gap_rollouts == 16
    periodic = _cruise(paper_road, paper.with_values(PERIODS))
    assert periodic.rollout_steps == [0, 5, 10, 15] and periodic.gap_rollouts == 4
    entering = _cruise(paper_road, paper.with_values(PERIODS), entering_at=7)
    assert entering.rollout_steps == [0, 5, 7, 12]  # a fifth vehicle enters at step 7


def test_a_gap_that_closes_is_judged_again_at_once(paper, paper_road):
    """The platoon beside the AV leaves no feasible gap: the fallback is re-judged every step."""
    assert _drive(paper_road, paper.with_values(PERIODS), 30.0, steps=9).rollout_steps == list(range(9))


def test_between_rollouts_the_kept_gap_is_its_own_rollout(paper, paper_road):
    """A kept gap is what rolling out every gap gives for that gap (decision.evaluate_gap, tested bit
    for bit in test_gap_rollouts.py): acceleration, "may start now", feasibility and its speed."""
    periodic = _cruise(paper_road, paper.with_values(PERIODS), steps=3)
    k, speed = 3, 15.0
    av = VehicleState(x_m=30.0 + speed * k * DT, y_m=paper_road.ramp_lane_y_m, heading_rad=0.0, speed_mps=speed)
    others = tuple(
        Neighbour(
            f"m{i}", Lane.MAIN, VehicleState(-40.0 + 40.0 * i + 24.0 * k * DT, paper_road.main_lane_y_m, 0.0, 24.0)
        )
        for i in range(4)
    )
    periodic.state = av
    kept = periodic._choose_gap(Snapshot(k * DT, k * DT, av, Lane.RAMP, 4.5, 2.0, fv=None, rv=None, neighbours=others))
    assert periodic.rollout_steps == [0] and kept.feasible  # kept, not rolled out
    snap = Snapshot(k * DT, k * DT, av, Lane.RAMP, 4.5, 2.0, fv=None, rv=None, neighbours=others)
    assert kept == next(o for o in periodic.gap_options(snap) if o.key == kept.key)
