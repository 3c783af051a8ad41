"""The SUMO adapter: the only module that talks to SUMO (libsumo or traci).

It starts SUMO with the run's outputs, inserts the AV/FV/RV, reads every vehicle
in the AV's sensing range through a context subscription each step, and moves the
AV with ``moveToXY(keepRoute=2)``; it also holds the few sumo-gui primitives the
drawing and the FCD playback use, so that nothing else touches libsumo or traci.
docs/sumo-notes.md has the SUMO facts behind each call.
"""

from __future__ import annotations

import errno
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controller.config import Scenario
from controller.domain.ids import AV_ID, FV_ID, RV_ID
from controller.domain.road import RoadGeometry
from controller.domain.state import Command, Lane, Neighbour, Phase, VehicleState
from controller.errors import InputError, SimulationError
from controller.sumo.demand import AV_SUMO_TYPE, AV_TYPE, HUMAN_TYPE, ROUTE_ID, route_ids
from controller.sumo.display import require_display
from controller.sumo.process import SHUTDOWN_TIMEOUT_S, SumoProcess
from controller.sumo.tools import preflight_net, sumo_binary, sumo_errors

GUI_SETTINGS = Path(__file__).resolve().parents[2] / "sumo_net" / "gui-settings.xml"  # the project's view
RGBA = tuple[int, int, int, int]
ROLE_COLORS: dict[str, RGBA] = {AV_ID: (255, 0, 0, 255), FV_ID: (255, 200, 0, 255), RV_ID: (120, 120, 255, 255)}
GUI_VIEW = "View #0"  # sumo-gui's only view
GUI_BACKEND = "traci"  # sumo-gui as a process of its own, ended if it hangs at shutdown (sumo/process.py)


def gui_backend(backend: str | None) -> str:
    """The backend a sumo-gui session runs on: traci, whatever was asked for otherwise."""
    if backend not in (None, GUI_BACKEND):
        raise InputError(
            f"--backend {backend}: sumo-gui runs through {GUI_BACKEND} as a process of its own (inside this "
            f"process it can hang at shutdown beyond reach); leave out --backend"
        )
    return GUI_BACKEND


# SUMO's own output files in a run directory (the controller's own are in controller.run.rundir)
FCD, COLLISIONS, SSM, TRIPINFO, SUMO_LOG = "fcd.xml", "collisions.xml", "ssm.xml", "tripinfo.xml", "sumo.log"


@dataclass(frozen=True)
class SimOutputs:
    """SUMO's own output files of a run."""

    fcd: Path
    collisions: Path
    ssm: Path
    tripinfo: Path
    log: Path

    @classmethod
    def in_dir(cls, run_dir: Path) -> SimOutputs:
        return cls(*(run_dir / n for n in (FCD, COLLISIONS, SSM, TRIPINFO, SUMO_LOG)))

    def cut_short(self) -> list[Path]:
        """The XML outputs that do not end with their root's closing tag. SUMO goes on when a
        write fails (a full disk): it leaves the file cut short and says nothing."""
        roots = {self.fcd: "fcd-export", self.collisions: "collisions", self.ssm: "SSMLog", self.tripinfo: "tripinfos"}
        return [path for path, root in roots.items() if not _ends_with(path, f"</{root}>")]


def _ends_with(path: Path, closing_tag: str) -> bool:
    try:
        with path.open("rb") as fh:
            fh.seek(max(0, path.stat().st_size - 256))
            return fh.read().rstrip().endswith(closing_tag.encode())
    except OSError:
        return False


def _load_backend(name: str) -> Any:
    if name == "libsumo":
        import libsumo

        return libsumo
    if name == "traci":
        import traci

        return traci
    raise SimulationError(f"unknown backend {name!r}")


def heading_to_sumo_angle(heading_rad: float) -> float:
    """Road-frame heading (rad, CCW from +x) to SUMO's navigational degrees (0 = north, CW)."""
    return 90.0 - math.degrees(heading_rad)


def sumo_angle_to_heading(angle_deg: float) -> float:
    return math.radians(90.0 - angle_deg)


