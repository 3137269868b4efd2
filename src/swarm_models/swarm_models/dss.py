"""DSS: on-line boids-parameter learning by simulation (paper section 3.2.1) on top of the learned waypoints.

Each iteration, for each learned parameter p^i, n parameter vectors are drawn with p^i uniform in its range
and the others at their current estimates; each is simulated for e ticks from the state observed e ticks
ago and compared, defender by defender, with the positions observed now (Euclidean error). Per defender, a
quadratic is fitted to (p^i value, error) near the best draw; its vertex is that defender's target and the
estimate steps towards the defenders' mean target, clamped to the range. All n·m simulations of an iteration
run as one batch of the world kernel.

The simulations steer along the waypoints inferred from consecutive observed states
(:mod:`swarm_models.waypoint_inference`, our addition): the swarm's true waypoints and the index it steered to
at the window's first state. Without them (``infer_waypoints=False``, observations the inference rejects, or
before it has seen a whole cycle) they steer to a drive target (:class:`DriveTarget`): the paper's current
waypoint of W~ (3.2.2), refined each iteration to the point that best predicts the observed swarm. W~ follows
the centroid's rounded path, not the corners the defenders steer to, and simulations steering to a W~ point
drift from the observed swarm by more than r_s changes them, which biased the learned r_s upwards.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from swarm_models.sampling import GridSampler
from swarm_models.waypoint_inference import WaypointTracker, matched_defenders
from swarm_models.waypoints import current_waypoint, simplify
from swarm_sim.params import PARAMETER_INDEX, BoidsParams
from swarm_sim.world import simulate_swarm

RANGES = {"separation_radius": (20.0, 60.0), "alignment_radius": (50.0, 90.0), "cohesion_radius": (50.0, 90.0)}
"""Parameter ranges of paper section 4.2.2, in pixels."""
RELAXATION = 0.25
"""Share of the way from the estimate to this iteration's fitted minimum that one iteration moves."""
AXES = np.array([[1.0, 0.0], [0.0, 1.0]])
"""The axes along which the drive target is tried, one per iteration in turn."""


class Variant(NamedTuple):
    """A DSS variant: its learned parameters, the decay per iteration of their step rate (paper: 0.9 for
    DSS-3), and whether it learns only from the windows that the drive target explains at least as well as
    usual (:meth:`DSSModel.iterate`)."""

    learned: tuple[str, ...]
    decay: float
    selective: bool


VARIANTS = {
    "dss1": Variant(("separation_radius",), 1.0, selective=False),
    "dss3": Variant(("separation_radius", "alignment_radius", "cohesion_radius"), 0.9, selective=True),
}
WINDOWS_REMEMBERED = 60
"""How many recent windows' drive-target errors the usual error (their median) is taken over."""


def normalised_squared_error(estimate: float, truth: float) -> float:
    """((p~ - p) / p)^2, the learning error of paper figure 8a."""
    return ((estimate - truth) / truth) ** 2


def final_errors(
    start_pos, start_vel, waypoint_index, waypoints, batch, horizon, waypoint_radius, end_pos
) -> np.ndarray:
    """(B, defenders): each defender's distance, after ``horizon`` simulated ticks of each of the B parameter
    vectors in ``batch``, from its observed position ``end_pos``."""
    final = simulate_swarm(start_pos, start_vel, waypoint_index, waypoints, batch, horizon, waypoint_radius, horizon)
    return np.linalg.norm(final[0] - end_pos[None], axis=2)


