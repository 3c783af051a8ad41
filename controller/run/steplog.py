"""Per-step records of a run: one row per 0.1 s step, stored as ``steps.parquet``."""

from __future__ import annotations

from typing import Any

import pandas as pd


class RunLog:
    """Rows of per-step values, one dict per step, stored as ``steps.parquet``."""

    def __init__(self) -> None:
        self.rows: list[dict[str, Any]] = []

    def append(self, row: dict[str, Any]) -> None:
        self.rows.append(row)

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame.from_records(self.rows)
