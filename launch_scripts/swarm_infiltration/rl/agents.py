"""``swarm-infiltration rl train|evaluate``: the paper's DQN baselines (section 4.2.3) with Stable-Baselines3
on :mod:`swarm_infiltration.rl.env`, and one modern baseline the paper did not try.

Agents: ``dqn1`` (DQN with the Atari CNN of the original DQN on 4 stacked 84x84 frames, rewards of DQN-1),
``dqn2`` (the same with 1/d shaping), ``duelling`` (DQN-2 with a duelling Q-network: V(s) + A(s, a) - mean A,
on the same CNN), as the paper trained them: ε from 1.0 to 0.1 over the first 5000 steps, γ = 0.99; and
``ppo`` (PPO on the vector observations with DQN-2's rewards, 8 games at once).
The budget is games (``--games``; PPO's games can end in the same step, and then a few more
are played), environment steps (``--steps``) or wall time (``--wall-s``), whichever ends first. ``--out DIR``
gets checkpoints (``checkpoints/``), the final model (``model.zip``), one line per finished game
(``games.csv``: game, outcome, steps, reward) and a TensorBoard log (``tb/``); a tqdm bar counts games and
outcomes. ``train --resume`` goes on with the training in ``--out`` (its model, and for the DQNs its replay
buffer, ``replay_buffer.pkl``, saved at the end of each run), appending to its game log: ``--games`` and
``--steps`` then count the whole training, ``--wall-s`` this run, so that a training of days can be done in
runs of hours. ``evaluate`` plays ``--games`` games with a saved model (greedy) and prints the outcomes.

Needs the ``rl`` extra (``pip install '.[rl]'``: torch, stable-baselines3, tensorboard).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from collections import Counter
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from swarm_infiltration.rl.env import OUTCOMES, SwarmInfiltrationEnv
from swarm_sim.scenario import ScenarioError, load_scenario

AGENTS = ("dqn1", "dqn2", "duelling", "ppo")
EXPLORATION_STEPS = 5000
"""Steps over which ε falls from 1.0 to 0.1 (paper 4.2.3)."""
PPO_GAMES = 8
"""Games PPO plays at once."""


def _sb3() -> Any:
    """Stable-Baselines3, or a one-line error that names the extra to install."""
    try:
        import stable_baselines3
    except ImportError:
        raise SystemExit(
            "swarm-infiltration rl: error: the RL baselines need the 'rl' extra: pip install 'swarm-infiltration[rl]'"
        ) from None
    return stable_baselines3


def duelling_policy() -> type:
    """A DQN CnnPolicy whose Q-network is duelling (Wang et al. 2016): Q = V + A - mean(A)."""
    from stable_baselines3.dqn.policies import CnnPolicy, QNetwork
    from torch import nn

    class DuellingQNetwork(QNetwork):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            hidden = self.net_arch[-1] if self.net_arch else 512
            self.value = nn.Sequential(nn.Linear(self.features_dim, hidden), nn.ReLU(), nn.Linear(hidden, 1))
            self.advantage = nn.Sequential(
                nn.Linear(self.features_dim, hidden), nn.ReLU(), nn.Linear(hidden, int(self.action_space.n))
            )
            self.q_net = None

        def forward(self, obs: Any) -> Any:
            features = self.extract_features(obs, self.features_extractor)
            advantage = self.advantage(features)
            return self.value(features) + advantage - advantage.mean(dim=1, keepdim=True)

    class DuellingCnnPolicy(CnnPolicy):
        def make_q_net(self) -> QNetwork:
            args = self._update_features_extractor(self.net_args, features_extractor=None)
            return DuellingQNetwork(**args).to(self.device)

    return DuellingCnnPolicy


def make_model(agent: str, env: Any, seed: int, steps: int, tensorboard: str | None, buffer_size: int) -> Any:
    """The agent's SB3 model; ε's schedule spans :data:`EXPLORATION_STEPS` of the ``steps`` budget."""
    sb3 = _sb3()
    if agent == "ppo":
        return sb3.PPO("MlpPolicy", env, seed=seed, tensorboard_log=tensorboard, verbose=0, n_steps=256)
    policy = duelling_policy() if agent == "duelling" else "CnnPolicy"
    return sb3.DQN(
        policy,
        env,
        seed=seed,
        gamma=0.99,
        exploration_initial_eps=1.0,
        exploration_final_eps=0.1,
        exploration_fraction=min(1.0, EXPLORATION_STEPS / steps),
        learning_starts=1000,
        buffer_size=buffer_size,
        optimize_memory_usage=True,
        replay_buffer_kwargs={"handle_timeout_termination": False},
        tensorboard_log=tensorboard,
        verbose=0,
    )


def environment(agent: str, scenario: str, defenders: int, time_limit_s: float) -> Any:
    """The agent's games as SB3 takes them (a VecEnv): one for the DQNs, :data:`PPO_GAMES` for PPO."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    options = {"scenario": scenario, "defenders": defenders, "time_limit_s": time_limit_s}
    if agent == "ppo":
        return DummyVecEnv([partial(SwarmInfiltrationEnv, observation="vector", reward="dqn2", **options)] * PPO_GAMES)
    reward = "dqn1" if agent == "dqn1" else "dqn2"
    return DummyVecEnv([partial(SwarmInfiltrationEnv, observation="pixels", reward=reward, **options)])


