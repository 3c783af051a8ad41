"""Scenario loading: every paper value, unknown keys, ranges, overrides."""

from __future__ import annotations

from pathlib import Path

import pytest

from controller.config import apply_overrides, load_scenario, parse_override
from controller.errors import InputError
from controller.run.spec import check_distance
from tests.oracles.config_ranges import FieldRange, field_ranges, out_of_range, value_of


def test_paper_values(paper, paper_road):
    assert paper.road.main_length_m == 250.0 and paper.road.ramp_length_m == 180.0
    assert paper.road.lane_width_m == 3.5
    assert (paper_road.main_length_m, paper_road.ramp_length_m) == (250.0, 180.0)
    assert (paper.vehicle.length_m, paper.vehicle.width_m) == (4.5, 2.0)
    assert paper.run.step_s == pytest.approx(0.1)
    assert paper.demand.ramp_veh_per_h == 200.0 and paper.demand.main_veh_per_h == 100.0
    assert paper.av.start_speed_mps == 22.0 and paper.av.desired_speed_mps == pytest.approx(26.4)
    assert paper.vehicle.max_speed_mps == 33.0 and paper.vehicle.min_speed_mps == 0.0
    assert paper.sweep.distances_m == tuple(float(d) for d in range(-15, 16))
    assert paper.sweep.trials == 10


def test_every_key_in_paper_toml_is_a_known_field(paper_toml):
    import tomllib

    raw = tomllib.loads(paper_toml.read_text())
    sc = load_scenario(paper_toml)
    flat = sc.to_dict()
    for section, table in raw.items():
        if isinstance(table, dict):
            assert set(table) <= set(flat[section]), section


@pytest.mark.parametrize(
    "override, fragment",
    [
        ("planner.nope=1", "unknown key 'planner.nope'"),
        ("nope.x=1", "unknown key 'nope.x'"),
        ("demand.ramp_veh_per_h=-5", "demand.ramp_veh_per_h: must be >= 0"),
        ("demand.main_veh_per_h='many'", "demand.main_veh_per_h: expected a number"),
        ("demand.arrivals='bursty'", "demand.arrivals: must be one of"),
        ("planner.num_d=2.5", "planner.num_d: expected an integer"),
        ("planner.num_d=401", "planner.num_d: must be <= 400"),
        ("planner.num_d=0", "planner.num_d: must be >= 1"),
        ("planner.d_max_m=5", "planner.d_max_m: must be >= planner.d_min_m"),
        ("run.step_s=inf", "run.step_s: must be finite"),
        ("av.start_speed_mps=100", "av.start_speed_mps: 100 m/s is above vehicle.max_speed_mps (33 m/s)"),
        ("av.fv_speed_mps=40", "av.fv_speed_mps: 40 m/s is above"),
        ("decision.gap_period_s=-0.5", "decision.gap_period_s: must be >= 0"),
        ("decision.gap_period_s='often'", "decision.gap_period_s: expected a number"),
        ("decision.gap_period_s=10", "decision.gap_period_s: must be <= decision.gap_horizon_s"),
        ("planner.search_period_s=-1", "planner.search_period_s: must be >= 0"),
        ("planner.search_period_s=61", "planner.search_period_s: must be <= 60"),
    ],
)
def test_bad_overrides_name_the_key(paper, override, fragment):
    with pytest.raises(InputError, match=None) as err:
        apply_overrides(paper, [override])
    assert fragment in str(err.value)


def test_override_applies_and_changes_digest(paper):
    sc = apply_overrides(paper, ["demand.ramp_veh_per_h=400", "decision.threshold_s=0.3"])
    assert sc.demand.ramp_veh_per_h == 400.0 and sc.decision.threshold_s == 0.3
    assert sc.sha256() != paper.sha256()
    assert apply_overrides(paper, []).sha256() == paper.sha256()


def test_parse_override_toml_values():
    assert parse_override("a.b=3") == ("a.b", 3)
    assert parse_override("a.b = [1, 2]") == ("a.b", [1, 2])
    assert parse_override("a.b=uniform") == ("a.b", "uniform")
    with pytest.raises(InputError, match="expected KEY=VALUE"):
        parse_override("novalue")


def test_distance_off_road(paper, paper_road):
    check_distance(paper, paper_road, 15.0)
    check_distance(paper, paper_road, 210.0)  # on the one-lane edge beyond the ramp end
    with pytest.raises(InputError, match=r"off the main lane \[4.5, 250\] m \(distances -35.5 to 210 m\)"):
        check_distance(paper, paper_road, -40.0)
    with pytest.raises(InputError, match="off the main lane"):
        check_distance(paper, paper_road, 211.0)


