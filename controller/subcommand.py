"""How a module adds its ``rampctl`` subcommand (:func:`add_command`): the command's function
carries its description as its docstring, so what ``rampctl NAME --help`` says stands where
the command is implemented."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any


def add_command(
    sub: Any, name: str, run: Callable[[argparse.Namespace], int], *, help: str, examples: str = ""
) -> argparse.ArgumentParser:
    """The parser of ``rampctl NAME``, which calls ``run``: ``help`` in ``rampctl --help``,
    ``run``'s docstring (one paragraph) as the description, ``examples`` after the options
    as written."""
    doc = " ".join((run.__doc__ or "").split()) or None
    layout: dict[str, Any] = {"epilog": examples, "formatter_class": argparse.RawDescriptionHelpFormatter}
    p: argparse.ArgumentParser = sub.add_parser(name, help=help, description=doc, **(layout if examples else {}))
    p.set_defaults(func=run)
    return p
