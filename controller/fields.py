"""A dataclass built from the same-named fields of others: the scenario's sections give the
types that take their values (the tracker's gains, the baselines' limits) by name, so that a
value is named once, in the config."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

T = TypeVar("T", bound="DataclassInstance")


def from_fields(cls: type[T], *sources: object, **given: Any) -> T:
    """``cls(**given)`` with each of its other fields the same-named attribute of the one of
    ``sources`` that has it.

    A field that no source has, or more than one, is an error even when it has a default: a
    config key renamed must not leave the default in its place unnoticed, nor two sections
    silently compete for one field."""
    values = dict(given)
    for f in dataclasses.fields(cls):
        if f.name in values:
            continue
        owners = [s for s in sources if hasattr(s, f.name)]
        if len(owners) != 1:
            where = f"in each of {', '.join(type(s).__name__ for s in owners)}" if owners else "in none of the sources"
            raise TypeError(f"{cls.__name__}.{f.name}: {where}; needs exactly one")
        values[f.name] = getattr(owners[0], f.name)
    return cls(**values)
