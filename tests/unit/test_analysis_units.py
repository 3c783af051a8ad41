"""The analysis metrics and parsers on hand-made data with known answers, the figures command's
refusals and the stored notebooks (no SUMO; the figures of a real sweep: tests/slow/test_analysis.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.choices import choices_table
from analysis.claims import headline_claims
from analysis.metrics import (
    BIMODAL_BC,
    TTC_CAP_S,
    Stats,
    bimodality_coefficient,
    comfort_metrics,
    merge_pet,
    rank_distribution,
    state_ranks,
    ttc_profile,
)
from analysis.notebook_exec import NOTEBOOK_DIR, NOTEBOOKS
from analysis.report import _table, fmt
from analysis.sumo_xml import read_collisions, read_fcd, read_ssm, read_tripinfo
from analysis.traffic import followers
from controller.cli import main


def test_stats_ignore_nan_and_use_sample_std() -> None:
    s = Stats.of([1.0, 2.0, 3.0, math.nan, math.inf])
    assert (s.n, s.mean, s.median, s.min, s.max) == (3, 2.0, 2.0, 1.0, 3.0)
    assert s.std == pytest.approx(1.0)  # ddof=1, as MATLAB's std
    assert Stats.of([]).n == 0 and math.isnan(Stats.of([]).mean)
    assert math.isnan(Stats.of([4.0]).std)


def _steps(run_id: str, method: str, ttc: list[float], **cols: list[float]) -> pd.DataFrame:
    n = len(ttc)
    return pd.DataFrame({"run_id": run_id, "method": method, "t_rel_s": np.arange(n) * 0.1, "ttc_fv_s": ttc, **cols})


def test_ttc_profile_caps_inf_skips_nan_and_aligns_on_the_lane_change() -> None:
    steps = pd.concat([_steps("a", "m", [math.inf, 4.0, 2.0, math.nan]), _steps("b", "m", [6.0, 2.0, math.inf, 1.0])])
    runs = pd.DataFrame({"run_id": ["a", "b"], "method": "m", "status": "ok", "lane_change_start_s": [0.1, 0.2]})
    start = ttc_profile(steps, runs, align="start", step_s=0.1).set_index("t_s")
    assert start.loc[0.0, "ttc_mean_s"] == pytest.approx((TTC_CAP_S + 6.0) / 2)
    assert start.loc[0.0, "ttc_std_s"] == pytest.approx(np.std([TTC_CAP_S, 6.0], ddof=1))
    assert start.loc[0.3, "n_runs"] == 1 and start.loc[0.3, "ttc_mean_s"] == 1.0
    lc = ttc_profile(steps, runs, align="lane_change", step_s=0.1).set_index("t_s")
    # a at its start (0.1 s): 4; b at its start (0.2 s): inf -> cap
    assert lc.loc[0.0, "ttc_mean_s"] == pytest.approx((4.0 + TTC_CAP_S) / 2)
    assert lc.loc[-0.2, "n_runs"] == 1  # only b reaches back 0.2 s before its start


def test_comfort_jerk_lateral_and_the_instant_lane_change() -> None:
    t = np.arange(0, 2.0, 0.1)
    a = np.where(t < 1.0, 0.0, 1.0)  # one step of 1 m/s^2: jerk 10 m/s^3
    y = -3.5 + 0.5 * 2.0 * t**2  # y'' = 2 m/s^2
    smooth = pd.DataFrame(
        {"run_id": "s", "method": "m", "t_rel_s": t, "av_accel_mps2": a, "av_y_m": y, "av_x_m": 40 + 20 * t}
    )
    jump = smooth.assign(run_id="j", av_y_m=np.where(t < 1.0, -3.5, 0.0))
    out = comfort_metrics(pd.concat([smooth, jump]), step_s=0.1).set_index("run_id")
    assert out.loc["s", "peak_jerk_mps3"] == pytest.approx(10.0)
    # v^2 kappa of the driven path: 20^2 / 200 at the vertex of the parabola y = ((x - 40) / 20)^2 - 3.5
    assert out.loc["s", "peak_lat_accel_mps2"] == pytest.approx(2.0, rel=2e-3)
    assert bool(out.loc["j", "lateral_jump"]) and math.isnan(out.loc["j", "peak_lat_accel_mps2"])
    # the step at the road end (SUMO's emergency stop) is not the method's
    spike = smooth.assign(run_id="e", av_accel_mps2=np.r_[a[:-1], 140.0], av_x_m=np.r_[40 + 20 * t[:-1], 250.2])
    assert comfort_metrics(spike, step_s=0.1, road_end_x_m=250.0)["peak_jerk_mps3"].iloc[0] == pytest.approx(10.0)


def _fcd(rows: list[tuple[float, str, float, float, float]]) -> pd.DataFrame:
    df = pd.DataFrame(rows, columns=["t_rel_s", "vehicle_id", "x_m", "speed_mps", "accel_mps2"])
    return df.assign(run_id="r", method="m")


def test_followers_are_the_vehicles_behind_and_their_time_lost() -> None:
    rows = []
    for k in range(31):  # 3 s; analysis starts at 0.5 s
        t = k * 0.1
        rows.append((t, "av", 50.0 + 20.0 * t, 20.0, 0.0))
        v = 20.0 if k < 16 else 10.0  # half its speed from 1.6 s on
        rows.append((t, "behind", 30.0 + 20.0 * t, v, -5.0 if k == 15 else 0.0))
        rows.append((t, "ahead", 80.0 + 20.0 * t, 5.0, -9.0))  # ahead of the AV: not a follower
    f = followers(_fcd(rows), step_s=0.1).set_index("vehicle_id")
    assert list(f.index) == ["behind"]
    # 15 steps (1.6..3.0 s) at half its first-seen speed: 15 * 0.1 * 0.5 s
    assert f.loc["behind", "time_lost_s"] == pytest.approx(0.75)
    assert f.loc["behind", "min_accel_mps2"] == -5.0 and f.loc["behind", "ref_speed_mps"] == 20.0
    assert f.loc["behind", "first_t_rel_s"] == pytest.approx(0.5)


def _per_state(mean: list[list[float]], peak: list[list[float]]) -> pd.DataFrame:
    """trajectory_states.parquet of states s0, s1, ... with quintic, bezier, bspline."""
    parts = [
        pd.DataFrame(
            {
                "state": f"s{i}",
                "method": ["quintic", "bezier", "bspline"],
                "mean_abs_curvature_1pm": m,
                "max_abs_curvature_1pm": p,
            }
        )  # fmt: skip
        for i, (m, p) in enumerate(zip(mean, peak))
    ]
    return pd.concat(parts, ignore_index=True)


def test_state_ranks_and_their_distribution() -> None:
    # s0: clear order; s1: quintic and bezier within 2 % (a tie), bspline lowest
    t = _per_state([[2.0, 3.0, 1.0], [2.0, 2.03, 1.0], [1.0, 3.0, 2.0]], [[5.0, 9.0, 4.0]] * 3)
    r = state_ranks(t, "mean_abs_curvature_1pm")
    got = r.set_index(["state", "method"])
    assert got.loc[("s1", "bezier"), "rank"] == 2 and bool(got.loc[("s1", "bezier"), "tied"])
    assert got.loc[("s0", "bezier"), "rank"] == 3 and not bool(got.loc[("s0", "bezier"), "tied"])
    d = rank_distribution(r)
    assert d.loc["quintic", ["rank_1", "rank_2", "rank_3", "tied"]].tolist() == [1, 2, 0, 1]
    assert d.loc["quintic", "modal_rank"] == 2 and d.loc["bezier", "modal_rank"] == 3
    top = rank_distribution(state_ranks(t, "max_abs_curvature_1pm", descending=True))
    assert top.loc["bezier", "modal_rank"] == 1 and top.loc["bspline", "modal_rank"] == 3


def _runs(method: str, n: int, **cols: float) -> pd.DataFrame:
    return pd.DataFrame({"run_id": [f"{method}{i}" for i in range(n)], "method": method, "status": "ok", **cols})


def test_claims_agree_with_the_papers_own_numbers() -> None:
    dt = [1.12, 1.25, 1.37, 1.22]  # mean 1.24, median 1.235, std ~0.10
    prop = _runs(
        "proposed",
        4,
        collisions=0.0,
        lane_change_start_s=2.0,
        mean_speed_mps=[21.8, 22.7, 22.3, 22.3],
        ttc_at_lane_change_start_s=[math.nan, 3.5, 8.0, 4.0],  # null: inf, never on a collision course
        min_ttc_lane_change_s=[math.nan, 3.2, 5.0, 4.0],
    ).assign(decision_time_s=dt)
    apf = _runs(
        "apf",
        3,
        mean_speed_mps=[17.8, 17.94, 18.08],
        collisions=0.0,
        lane_change_start_s=1.0,
        ttc_at_lane_change_start_s=1.0,
        min_ttc_lane_change_s=1.0,
        decision_time_s=math.nan,
    )
    pet = pd.DataFrame({"run_id": [f"proposed{i}" for i in range(4)], "pet_s": [1.0, 2.0, 1.5, math.inf]})
    traj = _per_state([[2.0, 3.0, 1.0], [2.0, 3.0, 1.0], [1.0, 3.0, 2.0]], [[5.0, 9.0, 4.0]] * 3)
    claims = {c.key: c for c in headline_claims(pd.concat([prop, apf]), traj, pet)}
    assert {k for k, c in claims.items() if c.verdict != "agrees"} == set()
    assert claims["ttc_at_lane_change_start_min_s"].measured == 3.5
    assert claims["ttc_lane_change_min_s"].measured == 3.2 and "1 never on a collision course" in (
        claims["ttc_lane_change_min_s"].basis
    )
    assert claims["decision_time_std"].measured == pytest.approx(np.std(dt, ddof=1))


def test_claims_differ_and_say_when_there_is_no_data() -> None:
    prop = _runs(
        "proposed",
        2,
        collisions=[0.0, 1.0],
        lane_change_start_s=[1.0, math.nan],
        mean_speed_mps=15.0,
        ttc_at_lane_change_start_s=[math.nan, math.nan],
        min_ttc_lane_change_s=[2.0, math.nan],  # the second never started a lane change
        decision_time_s=[2.0, math.nan],
    )
    claims = {c.key: c for c in headline_claims(prop, None)}
    assert claims["collision_runs"].verdict == "differs" and claims["collision_runs"].measured == 1
    assert claims["ttc_lane_change_above_3s_pct"].measured == 0.0
    assert claims["ttc_lane_change_min_s"].verdict == "differs"
    # inf at the start (no collision course then) holds; it is the manoeuvre's minimum that fails
    assert claims["ttc_at_lane_change_start_min_s"].verdict == "agrees"
    assert claims["pet_merge_above_1s_pct"].verdict == "no data"
    assert claims["decision_time_mean"].verdict == "differs"
    assert claims["mean_speed_apf_mean"].verdict == "no data" and claims["speed_gain_over_apf_mps"].verdict == "no data"
    assert claims["quintic_mean_curvature_rank"].verdict == "no data"


def _track(vid: str, t: np.ndarray, x: np.ndarray, y: np.ndarray | float, v: float) -> pd.DataFrame:
    return pd.DataFrame(
        {"run_id": "r", "vehicle_id": vid, "t_rel_s": t, "x_m": x, "y_m": y, "speed_mps": v, "time_s": t + 30}
    )


def test_merge_pet_of_constant_speeds() -> None:
    """The AV crosses the lane line (-1.75) at t = 1.05 s and x = 61 m (interpolated between
    records); a leader at 20 m/s has its rear there 0.8 s earlier, a follower at 25 m/s
    reaches it 0.5 s after the AV's rear has left it."""
    t = np.round(np.arange(0.0, 4.0, 0.1), 9)
    av_x = 40.0 + 20.0 * t
    av_y = np.clip(-3.5 + 1.75 * (t - 0.55) / 0.5, -3.5, 0.0)  # at the line at t = 1.05
    t_c, x_c, length = 1.05, 40.0 + 20.0 * 1.05, 4.5
    lead_x = x_c + length + 20.0 * (t - (t_c - 0.8))  # rear at x_c at t_c - 0.8
    t_rear_av = t_c + length / 20.0
    follow_x = x_c + 25.0 * (t - (t_rear_av + 0.5))  # front at x_c 0.5 s after the AV's rear
    fcd = pd.concat(
        [
            _track("av", t, av_x, av_y, 20.0),
            _track("lead", t, lead_x, 0.0, 20.0),
            _track("follow", t, follow_x, 0.0, 25.0),
            _track("ramp", t, av_x - 20.0, -3.5, 20.0),  # on the ramp lane: not a partner
        ]
    )
    pet = merge_pet(fcd, main_lane_y_m=0.0, ramp_lane_y_m=-3.5, vehicle_length_m=length).set_index("run_id")
    assert pet.loc["r", "merge_conflict_x_m"] == pytest.approx(x_c)
    assert pet.loc["r", "pet_lead_s"] == pytest.approx(0.8) and pet.loc["r", "pet_follow_s"] == pytest.approx(0.5)
    assert pet.loc["r", "pet_s"] == pytest.approx(0.5) and pet.loc["r", "pet_partner"] == "follow"
    # side by side when the AV enters: 0
    beside = pd.concat([_track("av", t, av_x, av_y, 20.0), _track("b", t, av_x + 1.0, 0.0, 20.0)])
    assert merge_pet(beside, main_lane_y_m=0.0, ramp_lane_y_m=-3.5, vehicle_length_m=length)["pet_s"].iloc[0] == 0.0
    # an AV that never leaves the ramp: no PET
    stay = _track("av", t, av_x, -3.5, 20.0)
    assert math.isnan(merge_pet(stay, main_lane_y_m=0.0, ramp_lane_y_m=-3.5, vehicle_length_m=length)["pet_s"].iloc[0])


