"""One full Monte Carlo plan cycle (|V| = 300 rollouts x h = 800 ticks) at 60, 120 and 240 defenders, for HAS
rollouts (collisions with the predicted ellipse of each tick) and DSS rollouts (the estimated swarm's 800-tick
simulation, extended between re-anchors as in the planner node, then collisions with it), against a
straightforward numpy implementation of the same cycle (Python loop over ticks, brute-force distances) in the
same run. One core.

Then the sequence search (planners ``*_cem``) beside the paper's cycle, as the planner node runs it: a whole
cycle (the forecast, the hazard, the anytime cross-entropy search within ``--budget-ms``, the interaction-aware
re-scoring for DSS), cycles 1 tick apart with the attacker at the swarm's edge; median, p95 and worst cycle,
and the candidates weighed per cycle. HAS plans with the planner's default member forecast (the patrol's
flow over ``reflex_ticks``), HAS cv with ``reflex_forecast:=constant_velocity``. The goal is one tick
(16.7 ms), so that the attacker replans every tick.

Last, sensing mode (ARCHITECTURE.md section 11): the DSS sequence search on tracks against the same search on the
exact state, in the same loop over the same swarm (the ``field`` sensor's 2 px, p 0.95, no identities, every
defender in range, a frame every other tick): the tracker's update per frame and the plan cycle from the exact
state and from the sensed snapshot, median, p99 and worst.

    python benchmarks/bench_plan_cycle.py [--repeats 10] [--budget-ms 12] [--threads 1]
        [--sections paper sensed]

``--threads``: numba's threads for the swarm simulations, as the planner node's ``threads`` parameter (default
1, the node's: on the 2-core machine a second thread makes a one-world simulation slower, not faster); BLAS
is held to one thread, as in the nodes.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numba
import numpy as np
from threadpoolctl import threadpool_limits
from timing import median_ms

from attacker_planner.kinematics import sample_actions
from attacker_planner.montecarlo import MonteCarloPlanner, score
from attacker_planner.patrol_flow import PatrolFlow
from attacker_planner.planner_node import defaults
from attacker_planner.sequence import SequencePlanner
from attacker_planner.sequence_models import ConstantVelocity, DSSSequence, HASSequence
from attacker_planner.swarm_forecast import SwarmForecast
from swarm_models.has.ellipse import chi2_scale
from swarm_models.has.forecast import EllipseForecaster
from swarm_models.perception import Perception, perception_params
from swarm_msgs_py.convert import WorldArrays
from swarm_msgs_py.robot import Goal, Odom
from swarm_sim.reference import tick_reference
from swarm_sim.scenario import PX_S_PER_VELOCITY, load_scenario, tick_stamp_ns
from swarm_sim.sensing import PROFILES, SensingModel
from swarm_sim.world import reset, step

DEFAULTS = defaults()
SECTIONS = ("paper", "sensed")
"""``--sections``: the paper's cycle with the sequence search beside it, and sensing mode's cycles."""
REFLEX_TICKS = DEFAULTS["reflex_ticks"]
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


def observed(scenario, n: int):
    """The world after 1200 ticks with ``n`` defenders, the HAS model and a patrol flow fed with it."""
    world = reset(scenario, n, np.random.default_rng(n), 0.0)
    model, flow = EllipseForecaster(), PatrolFlow(ticks=REFLEX_TICKS)
    for _ in range(1200):
        world = step(world, np.zeros(2), scenario, 10**9)
        model.observe(world.defender_pos, world.tick)
        flow.observe(world.tick, world.defender_pos, world.defender_vel)
        if world.tick % 10 == 0:
            model.update()
    return world, model, flow


def measure(scenario, target: np.ndarray, n: int, repeats: int) -> tuple[float, ...]:
    """Median ms of HAS, numpy HAS and DSS plan cycles, the slowest DSS cycle (a full re-simulation) and the
    median numpy DSS cycle, with ``n`` defenders."""
    world, model, _ = observed(scenario, n)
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


def measure_sequence(scenario, n: int, budget_ms: float, cycles: int = 60) -> dict[str, tuple]:
    """Per model: (median, p95, worst) ms of whole sequence-search cycles and the median candidates per cycle."""
    world, model, flow = observed(scenario, n)
    centre = world.defender_pos.mean(axis=0)
    edge = centre + [np.ptp(world.defender_pos[:, 0]) / 2 + 40.0, 0.0]  # just outside the swarm, facing it
    source, forecast = model.forecast_tick_, model.predict()
    out = {}
    for name in ("HAS", "HAS cv", "DSS"):
        planner = SequencePlanner(np.random.default_rng(0), budget_s=budget_ms / 1e3)
        if name == "DSS":
            sequence = DSSSequence(planner)
        else:  # HAS: the patrol flow, its fits (a share each tick) inside the cycles; HAS cv: constant velocity
            members = ConstantVelocity() if name == "HAS cv" else flow
            sequence = HASSequence(planner, chi2_scale(0.999955), REFLEX_TICKS, members)
        times, candidates = [], []
        for k in range(cycles):
            tick = world.tick + k
            state = WorldArrays(
                tick, 0, world.defender_pos, world.defender_vel, edge, VELOCITY, np.array(scenario.target), 10.0, 6.0
            )
            t0 = time.perf_counter()
            sequence.observe(tick, world.defender_pos, world.defender_vel)
            if name == "DSS":
                estimate = {"params": scenario.boids, "waypoints": scenario.waypoint_array}
                plan = sequence.plan(state, {**estimate, "current": world.waypoint_index}, time.perf_counter)
            else:
                plan = sequence.plan(state, {"tick": source, "forecast": forecast}, time.perf_counter)
            times.append((time.perf_counter() - t0) * 1e3)
            candidates.append(plan.candidates)
        warm = np.array(times[5:])  # the first cycles compile nothing but fill the forecast
        out[name] = (np.median(warm), np.percentile(warm, 95), warm.max(), np.median(candidates))
    return out


def measure_sensed(scenario, n: int, budget_ms: float, frames: int = 90) -> dict[str, np.ndarray]:
    """Per stage (tracker, plan from the state, plan from the tracks): ms of each of ``frames`` frames."""
    world, _, _ = observed(scenario, n)
    sensor = replace(PROFILES["field"], range_px=0.0)
    sensing = SensingModel(sensor, np.random.default_rng(n))
    perception = Perception(perception_params(sensor, scenario))
    target = np.asarray(scenario.target, dtype=np.float64)
    perception.goal_at(lambda: Goal(0, target), 0.0)
    edge = world.defender_pos.mean(axis=0) + [np.ptp(world.defender_pos[:, 0]) / 2 + 40.0, 0.0]
    searches = {
        name: DSSSequence(SequencePlanner(np.random.default_rng(0), budget_s=budget_ms / 1e3))
        for name in ("state", "tracks")
    }
    estimate = {"params": scenario.boids, "waypoints": scenario.waypoint_array}
    times: dict[str, list[float]] = {"tracker": [], "state": [], "tracks": []}
    while len(times["tracks"]) < frames:
        world = step(world, np.zeros(2), scenario, 10**9)
        stamp = tick_stamp_ns(world.tick)
        perception.odometry(lambda s=stamp: Odom(s, edge, VELOCITY * PX_S_PER_VELOCITY), stamp / 1e9)
        sensing.sense(stamp, edge, world.defender_pos, world.defender_vel * PX_S_PER_VELOCITY)
        for frame in sensing.arrived(stamp):
            t0 = time.perf_counter()
            snapshot = perception.sensed(frame, stamp / 1e9)
            times["tracker"].append((time.perf_counter() - t0) * 1e3)
            exact = WorldArrays(
                world.tick, stamp, world.defender_pos, world.defender_vel, edge, VELOCITY, target, 10.0, 6.0
            )
            for name, state in (("state", exact), ("tracks", snapshot)):
                t0 = time.perf_counter()
                searches[name].observe(state.tick, state.defender_pos, state.defender_vel, state.ids)
                searches[name].plan(state, {**estimate, "current": world.waypoint_index}, time.perf_counter)
                times[name].append((time.perf_counter() - t0) * 1e3)
    return {name: np.array(values[10:]) for name, values in times.items()}  # the first fill the forecasts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--budget-ms", type=float, default=12.0)
    parser.add_argument(
        "--threads", type=int, default=DEFAULTS["threads"], choices=range(1, numba.config.NUMBA_NUM_THREADS + 1)
    )
    parser.add_argument("--sections", nargs="+", choices=SECTIONS, default=list(SECTIONS), help="(all)")
    args = parser.parse_args()
    numba.set_num_threads(args.threads)
    threadpool_limits(limits=1)
    scenario = load_scenario("hard")
    if "paper" in args.sections:
        paper_and_sequence(scenario, args)
    if "sensed" in args.sections:
        sensed(scenario, args)


def paper_and_sequence(scenario, args: argparse.Namespace) -> None:
    """The paper's cycle against numpy, then the sequence search against the paper's cycle."""
    target = np.array(scenario.target)
    print(
        f"{'defenders':>9} | {'HAS ms':>7} | {'numpy HAS ms':>12} | {'ratio':>6} | {'DSS ms':>7} | "
        f"{'DSS max ms':>10} | {'numpy DSS ms':>12} | {'ratio':>6}"
    )
    print("-" * 93)
    paper = {}
    for n in (60, 120, 240):
        h, nh, d, d_max, nd = measure(scenario, target, n, args.repeats)
        paper[n] = {"HAS": h, "DSS": d}
        print(
            f"{n:>9} | {h:>7.1f} | {nh:>12.1f} | {nh / h:>5.1f}x | {d:>7.1f} | {d_max:>10.1f} | {nd:>12.1f} | "
            f"{nd / d:>5.1f}x"
        )
    print()
    print(f"sequence search (planners *_cem), budget {args.budget_ms:g} ms, whole cycles 1 tick apart:")
    print(
        f"{'defenders':>9} | {'model':>8} | {'cem p50 ms':>10} | {'p95 ms':>7} | {'max ms':>7} | "
        f"{'candidates':>10} | {'paper ms':>8} | {'paper / cem':>11}"
    )
    print("-" * 90)
    for n in (60, 120, 240):
        for name, (p50, p95, worst, cands) in measure_sequence(scenario, n, args.budget_ms).items():
            base = paper[n][name.split()[0]]
            print(
                f"{n:>9} | {name:>8} | {p50:>10.1f} | {p95:>7.1f} | {worst:>7.1f} | {cands:>10.0f} | "
                f"{base:>8.1f} | {base / p50:>10.2f}x"
            )


def sensed(scenario, args: argparse.Namespace) -> None:
    """The DSS sequence search on tracks against the same search on the exact state, and the tracker."""
    print(f"sensing mode (field sensor, full view, no identities), DSS sequence search, budget {args.budget_ms:g} ms:")
    print(f"{'defenders':>9} | {'stage':>16} | {'p50 ms':>7} | {'p99 ms':>7} | {'max ms':>7} | {'p50 / state':>11}")
    print("-" * 72)
    for n in (60, 120, 240):
        stages = measure_sensed(scenario, n, args.budget_ms)
        base = np.median(stages["state"])
        for name, label in (
            ("tracker", "tracker update"),
            ("state", "plan from state"),
            ("tracks", "plan from tracks"),
        ):
            ms = stages[name]
            print(
                f"{n:>9} | {label:>16} | {np.median(ms):>7.1f} | {np.percentile(ms, 99):>7.1f} | {ms.max():>7.1f} | "
                f"{np.median(ms) / base:>10.2f}x"
            )


if __name__ == "__main__":
    main()
