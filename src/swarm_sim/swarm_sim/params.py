"""Boids parameters of the defenders (paper section 4; ARCHITECTURE.md section 5; reference-facts 2.1).

The parameter vector is what DSS learns (paper section 3.2.1): the simulation kernels take it as a flat
float64 array in the order of ``PARAMETER_NAMES``, so a batch of candidate parameter sets is one (B, P) array.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

import numpy as np


@dataclass(frozen=True)
class BoidsParams:
    """Defender behaviour. Defaults are the true values of the paper's experiments.

    Attributes
    ----------
    separation_radius, alignment_radius, cohesion_radius : float
        r_s, r_a, r_c in pixels: neighbours with 0 < d < r count for the rule.
    separation_weight, alignment_weight, cohesion_weight : float
        λ_s, λ_a, λ_c: weights of the three Reynolds steering forces.
    waypoint_force : float
        m_w: magnitude of the pull towards the current waypoint, applied after the speed saturation.
    max_speed, max_steer : float
        Reynolds' maxspeed (desired speed and flocking speed limit) and maxforce (steering limit).
    drive_speed : float
        Saturation of the velocity before the drive force is added ("velocities saturate at 1").
    """

    separation_radius: float = 30.0
    alignment_radius: float = 70.0
    cohesion_radius: float = 70.0
    separation_weight: float = 2.0
    alignment_weight: float = 1.2
    cohesion_weight: float = 0.9
    waypoint_force: float = 0.04
    max_speed: float = 3.0
    max_steer: float = 0.02
    drive_speed: float = 1.0

    def as_array(self) -> np.ndarray:
        return np.array([getattr(self, name) for name in PARAMETER_NAMES], dtype=np.float64)

    @classmethod
    def from_array(cls, values: np.ndarray) -> BoidsParams:
        return cls(**{name: float(v) for name, v in zip(PARAMETER_NAMES, values, strict=True)})

    def with_values(self, **values: float) -> BoidsParams:
        return replace(self, **values)

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


PARAMETER_NAMES = tuple(f.name for f in fields(BoidsParams))
"""Kernel order of the parameters: the paper's r_s, r_a, r_c, λ_s, λ_a, λ_c, m_w, then the fixed limits."""
PARAMETER_INDEX = {name: i for i, name in enumerate(PARAMETER_NAMES)}
