"""The shipped nets (scenarios/nets/) and a user's own plain-netconvert net: the proposed
method merges on each, collision-free by the project's judge and SUMO's, ends on the target
lane's centre line as the net draws it (sumolib, not the project's lane coordinates), and
SUMO reports the AV's commanded speed at every step, junctions and curves included."""

from __future__ import annotations

import json
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pandas as pd
import pytest
import sumolib

from controller.cli import main
from controller.sumo.netgen import build_net, shipped_net_dirs
from controller.sumo.road import read_road
from controller.sumo.tools import sumo_binary

NETS = ("lane_drop", "accel_lane", "loop", "osm")


def _run(scenario: Path, out: Path, distance: float, seed: int, *extra: str) -> dict:
    args = ["run", str(scenario), "--distance", str(distance), "--seed", str(seed), "--out", str(out), *extra]
    assert main(args) == 0
    return json.loads((out / "summary.json").read_text())


def _av_rows(fcd: Path) -> list[tuple[float, ET.Element]]:
    return [(float(ts.get("time")), v) for ts in ET.parse(fcd).getroot() for v in ts if v.get("id") == "av"]


def _check_run(out: Path, summary: dict, *, speed_handed: bool = True) -> None:
    assert summary["merged"] is True
    assert summary["collisions"] == 0 and summary["av_caused_collisions"] == 0 and summary["project_collisions"] == 0
    assert not [c for c in ET.parse(out / "collisions.xml").getroot() if "av" in (c.get("collider"), c.get("victim"))]
    rows = _av_rows(out / "fcd.xml")
    net = sumolib.net.readNet(str(out / "ramp.net.xml"), withInternal=True)
    _, last = rows[-1]
    lane = net.getLane(last.get("lane"))
    _, dist = lane.getClosestLanePosAndDist((float(last.get("x")), float(last.get("y"))))
    assert dist <= 0.1, f"the AV ends {dist:.3f} m off the centre line of {lane.getID()}"
    # FCD stamps a step with the time it began; steps.parquet with the time it ended
    steps = pd.read_parquet(out / "steps.parquet").set_index("time_s")["av_speed_mps"]
    reported = {round(t + 0.1, 6): float(v.get("speed")) for t, v in rows}
    common = [t for t in steps.index if t in reported]
    assert len(common) >= len(steps) - 1
    if not speed_handed:  # the paper's road: SUMO's own (derived, clamped) speed, as before (docs/sumo-notes.md)
        return
    assert max(abs(reported[t] - steps[t]) for t in common) <= 1e-4  # FCD's 4 decimals


@pytest.mark.parametrize("name", NETS)
def test_the_proposed_method_merges_on_each_shipped_net(root, tmp_path, name):
    out = tmp_path / name
    summary = _run(root / "scenarios" / "nets" / f"{name}.toml", out, -5.0, 1, "--set", "run.warmup_s=15.0")
    _check_run(out, summary, speed_handed=name != "lane_drop")  # straight, no internal links
    steps = pd.read_parquet(out / "steps.parquet")
    assert steps["av_lane"].iloc[-1] == 1  # the main lane, by the SUMO lane it is on


def test_rebuilding_every_shipped_net_gives_the_same_file(tmp_path):
    for net_dir in shipped_net_dirs():
        shipped = next(net_dir.glob("*.net.xml"))
        assert build_net(net_dir, output=tmp_path / shipped.name).read_bytes() == shipped.read_bytes(), shipped


NODES = """<nodes>
    <node id="a" x="-100" y="40"/> <node id="m" x="250" y="40"/> <node id="n" x="480" y="95"/>
    <node id="z" x="700" y="150"/> <node id="r" x="60" y="-30"/>
</nodes>"""
EDGES = """<edges>
    <edge id="in" from="a" to="m" numLanes="2" speed="30"/>
    <edge id="slip" from="r" to="m" numLanes="1" speed="20"/>
    <edge id="acc" from="m" to="n" numLanes="3" speed="30"/>
    <edge id="out" from="n" to="z" numLanes="2" speed="30"/>
</edges>"""


def test_a_users_plain_netconvert_net_works_by_naming_it(tmp_path):
    """Nodes and edges of one's own (a ramp at an angle into a two-lane road that turns at
    the merge), plain netconvert, and a scenario that names the net and nothing else."""
    (tmp_path / "my.nod.xml").write_text(NODES)
    (tmp_path / "my.edg.xml").write_text(EDGES)
    cmd = [sumo_binary("netconvert"), "-n", "my.nod.xml", "-e", "my.edg.xml", "-o", "my.net.xml"]
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    scenario = tmp_path / "mine.toml"
    scenario.write_text('[road]\nnet_file = "my.net.xml"\n')
    out = tmp_path / "run"
    _check_run(out, _run(scenario, out, 5.0, 2))


