"""Shared fixtures: the project's paths and small scenarios."""

from __future__ import annotations

from pathlib import Path

import pytest

from controller.config import Scenario, load_scenario

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def paper_toml() -> Path:
    return ROOT / "scenarios" / "paper.toml"


@pytest.fixture(scope="session")
def paper(paper_toml: Path) -> Scenario:
    return load_scenario(paper_toml)


@pytest.fixture(scope="session")
def quick(paper_toml: Path) -> Scenario:
    """The paper scenario with a short warm-up, for loop tests."""
    return load_scenario(paper_toml, ["run.warmup_s=10.0"])
