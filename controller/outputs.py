"""Where a command may write: a new or empty path, or its own earlier output of the same kind.

Every command that writes an output claims its path with :func:`claim` before any work
starts. Anything else at that path (a file, a directory of someone else's files, an output
of another kind) is refused with one line naming the path and what it holds; an earlier
output of the same kind is replaced only with ``--force`` (a sweep is continued with
``--resume``). :func:`claim` also proves that the path can be created, so a path below a
file or in a read-only place is refused before anything is written.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from controller.errors import InputError
from controller.files import read_json_object


def _has_json_keys(name: str, *keys: str) -> Callable[[Path], bool]:
    def holds(d: Path) -> bool:
        data = read_json_object(d / name)
        return data is not None and all(k in data for k in keys)

    return holds


@dataclass(frozen=True)
class OutputKind:
    """One kind of output and how to recognise an earlier one."""

    name: str  # "run directory", as messages say it
    holds: Callable[[Path], bool]  # is this existing, non-empty directory one of ours of this kind?
    resumable: bool = False  # an earlier one can be continued (sweep --resume) as well as replaced


# the kinds below controller/ writes; figures outputs are recognised in analysis/cli.py
REPLAY = OutputKind("replay directory", _has_json_keys("replay.json", "mode", "run_dir"))
SWEEP = OutputKind("sweep directory", _has_json_keys("manifest.json", "scenario_sha256", "grid"), resumable=True)
RUN = OutputKind(
    "run directory", lambda d: _has_json_keys("status.json", "status")(d) and not REPLAY.holds(d) and not SWEEP.holds(d)
)
KNOWN = (REPLAY, SWEEP, RUN)


def files_only(name: str, allowed: Callable[[str], bool]) -> OutputKind:
    """A kind recognised by its file names alone: a non-empty directory of allowed files."""

    def holds(d: Path) -> bool:
        entries = list(d.iterdir())
        return bool(entries) and all(e.is_file() and allowed(e.name) for e in entries)

    return OutputKind(name, holds)


def claim_file(path: Path, name: str, holds: Callable[[Path], bool], *, force: bool) -> bool:
    """:func:`claim` for an output that is one file at a fixed place (``holds``: is it an
    earlier one of ours?)."""
    path = Path(path)
    if not path.exists():
        _check_writable(path, str(path))
        return False
    if path.is_file() and holds(path):
        if force:
            _check_writable(path.parent, str(path))
            return True
        raise InputError(f"{path}: holds an earlier {name}; --force replaces it")
    raise InputError(f"{path}: exists and is not an earlier {name} of ours; move it away first")


def what_is_at(path: Path, kinds: tuple[OutputKind, ...] = KNOWN) -> str:
    """What an existing path holds, for messages."""
    if not path.is_dir():
        return "is a file" if path.is_file() else "exists and is not a directory"
    found = next((k for k in kinds if k.holds(path)), None)
    return f"holds a {found.name}" if found is not None else "holds other files"


def _check_writable(path: Path, what: str) -> None:
    """Entries can be created in the nearest existing directory at or above ``path``;
    ``what`` starts the message (e.g. "--out runs/x")."""
    base = path.absolute()
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise InputError(f"{what}: cannot be created, {base} is a file")
    try:  # a real attempt: permissions, read-only and special file systems all answer it
        os.rmdir(tempfile.mkdtemp(prefix=".rampctl-probe-", dir=base))
    except OSError as exc:
        raise InputError(f"{what}: cannot write in {base} ({exc.strerror or exc})") from None


def claim(
    path: Path,
    kind: OutputKind,
    *,
    force: bool = False,
    resume: bool = False,
    option: str = "--out",
    others: tuple[OutputKind, ...] = KNOWN,
) -> bool:
    """Check that a command may write ``kind`` at ``path``; True when ``path`` holds an
    earlier output of that kind, which the caller then replaces (``force``) or continues
    (``resume``, for a resumable kind). Anything else there is refused, ``force`` or not.
    ``others``: the kinds to name in the message when ``path`` holds one of them.
    """
    path = Path(path)
    if "\0" in str(path):  # no file system takes it (Python raises ValueError, not OSError)
        raise InputError(f"{option} {str(path)!r}: a path cannot contain a NUL character")
    # a resumable output is written inside the directory, the others beside it first
    where = path if kind.resumable else path.parent
    if not path.exists() and not path.is_symlink():
        _check_writable(path, f"{option} {path}")
        return False
    if path.is_dir() and not any(path.iterdir()):
        _check_writable(where, f"{option} {path}")
        return False
    if path.is_dir() and kind.holds(path):
        if force or (resume and kind.resumable):
            _check_writable(where, f"{option} {path}")
            return True
        how = "--resume continues it, --force replaces it" if kind.resumable else "--force replaces it"
        raise InputError(f"{option} {path}: holds an earlier {kind.name}; {how}")
    hint = f" (--force replaces only an earlier {kind.name})" if force else ""
    held = what_is_at(path, (kind, *others))
    raise InputError(f"{option} {path}: {held}, not an earlier {kind.name}; choose another {option}{hint}")
