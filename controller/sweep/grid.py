"""The sweep grid: methods x extra axes x distances x seeds, with a stable run id per point.

The grid is derived from the scenario alone (``[sweep]``), so the same scenario always
gives the same points, in the same order, with the same run ids; that is what lets
``--resume`` find earlier runs and makes the table's row order independent of how
the runs were scheduled.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import re
from dataclasses import dataclass
from typing import Any

from controller.config import Scenario
from controller.errors import InputError
from controller.methods.registry import check_method
from controller.run.spec import RunSpec, validate_spec

_SAFE_TEXT = re.compile(r"[A-Za-z0-9.+-]+")
_MAX_AXIS_SUFFIX = 80  # longer axis parts are replaced by a hash to keep directory names manageable
_SEED_LIMIT = 2**31  # SUMO's --seed is a signed 32-bit integer


@dataclass(frozen=True)
class GridPoint:
    run_id: str
    method: str
    distance_m: float
    seed: int
    axis_values: tuple[tuple[str, Any], ...]  # (dotted scenario key, value), in sweep.axes order

    def spec(self) -> RunSpec:
        return RunSpec(distance_m=self.distance_m, seed=self.seed, method=self.method)


@dataclass(frozen=True)
class Grid:
    methods: tuple[str, ...]
    distances_m: tuple[float, ...]
    seeds: tuple[int, ...]
    axes: tuple[tuple[str, tuple[Any, ...]], ...]
    points: tuple[GridPoint, ...]
    scenarios: dict[tuple[tuple[str, Any], ...], Scenario]  # per axis-value combination, validated

    def scenario_for(self, point: GridPoint) -> Scenario:
        return self.scenarios[point.axis_values]

    @property
    def axis_keys(self) -> tuple[str, ...]:
        return tuple(key for key, _ in self.axes)

    def to_dict(self) -> dict[str, Any]:
        return {
            "methods": list(self.methods),
            "distances_m": list(self.distances_m),
            "seeds": list(self.seeds),
            "axes": {key: list(values) for key, values in self.axes},
            "n_runs": len(self.points),
        }


def _format_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        short = f"{value:g}"
        return short if float(short) == value else repr(value)
    return str(value)


def _format_distance(distance_m: float) -> str:
    text = f"{distance_m:+05.1f}"
    return text if float(text) == distance_m else f"{distance_m:+.10g}"


def axis_suffix(axis_values: tuple[tuple[str, Any], ...]) -> str:
    """``key=value`` parts joined by ``_``; a hash when that would be long or unsafe in a path."""
    if not axis_values:
        return ""
    parts = [f"{key}={_format_value(value)}" for key, value in axis_values]
    readable = "_".join(parts)
    if len(readable) <= _MAX_AXIS_SUFFIX and all(_SAFE_TEXT.fullmatch(_format_value(v)) for _, v in axis_values):
        return "_" + readable
    digest = hashlib.sha256(json.dumps(axis_values, sort_keys=True).encode()).hexdigest()[:10]
    return f"_axes-{digest}"


def run_id(
    method: str, distance_m: float, seed: int, axis_values: tuple[tuple[str, Any], ...], *, with_distance: bool = True
) -> str:
    """E.g. ``sumo_d-15.0_s3`` or ``proposed_d+02.0_s0_decision.threshold_s=0.2``; without the
    distance (the traffic experiment) ``proposed_s0_fleet.av_share=0.2``."""
    distance = f"_d{_format_distance(distance_m)}" if with_distance else ""
    return f"{method}{distance}_s{seed}{axis_suffix(axis_values)}"


def _dotted_get(raw: dict[str, Any], key: str) -> Any:
    node: Any = raw
    for part in key.split("."):
        node = node[part]
    return node


def _unique(key: str, values: tuple[Any, ...]) -> None:
    seen: list[Any] = []
    for v in values:
        if v in seen:
            raise InputError(f"{key}: duplicate value {v!r}")
        seen.append(v)


def _axis_combos(sc: Scenario) -> tuple[list[tuple[tuple[str, Any], ...]], dict[tuple[tuple[str, Any], ...], Scenario]]:
    """Every combination of extra-axis values, validated together (values valid alone may clash,
    e.g. d_max_m < d_min_m) and coerced by the scenario's own rules (e.g. 1 -> 1.0)."""
    keys = list(sc.sweep.axes)
    for key in keys:
        values = sc.sweep.axes[key]
        if not isinstance(values, (list, tuple)) or not values:
            raise InputError(f"sweep.axes.{key}: expected a non-empty list of values, got {values!r}")
        for v in values:
            if not isinstance(v, (bool, int, float, str)):
                raise InputError(f"sweep.axes.{key}: values must be numbers, strings or booleans, got {v!r}")
    combos, applied = [], {}
    for raw in itertools.product(*(sc.sweep.axes[k] for k in keys)):
        try:
            sc_combo = sc.with_values(dict(zip(keys, raw))) if keys else sc
        except InputError as exc:
            raise InputError(f"sweep.axes: {exc}") from None
        combo = tuple((k, _dotted_get(sc_combo.to_dict(), k)) for k in keys)
        combos.append(combo)
        applied[combo] = sc_combo
    for i, key in enumerate(keys):
        if len({c[i][1] for c in combos}) != len(sc.sweep.axes[key]):  # e.g. [1, 1.0]
            raise InputError(f"sweep.axes.{key}: duplicate values {list(sc.sweep.axes[key])!r}")
    return combos, applied


def build_grid(sc: Scenario) -> Grid:
    """All points of ``sc.sweep``; bad or duplicate values raise InputError naming the key."""
    sw = sc.sweep
    distances = tuple(d + 0.0 for d in sw.distances_m)  # + 0.0 turns -0.0 into 0.0
    paper = sc.experiment == "paper"
    if not paper:
        distances = (0.0,)  # the traffic experiment's AVs come from a flow: no initial distance
    _unique("sweep.distances_m", distances)
    _unique("sweep.methods", sw.methods)
    for m in sw.methods:
        check_method(m, key="sweep.methods")
    if not distances or not sw.methods:
        raise InputError("sweep: needs at least one distance and one method")
    if sw.first_seed + sw.trials > _SEED_LIMIT:
        raise InputError(f"sweep.first_seed: first_seed + trials must be <= {_SEED_LIMIT}")
    seeds = tuple(range(sw.first_seed, sw.first_seed + sw.trials))
    combos, applied = _axis_combos(sc)
    axes = tuple((key, tuple(dict.fromkeys(c[i][1] for c in combos))) for i, key in enumerate(sc.sweep.axes))
    points: list[GridPoint] = []
    for method in sw.methods:
        for combo in combos:
            for d in distances:
                try:
                    validate_spec(applied[combo], RunSpec(distance_m=d, seed=seeds[0], method=method))
                except InputError as exc:  # e.g. an av.start_x_m axis moves the FV off the road
                    raise InputError(f"sweep: {exc} (with {dict(combo)})") from None
                points.extend(
                    GridPoint(run_id(method, d, s, combo, with_distance=paper), method, d, s, combo) for s in seeds
                )
    ids = [p.run_id for p in points]
    if len(set(ids)) != len(ids):  # cannot happen with the formats above; guards resume against aliasing
        raise InputError("sweep: two grid points map to the same run id")
    return Grid(
        methods=tuple(sw.methods),
        distances_m=distances,
        seeds=seeds,
        axes=axes,
        points=tuple(points),
        scenarios=applied,
    )
