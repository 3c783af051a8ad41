"""The traffic experiment without SUMO: its configuration, the net's layout (read with sumolib),
the demand and the measurement definitions, SUMO's command line, the grid, and the readers."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from controller.config import Scenario, load_scenario
from controller.domain.state import Lane
from controller.errors import InputError
from controller.run.fleet import check_traffic
from controller.sumo.measure import additional_xml, device_options, read_detector, read_meandata, read_trips
from controller.sumo.road import road_for
from controller.sumo.sim import Sim, SimOutputs
from controller.sumo.traffic_demand import arrivals, flow_of, traffic_routes_xml
from controller.sweep.grid import build_grid


@pytest.fixture(scope="module")
def traffic(root: Path) -> Scenario:
    return load_scenario(root / "scenarios" / "traffic.toml")


def test_scenario_and_road_agree(traffic: Scenario) -> None:
    road = road_for(traffic)
    assert (road.ramp.start_x_m, road.ramp_length_m) == (0.0, 180.0)
    assert (road.main.start_x_m, road.main_length_m) == (-500.0, 680.0)
    assert road.route(Lane.MAIN) == ("up", "E0", "E1") and road.route(Lane.RAMP) == ("E0", "E1")
    assert road.route_edges == road.route(Lane.MAIN)
    assert road.main.piece_from(0.0).lane_id == "E0_1" and road.main.piece_at(0.0).lane_id == "up_0"
    assert road.ramp.pieces[0].index == 0 and road.main.pieces[0].index == 0
    check_traffic(traffic, road)


@pytest.mark.parametrize(
    "override, fragment",
    [
        ("road.ramp_length_m=170.0", "road.ramp_length_m: the scenario says 170 m but the net"),
        ("road.main_length_m=250.0", "road.main_length_m: the scenario says 250 m but the net"),
        ("measure.downstream_loop_x_m=700.0", "measure.downstream_loop_x_m: x=700 m is off the main lane"),
        ("measure.ramp_loop_x_m=190.0", "measure.ramp_loop_x_m: x=190 m is off the ramp lane"),
        ("hostile.main_platoon=true", "hostile: the perturbations of the paper experiment"),
    ],
)
def test_traffic_input_errors_name_the_key(traffic: Scenario, override: str, fragment: str) -> None:
    key, _, value = override.partition("=")
    sc = traffic.with_values({key: {"true": True}.get(value, float(value) if value[0].isdigit() else value)})
    with pytest.raises(InputError, match=re.escape(fragment)):
        check_traffic(sc, road_for(sc))


@pytest.mark.parametrize(
    "override, fragment",
    [
        ("run.measure_s=90.0", "run.measure_s: 90 s is not a multiple of measure.bin_s (60 s)"),
        ("run.warmup_s=100.0", "run.warmup_s: 100 s is not a multiple of measure.bin_s (60 s)"),
        ("fleet.av_share=1.5", "fleet.av_share: must be <= 1.0"),
        ("experiment='fleet'", "experiment: must be one of paper, traffic"),
        ("background.car_follow_model='Foo'", "background.car_follow_model: must be one of"),
        ("sumo.options=['--step-length', '0.2']", "sumo.options[0]: --step-length is set by the controller"),
        ("sumo.options=['--collision.action', 'none']", "sumo.options[0]: --collision.action is set by the controller"),
        ("sumo.options=['--seed=3']", "sumo.options[0]: --seed=3 is set by the controller"),
        ("sumo.options=['-c', 'x.sumocfg']", "sumo.options[0]: '-c': write SUMO's long option names"),
        ("sumo.additional_files=['nothere.add.xml']", "sumo.additional_files[0]:"),
        ("tracking.mode='stanley'", "tracking.mode: 'stanley' is for experiment = 'paper'"),
        ("disturbance.kind='dropout'", "disturbance.kind: 'dropout' is for experiment = 'paper'"),
        ("sensing.latency_s=0.2", "sensing.latency_s: 0.2 is for experiment = 'paper'"),
        ("sensing.range_m=50.0", "sensing.range_m: 50.0 is for experiment = 'paper'"),
    ],
)
def test_bad_traffic_config_is_one_line_naming_the_field(root: Path, override: str, fragment: str) -> None:
    with pytest.raises(InputError, match=re.escape(fragment)):
        load_scenario(root / "scenarios" / "traffic.toml", [override])


def test_scenario_options_and_values_pass(root: Path) -> None:
    sc = load_scenario(
        root / "scenarios" / "traffic.toml", ["sumo.options=['--lanechange.duration', '2', '--x', '-1']"]
    )
    assert sc.sumo.options == ("--lanechange.duration", "2", "--x", "-1")


def test_cli_refuses_a_controller_option_with_exit_2(root: Path, tmp_path: Path) -> None:
    out = tmp_path / "never"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "controller.cli",
            "run",
            str(root / "scenarios" / "traffic.toml"),
            "--set",
            "sumo.options=['--step-length','1']",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        cwd=root,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and "sumo.options[0]" in proc.stderr
    assert not out.exists()


def test_arrivals_share_their_traffic_across_shares(traffic: Scenario) -> None:
    """The same seed gives the same arrival times whatever the share; a larger share turns more of the
    same ramp vehicles into AVs; about share x ramp vehicles are AVs."""
    runs = {share: arrivals(traffic.with_values({"fleet.av_share": share}), 7) for share in (0.0, 0.2, 0.5, 1.0)}
    times = {s: [t for t, _, _ in a] for s, a in runs.items()}
    assert all(times[s] == times[0.0] for s in runs)
    origin = {s: [(t, o) for t, _, o in a] for s, a in runs.items()}
    assert all(origin[s] == origin[0.0] for s in runs)
    avs = {s: {t for t, v, _ in a if v.startswith("av.")} for s, a in runs.items()}
    assert avs[0.0] == set() and avs[0.2] <= avs[0.5] <= avs[1.0]
    ramp = [t for t, _, o in runs[1.0] if o == Lane.RAMP]
    assert avs[1.0] == set(ramp)
    n, k = len(ramp), len(avs[0.2])
    assert abs(k - 0.2 * n) < 4 * math.sqrt(n * 0.2 * 0.8)  # binomial
    assert times[0.0] == sorted(times[0.0]) and times[0.0][-1] < traffic.run.warmup_s + traffic.run.measure_s
    # ids count per stream: main.0.., ramp.0.., av.0..
    for prefix in ("main", "ramp", "av"):
        ids = [int(v.split(".")[1]) for _, v, _ in runs[0.5] if v.startswith(prefix + ".")]
        assert sorted(ids) == list(range(len(ids)))
    assert arrivals(traffic, 7) != arrivals(traffic, 8)


def test_poisson_rate_and_uniform_headways(traffic: Scenario) -> None:
    long = traffic.with_values({"run.measure_s": 36000.0, "demand.main_veh_per_h": 1200.0})
    main = np.array([t for t, _, o in arrivals(long, 0) if o == Lane.MAIN])
    assert len(main) / (long.run.warmup_s + long.run.measure_s) * 3600 == pytest.approx(1200.0, rel=0.03)
    gaps = np.diff(main)
    assert gaps.std() / gaps.mean() == pytest.approx(1.0, rel=0.05)  # exponential: cv = 1
    uniform = traffic.with_values({"demand.arrivals": "uniform", "demand.main_veh_per_h": 1200.0})
    t = [t for t, _, o in arrivals(uniform, 0) if o == Lane.MAIN]
    assert t[0] == 0.0 and np.allclose(np.diff(t), 3.0)


def test_routes_hold_the_vtype_distribution_and_the_fleet(traffic: Scenario) -> None:
    sc = traffic.with_values({"background.car_follow_model": "IDM", "background.types": 4})
    root = ET.fromstring(traffic_routes_xml(sc, road_for(sc), seed=3, sumo_drives=False))
    dist = root.find("vTypeDistribution")
    assert dist is not None and dist.get("id") == "human"
    members = dist.findall("vType")
    assert len(members) == 4 and {m.get("carFollowModel") for m in members} == {"IDM"}
    taus = [float(m.get("tau")) for m in members]
    assert taus == sorted(taus) and np.mean(taus) == pytest.approx(sc.background.tau_s, abs=0.01)
    assert sum(float(m.get("probability")) for m in members) == pytest.approx(1.0)
    av = [v for v in root.iter("vehicle") if v.get("id").startswith("av.")]
    assert av and {v.get("type") for v in av} == {"av"} and {v.get("departSpeed") for v in av} == {"22"}
    assert {v.get("route") for v in av} == {"ramp_route"}
    sumo_root = ET.fromstring(traffic_routes_xml(sc, road_for(sc), seed=3, sumo_drives=True))
    assert {v.get("type") for v in sumo_root.iter("vehicle") if v.get("id").startswith("av.")} == {"av_sumo"}
    av_type = next(t for t in root.iter("vType") if t.get("id") == "av")
    assert av_type.get("length") == f"{sc.vehicle.length_m:g}"  # the controlled vehicle's size
    assert flow_of("av.12") == "av" and flow_of("main.3") == "main"


def test_measurement_file_places_every_detector_on_its_lane(traffic: Scenario) -> None:
    root = ET.fromstring(additional_xml(traffic, road_for(traffic)))
    loops = {e.get("id"): (e.get("lane"), float(e.get("pos"))) for e in root.iter("inductionLoop")}
    assert loops == {
        "upstream": ("up_0", 250.0),
        "ramp": ("E0_0", 2.0),
        "merge": ("E1_0", 5.0),
        "downstream": ("E1_0", 400.0),
    }
    e2 = {
        e.get("id"): (e.get("lanes"), float(e.get("pos")), float(e.get("endPos")))
        for e in root.iter("laneAreaDetector")
    }
    assert e2 == {"merge_main": ("E0_1", 0.0, 180.0), "merge_ramp": ("E0_0", 0.0, 180.0)}
    for tag in ("edgeData", "laneData"):
        for e in root.iter(tag):
            assert (float(e.get("begin")), float(e.get("end")), float(e.get("period"))) == (120.0, 720.0, 60.0)


def test_command_line_options_replace_drop_and_append(traffic: Scenario, tmp_path: Path) -> None:
    road = road_for(traffic)
    sim = Sim(traffic, road=road, routes=tmp_path / "r.xml", outputs=SimOutputs.in_dir(tmp_path), seed=1)
    base = sim.command_line()
    assert "--device.ssm.explicit" in base
    sim.set_options({**device_options(traffic), "additional-files": "a.xml"}, ["--lanechange.duration", "2"])
    cmd = sim.command_line()
    assert "--device.ssm.explicit" not in cmd
    assert cmd[cmd.index("--device.ssm.probability") + 1] == "1"
    assert cmd[cmd.index("--device.fcd.period") + 1] == "1"
    assert cmd[cmd.index("--additional-files") + 1] == "a.xml"
    assert cmd[-2:] == ["--lanechange.duration", "2"]
    assert cmd[cmd.index("--time-to-teleport") + 1] == "-1"  # values that look like options survive
    assert cmd.count("--step-length") == 1
    paper = Sim(traffic, road=road, routes=tmp_path / "r.xml", outputs=SimOutputs.in_dir(tmp_path), seed=1)
    paper.set_options({}, [])
    assert paper.command_line() == base  # nothing to change: the paper experiment's exact command line


def test_traffic_grid_has_no_distance_axis(traffic: Scenario) -> None:
    grid = build_grid(traffic)
    assert len(grid.points) == 2 * 3 * 2 * 3
    assert {p.distance_m for p in grid.points} == {0.0}
    assert grid.points[0].run_id == "proposed_s0_demand.main_veh_per_h=600_fleet.av_share=0"
    assert all("_d" not in p.run_id.split("_s")[0] for p in grid.points)


def test_readers_type_numbers_and_survive_missing_files(tmp_path: Path) -> None:
    (tmp_path / "loops.xml").write_text(
        '<detector>\n<interval begin="0.00" end="60.00" id="down" nVehContrib="6" flow="360.00" speed="-1.00"/>\n'
        '<interval begin="60.00" end="120.00" id="down" nVehContrib="4" flow="240.00" speed="NA"/>\n</detector>\n'
    )
    loops = read_detector(tmp_path / "loops.xml")
    assert list(loops["nVehContrib"]) == [6.0, 4.0] and loops["flow"].dtype.kind == "f"
    assert loops["id"].tolist() == ["down", "down"] and math.isnan(loops["speed"].iloc[1])
    (tmp_path / "edges.xml").write_text(
        '<meandata>\n<interval begin="120.00" end="180.00" id="traffic">\n'
        '<edge id="E0" sampledSeconds="209.5" speed="23.19" distance="4747.8" departed="3"/>\n'
        '<edge id="up" sampledSeconds="10" speed="20" distance="100" departed="1"/>\n</interval>\n</meandata>\n'
    )
    edges = read_meandata(tmp_path / "edges.xml")
    assert edges["edge"].tolist() == ["E0", "up"] and edges["distance"].sum() == pytest.approx(4847.8)
    assert edges["begin"].tolist() == [120.0, 120.0]
    (tmp_path / "trips.xml").write_text(
        '<tripinfos>\n<tripinfo id="av.0" depart="1.0" arrival="31.0" timeLoss="0.5" departDelay="0.1" '
        'routeLength="675.4" vType="av">\n<emissions CO2_abs="97719.70" fuel_abs="1"/>\n</tripinfo>\n</tripinfos>\n'
    )
    trips = read_trips(tmp_path / "trips.xml")
    assert trips["CO2_abs"].iloc[0] == pytest.approx(97719.7) and trips["id"].iloc[0] == "av.0"
    for reader in (read_detector, read_meandata, read_trips):
        empty = reader(tmp_path / "none.xml")
        assert empty.empty and all(empty[c].dtype.kind == "f" for c in empty.columns if c not in ("id", "edge"))
