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


def test_the_gaps_are_rolled_out_every_period_or_when_a_vehicle_enters(paper, paper_road):
    every = _drive(paper_road, paper, 30.0)
    assert every.rollout_steps == list(range(16)) and every.gap_rollouts == 16
    periodic = _drive(paper_road, paper.with_values(PERIODS), 30.0)
    assert periodic.rollout_steps == [0, 5, 10, 15] and periodic.gap_rollouts == 4
    entering = _drive(paper_road, paper.with_values(PERIODS), 30.0, entering_at=7)
    assert entering.rollout_steps == [0, 5, 7, 12]  # a ninth vehicle enters at step 7


def test_between_rollouts_the_kept_gap_acts_as_its_rollouts_would(paper, paper_road):
    """At every step the kept gap's acceleration and "may start now" are what rolling out every gap
    would give for that gap (decision.gap_now, tested bit for bit in test_gap_rollouts.py); its speed
    (V_vir's reference) is its leader's now."""
    periodic = _drive(paper_road, paper.with_values(PERIODS), 30.0, steps=3)
    k = 3
    av = VehicleState(x_m=30.0 + 10.0 * k * DT, y_m=paper_road.ramp_lane_y_m, heading_rad=0.0, speed_mps=10.0)
    snap = Snapshot(k * DT, k * DT, av, Lane.RAMP, 4.5, 2.0, fv=None, rv=None, neighbours=_platoon(paper_road, k, 20))
    periodic.state = av
    kept = periodic._choose_gap(snap)
    assert periodic.rollout_steps == [0]  # kept, not rolled out
    full = next(o for o in periodic.gap_options(snap) if o.key == kept.key)
    assert (kept.accel_mps2, kept.ready_s == 0.0, kept.slot_speed_mps) == (
        full.accel_mps2,
        full.ready_s == 0.0,
        full.slot_speed_mps,
    )
