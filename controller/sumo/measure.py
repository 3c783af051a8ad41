"""SUMO's own measurements of a traffic run: the additional file that defines them, the
command-line options that switch on the devices, and readers for what SUMO writes (sumolib).

Written into the run directory (``measure.add.xml``, its outputs beside it):

- ``loops.xml``: induction loops (E1) ``upstream`` (main lane before the merge), ``ramp``
  (where ramp vehicles enter), ``merge`` (main lane just after the ramp end) and
  ``downstream`` (the throughput), every ``measure.bin_s``;
- ``e2.xml``: lane-area detectors (E2) ``merge_main`` and ``merge_ramp`` over the main lane and
  the ramp lane alongside the ramp;
- ``edgedata.xml``, ``lanedata.xml``: edge and lane measures (speed, density, flow, time loss,
  distance driven, ...) and ``edge_emissions.xml`` (HBEFA emissions per edge), binned over the
  measurement window;
- through options: ``tripinfo.xml`` with each trip's time loss and emissions (the emissions
  device on every vehicle), ``ssm.xml`` (SUMO's SSM device, conflicts with TTC below
  ``measure.ttc_conflict_s``), ``fcd.xml`` every ``measure.fcd_period_s``.

The readers return one row per element with every attribute SUMO wrote, under SUMO's own
names; numeric attributes as floats (a missing value, or SUMO's "NA", is NaN).
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import sumolib

from controller.config import Scenario
from controller.domain.road import RoadGeometry
from controller.domain.state import Lane
from controller.errors import InputError

ADDITIONAL = "measure.add.xml"
LOOPS_FILE, E2_FILE = "loops.xml", "e2.xml"
EDGEDATA_FILE, LANEDATA_FILE, EMISSIONS_FILE = "edgedata.xml", "lanedata.xml", "edge_emissions.xml"
# loop id -> (lane kind, the [measure] key of its x)
LOOPS = {
    "upstream": (Lane.MAIN, "upstream_loop_x_m"),
    "ramp": (Lane.RAMP, "ramp_loop_x_m"),
    "merge": (Lane.MAIN, "merge_loop_x_m"),
    "downstream": (Lane.MAIN, "downstream_loop_x_m"),
}
E2_DETECTORS = {"merge_main": Lane.MAIN, "merge_ramp": Lane.RAMP}
TEXT_ATTRIBUTES = frozenset(
    {"id", "interval_id", "edge", "lane", "vType", "departLane", "arrivalLane", "devices", "vaporized", "ego", "foe"}
)


@dataclass(frozen=True)
class Loop:
    det_id: str
    lane_id: str
    pos_m: float
    x_m: float


def loops(sc: Scenario, road: RoadGeometry) -> tuple[Loop, ...]:
    """The induction loops of ``[measure]`` on the net (InputError naming the key when one is off its lane)."""
    out = []
    for det_id, (kind, key) in LOOPS.items():
        x = float(getattr(sc.measure, key))
        lane = road.lane(kind)
        piece = lane.piece_from(x)
        if piece is None:
            raise InputError(
                f"measure.{key}: x={x:g} m is off the {kind.name.lower()} lane [{lane.start_x_m:g}, {lane.end_x_m:g}) m"
            )
        out.append(Loop(det_id, piece.lane_id, road.lane_pos(piece, x), x))
    return tuple(out)


def _merge_zone_lanes(road: RoadGeometry, kind: Lane) -> tuple[list[str], float, float]:
    """Lanes of ``kind`` alongside the ramp lane, with the start position on the first and the end on the last."""
    x0, x1 = road.ramp.beside_from_x_m, road.ramp.end_x_m
    lanes = [p for p in road.lane(kind).pieces if p.end_x_m > x0 and p.start_x_m < x1]
    return (
        [p.lane_id for p in lanes],
        road.lane_pos(lanes[0], max(x0, lanes[0].start_x_m)),
        road.lane_pos(lanes[-1], min(x1, lanes[-1].end_x_m)),
    )


def additional_xml(sc: Scenario, road: RoadGeometry) -> str:
    b = f"{sc.measure.bin_s:g}"
    w0, w1 = sc.run.warmup_s, sc.run.warmup_s + sc.run.measure_s
    window = f'begin="{w0:g}" end="{w1:g}" period="{b}"'
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f"<!-- SUMO's measurements of scenario {sc.name}: window {w0:g}-{w1:g} s, bins of {b} s -->",
        "<additional>",
        f'    <edgeData id="traffic" {window} file="{EDGEDATA_FILE}"/>',
        f'    <edgeData id="emissions" type="emissions" {window} file="{EMISSIONS_FILE}"/>',
        f'    <laneData id="lanes" {window} file="{LANEDATA_FILE}"/>',
    ]
    for loop in loops(sc, road):
        lines.append(
            f'    <inductionLoop id="{loop.det_id}" lane="{loop.lane_id}" pos="{loop.pos_m:.2f}" period="{b}" '
            f'file="{LOOPS_FILE}"/>'
        )
    for det_id, kind in E2_DETECTORS.items():
        lane_ids, pos, end_pos = _merge_zone_lanes(road, kind)
        lines.append(
            f'    <laneAreaDetector id="{det_id}" lanes="{" ".join(lane_ids)}" pos="{pos:.2f}" endPos="{end_pos:.2f}" '
            f'period="{b}" file="{E2_FILE}"/>'
        )
    lines += ["</additional>", ""]
    return "\n".join(lines)


def write_additional(sc: Scenario, road: RoadGeometry, run_dir: Path) -> Path:
    path = Path(run_dir) / ADDITIONAL
    path.write_text(additional_xml(sc, road), encoding="utf-8")
    return path


def device_options(sc: Scenario) -> dict[str, str | None]:
    """Options of the traffic run's command line, in place of the paper experiment's: the
    emissions device on every vehicle, SSM on every vehicle (or the AV types only), FCD period."""
    opts: dict[str, str | None] = {
        "device.emissions.probability": "1",
        "device.ssm.explicit": None,  # the paper's single AV id; the fleet's ids come from a flow
        "device.ssm.thresholds": f"{sc.measure.ttc_conflict_s:g} 3 2",  # TTC as set; SUMO's DRAC, PET defaults
        "device.ssm.measures": "TTC DRAC PET",
        # stated, or SUMO logs its default for every vehicle with the device
        "device.ssm.trajectories": "false",
        "device.ssm.extratime": "5",
        "device.ssm.geo": "false",
        "device.ssm.write-positions": "false",
        "device.ssm.write-lane-positions": "false",
        "device.ssm.exclude-conflict-types": "",
        "device.ssm.mdrac.prt": "1",
    }
    if sc.measure.ssm_all_vehicles:
        opts["device.ssm.probability"] = "1"
    if sc.measure.fcd_period_s > 0:
        opts["device.fcd.period"] = f"{sc.measure.fcd_period_s:g}"
    return opts


# -- reading what SUMO wrote ----------------------------------------------------------------------
def _value(name: str, text: Any) -> Any:
    if name in TEXT_ATTRIBUTES:
        return text
    if text is None or text in ("", "NA"):
        return math.nan
    try:
        return float(text)
    except ValueError:
        return text


def _frame(rows: list[dict[str, Any]], columns: tuple[str, ...]) -> pd.DataFrame:
    frame = pd.DataFrame.from_records(rows)
    for c in columns:
        if c not in frame:
            frame[c] = pd.Series(dtype=object if c in TEXT_ATTRIBUTES else float)
    for c in frame.columns:
        if c not in TEXT_ATTRIBUTES:
            frame[c] = pd.to_numeric(frame[c], errors="coerce").astype(float)
    return frame[[*columns, *(c for c in frame.columns if c not in columns)]]


def _parse(path: Path, element: str) -> list[Any]:
    """sumolib's objects for ``element``; nothing when the file is missing or cut short (a killed SUMO)."""
    if not Path(path).is_file():
        return []
    out = []
    try:
        for obj in sumolib.xml.parse(str(path), element):
            out.append(obj)
    except ET.ParseError:
        pass
    return out


