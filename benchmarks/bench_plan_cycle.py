"""One full Monte Carlo plan cycle (|V| = 300 rollouts x h = 800 ticks) at 60, 120 and 240 defenders, for HAS
rollouts (collisions with the predicted ellipse of each tick) and DSS rollouts (the estimated swarm's 800-tick
simulation, extended between re-anchors as in the planner node, then collisions with it), against a
straightforward numpy implementation of the same cycle (Python loop over ticks, brute-force distances) in the
same run. One core.

    python benchmarks/bench_plan_cycle.py [--repeats 10]
"""

from __future__ import annotations

import argparse

import numpy as np
from timing import median_ms

from attacker_planner.kinematics import sample_actions
from attacker_planner.montecarlo import MonteCarloPlanner, score
from attacker_planner.swarm_forecast import SwarmForecast
from swarm_models.has.forecast import EllipseForecaster
from swarm_sim.reference import tick_reference
from swarm_sim.scenario import load_scenario
from swarm_sim.world import reset, step

ATTACKER = np.array([700.0, 520.0])
VELOCITY = np.array([-1.0, 0.0])


def numpy_paths(actions: np.ndarray, horizon: int) -> np.ndarray:
    pos = np.tile(ATTACKER, (len(actions), 1))
    vel = np.tile(VELOCITY, (len(actions), 1))
    out = np.empty((horizon, len(actions), 2))
    for t in range(horizon):
        pos = pos + vel
        norm = np.linalg.norm(vel, axis=1, keepdims=True)
        vel = np.where(norm > 1.0, vel / norm, vel) + actions
        pos = pos + vel
        out[t] = pos
    return out


def numpy_has(rng, ellipses, target):
    actions = sample_actions(rng, 300, 0.1)
    paths = numpy_paths(actions, 800)
    collided = np.empty(paths.shape[:2], bool)
    for t in range(800):
        xc, yc, a, b, th = ellipses[t]
        dx, dy = paths[t, :, 0] - xc, paths[t, :, 1] - yc
        u = (dx * np.cos(th) + dy * np.sin(th)) / a
        v = (-dx * np.sin(th) + dy * np.cos(th)) / b
        collided[t] = u * u + v * v <= 1
    return score(paths, collided, target, 10.0)


def numpy_dss(rng, world, scenario, target):
    actions = sample_actions(rng, 300, 0.1)
    paths = numpy_paths(actions, 800)
    pos, vel, idx = world.defender_pos, world.defender_vel, world.waypoint_index
    collided = np.empty(paths.shape[:2], bool)
    for t in range(800):
        pos, vel, idx, _, _ = tick_reference(
            pos,
            vel,
            idx,
            scenario.waypoint_array,
            scenario.boids.as_array(),
            np.zeros(2),
            np.zeros(2),
            np.zeros(2),
            False,
            5.0,
        )
        collided[t] = (np.linalg.norm(paths[t, :, None] - pos[None], axis=2) < 6.0).any(axis=1)
    return score(paths, collided, target, 10.0)


def measure(scenario, target: np.ndarray, n: int, repeats: int) -> tuple[float, ...]:
    """Median ms of HAS, numpy HAS and DSS plan cycles, the slowest DSS cycle (a full re-simulation) and the
    median numpy DSS cycle, with ``n`` defenders."""
    world = reset(scenario, n, np.random.default_rng(n), 0.0)
    model = EllipseForecaster()
    for _ in range(1200):
        world = step(world, np.zeros(2), scenario, 10**9)
        model.observe(world.defender_pos, world.tick)
        if world.tick % 10 == 0:
            model.update()
    ellipses = model.predict()
    planner = MonteCarloPlanner(np.random.default_rng(0))
    rng = np.random.default_rng(1)

    def has():
        planner.plan_has(ATTACKER, VELOCITY, target, 10.0, ellipses)

    forecast = SwarmForecast()
    clock = {"tick": world.tick}

    def dss():
        # consecutive cycles, each about 3 ticks after the previous one: the swarm simulation is extended,
        # and redone from the newest state every 60 ticks (reanchor_ticks)
        clock["tick"] += 3
        swarm = forecast.positions(
            clock["tick"],
            world.defender_pos,
            world.defender_vel,
            world.waypoint_index,
            scenario.waypoint_array,
            scenario.boids.as_array(),
        )
        planner.plan_dss(ATTACKER, VELOCITY, target, 10.0, swarm, 6.0)

    h = median_ms(has, repeats)
    d, d_max = median_ms(dss, 60, worst=True)
    nh = median_ms(lambda: numpy_has(rng, ellipses, target), max(2, repeats // 3))
    nd = median_ms(lambda: numpy_dss(rng, world, scenario, target), 2)
    return h, nh, d, d_max, nd


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    scenario = load_scenario("hard")
    target = np.array(scenario.target)
    print(
        f"{'defenders':>9} | {'HAS ms':>7} | {'numpy HAS ms':>12} | {'ratio':>6} | {'DSS ms':>7} | "
        f"{'DSS max ms':>10} | {'numpy DSS ms':>12} | {'ratio':>6}"
    )
    print("-" * 93)
    for n in (60, 120, 240):
        h, nh, d, d_max, nd = measure(scenario, target, n, args.repeats)
        print(
            f"{n:>9} | {h:>7.1f} | {nh:>12.1f} | {nh / h:>5.1f}x | {d:>7.1f} | {d_max:>10.1f} | {nd:>12.1f} | "
            f"{nd / d:>5.1f}x"
        )


if __name__ == "__main__":
    main()
