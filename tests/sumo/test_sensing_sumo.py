"""Sensing in a run: noise and latency change what the method does, a seed still gives one
run, and the collision judge and the step log keep the truth."""

from __future__ import annotations

import json

import pandas as pd

from controller.cli import main

NOISY = [
    "--set",
    "sensing.position_noise_m=0.3",
    "--set",
    "sensing.speed_noise_mps=0.3",
    "--set",
    "sensing.latency_s=0.3",
]


def _run(paper_toml, out, *extra):
    args = ["run", str(paper_toml), "--distance", "0", "--seed", "3", "--out", str(out), "--set", "run.warmup_s=10.0"]
    assert main([*args, *extra]) == 0
    return json.loads((out / "summary.json").read_text()), pd.read_parquet(out / "steps.parquet")


def test_noisy_late_sensing_is_reproducible_and_changes_the_drive(paper_toml, tmp_path):
    s1, steps1 = _run(paper_toml, tmp_path / "a", *NOISY)
    s2, steps2 = _run(paper_toml, tmp_path / "b", *NOISY)
    _, perfect = _run(paper_toml, tmp_path / "p")
    assert steps1.equals(steps2) and s1["merged"] and s1["av_caused_collisions"] == 0
    n = min(len(steps1), len(perfect))
    assert (steps1["av_x_m"].iloc[:n] != perfect["av_x_m"].iloc[:n]).any()  # the method saw something else
    # the step log is the truth: the FV's reported position is SUMO's, not a noisy one
    fv_dx = (steps1["fv_x_m"].diff() - steps1["fv_speed_mps"] * 0.1).abs().iloc[1:20]
    assert fv_dx.max() < 0.1
