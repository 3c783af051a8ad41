"""Run the analysis notebooks on a sweep directory (tests, ``rampctl figures --notebooks``).

Notebooks read ``SWEEP_DIR`` from their cell tagged ``parameters`` (default: the
``RAMP_SWEEP_DIR`` environment variable, else ``results/paper``); :func:`run_notebook`
inserts an ``injected-parameters`` cell after it, the papermill convention, so the
executed copy records what it ran on.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import nbformat
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

NOTEBOOK_DIR = Path(__file__).resolve().parent / "notebooks"
# every notebook, with the experiment whose sweeps it reads (docs/traffic.md)
NOTEBOOK_EXPERIMENTS = {
    "paper_figures.ipynb": "paper",
    "merge_surroundings.ipynb": "paper",
    "traffic_impact.ipynb": "traffic",
}
NOTEBOOKS = tuple(NOTEBOOK_EXPERIMENTS)


def notebooks_for(experiment: str) -> tuple[str, ...]:
    return tuple(n for n, e in NOTEBOOK_EXPERIMENTS.items() if e == experiment)


class NotebookError(RuntimeError):
    """A notebook cell failed (the executed copy is not written)."""


def inject_parameters(nb: nbformat.NotebookNode, **values: Any) -> None:
    """Insert ``NAME = value`` lines (paths as ``Path``) after the ``parameters`` cell."""
    lines = ["from pathlib import Path"]
    lines += [f"{k} = Path({str(v)!r})" if isinstance(v, Path) else f"{k} = {v!r}" for k, v in values.items()]
    cell = nbformat.v4.new_code_cell(  # type: ignore[no-untyped-call]  # nbformat: new_code_cell unannotated
        "\n".join(lines), metadata={"tags": ["injected-parameters"]}
    )
    at = next((i + 1 for i, c in enumerate(nb.cells) if "parameters" in c.get("metadata", {}).get("tags", [])), 0)
    nb.cells.insert(at, cell)


def run_notebook(
    path: Path, *, sweep_dir: Path, timeout_s: float = 600.0, kernel_name: str = "python3"
) -> nbformat.NotebookNode:
    """Execute the notebook at ``path`` on ``sweep_dir`` (in the notebook's directory); returns
    the executed notebook. nbclient raises ``CellExecutionError`` when a cell fails."""
    nb: nbformat.NotebookNode = nbformat.read(path, as_version=4)  # type: ignore[no-untyped-call]  # nbformat: read unannotated
    inject_parameters(nb, SWEEP_DIR=Path(sweep_dir).resolve())
    NotebookClient(
        nb, timeout=timeout_s, kernel_name=kernel_name, resources={"metadata": {"path": str(Path(path).parent)}}
    ).execute()
    return nb


def run_all(sweep_dir: Path, out_dir: Path, *, experiment: str = "paper", **kwargs: Any) -> list[Path]:
    """Execute the notebooks of ``experiment`` (:data:`NOTEBOOK_EXPERIMENTS`) and save the executed
    copies in ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name in notebooks_for(experiment):
        try:
            nb = run_notebook(NOTEBOOK_DIR / name, sweep_dir=sweep_dir, **kwargs)
        except CellExecutionError as exc:
            raise NotebookError(f"{name}: {exc.ename}: {exc.evalue}") from exc
        nbformat.write(nb, out_dir / name)  # type: ignore[no-untyped-call]  # nbformat: write unannotated
        written.append(out_dir / name)
    return written
