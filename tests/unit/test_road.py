"""The road geometry comes from the net (sumolib), and scenario values must agree with it.

Nets here are the shipped one rewritten as text (no netconvert, no SUMO); the runs on a
net from default netconvert are in tests/sumo/test_road_runs.py.
"""

from __future__ import annotations

import math
import re
import uuid
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from controller.config import load_scenario
from controller.errors import InputError
from controller.sumo.road import read_road, road_for

ROOT = Path(__file__).resolve().parents[2]
NET = ROOT / "sumo_net" / "ramp.net.xml"


def shifted_net(tmp_path: Path, dy_m: float, name: str = "shifted.net.xml") -> Path:
    """The shipped net with every lane moved by ``dy_m`` (what default netconvert does: -1.75)."""

    def shift(m: re.Match[str]) -> str:
        points = [p.split(",") for p in m.group(1).split()]
        return 'shape="' + " ".join(f"{float(x):.2f},{float(y) + dy_m:.2f}" for x, y in points) + '"'

    path = tmp_path / name
    path.write_text(re.sub(r'shape="([^"]*)"', shift, NET.read_text()))
    return path


def scenario(tmp_path: Path, net: Path, road_lines: str = "") -> Path:
    path = tmp_path / "s.toml"
    path.write_text(f'[road]\nnet_file = "{net}"\n{road_lines}')
    return path


def test_the_shipped_net_is_the_paper_road():
    road = read_road(NET)
    assert (road.ramp_length_m, road.main_length_m) == (180.0, 250.0)
    assert (road.ramp_lane_y_m, road.main_lane_y_m, road.lane_line_y_m) == (-3.5, 0.0, -1.75)
    assert (road.ramp.width_m, road.main.width_m) == (3.5, 3.5)
    assert [p.lane_id for p in road.ramp.pieces] == ["E0_0"]
    assert [(p.lane_id, p.index, p.start_x_m, p.end_x_m) for p in road.main.pieces] == [
        ("E0_1", 1, 0.0, 180.0),
        ("E1_0", 0, 180.0, 250.0),
    ]
    assert road.route_edges == ("E0", "E1")
    assert road.main.piece_at(180.0).lane_id == "E0_1" and road.main.piece_at(190.0).lane_id == "E1_0"
    assert road.ramp.piece_at(190.0) is None


def test_default_netconvert_offsets_are_taken_from_the_net(tmp_path):
    road = road_for(load_scenario(scenario(tmp_path, shifted_net(tmp_path, -1.75))))
    # lane coordinates measure from the main lane's own centre line, wherever the net puts it
    assert (road.ramp_lane_y_m, road.main_lane_y_m) == (-3.5, 0.0)
    assert (road.ramp_length_m, road.main_length_m) == (180.0, 250.0)
    assert road.to_world(100.0, -3.5, 0.0) == (100.0, -5.25, 0.0)


@pytest.mark.parametrize(
    "line, said, net",
    [
        ("ramp_length_m = 200.0", "200", "180"),
        ("main_length_m = 300.0", "300", "250"),
        ("lane_width_m = 3.0", "3", "3.5"),
        ("main_lane_y_m = 1.0", "1", "0"),  # lane coordinates: the main lane is at 0 on any net
        ("ramp_lane_y_m = -5.25", "-5.25", "-3.5"),
    ],
)
def test_scenario_values_that_contradict_the_net_are_refused_with_both_numbers(tmp_path, line, said, net):
    sc = load_scenario(scenario(tmp_path, shifted_net(tmp_path, -1.75), line))
    key = line.split()[0]
    with pytest.raises(InputError) as err:
        road_for(sc)
    assert f"road.{key}: the scenario says {said} m but the net" in str(err.value)
    assert f"has {net} m" in str(err.value)


def _edit(tmp_path: Path, old: str, new: str) -> Path:
    text = NET.read_text()
    assert old in text
    path = tmp_path / "edited.net.xml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize(
    "old, new, fragment",
    [
        # the ramp lane turned away from the main lane
        ('shape="0.00,-3.50 180.00,-3.50"', 'shape="-3.50,0.00 -3.50,180.00"', "E0_0 does not run beside"),
        # the ramp lane left of the main lane, against SUMO's lane order
        ('shape="0.00,-3.50 180.00,-3.50"', 'shape="0.00,3.50 180.00,3.50"', "the ramp must be on the right"),
        ('shape="0.00,-3.50 180.00,-3.50"', 'shape="0.00,-5.00 180.00,-5.00"', "not side by side"),
        ('shape="180.00,0.00 250.00,0.00"', 'shape="190.00,0.00 250.00,0.00"', "without gaps"),
        # no lane goes on: no merge
        ('<connection from="E0" to="E1" fromLane="1" toLane="0" dir="s" state="M"/>', "", "found 0 (none)"),
        ('shape="0.00,-3.50 180.00,-3.50"', 'shape="-1.00,1e308 0.00,1e308"', "beyond +-1e+09 m"),  # the fuzzer's
    ],
)
def test_nets_it_cannot_represent_are_refused_naming_the_net_and_why(tmp_path, old, new, fragment):
    net = _edit(tmp_path, old, new)
    with pytest.raises(InputError) as err:
        read_road(net)
    assert str(net) in str(err.value) and fragment in str(err.value)


