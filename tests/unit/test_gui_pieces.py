"""The replay's pieces without SUMO: path comparison, the display check, and the sumo-gui
overlay drawn on a fake canvas (the command itself under Xvfb: tests/sumo/test_replay.py)."""

from __future__ import annotations

import inspect
import socket
from pathlib import Path

import pandas as pd
import pytest

from controller.gui.overlay import SIZING_STEPS, Canvas, Frame, GuiOverlay, Shot, format_label
from controller.gui.replay import compare_paths
from controller.sumo.display import display_problem
from controller.sumo.sim import Sim

RGBA = tuple[int, int, int, int]


def _free_display() -> str:
    n = next(n for n in range(150, 400) if not Path(f"/tmp/.X11-unix/X{n}").exists())
    return f":{n}"


def test_compare_paths_reports_largest_deviation():
    rec = pd.DataFrame({"t_rel_s": [0.0, 0.1, 0.2], "x_m": [0.0, 2.0, 4.0], "y_m": [-3.5, -3.5, -3.4]})
    same = compare_paths(rec, rec.copy(), keys=("t_rel_s",), tol_m=1e-6)
    assert same.matches and same.max_dev_m == 0.0 and "matches" in same.describe()
    moved = rec.assign(y_m=rec["y_m"] + [0.0, 0.3, 0.4])
    diff = compare_paths(rec, moved, keys=("t_rel_s",), tol_m=1e-6)
    assert not diff.matches and diff.max_dev_m == pytest.approx(0.4)
    assert "0.400 m at t_rel_s=0.2" in diff.describe()
    short = compare_paths(rec, rec.iloc[:2], keys=("t_rel_s",), tol_m=1e-6)
    assert not short.matches and "2 rows in common of 3 recorded and 2 replayed" in short.describe()


def test_display_problem_names_the_cause(tmp_path):
    assert display_problem({}) == "DISPLAY is not set"
    assert "not of the form" in display_problem({"DISPLAY": "nonsense"})
    assert "no X server" in display_problem({"DISPLAY": _free_display()})
    sock_path = tmp_path / "org.xquartz:0"  # macOS form: the socket path itself
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as server:
        server.bind(str(sock_path))
        server.listen(1)
        assert display_problem({"DISPLAY": str(sock_path)}) is None


class FakeCanvas:
    """A :class:`~controller.gui.overlay.Canvas` that records every call of :class:`GuiOverlay`
    (``calls``: (method, *args)) and keeps the polylines on screen (``polygons``: id -> points)."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []
        self.polygons: dict[str, list[tuple[float, float]]] = {}
        self.texts: dict[str, str] = {}

    def set_view(self, x0_m: float, y0_m: float, x1_m: float, y1_m: float) -> None:
        self.calls.append(("set_view", x0_m, y0_m, x1_m, y1_m))

    def centre_view(self, x_m: float, y_m: float) -> None:
        self.calls.append(("centre_view", x_m, y_m))

    def screenshot(self, path: Path, width_px: int, height_px: int) -> None:
        self.calls.append(("screenshot", path, width_px, height_px))

    def add_text(self, pid: str, x_m: float, y_m: float, *, layer: int) -> None:
        assert pid not in self.texts, f"text {pid} added twice"
        self.calls.append(("add_text", pid, x_m, y_m))
        self.texts[pid] = ""

    def move_text(self, pid: str, x_m: float, y_m: float) -> None:
        assert pid in self.texts, f"text {pid} moved before it was added"
        self.calls.append(("move_text", pid, x_m, y_m))

    def set_text(self, pid: str, text: str) -> None:
        assert pid in self.texts, f"text {pid} set before it was added"
        self.calls.append(("set_text", pid, text))
        self.texts[pid] = text

    def add_polyline(
        self, pid: str, points: list[tuple[float, float]], *, color: RGBA, kind: str, layer: int, width_m: float
    ) -> None:
        assert pid not in self.polygons, f"shape {pid} added twice"  # SUMO refuses a second shape of one id
        self.calls.append(("add_polyline", pid, points))
        self.polygons[pid] = points

    def remove_shape(self, pid: str) -> None:
        assert pid in self.polygons, f"shape {pid} removed but not on screen"
        self.calls.append(("remove_shape", pid))
        del self.polygons[pid]


def _params(fn) -> list[tuple[str, inspect._ParameterKind]]:
    return [(p.name, p.kind) for p in inspect.signature(fn).parameters.values()]


def test_the_fake_canvas_and_sim_implement_the_canvas_protocol():
    members = [n for n, v in vars(Canvas).items() if inspect.isfunction(v) and not n.startswith("_")]
    assert len(members) == 8
    for name in members:
        for cls in (Sim, FakeCanvas):
            assert _params(getattr(cls, name)) == _params(getattr(Canvas, name)), (cls.__name__, name)


def _plan(paper, road, x_m: float):
    from controller.domain.state import VehicleState
    from controller.planning.arrow_cluster import ArrowClusterPlanner, PlanRequest

    planner = ArrowClusterPlanner(paper.planner, paper.vehicle)
    start = VehicleState(x_m=x_m, y_m=road.ramp_lane_y_m, heading_rad=0.0, speed_mps=23.0)
    plan = planner.plan(
        PlanRequest(
            start,
            y_target_m=road.main_lane_y_m,
            x_limit_m=road.ramp_length_m,
            obstacles=[],
            desired_speed_mps=paper.av.desired_speed_mps,
        )
    )
    assert plan.ok
    return plan


def test_overlay_draws_plans_and_times_the_shot(paper, paper_road, tmp_path):
    canvas = FakeCanvas()
    shot = Shot(path=tmp_path / "s.png", t_rel_s=1.5, width_px=800, height_px=300)
    ov = GuiOverlay(step_s=0.1, view_y_m=-1.75, shot=shot, sizing_file=tmp_path / "sizing.png")
    first, second = _plan(paper, paper_road, 60.0), _plan(paper, paper_road, 62.0)
    m = paper.planner.num_d
    for i in range(20):
        plan = first if i < 5 else second
        ov.draw(
            canvas,
            Frame(
                t_rel_s=round(0.1 * i, 6),
                av_xy=(60.0 + 2 * i, -3.5),
                label=format_label("lane_change", c_av_s=0.2, plan=plan),
                plan=plan,
                show_candidates=i < 10,
            ),
        )
        if i in (4, 5):  # one polygon per end distance (candidates) and the chosen one
            assert len(canvas.polygons) == m + 1
            assert canvas.polygons["rampctl.chosen"][0][0] == pytest.approx(60.0 if i == 4 else 62.0)
    assert list(canvas.polygons) == ["rampctl.chosen"]  # after the manoeuvre only the chosen path stays
    shots = [(i, c[1]) for i, c in enumerate(canvas.calls) if c[0] == "screenshot"]
    assert [Path(f) for _, f in shots] == [tmp_path / "sizing.png"] * SIZING_STEPS + [shot.path]
    # the real shot is asked for after the step at 1.4 s (drawn during the step to 1.5 s)
    draws_before = sum(1 for c in canvas.calls[: shots[-1][0]] if c[0] == "centre_view")
    assert draws_before == 14  # centre_view from the second draw on: draws 1..14, i.e. t = 0.1..1.4
    assert sum(1 for c in canvas.calls if c[0] == "set_view") == 1  # the first draw sets the whole view
