"""Neighbour prediction over a time grid."""

import math

import numpy as np
import pytest

from controller.config import FollowerConfig
from controller.domain.prediction import EgoMotion, predict
from controller.domain.state import Neighbour, VehicleState


def _nb(x, y, h, v, a=0.0, length=4.5, width=2.0):
    return Neighbour(
        "n", 1, VehicleState(x_m=x, y_m=y, heading_rad=h, speed_mps=v, accel_mps2=a), length_m=length, width_m=width
    )


def test_constant_velocity_follows_the_heading():
    obs = [_nb(50.0, 0.0, 0.0, 22.0), _nb(30.0, -3.5, 0.1, 20.0, a=-3.0, length=12.0)]
    t = np.linspace(0, 5, 11).reshape(11, 1) * np.ones((1, 4))
    p = predict(obs, t)
    assert p.x_m.shape == p.y_m.shape == p.speed_mps.shape == (2, 11, 4)
    np.testing.assert_allclose(p.x_m[0], 50.0 + 22.0 * t)
    np.testing.assert_allclose(p.y_m[0], 0.0)
    np.testing.assert_allclose(p.x_m[1], 30.0 + 20.0 * math.cos(0.1) * t)
    np.testing.assert_allclose(p.y_m[1], -3.5 + 20.0 * math.sin(0.1) * t)
    np.testing.assert_allclose(p.speed_mps[1], 20.0)  # acceleration ignored in this model
    np.testing.assert_array_equal(p.length_m, [4.5, 12.0])
    assert p.count == 2


def test_constant_acceleration_stops_and_never_reverses():
    obs = [_nb(100.0, 0.0, 0.0, 10.0, a=-2.0), _nb(0.0, 0.0, 0.0, 10.0, a=1.0)]
    t = np.array([0.0, 2.0, 5.0, 8.0])
    p = predict(obs, t, model="constant_acceleration")
    # braking: stops after 5 s having covered v^2 / (2|a|) = 25 m, then stays
    np.testing.assert_allclose(p.x_m[0], [100.0, 116.0, 125.0, 125.0])
    np.testing.assert_allclose(p.speed_mps[0], [10.0, 6.0, 0.0, 0.0])
    # accelerating: x = v t + a t^2 / 2
    np.testing.assert_allclose(p.x_m[1], 10.0 * t + 0.5 * t**2)
    np.testing.assert_allclose(p.speed_mps[1], 10.0 + t)
    assert np.all(np.diff(p.x_m, axis=1) >= 0)


def test_no_neighbours_gives_empty_arrays():
    p = predict([], np.zeros((3, 2)))
    assert p.x_m.shape == (0, 3, 2) and p.count == 0


def test_unknown_model_is_rejected():
    with pytest.raises(ValueError, match="unknown prediction model"):
        predict([_nb(0, 0, 0, 1)], [0.0], model="telepathy")


# -- idm_follower ------------------------------------------------------------------------------
F = FollowerConfig()


def _follower_oracle(x0: float, v0: float, t: np.ndarray, ego_x, ego_y, ego_v, *, y0: float = 0.0, length=4.5):
    """One follower integrated in 0.1 s steps in plain floats, each step from the states at its
    start (the model's words, not its code)."""
    x, v, since, out = x0, v0, None, []
    h = 0.1
    for k in range(round(t[-1] / h) + 1):
        tk = k * h
        out.append((x, v))
        xa, ya, va = (float(np.interp(tk, t, e)) for e in (ego_x, ego_y, ego_v))
        gap = xa - length - x
        if abs(ya - y0) < F.reacts_within_m and gap > 0:
            since = tk if since is None else since
        else:
            since = None
        acc = 1.0 - (v / v0) ** F.delta
        if since is not None and tk - since >= F.reaction_s - 1e-9:
            root = 2 * math.sqrt(F.accel_mps2 * F.comfort_decel_mps2)
            s_star = F.min_gap_m + max(0.0, v * F.time_headway_s + v * (v - va) / root)
            acc -= (s_star / max(gap, 0.1)) ** 2
        acc = min(max(F.accel_mps2 * acc, -F.max_decel_mps2), F.accel_mps2)
        v_new = max(v + acc * h, 0.0)
        x += 0.5 * (v + v_new) * h
        v = v_new
    return np.array(out)


def test_idm_follower_without_the_av_is_constant_velocity_except_hard_braking():
    obs = [_nb(50.0, 0.0, 0.0, 22.0, a=-3.0), _nb(30.0, -3.5, 0.0, 20.0, a=-5.0)]  # following; emergency
    t = np.linspace(0, 8, 17)
    a = predict(obs, t, model="idm_follower")
    np.testing.assert_array_equal(a.x_m[0], predict(obs[:1], t).x_m[0])  # car following is not an emergency
    np.testing.assert_allclose(a.x_m[1], predict(obs[1:], t, model="constant_acceleration").x_m[0])
    np.testing.assert_allclose(a.speed_mps[1][-1], 0.0)  # 20 m/s at 5 m/s^2: stopped after 4 s
    # with the AV's motion as well: the braking leader goes on braking, a follower would too
    ego = EgoMotion(x_m=10.0 + 20.0 * t, y_m=np.zeros_like(t), speed_mps=np.full_like(t, 20.0), length_m=4.5)
    b = predict(
        [_nb(60.0, 0.0, 0.0, 22.0, a=-8.0), _nb(0.0, -3.5, 0.0, 22.0, a=-8.0)], t, model="idm_follower", ego=ego
    )
    assert b.speed_mps[0][-1] == 0.0 and b.x_m[0][-1] == pytest.approx(60.0 + 22.0**2 / 16.0, abs=0.6)
    # ... but a follower's braking is not taken to go on (it may well stop braking)
    np.testing.assert_allclose(b.speed_mps[1], 22.0)


