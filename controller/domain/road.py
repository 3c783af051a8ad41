"""The road as the net file lays it out, in lane coordinates.

:func:`controller.sumo.road.read_road` builds a :class:`RoadGeometry` from the net; every
lane position, length and width the project uses comes from it, never from the scenario.
Positions are lane coordinates (:mod:`controller.domain.frenet`): x is the station along
the target lane's centre line (the :attr:`RoadGeometry.frame`), y the offset across it (0
on it, positive to the left). Station 0 is where the ramp lane starts to run beside the
main lane (the paper's road: where both lanes start); the main lane may start upstream of
it, at negative x (the traffic experiment's road, ``sumo_net/traffic/``). So the main
(target) lane is at y = 0 and the ramp lane (the one that ends) beside it, at minus its
distance on the right; the planner's "x along the lane, y across" is that frame whatever
the net's shape.

A lane runs over several SUMO lanes (the main lane of ``sumo_net/ramp.net.xml``: ``E0_1``
then ``E1_0``; on a net with junction-internal links the internal lanes between them),
each a :class:`LanePiece`. A ramp piece upstream of where the ramp runs beside the main
lane (a curved approach that meets it at a junction) is not "beside": its stations are
measured along its own centre line, counted back from 0 where the ramp joins.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from controller.domain.frenet import LanePoint, ReferenceLine
from controller.domain.state import Lane


@dataclass(frozen=True)
class LanePiece:
    """One SUMO lane of a road lane: where it lies along the road and how SUMO names it."""

    lane_id: str  # SUMO's lane id, e.g. "E0_1"
    edge_id: str
    index: int  # the lane's index on its edge (SUMO's departLane)
    start_x_m: float  # station of its start
    end_x_m: float  # station of its end
    shape: ReferenceLine | None  # its own centre line (SUMO's lane positions run along it); None: a point
    length_m: float  # SUMO's length of it (lane positions are scaled to it)
    internal: bool = False  # a junction-internal lane: no vehicle is placed on it
    beside: bool = True  # at the lane's offset from the reference line over its whole length

    def station(self, lane_pos_m: float) -> float:
        """The station of SUMO's lane position ``lane_pos_m`` on this piece, for a piece that
        is not beside the reference line (its stations run along its own length)."""
        return self.start_x_m + lane_pos_m


@dataclass(frozen=True)
class LaneGeometry:
    centre_y_m: float  # offset of the lane's centre from the reference line
    width_m: float
    pieces: tuple[LanePiece, ...]  # in driving order, each starting where the one before ends

    @property
    def start_x_m(self) -> float:
        return self.pieces[0].start_x_m

    @property
    def end_x_m(self) -> float:
        return self.pieces[-1].end_x_m

    @property
    def beside_from_x_m(self) -> float:
        """Where the lane starts to run beside the reference line (its first piece that does)."""
        return next(p.start_x_m for p in self.pieces if p.beside)

    def piece_at(self, x_m: float) -> LanePiece | None:
        """The (non-internal) piece holding a front bumper at station ``x_m`` (the earlier
        one on a boundary)."""
        return next((p for p in self.pieces if not p.internal and p.start_x_m <= x_m <= p.end_x_m), None)

    def piece_from(self, x_m: float) -> LanePiece | None:
        """The piece a vehicle at ``x_m`` drives on (the later one on a boundary)."""
        return next((p for p in self.pieces if p.start_x_m <= x_m < p.end_x_m), None)


@dataclass(frozen=True)
class RoadGeometry:
    net_file: str
    ramp: LaneGeometry
    main: LaneGeometry
    frame: ReferenceLine  # the main lane's centre line, junction-internal lanes included
    main_route: tuple[str, ...]  # the edges from the main lane's start to the road end
    ramp_route: tuple[str, ...]  # the edges from the ramp's start to the road end

    def lane(self, lane: Lane) -> LaneGeometry:
        return self.ramp if lane == Lane.RAMP else self.main

    def role(self, lane_id: str) -> Lane:
        """Which lane of the merge a SUMO lane belongs to (OTHER: neither)."""
        return self._roles.get(lane_id, Lane.OTHER)

    def piece(self, lane_id: str) -> LanePiece | None:
        return self._pieces.get(lane_id)

    @cached_property
    def _roles(self) -> dict[str, Lane]:
        return {p.lane_id: lane for lane in (Lane.RAMP, Lane.MAIN) for p in self.lane(lane).pieces}

    @cached_property
    def _pieces(self) -> dict[str, LanePiece]:
        return {p.lane_id: p for lane in (self.ramp, self.main) for p in lane.pieces}

    def to_lane(self, lane_id: str, lane_pos_m: float, x_m: float, y_m: float, heading_rad: float) -> LanePoint:
        """Lane coordinates of a vehicle SUMO reports at world (x, y, heading) on ``lane_id``
        at ``lane_pos_m`` along it: through the reference line, except on a ramp piece not
        beside it, where the station runs along the ramp itself and the offset is the ramp's."""
        piece = self._pieces.get(lane_id)
        if piece is None or piece.beside or piece.shape is None:
            return self.frame.to_lane(x_m, y_m, heading_rad)
        own = piece.shape.to_lane(x_m, y_m, heading_rad)
        return LanePoint(s_m=piece.station(lane_pos_m), d_m=self.ramp.centre_y_m + own.d_m, heading_rad=own.heading_rad)

    def to_world(self, x_m: float, y_m: float, heading_rad: float) -> tuple[float, float, float]:
        """World (x, y, heading) of a lane-coordinate pose (moveToXY)."""
        return self.frame.to_world(x_m, y_m, heading_rad)

    def lane_pos(self, piece: LanePiece, x_m: float) -> float:
        """SUMO's lane position on ``piece`` of a front bumper at station ``x_m`` on its lane."""
        if not piece.beside or piece.shape is None:
            return x_m - piece.start_x_m
        centre = self.ramp.centre_y_m if self._roles[piece.lane_id] == Lane.RAMP else self.main.centre_y_m
        wx, wy, _ = self.frame.to_world(x_m, centre)
        along = piece.shape.to_lane(wx, wy).s_m
        return along if piece.length_m == piece.shape.length_m else along * piece.length_m / piece.shape.length_m

    def av_start_x_m(self, after_m: float) -> float:
        """Station of the AV's start, ``av.start_x_m`` = ``after_m`` metres after the ramp lane
        begins to run beside the main lane (the paper's road: from its start)."""
        return self.ramp.beside_from_x_m + after_m

    def curvature_at(self, x_m: float) -> float:
        """Curvature (1/m) of the reference line at station ``x_m``."""
        return self.frame.curvature_at(x_m)

    @property
    def ramp_length_m(self) -> float:
        """Station of the ramp end (station 0: where the ramp starts to run beside the main lane)."""
        return self.ramp.end_x_m

    @property
    def main_length_m(self) -> float:
        """Station of the road end."""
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
        """The edges from the main lane's start to the road end."""
        return self.main_route

    def route(self, lane: Lane) -> tuple[str, ...]:
        """The edges from the start of ``lane`` to the road end."""
        return self.main_route if lane == Lane.MAIN else self.ramp_route
