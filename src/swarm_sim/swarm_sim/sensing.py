"""What the attacker senses of the swarm (ARCHITECTURE.md section 11): the simulator's sensing model.

The paper's attacker observes every defender's exact position and velocity every tick (section 4.1). A robot
sees what its sensor reports: positions only, each with noise, some missed, none beyond its range, in frames at
the sensor's own rate that arrive some latency after they were measured, with or without identities. This
module turns the world into those frames. It is pure and seeded: the same world, parameters and generator give
the same detections. Every setting is off by default (:data:`PROFILES` ``perfect``), which is the paper's setting
with velocities left out; ``field`` is a plausible robot.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np


@dataclass(frozen=True)
class SensingParams:
    """The sensor: ``sigma_px`` of Gaussian noise per axis on each position, each defender detected with
    ``detection_probability``, only within ``range_px`` of the attacker (0: unlimited), frames at ``rate_hz``
    (0: every tick) that arrive ``latency_ms`` after they were measured, ``identities`` kept or not (then the
    detections of a frame are in random order). With identities the sensor is a tracking one: it also reports each
    defender's velocity, with noise of :data:`VELOCITY_NOISE_PER_PX` times ``sigma_px`` per axis."""

    sigma_px: float = 0.0
    detection_probability: float = 1.0
    range_px: float = 0.0
    rate_hz: float = 0.0
    latency_ms: float = 0.0
    identities: bool = True

    def __post_init__(self) -> None:
        checks = {
            "sigma_px": self.sigma_px >= 0.0,
            "detection_probability": 0.0 <= self.detection_probability <= 1.0,
            "range_px": self.range_px >= 0.0,
            "rate_hz": self.rate_hz >= 0.0,
            "latency_ms": self.latency_ms >= 0.0,
        }
        for name, ok in checks.items():
            value = getattr(self, name)
            if not (ok and np.isfinite(value)):
                accepted = "[0, 1]" if name == "detection_probability" else "a finite number >= 0"
                raise ValueError(f"{name} {value!r} is out of range: expected {accepted}")


VELOCITY_NOISE_PER_PX = 12.0
"""px/s of velocity noise per axis per px of position noise: sigma/10 in the world's velocity unit (px per
half-step), as in the issue's first noisy-observation experiment."""

PROFILES = {
    "perfect": SensingParams(),
    "field": SensingParams(
        sigma_px=2.0, detection_probability=0.95, range_px=400.0, rate_hz=30.0, latency_ms=50.0, identities=False
    ),
}
"""Named sensors: ``perfect`` (every defender, exact, every tick, with identities) and ``field``."""
SENSING_STREAM = 7
"""The sensing model's random stream beside the episode's seed (its draws never shift the world's)."""
SENSING_MODES = ("off", *PROFILES)
"""The simulator's ``sensing`` choices: off (the paper's graph on /swarm/state alone) or a profile."""


def sensor_of(mode: str, overrides: Mapping[str, Any]) -> SensingParams | None:
    """The sensor of ``mode`` (one of :data:`SENSING_MODES`) with ``overrides`` (a field of
    :class:`SensingParams` -> its value; None keeps the profile's), None when off. Raises ValueError naming
    the value and what is accepted."""
    if mode not in SENSING_MODES:
        raise ValueError(f"sensing {mode!r} is not known: expected one of {', '.join(SENSING_MODES)}")
    given = {name: value for name, value in overrides.items() if value is not None}
    if mode == "off":
        if given:
            name, value = next(iter(given.items()))
            raise ValueError(
                f"'sensing.{name}' = {value!r} needs a sensing profile: expected sensing.profile perfect or field"
            )
        return None
    return replace(PROFILES[mode], **given)


@dataclass(frozen=True)
class Detections:
    """One frame: the defenders seen at ``stamp_ns`` (the time of the measurement), their ``positions`` (k, 2)
    and, with identities, their indices in the swarm ``ids`` (k,) and their ``velocities`` (k, 2) in px/s when the
    caller gave them; ``arrival_ns`` is when it reaches the attacker."""

    stamp_ns: int
    arrival_ns: int
    positions: np.ndarray
    ids: np.ndarray | None
    velocities: np.ndarray | None = None


@dataclass
class SensingModel:
    """Frames of :class:`Detections` from successive world states; :meth:`sense` measures (on the sensor's
    schedule), :meth:`arrived` hands over the frames whose latency has passed, oldest first."""

    params: SensingParams
    rng: np.random.Generator
    next_frame_ns_: int | None = None
    pending_: deque[Detections] = field(default_factory=deque)

    def sense(
        self, stamp_ns: int, attacker_pos: np.ndarray, defender_pos: np.ndarray, defender_vel: np.ndarray | None = None
    ) -> Detections | None:
        """Measure the swarm at ``stamp_ns`` if a frame is due then (every call at rate 0); return the frame
        (also queued for :meth:`arrived`) or None. ``defender_vel`` (px/s) is reported with identities."""
        p = self.params
        if p.rate_hz > 0.0:
            if self.next_frame_ns_ is not None and stamp_ns < self.next_frame_ns_:
                return None
            period = round(1e9 / p.rate_hz)
            start = stamp_ns if self.next_frame_ns_ is None else self.next_frame_ns_
            self.next_frame_ns_ = start + period * (1 + (stamp_ns - start) // period)
        seen = np.ones(len(defender_pos), dtype=bool)
        if p.range_px > 0.0:
            seen &= np.linalg.norm(defender_pos - attacker_pos, axis=1) <= p.range_px
        if p.detection_probability < 1.0:
            seen &= self.rng.random(len(defender_pos)) < p.detection_probability
        ids = np.flatnonzero(seen)
        positions = defender_pos[ids].astype(np.float64)
        if p.sigma_px > 0.0:
            positions = positions + self.rng.normal(0.0, p.sigma_px, positions.shape)
        velocities = None
        if not p.identities:
            order = self.rng.permutation(len(ids))
            positions = positions[order]
        elif defender_vel is not None:
            velocities = defender_vel[ids].astype(np.float64)
            if p.sigma_px > 0.0:
                velocities = velocities + self.rng.normal(0.0, p.sigma_px * VELOCITY_NOISE_PER_PX, velocities.shape)
        frame = Detections(
            stamp_ns,
            stamp_ns + round(p.latency_ms * 1e6),
            positions,
            ids.astype(np.int64) if p.identities else None,
            velocities,
        )
        self.pending_.append(frame)
        return frame

    def arrived(self, now_ns: int) -> list[Detections]:
        """The frames that have reached the attacker by ``now_ns``, oldest first (each once)."""
        out = []
        while self.pending_ and self.pending_[0].arrival_ns <= now_ns:
            out.append(self.pending_.popleft())
        return out