def game_log(path: Path, games: int, wall_s: float, bar: Any, played: Counter | None = None) -> Any:
    """An SB3 callback that writes each finished game to ``path`` (CSV), counts outcomes on ``bar`` and stops
    the training after ``games`` games or ``wall_s`` seconds; ``played``: the outcomes of the games already in
    ``path`` (a resumed training appends to it)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class GameLog(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.outcomes = Counter(played or {})

        def _on_training_start(self) -> None:
            self.file = path.open("a" if played is not None else "w", newline="")
            self.writer = csv.writer(self.file)
            if played is None:
                self.writer.writerow(["game", "outcome", "steps", "reward", "total_steps"])
            n = self.training_env.num_envs
            self.lengths, self.returns = np.zeros(n, int), np.zeros(n)
            self.deadline = time.monotonic() + wall_s

        def _on_step(self) -> bool:
            self.lengths += 1
            self.returns += self.locals["rewards"]
            for b in np.flatnonzero(self.locals["dones"]):
                outcome = self.locals["infos"][b].get("outcome", "")
                self.outcomes[outcome] += 1
                game = sum(self.outcomes.values())
                self.writer.writerow(
                    [game, outcome, self.lengths[b], round(float(self.returns[b]), 3), self.num_timesteps]
                )
                self.file.flush()
                self.logger.record("games/reached", self.outcomes["reached"])
                self.logger.record("games/captured", self.outcomes["captured"])
                self.logger.record("games/timeout", self.outcomes["timeout"])
                self.lengths[b], self.returns[b] = 0, 0.0
                bar.update(1)
                bar.set_postfix_str(", ".join(f"{k} {self.outcomes[k]}" for k in OUTCOMES))
            return sum(self.outcomes.values()) < games and time.monotonic() < self.deadline

        def _on_training_end(self) -> None:
            self.file.close()

    return GameLog()


REPLAY_BUFFER = "replay_buffer.pkl"


def resumable(args: argparse.Namespace) -> dict[str, Any]:
    """The summary of the training in ``args.out`` that ``train --resume`` goes on with; ValueError when there is
    none, or it is of another agent or game."""
    path = args.out / "summary.json"
    if not path.is_file() or not (args.out / "model.zip").is_file():
        raise ValueError(f"--out {str(args.out)!r} holds no training to resume (summary.json and model.zip)")
    previous = json.loads(path.read_text())
    for name in ("agent", "scenario", "defenders", "time_limit_s"):
        value = getattr(args, name)
        if previous.get(name) != value:
            raise ValueError(f"--{name.replace('_', '-')} {value!r}: the training in --out has {previous.get(name)!r}")
    if args.agent != "ppo" and not (args.out / REPLAY_BUFFER).is_file():
        raise ValueError(f"--out {str(args.out)!r} holds no {REPLAY_BUFFER} to resume the DQN's training with")
    return previous


def load_model(agent: str, out: Path, env: Any) -> Any:
    """The training's model from ``out``, with its replay buffer for the DQNs, bound to ``env``."""
    sb3 = _sb3()
    algo = sb3.PPO if agent == "ppo" else sb3.DQN
    model = algo.load(out / "model.zip", env=env, device="cpu", tensorboard_log=str(out / "tb"))
    if agent != "ppo":
        model.load_replay_buffer(out / REPLAY_BUFFER)
    return model