def test_the_rv_on_the_loops_approach_is_seen_along_the_ramp(root, tmp_path, capsys):
    """80 m behind the AV the RV stands on the loop's approach, before the junction: it is
    seen by its distance along the ramp, at the ramp lane's offset, and drives on into the
    acceleration lane without a jump. 60 m behind, it would stand inside the junction."""
    loop = root / "scenarios" / "nets" / "loop.toml"
    out = tmp_path / "rv80"
    _run(loop, out, 0.0, 1, "--set", "av.rv_gap_m=80", "--set", "run.warmup_s=15")
    steps = pd.read_parquet(out / "steps.parquet").iloc[:50]
    first_rv = next(v for ts in ET.parse(out / "fcd.xml").getroot() for v in ts if v.get("id") == "rv")
    assert first_rv.get("lane") == "ramp_in_0"
    advance = steps["rv_x_m"].diff().iloc[1:] / 0.1
    assert ((advance - steps["rv_speed_mps"].iloc[1:]).abs() < 0.5).all()  # no jump at the junction
    assert (steps["rv_y_m"] - steps["rv_y_m"].iloc[0]).abs().max() < 0.05
    capsys.readouterr()
    assert main(["run", str(loop), "--set", "av.rv_gap_m=60", "--out", str(tmp_path / "rv60")]) == 2
    assert "inside junction lane :J1_0_0" in capsys.readouterr().err


def test_a_fleet_on_the_loop_net_is_taken_over_beside_the_main_lane(root, tmp_path):
    """The traffic experiment on a net whose ramp begins with a loop: SUMO drives each AV along
    the loop and the junction, the method from the acceleration lane on (never along the
    approach, which lane coordinates beside the main lane do not describe)."""
    out = tmp_path / "fleet"
    road = read_road(root / "sumo_net" / "nets" / "loop" / "loop.net.xml")
    settings = [
        'road.net_file="../sumo_net/nets/loop/loop.net.xml"',
        f"road.ramp_length_m={road.ramp_length_m!r}",  # traffic.toml states its own net's
        f"road.main_length_m={road.main_length_m!r}",
        "measure.merge_loop_x_m=330.0",  # the loop net's ramp ends at 321 m, its road at 527 m
        "measure.downstream_loop_x_m=500.0",
        "measure.fcd_period_s=0.0",
        "run.warmup_s=60.0",
        "run.measure_s=120.0",
    ]
    sets = [a for s in settings for a in ("--set", s)]
    assert main(["run", str(root / "scenarios" / "traffic.toml"), "--seed", "0", "--out", str(out), *sets]) == 0
    avs = pd.read_parquet(out / "avs.parquet").set_index("av_id")
    steps = pd.read_parquet(out / "steps.parquet")
    assert len(avs) >= 3 and avs["merged"].all() and (avs["end_reason"] == "road_end").all()
    assert (avs["collisions"] == 0).all() and len(pd.read_parquet(out / "contacts.parquet")) == 0
    first = steps.groupby("av_id").head(1).set_index("av_id")
    assert (first["av_lane"] == 0).all() and first["av_x_m"].between(0.0, 5.0).all()  # on merge_0, just past 0
    assert set(steps["av_lane"]) == {0, 1}  # the ramp lane, then the main lane: never off the merge's lanes
    trips = {t.get("id"): t for t in ET.parse(out / "tripinfo.xml").getroot() if t.get("id") in avs.index}
    assert set(trips) == set(avs.index)  # every AV handed back at the road end arrives
    for vid, t in trips.items():  # inserted on the loop, taken over later
        assert float(t.get("depart")) < avs.loc[vid, "control_start_s"] - 5.0
    # SUMO reports each AV's commanded speed (handed to it on this net) at every controlled step
    fcd = {
        (v.get("id"), round(float(ts.get("time")) + 0.1, 6)): float(v.get("speed"))
        for ts in ET.parse(out / "fcd.xml").getroot()
        for v in ts
        if v.get("id") in avs.index
    }
    pairs = [(fcd[k], s) for k, s in zip(zip(steps["av_id"], steps["time_s"]), steps["av_speed_mps"]) if k in fcd]
    assert len(pairs) >= len(steps) - len(avs) and max(abs(a - b) for a, b in pairs) <= 1e-4
