"""Attacker kinematics for rollouts: the same two half-steps as the world (ARIMA-free, model-free part of
paper section 3.3): x += v, then v = limit(v, 1) + u, x += v, for every rollout at once."""

from __future__ import annotations

import numba as nb
import numpy as np

from swarm_sim.kernels import limit


def sample_actions(rng: np.random.Generator, count: int, magnitude: float) -> np.ndarray:
    """Paper 4.1: x and y uniform in [-1, 1], normalised to ``magnitude``; shape (count, 2)."""
    raw = rng.uniform(-1.0, 1.0, (count, 2))
    norm = np.linalg.norm(raw, axis=1, keepdims=True)
    return raw * (magnitude / np.where(norm > 0, norm, 1.0))


@nb.njit(cache=True, error_model="numpy")
def rollout_paths(pos, vel, actions, ticks, drive_speed):
    """Positions of each constant-action rollout after each tick: shape (ticks, V, 2)."""
    count = actions.shape[0]
    out = np.empty((ticks, count, 2))
    for r in range(count):
        x, y = pos[0], pos[1]
        vx, vy = vel[0], vel[1]
        for t in range(ticks):
            x += vx
            y += vy
            vx, vy = limit(vx, vy, drive_speed)
            vx += actions[r, 0]
            vy += actions[r, 1]
            x += vx
            y += vy
            out[t, r, 0] = x
            out[t, r, 1] = y
    return out