def _attrs(obj: Any, prefix: str = "") -> dict[str, Any]:
    return {f"{prefix}{k}": _value(k, v) for k, v in obj.getAttributes()}


def read_detector(path: Path) -> pd.DataFrame:
    """E1 or E2 output: one row per detector and interval (``begin``, ``end``, ``id``, the measures)."""
    return _frame([_attrs(iv) for iv in _parse(path, "interval")], ("begin", "end", "id"))


def read_meandata(path: Path) -> pd.DataFrame:
    """edgeData or laneData output: one row per interval and edge (``edge``; laneData also ``lane``)."""
    rows = []
    for iv in _parse(path, "interval"):
        head = {"begin": _value("begin", iv.begin), "end": _value("end", iv.end), "interval_id": iv.id}
        for edge in iv.getChild("edge") if iv.hasChild("edge") else []:
            lanes = edge.getChild("lane") if edge.hasChild("lane") else []
            if lanes:
                rows += [{**head, "edge": edge.id, "lane": lane.id, **_attrs(lane, "")} for lane in lanes]
            else:
                rows.append({**head, "edge": edge.id, **{k: v for k, v in _attrs(edge).items() if k != "id"}})
    frame = _frame(rows, ("begin", "end", "edge"))
    return frame.drop(columns=[c for c in ("id",) if c in frame])


