"""Reading the road's geometry from the net file (sumolib), the one source of lane positions.

:func:`read_road` turns a net into a :class:`~controller.domain.road.RoadGeometry` or
refuses it with one line naming the net and why; :func:`road_for` also checks the
scenario's optional ``road.*`` geometry keys against it.

The merge is found in the net: the ramp lane is a lane that ends beside a lane that goes
on (a lane drop, or the acceleration lane netconvert builds where a one-lane ramp and a
main road meet an edge with one lane more), and that lane beside it is the target. The
scenario may name them instead (``road.ramp_lane``, ``road.main_lane``: SUMO lane ids),
and must when the net has more than one such place. From there both lanes are followed
upstream to where they begin and the target lane downstream to the road end, through
junction-internal lanes; the target lane's centre line is the reference line of the lane
coordinates (docs/nets.md), station 0 where the ramp lane starts to run beside it.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path
from typing import Any

from controller.config import Scenario
from controller.domain.frenet import ReferenceLine
from controller.domain.road import LaneGeometry, LanePiece, RoadGeometry
from controller.errors import InputError

BESIDE_TOL_M = 0.05  # a ramp piece is beside the main lane when its offset varies by less
GAP_TOL_M = 0.1  # consecutive lanes of the main lane meet within this (netconvert writes 2 decimals)
MAX_COORD_M = 1e9  # no road is this large; beyond it float rounding swamps the tolerances
CHECK_TOL_M = 1e-3  # a scenario value within this of the net's agrees with it
MAX_CHAIN = 1000  # lanes followed at most (a loop in the net)


class _Refused(Exception):
    """Why the net cannot be the road (turned into an InputError naming the net)."""


def read_road(net_file: Path, *, ramp_lane: str | None = None, main_lane: str | None = None) -> RoadGeometry:
    """The geometry of ``net_file`` (cached per file version and named lanes)."""
    try:
        path = Path(net_file).resolve()
        st = path.stat()
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the path
        raise InputError(
            f"road.net_file: {str(net_file)!r}: cannot read it ({getattr(exc, 'strerror', None) or exc})"
        ) from None
    return _read(str(path), st.st_mtime_ns, st.st_size, ramp_lane, main_lane)


@cache
def _read(path: str, mtime_ns: int, size: int, ramp_lane: str | None, main_lane: str | None) -> RoadGeometry:
    import sumolib

    try:
        net = sumolib.net.readNet(path, withInternal=True)
    except Exception as exc:  # sumolib raises what its XML handler meets: SAX errors, KeyError, ValueError
        raise InputError(f"road.net_file: {path}: not a readable SUMO net ({type(exc).__name__}: {exc})") from None
    try:
        return _road(path, net, ramp_lane, main_lane)
    except _Refused as why:
        raise InputError(f"road.net_file: {path}: {why}") from None


def _road(path: str, net: Any, ramp_id: str | None, main_id: str | None) -> RoadGeometry:
    ramp_end, main_at = _merge(net, ramp_id, main_id)
    main_lanes = [*_upstream(net, main_at)[:-1], *_downstream(net, main_at)]
    ramp_lanes = _upstream(net, ramp_end)
    line = _joined(main_lanes)
    # station 0 where the ramp starts to run beside the main lane (the paper's road: where both
    # start); the main lane upstream of it has negative stations (docs/nets.md)
    first, _ = _first_beside(ReferenceLine(line), ramp_lanes)
    frame = ReferenceLine(line, origin_xy=_shape(ramp_lanes[first])[0])
    main = LaneGeometry(centre_y_m=0.0, width_m=_width(main_lanes, "main"), pieces=_beside(frame, main_lanes))
    ramp = _ramp(frame, ramp_lanes)
    gap = main.centre_y_m - ramp.centre_y_m
    if gap <= 0.0:
        raise _Refused(
            f"the ramp lane {ramp_end.getID()} lies left of {main_at.getID()} (offset {-gap:g} m), against their "
            f"lane order; the ramp must be on the right"
        )
    if abs(abs(gap) - 0.5 * (ramp.width_m + main.width_m)) > 10 * BESIDE_TOL_M:
        raise _Refused(
            f"the ramp lane {ramp_end.getID()} is {abs(gap):g} m from the centre of {main_at.getID()}, so the lanes "
            f"are not side by side"
        )
    if ramp.end_x_m >= main.end_x_m:
        raise _Refused(f"the ramp lane {ramp_end.getID()} ends where the main lane does; it must end before it")
    return RoadGeometry(
        net_file=path,
        ramp=ramp,
        main=main,
        frame=frame,
        main_route=_edges(main_lanes),
        ramp_route=_edges([*ramp_lanes, *(lane for lane in main_lanes if _is_after(lane, main_at, main_lanes))]),
    )


def _merge(net: Any, ramp_id: str | None, main_id: str | None) -> tuple[Any, Any]:
    """(the ramp lane that ends, the main lane beside it there)."""
    if ramp_id is not None:
        ramp = _lane_named(net, ramp_id, "road.ramp_lane")
        main = _lane_named(net, main_id, "road.main_lane") if main_id is not None else _left_of(ramp)
        if main is None:
            raise _Refused(f"road.ramp_lane {ramp_id}: no lane to its left on {ramp.getEdge().getID()}")
        if main.getEdge() is not ramp.getEdge():
            raise _Refused(f"road.main_lane {main.getID()} is not on the edge of road.ramp_lane {ramp_id}")
        if _ends_beside(ramp, main) is False:
            raise _Refused(f"road.ramp_lane {ramp_id} does not end: it continues onto a lane of its own")
        return ramp, main
    found = [
        (lane, left)
        for edge in net.getEdges(withInternal=False)
        for lane in edge.getLanes()
        if (left := _left_of(lane)) is not None and _ends_beside(lane, left)
    ]
    if main_id is not None:
        found = [(r, m) for r, m in found if m.getID() == main_id]
    if len(found) != 1:
        listed = ", ".join(f"{r.getID()} beside {m.getID()}" for r, m in found) or "none"
        raise _Refused(
            f"the merge must be one lane that ends beside a lane that goes on (a lane drop or an acceleration "
            f"lane); found {len(found)} ({listed}); name it with road.ramp_lane"
        )
    return found[0]


def _lane_named(net: Any, lane_id: str, key: str) -> Any:
    try:
        lane = net.getLane(lane_id)
    except KeyError:
        lane = None
    if lane is None or _internal(lane):
        raise _Refused(f"{key}: no (non-internal) lane {lane_id!r} in the net")
    return lane


def _left_of(lane: Any) -> Any | None:
    lanes = lane.getEdge().getLanes()
    i = lanes.index(lane)
    return lanes[i + 1] if i + 1 < len(lanes) else None


def _to_lanes(lane: Any) -> set[str]:
    return {c.getToLane().getID() for c in lane.getOutgoing()}


def _ends_beside(lane: Any, left: Any) -> bool:
    """The lane has nowhere to go that the lane to its left does not (it ends or merges into
    that lane's continuation), and the lane to its left does go on."""
    mine, theirs = _to_lanes(lane), _to_lanes(left)
    return bool(theirs) and mine <= theirs


def _internal(lane: Any) -> bool:
    return bool(lane.getEdge().getFunction() == "internal")


def _straightest(options: list[tuple[Any, Any]], heading: float) -> tuple[Any, Any]:
    """Of (connection, lane) options, the one turning least from ``heading``."""

    def turn(option: tuple[Any, Any]) -> float:
        shape = _shape(option[1])
        (x0, y0), (x1, y1) = shape[0], shape[1]
        return abs(math.remainder(math.atan2(y1 - y0, x1 - x0) - heading, 2 * math.pi))

    return min(options, key=turn)


def _end_heading(lane: Any) -> float:
    (x0, y0), (x1, y1) = _shape(lane)[-2:]
    return math.atan2(y1 - y0, x1 - x0)


def _via_lanes(net: Any, conn: Any) -> list[Any]:
    """The junction-internal lanes a connection drives through, in order."""
    out: list[Any] = []
    via = conn.getViaLaneID()
    while via and len(out) < MAX_CHAIN:
        lane = net.getLane(via)
        out.append(lane)
        nxt = [c for c in lane.getOutgoing() if c.getToLane() is conn.getToLane() or c.getViaLaneID()]
        via = nxt[0].getViaLaneID() if nxt else ""
    return out


def _downstream(net: Any, lane: Any) -> list[Any]:
    """``lane`` and the lanes it continues onto to the road end, internal ones included."""
    chain = [lane]
    while len(chain) < MAX_CHAIN:
        options = [(c, c.getToLane()) for c in chain[-1].getOutgoing()]
        if not options:
            return chain
        conn, nxt = _straightest(options, _end_heading(chain[-1]))
        if nxt in chain:
            raise _Refused(f"the main lane runs in a loop through {nxt.getID()}")
        chain += [*_via_lanes(net, conn), nxt]
    raise _Refused(f"the main lane from {lane.getID()} does not end within {MAX_CHAIN} lanes")


def _upstream(net: Any, lane: Any) -> list[Any]:
    """The lanes leading to ``lane`` from where they begin (internal ones included), and ``lane``."""
    chain = [lane]
    while len(chain) < MAX_CHAIN:
        head = chain[0]
        options = [(c, c.getFromLane()) for c in head.getIncomingConnections() if not _internal(c.getFromLane())]
        if not options:
            return chain
        (x0, y0), (x1, y1) = _shape(head)[:2]
        heading = math.atan2(y1 - y0, x1 - x0)
        conn, prev = min(options, key=lambda o: abs(math.remainder(_end_heading(o[1]) - heading, 2 * math.pi)))
        if prev in chain:
            raise _Refused(f"the lanes before {lane.getID()} run in a loop through {prev.getID()}")
        chain = [prev, *_via_lanes(net, conn), *chain]
    raise _Refused(f"the lanes before {lane.getID()} do not begin within {MAX_CHAIN} lanes")


def _shape(lane: Any) -> list[tuple[float, float]]:
    """The lane's centre line; a junction-internal lane may be a single point (netconvert
    writes one of length 0.1 m where a lane drops without a junction radius)."""
    pts = [(float(x), float(y)) for x, y, *_ in lane.getShape()]
    if not all(math.isfinite(v) and abs(v) < MAX_COORD_M for p in pts for v in p):
        raise _Refused(f"lane {lane.getID()} has a shape point beyond +-{MAX_COORD_M:g} m")
    if _internal(lane) and len(pts) >= 1:
        return pts if len(pts) >= 2 else pts * 2
    if len(pts) < 2 or all(p == pts[0] for p in pts):
        raise _Refused(f"lane {lane.getID()} has no usable centre line ({len(pts)} points)")
    return pts


def _joined(lanes: list[Any]) -> list[tuple[float, float]]:
    """The lanes' centre lines as one polyline; each must start where the one before ends."""
    points: list[tuple[float, float]] = []
    for before, lane in zip([None, *lanes], lanes):
        shape = _shape(lane)
        if points and math.dist(points[-1], shape[0]) > GAP_TOL_M:
            raise _Refused(
                f"lane {lane.getID()} starts {math.dist(points[-1], shape[0]):.2f} m from the end of "
                f"{before.getID()} before it; the main lane must run without gaps"
            )
        points += shape
    return points


def _width(lanes: list[Any], what: str) -> float:
    widths = {float(lane.getWidth()) for lane in lanes if not _internal(lane)}
    if len(widths) != 1 or not all(math.isfinite(w) and w > 0 for w in widths):
        raise _Refused(f"the {what} lane changes width ({sorted(widths)} m)")
    return widths.pop()


def _piece(lane: Any, start_m: float, end_m: float, *, beside: bool = True) -> LanePiece:
    length = float(lane.getLength())
    if not (math.isfinite(length) and length > 0):
        raise _Refused(f"lane {lane.getID()} has length {length:g} m")
    if end_m < start_m:
        raise _Refused(f"lane {lane.getID()} runs against the main lane's direction")
    return LanePiece(
        lane_id=lane.getID(),
        edge_id=lane.getEdge().getID(),
        index=int(lane.getIndex()),
        start_x_m=start_m,
        end_x_m=end_m,
        shape=_own_line(lane),
        length_m=length,
        internal=_internal(lane),
        beside=beside,
    )


def _beside(frame: ReferenceLine, lanes: list[Any]) -> tuple[LanePiece, ...]:
    """Pieces of lanes beside the reference line, stations where their ends project onto it."""
    ends = [(_shape(lane)[0], _shape(lane)[-1]) for lane in lanes]
    return tuple(_piece(lane, frame.to_lane(*a).s_m, frame.to_lane(*b).s_m) for lane, (a, b) in zip(lanes, ends))


def _own_line(lane: Any) -> ReferenceLine | None:
    shape = _shape(lane)
    return None if all(p == shape[0] for p in shape) else ReferenceLine(shape)


def _first_beside(frame: ReferenceLine, lanes: list[Any]) -> tuple[int, float]:
    """(index of the first of the ramp's lanes from which it runs beside the main lane to its
    end, the offset of its centre line)."""
    offsets = [[frame.to_lane(x, y).d_m for x, y in _shape(lane)] for lane in lanes]
    beside = [max(ds) - min(ds) <= BESIDE_TOL_M for ds in offsets]
    last = lanes[-1]
    if not beside[-1]:
        raise _Refused(
            f"the ramp lane {last.getID()} does not run beside the main lane (its offset from it varies from "
            f"{min(offsets[-1]):g} to {max(offsets[-1]):g} m)"
        )
    centre = offsets[-1][0]
    first = len(lanes) - 1
    while first > 0 and beside[first - 1] and abs(offsets[first - 1][0] - centre) <= BESIDE_TOL_M:
        first -= 1
    return first, centre


def _ramp(frame: ReferenceLine, lanes: list[Any]) -> LaneGeometry:
    """The ramp lane: its last lane runs beside the main lane (at the offset of its centre
    line), and so may the ones before it; those that do not (the approach) are counted back
    along their own length from the first that does."""
    first, centre = _first_beside(frame, lanes)
    pieces = list(_beside(frame, lanes[first:]))
    end = pieces[0].start_x_m
    for lane in reversed(lanes[:first]):
        length = float(lane.getLength())
        pieces.insert(0, _piece(lane, end - length, end, beside=False))
        end -= length
    return LaneGeometry(centre_y_m=centre, width_m=_width(lanes[first:], "ramp"), pieces=tuple(pieces))


def _edges(lanes: list[Any]) -> tuple[str, ...]:
    edges: list[str] = []
    for lane in lanes:
        if not _internal(lane) and (not edges or edges[-1] != lane.getEdge().getID()):
            edges.append(lane.getEdge().getID())
    return tuple(edges)


def _is_after(lane: Any, at: Any, chain: list[Any]) -> bool:
    """``lane`` comes after ``at``'s edge on the main lane (the ramp's route goes on there)."""
    i = chain.index(at)
    return chain.index(lane) > i and lane.getEdge() is not at.getEdge()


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
    road = read_road(sc.net_path, ramp_lane=sc.road.ramp_lane, main_lane=sc.road.main_lane)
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
