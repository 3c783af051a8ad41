"""One look for every figure: method colours and labels, rc settings, saving.

Figures are plain :class:`matplotlib.figure.Figure` objects (no pyplot, so no global
figure state and no GUI backend); :func:`styled` applies the rc settings only while a
figure is drawn.
"""

from __future__ import annotations

import contextlib
import zlib
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from controller.methods.registry import METHODS

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

TRAJECTORY_LABELS = {
    "quintic": "Quintic (ours)",
    "bezier": "Bezier",
    "bspline": "B-spline",
    "mpc": "MPC",
    "nmpc": "NMPC",
}
# the quintic is the proposed planner's curve: same red
TRAJECTORY_COLORS = {
    "quintic": "#d62728",
    "bezier": "#ff7f0e",
    "bspline": "#9467bd",
    "mpc": "#17becf",
    "nmpc": "#8c564b",
}
VEHICLE_COLORS = {"av": "#d62728", "fv": "#e6b800", "rv": "#7f7f7f"}
LANE_COLORS = {"main": "#dbe9f6", "ramp": "#dcefd9"}
PAPER_COLOR = "#222222"
_FALLBACK = ("#e377c2", "#bcbd22", "#7f7f7f", "#17becf", "#8c564b")

RC: dict[RcKeyType, Any] = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": False,
    "svg.hashsalt": "ramp-planner",  # stable SVG ids: the same data gives the same file
    "savefig.bbox": "tight",
}
FORMATS = ("png", "svg")  # by default
ALL_FORMATS = ("png", "svg", "pdf")  # rampctl figures --format


def _fallback(name: str) -> str:
    return _FALLBACK[zlib.crc32(name.encode()) % len(_FALLBACK)]  # stable across processes, unlike hash()


def method_label(method: str) -> str:
    cls = METHODS.get(method)
    return cls.label if cls is not None else method


def method_color(method: str) -> str:
    cls = METHODS.get(method)
    return cls.color if cls is not None else _fallback(method)


def trajectory_label(method: str) -> str:
    return TRAJECTORY_LABELS.get(method, method)


def trajectory_color(method: str) -> str:
    return TRAJECTORY_COLORS.get(method) or _fallback(method)


def box_and_points(
    ax: Axes,
    values: Sequence[np.ndarray],
    colors: Sequence[str],
    *,
    rng: np.random.Generator,
    width: float = 0.5,
    jitter: float = 0.12,
    size: float = 10.0,
) -> None:
    """A box (quartiles, whiskers, black median) per group at x = 0, 1, ... in its colour,
    and every value as a point jittered by up to ``jitter`` (a seeded ``rng``: the same
    data gives the same picture)."""
    box = ax.boxplot(list(values), positions=range(len(values)), widths=width, patch_artist=True, showfliers=False)
    for patch, c in zip(box["boxes"], colors):
        patch.set(facecolor=c, alpha=0.35, edgecolor=c)
    for med in box["medians"]:
        med.set(color="black")
    for i, (c, v) in enumerate(zip(colors, values)):
        ax.scatter(i + rng.uniform(-jitter, jitter, v.size), v, s=size, color=c, alpha=0.7, zorder=3)


@contextlib.contextmanager
def styled() -> Iterator[None]:
    with matplotlib.rc_context(RC):
        yield


def save(fig: Figure, out_dir: Path, name: str, formats: Sequence[str] = FORMATS) -> tuple[Path, ...]:
    """``out_dir/name.<format>`` for each format; PNG at 150 dpi, SVG without a date (reproducible)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in formats:
        path = out_dir / f"{name}.{ext}"
        meta = {"Date": None} if ext == "svg" else {"Software": None} if ext == "png" else None
        fig.savefig(path, dpi=150, metadata=meta)
        paths.append(path)
    return tuple(paths)