def test_bimodality_coefficient_tells_one_group_from_two() -> None:
    rng = np.random.default_rng(0)
    one, flat = rng.normal(0.0, 1.0, 2000), rng.uniform(0.0, 1.0, 2000)
    two = np.concatenate([rng.normal(0.0, 1.0, 1000), rng.normal(6.0, 1.0, 1000)])
    assert bimodality_coefficient(one) == pytest.approx(1.0 / 3.0, abs=0.03)  # normal: 3 / (0 + 3 + ...) -> 1/3
    assert bimodality_coefficient(flat) == pytest.approx(BIMODAL_BC, abs=0.03)  # the threshold itself
    assert bimodality_coefficient(two) > 0.7
    assert math.isnan(bimodality_coefficient([1.2, 1.2, 1.2, 1.2])) and math.isnan(bimodality_coefficient([1.0, 2.0]))


def test_choices_name_their_value_and_the_scenario_files_reason(paper_toml: Path) -> None:
    scenario = {"decision": {"threshold_s": 0.25}, "planner": {"v_comfort_mps": 24.0}}
    manifest = {"scenario": scenario, "scenario_file": str(paper_toml), "overrides": ["decision.threshold_s=0.25"]}
    rows = {r["key"]: r for r in choices_table(manifest)}
    threshold = rows["`decision.threshold_s`"]
    assert threshold["value"] == "0.25" and "overridden in this sweep" in threshold["why"]
    assert "a choice, not fitted to the paper's 1.24 s" in threshold["why"]  # paper.toml's comment on that line
    assert rows["`planner.v_comfort_mps`"]["why"].startswith("not given")
    assert rows["`road.speed_limit_mps`"]["value"] == "n/a"  # not in this manifest
    assert any(r["value"] == "3.5" and "sumo_continuous" in k for k, r in rows.items())
    assert not any("paper" == r["why"].split(":")[0].strip() for r in rows.values())  # the paper's own values


