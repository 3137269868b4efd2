"""DSS learning curves (paper figure 8a, section 4.2.2): a true swarm patrols medium with 100 defenders; after
the 1000-tick observation phase the DSS learner runs one iteration every 3 ticks for 60 s, seeing only the
observed states (its waypoints are learned: inferred, or the paper's W~; its initial estimate is random).
The curve is the normalised squared error ((p~ - p) / p)^2 of each learned parameter at the start (the
random initial estimate) and after each second of learning."""

from __future__ import annotations

import numpy as np

from swarm_models.dss import VARIANTS, DSSModel, normalised_squared_error
from swarm_models.waypoint_quality import NO_ATTACKER_TICKS
from swarm_sim.params import BoidsParams
from swarm_sim.scenario import TICKS_PER_SECOND, load_scenario
from swarm_sim.world import reset, step

OBSERVE_TICKS = 1000
ITERATE_EVERY = 3


def learning_curve(
    variant: str, seed: int, defenders: int = 100, seconds: int = 60, infer_waypoints: bool = True
) -> dict[str, np.ndarray]:
    """Per learned parameter, its normalised squared error after 0, 1, ..., ``seconds`` seconds of learning."""
    scenario = load_scenario("medium")
    truth = BoidsParams().as_dict()
    world = reset(scenario, defenders, np.random.default_rng(100 + seed), 0.0)
    model = DSSModel(variant, seed=seed, observe_ticks=OBSERVE_TICKS, infer_waypoints=infer_waypoints)
    learned = VARIANTS[variant].learned
    curve = {name: [normalised_squared_error(model.learner.estimate_[name], truth[name])] for name in learned}
    for _ in range(OBSERVE_TICKS + seconds * TICKS_PER_SECOND):
        world = step(world, np.zeros(2), scenario, NO_ATTACKER_TICKS)
        model.observe(world.tick, world.defender_pos, world.defender_vel)
        learning_ticks = world.tick - OBSERVE_TICKS
        if learning_ticks > 0 and world.tick % ITERATE_EVERY == 0:
            model.iterate()
        if learning_ticks > 0 and learning_ticks % TICKS_PER_SECOND == 0:
            for name in learned:
                curve[name].append(normalised_squared_error(model.learner.estimate_[name], truth[name]))
    return {name: np.array(values) for name, values in curve.items()}
