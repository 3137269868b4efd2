"""The simulator's sensing model (ARCHITECTURE.md section 11): what the attacker senses of the swarm."""

from __future__ import annotations

import re

import numpy as np
import pytest

from swarm_sim.scenario import load_scenario, tick_stamp_ns
from swarm_sim.sensing import PROFILES, SensingModel, SensingParams
from swarm_sim.world import reset, step


def swarm(defenders: int = 60, ticks: int = 300):
    scenario = load_scenario("medium")
    world = reset(scenario, defenders, np.random.default_rng(0))
    for _ in range(ticks):
        world = step(world, np.zeros(2), scenario, 10**6)
    return scenario, world


def test_the_perfect_sensor_sees_every_defender_exactly_every_tick_with_identities():
    _, world = swarm()
    model = SensingModel(PROFILES["perfect"], np.random.default_rng(1))
    for tick in (300, 301, 302):
        frame = model.sense(tick_stamp_ns(tick), world.attacker_pos, world.defender_pos)
        assert frame is not None and frame.arrival_ns == frame.stamp_ns == tick_stamp_ns(tick)
        np.testing.assert_array_equal(frame.positions, world.defender_pos)
        np.testing.assert_array_equal(frame.ids, np.arange(60))
    assert [f.stamp_ns for f in model.arrived(tick_stamp_ns(302))] == [tick_stamp_ns(t) for t in (300, 301, 302)]
    assert model.arrived(tick_stamp_ns(400)) == []  # each frame once


def test_the_field_sensor_is_noisy_partial_short_sighted_slower_late_and_unordered():
    scenario, world = swarm(240)
    params = PROFILES["field"]
    model = SensingModel(params, np.random.default_rng(2))
    near = world.defender_pos.mean(axis=0) + np.array([300.0, 0.0])  # the attacker beside the swarm
    frames, errors, seen, in_range = [], [], 0, 0
    for _ in range(600):
        world = step(world, np.zeros(2), scenario, 10**6)
        frame = model.sense(tick_stamp_ns(world.tick), near, world.defender_pos)
        if frame is None:
            continue
        frames.append(frame)
        assert frame.ids is None and frame.arrival_ns - frame.stamp_ns == 50_000_000
        assert np.all(np.linalg.norm(frame.positions - near, axis=1) <= params.range_px + 10 * params.sigma_px)
        reach = np.linalg.norm(world.defender_pos - near, axis=1) <= params.range_px
        in_range += int(reach.sum())
        seen += len(frame.positions)
        d = np.linalg.norm(frame.positions[:, None] - world.defender_pos[None, reach], axis=2)
        errors.append(frame.positions - world.defender_pos[reach][d.argmin(axis=1)])
    assert len(frames) == 300  # 30 Hz from a 60 Hz world
    assert np.all(np.diff([f.stamp_ns for f in frames]) >= 33_333_333)
    assert 0.93 < seen / in_range < 0.97
    assert 0 < in_range < 240 * 300  # some of the swarm is out of range
    error = np.concatenate(errors)
    assert abs(error.mean()) < 0.1 and 1.8 < error.std() < 2.2  # per axis, nearest-defender matching shrinks it
    late = model.arrived(frames[-1].stamp_ns)
    assert frames[-1] not in late and model.arrived(frames[-1].arrival_ns)[-1] is frames[-1]


def test_the_same_seed_gives_the_same_frames():
    _, world = swarm(30, 10)
    a, b = (SensingModel(PROFILES["field"], np.random.default_rng(7)) for _ in range(2))
    fa, fb = (m.sense(0, world.defender_pos.mean(axis=0), world.defender_pos) for m in (a, b))
    np.testing.assert_array_equal(fa.positions, fb.positions)


@pytest.mark.parametrize(
    ("field", "value", "accepted"),
    [
        ("sigma_px", -1.0, "a finite number >= 0"),
        ("detection_probability", 1.5, "[0, 1]"),
        ("range_px", float("nan"), "a finite number >= 0"),
        ("rate_hz", float("inf"), "a finite number >= 0"),
    ],
)
def test_a_bad_sensor_setting_names_the_value_and_what_is_accepted(field, value, accepted):
    with pytest.raises(ValueError, match="^" + re.escape(f"{field} {value!r} is out of range: expected {accepted}")):
        SensingParams(**{field: value})
