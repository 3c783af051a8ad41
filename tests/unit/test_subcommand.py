"""controller.subcommand.add_command: a subcommand's description is its function's docstring as
one paragraph, its examples are printed as written, and parsing calls the function."""

from __future__ import annotations

import argparse

from controller.cli import build_parser
from controller.subcommand import add_command


def _greet(a: argparse.Namespace) -> int:
    """Say hello
    to NAME.   Exit 0."""
    return 0


def test_description_is_the_docstring_as_one_paragraph_and_func_is_set():
    sub = argparse.ArgumentParser(prog="x").add_subparsers()
    p = add_command(sub, "greet", _greet, help="greet", examples="  x greet bob\n  x greet ann\n")
    assert p.description == "Say hello to NAME. Exit 0."
    assert p.parse_args([]).func is _greet
    text = p.format_help()
    assert "  x greet bob\n  x greet ann\n" in text  # examples as written, not re-wrapped


def test_every_rampctl_subcommand_is_described_by_its_function():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        func = p.get_default("func")
        assert func is not None, name
        assert p.description == (" ".join(func.__doc__.split()) if func.__doc__ else None), name
    assert sub.choices["sweep"].description.startswith("Run every point of the scenario's [sweep] grid")
