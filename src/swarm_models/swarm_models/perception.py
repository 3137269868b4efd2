"""Sensing mode's input (ARCHITECTURE.md section 11): what a robot senses, turned into the snapshots HAS, DSS and
the planners take.

In sensing mode the model and the planner never read /swarm/state. They take the defenders the attacker sees
(/attacker/detections, or /attacker/tracked_defenders with identities), its own odometry (/attacker/odom) and
the target (/attacker/goal), all in the robot's metres and stamped in ROS time at whatever rate the sensor runs.
:class:`Perception` admits each of them against the episode (stamps forward within bounded jumps, bounded sizes,
finite values, the configured frame; :mod:`swarm_sim.admission`), runs the :class:`~swarm_models.tracker.Tracker`
on every admitted frame, and returns a :class:`~swarm_msgs_py.convert.WorldArrays` of the confirmed tracks in the
game's units: pixels (metres / ``metres_per_px``) and the world's velocity unit (px per half-step,
:data:`swarm_sim.scenario.PX_S_PER_VELOCITY`), at the newest time known (the frame's or the odometry's). Its
``tick`` is that ROS time in 1/60 s (the models' time unit, so their sampling grids and horizons keep their
meaning at any sensor rate, and every node of the graph counts the same ticks), its ``stamp_ns`` that ROS time
itself (the planner stamps its command with it), and it carries the tracks' ``ids`` and the standard deviation
of each position (the sequence planner puts their median under the forecast error it measures against later
snapshots, :func:`attacker_planner.sequence_models.tracks_sigma`: that error is measured from nothing at
lookahead 0, where a track is already off).

Pure: no clock and no I/O; every call is given the arrival time it is admitted at.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarm_models.tracker import Tracker, Tracks
from swarm_msgs_py.convert import MalformedMessageError, WorldArrays
from swarm_msgs_py.robot import Goal, Odom, Sighting, read_detections, read_goal, read_odometry, read_tracked
from swarm_msgs_py.settings import setting
from swarm_sim.admission import MAX_DEFENDERS, SILENCE_S, TickStream
from swarm_sim.scenario import PX_S_PER_VELOCITY, TICKS_PER_SECOND, Scenario
from swarm_sim.sensing import VELOCITY_NOISE_PER_PX, Detections, SensingParams

MIN_SENSOR_SIGMA_PX = 1e-6
"""The least sensor noise the tracker assumes (an exact sensor's, ``perfect``, in floating point): small enough
that its tracks are the exact states to the precision DSS's waypoint inference needs (3e-5 px,
:mod:`swarm_models.waypoint_inference`)."""
MAX_STAMP_JUMP_S = 10.0
"""Seconds a robot-style input may be ahead of the previous one of its stream while the stream is live."""


@dataclass(frozen=True)
class PerceptionParams:
    """How the robot's inputs map onto the game (ARCHITECTURE.md section 11)."""

    metres_per_px: float = setting(1.0, "sensing input: metres of the robot's frame per game pixel", low=1e-9)
    frame_id: str = setting("world", "sensing input: the world frame every robot-style input must be in")
    target_radius_px: float = setting(10.0, "sensing input: the target is reached within this, px", low=1e-9)
    capture_radius_px: float = setting(6.0, "sensing input: a defender closer than this captures, px", low=1e-9)
    sensor_sigma_px: float = setting(
        2.0, "sensing input: the detections' noise per axis the tracker assumes, px", low=MIN_SENSOR_SIGMA_PX
    )
    max_detections: int = setting(MAX_DEFENDERS, "sensing input: most detections a frame may hold", low=0)


def sensor_tracker(sigma_px: float, **settings: float) -> Tracker:
    """The tracker for a sensor of ``sigma_px`` noise per axis (at least :data:`MIN_SENSOR_SIGMA_PX`), with the
    velocity noise of a tracking sensor of that noise (:data:`swarm_sim.sensing.VELOCITY_NOISE_PER_PX`) and the
    tracker's other ``settings``."""
    sigma = max(sigma_px, MIN_SENSOR_SIGMA_PX)
    return Tracker(sigma_px=sigma, velocity_sigma=sigma * VELOCITY_NOISE_PER_PX, **settings)


def perception_params(sensor: SensingParams, scenario: Scenario, metres_per_px: float = 1.0) -> PerceptionParams:
    """The perception that matches the simulator's ``sensor`` on ``scenario``: its noise, the scenario's radii."""
    return PerceptionParams(
        metres_per_px=metres_per_px,
        target_radius_px=scenario.target_radius,
        capture_radius_px=scenario.capture_radius,
        sensor_sigma_px=max(sensor.sigma_px, MIN_SENSOR_SIGMA_PX),
    )