def read_trips(path: Path) -> pd.DataFrame:
    """tripinfo output: one row per finished trip, SUMO's attributes, with the emissions device's
    totals (``CO2_abs`` etc., mg) when it was on."""
    rows = []
    for trip in _parse(path, "tripinfo"):
        row = _attrs(trip)
        if trip.hasChild("emissions"):
            row.update(_attrs(trip.getChild("emissions")[0]))
        rows.append(row)
    return _frame(rows, ("id", "depart", "arrival", "timeLoss", "departDelay", "routeLength"))


SSM_COLUMNS = (
    "ego",
    "foe",
    "begin_s",
    "end_s",
    "min_ttc_s",
    "min_ttc_time_s",
    "min_ttc_x_m",
    "min_ttc_y_m",
    "max_drac_mps2",
    "max_drac_time_s",
    "pet_s",
    "pet_time_s",
)
_SSM_TEXT = ("ego", "foe")


def _xy(text: str | None) -> tuple[float, float]:
    if not text or "," not in text:
        return math.nan, math.nan
    x, y = text.split(",", 1)
    return _value("x", x), _value("y", y)


def _child_attr(obj: Any, tag: str, attr: str) -> Any:
    return obj.getChild(tag)[0].getAttribute(attr) if obj.hasChild(tag) else None


def read_ssm(path: Path) -> pd.DataFrame:
    """``device.ssm``: one row per conflict (minimum TTC, maximum DRAC, PET), columns :data:`SSM_COLUMNS`."""
    rows = []
    for c in _parse(path, "conflict"):
        child = functools.partial(_child_attr, c)
        x, y = _xy(child("minTTC", "position"))
        rows.append(
            {
                "ego": c.ego,
                "foe": c.foe,
                "begin_s": _value("begin", c.begin),
                "end_s": _value("end", c.end),
                "min_ttc_s": _value("v", child("minTTC", "value")),
                "min_ttc_time_s": _value("t", child("minTTC", "time")),
                "min_ttc_x_m": x,
                "min_ttc_y_m": y,
                "max_drac_mps2": _value("v", child("maxDRAC", "value")),
                "max_drac_time_s": _value("t", child("maxDRAC", "time")),
                "pet_s": _value("v", child("PET", "value")),
                "pet_time_s": _value("t", child("PET", "time")),
            }
        )
    frame = pd.DataFrame.from_records(rows, columns=list(SSM_COLUMNS))
    for col in SSM_COLUMNS:
        frame[col] = frame[col].astype(object if col in _SSM_TEXT else float)
    return frame
