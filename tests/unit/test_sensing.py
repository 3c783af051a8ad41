"""Sensing (controller/domain/sensing.py) on plain snapshots: perfect by default, range,
seeded noise of the configured size, latency in whole steps."""

from __future__ import annotations

import numpy as np
import pytest

from controller.config import SensingConfig
from controller.domain.sensing import Sensor
from controller.domain.state import Lane, Neighbour, Snapshot, VehicleState


def snapshot(t_s: float, *, fv_x_m: float = 60.0, far_x_m: float = 180.0) -> Snapshot:
    """The AV at x = 50 m + 20 m/s * t, the FV ahead, a vehicle far ahead."""
    av = VehicleState(50.0 + 20.0 * t_s, -3.5, 0.0, 20.0)
    fv = Neighbour("fv", Lane.MAIN, VehicleState(fv_x_m + 20.0 * t_s, 0.0, 0.0, 20.0))
    far = Neighbour("far", Lane.MAIN, VehicleState(far_x_m + 20.0 * t_s, 0.0, 0.0, 25.0))
    return Snapshot(t_s, t_s, av, Lane.RAMP, 4.5, 2.0, fv, None, (far, fv))


def test_perfect_by_default_is_the_snapshot_itself():
    snap = snapshot(0.0)
    assert Sensor(SensingConfig(), step_s=0.1, seed=0).perceive(snap) is snap


def test_vehicles_beyond_the_range_are_not_seen():
    seen = Sensor(SensingConfig(range_m=50.0), step_s=0.1, seed=0).perceive(snapshot(0.0))
    assert [n.vid for n in seen.neighbours] == ["fv"] and seen.fv is not None
    blind = Sensor(SensingConfig(range_m=5.0), step_s=0.1, seed=0).perceive(snapshot(0.0))
    assert blind.neighbours == () and blind.fv is None


def test_noise_has_the_configured_spread_and_the_seed_fixes_it():
    cfg = SensingConfig(position_noise_m=0.5, speed_noise_mps=0.2)
    sensor = Sensor(cfg, step_s=0.1, seed=7)
    errors = np.array(
        [
            (n.state.x_m - (60.0 + 2.0 * k), n.state.y_m, n.state.speed_mps - 20.0)
            for k in range(2000)
            for n in [sensor.perceive(snapshot(0.1 * k)).fv]
            if n is not None
        ]
    )
    assert errors.mean(axis=0) == pytest.approx([0.0, 0.0, 0.0], abs=0.05)
    assert errors.std(axis=0) == pytest.approx([0.5, 0.5, 0.2], rel=0.05)
    again = Sensor(cfg, step_s=0.1, seed=7).perceive(snapshot(0.0))
    assert again == Sensor(cfg, step_s=0.1, seed=7).perceive(snapshot(0.0))
    assert again != Sensor(cfg, step_s=0.1, seed=8).perceive(snapshot(0.0))
    assert again.av == snapshot(0.0).av  # the AV's own state is exact


def test_latency_shows_the_surroundings_whole_steps_late():
    sensor = Sensor(SensingConfig(latency_s=0.3), step_s=0.1, seed=0)
    seen = [sensor.perceive(snapshot(0.1 * k)) for k in range(6)]
    assert seen[0].fv.state.x_m == 60.0  # at the start, the oldest there is
    assert [s.fv.state.x_m for s in seen[3:]] == pytest.approx([60.0, 62.0, 64.0])  # 3 steps old
    assert seen[5].av.x_m == pytest.approx(60.0)  # the AV itself is now
