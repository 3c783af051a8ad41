"""Property tests: the scenario loader and ``rampctl run`` take any input to a valid
scenario/run or to a clear one-line error with exit code 2 - never a traceback.

The CLI properties stop where SUMO would start: ``controller.run.loop.run_to_dir`` is
replaced by a stub that validates the run spec as the real one does first. A handful of
real runs at random distances and seeds closes the loop (tests/sumo/test_cli.py).
"""

from __future__ import annotations

import dataclasses
import json
import math
import typing
from pathlib import Path
from typing import Any
from unittest import mock

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import controller.run.loop as loop
from controller.cli import main
from controller.config import Scenario, apply_overrides, from_dict, load_scenario
from controller.errors import InputError
from controller.sumo.road import road_for
from tests.oracles.config_ranges import out_of_range

DEFAULTS = Scenario().to_dict()
SECTIONS = [k for k, v in DEFAULTS.items() if isinstance(v, dict)]
ROOT = Path(__file__).resolve().parents[2]
NET = str(ROOT / "sumo_net" / "ramp.net.xml")
FUZZ = settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-(10**12), 10**12), st.floats(allow_nan=True), st.text(max_size=12)
)
junk = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=8,
)


def _fields(cls: type, prefix: str = "") -> dict[str, dataclasses.Field]:
    out = {}
    for f in dataclasses.fields(cls):
        tp = typing.get_type_hints(cls)[f.name]
        if dataclasses.is_dataclass(tp):
            out.update(_fields(tp, f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = f
    return out


FIELDS = _fields(Scenario)
KNOWN_KEYS = [k for k in FIELDS if "." in k]  # optional keys too (road.ramp_length_m, ...), unset by default


def _hint(key: str) -> object:
    cls: type = Scenario
    for part in key.split(".")[:-1]:
        cls = typing.get_type_hints(cls)[part]
    tp = typing.get_type_hints(cls)[key.rsplit(".", 1)[-1]]
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    return args[0] if type(None) in typing.get_args(tp) else tp  # T | None -> T


def _in_range(key: str) -> st.SearchStrategy:
    """A value the key's own rule accepts (type, range, choices); the scenario's consistency
    rules (d_max >= d_min, ...) may still reject it."""
    f, tp = FIELDS[key], _hint(key)
    lo, hi, choices = (f.metadata.get(m) for m in ("lo", "hi", "choices")) if f.metadata else (None, None, ())
    if choices:
        return st.sampled_from(choices)
    if tp is bool:
        return st.booleans()
    if tp is int:
        return st.integers(int(lo if lo is not None else -(10**6)), int(min(hi, 10**9) if hi is not None else 10**6))
    if tp is float:
        return st.floats(lo if lo is not None else -1e6, hi if hi is not None else 1e6)
    section, _, name = key.partition(".")
    return st.just(DEFAULTS.get(section, {}).get(name) if name else DEFAULTS.get(section))  # a top-level key: name, ...


def value_for(key: str) -> st.SearchStrategy:
    return st.one_of(_in_range(key), junk) if key in FIELDS else junk


dotted = st.one_of(st.sampled_from(KNOWN_KEYS), st.sampled_from(KNOWN_KEYS), st.text(max_size=20))


@st.composite
def scenario_dicts(draw) -> dict[str, Any]:
    raw: dict[str, Any] = {"road": {"net_file": NET}}
    for key in draw(st.lists(dotted, max_size=6)):
        section, _, name = key.partition(".")
        value = draw(value_for(key))
        if name:
            table = raw.setdefault(section, {})
            if isinstance(table, dict):
                table[name] = value
        else:
            raw[section] = value
    return raw


def _outcome(fn, *args) -> Scenario | InputError:
    try:
        out = fn(*args)
    except InputError as exc:
        assert str(exc).strip(), repr(exc)  # says something (the CLI makes it one line)
        event("input error")
        return exc
    event("valid")
    return out


@FUZZ
@given(raw=scenario_dicts())
def test_from_dict_is_a_scenario_or_an_input_error(raw):
    out = _outcome(lambda r: from_dict(r, base_dir=ROOT), raw)
    if isinstance(out, Scenario):
        assert from_dict(out.to_dict(), base_dir=ROOT) == out  # valid means it round-trips
        assert out_of_range(out) == []  # ... and every field within its declared range


net_files = st.one_of(
    st.just(NET),
    st.sampled_from(
        ["sumo_net", "README.md", "sumo_net/ramp.nod.xml", "sumo_net/ramp.rou.xml", "nope.net.xml", "", "a\0b"]
    ),
    st.text(max_size=12),
)


@FUZZ
@given(raw=scenario_dicts(), net=net_files)
def test_the_road_of_any_scenario_is_the_net_or_an_input_error(raw, net):
    """The geometry check (controller/sumo/road.py) on top of the loader: any net path, any
    road.* values, only a road or one InputError."""
    raw = {**raw, "road": {**(raw.get("road") if isinstance(raw.get("road"), dict) else {}), "net_file": net}}
    sc = _outcome(lambda r: from_dict(r, base_dir=ROOT), raw)
    if isinstance(sc, Scenario):
        road = _outcome(road_for, sc)
        if not isinstance(road, InputError):
            assert road.main_length_m == 250.0  # only the shipped net is a road here


def _toml(v: Any) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return {math.inf: "inf", -math.inf: "-inf"}.get(v, "nan" if math.isnan(v) else repr(v))
    return json.dumps(v) if isinstance(v, str) else str(v)


toml_values = st.one_of(
    st.integers(-(10**6), 10**6).map(str),
    st.floats(allow_nan=True).map(repr),
    st.booleans().map(lambda b: str(b).lower()),
    st.text(max_size=10).map(json.dumps),
    st.sampled_from(
        [
            "[1, 2]",
            "{ a = 1 }",
            "[]",
            "inf",
            "-inf",
            "nan",
            "'x'",
            "",
            "[",
            "1e400",
            "0x10",
            "2024-01-01",
            "{ start = -1, stop = 1, step = 1 }",
        ]
    ),
    st.text(max_size=10),
)
valid_overrides = st.sampled_from(KNOWN_KEYS).flatmap(lambda k: _in_range(k).map(lambda v: f"{k}={_toml(v)}"))
overrides = st.one_of(
    valid_overrides, valid_overrides, st.builds(lambda k, v: f"{k}={v}", dotted, toml_values), st.text(max_size=20)
)


@FUZZ
@given(sets=st.lists(overrides, max_size=4))
def test_overrides_give_a_scenario_or_an_input_error(paper, sets):
    out = _outcome(apply_overrides, paper, sets)
    if isinstance(out, Scenario):
        assert out.sha256() == apply_overrides(paper, sets).sha256()
        assert out_of_range(out) == []


@st.composite
def toml_texts(draw) -> str:
    lines = [f"[road]\nnet_file = {json.dumps(NET)}"]
    for _ in range(draw(st.integers(0, 4))):
        section = draw(st.one_of(st.sampled_from(SECTIONS), st.sampled_from(SECTIONS), st.text(min_size=1, max_size=8)))
        lines.append(f"[{section}]")
        for _ in range(draw(st.integers(0, 3))):
            names = [k.split(".", 1)[1] for k in KNOWN_KEYS if k.startswith(f"{section}.")] or ["x"]
            name = draw(st.one_of(st.sampled_from(names), st.text(min_size=1, max_size=8)))
            key = f"{section}.{name}"
            value = draw(st.one_of(_in_range(key).map(_toml), toml_values) if key in FIELDS else toml_values)
            lines.append(f"{name} = {value}")
    return "\n".join(lines) + "\n"


@FUZZ
@given(
    text=st.one_of(toml_texts(), toml_texts(), st.text(max_size=60)),
    junk=st.one_of(st.just(b""), st.just(b""), st.binary(max_size=8)),
)
def test_scenario_files_load_or_fail_with_an_input_error(tmp_path, text, junk):
    path = tmp_path / "s.toml"
    path.write_bytes(text.encode("utf-8", "surrogatepass") + junk)
    _outcome(load_scenario, path)


# -- the command line, up to starting SUMO ---------------------------------------------------
def _stub_run(sc, spec, out_dir, **kwargs):
    loop.validate_spec(sc, spec)  # what the real run_to_dir checks before it writes anything
    return {
        "method": spec.method,
        "seed": spec.seed,
        "distance_m": spec.distance_m,
        "merged": True,
        "collisions": 0,
        "decision_time_s": 1.2,
        "lane_change_start_s": 2.0,
        "lane_change_end_s": 6.0,
        "mean_speed_mps": 22.0,
        "min_ttc_fv_s": math.inf,
    }


numbers = st.one_of(
    st.floats(allow_nan=True).map(repr),
    st.integers(-(10**10), 10**10).map(str),
    st.sampled_from(["-15", "0", "15", "1e9", "nan", "inf", "-40", "abc", "", "3.5"]),
)
free_text = st.text(max_size=10).filter(lambda t: not t.startswith("-"))  # no option abbreviations (--he = --help)


@st.composite
def run_args(draw) -> list[str]:
    args: list[str] = []
    for _ in range(draw(st.integers(0, 5))):
        opt = draw(
            st.sampled_from(["--set", "--distance", "--seed", "--method", "--backend", "--out", "--delay", "free"])
        )
        if opt == "--set":
            args += ["--set", draw(overrides)]
        elif opt in ("--distance", "--seed", "--delay"):
            args += [opt, draw(numbers)]
        elif opt == "--method":
            args += [opt, draw(st.one_of(st.sampled_from(["proposed", "apf", "sumo"]), free_text))]
        elif opt == "--backend":
            args += [opt, draw(st.one_of(st.sampled_from(["libsumo", "traci"]), free_text))]
        elif opt == "--out":
            args += [opt, "out"]
        else:
            args.append(draw(free_text))
    return args


@FUZZ
@given(args=run_args(), scenario=st.sampled_from(["paper", "stress/fv_brake", "stress/imperfect", "missing"]))
def test_cli_run_is_a_run_or_exit_2_with_one_line(capsys, tmp_path, args, scenario):
    capsys.readouterr()
    path = ROOT / "scenarios" / f"{scenario}.toml"
    with mock.patch.object(loop, "run_to_dir", side_effect=_stub_run) as run:
        code = main(["run", str(path), *[a if a != "out" else str(tmp_path / "out") for a in args]])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    event(f"exit {code}")
    if code == 0:
        assert run.call_count == 1 and err == ""
        sc, spec = run.call_args.args[:2]
        loop.validate_spec(sc, spec)
        assert json.loads(out.splitlines()[0])["distance_m"] == spec.distance_m
    else:
        assert code == 2, (code, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("rampctl: error: "), err
