"""What makes a function a figure of ``rampctl figures``: the :func:`figure` decorator, which
puts the figure's file stem and title next to the code that draws it."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from matplotlib.figure import Figure

from analysis.load import SweepData

Draw = Callable[[SweepData], Figure]


@dataclass(frozen=True)
class FigureSpec:
    """A figure function (called like one) with what ``rampctl figures`` and the report need."""

    name: str  # file stem in figures/, and --only's value
    title: str  # in the report
    draw: Draw
    experiment: str = "paper"  # the sweeps it is drawn for (SweepData.experiment)

    def __call__(self, data: SweepData) -> Figure:
        return self.draw(data)


def figure(name: str, title: str, *, experiment: str = "paper") -> Callable[[Draw], FigureSpec]:
    """``@figure("fig6_decision_time", "Fig. 6: ...")`` over a function that takes the loaded
    sweep and returns a figure (raising :class:`~analysis.load.MissingData` when the sweep lacks
    what it needs); :data:`analysis.figures.FIGURES` lists it."""

    def spec(draw: Draw) -> FigureSpec:
        return FigureSpec(name, title, draw, experiment)

    return spec
