"""The paper's RL setting (section 4.2.3, issue 19) as Gymnasium environments: the environment checker,
determinism for a seed, the reward at each terminal event, next-step autoreset of the vector env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from swarm_infiltration.rl.env import (
    ENV_ID,
    FRAME,
    SwarmInfiltrationEnv,
    SwarmInfiltrationVectorEnv,
    actions,
)


@pytest.mark.parametrize("observation", ["pixels", "vector"])
def test_the_environment_passes_gymnasiums_checker(observation):
    env = gym.make(ENV_ID, observation=observation)
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs.shape == ((4, FRAME, FRAME) if observation == "pixels" else (36,))


def test_the_paper_actions_are_ten_accelerations_of_0_1_over_two_pi():
    a = actions()
    assert a.shape == (10, 2)
    np.testing.assert_allclose(np.hypot(a[:, 0], a[:, 1]), 0.1)
    np.testing.assert_allclose(np.diff(np.unwrap(np.arctan2(a[:, 1], a[:, 0]))), 2 * np.pi / 10)


@pytest.mark.parametrize("observation", ["pixels", "vector"])
def test_a_seed_gives_the_same_game(observation):
    runs = []
    for seed in (7, 7, 8):
        env = SwarmInfiltrationEnv(observation=observation, reward="dqn2")
        obs, _ = env.reset(seed=seed)
        trace = [obs]
        for action in np.random.default_rng(1).integers(0, 10, 200):
            obs, reward, *_ = env.step(int(action))
            trace += [obs, reward]
        runs.append(trace)
    assert all(np.array_equal(a, b) for a, b in zip(runs[0], runs[1], strict=True))
    assert not np.array_equal(runs[0][-2], runs[2][-2])  # another seed, other defender directions


def test_reaching_the_target_pays_200_and_ends_the_game():
    env = SwarmInfiltrationEnv(reward="dqn2")
    env.reset(seed=0)
    games = env.vec.games
    games.att_pos[0] = games.target + [games.scenario.target_radius + 0.5, 0.0]
    _, reward, terminated, truncated, info = env.step(5)  # the action pointing at -x, towards the target
    assert (reward, terminated, truncated, info["outcome"]) == (200.0, True, False, "reached")
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(0)


def test_a_capture_costs_200_and_ends_the_game():
    env = SwarmInfiltrationEnv()
    env.reset(seed=0)
    games = env.vec.games
    games.pos[0, 0] = games.att_pos[0]
    games.vel[0, 0] = 0.0
    _, reward, terminated, truncated, info = env.step(0)
    assert (reward, terminated, truncated, info["outcome"]) == (-200.0, True, False, "captured")


def test_the_timeout_costs_200_and_truncates_the_game():
    env = SwarmInfiltrationEnv(time_limit_s=10 / 60, action_repeat=4)  # 10 ticks: the third step times out
    env.reset(seed=0)
    steps = [env.step(0) for _ in range(3)]
    assert [s[1] for s in steps] == [0.0, 0.0, -200.0]
    assert steps[-1][3] and not steps[-1][2] and steps[-1][4] == {"outcome": "timeout", "tick": 10}


def test_dqn2_adds_one_over_the_distance_on_every_other_step():
    env = SwarmInfiltrationEnv(reward="dqn2", observation="vector")
    env.reset(seed=0)
    _, reward, *_ = env.step(0)
    games = env.vec.games
    assert reward == pytest.approx(1.0 / np.hypot(*(games.att_pos[0] - games.target)))
    assert 1 / 3600 < reward < 1 / 3400  # the attacker starts 3500 px away


def test_the_vector_env_resets_a_finished_game_on_the_next_step():
    vec = SwarmInfiltrationVectorEnv(3, time_limit_s=8 / 60, observation="vector")
    first, _ = vec.reset(seed=0)
    vec.step(np.zeros(3, dtype=int))
    _, reward, terminated, truncated, info = vec.step(np.zeros(3, dtype=int))  # tick 8: every game times out
    assert truncated.all() and not terminated.any() and list(info["outcome"]) == ["timeout"] * 3
    np.testing.assert_array_equal(reward, -200.0)
    obs, reward, terminated, truncated, info = vec.step(np.full(3, 4))  # the next step only restarts them
    np.testing.assert_array_equal(obs[:, :4], first[:, :4])  # the attacker at its start, at rest
    assert (reward == 0).all() and not (terminated | truncated).any() and (info["tick"] == 0).all()


def test_pixel_frames_stack_the_last_four_and_show_the_swarm():
    env = SwarmInfiltrationEnv()
    obs, _ = env.reset(seed=0)
    assert all(np.array_equal(obs[0], obs[k]) for k in range(4))
    assert (obs[0] == 255).sum() >= 1 and (obs[0] == 160).sum() == 9 and (obs[0] == 80).any()
    for _ in range(3):
        new, *_ = env.step(0)
    assert np.array_equal(new[0], obs[3]) and not np.array_equal(new[3], obs[3])
    assert env.render().shape == (FRAME, FRAME, 3)
