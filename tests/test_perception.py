"""Sensing mode's input (ARCHITECTURE.md section 11): the robot-style readers and Perception, as a peer's messages
reach them: units, frames, stamps, and every kind of bad input dropped and counted by cause, never raised."""

from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np
import pytest

from swarm_models.perception import MIN_SENSOR_SIGMA_PX, Perception, PerceptionParams, perception_params
from swarm_models.waypoint_inference import WaypointTracker
from swarm_msgs_py.convert import header
from swarm_msgs_py.robot import PoseArray, TrackedDefenders
from swarm_sim import robot_views
from swarm_sim.scenario import PX_S_PER_VELOCITY, TICKS_PER_SECOND, load_scenario, tick_stamp_ns
from swarm_sim.sensing import PROFILES, Detections, SensingModel, sensor_of
from swarm_sim.views import Pose
from swarm_sim.world import reset, step

METRES = 0.05
MS = 1_000_000


def poses(positions_m, stamp_ns, frame="world"):
    msg = PoseArray(header=header(max(stamp_ns, 0)))
    msg.header.frame_id = frame
    if stamp_ns < 0:
        msg.header.stamp.sec = -1
    msg.poses = [Pose() for _ in positions_m]
    for pose, (x, y) in zip(msg.poses, positions_m, strict=True):
        pose.position.x, pose.position.y = float(x), float(y)
    return msg


@pytest.fixture
def world():
    """A medium swarm of 12 after 5 s (spread out along its patrol)."""
    scenario = load_scenario("medium")
    world = reset(scenario, 12, np.random.default_rng(4))
    for _ in range(300):
        world = step(world, np.zeros(2), scenario, 10**6)
    return world


@pytest.fixture
def perception(world):
    p = Perception(PerceptionParams(metres_per_px=METRES, sensor_sigma_px=1.0))
    p.on_odometry(robot_views.odometry(world, 0, METRES), 0.0)
    p.on_goal(robot_views.goal(load_scenario("medium"), 0, METRES), 0.0)
    return p


def test_the_robot_views_read_back_in_the_games_units(world, perception):
    """The simulator's robot-style messages, in metres with a body-frame twist, read back as pixels, the world's
    velocity unit and ticks of ROS time."""
    world = replace(world, attacker_vel=np.array([0.3, -0.4]))
    perception.on_odometry(robot_views.odometry(world, 20 * MS, METRES), 0.02)
    frame = Detections(20 * MS, 20 * MS, world.defender_pos, np.arange(12))
    snapshot = None
    for k in range(3):  # tracks are confirmed on their third hit
        shifted = Detections(20 * MS + k * 1000, 0, world.defender_pos, frame.ids)
        snapshot = perception.on_detections(robot_views.tracked_defenders(shifted, METRES), 0.02, tracked=True)
    assert snapshot is not None and len(snapshot.defender_pos) == 12
    order = np.argsort(snapshot.ids)
    np.testing.assert_allclose(snapshot.defender_pos[order], world.defender_pos, atol=1e-6)
    np.testing.assert_allclose(snapshot.attacker_vel, [0.3, -0.4], atol=1e-9)
    np.testing.assert_allclose(snapshot.target, load_scenario("medium").target, atol=1e-9)
    assert snapshot.tick == round(snapshot.stamp_ns * TICKS_PER_SECOND / 1e9) == 1
    assert np.all(snapshot.position_sigma > 0) and perception.counts()["inputs_dropped"] == 0


def test_an_empty_frame_is_normal_input_and_detections_come_unordered(world, perception):
    assert perception.on_detections(poses([], 10 * MS), 0.01) is not None
    for k in range(1, 4):
        order = np.random.default_rng(k).permutation(12)
        snapshot = perception.on_detections(poses(world.defender_pos[order] * METRES, (10 + k) * MS), 0.01)
    assert len(snapshot.defender_pos) == 12 and perception.counts()["inputs_dropped"] == 0


@pytest.mark.parametrize(
    ("make", "cause"),
    [
        (lambda: poses([[math.nan, 0.0]], 10 * MS), "detections.non_finite"),
        (lambda: poses([[math.inf, 0.0]], 10 * MS), "detections.non_finite"),
        (lambda: poses(np.zeros((9, 2)), 10 * MS), "detections.too_large"),
        (lambda: poses([[1.0, 1.0]], 10 * MS, frame="map"), "detections.frame"),
        (lambda: poses([[1.0, 1.0]], -5), "detections.stamp"),
    ],
)
def test_a_malformed_frame_is_dropped_and_counted_by_cause(make, cause):
    p = Perception(PerceptionParams(max_detections=8))
    assert p.on_detections(make(), 0.0) is None
    counts = p.counts()
    assert counts[f"dropped.{cause}"] == 1 and counts["inputs_dropped"] == 1


def test_stamps_that_go_back_or_jump_far_ahead_are_dropped(perception):
    assert perception.on_detections(poses([], 100 * MS), 0.1) is not None
    assert perception.on_detections(poses([], 50 * MS), 0.2) is None
    assert perception.on_detections(poses([], 100 * MS + 3600 * 10**9), 0.3) is None
    counts = perception.counts()
    assert counts["dropped.detections.not_newer"] == 1 and counts["dropped.detections.stamp_jump"] == 1


