"""A plain O(N²) numpy version of one world tick: the oracle the numba kernel is tested against, and the
baseline the world-step benchmark reports its ratio to. Same rules as :mod:`swarm_sim.kernels`."""

from __future__ import annotations

import numpy as np

from swarm_sim.params import PARAMETER_INDEX


def _limit(v: np.ndarray, m: float) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(norm > m, v * (m / np.where(norm > 0, norm, 1.0)), v)


def _steer(desired: np.ndarray, vel: np.ndarray, vmax: float, fmax: float) -> np.ndarray:
    norm = np.linalg.norm(desired, axis=-1, keepdims=True)
    scaled = np.where(norm > 0, desired * (vmax / np.where(norm > 0, norm, 1.0)), desired)
    return _limit(scaled - vel, fmax)


def tick_reference(pos, vel, wp_index, waypoints, params, att_pos, att_vel, att_acc, see_attacker, waypoint_radius):
    """One tick of one world, returning (pos, vel, wp_index, att_pos, att_vel); inputs are not modified."""
    p = {name: params[i] for name, i in PARAMETER_INDEX.items()}
    n = len(pos)
    agents_pos = np.vstack([pos, att_pos[None]]) if see_attacker else pos
    agents_vel = np.vstack([vel, att_vel[None]]) if see_attacker else vel
    diff = pos[:, None, :] - agents_pos[None, :, :]
    dist = np.linalg.norm(diff, axis=-1)
    valid = dist > 0

    def mean_where(mask, values):
        count = mask.sum(axis=1, keepdims=True)
        total = np.einsum("ij,ijk->ik", mask.astype(float), values)
        return total / np.maximum(count, 1), count[:, 0] > 0

    sep_mask = valid & (dist < p["separation_radius"])
    weighted = np.where(valid[..., None], diff / np.where(valid, dist, 1.0)[..., None] ** 2, 0.0)
    sep, has_sep = mean_where(sep_mask, weighted)
    ali, has_ali = mean_where(valid & (dist < p["alignment_radius"]), np.broadcast_to(agents_vel, diff.shape))
    coh, has_coh = mean_where(valid & (dist < p["cohesion_radius"]), np.broadcast_to(agents_pos, diff.shape))
    vmax, fmax = p["max_speed"], p["max_steer"]
    has_sep &= np.linalg.norm(sep, axis=1) > 0
    accel = (
        p["separation_weight"] * np.where(has_sep[:, None], _steer(sep, vel, vmax, fmax), 0.0)
        + p["alignment_weight"] * np.where(has_ali[:, None], _steer(ali, vel, vmax, fmax), 0.0)
        + p["cohesion_weight"] * np.where(has_coh[:, None], _steer(coh - pos, vel, vmax, fmax), 0.0)
    )
    v = _limit(vel + accel, vmax)
    x = pos + v
    to_wp = waypoints[wp_index] - x
    norm = np.linalg.norm(to_wp, axis=1, keepdims=True)
    v = _limit(v, p["drive_speed"]) + p["waypoint_force"] * np.where(norm > 0, to_wp / np.where(norm > 0, norm, 1), 0)
    x = x + v
    if n and (np.linalg.norm(waypoints[wp_index] - x, axis=1) <= waypoint_radius).any():
        wp_index = (wp_index + 1) % len(waypoints)
    xa = att_pos + att_vel
    va = _limit(att_vel, p["drive_speed"]) + att_acc
    return x, v, wp_index, xa + va, va
