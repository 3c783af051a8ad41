"""controller.fields.from_fields: the tracker's gains and the baselines' limits taken from the
scenario by name, and the errors that keep a renamed key from leaving a default in place."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from controller.baselines.common import MAX_STEER_RATE_RADPS, VehicleLimits
from controller.config import load_scenario
from controller.fields import from_fields
from controller.run.vehicle import gains_of


def test_gains_and_limits_carry_the_scenarios_values(paper_toml):
    sc = load_scenario(
        paper_toml,
        [
            "tracking.k_lat_1ps=3.25",
            "tracking.max_steer_rate_radps=0.7",
            "vehicle.max_steer_rad=0.45",
            "vehicle.max_accel_mps2=2.5",
            "vehicle.max_decel_mps2=5.5",
            "vehicle.min_speed_mps=1.5",
            "vehicle.max_speed_mps=30.0",
        ],
    )
    g = gains_of(sc)
    assert (g.k_lat_1ps, g.k_heading, g.soft_speed_mps, g.k_position_1ps) == (
        3.25,
        sc.tracking.k_heading,
        sc.tracking.soft_speed_mps,
        sc.tracking.k_position_1ps,
    )
    assert (g.max_steer_rad, g.max_steer_rate_radps, g.max_accel_mps2, g.max_decel_mps2, g.max_speed_mps) == (
        0.45,
        0.7,
        2.5,
        5.5,
        30.0,
    )
    lim = VehicleLimits.from_vehicle_config(sc.vehicle)
    assert lim == VehicleLimits(0.45, 2.5, 5.5, 1.5, 30.0, MAX_STEER_RATE_RADPS)  # the tracker's rate is not theirs


@dataclass(frozen=True)
class _Target:
    a_m: float
    b_s: float = 1.0


@dataclass(frozen=True)
class _A:
    a_m: float = 2.0


@dataclass(frozen=True)
class _B:
    b_s: float = 3.0


def test_each_field_from_the_one_source_that_has_it_or_given():
    assert from_fields(_Target, _A(), _B()) == _Target(2.0, 3.0)
    assert from_fields(_Target, _A(), b_s=4.0) == _Target(2.0, 4.0)


def test_a_field_no_source_has_is_an_error_even_with_a_default():
    with pytest.raises(TypeError, match=r"_Target\.b_s: in none of the sources"):
        from_fields(_Target, _A())


def test_a_field_two_sources_have_is_an_error():
    with pytest.raises(TypeError, match=r"_Target\.a_m: in each of _A, _A"):
        from_fields(_Target, _A(), _A(), _B())
