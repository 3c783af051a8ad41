"""The merge's geometry as the net gives it (sumolib): which lane is the ramp, where lanes start
and end in the road frame, the two routes, and where a position x lies on the main or ramp lane.

The one place the traffic experiment reads road geometry from (the demand's routes, the
detectors' lanes and positions, the check that the scenario's ``[road]`` numbers match the net).
Lanes are told apart by the y of their centre line, nearest to ``road.main_lane_y_m`` or
``road.ramp_lane_y_m``, as :meth:`controller.sumo.sim.Sim.start` does.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sumolib

from controller.config import Scenario
from controller.domain.state import Lane
from controller.errors import InputError

TOL_M = 0.01  # the scenario's road numbers must match the net's to this


@dataclass(frozen=True)
class NetLane:
    lane_id: str
    edge_id: str
    index: int  # on its edge
    kind: Lane
    x0_m: float  # the road frame's x where the lane starts ...
    x1_m: float  # ... and ends (lanes run along +x)


@dataclass(frozen=True)
class MergeLayout:
    lanes: tuple[NetLane, ...]  # main lanes first, each kind in x order

    def of(self, kind: Lane) -> tuple[NetLane, ...]:
        return tuple(n for n in self.lanes if n.kind == kind)

    @property
    def ramp_start_x_m(self) -> float:
        return self.of(Lane.RAMP)[0].x0_m

    @property
    def ramp_end_x_m(self) -> float:
        return self.of(Lane.RAMP)[-1].x1_m

    @property
    def main_start_x_m(self) -> float:
        return self.of(Lane.MAIN)[0].x0_m

    @property
    def main_end_x_m(self) -> float:
        return self.of(Lane.MAIN)[-1].x1_m

    def route(self, kind: Lane) -> tuple[str, ...]:
        """Edges from the start of the ``kind`` lane to the end of the road."""
        x0 = self.of(kind)[0].x0_m
        return tuple(n.edge_id for n in self.of(Lane.MAIN) if n.x1_m > x0 + TOL_M)

    def depart_lane(self, kind: Lane) -> int:
        """The lane index on the route's first edge where vehicles of that origin enter."""
        return self.of(kind)[0].index

    def locate(self, kind: Lane, x_m: float, *, key: str) -> tuple[str, float]:
        """(lane id, position on it) of x on the ``kind`` lane; InputError naming ``key`` when off it."""
        for n in self.of(kind):
            if n.x0_m <= x_m < n.x1_m:
                return n.lane_id, x_m - n.x0_m
        lanes = self.of(kind)
        raise InputError(
            f"{key}: x={x_m:g} m is off the {kind.name.lower()} lane [{lanes[0].x0_m:g}, {lanes[-1].x1_m:g}) m"
        )


@cache
def _read(path: str, mtime_ns: int, main_y_m: float, ramp_y_m: float) -> MergeLayout:
    net = sumolib.net.readNet(path)
    lanes = []
    for edge in net.getEdges():
        for lane in edge.getLanes():
            shape = lane.getShape()
            xs, ys = [p[0] for p in shape], [p[1] for p in shape]
            y = sum(ys) / len(ys)
            kind = Lane.MAIN if abs(y - main_y_m) <= abs(y - ramp_y_m) else Lane.RAMP
            lanes.append(NetLane(lane.getID(), edge.getID(), lane.getIndex(), kind, min(xs), max(xs)))
    lanes.sort(key=lambda n: (n.kind != Lane.MAIN, n.x0_m))
    return MergeLayout(tuple(lanes))


def merge_layout(sc: Scenario) -> MergeLayout:
    """The layout of ``sc``'s net (read once per file version)."""
    path = sc.net_path
    layout = _read(str(path), path.stat().st_mtime_ns, sc.road.main_lane_y_m, sc.road.ramp_lane_y_m)
    if not layout.of(Lane.MAIN) or not layout.of(Lane.RAMP):
        raise InputError(f"road.net_file: {path} needs a main lane and a ramp lane (y {sc.road.ramp_lane_y_m:g} m)")
    return layout


def check_road(sc: Scenario, layout: MergeLayout) -> None:
    """The scenario's ``[road]`` numbers, which the methods use, must be the net's."""
    for key, scenario_x, net_x, what in (
        ("road.ramp_length_m", sc.road.ramp_length_m, layout.ramp_end_x_m, "the ramp lane's end"),
        ("road.main_length_m", sc.road.main_length_m, layout.main_end_x_m, "the main lane's end"),
    ):
        if abs(scenario_x - net_x) > TOL_M:
            raise InputError(f"{key}: {scenario_x:g} m, but {what} in {sc.net_path.name} is at x={net_x:g} m")
    if abs(layout.ramp_start_x_m) > TOL_M:
        raise InputError(
            f"road.net_file: the ramp lane starts at x={layout.ramp_start_x_m:g} m; the road frame needs it at x=0"
        )
