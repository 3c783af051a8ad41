"""Reading the road's geometry from the net file (sumolib), the one source of lane positions.

:func:`read_road` turns a net into a :class:`~controller.domain.road.RoadGeometry` or
refuses it with one line naming the net and why; :func:`road_for` also checks the
scenario's optional ``road.*`` geometry keys against it. Only nets whose lanes are
straight along +x at constant y can be represented for now: two lateral positions, the
ramp lane on the right ending before the main lane, both starting at x = 0.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path
from typing import Any

from controller.config import Scenario
from controller.domain.road import LaneGeometry, LanePiece, RoadGeometry
from controller.errors import InputError

TOL_M = 1e-6  # "the same coordinate" in a net (netconvert writes 2 decimals)
MAX_COORD_M = 1e9  # a lane coordinate beyond this is no road (and would overflow the rounding to TOL_M)
CHECK_TOL_M = 1e-3  # a scenario value within this of the net's agrees with it


def read_road(net_file: Path) -> RoadGeometry:
    """The geometry of ``net_file`` (cached per file version)."""
    try:
        path = Path(net_file).resolve()
        st = path.stat()
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the path
        raise InputError(
            f"road.net_file: {str(net_file)!r}: cannot read it ({getattr(exc, 'strerror', None) or exc})"
        ) from None
    return _read(str(path), st.st_mtime_ns, st.st_size)


@cache
def _read(path: str, mtime_ns: int, size: int) -> RoadGeometry:
    import sumolib

    try:
        net = sumolib.net.readNet(path)
    except Exception as exc:  # sumolib raises what its XML handler meets: SAX errors, KeyError, ValueError
        raise InputError(f"road.net_file: {path}: not a readable SUMO net ({type(exc).__name__}: {exc})") from None
    pieces: list[tuple[float, LanePiece, float]] = []  # (y, piece, width)
    for edge in net.getEdges():
        for lane in edge.getLanes():
            pieces.append((_straight_y(path, lane), _piece(lane), float(lane.getWidth())))
    if not pieces:
        raise InputError(f"road.net_file: {path}: the net has no lanes")
    ys = sorted({round(y / TOL_M) * TOL_M for y, _, _ in pieces})
    if len(ys) != 2:
        listed = ", ".join(f"{y:g}" for y in ys)
        raise InputError(
            f"road.net_file: {path}: lanes at {len(ys)} lateral positions (y = {listed} m); "
            f"the road needs two, the ramp lane and the main lane"
        )
    lanes = [_lane(path, [(y, p, w) for y, p, w in pieces if abs(y - centre) <= TOL_M]) for centre in ys]
    ramp, main = sorted(lanes, key=lambda lane: lane.end_x_m)
    _check_layout(path, net, ramp, main)
    return RoadGeometry(net_file=path, ramp=ramp, main=main)


def _straight_y(path: str, lane: Any) -> float:
    shape = [(float(x), float(y)) for x, y, *_ in lane.getShape()]
    if len(shape) < 2:
        raise InputError(f"road.net_file: {path}: lane {lane.getID()} has no centre line ({len(shape)} points)")
    if not all(math.isfinite(c) and abs(c) <= MAX_COORD_M for p in shape for c in p):
        raise InputError(
            f"road.net_file: {path}: lane {lane.getID()} has a coordinate beyond {MAX_COORD_M:g} m (or not finite)"
        )
    xs, ys = [p[0] for p in shape], [p[1] for p in shape]
    straight = max(ys) - min(ys) <= TOL_M and all(b > a for a, b in zip(xs, xs[1:]))
    if not straight:
        (x0, y0), (x1, y1) = shape[0], shape[-1]
        raise InputError(
            f"road.net_file: {path}: lane {lane.getID()} is not straight along +x "
            f"(its centre line runs from ({x0:g}, {y0:g}) to ({x1:g}, {y1:g}) m); only straight roads along x "
            f"are supported so far"
        )
    return ys[0]


def _piece(lane: Any) -> LanePiece:
    shape = lane.getShape()
    edge = lane.getEdge()
    return LanePiece(
        lane_id=lane.getID(),
        edge_id=edge.getID(),
        index=int(lane.getIndex()),
        start_x_m=float(shape[0][0]),
        end_x_m=float(shape[-1][0]),
    )


def _lane(path: str, members: list[tuple[float, LanePiece, float]]) -> LaneGeometry:
    members = sorted(members, key=lambda m: m[1].start_x_m)
    y, first, width = members[0]
    if abs(first.start_x_m) > TOL_M:
        raise InputError(
            f"road.net_file: {path}: lane {first.lane_id} starts at x={first.start_x_m:g} m; "
            f"the road must start at x = 0"
        )
    for (_, a, _), (_, b, _) in zip(members, members[1:]):
        if abs(b.start_x_m - a.end_x_m) > TOL_M:
            raise InputError(
                f"road.net_file: {path}: lane {b.lane_id} starts at x={b.start_x_m:g} m, but {a.lane_id} before it "
                f"ends at x={a.end_x_m:g} m; each lane must run without gaps or overlaps"
            )
    widths = {w for _, _, w in members}
    if len(widths) > 1:
        raise InputError(f"road.net_file: {path}: the lane at y={y:g} m changes width ({sorted(widths)} m)")
    return LaneGeometry(centre_y_m=y, width_m=width, pieces=tuple(p for _, p, _ in members))


def _check_layout(path: str, net: Any, ramp: LaneGeometry, main: LaneGeometry) -> None:
    def refuse(why: str) -> InputError:
        return InputError(f"road.net_file: {path}: {why}")

    if ramp.end_x_m >= main.end_x_m - TOL_M:
        raise refuse(f"both lanes end at x={main.end_x_m:g} m; the ramp lane must end before the main lane")
    if ramp.centre_y_m > main.centre_y_m:
        raise refuse(
            f"the lane that ends (y={ramp.centre_y_m:g} m) is left of the one that goes on "
            f"(y={main.centre_y_m:g} m); the ramp must be on the right (lower y)"
        )
    gap = main.centre_y_m - ramp.centre_y_m
    if abs(gap - 0.5 * (ramp.width_m + main.width_m)) > CHECK_TOL_M:
        raise refuse(f"the lane centres are {gap:g} m apart, so the lanes are not side by side")
    if len(ramp.pieces) != 1 or ramp.pieces[0].edge_id != main.pieces[0].edge_id:
        raise refuse("the ramp lane must be one lane of the main lane's first edge")
    for a, b in zip(main.pieces, main.pieces[1:]):
        to = {c.getToLane().getID() for c in net.getLane(a.lane_id).getOutgoing()}
        if b.lane_id not in to:
            raise refuse(f"the main lane does not continue from {a.lane_id} onto {b.lane_id} (no connection)")


_CHECKED_KEYS = ("ramp_length_m", "main_length_m", "lane_width_m", "main_lane_y_m", "ramp_lane_y_m")


def _net_values(road: RoadGeometry, key: str) -> tuple[float, ...]:
    return {
        "ramp_length_m": (road.ramp_length_m,),
        "main_length_m": (road.main_length_m,),
        "lane_width_m": (road.ramp.width_m, road.main.width_m),
        "main_lane_y_m": (road.main_lane_y_m,),
        "ramp_lane_y_m": (road.ramp_lane_y_m,),
    }[key]


def road_for(sc: Scenario) -> RoadGeometry:
    """The geometry of the scenario's net; a ``road.*`` value the scenario sets must agree with it."""
    road = read_road(sc.net_path)
    for key in _CHECKED_KEYS:
        said = getattr(sc.road, key)
        if said is None:
            continue
        net = next((v for v in _net_values(road, key) if abs(v - said) > CHECK_TOL_M), None)
        if net is not None:
            raise InputError(
                f"road.{key}: the scenario says {said:g} m but the net {road.net_file} has {net:g} m; "
                f"remove the key (the net's value is used) or correct it"
            )
    return road
