"""The sequence planner's cost: time to target plus the price of the risk taken (beyond the paper's binary
"collided / distance" reward, section 3.3).

A rollout that reaches the target after T ticks costs T; one that does not costs H + (its final distance) /
(the attacker's top speed), an optimistic time to go. The risk is the expected number of captures on the way,
E = Σ_t γ^t·λ_t / τ over the ticks before the target, priced as ``failure_cost``·(1 - exp(-E)) ticks (the chance of
being caught at least once, times what being caught costs). λ_t is the model's capture intensity at tick t
(-log of the chance of not being caught then); τ (``encounter_ticks``) is how many consecutive ticks one
encounter lasts: the forecast's error persists from one tick to the next (it is one simulated future, off by
a drift), so the ticks of one near pass are not independent chances to be caught (summed as such, every way
through a dense swarm looked certain death; docs/evidence.md). E is never less than the likeliest tick's
γ^t·λ_t: a pass shorter than τ ticks is one whole encounter, not a fraction of one. The per-tick intensity
comes from the model:

- DSS (:class:`DefenderHazard`): clearance c_t to the nearest forecast defender (read out to
  r + :data:`CLEARANCE_TAIL`·σ_t, at least 80 px, beyond which λ_t is nil); with σ_t the forecast's
  measured error at that lookahead (its 90th-percentile distance as it is, a wider σ than HAS's per-axis
  reading of the same measure; DSS's campaign was run with it) and the true clearance taken as
  N(c_t, σ_t²), the chance that it is above the capture radius r is Φ((c_t - r)/σ_t), so
  λ_t = -log Φ((c_t - r)/σ_t): log 2 on the capture circle, vanishing outside it, growing without bound
  inside.
  Rollouts that come near the swarm can be re-scored on an interaction-aware forecast (the defenders see the
  attacker on that rollout's own path).
- HAS (:class:`EllipseHazard`): the expected defenders met under the forecast ellipse, widened by its measured
  error. Over the first ``reflex_ticks`` ticks it hands over from the clearance hazard against the observed
  defenders' forecast (at constant velocity, :func:`extrapolate`, or learned), with σ that forecast's own
  measured error per axis, to the ellipse: weight 1 - t/reflex_ticks on the defenders the attacker sees, so
  that a gap among them counts where a few ticks decide, and the ellipse, which cannot show a gap inside the
  swarm, counts farther ahead.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numba as nb
import numpy as np
from scipy.special import log_ndtr

from attacker_planner.clearance import clearance, ellipse_encounters, swarm_grids

TOP_SPEED = 2.2
"""px per tick of an attacker at full speed (two moves of limit(v, 1) + 0.1 per tick)."""

CLEARANCE_TAIL = 5.0
"""σ beyond the capture radius out to which DSS reads a clearance (at least 80 px): there λ = -log Φ(5) =
2.9e-7 per tick, so the read-out distance changes no price, where a fixed cap priced every far tick alike once
the forecast's error grew. Evidence: docs/evidence.md."""


def clearance_hazard(c: np.ndarray, capture_radius: float, sigma: np.ndarray) -> np.ndarray:
    """Capture intensity per tick, -log Φ((c - r)/σ), of a nearest defender predicted ``c`` px away (σ: the
    forecast's error at that lookahead, px; r: ``capture_radius``)."""
    return -log_ndtr((c - capture_radius) / sigma[: len(c), None])


@nb.njit(cache=True)
def _time_to_go(paths, tx, ty, reach_radius, top_speed):
    ticks, count = paths.shape[0], paths.shape[1]
    cost, reach = np.empty(count), np.full(count, ticks, np.int64)
    r2 = reach_radius * reach_radius
    for r in range(count):
        for t in range(ticks):
            dx, dy = paths[t, r, 0] - tx, paths[t, r, 1] - ty
            if dx * dx + dy * dy <= r2:
                reach[r] = t
                break
        dx, dy = paths[ticks - 1, r, 0] - tx, paths[ticks - 1, r, 1] - ty
        cost[r] = reach[r] + 1.0 if reach[r] < ticks else ticks + math.sqrt(dx * dx + dy * dy) / top_speed
    return cost, reach


