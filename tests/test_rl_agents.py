"""The RL baselines (issue 19) through ``swarm-infiltration rl``: a tiny training run of each agent completes
and writes its model, game log, checkpoints and TensorBoard log, and ``evaluate`` plays the saved model.
These are runs that finish, not results. They need the ``rl`` extra and skip without it."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3", reason="the rl extra is not installed (pip install '.[rl]')")
pytest.importorskip("tensorboard", reason="the rl extra is not installed (pip install '.[rl]')")

from swarm_infiltration.rl.env import OUTCOMES

pytestmark = pytest.mark.slow
CLI = str(Path(sys.executable).parent / "swarm-infiltration")
TINY = ["--scenario", "easy", "--defenders", "10", "--time-limit-s", "10"]


@pytest.mark.parametrize(("agent", "steps"), [("dqn1", 1500), ("duelling", 1500), ("ppo", 2048)])
def test_a_tiny_training_run_completes_and_its_model_plays(agent, steps, tmp_path):
    out = tmp_path / agent
    train = [CLI, "rl", "train", "--agent", agent, *TINY, "--games", "5", "--steps", str(steps), "--out", str(out)]
    proc = subprocess.run([*train, "--checkpoint-every", "500"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads(proc.stdout)
    games = summary["games"]  # PPO's 8 games at once can end in the same step: then more than asked
    assert (games == 5 or (agent == "ppo" and 5 <= games <= 12)) and sum(summary[k] for k in OUTCOMES) == games
    assert summary == json.loads((out / "summary.json").read_text())
    rows = list(csv.DictReader((out / "games.csv").open()))
    assert [int(r["game"]) for r in rows] == list(range(1, games + 1))
    assert all(r["outcome"] in ("reached", "captured", "timeout") and 0 < int(r["steps"]) <= 150 for r in rows)
    assert (out / "model.zip").is_file() and list((out / "checkpoints").glob(f"{agent}_*_steps.zip"))
    assert list((out / "tb").rglob("events.out.tfevents.*"))
    play = [CLI, "rl", "evaluate", "--agent", agent, *TINY, "--games", "2", "--model", str(out / "model.zip")]
    proc = subprocess.run(play, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout)
    assert result["games"] == 2 and result["reached"] + result["captured"] + result["timeout"] == 2
    table = subprocess.run([CLI, "rl", "table", str(out)], capture_output=True, text=True, timeout=60)
    assert table.returncode == 0 and f"| {agent} | easy | 10 | {games} | {summary['steps']} |" in table.stdout


def test_a_resumed_training_goes_on_with_its_model_replay_buffer_and_game_log(tmp_path):
    out = tmp_path / "dqn1"
    train = [CLI, "rl", "train", "--agent", "dqn1", *TINY, "--out", str(out)]
    first = subprocess.run([*train, "--games", "2"], capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr[-3000:]
    before = json.loads(first.stdout)
    assert before["games"] == 2 and before["runs"] == 1 and (out / "replay_buffer.pkl").is_file()
    again = subprocess.run([*train, "--games", "5", "--resume"], capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-3000:]
    after = json.loads(again.stdout)
    assert after["games"] == 5 and after["runs"] == 2 and after["steps"] > before["steps"]
    assert after["wall_s"] > before["wall_s"] and sum(after[k] for k in OUTCOMES) == 5
    rows = list(csv.DictReader((out / "games.csv").open()))
    assert [int(r["game"]) for r in rows] == [1, 2, 3, 4, 5]
    assert int(rows[2]["total_steps"]) > before["steps"]  # the step count went on, not from 0
    from stable_baselines3 import DQN

    model = DQN.load(out / "model.zip", device="cpu")
    model.load_replay_buffer(out / "replay_buffer.pkl")
    # one buffer over both runs (SB3 does not store the step at which a callback ends a run)
    assert model.replay_buffer.size() == after["steps"] - after["runs"]
    other = subprocess.run(
        [CLI, "rl", "train", "--agent", "dqn1", "--scenario", "hard", "--out", str(out), "--resume"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert other.returncode == 2 and "--scenario 'hard': the training in --out has 'easy'" in other.stderr
    empty = subprocess.run([*train[:-1], str(tmp_path / "none"), "--resume"], capture_output=True, text=True)
    assert empty.returncode == 2 and "holds no training to resume" in empty.stderr


def test_the_duelling_q_network_is_value_plus_centred_advantage():
    import torch as th
    from stable_baselines3 import DQN

    from swarm_infiltration.rl.agents import duelling_policy
    from swarm_infiltration.rl.env import SwarmInfiltrationEnv

    model = DQN(duelling_policy(), SwarmInfiltrationEnv(defenders=5), buffer_size=100, learning_starts=10)
    q_net = model.policy.q_net
    obs = th.as_tensor(SwarmInfiltrationEnv(defenders=5).reset(seed=0)[0][None])
    with th.no_grad():
        features = q_net.extract_features(obs, q_net.features_extractor)
        value, advantage = q_net.value(features), q_net.advantage(features)
        q = q_net(obs)
    assert q.shape == (1, 10)
    th.testing.assert_close(q, value + advantage - advantage.mean(dim=1, keepdim=True))


def test_rl_usage_errors_exit_2(tmp_path):
    proc = subprocess.run(
        [CLI, "rl", "train", "--agent", "dqn9", "--out", str(tmp_path)], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "invalid choice: 'dqn9'" in proc.stderr
    proc = subprocess.run(
        [CLI, "rl", "evaluate", "--agent", "dqn1", "--model", str(tmp_path / "none.zip")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "no such file" in proc.stderr
    proc = subprocess.run([CLI, "rl", "table", str(tmp_path)], capture_output=True, text=True)
    assert proc.returncode == 2 and "holds no summary.json" in proc.stderr
