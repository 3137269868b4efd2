"""Monte Carlo planning (paper sections 3.3 and 4.1) with HAS ellipses or DSS-simulated defenders.

|V| constant accelerations are sampled (x, y uniform in [-1, 1], normalised to 0.1) and each is rolled out
for h ticks with the attacker's real kinematics. Reward (γ = 1): 1 when the rollout reaches the target
(the rollout stops), -inf when it collides first (HAS: enters the predicted ellipse of that future tick;
DSS: comes within the collision margin of a simulated defender at that tick), else minus its closest
approach to the target (the paper uses the final distance, which punishes a rollout that passes the target
by a hair and overshoots). The best action wins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from attacker_planner.kinematics import rollout_paths, sample_actions
from swarm_sim.kernels import grid_sort


@dataclass(frozen=True)
class Plan:
    action: np.ndarray
    reward: float
    rewards: np.ndarray
    actions: np.ndarray


def _first_true(mask: np.ndarray) -> np.ndarray:
    """Index of the first True along axis 0 per column, or the length where none."""
    any_true = mask.any(axis=0)
    return np.where(any_true, mask.argmax(axis=0), mask.shape[0])


def score(paths: np.ndarray, collided: np.ndarray, target: np.ndarray, target_radius: float) -> np.ndarray:
    """Rewards of rollouts from their paths (h, V, 2) and per-tick collisions (h, V) (paper 4.1)."""
    d2 = np.sum((paths - target) ** 2, axis=2)
    reach = _first_true(d2 <= target_radius**2)
    hit = _first_true(collided)
    # Before any collision, the closest approach: a constant-action rollout that passes the target by a
    # hair would otherwise score its distance after overshooting (the paper's final distance).
    safe = np.where(np.arange(paths.shape[0])[:, None] < hit[None, :], d2, np.inf)
    closest = np.sqrt(safe.min(axis=0))
    return np.where(hit < reach, -np.inf, np.where(reach < paths.shape[0], 1.0, -closest))


def choose(actions: np.ndarray, rewards: np.ndarray, collided: np.ndarray) -> Plan:
    """The best action; when every rollout collides (the attacker is already inside the predicted swarm),
    the one that spends the fewest ticks in collision, rather than an arbitrary one."""
    trapped = np.all(np.isneginf(rewards))
    best = int(np.argmin(collided.sum(axis=0))) if trapped else int(np.argmax(rewards))
    return Plan(actions[best].copy(), float(rewards[best]), rewards, actions)


def ellipse_collisions(paths: np.ndarray, ellipses: np.ndarray) -> np.ndarray:
    """(h, V) whether each rollout is inside the predicted ellipse (h, 5: xc, yc, a, b, θ) of that tick."""
    e = ellipses[:, None, :]
    dx, dy = paths[..., 0] - e[..., 0], paths[..., 1] - e[..., 1]
    c, s = np.cos(e[..., 4]), np.sin(e[..., 4])
    u, v = (dx * c + dy * s) / e[..., 2], (-dx * s + dy * c) / e[..., 3]
    return u * u + v * v <= 1.0


@nb.njit(cache=True, error_model="numpy")
def defender_collisions(paths, defenders, margin):
    """(h, V) whether each rollout is within ``margin`` of any defender at that tick.

    Spatially pruned: per tick the defenders are binned into a grid of cell ``margin`` and each rollout
    looks only at the 3x3 cells around it (rollouts outside the swarm's box are skipped at once).
    """
    ticks, count = paths.shape[0], paths.shape[1]
    n = defenders.shape[1]
    out = np.zeros((ticks, count), dtype=np.bool_)
    if n == 0:
        return out
    m2 = margin * margin
    for t in range(ticks):
        dx_ = defenders[t, :, 0]
        dy_ = defenders[t, :, 1]
        x0, y0 = dx_.min() - margin, dy_.min() - margin
        x1, y1 = dx_.max() + margin, dy_.max() + margin
        cols = int((x1 - x0) / margin) + 1
        rows = int((y1 - y0) / margin) + 1
        if cols * rows > 4 * n + 1024:  # a sparse swarm: check the box first, then every defender
            for r in range(count):
                px, py = paths[t, r, 0], paths[t, r, 1]
                if px < x0 or px > x1 or py < y0 or py > y1:
                    continue
                for j in range(n):
                    ddx, ddy = px - dx_[j], py - dy_[j]
                    if ddx * ddx + ddy * ddy < m2:
                        out[t, r] = True
                        break
            continue
        order, starts, gx, gy, cols, rows = grid_sort(dx_, dy_, margin)
        for r in range(count):
            px, py = paths[t, r, 0], paths[t, r, 1]
            if px < x0 or px > x1 or py < y0 or py > y1:
                continue
            ci, ri = math.floor((px - gx) / margin), math.floor((py - gy) / margin)
            found = False
            for rr in range(max(ri - 1, 0), min(ri + 2, rows)):
                for cc in range(max(ci - 1, 0), min(ci + 2, cols)):
                    k = rr * cols + cc
                    for idx in range(starts[k], starts[k + 1]):
                        j = order[idx]
                        ddx, ddy = px - dx_[j], py - dy_[j]
                        if ddx * ddx + ddy * ddy < m2:
                            found = True
                            break
                    if found:
                        break
                if found:
                    break
            out[t, r] = found
    return out


@dataclass
class MonteCarloPlanner:
    """Samples ``rollouts`` actions of magnitude ``magnitude`` and rolls them out for ``horizon`` ticks."""

    rng: np.random.Generator
    rollouts: int = 300
    horizon: int = 800
    magnitude: float = 0.1
    drive_speed: float = 1.0

    def paths(self, attacker_pos: np.ndarray, attacker_vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        actions = sample_actions(self.rng, self.rollouts, self.magnitude)
        return actions, rollout_paths(
            np.asarray(attacker_pos, float), np.asarray(attacker_vel, float), actions, self.horizon, self.drive_speed
        )

    def plan_has(self, attacker_pos, attacker_vel, target, target_radius, ellipses: np.ndarray) -> Plan:
        """HAS: ``ellipses`` (h, 5) is the predicted ellipse for each of the next h ticks."""
        actions, paths = self.paths(attacker_pos, attacker_vel)
        collided = ellipse_collisions(paths, ellipses[: self.horizon])
        return choose(actions, score(paths, collided, np.asarray(target), target_radius), collided)

    def plan_dss(self, attacker_pos, attacker_vel, target, target_radius, defenders: np.ndarray, margin: float) -> Plan:
        """DSS: ``defenders`` (h, N, 2) are the simulated defender positions for each of the next h ticks."""
        actions, paths = self.paths(attacker_pos, attacker_vel)
        collided = defender_collisions(paths, defenders[: self.horizon], margin)
        return choose(actions, score(paths, collided, np.asarray(target), target_radius), collided)
