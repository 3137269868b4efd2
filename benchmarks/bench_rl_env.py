"""Environment steps per second of ``SwarmInfiltration-v0`` (issue 19): one game, Gymnasium's SyncVectorEnv of
N single games (the baseline for many games at once), and our batched vector env (every game advanced by one
kernel call), for pixel and vector observations; and the wall time of one whole game under a random policy
(hard, 60 defenders: with the paper's 10-minute limit a random attacker times out after 9000 steps of 4
ticks, or is caught before). The ratio column is steps/s over the single game's, measured in the same run.

    python benchmarks/bench_rl_env.py [--defenders 60] [--steps 3000] [--envs 8 32 128]
"""

from __future__ import annotations

import argparse
import time
from functools import partial

import gymnasium as gym
import numpy as np

from swarm_infiltration.rl.env import ENV_ID, SwarmInfiltrationEnv, SwarmInfiltrationVectorEnv


def rate(env, steps: int, batch: int) -> float:
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    started = time.perf_counter()
    for _ in range(steps):
        action = rng.integers(0, 10, batch) if batch > 1 else int(rng.integers(0, 10))
        out = env.step(action)
        if batch == 1 and (out[2] or out[3]):
            env.reset()
    return steps * batch / (time.perf_counter() - started)


def one_game(observation: str, defenders: int, seed: int) -> tuple[float, int, str]:
    env = SwarmInfiltrationEnv(observation=observation, defenders=defenders)
    env.reset(seed=seed)
    rng, steps, started = np.random.default_rng(seed), 0, time.perf_counter()
    while True:
        _, _, terminated, truncated, info = env.step(int(rng.integers(0, 10)))
        steps += 1
        if terminated or truncated:
            return time.perf_counter() - started, steps, info["outcome"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--defenders", type=int, default=60)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--envs", type=int, nargs="+", default=[8, 32, 128])
    args = parser.parse_args()
    options = {"defenders": args.defenders}
    SwarmInfiltrationEnv(**options).reset(seed=0)  # compile (or load) the kernel outside the timings
    print(f"hard, {args.defenders} defenders, 4 ticks per step, random actions")
    print(f"{'observation':>11} | {'env':>26} | {'steps/s':>9} | ratio")
    for observation in ("pixels", "vector"):
        base = rate(SwarmInfiltrationEnv(observation=observation, **options), args.steps, 1)
        print(f"{observation:>11} | {'one game':>26} | {base:9.0f} | 1.00")
        for n in args.envs:
            steps = max(50, args.steps // n)
            sync = gym.vector.SyncVectorEnv([partial(gym.make, ENV_ID, observation=observation, **options)] * n)
            r = rate(sync, steps, n)
            print(f"{observation:>11} | {f'SyncVectorEnv x{n}':>26} | {r:9.0f} | {r / base:.2f}")
            r = rate(SwarmInfiltrationVectorEnv(n, observation=observation, **options), steps, n)
            print(f"{observation:>11} | {f'SwarmInfiltrationVectorEnv {n}':>26} | {r:9.0f} | {r / base:.2f}")
    print("\none game, random policy (wall s, steps, outcome):")
    for observation in ("pixels", "vector"):
        games = [one_game(observation, args.defenders, seed) for seed in range(3)]
        print(f"{observation:>11} | " + " | ".join(f"{t:.2f} s, {n} steps, {o}" for t, n, o in games))


if __name__ == "__main__":
    main()
