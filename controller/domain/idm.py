"""Intelligent Driver Model (Treiber, Hennecke, Helbing 2000) for the AV's lane keeping.

Used before the decision (following the ramp-lane leader toward the desired speed,
with the ramp end as a standing obstacle so the AV stops before it rather than
running off the lane) and after the merge (following the main-lane leader).
"""

from __future__ import annotations

import math

from controller.config import IDMConfig


def idm_accel(
    cfg: IDMConfig, *, speed_mps: float, desired_speed_mps: float, gap_m: float | None, leader_speed_mps: float | None
) -> float:
    """IDM acceleration (m/s^2); ``gap_m`` is bumper to bumper, None for a free road."""
    v0 = max(desired_speed_mps, 0.1)
    free: float = 1.0 - (max(speed_mps, 0.0) / v0) ** cfg.delta
    if gap_m is None or leader_speed_mps is None:
        return cfg.max_accel_mps2 * free
    dv = speed_mps - leader_speed_mps
    s_star = cfg.min_gap_m + max(
        0.0,
        speed_mps * cfg.time_headway_s
        + speed_mps * dv / (2.0 * math.sqrt(cfg.max_accel_mps2 * cfg.comfort_decel_mps2)),
    )
    return cfg.max_accel_mps2 * (free - (s_star / max(gap_m, 0.1)) ** 2)


def integrate_longitudinal(
    *, x_m: float, speed_mps: float, accel_mps2: float, dt_s: float, max_speed_mps: float
) -> tuple[float, float, float]:
    """One ballistic step, speed clamped to [0, max]; returns (x, v, effective a)."""
    v_new = min(max(speed_mps + accel_mps2 * dt_s, 0.0), max_speed_mps)
    x_new = x_m + 0.5 * (speed_mps + v_new) * dt_s
    return x_new, v_new, (v_new - speed_mps) / dt_s


def stop_cap_accel(x_m: float, speed_mps: float, *, stop_x_m: float, decel_mps2: float, dt_s: float) -> float:
    """Largest acceleration over the next ``dt_s`` that still lets a vehicle at ``x_m`` stop by
    ``stop_x_m`` braking at ``decel_mps2``: the speed is capped at ``sqrt(2 decel room)``.

    Unlike a standing IDM leader (which brakes from 150 m away at 22 m/s), this leaves the
    speed alone until stopping becomes necessary.
    """
    v_cap = math.sqrt(2.0 * decel_mps2 * max(stop_x_m - x_m, 0.0))
    return (v_cap - speed_mps) / dt_s


def idm_interaction_accel(
    *,
    accel_mps2: float,
    comfort_decel_mps2: float,
    min_gap_m: float,
    time_headway_s: float,
    speed_mps: float,
    gap_m: float,
    leader_speed_mps: float,
) -> float:
    """IDM without its free-road term (its exponent delta -> infinity): ``a (1 - (s*/s)^2)``.

    About ``a`` when the gap is ample, it brakes as IDM does when the gap falls below the
    desired one ``s* = s0 + v T + v dv / (2 sqrt(a b))``; a speed law toward the desired
    speed takes the minimum with it."""
    dv = speed_mps - leader_speed_mps
    s_star = min_gap_m + max(
        0.0, speed_mps * time_headway_s + speed_mps * dv / (2.0 * math.sqrt(accel_mps2 * comfort_decel_mps2))
    )
    return accel_mps2 * (1.0 - (s_star / max(gap_m, 0.1)) ** 2)