def test_report_formatting() -> None:
    assert (fmt(math.nan), fmt(math.inf), fmt(1.23456, 3)) == ("n/a", "inf", "1.235")
    assert _table(["a", "b"], [["|x|", "1"]])[2] == "| \\|x\\| | 1 |"


_HEAD = '<?xml version="1.0" encoding="UTF-8"?>\n<!-- generated by SUMO -->\n'


def test_sumo_xml_parsers(tmp_path: Path) -> None:
    (tmp_path / "fcd.xml").write_text(
        _HEAD + '<fcd-export>\n<timestep time="5.00">\n<vehicle id="av" x="40.0" y="-3.5" angle="90.0" type="av" '
        'speed="22.0" pos="40.0" lane="E0_0" slope="0.0" acceleration="0.5"/>\n</timestep>\n'
        '<timestep time="5.10"/>\n</fcd-export>\n'
    )
    fcd = read_fcd(tmp_path / "fcd.xml")
    assert fcd.to_dict("records") == [
        {
            "time_s": 5.0,
            "vehicle_id": "av",
            "x_m": 40.0,
            "y_m": -3.5,
            "angle_deg": 90.0,
            "speed_mps": 22.0,
            "accel_mps2": 0.5,
            "lane": "E0_0",
            "pos_m": 40.0,
            "vehicle_type": "av",
        }
    ]
    (tmp_path / "ssm.xml").write_text(
        _HEAD + '<SSMLog>\n<conflict begin="5.0" end="9.0" ego="av" foe="rv">\n'
        '<minTTC time="6.2" position="174.59,-3.50" type="3" value="1.9173" speed="0"/>\n'
        '<maxDRAC time="6.0" position="1,2" type="3" value="1.4159" speed="0.05"/>\n'
        '<PET time="NA" position="NA" type="NA" value="NA" speed="NA"/>\n'
        "</conflict>\n</SSMLog>\n"
    )
    ssm = read_ssm(tmp_path / "ssm.xml").iloc[0]
    assert (ssm["foe"], ssm["min_ttc_s"], ssm["min_ttc_x_m"], ssm["max_drac_mps2"]) == ("rv", 1.9173, 174.59, 1.4159)
    assert math.isnan(ssm["pet_s"])
    (tmp_path / "tripinfo.xml").write_text(
        _HEAD + '<tripinfos>\n<tripinfo id="rv" depart="5.000" arrival="14.4" '
        'duration="9.4" routeLength="230" timeLoss="0.561" waitingTime="0" '
        'vType="human" speedFactor="1.05"/>\n</tripinfos>\n'
    )
    trip = read_tripinfo(tmp_path / "tripinfo.xml").iloc[0]
    assert (trip["vehicle_id"], trip["time_loss_s"], trip["route_length_m"]) == ("rv", 0.561, 230.0)
    (tmp_path / "collisions.xml").write_text(
        _HEAD + '<collisions>\n<collision time="7.1" type="collision" lane="E0_1" pos="90.5" collider="rv" '
        'victim="av" colliderType="human" victimType="av" colliderSpeed="20.1" victimSpeed="18.0"/>\n</collisions>\n'
    )
    col = read_collisions(tmp_path / "collisions.xml").iloc[0]
    assert (col["collider"], col["victim"], col["collider_speed_mps"], col["time_s"]) == ("rv", "av", 20.1, 7.1)
    # missing and truncated files (a killed SUMO) give what was complete, same columns
    assert read_fcd(tmp_path / "none.xml").empty and list(read_fcd(tmp_path / "none.xml").columns) == list(fcd.columns)
    (tmp_path / "cut.xml").write_text((tmp_path / "fcd.xml").read_text()[: -len("</fcd-export>\n")])
    assert len(read_fcd(tmp_path / "cut.xml")) == 1


