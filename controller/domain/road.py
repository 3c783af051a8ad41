"""The road as the net file lays it out: a ramp lane beside a main lane, both straight along +x.

:func:`controller.sumo.road.read_road` builds a :class:`RoadGeometry` from the net; every
lane position, length and width the project uses comes from it, never from the scenario.
The road frame's x = 0 is where the ramp lane starts; the main lane starts there too or
upstream of it (negative x: the traffic experiment's road, ``sumo_net/traffic/``). The ramp
lane is the one that ends (a lane drop), on the right of the main lane (lower y). A lane may
run over several SUMO edges (the main lane of ``sumo_net/ramp.net.xml``: ``E0_1`` then
``E1_0``), each a :class:`LanePiece`.
"""

from __future__ import annotations

from dataclasses import dataclass

from controller.domain.state import Lane


@dataclass(frozen=True)
class LanePiece:
    """One SUMO lane of a road lane: where it lies along x and how SUMO names it."""

    lane_id: str  # SUMO's lane id, e.g. "E0_1"
    edge_id: str
    index: int  # the lane's index on its edge (SUMO's departLane)
    start_x_m: float
    end_x_m: float


@dataclass(frozen=True)
class LaneGeometry:
    centre_y_m: float
    width_m: float
    pieces: tuple[LanePiece, ...]  # in driving order, each starting where the one before ends

    @property
    def start_x_m(self) -> float:
        return self.pieces[0].start_x_m

    @property
    def end_x_m(self) -> float:
        return self.pieces[-1].end_x_m

    def piece_at(self, x_m: float) -> LanePiece | None:
        """The piece holding a front bumper at ``x_m`` (the earlier one on a boundary)."""
        return next((p for p in self.pieces if p.start_x_m <= x_m <= p.end_x_m), None)

    def piece_from(self, x_m: float) -> LanePiece | None:
        """The piece a vehicle at ``x_m`` drives on (the later one on a boundary)."""
        return next((p for p in self.pieces if p.start_x_m <= x_m < p.end_x_m), None)


@dataclass(frozen=True)
class RoadGeometry:
    net_file: str
    ramp: LaneGeometry
    main: LaneGeometry

    def lane(self, lane: Lane) -> LaneGeometry:
        return self.ramp if lane == Lane.RAMP else self.main

    @property
    def ramp_length_m(self) -> float:
        """x of the ramp end (the ramp lane starts at x = 0)."""
        return self.ramp.end_x_m

    @property
    def main_length_m(self) -> float:
        """x of the road end."""
        return self.main.end_x_m

    @property
    def ramp_lane_y_m(self) -> float:
        return self.ramp.centre_y_m

    @property
    def main_lane_y_m(self) -> float:
        return self.main.centre_y_m

    @property
    def lane_line_y_m(self) -> float:
        """The line between the two lanes."""
        return 0.5 * (self.main.centre_y_m + self.ramp.centre_y_m)

    @property
    def route_edges(self) -> tuple[str, ...]:
        """The edges from the road start to its end (the main lane's route)."""
        return tuple(p.edge_id for p in self.main.pieces)

    def route(self, lane: Lane) -> tuple[str, ...]:
        """The edges from the start of ``lane`` to the road end (the ramp lane is a lane of
        the main lane's edge at x = 0)."""
        x0 = self.lane(lane).start_x_m
        return tuple(p.edge_id for p in self.main.pieces if p.end_x_m > x0)
