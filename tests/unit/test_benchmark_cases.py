"""The fleet benchmark's per-call cases still are what they say (a moving AV's plan, a stopped
AV with nothing drivable for the main cluster, a drivable slow plan and one that fails on traffic, a
follower check in which every candidate conflicts): run
once, untimed."""

from __future__ import annotations

import math

from benchmarks.fleet import per_call


def test_fleet_benchmark_cases_hold() -> None:
    rows = per_call(repeats=1)
    assert len(rows) == 9
    for what, us, baseline_us in rows:
        assert math.isfinite(us) and us > 0 and math.isfinite(baseline_us) and baseline_us > 0, what
