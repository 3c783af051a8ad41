"""Shared fixtures (the project's paths and small scenarios) and the markers by folder.

``tests/unit`` needs no SUMO; everything under ``tests/sumo`` is marked ``sumo`` (it
starts SUMO through libsumo or traci); everything under ``tests/slow`` is marked both
``sumo`` and ``slow`` (it runs many simulations). ``-m "not sumo"`` is ``tests/unit``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path

import pytest

from controller.config import Scenario, load_scenario
from controller.domain.road import RoadGeometry
from controller.sumo.road import road_for

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
SUMO_DIRS = (TESTS / "sumo", TESTS / "slow")
SLOW_DIR = TESTS / "slow"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        path = Path(item.path).resolve()
        if any(path.is_relative_to(d) for d in SUMO_DIRS):
            item.add_marker(pytest.mark.sumo)
        if path.is_relative_to(SLOW_DIR):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


def _tree_digest(root: Path) -> dict[str, str]:
    return {
        p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
        for p in sorted(root.rglob("*"))
    }


@pytest.fixture(scope="session")
def tree_digest() -> Callable[[Path], dict[str, str]]:
    """Every entry below a directory, hidden ones too, with a digest of each file: what a
    command must leave as it was."""
    return _tree_digest


@pytest.fixture(scope="session")
def paper_toml() -> Path:
    return ROOT / "scenarios" / "paper.toml"


@pytest.fixture(scope="session")
def paper(paper_toml: Path) -> Scenario:
    return load_scenario(paper_toml)


@pytest.fixture(scope="session")
def paper_road(paper: Scenario) -> RoadGeometry:
    """The paper net's geometry, read with sumolib (no SUMO)."""
    return road_for(paper)


@pytest.fixture(scope="session")
def quick(paper_toml: Path) -> Scenario:
    """The paper scenario with a short warm-up, for loop tests."""
    return load_scenario(paper_toml, ["run.warmup_s=10.0"])