def test_missing_and_malformed_files(tmp_path: Path):
    with pytest.raises(InputError, match="not found"):
        load_scenario(tmp_path / "absent.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[run\nstep_s = ")
    with pytest.raises(InputError, match="malformed TOML"):
        load_scenario(bad)
    unknown = tmp_path / "unknown.toml"
    unknown.write_text('[road]\nnet_file = "x.net.xml"\nbogus = 1\n')
    with pytest.raises(InputError, match="unknown key 'road.bogus'"):
        load_scenario(unknown)
    nonet = tmp_path / "nonet.toml"
    nonet.write_text('[road]\nnet_file = "missing.net.xml"\n')
    with pytest.raises(InputError, match="road.net_file"):
        load_scenario(nonet)


def test_distance_range_table(tmp_path, root):
    p = tmp_path / "s.toml"
    p.write_text(
        f'[road]\nnet_file = "{root / "sumo_net" / "ramp.net.xml"}"\n'
        "[sweep]\ndistances_m = {{ start = -2, stop = 2, step = 2 }}\n".replace("{{", "{").replace("}}", "}")
    )
    assert load_scenario(p).sweep.distances_m == (-2.0, 0.0, 2.0)


def test_unknown_sweep_method_is_refused_by_the_grid(paper):
    from controller.sweep.grid import build_grid

    with pytest.raises(InputError, match="sweep.methods: unknown method 'magic'"):
        build_grid(apply_overrides(paper, ["sweep.methods=['magic']"]))


# -- every declared range, both ends --------------------------------------------------------------
RANGES = field_ranges()


def _past(r: FieldRange, bound: float, direction: int) -> float:
    """The nearest value beyond ``bound`` of the field's type."""
    if r.type is int:
        return int(bound) + direction
    return bound + direction * max(abs(bound) * 1e-6, 1e-6)


def test_the_ranges_are_read():
    keys = {r.key for r in RANGES}
    assert {"planner.num_d", "run.step_s", "decision.threshold_s", "demand.arrivals", "sweep.trials"} <= keys
    assert len(RANGES) > 90


@pytest.mark.parametrize("r", [r for r in RANGES if r.hi is not None], ids=lambda r: r.key)
def test_a_value_above_its_upper_bound_is_refused(paper, r):
    with pytest.raises(InputError) as err:
        paper.with_values({r.key: _past(r, r.hi, +1)})
    assert str(err.value).startswith(f"{r.key}: must be <= {r.hi}, got "), err.value


@pytest.mark.parametrize("r", [r for r in RANGES if r.lo is not None], ids=lambda r: r.key)
def test_a_value_below_its_lower_bound_is_refused(paper, r):
    with pytest.raises(InputError) as err:
        paper.with_values({r.key: _past(r, r.lo, -1)})
    assert str(err.value).startswith(f"{r.key}: must be >= {r.lo}, got "), err.value


@pytest.mark.parametrize("r", [r for r in RANGES if r.lo is not None or r.hi is not None], ids=lambda r: r.key)
def test_the_bounds_themselves_are_accepted(paper, r):
    """Inclusive ranges: a bound passes the field's own check (another rule of the scenario,
    such as d_max >= d_min, may still refuse it, naming its own key)."""
    for bound in (b for b in (r.lo, r.hi) if b is not None):
        try:
            sc = paper.with_values({r.key: bound})
        except InputError as exc:
            assert not str(exc).startswith((f"{r.key}: must be >= {r.lo},", f"{r.key}: must be <= {r.hi},")), exc
        else:
            assert value_of(sc, r.key) == bound and out_of_range(sc) == []


@pytest.mark.parametrize("r", [r for r in RANGES if r.choices], ids=lambda r: r.key)
def test_a_value_outside_the_choices_is_refused(paper, r):
    with pytest.raises(InputError, match=f"^{r.key}: must be one of "):
        paper.with_values({r.key: "not-a-choice"})


def test_every_scenario_file_is_within_the_declared_ranges(root):
    files = [root / "scenarios" / "paper.toml", *sorted((root / "scenarios" / "stress").glob("*.toml"))]
    assert len(files) > 5
    for path in files:
        assert out_of_range(load_scenario(path)) == [], path
