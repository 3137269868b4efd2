"""Sensing mode's first phase (``attacker_planner.approach``): approach while nothing is seen, hold where the swarm
is first seen while the model learns, back off from a defender too near, then the wrapped planner."""

from __future__ import annotations

import numpy as np

from attacker_planner.approach import ApproachParams, SensedPlanner, approach_accel, steer, steer_velocity
from swarm_msgs_py.convert import WorldArrays

TARGET = np.array([0.0, 0.0])


def world(attacker, velocity=(0.0, 0.0), defenders=()):
    defenders = np.asarray(defenders, dtype=np.float64).reshape(-1, 2)
    return WorldArrays(
        0,
        0,
        defenders,
        np.zeros_like(defenders),
        np.asarray(attacker, float),
        np.asarray(velocity, float),
        TARGET,
        10,
        6,
    )


def test_it_drives_towards_the_target_while_it_sees_nothing():
    accel = approach_accel(world([1000.0, 0.0]), ApproachParams(), 0.1)
    np.testing.assert_allclose(accel, [-0.1, 0.0])


def test_it_brakes_and_holds_once_a_defender_is_tracked():
    moving = world([1000.0, 0.0], velocity=[-1.0, 0.0], defenders=[[600.0, 0.0]])
    np.testing.assert_allclose(approach_accel(moving, ApproachParams(), 0.1), [0.1, 0.0])
    still = world([1000.0, 0.0], defenders=[[600.0, 0.0]])
    np.testing.assert_allclose(approach_accel(still, ApproachParams(), 0.1), [0.0, 0.0])


def test_a_standoff_lets_it_approach_until_a_defender_is_that_near():
    far = world([1000.0, 0.0], defenders=[[600.0, 0.0]])
    np.testing.assert_allclose(approach_accel(far, ApproachParams(standoff_px=300.0), 0.1), [-0.1, 0.0])


def test_it_backs_off_from_a_defender_within_the_retreat_distance():
    near = world([1000.0, 0.0], defenders=[[1000.0, 50.0], [600.0, 0.0]])
    np.testing.assert_allclose(approach_accel(near, ApproachParams(), 0.1), [0.0, -0.1])


def test_steer_reaches_the_desired_velocity_within_the_limit():
    accel = steer(np.array([0.5, 0.0]), np.array([0.55, 0.0]), 0.1)
    np.testing.assert_allclose(steer_velocity(np.array([0.5, 0.0]), accel), [0.55, 0.0])


class Inner:
    """A planner that counts its decisions."""

    def __init__(self) -> None:
        self.counts = {"decisions": 0}
        self.last_candidates = 7

    def plan(self, world, output, clock):
        self.counts = {"decisions": self.counts["decisions"] + 1}
        return np.array([0.01, 0.02])


def test_the_wrapped_planner_decides_from_the_models_first_output_on():
    sensed = SensedPlanner(Inner(), ApproachParams(observe_s=0.0), 0.1)
    w = world([1000.0, 0.0], defenders=[[600.0, 0.0]])
    np.testing.assert_allclose(sensed.plan(w, None, None), [0.0, 0.0])
    assert sensed.counts["approach_decisions"] == 1 and sensed.last_candidates is None
    np.testing.assert_allclose(sensed.plan(w, {"tick": 0}, None), [0.01, 0.02])
    assert sensed.counts["decisions"] == 1 and sensed.last_candidates == 7


def test_it_holds_for_the_observation_phase_after_the_first_defender_is_tracked():
    """The paper's l (section 4.2.2), counted from the first snapshot with a defender, not from tick 0."""
    sensed = SensedPlanner(Inner(), ApproachParams(), 0.1)
    assert round(sensed.params.observe_s * 60) == 1000
    output = {"tick": 0}
    for tick in (0, 500):  # nothing seen yet: it approaches whatever the model says
        np.testing.assert_allclose(sensed.plan(world([1000.0, 0.0])._replace(tick=tick), output, None), [-0.1, 0.0])
    seen = world([1000.0, 0.0], defenders=[[600.0, 0.0]])
    for tick in (600, 1599):
        np.testing.assert_allclose(sensed.plan(seen._replace(tick=tick), output, None), [0.0, 0.0])
    np.testing.assert_allclose(sensed.plan(seen._replace(tick=1600), output, None), [0.01, 0.02])
    assert sensed.counts["approach_decisions"] == 4 and sensed.counts["decisions"] == 1
