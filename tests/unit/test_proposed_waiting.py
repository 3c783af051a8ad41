"""A proposed AV standing in the ramp lane (its search for a plan failed) seeks a plan again only
after ``WAIT_RETRY_S``, or at once when a vehicle enters or leaves its sensing range; an AV that
moves seeks one every step (controller/methods/proposed.py)."""

from controller.config import Scenario
from controller.domain.state import Lane, Neighbour, Snapshot, VehicleState
from controller.methods import proposed
from controller.methods.proposed import ProposedMethod

DT = 0.1


class Counting(ProposedMethod):
    """The proposed method, recording the steps at which it seeks a plan."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.searches: list[int] = []

    def _try_plan(self, snap, y_target_m):
        self.searches.append(round(snap.t_rel_s / DT))
        return super()._try_plan(snap, y_target_m)


def _platoon(road, k: int, count: int) -> tuple[Neighbour, ...]:
    """Main-lane vehicles 11 m apart at 20 m/s beside the AV: no gap to merge into."""
    return tuple(
        Neighbour(f"m{i}", Lane.MAIN, VehicleState(60.0 + 11.0 * i + 20.0 * k * DT, road.main_lane_y_m, 0.0, 20.0))
        for i in range(count)
    )


def _drive(paper_road, speed_mps: float, entering_at: int | None) -> list[int]:
    method = Counting(Scenario(), paper_road)
    av = VehicleState(x_m=160.0, y_m=paper_road.ramp_lane_y_m, heading_rad=0.0, speed_mps=speed_mps)
    method.start(av)
    for k in range(13):
        others = _platoon(paper_road, k, 9 if entering_at is not None and k >= entering_at else 8)
        snap = Snapshot(k * DT, k * DT, av, Lane.RAMP, 4.5, 2.0, fv=None, rv=None, neighbours=others)
        method.act(snap)
        assert method.phase.value == "ramp" and method.decision_time_s is not None  # mandatory: near the ramp end
        # the measured state stays put (standing), or keeps the speed it was given
        av = VehicleState(x_m=160.0 + speed_mps * (k + 1) * DT, y_m=av.y_m, heading_rad=0.0, speed_mps=speed_mps)
    return method.searches


def test_a_standing_av_retries_after_the_wait_or_when_its_range_changes(paper_road):
    every = round(proposed.WAIT_RETRY_S / DT)
    assert _drive(paper_road, 0.0, None) == list(range(0, 13, every))
    assert _drive(paper_road, 0.0, entering_at=7) == [0, 5, 7, 12]  # a ninth vehicle enters at step 7
    assert _drive(paper_road, 1.0, None) == list(range(13))  # moving: every step