class Perception:
    """Admits robot-style inputs and keeps the episode's tracks (module docstring)."""

    def __init__(self, params: PerceptionParams) -> None:
        self.params = params
        self.tracker = sensor_tracker(params.sensor_sigma_px)
        jump = round(MAX_STAMP_JUMP_S * 1e9)
        self.streams = {name: TickStream(jump, SILENCE_S) for name in ("detections", "odom", "goal")}
        self.odom: Odom | None = None
        self.goal: Goal | None = None
        self.dropped: Counter[str] = Counter()
        self.waiting: Counter[str] = Counter()

    def _admit(self, stream: str, read: Any, now_s: float) -> Any | None:
        try:
            value = read()
        except MalformedMessageError as exc:
            self.dropped[f"{stream}.{exc.cause}"] += 1
            return None
        cause = self.streams[stream].cause(value.stamp_ns, now_s)
        if cause is not None:
            self.dropped[f"{stream}.{cause.replace('tick', 'stamp')}"] += 1
            return None
        return value

    def _px(self, metres: np.ndarray) -> np.ndarray:
        return np.asarray(metres, dtype=np.float64) / self.params.metres_per_px

    def on_odometry(self, msg: Any, now_s: float) -> None:
        """Take a nav_msgs/Odometry of the attacker arriving at ``now_s``."""
        self.odometry(lambda: read_odometry(msg, self.params.frame_id), now_s)

    def on_goal(self, msg: Any, now_s: float) -> None:
        """Take a geometry_msgs/PoseStamped target arriving at ``now_s``."""
        self.goal_at(lambda: read_goal(msg, self.params.frame_id), now_s)

    def on_detections(self, msg: Any, now_s: float, tracked: bool = False) -> WorldArrays | None:
        """Take a frame (a PoseArray, or with ``tracked`` a TrackedDefenders) arriving at ``now_s``
        (:meth:`sighting`)."""
        p = self.params
        read = read_tracked if tracked else read_detections
        return self.sighting(lambda: read(msg, p.frame_id, p.max_detections), now_s)

    def odometry(self, read: Callable[[], Odom], now_s: float) -> None:
        """Take the attacker's odometry that ``read`` returns (metres; it raises MalformedMessageError)."""
        odom = self._admit("odom", read, now_s)
        if odom is not None:
            self.odom = Odom(odom.stamp_ns, self._px(odom.position), self._px(odom.velocity))

    def goal_at(self, read: Callable[[], Goal], now_s: float) -> None:
        """Take the target that ``read`` returns (metres)."""
        goal = self._admit("goal", read, now_s)
        if goal is not None:
            self.goal = Goal(goal.stamp_ns, self._px(goal.position))

    def sighting(self, read: Callable[[], Sighting], now_s: float) -> WorldArrays | None:
        """Take the frame of detections that ``read`` returns; the sensed snapshot, or None when the frame is
        dropped (counted by cause) or the attacker's odometry or the goal is not known yet (counted as
        waiting)."""
        frame = self._admit("detections", read, now_s)
        if frame is None:
            return None
        velocities = None if frame.velocities is None else self._px(frame.velocities)
        tracks = self.tracker.update(frame.stamp_ns, self._px(frame.positions), frame.ids, velocities)
        if self.odom is None or self.goal is None:
            self.waiting["no_odometry" if self.odom is None else "no_goal"] += 1
            return None
        return self.snapshot(tracks)

    def sensed(self, frame: Detections, now_s: float) -> WorldArrays | None:
        """Take a frame of the simulator's sensing model (:mod:`swarm_sim.sensing`, in the game's units: the
        offline loop and benchmarks, with ``metres_per_px`` 1) arriving at ``now_s`` (:meth:`sighting`)."""
        return self.sighting(lambda: Sighting(frame.stamp_ns, frame.positions, frame.ids, frame.velocities), now_s)

    def moved_on(self) -> WorldArrays | None:
        """The confirmed tracks of the last frame moved on to the newest odometry (:meth:`snapshot`), for
        planning between frames at the odometry's rate; None before a frame, the odometry or the goal. Only the
        planner takes these: the models learn from frames."""
        if self.tracker.stamp_ns_ is None or self.odom is None or self.goal is None:
            return None
        return self.snapshot(self.tracker.tracks())

    def snapshot(self, tracks: Tracks) -> WorldArrays:
        """The world at the newest time known, the frame's or the odometry's: the tracks moved on at their
        velocity to it (a sensor's latency is made up for), the attacker's odometry moved on to it, and the goal,
        in the game's units."""
        p, odom = self.params, self.odom
        stamp = max(tracks.stamp_ns, odom.stamp_ns)
        tick = (stamp * TICKS_PER_SECOND + 500_000_000) // 1_000_000_000
        sigma = np.sqrt(0.5 * (tracks.cov[:, 0, 0] + tracks.cov[:, 1, 1]))
        return WorldArrays(
            tick=tick,
            stamp_ns=stamp,
            defender_pos=tracks.pos + tracks.vel * ((stamp - tracks.stamp_ns) / 1e9),
            defender_vel=tracks.vel / PX_S_PER_VELOCITY,
            attacker_pos=odom.position + odom.velocity * ((stamp - odom.stamp_ns) / 1e9),
            attacker_vel=odom.velocity / PX_S_PER_VELOCITY,
            target=self.goal.position.copy(),
            target_radius=p.target_radius_px,
            capture_radius=p.capture_radius_px,
            ids=tracks.ids,
            position_sigma=sigma,
        )

    def counts(self) -> dict[str, int]:
        """Drops by cause and waits, for /diagnostics (``dropped.detections.frame`` ...), and the track count."""
        out = {f"dropped.{k}": v for k, v in sorted(self.dropped.items())}
        out.update({f"waiting.{k}": v for k, v in sorted(self.waiting.items())})
        out["inputs_dropped"] = sum(self.dropped.values())
        out["tracks"] = int(np.sum(self.tracker.hits_ >= self.tracker.confirm_hits))
        return out