def test_a_follower_reacts_after_its_reaction_time_and_brakes_within_its_limit():
    t = np.round(np.arange(0, 61) * 0.1, 10)
    # the AV cuts in 20 m ahead of a 26 m/s follower at 20 m/s, already in its lane
    ex, ey, ev = 30.0 + 20.0 * t, np.zeros_like(t), np.full_like(t, 20.0)
    ego = EgoMotion(x_m=ex, y_m=ey, speed_mps=ev, length_m=4.5)
    p = predict([_nb(5.5, 0.0, 0.0, 26.0), _nb(80.0, 0.0, 0.0, 24.0)], t, model="idm_follower", ego=ego)
    want = _follower_oracle(5.5, 26.0, t, ex, ey, ev)
    np.testing.assert_allclose(p.x_m[0], want[:, 0], atol=1e-9)
    np.testing.assert_allclose(p.speed_mps[0], want[:, 1], atol=1e-9)
    react = t < F.reaction_s + 0.1 - 1e-9  # it brakes from the step that starts at its reaction time
    np.testing.assert_allclose(p.speed_mps[0][react], 26.0)  # before: constant speed
    assert np.diff(p.speed_mps[0]).min() >= -F.max_decel_mps2 * 0.1 - 1e-12
    assert p.speed_mps[0][-1] < 21.0  # it has slowed toward the AV's speed
    np.testing.assert_allclose(p.x_m[1], 80.0 + 24.0 * t)  # a leader never reacts


def test_a_follower_in_the_other_lane_does_not_react():
    t = np.round(np.arange(0, 31) * 0.1, 10)
    ego = EgoMotion(x_m=40.0 + 20.0 * t, y_m=np.full_like(t, -3.5), speed_mps=np.full_like(t, 20.0), length_m=4.5)
    p = predict([_nb(20.0, 0.0, 0.0, 26.0)], t, model="idm_follower", ego=ego)
    np.testing.assert_allclose(p.x_m[0], 20.0 + 26.0 * t)


def test_candidates_as_columns_are_predicted_independently():
    t = np.round(np.arange(0, 41) * 0.1, 10)
    lat = np.stack([np.full_like(t, -3.5), np.minimum(-3.5 + 2.0 * t, 0.0)], axis=1)  # stays / changes lanes
    ex = np.stack([40.0 + 20.0 * t] * 2, axis=1)
    ego = EgoMotion(x_m=ex, y_m=lat, speed_mps=np.full_like(ex, 20.0), length_m=4.5)
    both = predict([_nb(15.0, 0.0, 0.0, 25.0)], t, model="idm_follower", ego=ego)
    assert both.x_m.shape == (1, 41, 2)
    for j in range(2):
        one = predict(
            [_nb(15.0, 0.0, 0.0, 25.0)],
            t,
            model="idm_follower",
            ego=EgoMotion(x_m=ex[:, j], y_m=lat[:, j], speed_mps=np.full(41, 20.0), length_m=4.5),
        )
        np.testing.assert_allclose(both.x_m[0, :, j], one.x_m[0], atol=1e-12)
    assert both.speed_mps[0, -1, 1] < both.speed_mps[0, -1, 0] == 25.0
    with pytest.raises(ValueError, match="time axis"):
        predict([_nb(0, 0, 0, 1)], 1.0, model="idm_follower", ego=ego)


def _braking_written_out(neighbours, t, brake):
    """The constant-acceleration motion as first written (the oracle): the stopping time always."""
    st = np.array([(o.state.x_m, o.state.y_m, o.state.heading_rad, o.state.speed_mps) for o in neighbours])
    x0, y0, h, v0 = (st[:, i, None] for i in range(4))
    a = np.asarray(brake, dtype=float)[:, None]
    t_stop = np.where(a < 0, -v0 / np.where(a < 0, a, -1.0), np.inf)
    tc = np.minimum(t, t_stop)
    dist = v0 * tc + 0.5 * a * tc * tc
    return x0 + np.cos(h) * dist, y0 + np.sin(h) * dist, np.maximum(v0 + a * tc, 0.0)


@pytest.mark.parametrize("model", ["constant_acceleration", "idm_follower"])
@pytest.mark.parametrize("braking", [False, True])
def test_prediction_is_the_written_out_motion_bit_for_bit(model, braking):
    """Nobody braking skips the stopping time (min(t, inf) is t): the same numbers either way."""
    rng = np.random.default_rng(int(braking))
    t = np.concatenate([[0.0, -0.0], rng.uniform(0.0, 8.0, 30)])
    for _ in range(20):
        accel = rng.uniform(0.0, 2.0, 4) * rng.choice([0.0, 1.0], 4)
        if braking:
            accel[rng.integers(0, 4)] = -rng.uniform(0.5, 9.0)
        obs = [
            _nb(rng.uniform(0, 200), rng.choice([0.0, -3.5]), rng.uniform(-0.02, 0.02), rng.uniform(0, 30), a=a)
            for a in accel
        ]
        # idm_follower without the AV: constant velocity unless a vehicle brakes harder than an emergency
        emergency = FollowerConfig().emergency_decel_mps2
        brake = np.where(accel < -emergency, accel, 0.0) if model == "idm_follower" else accel
        got = predict(obs, t, model=model)
        for g, w in zip((got.x_m, got.y_m, got.speed_mps), _braking_written_out(obs, t, brake), strict=True):
            assert g.shape == w.shape and g.tobytes() == w.tobytes()