def test_a_curved_main_lane_is_the_reference_line(tmp_path):
    # the main lane bends after the ramp end: stations run along it, its curvature is the net's
    net = _edit(tmp_path, 'shape="180.00,0.00 250.00,0.00"', 'shape="180.00,0.00 215.00,2.00 250.00,8.00"')
    road = read_road(net)
    bend = math.hypot(35.0, 2.0) + math.hypot(35.0, 6.0)
    assert road.main_length_m == pytest.approx(180.0 + bend, abs=1e-9)
    # the ramp end (180, -3.5) lies on the normal that bisects the bend at (180, 0), tilted back
    half_turn = 0.5 * math.atan2(2.0, 35.0)
    assert road.ramp_length_m == pytest.approx(180.0 - 3.5 * math.tan(half_turn), abs=1e-3)  # normals blend along E0
    assert road.ramp_lane_y_m == pytest.approx(-3.5, abs=1e-12)
    # each bend's turn is shared by the segments beside it
    assert road.curvature_at(100.0) == pytest.approx(half_turn / 180.0) and road.curvature_at(200.0) > 0.0
    assert road.to_world(road.main_length_m, 0.0, 0.0)[:2] == pytest.approx((250.0, 8.0))


def test_the_merge_can_be_named_and_a_wrong_name_is_refused(tmp_path):
    road = read_road(NET, ramp_lane="E0_0", main_lane="E0_1")
    assert road == read_road(NET)
    with pytest.raises(InputError, match="road.ramp_lane: no .* lane 'E9_0'"):
        read_road(NET, ramp_lane="E9_0")
    with pytest.raises(InputError, match="road.ramp_lane E0_1 does not end"):
        read_road(NET, ramp_lane="E0_1", main_lane="E0_0")


@pytest.mark.parametrize("text", ["<net>", "", "not xml at all", '<?xml version="1.0"?><net version="1.20"></net>'])
def test_unreadable_nets_are_input_errors(tmp_path, text):
    net = tmp_path / "bad.net.xml"
    net.write_text(text)
    with pytest.raises(InputError, match=re.escape(str(net))):
        read_road(net)


# -- fuzzing the net reader: a net of any content is a road or one InputError ---------------------
coordinates = st.one_of(st.floats(-1e4, 1e4, allow_nan=False), st.sampled_from([0.0, 180.0, 250.0, -3.5, 1e308]))
shapes = st.lists(st.tuples(coordinates, coordinates), max_size=4).map(
    lambda pts: " ".join(f"{x:.2f},{y:.2f}" for x, y in pts)
)


@st.composite
def net_texts(draw) -> str:
    text = NET.read_text()
    for _ in range(draw(st.integers(0, 3))):
        how = draw(st.sampled_from(["shape", "attribute", "cut", "bytes"]))
        if how == "shape" and (found := re.findall(r'shape="[^"]*"', text)):
            text = text.replace(draw(st.sampled_from(found)), f'shape="{draw(shapes)}"', 1)
        elif how == "attribute":
            name = draw(st.sampled_from(["width", "length", "index", "id", "from", "to", "version"]))
            value = draw(st.one_of(st.sampled_from(["", "-1", "x", "E9", "3.5", "nan"]), st.text(max_size=4)))
            new = f'{name}="{value}"'
            text = re.sub(rf'{name}="[^"]*"', lambda m: new, text, count=1)  # noqa: B023 (used at once)
        elif how == "cut":
            text = text[: draw(st.integers(0, len(text)))]
        elif how == "bytes":
            at = draw(st.integers(0, len(text)))
            text = text[:at] + draw(st.text(max_size=6)) + text[at:]
    return text


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=net_texts())
def test_any_net_file_is_a_road_or_one_input_error(tmp_path, text):
    net = tmp_path / f"fuzzed-{uuid.uuid4().hex}.net.xml"  # a new name: nets are cached per path, time and size
    net.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        road = read_road(net)
    except InputError as exc:
        assert str(exc).startswith(f"road.net_file: {net}: ") and "\n" not in str(exc).strip()
        event("refused")
        return
    event("read")
    assert 0.0 < road.ramp_length_m < road.main_length_m and road.ramp_lane_y_m < road.main_lane_y_m


def test_the_scenario_names_the_merge_by_lane(tmp_path):
    named = road_for(load_scenario(scenario(tmp_path, NET, 'ramp_lane = "E0_0"\nmain_lane = "E0_1"')))
    assert named == read_road(NET)
    with pytest.raises(InputError, match=r"road.main_lane E1_0 is not on the edge of road.ramp_lane E0_0"):
        road_for(load_scenario(scenario(tmp_path, NET, 'ramp_lane = "E0_0"\nmain_lane = "E1_0"')))


def test_station_0_is_where_the_ramp_starts_to_run_beside_the_main_lane():
    """The loop net: the loop and the junction lane after it come before station 0, counted
    back along their length; so does the main road upstream (docs/nets.md)."""
    import sumolib

    net_file = ROOT / "sumo_net" / "nets" / "loop" / "loop.net.xml"
    road = read_road(net_file)
    approach, beside = [p for p in road.ramp.pieces if not p.beside], [p for p in road.ramp.pieces if p.beside]
    assert [p.lane_id for p in approach] == ["ramp_in_0", ":J1_0_0"] and beside[0].lane_id == "merge_0"
    assert beside[0].start_x_m == pytest.approx(0.0, abs=1e-9) and approach[-1].end_x_m == beside[0].start_x_m
    assert road.ramp.start_x_m == pytest.approx(-sum(p.length_m for p in approach), abs=1e-9)
    assert road.main.start_x_m < 0.0 < road.ramp_length_m < road.main_length_m
    x0, y0 = sumolib.net.readNet(str(net_file)).getLane("merge_0").getShape()[0]
    assert road.to_world(0.0, road.ramp_lane_y_m, 0.0)[:2] == pytest.approx((x0, y0), abs=1e-9)
    assert road.av_start_x_m(20.0) == pytest.approx(20.0, abs=1e-9)
