"""The comparison table equals an independent recomputation from the samples; files round-trip."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from controller.baselines.common import trajectory_profile
from controller.baselines.compare import (
    TABLE_COLUMNS,
    ComparisonConfig,
    build_trajectories,
    compare_trajectories,
    comparison_table,
    write_comparison,
)
from controller.baselines.quintic import quintic_trajectory

COLUMNS = ["method", *TABLE_COLUMNS]


def _local_quartic_derivatives(v, t):
    """1st-3rd derivatives at each sample from np.polyfit of a quartic through 5 samples
    (centred, shifted inward at the ends): the table's definition, computed another way."""
    n = len(t)
    out = np.empty((3, n))
    for i in range(n):
        j0 = min(max(i - 2, 0), n - 5)
        c = np.polyfit(t[j0 : j0 + 5] - t[i], v[j0 : j0 + 5], 4)  # highest power first
        out[:, i] = (c[3], 2.0 * c[2], 6.0 * c[1])
    return out


def _recompute(traj):
    t, x, y = traj.t_s, traj.x_m, traj.y_m
    (x1, x2, x3), (y1, y2, y3) = _local_quartic_derivatives(x, t), _local_quartic_derivatives(y, t)
    speed = np.sqrt(x1**2 + y1**2)
    kappa = (x1 * y2 - y1 * x2) / speed**3
    a_lat, a_lon = kappa * speed**2, (x1 * x2 + y1 * y2) / speed
    # jerk = time derivative of the body-frame accelerations, by the product rule
    j_lat = ((x1 * y3 - y1 * x3) * speed - (x1 * y2 - y1 * x2) * a_lon) / speed**2
    j_lon = ((x2**2 + y2**2 + x1 * x3 + y1 * y3) * speed - (x1 * x2 + y1 * y2) * a_lon) / speed**2
    ds = np.sqrt(np.diff(x) ** 2 + np.diff(y) ** 2)
    length = ds.sum()
    arc = np.concatenate([[0.0], np.cumsum(ds)])
    return {
        "mean_abs_curvature_1pm": np.trapezoid(np.abs(kappa), arc) / length,
        "max_abs_curvature_1pm": np.abs(kappa).max(),
        "curvature_sq_integral_1pm": np.trapezoid(kappa**2, arc),
        "max_lat_accel_mps2": np.abs(a_lat).max(),
        "max_jerk_mps3": np.sqrt(j_lat**2 + j_lon**2).max(),
        "length_m": length,
        "duration_s": t[-1] - t[0],
        "solve_time_s": traj.solve_time_s,
    }, kappa


def test_table_equals_independent_recomputation(spec):
    trajectories = build_trajectories(spec, config=ComparisonConfig(step_s=0.05))
    df = comparison_table(trajectories)
    assert list(df.columns) == COLUMNS
    assert list(df["method"]) == ["quintic", "bezier", "bspline", "mpc", "nmpc"]
    for name, traj in trajectories.items():
        expected, kappa = _recompute(traj)
        row = df.set_index("method").loc[name]
        for col, value in expected.items():
            assert row[col] == pytest.approx(value, rel=1e-7, abs=1e-12), (name, col)
        assert trajectory_profile(traj).curvature_1pm == pytest.approx(kappa, rel=1e-7, abs=1e-12)
        assert row["duration_s"] == pytest.approx(spec.duration_s)
        assert 70.0 < row["length_m"] < 70.5  # a 3.5 m lane change over 70 m
        assert row["solve_time_s"] > 0.0


def test_compare_trajectories_is_the_table_of_the_built_trajectories(spec):
    cfg = ComparisonConfig(step_s=0.1)
    df = compare_trajectories(spec, config=cfg)
    again = comparison_table(build_trajectories(spec, config=cfg))
    cols = [c for c in COLUMNS if c not in ("method", "solve_time_s")]
    pd.testing.assert_frame_equal(df[cols], again[cols], rtol=1e-9)  # deterministic solvers


def test_write_comparison_round_trip(spec, tmp_path):
    trajectories = build_trajectories(spec, config=ComparisonConfig(step_s=0.1))
    df = comparison_table(trajectories)
    paths = write_comparison(df, trajectories, tmp_path / "out")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "trajectories.csv",
        "trajectories.parquet",
        "trajectory_samples.parquet",
    ]
    pd.testing.assert_frame_equal(pd.read_parquet(paths["table_parquet"]), df)
    pd.testing.assert_frame_equal(pd.read_csv(paths["table_csv"]), df, rtol=1e-12)
    samples = pd.read_parquet(paths["samples_parquet"])
    assert list(samples.columns) == ["method", "t_s", "x_m", "y_m", "heading_rad", "speed_mps", "curvature_1pm"]
    for name, traj in trajectories.items():
        part = samples[samples["method"] == name]
        assert part["x_m"].to_numpy() == pytest.approx(traj.x_m)
        assert part["curvature_1pm"].to_numpy() == pytest.approx(_recompute(traj)[1], rel=1e-7, abs=1e-12)


def test_quintic_meets_eq7_boundary_conditions(moving_start_spec):
    spec, s = moving_start_spec, moving_start_spec.start
    traj = quintic_trajectory(spec, step_s=0.02)
    assert (traj.x_m[0], traj.y_m[0], traj.heading_rad[0], traj.speed_mps[0]) == pytest.approx(
        (s.x_m, s.y_m, s.heading_rad, s.speed_mps), abs=1e-12
    )
    assert (traj.x_m[-1], traj.y_m[-1], traj.heading_rad[-1], traj.speed_mps[-1]) == pytest.approx(
        (spec.x_end_m, spec.y_end_m, 0.0, spec.v_end_mps), abs=1e-9
    )
    # Start curvature tan(delta)/L (eq. 7's y'' condition) and along-path acceleration a_s
    # (eq. 7's x-t condition with the corrected sign); measured from samples, so approximately.
    prof = trajectory_profile(traj)
    assert prof.curvature_1pm[0] == pytest.approx(np.tan(s.steer_rad) / spec.wheelbase_m, rel=1e-4)
    assert prof.lon_accel_mps2[0] == pytest.approx(s.accel_mps2, rel=1e-4)
    assert abs(prof.curvature_1pm[-1]) < 1e-6 and abs(prof.lon_accel_mps2[-1]) < 1e-4