@dataclass
class WaypointLearner:
    """Centroid samples every ``every`` ticks until ``observe_ticks``, then W~ = simplify(M)."""

    observe_ticks: int = 1000
    every: int = 10
    beta_deg: float = 10.0
    lookahead_px: float = 120.0
    samples_: list = field(default_factory=list)
    waypoints_: np.ndarray | None = None
    grid_: GridSampler = field(init=False)

    def __post_init__(self) -> None:
        self.grid_ = GridSampler(self.every)

    def observe(self, positions: np.ndarray, tick: int) -> None:
        """Sample the centroid on the grid (:class:`~swarm_models.sampling.GridSampler`) for ``observe_ticks`` from
        the first state seen (tick 0 for the simulator's; the first sighting in sensing mode)."""
        if self.waypoints_ is not None:
            return
        sampled = self.grid_.take(tick)
        end = self.grid_.start_ + self.observe_ticks
        if sampled and tick < end:
            self.samples_.append(positions.mean(axis=0))
        if tick >= end and len(self.samples_) >= 2:
            self.waypoints_ = simplify(np.array(self.samples_), self.beta_deg)

    def current(self, positions: np.ndarray, velocities: np.ndarray) -> int:
        """Current waypoint of the swarm: the paper's estimate (3.2.2, from the centroid and mean heading),
        then ``lookahead_px`` further along W~.

        W~ is the centroid's path sampled every 10 ticks, so its points are about 20 px apart and the
        paper's estimate lies just ahead of the centroid: simulated defenders at the swarm's front would be
        pulled backwards. The true waypoints lie far ahead; looking ahead along the path corrects the pull.
        This index is what the model publishes (the planner's rollouts steer along W~ from it) and where the
        learner's :class:`DriveTarget` starts.
        """
        index = current_waypoint(self.waypoints_, positions.mean(axis=0), velocities.mean(axis=0))
        steps = np.linalg.norm(np.roll(self.waypoints_, -1, axis=0) - self.waypoints_, axis=1)
        travelled = 0.0
        for _ in range(len(self.waypoints_) - 1):
            if travelled + steps[index] > self.lookahead_px:
                break
            travelled += steps[index]
            index = (index + 1) % len(self.waypoints_)
        return index


@dataclass
class ParameterLearner:
    """Learns ``learned`` boids parameters; the others stay at ``fixed`` (the paper fixes them to the algorithm's
    known values). ``estimate_`` starts uniformly random in each range (seeded ``rng``)."""

    learned: tuple[str, ...]
    rng: np.random.Generator
    decay: float = 1.0
    horizon: int = 20
    simulations: int = 20
    fixed: BoidsParams = field(default_factory=BoidsParams)
    waypoint_radius: float = 5.0
    local_draws: int = 3
    max_pull: float = 2.0
    min_rate: float = 0.05
    estimate_: dict[str, float] = field(default_factory=dict)
    rates_: dict[str, float] = field(default_factory=dict)
    iteration_: int = 0
    error_: float = float("nan")

    def __post_init__(self) -> None:
        for name in self.learned:
            low, high = RANGES[name]
            self.estimate_[name] = float(self.rng.uniform(low, high))
            self.rates_[name] = RELAXATION

    def params(self) -> BoidsParams:
        return self.fixed.with_values(**self.estimate_)

    def _update(self, name: str, x: np.ndarray, errors: np.ndarray) -> float:
        """New estimate of one parameter from its n draws ``x`` and their (n, defenders) errors.

        The error of a defender against r_s is V-shaped with a sharp minimum at the true value and a plateau
        elsewhere, so one quadratic over the whole range (the paper's fit) has its vertex near the middle of
        the range, wherever the truth is. Our fit is local: per defender, the quadratic through the
        ``local_draws`` draws nearest the best draw of this iteration; its vertex (clipped to those draws) is
        that defender's target. The V is steeper below the truth than above it, so the targets scatter
        further above it: the estimate steps ``rate`` of the way to the defenders' mean target, but pulled by
        at most ``max_pull`` (in the parameter's units), which makes it settle on the median target rather
        than the mean (docs/evidence.md).
        """
        best = x[np.argmin(errors.mean(axis=1))]
        near = np.argsort(np.abs(x - best))[: self.local_draws]
        xs = x[near]
        design = np.column_stack([np.ones(len(xs)), xs, xs * xs])
        coef, *_ = np.linalg.lstsq(design, errors[near], rcond=None)  # (3, defenders): one fit per defender
        convex = coef[2] > 1e-12
        vertex = np.where(convex, -coef[1] / np.where(convex, 2.0 * coef[2], 1.0), best)
        target = float(np.clip(vertex, xs.min(), xs.max()).mean())
        current = self.estimate_[name]
        step = self.rates_[name] * float(np.clip(target - current, -self.max_pull, self.max_pull))
        self.rates_[name] = max(self.rates_[name] * self.decay, self.min_rate)
        low, high = RANGES[name]
        return float(np.clip(current + step, low, high))

    def warm_up(self) -> None:
        """Compile (or load) the batched simulation once, on a two-defender world, leaving no trace."""
        rng, estimate, rates = self.rng, dict(self.estimate_), dict(self.rates_)
        self.rng = np.random.default_rng(0)
        two = np.array([[0.0, 0.0], [10.0, 0.0]])
        self.iterate(two, np.zeros((2, 2)), two, np.zeros((1, 2)), 0)
        self.rng, self.estimate_, self.rates_ = rng, estimate, rates
        self.iteration_, self.error_ = 0, float("nan")

    def candidates(self) -> tuple[np.ndarray, np.ndarray]:
        """This iteration's draws, (learned, n), and the (learned · n, P) parameter batch they make: for each
        learned parameter, n vectors with it uniform in its range and the others at their current estimates."""
        base = self.params().as_array()
        n, m = self.simulations, len(self.learned)
        batch = np.tile(base, (m * n, 1))
        draws = np.empty((m, n))
        for i, name in enumerate(self.learned):
            low, high = RANGES[name]
            draws[i] = self.rng.uniform(low, high, n)
            batch[i * n : (i + 1) * n, PARAMETER_INDEX[name]] = draws[i]
        return draws, batch

    def iterate(self, start_pos, start_vel, end_pos, waypoints, waypoint_index, ticks: int | None = None) -> None:
        """One learning iteration from the state ``ticks`` (default ``horizon``) ticks ago to the positions
        observed now, the simulated defenders steering to ``waypoints`` from ``waypoint_index`` on."""
        draws, batch = self.candidates()
        m, n = draws.shape
        ticks = self.horizon if ticks is None else ticks
        errors = final_errors(
            start_pos, start_vel, waypoint_index, waypoints, batch, ticks, self.waypoint_radius, end_pos
        ).reshape(m, n, -1)  # (m, n, defenders)
        for i, name in enumerate(self.learned):
            self.estimate_[name] = self._update(name, draws[i], errors[i])
        self.error_ = float(errors.mean())
        self.iteration_ += 1