# -- the figures command and the notebooks, without a sweep ------------------------------------
@pytest.mark.parametrize(
    "make, fragment",
    [(lambda d: None, "no runs.parquet"), (lambda d: (d / "runs.parquet").write_text("not parquet"), "unreadable")],
)
def test_not_a_sweep_exits_2_one_line(tmp_path: Path, capsys: pytest.CaptureFixture, make, fragment: str) -> None:
    make(tmp_path)
    assert main(["figures", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0]
    assert not (tmp_path / "figures").exists() and not (tmp_path / "report.md").exists()


def test_notebooks_are_stored_without_outputs() -> None:
    import nbformat

    for name in NOTEBOOKS:
        nb = nbformat.read(NOTEBOOK_DIR / name, as_version=4)
        assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), name
        assert any("parameters" in c.metadata.get("tags", []) for c in nb.cells), name


def test_tracking_table_groups_by_method_and_mode_and_takes_maxima():
    from analysis.metrics import tracking_table

    runs = pd.DataFrame(
        {
            "status": ["ok", "ok", "ok", "failed", "ok"],
            "method": ["proposed", "proposed", "proposed", "proposed", "sumo"],
            "tracking": ["perfect", "stanley", "stanley", "stanley", "stanley"],
            "merged": [True, True, False, True, True],
            "av_caused_collisions": [0.0, 0.0, 1.0, 5.0, 0.0],
            "max_lateral_error_m": [0.0, 0.004, 0.012, 9.0, math.nan],
            "max_heading_error_rad": [0.0, 0.001, 0.002, 9.0, math.nan],
            "max_steer_rad": [0.01, 0.02, 0.015, 9.0, math.nan],
            "max_steer_rate_radps": [0.1, 0.3, 0.5, 9.0, math.nan],
            "max_accel_mps2": [2.0, 2.5, 1.0, 9.0, 2.6],
            "max_decel_mps2": [1.0, 4.0, 6.0, 9.0, 1.9],
        }
    )
    t = tracking_table(runs)
    assert list(t.index) == [("proposed", "perfect"), ("proposed", "stanley"), ("sumo", "stanley")]
    st = t.loc[("proposed", "stanley")]  # the failed run counts nowhere
    assert (st["runs"], st["merged"], st["av_caused_collisions"]) == (2, 1, 1)
    assert st["max_lateral_error_m"] == 0.012 and st["max_steer_rate_radps"] == 0.5 and st["max_decel_mps2"] == 6.0
    assert math.isnan(t.loc[("sumo", "stanley"), "max_steer_rad"])  # SUMO drove: nothing to execute
    assert tracking_table(runs.drop(columns="tracking")).empty  # a sweep from before the tracking layer
