"""The ``idm_follower`` prediction by blocks of time rows, and the follower check that stops once
every candidate conflicts, give what the plain integration and the full check gave, bit for bit
(docs/performance.md, "Fleets": exact savings)."""

import numpy as np
import pytest

from controller.config import FollowerConfig
from controller.domain.prediction import EgoMotion, _states, predict, predict_blocks
from controller.domain.state import Lane, Neighbour, VehicleState
from controller.methods.proposed import ProposedMethod
from tests.oracles.idm_follower_reference import full_follower_check, idm_followers

FIELDS = ("x_m", "y_m", "speed_mps", "length_m", "width_m")


def _scene(rng: np.random.Generator, columns: int, irregular: bool):
    """Main-lane vehicles around an AV changing lanes from the ramp lane (y = -3.5) to the main
    lane (y = 0) along ``columns`` candidate motions: some vehicles behind it (they react), some
    braking hard on their own, the times at the simulation's step or irregular (substeps)."""
    n = int(rng.integers(1, 6))
    neighbours = [
        Neighbour(
            f"m{i}",
            Lane.MAIN,
            VehicleState(
                x_m=float(rng.uniform(-60.0, 60.0)),
                y_m=float(rng.choice([0.0, -3.5]) + rng.normal(0.0, 0.2)),
                heading_rad=float(rng.normal(0.0, 0.02)),
                speed_mps=float(rng.choice([0.0, rng.uniform(0.0, 30.0)])),
                accel_mps2=float(rng.choice([0.0, rng.uniform(-9.0, 2.0)])),
            ),
            length_m=float(rng.uniform(4.0, 12.0)),
            width_m=float(rng.uniform(1.6, 2.5)),
        )
        for i in range(n)
    ]
    if irregular:
        t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.02, 0.35, size=int(rng.integers(5, 40))))])
    else:
        t = np.arange(0.0, float(rng.uniform(2.0, 12.0)), 0.1)
    v0 = rng.uniform(0.0, 25.0, size=columns)
    accel = rng.uniform(-3.0, 2.0, size=columns)
    v = np.maximum(v0 + accel * t[:, None], 0.0)
    x = rng.uniform(-10.0, 10.0, size=columns) + np.cumsum(v, axis=0) * 0.1
    T = rng.uniform(2.0, 8.0, size=columns)
    u = np.clip(t[:, None] / T, 0.0, 1.0)
    y = -3.5 + 3.5 * u**3 * (10.0 - 15.0 * u + 6.0 * u * u)
    if columns == 1 and rng.random() < 0.5:  # the times' shape alone
        x, y, v = x[:, 0], y[:, 0], v[:, 0]
    return neighbours, t, EgoMotion(x_m=x, y_m=y, speed_mps=v, length_m=4.5)


@pytest.mark.parametrize("seed", range(120))
def test_blocks_give_the_plain_integration_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    neighbours, t, ego = _scene(rng, columns=int(rng.choice([1, 7, 40])), irregular=seed % 3 == 0)
    f = FollowerConfig(reaction_s=float(rng.choice([0.1, 1.0])), max_decel_mps2=float(rng.choice([2.0, 4.5])))
    st = _states(neighbours)  # x, y, heading, speed, acceleration, length, width per row
    ref = idm_followers(st, t, ego, f)
    whole = predict(neighbours, t, model="idm_follower", ego=ego, follower=f)
    for name in FIELDS:
        assert getattr(whole, name).tobytes() == getattr(ref, name).tobytes(), name
    for rows in (1, 3, 10, len(t)):
        blocks = list(predict_blocks(neighbours, t, model="idm_follower", ego=ego, follower=f, rows=rows))
        assert [b.start for b, _ in blocks] == list(range(0, len(t), rows))
        for name in ("x_m", "y_m", "speed_mps"):
            joined = np.concatenate([getattr(p, name) for _, p in blocks], axis=1)
            assert joined.tobytes() == getattr(ref, name).tobytes(), (rows, name)


def test_the_scenes_exercise_every_branch():
    """Some vehicles react to the AV and brake, some brake on their own to a stop, some keep their
    speed: the comparison above covers each branch of the integration."""
    reacting = braking = steady = 0
    for seed in range(120):
        rng = np.random.default_rng(seed)
        neighbours, t, ego = _scene(rng, columns=int(rng.choice([1, 7, 40])), irregular=seed % 3 == 0)
        pred = predict(neighbours, t, model="idm_follower", ego=ego)
        for i, o in enumerate(neighbours):
            slowed = pred.speed_mps[i, -1] < o.state.speed_mps - 0.5
            own = o.state.accel_mps2 < -FollowerConfig().emergency_decel_mps2
            braking += bool(own and np.all(slowed))
            reacting += bool(not own and np.any(slowed))
            steady += bool(not np.any(slowed))
    assert min(reacting, braking, steady) >= 10, (reacting, braking, steady)


def test_the_follower_check_stops_early_with_the_same_verdicts(paper, paper_road):
    """The check stops once every column conflicts; any column's verdict is its own (the
    candidates ``_admissible`` leaves out cannot change the others')."""
    method = ProposedMethod(paper, paper_road)
    assert paper.planner.prediction == "idm_follower"
    all_conflict = mixed = 0
    for seed in range(80):
        rng = np.random.default_rng(1000 + seed)
        followers, t, ego = _scene(rng, columns=int(rng.choice([1, 30])), irregular=False)
        x, y, v = (np.asarray(a).reshape(len(t), -1) for a in (ego.x_m, ego.y_m, ego.speed_mps))
        want = full_follower_check(method, t, x, y, v, followers)
        got = method._follower_conflicts(t, x, y, v, followers)
        np.testing.assert_array_equal(got, want)
        all_conflict += bool(want.all())
        mixed += bool(want.any() and not want.all())
        keep = rng.random(x.shape[1]) < 0.5
        if keep.any():
            part = method._follower_conflicts(t, x[:, keep], y[:, keep], v[:, keep], followers)
            np.testing.assert_array_equal(part, want[keep])
    assert all_conflict >= 10 and mixed >= 5, (all_conflict, mixed)
