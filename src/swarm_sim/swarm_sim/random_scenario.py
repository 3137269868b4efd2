"""Random scenarios unlike the built-in ones, for checking learners and planners on swarms they were not
built on (the paper's game, section 4.2.1, with its layout and the defenders' parameters drawn).

:func:`random_scenario` draws, from one seed, every field that makes a swarm different, from the documented
:data:`RANGES`:

- the waypoint route: ``count`` waypoints in one of four ``shapes`` (a jittered regular polygon, a line
  patrolled out and back, so that the route revisits its inner points, a zigzag, scattered points),
  consecutive ones about ``spacing`` px apart, around a
  centre anywhere in ``centre``; the route's orientation is uniform;
- the target: off the route's centre by a fraction ``target_offset`` of the spacing, in any direction (the
  built-ins keep it at (550, 500), inside the route);
- the spawn point: the first waypoint plus up to ``spawn_jitter`` px;
- the boids: r_s, r_a, r_c drawn independently in the paper's learning ranges (section 4.2.2: separation
  [20, 60], alignment and cohesion [50, 90] px; the built-ins use 30, 70, 70), λ_s, λ_a, λ_c within half and
  one and a half times the paper's values and m_w within ``waypoint_force``.

The draw is plain data validated by :func:`swarm_sim.scenario.scenario_from_dict`, exactly as a user's file.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from swarm_sim.params import BoidsParams
from swarm_sim.scenario import Scenario, scenario_from_dict

SHAPES = ("polygon", "line", "zigzag", "scattered")

RANGES: dict[str, Any] = {
    "count": (2, 6),
    "spacing": (60.0, 260.0),
    "centre": (300.0, 800.0),
    "target_offset": (0.0, 0.6),
    "spawn_jitter": 30.0,
    "separation_radius": (20.0, 60.0),
    "alignment_radius": (50.0, 90.0),
    "cohesion_radius": (50.0, 90.0),
    "weight_factor": (0.5, 1.5),
    "waypoint_force": (0.025, 0.06),
}
"""Where each drawn quantity lies (inclusive); counts are integers, the rest uniform."""

_WEIGHTS = ("separation_weight", "alignment_weight", "cohesion_weight")


def _route(rng: np.random.Generator, shape: str, count: int, spacing: float) -> np.ndarray:
    """Waypoints (count, 2) of one shape, centred on the origin, consecutive ones about ``spacing`` apart."""
    if shape == "polygon":
        radius = spacing / (2.0 * math.sin(math.pi / count)) if count > 2 else spacing / 2.0
        angles = 2.0 * math.pi * np.arange(count) / count
        points = radius * np.column_stack([np.cos(angles), np.sin(angles)])
        points += rng.uniform(-0.15, 0.15, points.shape) * spacing
    elif shape == "line":  # out and back: the route revisits the inner points on its way back
        along = spacing * (np.arange(count) - (count - 1) / 2.0)
        along = np.concatenate([along, along[-2:0:-1]])
        points = np.column_stack([along, np.zeros(len(along))])
    elif shape == "zigzag":
        along = spacing * 0.8 * (np.arange(count) - (count - 1) / 2.0)
        points = np.column_stack([along, 0.6 * spacing * (np.arange(count) % 2 - 0.5)])
    else:
        points = rng.uniform(-spacing, spacing, (count, 2))
    angle = rng.uniform(0.0, 2.0 * math.pi)
    turn = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    points = points @ turn.T
    return points - points.mean(axis=0)


def random_scenario_data(seed: int) -> dict[str, Any]:
    """The plain data of the random scenario of ``seed`` (a scenario file's content)."""
    rng = np.random.default_rng(seed)
    shape = SHAPES[int(rng.integers(len(SHAPES)))]
    count = int(rng.integers(RANGES["count"][0], RANGES["count"][1] + 1))
    spacing = float(rng.uniform(*RANGES["spacing"]))
    centre = rng.uniform(*RANGES["centre"], 2)
    waypoints = centre + _route(rng, shape, count, spacing)
    bearing = rng.uniform(0.0, 2.0 * math.pi)
    offset = rng.uniform(*RANGES["target_offset"]) * spacing
    target = centre + offset * np.array([math.cos(bearing), math.sin(bearing)])
    spawn = waypoints[0] + rng.uniform(-RANGES["spawn_jitter"], RANGES["spawn_jitter"], 2)
    paper = BoidsParams()
    boids = {
        name: float(rng.uniform(*RANGES[name])) for name in ("separation_radius", "alignment_radius", "cohesion_radius")
    }
    boids |= {name: getattr(paper, name) * float(rng.uniform(*RANGES["weight_factor"])) for name in _WEIGHTS}
    boids["waypoint_force"] = float(rng.uniform(*RANGES["waypoint_force"]))
    return {
        "name": f"random-{seed}",
        "waypoints": [[round(float(x), 1), round(float(y), 1)] for x, y in waypoints],
        "target": [round(float(v), 1) for v in target],
        "spawn": [round(float(v), 1) for v in spawn],
        "boids": {name: round(value, 4) for name, value in boids.items()},
    }


def random_scenario(seed: int) -> Scenario:
    """The random scenario of ``seed``, validated like a user's scenario file (module docstring)."""
    return scenario_from_dict(random_scenario_data(seed), f"random scenario {seed}")