def time_to_go(paths: np.ndarray, target: np.ndarray, reach_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """(cost in ticks, reach tick or H) of each rollout of ``paths`` (H, V, 2): the first tick within
    ``reach_radius`` of the target, plus one, or H plus the final distance at :data:`TOP_SPEED`."""
    return _time_to_go(paths, float(target[0]), float(target[1]), float(reach_radius), TOP_SPEED)


@nb.njit(cache=True)
def _departure(paths, tx, ty, within):
    ticks, count = paths.shape[0], paths.shape[1]
    out = np.full(count, ticks, np.int64)
    if within <= 0.0:
        return out
    w2 = within * within
    for r in range(count):
        for t in range(ticks):
            dx, dy = paths[t, r, 0] - tx, paths[t, r, 1] - ty
            if dx * dx + dy * dy < w2:
                out[r] = t
                break
    return out


def departure(paths: np.ndarray, target: np.ndarray, distance: float, margin: float) -> np.ndarray:
    """Per rollout of ``paths`` (H, V, 2), the first tick at which it is more than ``margin`` px nearer the
    target than ``distance`` (the attacker's distance now): where its approach starts; H if it never does."""
    return _departure(paths, float(target[0]), float(target[1]), float(distance - margin))


def expected_captures(
    hazard: np.ndarray,
    reach: np.ndarray,
    discount: float,
    encounter_ticks: float = 1.0,
    start: np.ndarray | None = None,
) -> np.ndarray:
    """E = max(Σ_{t <= reach} γ^s·λ_t / τ, max_{t <= reach} γ^s·λ_t) per rollout; hazard λ (H, V), τ
    ``encounter_ticks``. The chance of being caught on the way is at least that of its likeliest tick, so a
    pass shorter than τ ticks counts as a whole encounter, not as a fraction of one. s is the lookahead t,
    or with ``start`` (V,) the ticks of approach before t, max(t - start, 0): a risk counts less for each
    tick the plan closes in before it, not for the ticks it holds first (:func:`departure`)."""
    ticks = np.arange(hazard.shape[0])[:, None]
    lag = ticks if start is None else np.maximum(ticks - start[None, :], 0)
    weights = np.where(ticks <= reach[None, :], discount ** lag.astype(np.float64), 0.0)
    weighted = hazard * weights
    return np.maximum(np.sum(weighted, axis=0) / encounter_ticks, weighted.max(axis=0, initial=0.0))


@dataclass
class DefenderHazard:
    """DSS: hazard from the clearance to the forecast defenders (H, N, 2) of ticks 1..H.

    The clearance of tick t is read out to ``cap`` px, or r + :data:`CLEARANCE_TAIL`·σ_t where that is
    farther (``caps_``). ``interaction(accels, members)`` (optional) re-simulates the defenders ``members``
    (indices into the state's N; None: all) with the attacker applying ``accels`` (T, k, 2) and returns them
    (T, k, M, 2); rollouts that pass within ``interaction_radius`` px of the forecast swarm in its first T
    ticks are then re-scored on it (:meth:`interacting`, :meth:`rescore`). With ``local_radius`` only the
    defenders that the shared forecast brings within that many px of the rollout in those ticks are
    re-simulated (the attacker's neighbourhood: at 1000 defenders a fifth to a third of the swarm); the others
    keep their forecast positions, which an attacker that never comes that near them barely moves (what it
    costs in accuracy: docs/scaling.md). Where the forecast does not hold the state's defenders column by
    column (tracks of another count), all are re-simulated.
    """

    forecast: np.ndarray
    sigma: np.ndarray
    capture_radius: float
    cap: float = 80.0
    interaction: Callable[[np.ndarray], np.ndarray] | None = None
    interaction_ticks: int = 90
    interaction_radius: float = 70.0
    local_radius: float | None = 220.0
    defenders: int | None = None
    """The number of defenders of the state the interaction re-simulates (None: the forecast's)."""
    caps_: np.ndarray = field(init=False, repr=False)
    grids_: object = field(init=False, repr=False)
    _scored: np.ndarray | None = field(init=False, default=None, repr=False)
    """The clearance of the last call's rollouts (scratch of :meth:`interacting`, not learned state)."""

    def __post_init__(self) -> None:
        sigma = np.asarray(self.sigma, dtype=np.float64)[: len(self.forecast)]
        self.caps_ = np.maximum(self.cap, self.capture_radius + CLEARANCE_TAIL * sigma)
        self.grids_ = swarm_grids(self.forecast, self.caps_)

    def __call__(self, paths: np.ndarray) -> np.ndarray:
        self._scored = clearance(paths, self.grids_)
        return clearance_hazard(self._scored, self.capture_radius, self.sigma)

    def clearance(self, paths: np.ndarray) -> np.ndarray:
        """The clearance (H, k) of k paths to the forecast defenders, px."""
        return clearance(paths, self.grids_)

    def interacting(self) -> np.ndarray:
        """Which rollouts of the last call come within ``interaction_radius`` of the swarm early enough."""
        if self.interaction is None or self._scored is None:
            return np.zeros(0 if self._scored is None else self._scored.shape[1], dtype=bool)
        early = self._scored[: self.interaction_ticks]
        return early.min(axis=0) < self.interaction_radius

    def rescore_ticks(self, ticks: int, until: int | None = None) -> int:
        """How many first ticks of a rollout of ``ticks`` the interaction-aware swarm replaces: at most
        ``interaction_ticks``, and ``until`` where fewer count (a rollout's ticks up to its arrival)."""
        return max(1, min(self.interaction_ticks, ticks, ticks if until is None else until))

    def _by_column(self) -> bool:
        """Whether the forecast holds the state's defenders column by column (the same count)."""
        return self.defenders is None or self.defenders == self.forecast.shape[1]

    def neighbourhood(self, path: np.ndarray, ticks: int) -> np.ndarray:
        """The state's defenders (indices) a re-scoring of the first ``ticks`` of ``path`` (H, 2) simulates:
        with ``local_radius`` those the shared forecast brings that near it in those ticks, else all (class
        docstring)."""
        if self.local_radius is None or not self._by_column():
            return np.arange(self.forecast.shape[1] if self.defenders is None else self.defenders)
        offset = self.forecast[:ticks] - path[:ticks, None]
        near = np.einsum("tnc,tnc->tn", offset, offset).min(axis=0, initial=np.inf)
        return np.flatnonzero(near < self.local_radius**2)

    def rescore(
        self,
        path: np.ndarray,
        accels: np.ndarray,
        members: np.ndarray,
        until: int | None = None,
        most: int | None = None,
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """(hazard (H,), clearance (H,), ticks) of a rollout (H, 2) whose first ``ticks`` use the
        interaction-aware swarm of the defenders ``members`` (:meth:`neighbourhood`; :meth:`rescore_ticks`,
        and at most ``most``: what the cycle's budget still affords); the others, and the ticks after those,
        keep the shared forecast's clearance."""
        base = clearance(path[:, None], self.grids_)[:, 0]
        ticks = self.rescore_ticks(len(path), until)
        ticks = ticks if most is None else max(1, min(ticks, most))
        swarm = self.interaction(np.ascontiguousarray(accels[:ticks, None]), members)[:, 0]
        own = clearance(path[:ticks, None], swarm_grids(swarm, self.caps_[:ticks]))[:, 0]
        if self._by_column() and len(members) < self.forecast.shape[1]:
            rest = np.delete(self.forecast[:ticks], members, axis=1) - path[:ticks, None]
            if rest.shape[1]:
                own = np.minimum(own, np.sqrt(np.einsum("tnc,tnc->tn", rest, rest).min(axis=1)))
        base[:ticks] = own
        return clearance_hazard(base[:, None], self.capture_radius, self.sigma)[:, 0], base, ticks


def extrapolate(defender_pos: np.ndarray, defender_vel: np.ndarray, ticks: int) -> np.ndarray:
    """Observed defenders (N, 2) moved on at constant velocity for ticks 1..``ticks``: (ticks, N, 2). Each
    tick a defender moves two half-steps, so about twice its velocity."""
    steps = np.arange(1, ticks + 1)[:, None, None]
    return defender_pos[None] + 2.0 * steps * defender_vel[None]


@dataclass
class EllipseHazard:
    """HAS: expected defenders met under the forecast ellipses (H, 5), widened by the measured error (H,),
    handing over from the clearance hazard against ``reflex`` (the observed defenders extrapolated,
    (T, N, 2), σ ``reflex_sigma`` (T,)) over its T ticks (module docstring)."""

    ellipses: np.ndarray
    inflation: np.ndarray
    defenders: int
    c_prime: float
    capture_radius: float
    reflex: np.ndarray
    reflex_sigma: np.ndarray
    cap: float = 80.0
    grids_: object = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.grids_ = swarm_grids(self.reflex, self.cap)

    def clearance(self, paths: np.ndarray) -> np.ndarray | None:
        """The clearance (T, k) of k paths to the observed defenders' forecast over its T ticks, px (None
        without one)."""
        near = min(len(self.reflex), len(paths))
        return clearance(paths[:near], self.grids_) if near else None

    def interacting(self) -> np.ndarray:
        """No rollout is re-scored: the ellipse has no members to simulate."""
        return np.zeros(0, dtype=bool)

    def rescore_ticks(self, ticks: int, until: int | None = None) -> int:
        return 0

    def neighbourhood(self, path: np.ndarray, ticks: int) -> np.ndarray:
        return np.zeros(0, dtype=np.int64)

    def rescore(self, path, accels, members, until=None, most=None):
        raise TypeError("the ellipse hazard re-scores nothing: it marks no rollout as interacting")

    def __call__(self, paths: np.ndarray) -> np.ndarray:
        hazard = ellipse_encounters(
            paths, self.ellipses[: len(paths)], self.defenders, self.c_prime, self.capture_radius, self.inflation
        )
        near = min(len(self.reflex), len(paths))
        if near:
            c = clearance(paths[:near], self.grids_)
            seen = 1.0 - np.arange(near)[:, None] / len(self.reflex)
            reflex = clearance_hazard(c, self.capture_radius, self.reflex_sigma)
            hazard[:near] = seen * reflex + (1.0 - seen) * hazard[:near]
        return hazard