@dataclass
class DriveTarget:
    """The point the swarm steers to now, for the learner's simulations.

    It starts at the paper's current waypoint of W~ (the anchor, 3.2.2). Each iteration it moves to whichever
    of itself, the two points a step away from it along one axis (x and y in turn) and the anchor best
    predicts the observed positions (e ticks simulated with the current parameter estimates, one batch of four
    worlds); the step grows by half after a move and halves after none, within ``step_bounds_px``. So it walks to
    the corner the defenders steer to, and jumps with the anchor when they turn to their next waypoint (how
    near it comes: docs/evidence.md).
    """

    step_bounds_px: tuple[float, float] = (2.5, 80.0)
    point_: np.ndarray | None = None
    error_: float = float("nan")
    step_: float = 20.0
    refinements_: int = 0

    def candidates(self, anchor: np.ndarray) -> np.ndarray:
        """(4, 2): the target, its two neighbours along this refinement's axis and the anchor."""
        centre = anchor if self.point_ is None else self.point_
        axis = self.step_ * AXES[self.refinements_ % len(AXES)]
        return np.vstack([centre, centre + axis, centre - axis, anchor])

    def refine(
        self,
        start_pos: np.ndarray,
        start_vel: np.ndarray,
        end_pos: np.ndarray,
        anchor: np.ndarray,
        params: BoidsParams,
        horizon: int,
    ) -> np.ndarray:
        """Move to the candidate whose simulation from the start state ends nearest ``end_pos``; return it."""
        points = self.candidates(anchor)
        batch = np.tile(params.as_array(), (len(points), 1))
        # world b steers to points[b]; a radius of 0 keeps it there (the index never advances)
        errors = final_errors(start_pos, start_vel, np.arange(len(points)), points, batch, horizon, 0.0, end_pos)
        errors = errors.mean(axis=1)
        best = int(np.argmin(errors))
        self.point_, self.error_ = points[best], float(errors[best])
        low, high = self.step_bounds_px
        self.step_ = float(np.clip(self.step_ * (0.5 if best == 0 else 1.5), low, high))
        self.refinements_ += 1
        return self.point_