class Sim:
    """One SUMO simulation; use as a context manager so SUMO is always closed."""

    def __init__(
        self,
        sc: Scenario,
        *,
        road: RoadGeometry,
        routes: Path,
        outputs: SimOutputs,
        seed: int,
        backend: str = "libsumo",
        gui: bool = False,
        gui_settings: Path | None = GUI_SETTINGS,
        delay_ms: float = 0.0,
        av_lane_change_s: float | None = None,
    ) -> None:
        self.sc = sc
        self.road = road
        self.routes = routes
        self.outputs = outputs
        self.seed = seed
        self.backend_name = backend
        self.gui = gui
        self.gui_settings = gui_settings
        self.delay_ms = delay_ms
        self.av_lane_change_s = av_lane_change_s  # SUMO's continuous lane change (see command_line)
        self.k: Any = None  # libsumo or traci module
        self._c: Any = None  # its constants
        self._vars: list[int] = []
        self._lane_of: dict[str, Lane] = {}
        self._length: dict[str, float] = {}
        self._width: dict[str, float] = {}
        # this step's neighbours by id, with what SUMO reported: a fleet's AVs read the same vehicle
        # in each of their ranges, and its conversion to lane coordinates is the same every time
        self._read: dict[str, tuple[tuple[Any, ...], Neighbour]] = {}
        # (lane, first edge) -> id of the route from that edge to the road end
        # SUMO's distance along its lanes is the distance driven (up to lateral moves) only on
        # straight lanes of their geometric length: elsewhere the AV's speed is handed to SUMO
        self._hand_speed = any(
            p.internal or p.shape is None or len(p.shape.points) > 2 or abs(p.length_m - p.shape.length_m) > 0.01
            for lane in (road.ramp, road.main)
            for p in lane.pieces
        )
        self._routes = {(lane, edges[0]): rid for lane, (rid, edges) in route_ids(road).items()}
        self.time_s = 0.0
        self._options: dict[str, str | None] = {}  # see set_options
        self._extra_args: list[str] = []
        self._pending: dict[str, tuple[float, float]] = {}  # moved vehicle -> (speed, accel) to report after the step
        self._process: SumoProcess | None = None  # traci: SUMO's own process
        self.shutdown_timeout_s = SHUTDOWN_TIMEOUT_S
        self.was_ended = False  # SUMO did not exit after the last step and was killed

    # -- life cycle -------------------------------------------------------------
    def command_line(self) -> list[str]:
        sc, o = self.sc, self.outputs
        cmd = [
            sumo_binary("sumo-gui" if self.gui else "sumo"),
            "--net-file",
            str(sc.net_path),
            "--route-files",
            str(self.routes),
            "--step-length",
            f"{sc.run.step_s:g}",
            "--seed",
            str(self.seed),
            "--collision.action",
            "warn",  # with teleport a moveToXY collision goes undetected
            "--collision.mingap-factor",
            "0",  # physical contact only
            "--collision.check-junctions",
            "true",
            "--collision-output",
            str(o.collisions),
            "--fcd-output",
            str(o.fcd),
            "--fcd-output.acceleration",
            "true",
            "--precision",
            "4",
            "--device.ssm.explicit",
            AV_ID,
            "--device.ssm.measures",
            "TTC DRAC PET",
            "--device.ssm.file",
            str(o.ssm),
            "--device.ssm.range",
            "100",
            "--tripinfo-output",
            str(o.tripinfo),
            "--log",
            str(o.log),
            "--no-step-log",
            "true",
            "--duration-log.disable",
            "true",
            "--time-to-teleport",
            "-1",  # a vehicle stuck at the ramp end waits, it is not beamed away
        ]
        if self.av_lane_change_s is not None:
            # global: every vehicle type without maxSpeedLat changes lanes in this time; the
            # humans' type overrides it with one step (controller.sumo.demand.routes_xml)
            cmd += ["--lanechange.duration", f"{self.av_lane_change_s:g}"]
        if self.gui:
            cmd += ["--start", "--quit-on-end", "--delay", f"{self.delay_ms:g}"]
            if self.gui_settings is not None and self.gui_settings.is_file():
                cmd += ["--gui-settings-file", str(self.gui_settings)]
        return self._with_options(cmd)

    def set_options(self, replace: dict[str, str | None], extra: list[str]) -> Sim:
        """Before :meth:`start`: give options of the command line other values (``None`` drops the
        option and its value) and append ``extra`` arguments (the scenario's ``sumo.options``)."""
        self._options = dict(replace)
        self._extra_args = list(extra)
        return self

    def _with_options(self, cmd: list[str]) -> list[str]:
        if not self._options and not self._extra_args:
            return cmd
        out = list(cmd[:1])
        i = 1
        while i < len(cmd):
            opt = cmd[i]
            takes_value = opt.startswith("--") and i + 1 < len(cmd) and not cmd[i + 1].startswith("--")
            value = cmd[i + 1] if takes_value else None
            key = opt[2:]
            if key in self._options:
                if self._options[key] is not None:
                    out += [opt, str(self._options[key])]
            else:
                out += [opt] if value is None else [opt, value]
            i += 2 if takes_value else 1
        present = set(out)
        out += [a for k, v in self._options.items() if v is not None and f"--{k}" not in present for a in (f"--{k}", v)]
        return out + self._extra_args

    def start(self) -> Sim:
        if self.gui:
            gui_backend(self.backend_name)
            require_display()  # sumo-gui without a display would fail (inside libsumo: kill the Python process)
        self.k = _load_backend(self.backend_name)
        self._c = self.k.constants
        c = self._c
        preflight_net(self.sc.net_path)
        try:
            if self.backend_name == "traci":
                self._process = SumoProcess.start(self.k, self.command_line())
            else:
                self.k.start(self.command_line())
        except Exception as exc:  # libsumo raises TraCIException / FatalTraCIError
            raise SimulationError(f"SUMO failed to start: {sumo_errors(self.outputs.log) or exc}") from None
        self._vars = [
            c.VAR_POSITION,
            c.VAR_ANGLE,
            c.VAR_SPEED,
            c.VAR_ACCELERATION,
            c.VAR_LANE_ID,
            c.VAR_TYPE,
            c.VAR_LANEPOSITION,
        ]
        for lane in self.k.lane.getIDList():  # junction-internal lanes too
            self._lane_of[lane] = self.road.role(lane)
            self.k.lane.setMaxSpeed(lane, self.sc.road.speed_limit_mps)
        self.time_s = float(self.k.simulation.getTime())
        return self

    def close(self) -> None:
        if self.k is None:
            return
        if self._process is not None:
            shutdown = self._process.close(self.k, timeout_s=self.shutdown_timeout_s)
            self.was_ended = shutdown.ended
            note = shutdown.note("sumo-gui" if self.gui else "sumo", self.shutdown_timeout_s)
            if note is not None:  # the run itself is complete: say so, but it is no failure
                print(f"rampctl: warning: {note}", file=sys.stderr)
        else:
            try:
                self.k.close()
            except Exception:  # already closed by SUMO after an error
                pass
        self.k = None
        self._process = None

    def check_outputs(self) -> None:
        """After :meth:`close`: SUMO's output files must be complete (else an OSError, as
        for any file that could not be written); only a warning when SUMO had to be ended."""
        cut = self.outputs.cut_short()
        if not cut:
            return
        if self.was_ended:
            names = ", ".join(p.name for p in cut)
            print(f"rampctl: warning: SUMO's own {names} are cut short (it was ended)", file=sys.stderr)
            return
        raise OSError(errno.EIO, "SUMO could not write all of it (is the disk full?)", str(cut[0]))

    @property
    def process_id(self) -> int | None:
        """SUMO's process id with traci (None with libsumo, where SUMO runs in this process)."""
        return None if self._process is None else self._process.proc.pid

    def __enter__(self) -> Sim:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- stepping -----------------------------------------------------------------
    def step(self) -> None:
        try:
            self.k.simulationStep()
        except Exception as exc:
            raise SimulationError(
                f"SUMO step failed at t={self.time_s:.2f} s: {sumo_errors(self.outputs.log) or exc}"
            ) from None
        self.time_s = float(self.k.simulation.getTime())
        self._read.clear()

    def run_until(self, t_s: float) -> None:
        while self.time_s < t_s - 1e-9:
            self.step()

    # -- placing vehicles --------------------------------------------------------------
    def clear_zone(self, *, lane: Lane, x_m: float, ahead_m: float, behind_m: float) -> list[str]:
        """Remove background vehicles on ``lane`` whose front bumpers lie within
        [x_m - length - behind_m, x_m + length + ahead_m] of a front bumper to be placed at
        ``x_m``; returns their ids. SUMO refuses an insertion that leaves a follower
        less than its safe gap, hence the longer reach behind (measured: without it SUMO
        refused the FV in 18 of 930 paper-sweep runs even after :meth:`clear_unsafe`)."""
        removed = []
        length = self.sc.vehicle.length_m
        for vid in self.k.vehicle.getIDList():
            if self._lane_of.get(self.k.vehicle.getLaneID(vid)) != lane:
                continue
            x = self._station(vid)
            if x_m - length - behind_m <= x <= x_m + length + ahead_m:
                self.k.vehicle.remove(vid)
                removed.append(vid)
        return removed

    def clear_unsafe(self, *, lane: Lane, x_m: float, speed_mps: float, vtype: str = HUMAN_TYPE) -> list[str]:
        """Remove background vehicles on ``lane`` that leave a vehicle of ``vtype`` placed at
        ``x_m`` with ``speed_mps`` less than SUMO's secure gap, ahead (a slow leader) or
        behind (a fast follower): SUMO refuses such an insertion. A follower is taken where it
        will be after the step's moves, when SUMO checks the insertion (a leader where it is:
        the smaller gap). Returns their ids."""
        k, t = self.k.vehicle, self.k.vehicletype
        length = self.sc.vehicle.length_m

        def secure_gap_m(v: float, tau: float, decel: float, v_lead: float, decel_lead: float) -> float:
            # SUMO's MSCFModel::getSecureGap: own brake gap (with headway) minus the leader's
            return max(0.0, v * tau + v * v / (2.0 * decel) - v_lead * v_lead / (2.0 * decel_lead))

        tau, decel, min_gap = (float(f(vtype)) for f in (t.getTau, t.getDecel, t.getMinGap))
        removed = []
        for vid in k.getIDList():
            if self._lane_of.get(k.getLaneID(vid)) != lane:
                continue
            x, v = self._station(vid), float(k.getSpeed(vid))
            if x > x_m:  # a leader: our gap to its rear
                need = secure_gap_m(speed_mps, tau, decel, v, float(k.getDecel(vid))) + min_gap
                unsafe = x - float(k.getLength(vid)) - x_m < need
            else:  # a follower: its gap to our rear, where it will be after this step's moves
                need = secure_gap_m(v, float(k.getTau(vid)), float(k.getDecel(vid)), speed_mps, decel)
                unsafe = x_m - length - (x + v * self.sc.run.step_s) < need + float(k.getMinGap(vid))
            if unsafe:
                k.remove(vid)
                removed.append(vid)
        return removed

    def add_vehicle(
        self, vid: str, *, lane: Lane, x_m: float, speed_mps: float, vtype: str = HUMAN_TYPE, color: RGBA | None = None
    ) -> None:
        """Insert a vehicle with its front bumper at station ``x_m`` on ``lane``, on whichever
        of the lane's edges holds ``x_m``."""
        piece = self.road.lane(lane).piece_at(x_m)
        if piece is None:
            raise SimulationError(f"cannot place {vid} at x={x_m:g} m: not on the {lane.name.lower()} lane")
        try:
            self.k.vehicle.add(
                vid,
                self._route_from(lane, piece.edge_id),
                typeID=vtype,
                depart="now",
                departLane=str(piece.index),
                departPos=f"{self.road.lane_pos(piece, x_m):.6f}",
                departSpeed=f"{speed_mps:.6f}",
            )
        except Exception as exc:  # libsumo/traci TraCIException: SUMO refused the vehicle outright
            raise SimulationError(f"SUMO refused to add {vid}: {exc}") from None
        color = ROLE_COLORS.get(vid) if color is None else color
        if color is not None:
            self.k.vehicle.setColor(vid, color)

    def _route_from(self, lane: Lane, edge_id: str) -> str:
        """A route along ``lane``'s road from ``edge_id`` to the road end (added at first use
        beyond the first edge)."""
        if (lane, edge_id) not in self._routes:
            rid, edges = route_ids(self.road)[lane]
            self._routes[lane, edge_id] = f"{rid}@{edge_id}"
            self.k.route.add(self._routes[lane, edge_id], list(edges[edges.index(edge_id) :]))
        return self._routes[lane, edge_id]

    def add_av(self, state: VehicleState, *, sumo_drives: bool) -> None:
        """Insert the AV; an externally driven AV is detached from SUMO's models
        (speed mode 0, lane-change mode 0: docs/sumo-notes.md)."""
        self.add_vehicle(
            AV_ID,
            lane=Lane.RAMP,
            x_m=state.x_m,
            speed_mps=state.speed_mps,
            vtype=AV_SUMO_TYPE if sumo_drives else AV_TYPE,
        )
        self.take_control(AV_ID, sumo_drives=sumo_drives)
        # moveToXY right after add forces the insertion at the next step; a SUMO-driven AV
        # is handed back to SUMO's models simply by not moving it again
        start = Command(state.x_m, state.y_m, state.heading_rad, state.speed_mps, 0.0, Phase.RAMP)
        self.move_vehicle(AV_ID, start, hand_speed=not sumo_drives)

    def hold_lane(self, vid: str, hold: bool) -> None:
        """Forbid (or restore) SUMO's lane changing for a background vehicle."""
        # 0: no lane changes at all; 1621: SUMO's default mode
        self.k.vehicle.setLaneChangeMode(vid, 0 if hold else 1621)

    def brake(self, vid: str, *, decel_mps2: float, to_speed_mps: float) -> None:
        """Brake a background vehicle at ``decel_mps2`` down to ``to_speed_mps`` (slowDown);
        SUMO's car following drives it again afterwards. Its decel (and emergency decel,
        if lower) is raised first: TraCI speed changes respect the vehicle's limits."""
        k = self.k.vehicle
        v = float(k.getSpeed(vid))
        if v <= to_speed_mps:
            return
        k.setDecel(vid, max(decel_mps2, float(k.getDecel(vid))))
        k.setEmergencyDecel(vid, max(decel_mps2, float(k.getEmergencyDecel(vid))))
        k.slowDown(vid, to_speed_mps, (v - to_speed_mps) / decel_mps2)

    def push(self, vid: str, *, accel_mps2: float, speed_mps: float, headway_s: float) -> None:
        """Make a background vehicle accelerate at ``accel_mps2`` toward ``speed_mps``, above
        the speed limit if need be (its speed factor is raised), and follow at ``headway_s``
        (SUMO's tau: a tailgater). SUMO's safe speed still keeps it from driving into a
        leader on its own lane."""
        k = self.k.vehicle
        k.setAccel(vid, accel_mps2)
        k.setTau(vid, headway_s)
        k.setSpeedFactor(vid, max(float(k.getSpeedFactor(vid)), speed_mps / self.sc.road.speed_limit_mps))
        k.setSpeed(vid, speed_mps)

    def copy_vtype(self, src: str, dst: str, *, tau_s: float) -> None:
        """A copy of vehicle type ``src`` with headway ``tau_s`` (SUMO refuses to insert a
        vehicle closer than its safe gap, which grows with tau)."""
        self.k.vehicletype.copy(src, dst)
        self.k.vehicletype.setTau(dst, tau_s)

    def hold_speed(self, vid: str, speed_mps: float) -> None:
        """Keep a background vehicle at ``speed_mps`` (setSpeed; its safe speed still applies)."""
        self.k.vehicle.setSpeed(vid, speed_mps)

    def front_x(self, vid: str) -> float | None:
        """Station of a vehicle's front bumper now; None when it is not (or no longer) on the road."""
        if vid not in self.k.vehicle.getIDList():
            return None
        return self._station(vid)

    def _station(self, vid: str) -> float:
        k = self.k.vehicle
        x, y = k.getPosition(vid)
        return self.road.to_lane(k.getLaneID(vid), float(k.getLanePosition(vid)), float(x), float(y), 0.0).s_m

    def subscribe(self, vids: list[str]) -> None:
        """Subscribe to the AV's surroundings and to the named vehicles (FV, RV)."""
        self.subscribe_around(AV_ID, vids)

    def subscribe_around(self, vid: str, others: Sequence[str] = ()) -> None:
        """Subscribe to a controlled vehicle's surroundings (within ``run.sensing_range_m``), to
        the vehicle itself and to the named ``others``; the results are available at once."""
        r = self.sc.run.sensing_range_m
        self.k.vehicle.subscribeContext(vid, self._c.CMD_GET_VEHICLE_VARIABLE, r, self._vars)
        for v in [vid, *others]:
            self.k.vehicle.subscribe(v, self._vars)

    def present(self) -> set[str]:
        return set(self.k.vehicle.getIDList())

    # -- reading and moving -----------------------------------------------------------
    def _neighbour(self, vid: str, vals: dict[int, Any]) -> Neighbour:
        c = self._c
        reported = tuple(vals[v] for v in self._vars)
        known = self._read.get(vid)
        if known is not None and known[0] == reported:
            return known[1]
        vtype = vals[c.VAR_TYPE]
        if vtype not in self._length:
            self._length[vtype] = float(self.k.vehicletype.getLength(vtype))
            self._width[vtype] = float(self.k.vehicletype.getWidth(vtype))
        x, y = vals[c.VAR_POSITION]
        lane_id = vals[c.VAR_LANE_ID]
        heading = sumo_angle_to_heading(vals[c.VAR_ANGLE])
        p = self.road.to_lane(lane_id, float(vals[c.VAR_LANEPOSITION]), float(x), float(y), heading)
        st = VehicleState(
            x_m=p.s_m,
            y_m=p.d_m,
            heading_rad=p.heading_rad,
            speed_mps=float(vals[c.VAR_SPEED]),
            accel_mps2=float(vals[c.VAR_ACCELERATION]),
        )
        nb = Neighbour(
            vid=vid,
            lane=self._lane_of.get(lane_id, Lane.OTHER),
            state=st,
            length_m=self._length[vtype],
            width_m=self._width[vtype],
        )
        self._read[vid] = (reported, nb)
        return nb

    def read(self, vid: str) -> Neighbour | None:
        """Subscribed state of ``vid`` after the last step (None once it has left)."""
        vals = self.k.vehicle.getSubscriptionResults(vid)
        if not vals:
            return None
        return self._neighbour(vid, vals)

    def read_av(self) -> Neighbour | None:
        """The AV after the last step (see :meth:`read_controlled`)."""
        return self.read_controlled(AV_ID)

    def read_controlled(self, vid: str) -> Neighbour | None:
        """A controlled vehicle after the last step, with its speed and acceleration as SUMO
        reports them now: subscriptions (and FCD) are taken at the end of the step, before
        :meth:`report_vehicle_speed` corrects the displacement-derived speed."""
        av = self.read(vid)
        if av is None:
            return None
        st = av.state
        fresh = VehicleState(
            x_m=st.x_m,
            y_m=st.y_m,
            heading_rad=st.heading_rad,
            speed_mps=float(self.k.vehicle.getSpeed(vid)),
            accel_mps2=float(self.k.vehicle.getAcceleration(vid)),
        )
        return Neighbour(vid=vid, lane=av.lane, state=fresh, length_m=av.length_m, width_m=av.width_m)

    def surroundings(self) -> tuple[Neighbour, ...]:
        return self.surroundings_of(AV_ID)

    def surroundings_of(self, vid: str) -> tuple[Neighbour, ...]:
        """Every vehicle within the sensing range of ``vid`` (subscribed by :meth:`subscribe_around`)."""
        ctx = self.k.vehicle.getContextSubscriptionResults(vid) or {}
        return tuple(self._neighbour(v, vals) for v, vals in sorted(ctx.items()) if v != vid)

    def move_av(self, cmd: Command) -> None:
        self.move_vehicle(AV_ID, cmd)

    def move_vehicle(self, vid: str, cmd: Command, *, hand_speed: bool = True) -> None:
        """Move a controlled vehicle to the command's pose, given in lane coordinates
        (moveToXY), at the command's speed; the speed is reported after the step.

        Without the speed SUMO derives one from the distance along its lanes between the old
        and the new position, which is not the distance driven where lanes of one edge differ
        in geometric length (a curve), where a junction-internal lane is longer than its shape
        (a lane drop through a junction) or when the move crosses lanes: the speed spike of a
        moveToXY vehicle (docs/sumo-notes.md). With setSpeed in the same step SUMO keeps the
        given speed for the step, so FCD, SSM and the followers see the vehicle's real speed.
        On a net of straight lanes without internal links (the paper's) SUMO's own speed is
        the driven one but for lateral moves, and it is left to SUMO (the results stay as
        they were). ``hand_speed=False``: placed only (a SUMO-driven AV's insertion, where a
        speed set would hold it for good)."""
        x, y, heading = self.road.to_world(cmd.x_m, cmd.y_m, cmd.heading_rad)
        if self._hand_speed and hand_speed:
            self.k.vehicle.setSpeed(vid, cmd.speed_mps)
        self.place(vid, x, y, angle_deg=heading_to_sumo_angle(heading))
        self._pending[vid] = (cmd.speed_mps, cmd.accel_mps2)

    def report_av_speed(self) -> None:
        """After the step: make SUMO report the commanded speed (its own is derived from the
        displacement along the route and ignores the lateral part)."""
        self.report_vehicle_speed(AV_ID)

    def report_vehicle_speed(self, vid: str) -> None:
        """After the step: the speed and acceleration commanded by the last :meth:`move_vehicle`."""
        self.report_speed(vid, *self._pending.pop(vid))

    def av_collisions(self) -> list[tuple[str, str, str]]:
        """SUMO's collisions this step involving the AV: (collider, victim, type)."""
        return self.collisions_involving({AV_ID})

    def collisions_involving(self, vids: set[str]) -> list[tuple[str, str, str]]:
        """SUMO's collisions this step involving any of ``vids``: (collider, victim, type)."""
        out = []
        for col in self.k.simulation.getCollisions():
            if col.collider in vids or col.victim in vids:
                out.append((col.collider, col.victim, col.type))
        return out

    # -- vehicles SUMO inserts from flows (the traffic experiment's fleet) ----------------------
    def take_control(self, vid: str, *, sumo_drives: bool) -> None:
        """Detach an externally driven vehicle from SUMO's models (speed mode 0, lane-change
        mode 0: docs/sumo-notes.md); a SUMO-driven one gets the AV's desired speed as its maximum."""
        if sumo_drives:
            self.k.vehicle.setMaxSpeed(vid, self.sc.av.desired_speed_mps)
        else:
            self.k.vehicle.setSpeedMode(vid, 0)
            self.k.vehicle.setLaneChangeMode(vid, 0)

    def release(self, vid: str) -> None:
        """Hand a controlled vehicle back to SUMO's car following (default speed and lane-change modes)."""
        self._pending.pop(vid, None)
        if self._hand_speed:  # the speed move_vehicle set holds until released
            self.k.vehicle.setSpeed(vid, -1.0)
        self.k.vehicle.setSpeedMode(vid, 31)
        self.k.vehicle.setLaneChangeMode(vid, 1621)

    def lane_id(self, vid: str) -> str:
        """The SUMO lane ``vid`` is on now."""
        return str(self.k.vehicle.getLaneID(vid))

    def departed(self) -> list[str]:
        """Vehicles SUMO inserted during the last step."""
        return list(self.k.simulation.getDepartedIDList())

    # -- sumo-gui: the view and shapes (gui.overlay), FCD playback (gui.fcd_play) -------
    # The view, texts and polylines take lane coordinates (what the overlay draws).
    def _world(self, x_m: float, y_m: float) -> tuple[float, float]:
        x, y, _ = self.road.to_world(x_m, y_m, 0.0)
        return x, y

    def set_view(self, x0_m: float, y0_m: float, x1_m: float, y1_m: float) -> None:
        """Show this road rectangle (its bounding box on a curve); sumo-gui fits it to the canvas."""
        corners = [self._world(x, y) for x in (x0_m, x1_m) for y in (y0_m, y1_m)]
        xs, ys = [c[0] for c in corners], [c[1] for c in corners]
        self.k.gui.setBoundary(GUI_VIEW, min(xs), min(ys), max(xs), max(ys))

    def centre_view(self, x_m: float, y_m: float) -> None:
        """Move the view's centre, keeping the zoom."""
        self.k.gui.setOffset(GUI_VIEW, *self._world(x_m, y_m))

    def screenshot(self, path: Path, width_px: int, height_px: int) -> None:
        """Ask for a picture of the view; sumo-gui writes it during the next step."""
        self.k.gui.screenshot(GUI_VIEW, str(path), width_px, height_px)

    def add_text(self, pid: str, x_m: float, y_m: float, *, layer: int) -> None:
        """A transparent point of interest that shows only its text (see :meth:`set_text`)."""
        self.k.poi.add(pid, *self._world(x_m, y_m), (0, 0, 0, 0), "", layer)

    def move_text(self, pid: str, x_m: float, y_m: float) -> None:
        self.k.poi.setPosition(pid, *self._world(x_m, y_m))

    def set_text(self, pid: str, text: str) -> None:
        self.k.poi.setParameter(pid, "PARAM_TEXT", text)

    def add_polyline(
        self, pid: str, points: list[tuple[float, float]], *, color: RGBA, kind: str, layer: int, width_m: float
    ) -> None:
        """An open polyline of ``width_m`` drawn above the road (invisible to the vehicles)."""
        self.k.polygon.add(pid, [self._world(x, y) for x, y in points], color, False, kind, layer, width_m)

    def remove_shape(self, pid: str) -> None:
        self.k.polygon.remove(pid)

    def vehicle_types(self) -> set[str]:
        return set(self.k.vehicletype.getIDList())

    def add_placed(self, vid: str, vtype: str) -> None:
        """A vehicle to be positioned by :meth:`place` (inserted at the next step)."""
        self.k.vehicle.add(vid, ROUTE_ID, typeID=vtype, depart="now")
        if vid in ROLE_COLORS:
            self.k.vehicle.setColor(vid, ROLE_COLORS[vid])

    def remove(self, vid: str) -> None:
        self.k.vehicle.remove(vid)

    def withdraw(self, vids: list[str]) -> None:
        """Take vehicles out whether they are on the road or still waiting to be inserted."""
        known = self.present() | set(self.k.simulation.getPendingVehicles())
        for vid in vids:
            if vid in known:
                self.k.vehicle.remove(vid)

    def withdraw_waiting(self) -> list[str]:
        """Remove every vehicle still waiting to be inserted; returns their ids. While one
        waits, SUMO tries no other insertion on its edge in a step (``--eager-insert false``)."""
        waiting = list(self.k.simulation.getPendingVehicles())
        for vid in waiting:
            self.k.vehicle.remove(vid)
        return waiting

    def place(self, vid: str, x_m: float, y_m: float, *, angle_deg: float) -> None:
        """Put ``vid``'s front bumper at (x, y) with SUMO's navigational angle (moveToXY, keepRoute=2)."""
        self.k.vehicle.moveToXY(vid, "", -1, x_m, y_m, angle=angle_deg, keepRoute=2)

    def report_speed(self, vid: str, speed_mps: float, accel_mps2: float) -> None:
        """After a step: the speed and acceleration SUMO reports (and writes to FCD) for ``vid``."""
        self.k.vehicle.setPreviousSpeed(vid, speed_mps, accel_mps2)