def train(args: argparse.Namespace, previous: dict[str, Any] | None = None) -> dict[str, Any]:
    """Train ``args.agent`` until ``args.games`` games or ``args.steps`` steps, or go on with the training in
    ``args.out`` whose summary is ``previous`` (:func:`resumable`); the summary it writes."""
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from tqdm import tqdm

    started = time.monotonic()
    args.out.mkdir(parents=True, exist_ok=True)
    env = environment(args.agent, args.scenario, args.defenders, args.time_limit_s)
    if previous is None:
        model = make_model(args.agent, env, args.seed, args.steps, str(args.out / "tb"), args.buffer_size)
        played = None
    else:
        model = load_model(args.agent, args.out, env)
        played = Counter(row["outcome"] for row in csv.DictReader((args.out / "games.csv").open()))
    done = sum(played.values()) if played else 0
    with tqdm(total=args.games, initial=done, unit="game", desc=args.agent, file=sys.stderr, disable=None) as bar:
        log = game_log(args.out / "games.csv", args.games, args.wall_s, bar, played)
        every = max(1, args.checkpoint_every // env.num_envs)
        checkpoints = CheckpointCallback(every, str(args.out / "checkpoints"), name_prefix=args.agent)
        steps = max(0, args.steps - model.num_timesteps)
        if done < args.games and steps:
            callback = CallbackList([log, checkpoints])
            model.learn(steps, callback=callback, tb_log_name=args.agent, reset_num_timesteps=previous is None)
    model.save(args.out / "model.zip")
    if args.agent != "ppo":
        model.save_replay_buffer(args.out / REPLAY_BUFFER)
    summary = {
        "agent": args.agent,
        "wall_s": round(time.monotonic() - started + (previous["wall_s"] if previous else 0.0), 1),
        "runs": previous.get("runs", 1) + 1 if previous else 1,
        "scenario": args.scenario,
        "defenders": args.defenders,
        "time_limit_s": args.time_limit_s,
        "steps": int(model.num_timesteps),
        "games": sum(log.outcomes.values()),
        **{k: log.outcomes[k] for k in OUTCOMES},
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def evaluate(args: argparse.Namespace) -> dict[str, Any]:
    """Play ``args.games`` games greedily with the saved model ``args.model``."""
    sb3 = _sb3()
    algo = sb3.PPO if args.agent == "ppo" else sb3.DQN
    model = algo.load(args.model, device="cpu")
    observation = "vector" if args.agent == "ppo" else "pixels"
    options = {"scenario": args.scenario, "defenders": args.defenders, "time_limit_s": args.time_limit_s}
    env = SwarmInfiltrationEnv(observation=observation, **options)
    outcomes: Counter[str] = Counter()
    for game in range(args.games):
        obs, _ = env.reset(seed=args.seed + game)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(int(action))
            done = terminated or truncated
        outcomes[info["outcome"]] += 1
    return {"agent": args.agent, "games": args.games, **{k: outcomes[k] for k in OUTCOMES}}


def results_table(folders: list[Path]) -> str:
    """A Markdown table of trainings (``train --out`` folders): games, steps, wall time and outcomes over all
    games and over the last 100."""
    lines = [
        "| agent | scenario | defenders | games | steps | wall time | all: reached / captured / timeout "
        "| last 100: reached / captured / timeout |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def counts(games: list[dict[str, str]]) -> str:
        c = Counter(g["outcome"] for g in games)
        return " / ".join(f"{c[k]} ({100 * c[k] / max(1, len(games)):.0f} %)" for k in OUTCOMES)

    for folder in folders:
        summary = json.loads((folder / "summary.json").read_text())
        rows = list(csv.DictReader((folder / "games.csv").open()))
        lines.append(
            f"| {summary['agent']} | {summary['scenario']} | {summary['defenders']} | {len(rows)} | "
            f"{summary['steps']} | {summary['wall_s'] / 60:.0f} min | {counts(rows)} | {counts(rows[-100:])} |"
        )
    return "\n".join(lines)


def add_parser(sub: Any, positive: Any) -> None:
    rl = sub.add_parser("rl", help="the paper's DQN baselines and PPO on the Gymnasium environment (paper 4.2.3)")
    actions = rl.add_subparsers(dest="rl_command", required=True)
    for name in ("train", "evaluate"):
        cmd = actions.add_parser(name)
        cmd.add_argument("--agent", choices=AGENTS, required=True)
        cmd.add_argument("--scenario", default="hard", help="easy, medium, hard or a YAML file (hard)")
        cmd.add_argument("--defenders", type=positive(int), default=60, help="number of defenders (60)")
        cmd.add_argument("--seed", type=positive(int), default=0)
        cmd.add_argument("--games", type=positive(int), default=100, help="games to play (100)")
        cmd.add_argument("--time-limit-s", type=positive(float), default=600.0, help="sim time of a game (600)")
    train_cmd = actions.choices["train"]
    train_cmd.add_argument("--steps", type=positive(int), default=10_000_000, help="step budget (10 000 000)")
    train_cmd.add_argument("--wall-s", type=positive(float), default=math.inf, help="wall-time budget (none)")
    train_cmd.add_argument("--out", type=Path, required=True, help="folder for the model, logs and checkpoints")
    train_cmd.add_argument("--buffer-size", type=positive(int), default=50_000, help="DQN replay buffer (50 000)")
    train_cmd.add_argument("--checkpoint-every", type=positive(int), default=50_000, help="steps (50 000)")
    train_cmd.add_argument(
        "--resume", action="store_true", help="go on with the training in --out (--games and --steps count it all)"
    )
    actions.choices["evaluate"].add_argument("--model", type=Path, required=True, help="model.zip of a training")
    table = actions.add_parser("table", help="a Markdown table of trainings")
    table.add_argument("folders", type=Path, nargs="+", help="train --out folders")


def rl_command(args: argparse.Namespace) -> int:
    if args.rl_command == "table":
        missing = [str(f) for f in args.folders if not (f / "summary.json").is_file()]
        if missing:
            print(f"swarm-infiltration rl: error: {missing[0]!r} holds no summary.json of a training", file=sys.stderr)
            return 2
        print(results_table(args.folders))
        return 0
    try:
        load_scenario(args.scenario)
    except ScenarioError as exc:
        print(f"swarm-infiltration rl: error: --scenario: {exc}", file=sys.stderr)
        return 2
    if args.rl_command == "evaluate" and not args.model.is_file():
        print(f"swarm-infiltration rl: error: --model {str(args.model)!r}: no such file", file=sys.stderr)
        return 2
    previous = None
    if args.rl_command == "train" and args.resume:
        try:
            previous = resumable(args)
        except ValueError as exc:
            print(f"swarm-infiltration rl: error: {exc}", file=sys.stderr)
            return 2
    result = train(args, previous) if args.rl_command == "train" else evaluate(args)
    print(json.dumps(result))
    return 0