@dataclass
class DSSModel:
    """DSS learner: ``observe`` every state; after the observation phase, ``iterate`` learns parameters.

    With ``infer_waypoints`` (our addition, :mod:`swarm_models.waypoint_inference`) the learner's simulations
    and the published estimate use the waypoints and index inferred from consecutive states once their
    cycle is complete; without it, or until then, W~ and the paper's current-waypoint estimate (3.2.2).
    """

    variant: str
    seed: int = 0
    observe_ticks: int = 1000
    horizon: int = 20
    simulations: int = 20
    infer_waypoints: bool = True
    waypoints: WaypointLearner = field(init=False)
    learner: ParameterLearner = field(init=False)
    target: DriveTarget = field(init=False)
    tracker: WaypointTracker = field(init=False)
    states_: deque = field(init=False)
    window_errors_: deque = field(init=False)

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"DSS variant {self.variant!r} is invalid: expected one of {', '.join(VARIANTS)}")
        variant = VARIANTS[self.variant]
        self.waypoints = WaypointLearner(self.observe_ticks)
        self.learner = ParameterLearner(
            variant.learned, np.random.default_rng(self.seed), variant.decay, self.horizon, self.simulations
        )
        self.target = DriveTarget()
        self.tracker = WaypointTracker(remembered_ticks=4 * self.horizon)  # as long as the states kept
        self.states_ = deque(maxlen=4 * self.horizon)
        self.window_errors_ = deque(maxlen=WINDOWS_REMEMBERED)

    def observe(self, tick: int, positions: np.ndarray, velocities: np.ndarray, ids: np.ndarray | None = None) -> None:
        """Take a state; ``ids`` are the defenders' track ids when they were sensed (ARCHITECTURE.md section 11:
        the defenders seen change from state to state), None for the simulator's whole swarm."""
        if len(positions) == 0:
            return  # no swarm, nothing to learn from
        self.waypoints.observe(positions, tick)
        if self.infer_waypoints:
            self.tracker.observe(tick, positions, velocities, ids)
        if not self.states_ or tick > self.states_[-1][0]:
            self.states_.append((tick, positions, velocities, ids))

    def window(self) -> tuple[int, np.ndarray, np.ndarray, np.ndarray] | None:
        """The newest learning window: (ticks, start positions, start velocities, end positions) of the defenders
        in both its states. It starts at the newest state at least ``horizon`` ticks before the newest one and at
        most twice that (states come every tick from the simulator, at the sensor's rate when sensed); with
        ids, only the defenders seen in both states, matched by id. None without such a state."""
        tick, end_pos, _, end_ids = self.states_[-1]
        start = next((s for s in reversed(self.states_) if s[0] <= tick - self.horizon), None)
        if start is None or tick - start[0] > 2 * self.horizon or len(end_pos) == 0:
            return None
        start_tick, pos, vel, start_ids = start
        pairs = matched_defenders(pos, start_ids, end_pos, end_ids)
        if pairs is None:
            return None
        a, b = pairs
        return tick - start_tick, pos[a], vel[a], end_pos[b]

    def ready(self) -> bool:
        return self.waypoints.waypoints_ is not None and len(self.waypoints.waypoints_) >= 1

    def iterate(self) -> bool:
        """One learning iteration on the newest state; False when there is nothing to learn from. The
        simulations steer along the inferred waypoints from the index of the window's first state when that is
        known; otherwise the drive target is refined and they steer to it.

        A window in which the swarm turns to its next waypoint is one that a single drive target cannot
        explain. r_s and r_c change the simulated positions by a few pixels and are learned from every window;
        r_a changes them by less than those windows' model error, which pulls its estimate above the truth. So
        with the drive target a selective variant (DSS-3) learns only from the windows whose drive-target error
        is at most the median of the last ``WINDOWS_REMEMBERED``; with the inferred waypoints every window is
        learned from (docs/evidence.md).
        """
        if not self.ready() or not self.states_:
            return False
        window = self.window()
        if window is None:
            return False
        ticks, pos, vel, end_pos = window
        index = self.tracker.index_at(self.states_[-1][0] - ticks)  # None without inference: it sees nothing
        if index is not None:
            self.learner.iterate(pos, vel, end_pos, self.tracker.waypoints, index, ticks)
            return True
        anchor = self.waypoints.waypoints_[self.waypoints.current(pos, vel)]
        target = self.target.refine(pos, vel, end_pos, anchor, self.learner.params(), ticks)
        self.window_errors_.append(self.target.error_)
        if VARIANTS[self.variant].selective and self.target.error_ > np.median(self.window_errors_):
            return True
        self.learner.iterate(pos, vel, end_pos, target[None], 0, ticks)
        return True

    def estimated_waypoints(self) -> tuple[np.ndarray, int]:
        """The waypoint list to publish and the index the swarm steers to from the newest state (-1 when
        unknown): the inferred ones when known, otherwise W~ and the paper's current-waypoint estimate."""
        if not self.ready() or not self.states_:
            return np.empty((0, 2)), -1
        _, pos, vel, _ = self.states_[-1]
        inferred = self.tracker.current(pos)
        if inferred is not None:
            return self.tracker.waypoints, inferred
        return self.waypoints.waypoints_, self.waypoints.current(pos, vel) if len(pos) else -1
