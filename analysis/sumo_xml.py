"""SUMO's XML outputs of one run as pandas DataFrames, units in the column names.

Times are SUMO's own clock (``*_s``, seconds since the simulation began, warm-up included);
:mod:`analysis.load` adds ``t_rel_s`` (seconds since the AV started). A missing or empty file
gives an empty frame with the same columns, so a sweep can be concatenated whatever happened.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pandas as pd

from controller.sumo.measure import (
    E2_FILE,
    EDGEDATA_FILE,
    EMISSIONS_FILE,
    LANEDATA_FILE,
    LOOPS_FILE,
    SSM_COLUMNS,
    read_detector,
    read_meandata,
    read_ssm,
    read_trips,
)
from controller.sumo.sim import COLLISIONS, FCD, SSM, TRIPINFO

FCD_COLUMNS = (
    "time_s",
    "vehicle_id",
    "x_m",
    "y_m",
    "angle_deg",
    "speed_mps",
    "accel_mps2",
    "lane",
    "pos_m",
    "vehicle_type",
)
TRIPINFO_COLUMNS = (
    "vehicle_id",
    "vehicle_type",
    "depart_s",
    "depart_lane",
    "depart_pos_m",
    "depart_speed_mps",
    "depart_delay_s",
    "arrival_s",
    "arrival_lane",
    "arrival_speed_mps",
    "duration_s",
    "route_length_m",
    "time_loss_s",
    "waiting_time_s",
    "waiting_count",
    "speed_factor",
)
COLLISION_COLUMNS = (
    "time_s",
    "collision_type",
    "lane",
    "pos_m",
    "collider",
    "victim",
    "collider_type",
    "victim_type",
    "collider_speed_mps",
    "victim_speed_mps",
)


def _num(text: str | None) -> float:
    """SUMO writes "NA" (and nothing) for undefined values."""
    if text is None or text in ("", "NA"):
        return math.nan
    try:
        return float(text)
    except ValueError:
        return math.nan


def _elements(path: Path, tag: str) -> Iterator[ET.Element]:
    """Elements named ``tag``, streamed; nothing when the file is missing or truncated."""
    if not path.is_file():
        return
    try:
        for _, el in ET.iterparse(path, events=("end",)):
            if el.tag == tag:
                yield el
    except ET.ParseError:
        return  # a killed SUMO leaves an unterminated file: keep what was complete


TEXT_COLUMNS = frozenset(
    {
        "vehicle_id",
        "vehicle_type",
        "lane",
        "depart_lane",
        "arrival_lane",
        "collision_type",
        "collider",
        "victim",
        "collider_type",
        "victim_type",
    }
)


def _typed(frame: pd.DataFrame, columns: tuple[str, ...]) -> pd.DataFrame:
    """Numbers as floats, names as text, whether or not the file had rows (an empty frame would
    otherwise be all ``object``, and so would every sweep table concatenated with it)."""
    frame = frame.reindex(columns=list(columns))
    for c in columns:
        frame[c] = frame[c].astype(object) if c in TEXT_COLUMNS else pd.to_numeric(frame[c], errors="coerce")
    return frame.astype({c: float for c in columns if c not in TEXT_COLUMNS})


def _frame(rows: list[dict[str, Any]], columns: tuple[str, ...]) -> pd.DataFrame:
    return _typed(pd.DataFrame.from_records(rows, columns=list(columns)), columns)


def read_fcd(path: Path) -> pd.DataFrame:
    """``--fcd-output``: one row per vehicle and time step."""
    rows: list[dict[str, Any]] = []
    if path.is_file():
        try:
            for _, ts in ET.iterparse(path, events=("end",)):
                if ts.tag != "timestep":
                    continue
                t = _num(ts.get("time"))
                for v in ts.iter("vehicle"):
                    rows.append(
                        {
                            "time_s": t,
                            "vehicle_id": v.get("id"),
                            "x_m": _num(v.get("x")),
                            "y_m": _num(v.get("y")),
                            "angle_deg": _num(v.get("angle")),
                            "speed_mps": _num(v.get("speed")),
                            "accel_mps2": _num(v.get("acceleration")),
                            "lane": v.get("lane"),
                            "pos_m": _num(v.get("pos")),
                            "vehicle_type": v.get("type"),
                        }
                    )
                ts.clear()  # keeps memory flat on long runs
        except ET.ParseError:
            pass
    return _frame(rows, FCD_COLUMNS)


# SUMO's attribute -> our column, for the tripinfo columns of earlier versions
_TRIPINFO_NAMES = {
    "id": "vehicle_id",
    "vType": "vehicle_type",
    "depart": "depart_s",
    "departLane": "depart_lane",
    "departPos": "depart_pos_m",
    "departSpeed": "depart_speed_mps",
    "departDelay": "depart_delay_s",
    "arrival": "arrival_s",
    "arrivalLane": "arrival_lane",
    "arrivalSpeed": "arrival_speed_mps",
    "duration": "duration_s",
    "routeLength": "route_length_m",
    "timeLoss": "time_loss_s",
    "waitingTime": "waiting_time_s",
    "waitingCount": "waiting_count",
    "speedFactor": "speed_factor",
}
_EMISSION_NAMES = {"CO2_abs": "co2_mg", "fuel_abs": "fuel_mg", "NOx_abs": "nox_mg", "PMx_abs": "pmx_mg"}


def read_tripinfo(path: Path) -> pd.DataFrame:
    """``--tripinfo-output``: one row per vehicle that finished its trip before the run ended
    (read by :func:`controller.sumo.measure.read_trips`); with the emissions device (the traffic
    experiment) also its CO2, fuel, NOx and PMx totals in mg."""
    trips = read_trips(path)
    names = {**_TRIPINFO_NAMES, **{k: v for k, v in _EMISSION_NAMES.items() if k in trips}}
    out = trips.reindex(columns=list(names)).rename(columns=names)
    return _typed(out, TRIPINFO_COLUMNS + tuple(v for k, v in _EMISSION_NAMES.items() if k in trips))


def read_collisions(path: Path) -> pd.DataFrame:
    """``--collision-output``: one row per collision SUMO detected."""
    rows = []
    for e in _elements(path, "collision"):
        g = e.get
        rows.append(
            {
                "time_s": _num(g("time")),
                "collision_type": g("type"),
                "lane": g("lane"),
                "pos_m": _num(g("pos")),
                "collider": g("collider"),
                "victim": g("victim"),
                "collider_type": g("colliderType"),
                "victim_type": g("victimType"),
                "collider_speed_mps": _num(g("colliderSpeed")),
                "victim_speed_mps": _num(g("victimSpeed")),
            }
        )
    return _frame(rows, COLLISION_COLUMNS)


READERS: dict[str, tuple[str, Callable[[Path], pd.DataFrame]]] = {
    "fcd": (FCD, read_fcd),
    "ssm": (SSM, read_ssm),
    "tripinfo": (TRIPINFO, read_tripinfo),
    "collisions": (COLLISIONS, read_collisions),
    # the traffic experiment's measurements (controller.sumo.measure), under SUMO's attribute names
    "loops": (LOOPS_FILE, read_detector),
    "e2": (E2_FILE, read_detector),
    "edgedata": (EDGEDATA_FILE, read_meandata),
    "lanedata": (LANEDATA_FILE, read_meandata),
    "edge_emissions": (EMISSIONS_FILE, read_meandata),
}

__all__ = ["READERS", "SSM_COLUMNS", "read_collisions", "read_fcd", "read_ssm", "read_tripinfo"]
