"""The naive potential-field attacker (paper section 4.2.2), the baseline: it moves from tick 0."""

from __future__ import annotations

import math

import numpy as np


def _towards(attacker_pos, target, magnitude: float) -> np.ndarray:
    """An acceleration of ``magnitude`` towards the target (zero on it)."""
    to_target = np.asarray(target, float) - attacker_pos
    dist = math.hypot(*to_target)
    return to_target * (magnitude / dist) if dist > 0 else np.zeros(2)


def naive_accel(
    attacker_pos,
    target,
    defender_pos,
    attraction: float = 0.5,
    repulsion_weight: float = 2.0,
    repulsion_radius: float = 30.0,
) -> np.ndarray:
    """Naive potential field (paper 4.2.2): attraction of magnitude ``attraction`` towards the target plus,
    for each defender within ``repulsion_radius``, λ_s·unit(x - d)/|x - d| away from it."""
    accel = _towards(attacker_pos, target, attraction)
    if len(defender_pos):
        away = attacker_pos - defender_pos
        d = np.linalg.norm(away, axis=1)
        near = (d > 0) & (d < repulsion_radius)
        accel = accel + repulsion_weight * np.sum(away[near] / d[near, None] ** 2, axis=0)
    return accel


def flee_accel(
    attacker_pos,
    target,
    defender_pos,
    attraction: float = 0.1,
    flee: float = 0.5,
    flee_radius: float = 30.0,
) -> np.ndarray:
    """The naive rule of the authors' released code (reference-facts 5.4), which produced the paper's naive
    results: ``attraction`` towards the target, replaced by ``flee`` straight away from the nearest defender
    within ``flee_radius`` (the original takes the last one in spawn order)."""
    accel = _towards(attacker_pos, target, attraction)
    if len(defender_pos):
        away = attacker_pos - defender_pos
        d = np.linalg.norm(away, axis=1)
        nearest = int(np.argmin(d))
        if 0 < d[nearest] <= flee_radius:
            accel = away[nearest] * (flee / d[nearest])
    return accel
