"""Rollouts of plans that can wait and weave: a plan is a sequence of velocity commands, one per segment of
ticks, that the attacker tracks with its real kinematics (beyond the paper, whose plans are one constant
acceleration, section 3.3).

Each tick the attacker moves as in the world (x += v; then v = limit(v, drive) + u; x += v) with
u = clip(command - limit(v, drive), max_accel): the acceleration that brings its velocity closest to the
command. A zero command brakes and then holds a point; any command of norm <= drive + max_accel is reached
within a segment of a few ticks. The accelerations are recorded, so a plan can be replayed exactly (in the
world, or in an interaction-aware simulation of the swarm).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from swarm_sim.kernels import limit


@nb.njit(cache=True, error_model="numpy")
def track_commands(pos, vel, commands, segment_ends, drive_speed, max_accel):
    """Paths and accelerations of V plans: ``commands`` (V, K, 2) velocity commands, ``segment_ends`` (K,)
    the tick at which each segment ends (increasing; the last is the horizon H). Returns paths (H, V, 2),
    the position after each tick, and accels (H, V, 2), the acceleration applied at each tick."""
    count, segments = commands.shape[0], commands.shape[1]
    ticks = segment_ends[segments - 1]
    paths = np.empty((ticks, count, 2))
    accels = np.empty((ticks, count, 2))
    x, y = np.full(count, pos[0]), np.full(count, pos[1])
    vx, vy = np.full(count, vel[0]), np.full(count, vel[1])
    k = 0
    for t in range(ticks):  # ticks outside, plans inside: the writes of one tick are contiguous
        while t >= segment_ends[k]:
            k += 1
        for r in range(count):
            px, py = x[r] + vx[r], y[r] + vy[r]
            qx, qy = limit(vx[r], vy[r], drive_speed)
            ux, uy = limit(commands[r, k, 0] - qx, commands[r, k, 1] - qy, max_accel)
            qx += ux
            qy += uy
            x[r], y[r] = px + qx, py + qy
            vx[r], vy[r] = qx, qy
            paths[t, r, 0], paths[t, r, 1] = x[r], y[r]
            accels[t, r, 0], accels[t, r, 1] = ux, uy
    return paths, accels


def segment_ends(durations: tuple[int, ...] | np.ndarray) -> np.ndarray:
    """Cumulative segment ends of the given segment durations (all >= 1)."""
    durations = np.asarray(durations, dtype=np.int64)
    if durations.ndim != 1 or len(durations) == 0 or np.any(durations < 1):
        raise ValueError(f"segment durations {durations.tolist()!r} are invalid: expected positive tick counts")
    return np.cumsum(durations)