def test_odometry_in_another_frame_and_bad_tracked_arrays_are_dropped(world, perception):
    odom = robot_views.odometry(world, 10 * MS, METRES)
    odom.header.frame_id = "odom"
    perception.on_odometry(odom, 0.01)
    bad = TrackedDefenders(header=header(20 * MS), ids=[1, 2], x=[0.0], y=[0.0, 1.0])
    assert perception.on_detections(bad, 0.02, tracked=True) is None
    twice = TrackedDefenders(header=header(30 * MS), ids=[1, 1], x=[0.0, 1.0], y=[0.0, 1.0])
    assert perception.on_detections(twice, 0.03, tracked=True) is None
    counts = perception.counts()
    assert counts["dropped.odom.frame"] == 1 and counts["dropped.detections.lengths"] == 1
    assert counts["dropped.detections.invalid"] == 1


def test_between_frames_the_tracks_are_moved_on_to_the_newest_odometry(world, perception):
    """The planner plans at the odometry's rate: the last frame's tracks moved on at their velocities to each
    newer odometry (Perception.moved_on), the attacker at that odometry; nothing before a frame."""
    assert perception.moved_on() is None
    velocity = np.array([120.0, -60.0])  # px/s, every defender
    for k in range(6):  # 30 Hz frames of a swarm in uniform motion: the tracks learn its velocity
        stamp = (1000 + 33 * k) * MS
        perception.on_odometry(robot_views.odometry(world, stamp, METRES), stamp / 1e9)
        moved = world.defender_pos + velocity * (33 * k / 1000)
        frame = perception.on_detections(poses(moved * METRES, stamp), stamp / 1e9)
    later = stamp + 17 * MS
    moved_world = replace(world, attacker_pos=world.attacker_pos + 3.0)
    perception.on_odometry(robot_views.odometry(moved_world, later, METRES), later / 1e9)
    snapshot = perception.moved_on()
    assert snapshot.stamp_ns == later and snapshot.tick > frame.tick
    np.testing.assert_allclose(snapshot.attacker_pos, world.attacker_pos + 3.0, atol=1e-9)
    order = np.argsort(snapshot.ids)
    expected = world.defender_pos + velocity * ((later - 1000 * MS) / 1e9)
    assert np.abs(snapshot.defender_pos[order] - expected).max() < 0.5
    assert len(perception.tracker.tracks().ids) == 12  # moving on changes no track


def test_frames_wait_for_the_odometry_and_the_goal():
    p = Perception(PerceptionParams())
    assert p.on_detections(poses([[1.0, 2.0]], 10 * MS), 0.01) is None
    assert p.counts()["waiting.no_odometry"] == 1


def test_the_simulators_sensor_and_its_perception():
    assert sensor_of("off", {"sigma_px": None}) is None
    assert sensor_of("field", {"range_px": 600.0}).range_px == 600.0
    assert sensor_of("field", {}).sigma_px == PROFILES["field"].sigma_px
    with pytest.raises(ValueError, match=re.escape("'sensing.sigma_px' = 2.0 needs a sensing profile")):
        sensor_of("off", {"sigma_px": 2.0})
    with pytest.raises(ValueError, match="expected one of off, perfect, field"):
        sensor_of("lidar", {})
    medium = load_scenario("medium")
    params = perception_params(PROFILES["perfect"], medium, METRES)
    assert params.sensor_sigma_px == MIN_SENSOR_SIGMA_PX and params.capture_radius_px == medium.capture_radius
    assert params.metres_per_px == METRES and PX_S_PER_VELOCITY == 120


def test_the_perfect_profile_gives_the_exact_states_and_the_true_waypoints():
    """The sigma = 0, unlimited-range, ids-on point (issue "Out of the simulator"): through the simulator's
    sensing model, TrackedDefenders in metres with velocities, and the tracker, every snapshot is the world's
    state to floating point, so DSS's waypoint inference (which needs 3e-5 px) finds the true waypoints."""
    scenario = load_scenario("medium")
    world = reset(scenario, 30, np.random.default_rng(0))
    sensor = SensingModel(PROFILES["perfect"], np.random.default_rng(1))
    perception = Perception(perception_params(PROFILES["perfect"], scenario, METRES))
    inference = WaypointTracker()
    worst = 0.0
    for _ in range(900):
        world = step(world, np.zeros(2), scenario, 10**9)
        stamp = tick_stamp_ns(world.tick)
        perception.on_odometry(robot_views.odometry(world, stamp, METRES), stamp / 1e9)
        perception.on_goal(robot_views.goal(scenario, stamp, METRES), stamp / 1e9)
        frame = sensor.sense(stamp, world.attacker_pos, world.defender_pos, world.defender_vel * PX_S_PER_VELOCITY)
        snapshot = perception.on_detections(robot_views.tracked_defenders(frame, METRES), stamp / 1e9, tracked=True)
        if snapshot is None or not len(snapshot.ids):
            continue
        assert snapshot.tick == world.tick
        errors = (
            snapshot.defender_pos - world.defender_pos[snapshot.ids],
            snapshot.defender_vel - world.defender_vel[snapshot.ids],
        )
        worst = max(worst, *(float(np.abs(e).max()) for e in errors))
        inference.observe(snapshot.tick, snapshot.defender_pos, snapshot.defender_vel, snapshot.ids)
    assert worst < 1e-6 and perception.counts()["inputs_dropped"] == 0
    assert inference.complete_ and inference.rejected_ == 0
    np.testing.assert_allclose(inference.waypoints, scenario.waypoints, atol=1e-6)
