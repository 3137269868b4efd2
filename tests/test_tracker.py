"""The tracker (ARCHITECTURE.md section 11): unordered, noisy, missing detections at any rate become tracks with
velocities and covariances."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_models.tracker import Tracker
from swarm_sim.scenario import TICKS_PER_SECOND, load_scenario, tick_stamp_ns
from swarm_sim.sensing import SensingModel, SensingParams
from swarm_sim.world import reset, step

S = 1_000_000_000


def straight_lines(rng: np.random.Generator, n: int = 6) -> tuple[np.ndarray, np.ndarray]:
    start = rng.uniform(0.0, 1000.0, (n, 2)) + 200.0 * np.arange(n)[:, None]  # far apart
    return start, rng.normal(0.0, 60.0, (n, 2))


def test_constant_velocity_targets_become_tracks_better_than_one_detection():
    rng = np.random.default_rng(0)
    start, velocity = straight_lines(rng)
    tracker = Tracker(sigma_px=2.0, accel_sigma=50.0)  # targets that do not turn
    for k in range(90):  # 3 s at 30 Hz, each frame in another order
        truth = start + velocity * k / 30
        tracks = tracker.update(k * S // 30, (truth + rng.normal(0.0, 2.0, truth.shape))[rng.permutation(6)])
    order = np.linalg.norm(tracks.pos[:, None] - truth[None], axis=2).argmin(axis=1)
    assert sorted(order) == list(range(6))
    assert np.median(np.linalg.norm(tracks.pos - truth[order], axis=1)) < 2.0
    assert np.median(np.linalg.norm(tracks.vel - velocity[order], axis=1)) < 15.0  # px/s
    assert np.all(np.sqrt(tracks.cov[:, 0, 0]) < 2.0) and np.all(tracks.unseen_s == 0.0)


def test_identities_are_kept_and_missing_targets_coast_then_are_forgotten():
    rng = np.random.default_rng(1)
    start, velocity = straight_lines(rng, 3)
    tracker = Tracker(sigma_px=1.0, forget_s=0.5, report_s=0.5)
    for k in range(20):
        tracks = tracker.update(k * S // 20, start + velocity * k / 20, ids=np.array([7, 8, 9]))
    assert list(tracks.ids) == [7, 8, 9]
    for k in range(20, 29):  # 9 frames without 8: it coasts, its uncertainty grows
        tracks = tracker.update(k * S // 20, (start + velocity * k / 20)[[0, 2]], ids=np.array([7, 9]))
    coasting = list(tracks.ids).index(8)
    assert tracks.unseen_s[coasting] == pytest.approx(0.45) and tracks.cov[coasting, 0, 0] > 10 * tracks.cov[0, 0, 0]
    tracks = tracker.update(30 * S // 20, np.zeros((0, 2)), ids=np.zeros(0))  # an empty frame is normal input
    assert list(tracks.ids) == [7, 9]  # 8 unseen for more than 0.5 s


def test_a_coasting_track_is_kept_to_reacquire_its_target_but_reported_only_while_fresh():
    tracker = Tracker(sigma_px=1.0, forget_s=1.0, report_s=0.2)
    for k in range(10):
        tracks = tracker.update(k * S // 20, np.array([[10.0 * k, 0.0]]))
    assert len(tracks.ids) == 1
    for k in range(10, 16):  # 0.3 s unseen: kept, not reported
        tracks = tracker.update(k * S // 20, np.zeros((0, 2)))
    assert len(tracks.ids) == 0 and len(tracker.state_) == 1
    tracks = tracker.update(16 * S // 20, np.array([[160.0, 0.0]]))  # re-acquired by its own track
    assert len(tracks.ids) == 1 and len(tracker.state_) == 1


def test_a_detection_inside_a_tracks_gate_starts_no_duplicate():
    tracker = Tracker(sigma_px=2.0)
    for k in range(5):
        tracks = tracker.update(k * S // 30, np.array([[100.0, 100.0]]))
    for k in range(5, 9):  # the target seen twice in every frame
        tracks = tracker.update(k * S // 30, np.array([[100.0, 100.0], [101.5, 100.0]]))
    assert len(tracks.ids) == 1 and len(tracker.state_) == 1


def test_a_stray_detection_leaves_no_track_and_old_frames_are_refused():
    tracker = Tracker(sigma_px=2.0)
    for k in range(5):
        frame = [[100.0 + k, 100.0]] + ([[900.0, 900.0]] if k == 2 else [])
        tracks = tracker.update(k * S // 10, np.array(frame))
    assert len(tracks.ids) == 1 and len(tracker.state_) == 1
    with pytest.raises(ValueError, match="before the last frame"):
        tracker.update(S // 10, np.array([[100.0, 100.0]]))


def test_a_patrolling_swarm_is_tracked_from_field_detections():
    scenario = load_scenario("medium")
    world = reset(scenario, 60, np.random.default_rng(0))
    for _ in range(300):
        world = step(world, np.zeros(2), scenario, 10**6)
    sensor = SensingModel(SensingParams(2.0, 0.95, rate_hz=30.0, identities=False), np.random.default_rng(1))
    tracker = Tracker(sigma_px=2.0)
    fresh, position_error, velocity_error = [], [], []
    for t in range(600):
        before = world.defender_pos
        world = step(world, np.zeros(2), scenario, 10**6)
        frame = sensor.sense(tick_stamp_ns(world.tick), world.attacker_pos, world.defender_pos)
        if frame is None:
            continue
        tracks = tracker.update(frame.stamp_ns, frame.positions)
        if t < 120:  # 2 s to start the tracks
            continue
        rate = (world.defender_pos - before) * TICKS_PER_SECOND  # px/s, as the tracks measure it
        d = np.linalg.norm(tracks.pos[:, None] - world.defender_pos[None], axis=2)
        fresh.append(int(np.sum(tracks.unseen_s == 0.0)))
        position_error.append(np.median(d.min(axis=1)))
        velocity_error.append(np.median(np.linalg.norm(tracks.vel - rate[d.argmin(axis=1)], axis=1)))
    assert 0.9 * 60 <= np.median(fresh) <= 60
    assert np.median(position_error) < 2.0  # px: better than one detection's error (2.8 px in the plane)
    assert np.median(velocity_error) < 30.0  # px/s, of the swarm's 120
