"""``rampctl figures SWEEP_DIR``: the paper's figures and the paper-versus-measured report.

Registered by :mod:`controller.cli` (it imports this module and calls :func:`register_cli`).
Matplotlib loads only when the command runs, so other ``rampctl`` commands start fast.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from analysis.style import ALL_FORMATS
from controller.errors import InputError
from controller.outputs import claim, claim_file, files_only
from controller.subcommand import add_command


def _cmd_figures(a: argparse.Namespace) -> int:
    """Draw SWEEP_DIR/figures/*.png and *.svg from the recorded runs (no simulation) and write
    SWEEP_DIR/report.md and report.json: the paper's headline numbers next to the measured ones,
    then what the paper does not report. Figures whose data is missing are skipped with a note.
    Exit 2: SWEEP_DIR is not a sweep."""
    from analysis.figures import FIGURES, is_figure_file, write_figures
    from analysis.load import load_sweep
    from analysis.report import REPORT_FILES, is_report, write_report

    known = [f.name for f in FIGURES]
    unknown = [n for n in a.only if n not in known]
    if unknown:
        raise InputError(f"--only: unknown figure {unknown[0]!r} (known: {', '.join(known)})")
    data = load_sweep(a.sweep_dir, trajectories_dir=a.trajectories)
    out = Path(a.out) if a.out else data.root / "figures"
    claim(out, files_only("figures directory", is_figure_file), force=a.force)
    if not a.no_report:
        for name in REPORT_FILES:
            claim_file(data.root / name, "report", is_report, force=a.force)
    notes = write_figures(data, out, formats=tuple(dict.fromkeys(a.formats or ("png", "svg"))), only=a.only)
    for n in notes:
        print(f"{n.name}: {', '.join(str(data.root / f) for f in n.files)}" if n.files else f"{n.name}: {n.note}")
    if not a.no_report:
        print(f"report: {write_report(data, notes)}")
    if a.notebooks:
        return _run_notebooks(data.root, data.experiment)
    return 0


def _run_notebooks(sweep_dir: Path, experiment: str) -> int:
    try:
        from analysis.notebook_exec import NotebookError, run_all
    except ImportError:
        raise InputError("--notebooks: needs nbclient, nbformat and ipykernel (pip install -e '.[test]')") from None
    try:
        paths = run_all(sweep_dir, sweep_dir / "notebooks", experiment=experiment)
    except NotebookError as exc:
        print(f"rampctl figures: notebook failed: {exc}", file=sys.stderr)
        return 1
    for path in paths:
        print(f"notebook: {path}")
    return 0


def register_cli(sub: Any, scenario_args: Callable[[argparse.ArgumentParser], None]) -> None:
    """``scenario_args`` is unused: the sweep's manifest holds its scenario."""
    p = add_command(sub, "figures", _cmd_figures, help="draw a sweep's figures (paper Figs 2-9) and write report.md")
    p.add_argument("sweep_dir", metavar="SWEEP_DIR", help="output directory of rampctl sweep (has runs.parquet)")
    p.add_argument(
        "--trajectories",
        metavar="DIR",
        default=None,
        help="rampctl trajectories output for Figs 4-5 (default: SWEEP_DIR/trajectories)",
    )
    p.add_argument("--out", metavar="DIR", default=None, help="figures directory (default: SWEEP_DIR/figures)")
    p.add_argument(
        "--format",
        dest="formats",
        action="append",
        choices=ALL_FORMATS,
        default=None,
        help="file format, repeatable (default: png and svg)",
    )
    p.add_argument(
        "--only",
        action="append",
        default=[],
        metavar="NAME",
        help="draw only this figure, e.g. fig6_decision_time; repeatable",
    )
    p.add_argument("--no-report", action="store_true", help="figures only")
    p.add_argument("--force", action="store_true", help="replace earlier figures and report (only those, nothing else)")
    p.add_argument(
        "--notebooks",
        action="store_true",
        help="also execute analysis/notebooks/*.ipynb on SWEEP_DIR into SWEEP_DIR/notebooks/",
    )
