"""The declared range of every scenario field (its ``_f(default, lo, hi, choices=...)``
metadata in :mod:`controller.config`), read from the dataclasses, and a check of a whole
scenario against them."""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

from controller.config import Scenario


@dataclasses.dataclass(frozen=True)
class FieldRange:
    key: str  # dotted, e.g. "planner.num_d"
    type: type
    lo: float | None
    hi: float | None
    choices: tuple[Any, ...]


def field_ranges(cls: type = Scenario, prefix: str = "") -> list[FieldRange]:
    """Every scalar field with a declared range or choices."""
    out = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            out += field_ranges(typing.cast(type, tp), f"{prefix}{f.name}.")
        elif f.metadata and (f.metadata["lo"] is not None or f.metadata["hi"] is not None or f.metadata["choices"]):
            out.append(FieldRange(f"{prefix}{f.name}", tp, f.metadata["lo"], f.metadata["hi"], f.metadata["choices"]))
    return out


def value_of(sc: Scenario, key: str) -> Any:
    obj: Any = sc
    for part in key.split("."):
        obj = getattr(obj, part)
    return obj


def out_of_range(sc: Scenario) -> list[str]:
    """Fields of ``sc`` outside their declared range or choices (empty: all within)."""
    bad = []
    for r in field_ranges():
        v = value_of(sc, r.key)
        if (
            (r.choices and v not in r.choices)
            or (v is not None and r.lo is not None and v < r.lo)
            or (v is not None and r.hi is not None and v > r.hi)
            or not isinstance(v, r.type)
        ):
            bad.append(f"{r.key}={v!r} (range {r.lo}..{r.hi}, choices {r.choices})")
    return bad
