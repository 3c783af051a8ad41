"""The SUMO network: regeneration is byte-identical and the geometry is the paper's."""

from __future__ import annotations

import sumolib

from controller.sumo.netgen import build_net


def test_regenerating_the_net_gives_the_same_file(root, tmp_path):
    out = build_net(root / "sumo_net", output=tmp_path / "ramp.net.xml")
    assert out.read_bytes() == (root / "sumo_net" / "ramp.net.xml").read_bytes()


def test_lane_lengths_widths_and_centres(root):
    net = sumolib.net.readNet(str(root / "sumo_net" / "ramp.net.xml"))
    ramp, main_a, main_b = net.getLane("E0_0"), net.getLane("E0_1"), net.getLane("E1_0")
    assert ramp.getLength() == 180.0
    assert main_a.getLength() + main_b.getLength() == 250.0
    for lane in (ramp, main_a, main_b):
        assert lane.getWidth() == 3.5
    assert {p[1] for p in ramp.getShape()} == {-3.5}
    assert {p[1] for p in main_a.getShape() + main_b.getShape()} == {0.0}
    # the ramp lane ends: only the main lane continues onto E1
    assert [c.getToLane().getID() for c in ramp.getOutgoing()] == []
    assert [c.getToLane().getID() for c in main_a.getOutgoing()] == ["E1_0"]


def test_checked_in_routes_match_the_paper_scenario(root, paper, paper_road):
    from controller.sumo.demand import routes_xml

    assert (root / "sumo_net" / "ramp.rou.xml").read_text() == routes_xml(paper, paper_road)


def test_regenerating_the_traffic_net_gives_the_same_file(root, tmp_path):
    out = build_net(root / "sumo_net" / "traffic", output=tmp_path / "ramp.net.xml")
    assert out.read_bytes() == (root / "sumo_net" / "traffic" / "ramp.net.xml").read_bytes()


def test_traffic_net_is_the_paper_merge_with_500_m_either_side(root):
    net = sumolib.net.readNet(str(root / "sumo_net" / "traffic" / "ramp.net.xml"))
    up, ramp, main, down = (net.getLane(i) for i in ("up_0", "E0_0", "E0_1", "E1_0"))
    assert (up.getLength(), ramp.getLength(), main.getLength(), down.getLength()) == (500.0, 180.0, 180.0, 500.0)
    assert [p[0] for p in up.getShape()] == [-500.0, 0.0] and [p[0] for p in down.getShape()] == [180.0, 680.0]
    assert {p[1] for p in ramp.getShape()} == {-3.5}
    assert {p[1] for lane in (up, main, down) for p in lane.getShape()} == {0.0}
    assert [c.getToLane().getID() for c in up.getOutgoing()] == ["E0_1"]
    assert [c.getToLane().getID() for c in ramp.getOutgoing()] == []  # the lane drop, as in the paper's net
    assert [c.getToLane().getID() for c in main.getOutgoing()] == ["E1_0"]
