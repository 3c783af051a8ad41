"""Playing a recorded ``fcd.xml`` in sumo-gui, without the controller.

For a run made on another machine or SUMO version, where rerunning the
controller may not reproduce it. SUMO gets the run's net and vehicle types but
no traffic; every FCD timestep, each recorded vehicle is (inserted and) placed
with ``moveToXY(keepRoute=2)`` at its recorded x, y and angle, and vehicles that
left the recording are removed. Why not SUMO's own ``--device.fcd-replay``: it
needs every ``type`` of the file to exist, and TraCI setters leave per-vehicle
copies like ``av_sumo@av`` in it; ``moveToXY`` takes any position exactly, runs
through libsumo and traci alike, and keeps the playback in the same step loop as
the drawing. The playback writes its own ``fcd.xml``, which
:func:`controller.gui.replay.compare_paths` checks against the recording.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from controller.config import Scenario
from controller.domain.ids import AV_ID
from controller.domain.road import RoadGeometry
from controller.errors import InputError
from controller.gui.overlay import Frame, GuiOverlay
from controller.sumo.demand import HUMAN_TYPE, routes_xml
from controller.sumo.sim import Sim, SimOutputs


@dataclass(frozen=True, slots=True)
class FcdVehicle:
    vid: str
    vtype: str
    x_m: float
    y_m: float
    angle_deg: float  # SUMO's navigational degrees, as recorded
    speed_mps: float
    accel_mps2: float


@dataclass(frozen=True)
class FcdStep:
    time_s: float
    vehicles: tuple[FcdVehicle, ...]


def load_fcd(path: Path, *, partial_ok: bool = False) -> list[FcdStep]:
    """All timesteps of an FCD file (read whole, so a broken file fails before SUMO starts);
    ``partial_ok``: a file cut short gives the timesteps before the cut."""
    steps: list[FcdStep] = []
    try:
        for _, el in ET.iterparse(path, events=("end",)):
            if el.tag != "timestep":
                continue
            vehicles = tuple(
                FcdVehicle(
                    vid=v.get("id"),
                    vtype=v.get("type", HUMAN_TYPE),
                    x_m=float(v.get("x")),
                    y_m=float(v.get("y")),
                    angle_deg=float(v.get("angle")),
                    speed_mps=float(v.get("speed", 0.0)),
                    accel_mps2=float(v.get("acceleration", 0.0)),
                )
                for v in el.iter("vehicle")
            )
            steps.append(FcdStep(float(el.get("time")), vehicles))
            el.clear()
    except (ET.ParseError, TypeError, ValueError) as exc:
        if not (partial_ok and steps):
            raise InputError(f"{path}: not a readable FCD file ({exc})") from None
    if not steps:
        raise InputError(f"{path}: no timesteps")
    return steps


def fcd_frame(steps: list[FcdStep], step_s: float) -> pd.DataFrame:
    """Positions as a table: step index (time / step), vehicle id, x, y."""
    rows = [(round(s.time_s / step_s), v.vid, v.x_m, v.y_m) for s in steps for v in s.vehicles]
    return pd.DataFrame(rows, columns=["step", "vid", "x_m", "y_m"])


def av_times(steps: list[FcdStep]) -> tuple[float, float] | None:
    """FCD times of the AV's first and last record (the first is t_rel = 0), None without it."""
    times = [s.time_s for s in steps if any(v.vid == AV_ID for v in s.vehicles)]
    return (times[0], times[-1]) if times else None


def playback_routes(sc: Scenario, road: RoadGeometry, path: Path) -> Path:
    """The run's vehicle types and route, without its traffic flows."""
    root = ET.fromstring(routes_xml(sc, road))
    for el in [e for e in root if e.tag not in ("vType", "route")]:
        root.remove(el)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path


def play_fcd(
    sc: Scenario,
    road: RoadGeometry,
    steps: list[FcdStep],
    out_dir: Path,
    *,
    backend: str,
    delay_ms: float,
    overlay: GuiOverlay,
    label_at: Callable[[float], str] = lambda t_rel_s: "",
) -> None:
    """Play ``steps`` in sumo-gui; SUMO's own outputs (its ``fcd.xml`` too) go to ``out_dir``."""
    routes = playback_routes(sc, road, Path(out_dir) / "playback.rou.xml")
    av_span = av_times(steps)
    with Sim(
        sc,
        road=road,
        routes=routes,
        outputs=SimOutputs.in_dir(Path(out_dir)),
        seed=0,
        backend=backend,
        gui=True,
        delay_ms=delay_ms,
    ) as sim:
        types = sim.vehicle_types()
        on_road: set[str] = set()
        for st in steps:
            sim.run_until(st.time_s)  # one FCD timestep per step: normally nothing to do
            ids = {v.vid for v in st.vehicles}
            for vid in on_road - ids:
                sim.remove(vid)
            on_road &= ids
            for v in st.vehicles:
                if v.vid not in on_road:
                    base = v.vtype.split("@", 1)[0]  # TraCI setters record per-vehicle copies "type@id"
                    sim.add_placed(v.vid, base if base in types else HUMAN_TYPE)
                    on_road.add(v.vid)
                sim.place(v.vid, v.x_m, v.y_m, angle_deg=v.angle_deg)
            sim.step()
            on_road &= sim.present()  # SUMO drops a vehicle at its route's end
            for v in st.vehicles:
                if v.vid in on_road:
                    sim.report_speed(v.vid, v.speed_mps, v.accel_mps2)
            av = next((v for v in st.vehicles if v.vid == AV_ID), None)
            if av is None or av_span is None:
                overlay.draw(sim, Frame(t_rel_s=None, av_xy=None))
            else:
                t_rel = round(st.time_s - av_span[0], 6)
                overlay.draw(sim, Frame(t_rel_s=t_rel, av_xy=(av.x_m, av.y_m), label=label_at(t_rel)))
    sim.check_outputs()
