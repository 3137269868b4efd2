"""The paper's reinforcement-learning setting (section 4.2.3) as Gymnasium environments over the pure world core.

``SwarmInfiltration-v0`` (:class:`SwarmInfiltrationEnv`) is one game; :class:`SwarmInfiltrationVectorEnv`
plays many at once, every world of the batch advanced by one call of the numba tick kernel
(:func:`swarm_sim.kernels.tick_batch`). The defaults are the paper's: the hard scenario with 60 defenders,
10 discrete accelerations of magnitude 0.1 spread over 2π, the swarm paused while the agent decides (there is
no wall clock here), a fixed scenario and start (the attacker 3500 px right of the target), and a game that
ends after 10 minutes of sim time. Each action is held for ``action_repeat`` ticks (4, as the Atari DQN
holds each action for 4 frames; the paper does not say).

Observations: ``pixels``, the Atari setup, 4 stacked 84x84 grey frames of the arena (defenders 255, the
attacker 160 as a 3x3 block, the target 80), channels first; or ``vector``, the attacker's position relative
to the target and its velocity, then the ``k_nearest`` defenders' positions and velocities relative to the
attacker, nearest first (positions in units of 100 px, velocities in px per tick; float32).

Rewards: ``dqn1`` +200 on reaching the target, -200 on capture, -200 on the timeout; ``dqn2`` also 1/d
(d the distance to the target in px) on every step that does not end the game. Reaching and capture
terminate the game; the timeout truncates it (``info["outcome"]`` says which).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from swarm_sim import kernels
from swarm_sim.scenario import TICKS_PER_SECOND, load_scenario
from swarm_sim.world import attacker_start, reset

ENV_ID = "SwarmInfiltration-v0"
ACTION_COUNT = 10
ACTION_MAGNITUDE = 0.1
REWARDS = ("dqn1", "dqn2")
OBSERVATIONS = ("pixels", "vector")
FRAME = 84
STACK = 4
TERMINAL_REWARD = 200.0
OUTCOMES = ("reached", "captured", "timeout")
VECTOR_BOUND = 1e4
"""Bound of every vector observation (100 px units and px per tick: far beyond any arena)."""


def actions(count: int = ACTION_COUNT, magnitude: float = ACTION_MAGNITUDE) -> np.ndarray:
    """(count, 2) accelerations of ``magnitude`` at angles 2πk/count."""
    angles = 2.0 * math.pi * np.arange(count) / count
    return magnitude * np.column_stack([np.cos(angles), np.sin(angles)])


class Raster:
    """Grey 84x84 frames of the square around the arena (the attacker's start, the target, the waypoints)."""

    def __init__(self, points: np.ndarray, margin: float = 100.0) -> None:
        low, high = points.min(axis=0) - margin, points.max(axis=0) + margin
        side = float(np.max(high - low))
        self.low = (low + high) / 2.0 - side / 2.0
        self.scale = FRAME / side

    def _cells(self, points: np.ndarray) -> np.ndarray:
        return np.floor((points - self.low) * self.scale).astype(np.int64)

    def draw(self, defender_pos: np.ndarray, attacker_pos: np.ndarray, target: np.ndarray) -> np.ndarray:
        """(B, 84, 84) uint8 frames of B worlds: defender_pos (B, N, 2), attacker_pos (B, 2)."""
        batch = defender_pos.shape[0]
        frames = np.zeros((batch, FRAME, FRAME), dtype=np.uint8)
        tx, ty = self._cells(target[None])[0]
        frames[:, max(ty - 1, 0) : ty + 2, max(tx - 1, 0) : tx + 2] = 80
        cells = self._cells(defender_pos)
        inside = np.all((cells >= 0) & (cells < FRAME), axis=2)
        b = np.broadcast_to(np.arange(batch)[:, None], inside.shape)
        frames[b[inside], cells[..., 1][inside], cells[..., 0][inside]] = 255
        att = np.clip(self._cells(attacker_pos), 1, FRAME - 2)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                frames[np.arange(batch), att[:, 1] + dy, att[:, 0] + dx] = 160
        return frames


class GameBatch:
    """B games of one scenario, stepped together (pure: no clock, no I/O)."""

    def __init__(
        self,
        batch: int,
        scenario: str = "hard",
        defenders: int = 60,
        time_limit_s: float = 600.0,
        start_bearing_deg: float | None = 0.0,
        action_repeat: int = 4,
    ) -> None:
        self.scenario = load_scenario(scenario)
        self.defenders, self.batch, self.action_repeat = defenders, batch, action_repeat
        self.limit_ticks = round(time_limit_s * TICKS_PER_SECOND)
        self.start_bearing_deg = start_bearing_deg
        self.target = np.array(self.scenario.target, dtype=np.float64)
        self.params = np.tile(self.scenario.boids.as_array(), (batch, 1))
        self.pos = np.zeros((batch, defenders, 2))
        self.vel = np.zeros((batch, defenders, 2))
        self.wp = np.zeros(batch, dtype=np.int64)
        self.att_pos = np.zeros((batch, 2))
        self.att_vel = np.zeros((batch, 2))
        self.tick = np.zeros(batch, dtype=np.int64)
        start = attacker_start(self.scenario, 0.0 if start_bearing_deg is None else start_bearing_deg)
        self.raster = Raster(np.vstack([start, self.target, self.scenario.waypoint_array]))

    def reset(self, b: int, rng: np.random.Generator) -> None:
        """Game ``b`` from its start (paper 4.2.2), the defenders' directions drawn from ``rng``."""
        world = reset(self.scenario, self.defenders, rng, self.start_bearing_deg)
        self.pos[b], self.vel[b], self.wp[b] = world.defender_pos, world.defender_vel, world.waypoint_index
        self.att_pos[b], self.att_vel[b], self.tick[b] = world.attacker_pos, world.attacker_vel, 0

    def step(self, accel: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Hold ``accel`` (B, 2) for ``action_repeat`` ticks in the ``active`` games (B,); each game's outcome
        index into :data:`OUTCOMES` (-1: still running, or not active). A game stops at the tick its outcome
        comes."""
        outcome = np.full(self.batch, -1)
        s = self.scenario
        for _ in range(self.action_repeat):
            live = np.flatnonzero((outcome < 0) & active)
            if len(live) == 0:
                break
            pos, vel, wp = self.pos[live], self.vel[live], self.wp[live]
            att_pos, att_vel = self.att_pos[live], self.att_vel[live]
            kernels.tick_batch(
                pos, vel, wp, s.waypoint_array, self.params[live], att_pos, att_vel, accel[live],
                s.defenders_see_attacker, s.waypoint_radius,
            )  # fmt: skip
            self.pos[live], self.vel[live], self.wp[live] = pos, vel, wp
            self.att_pos[live], self.att_vel[live] = att_pos, att_vel
            self.tick[live] += 1
            outcome[live] = self._outcomes(live)
        return outcome

    def _outcomes(self, games: np.ndarray) -> np.ndarray:
        """Capture first, then the target, then the time limit (ARCHITECTURE.md section 5), as in the world."""
        s = self.scenario
        d2 = np.sum((self.pos[games] - self.att_pos[games, None]) ** 2, axis=2)
        captured = d2.min(axis=1) < s.capture_radius**2 if self.defenders else np.zeros(len(games), bool)
        reached = np.sum((self.att_pos[games] - self.target) ** 2, axis=1) <= s.target_radius**2
        timeout = self.tick[games] >= self.limit_ticks
        return np.select([captured, reached, timeout], [1, 0, 2], -1)

    def vector(self, k: int) -> np.ndarray:
        """(B, 4 + 4k) float32 vector observations (module docstring)."""
        rel = self.pos - self.att_pos[:, None]
        order = np.argsort(np.sum(rel**2, axis=2), axis=1)[:, :k]
        near_pos = np.take_along_axis(rel, order[..., None], axis=1) / 100.0
        near_vel = np.take_along_axis(self.vel, order[..., None], axis=1)
        pad = k - near_pos.shape[1]
        near = np.concatenate([near_pos, near_vel], axis=2)
        if pad > 0:
            near = np.concatenate([near, np.zeros((self.batch, pad, 4))], axis=1)
        own = np.concatenate([(self.att_pos - self.target) / 100.0, self.att_vel], axis=1)
        return np.concatenate([own, near.reshape(self.batch, -1)], axis=1).astype(np.float32)


def _spaces(observation: str, k_nearest: int) -> spaces.Box:
    if observation == "pixels":
        return spaces.Box(0, 255, (STACK, FRAME, FRAME), np.uint8)
    return spaces.Box(-VECTOR_BOUND, VECTOR_BOUND, (4 + 4 * k_nearest,), np.float32)


def _check(observation: str, reward: str) -> None:
    if observation not in OBSERVATIONS:
        raise ValueError(f"observation {observation!r} is invalid: expected one of {', '.join(OBSERVATIONS)}")
    if reward not in REWARDS:
        raise ValueError(f"reward {reward!r} is invalid: expected one of {', '.join(REWARDS)}")


class SwarmInfiltrationVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` games at once (module docstring); a finished game resets on the next step (Gymnasium's
    next-step autoreset), its final step's ``info`` holding its outcome."""

    metadata: ClassVar[dict[str, Any]] = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        scenario: str = "hard",
        defenders: int = 60,
        time_limit_s: float = 600.0,
        observation: str = "pixels",
        reward: str = "dqn1",
        start_bearing_deg: float | None = 0.0,
        action_repeat: int = 4,
        k_nearest: int = 8,
    ) -> None:
        _check(observation, reward)
        self.num_envs = num_envs
        self.observation, self.reward, self.k_nearest = observation, reward, k_nearest
        self.games = GameBatch(num_envs, scenario, defenders, time_limit_s, start_bearing_deg, action_repeat)
        self.actions = actions()
        self.single_action_space = spaces.Discrete(ACTION_COUNT)
        self.single_observation_space = _spaces(observation, k_nearest)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, num_envs)
        self.frames = np.zeros((num_envs, STACK, FRAME, FRAME), dtype=np.uint8)
        self.done = np.zeros(num_envs, dtype=bool)
        self.rngs: list[np.random.Generator] = []

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        seeds = seed if isinstance(seed, list) else [None if seed is None else seed + i for i in range(self.num_envs)]
        self.rngs = [np.random.default_rng(s) for s in seeds]
        for b in range(self.num_envs):
            self.games.reset(b, self.rngs[b])
        self.done[:] = False
        self.frames[:] = self.frame()[:, None]
        return self._observe(), {}

    def frame(self) -> np.ndarray:
        g = self.games
        return g.raster.draw(g.pos, g.att_pos, g.target)

    def _observe(self) -> np.ndarray:
        return self.frames.copy() if self.observation == "pixels" else self.games.vector(self.k_nearest)

    def step(self, actions: np.ndarray):
        actions = np.asarray(actions, dtype=np.int64)
        accel = self.actions[actions]
        restart = np.flatnonzero(self.done)
        for b in restart:
            self.games.reset(int(b), self.rngs[b])
        playing = ~self.done  # the step after a game's end only starts the next game
        outcome = self.games.step(accel, playing)
        frame = self.frame()
        self.frames[playing] = np.concatenate([self.frames[playing, 1:], frame[playing, None]], axis=1)
        self.frames[restart] = frame[restart, None]
        reward = np.where(outcome == 0, TERMINAL_REWARD, np.where(outcome >= 1, -TERMINAL_REWARD, 0.0))
        if self.reward == "dqn2":
            distance = np.hypot(*(self.games.att_pos - self.games.target).T)
            reward = np.where(playing & (outcome < 0), reward + 1.0 / np.maximum(distance, 1.0), reward)
        reward[~playing] = 0.0
        terminated, truncated = (outcome == 0) | (outcome == 1), outcome == 2
        self.done = terminated | truncated
        names = np.array([*OUTCOMES, ""])
        info = {"outcome": names[outcome], "tick": self.games.tick.copy()}
        return self._observe(), reward, terminated, truncated, info


class SwarmInfiltrationEnv(gym.Env):
    """One game of the paper's RL setting (module docstring); ``render()`` gives the newest 84x84 frame."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": TICKS_PER_SECOND}

    def __init__(self, render_mode: str | None = None, **options: Any) -> None:
        self.vec = SwarmInfiltrationVectorEnv(1, **options)
        self.action_space = self.vec.single_action_space
        self.observation_space = self.vec.single_observation_space
        self.render_mode = render_mode
        self.last_info: dict[str, Any] = {}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(2**31))
        obs, _ = self.vec.reset(seed=seed)
        return obs[0], {}

    def step(self, action: int):
        if self.vec.done[0]:
            raise RuntimeError("the game has ended: call reset()")
        obs, reward, terminated, truncated, info = self.vec.step(np.array([action]))
        self.last_info = {"outcome": str(info["outcome"][0]), "tick": int(info["tick"][0])}
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), self.last_info

    def render(self) -> np.ndarray:
        return np.repeat(self.vec.frame()[0][..., None], 3, axis=2)


gym.register(ENV_ID, entry_point=SwarmInfiltrationEnv)
