"""The gap rollouts (:func:`controller.planning.decision.evaluate_gaps`: the cars' motion on arrays
for every step at once, each gap's recursion on floats, a gap left once it can never be ready)
against the step-by-step reference (tests/oracles/gap_reference.py): the same options bit for bit
on random scenes, under both follower models of the gap rule and both approach laws."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controller.config import Scenario
from controller.planning.decision import Car, CarColumns, GapRules, evaluate_gap, evaluate_gaps
from tests.oracles import gap_reference

SC = Scenario()


@pytest.fixture(scope="module", params=["idm_follower", "constant_speed", "least_acceleration"])
def rules(request, paper_road):
    r = GapRules.from_scenario(SC, paper_road)
    assert r.follower_reaction_s is not None  # the paper's prediction: followers react
    if request.param == "least_acceleration":  # the other approach law (decision.approach)
        return dataclasses.replace(r, approach="least_acceleration")
    return r if request.param == "idm_follower" else dataclasses.replace(r, follower_reaction_s=None)


speeds = st.floats(0.0, 35.0)
cars = st.builds(
    Car,
    vid=st.text("abc", min_size=1, max_size=3),
    x_m=st.floats(-150.0, 260.0),
    speed_mps=speeds,
    length_m=st.floats(3.0, 12.0),
    accel_mps2=st.one_of(st.just(0.0), st.floats(-1.0, 2.5)),
    speed_cap_mps=st.one_of(st.just(math.inf), st.floats(10.0, 40.0)),
    react_at_s=st.one_of(st.just(math.inf), st.floats(0.0, 8.0)),
    react_speed_mps=speeds,
    react_decel_mps2=st.floats(0.5, 4.0),
)


# random scenes: the AV anywhere from before the ramp to past its end, a ramp-lane leader or none, and
# up to 7 main-lane cars
scenes = given(
    x=st.floats(-60.0, 185.0),
    v=speeds,
    ramp_leader=st.one_of(st.none(), cars),
    main=st.lists(cars, max_size=7, unique_by=lambda c: c.x_m),
)
many = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@many
@scenes
def test_vectorised_rollouts_equal_the_scalar_reference(rules, x, v, ramp_leader, main):
    got = evaluate_gaps(rules, x_m=x, speed_mps=v, ramp_leader=ramp_leader, main=main)
    want = gap_reference.evaluate_gaps(rules, x_m=x, speed_mps=v, ramp_leader=ramp_leader, main=main)
    assert got == want  # every field, floats compared exactly


def test_dense_main_lane_scenes_equal_the_reference_and_cover_every_outcome(rules):
    """Scenes like the traffic experiment's (a main lane at 1200-1800 veh/h in sensing range, the
    AV on the ramp, often behind a ramp-lane leader): equal, and among them gaps that are ready at
    once, later and never, so each branch of the rollout is exercised."""
    rng = np.random.default_rng(7)
    outcomes = {"now": 0, "later": 0, "never": 0}
    for _ in range(150):
        av_x, av_v = rng.uniform(0.0, 175.0), rng.uniform(0.0, 26.0)
        pos = av_x - 100.0 + np.cumsum(rng.uniform(12.0, 45.0, size=rng.integers(1, 9)))
        main = [
            Car(f"m{i}", float(p), float(rng.uniform(8.0, 30.0)), 4.5, float(max(rng.normal(0.2, 0.4), 0.0)), 27.8)
            for i, p in enumerate(pos)
        ]
        lead = None if rng.random() < 0.4 else Car("r", av_x + rng.uniform(6.0, 60.0), rng.uniform(0.0, 20.0), 4.5)
        got = evaluate_gaps(rules, x_m=av_x, speed_mps=av_v, ramp_leader=lead, main=main)
        assert got == gap_reference.evaluate_gaps(rules, x_m=av_x, speed_mps=av_v, ramp_leader=lead, main=main)
        for o in got:
            outcomes["never" if not o.feasible else "now" if o.ready_s == 0.0 else "later"] += 1
    assert min(outcomes.values()) >= 20, outcomes


@many
@scenes
def test_one_gap_rolled_out_alone_is_its_option_among_all(rules, x, v, ramp_leader, main):
    """``evaluate_gap`` (what a kept gap is rolled out with between the rollouts of every gap,
    decision.gap_period_s): each gap's option, every float equal, from its two cars alone."""
    for o in evaluate_gaps(rules, x_m=x, speed_mps=v, ramp_leader=ramp_leader, main=main):
        alone = evaluate_gap(rules, x_m=x, speed_mps=v, ramp_leader=ramp_leader, leader=o.leader, follower=o.follower)
        assert alone == o or (math.isnan(alone.accel_mps2) and math.isnan(o.accel_mps2))


def test_gaps_of_dense_scenes_rolled_out_alone_cover_ready_now_later_and_never(rules):
    """The same on traffic-like scenes, where every outcome occurs."""
    rng = np.random.default_rng(11)
    outcomes = {"now": 0, "later": 0, "never": 0}
    for _ in range(150):
        av_x, av_v = rng.uniform(0.0, 175.0), rng.uniform(0.0, 26.0)
        pos = av_x - 100.0 + np.cumsum(rng.uniform(12.0, 45.0, size=rng.integers(1, 9)))
        main = [Car(f"m{i}", float(p), float(rng.uniform(8.0, 30.0)), 4.5, 0.3, 27.8) for i, p in enumerate(pos)]
        lead = None if rng.random() < 0.4 else Car("r", av_x + rng.uniform(6.0, 60.0), rng.uniform(0.0, 20.0), 4.5)
        for o in evaluate_gaps(rules, x_m=av_x, speed_mps=av_v, ramp_leader=lead, main=main):
            assert (
                evaluate_gap(rules, x_m=av_x, speed_mps=av_v, ramp_leader=lead, leader=o.leader, follower=o.follower)
                == o
            )
            outcomes["never" if not o.feasible else "now" if o.ready_s == 0.0 else "later"] += 1
    assert min(outcomes.values()) >= 20, outcomes


@settings(max_examples=300, deadline=None)
@given(car=cars, t=st.lists(st.floats(0.0, 20.0), min_size=1, max_size=6))
def test_car_columns_move_as_the_car(car, t):
    with np.errstate(all="ignore"):  # the branches np.where does not take
        x, v = CarColumns.of([car, None, car]).state(np.array(t)[:, None])
    assert x[:, 0].tolist() == [car.at(s) for s in t] == x[:, 2].tolist()
    assert v[:, 0].tolist() == [car.speed_at(s) for s in t]
