"""Writing files so that a reader never sees half of one, and outputs appear only when complete.

A directory output is written into a temporary sibling whose name starts with a dot
(:func:`temp_sibling`) and renamed into place when complete (:func:`publish`); so a
name without the leading dot is always complete, whenever the process is killed.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

TEMP_PREFIX = "."  # every temporary entry beside an output starts with it


def write_text_atomic(path: Path, text: str) -> None:
    """Write through a temporary file and a rename, so a reader never sees half a file."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)  # only left when the write failed (disk full)


def write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    write_text_atomic(path, json.dumps(jsonable(data), indent=2, sort_keys=True) + "\n")


def read_json_object(path: Path) -> dict[str, Any] | None:
    """A JSON object from ``path``; None when it is missing, unreadable or not an object."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None  # JSON has no inf/nan; null means "not reached / not defined"
    if hasattr(v, "item"):  # numpy scalar
        return jsonable(v.item())
    return v


def temp_sibling(final: Path, kind: str = "partial") -> Path:
    """``.<name>.<kind>-<pid>-<hex>`` beside ``final``: unique, and hidden by its dot."""
    return final.with_name(f"{TEMP_PREFIX}{final.name}.{kind}-{os.getpid()}-{uuid.uuid4().hex[:8]}")


def publish(tmp: Path, final: Path) -> None:
    """Rename a finished temporary directory to ``final``, replacing an earlier one."""
    try:
        os.replace(tmp, final)
        return
    except OSError:
        if not final.exists():
            raise
    # os.replace cannot overwrite a non-empty directory: move the old one aside first
    old = temp_sibling(final, "old")
    os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def staged_dir(final: Path, *, carry_over: Callable[[Path], bool] = lambda entry: False) -> Iterator[Path]:
    """A temporary sibling of ``final`` to write into, published as ``final`` when the block
    ends without an exception (entries of an earlier ``final`` that ``carry_over`` selects
    are moved in first) and removed otherwise: ``final`` is never half written."""
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_sibling(final)
    tmp.mkdir()
    try:
        yield tmp
        if final.is_dir():
            for entry in final.iterdir():  # copied: the earlier output stays whole until replaced
                if entry.is_file() and carry_over(entry) and not (tmp / entry.name).exists():
                    shutil.copy2(entry, tmp / entry.name)
        publish(tmp, final)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)  # gone already when published
