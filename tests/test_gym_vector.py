"""The Gymnasium vector face of the batched core: spaces, the core's numbers, autoreset, seeding."""

from __future__ import annotations

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from swarmtrack.env import gym_vector_env, vector_env


def test_is_a_gymnasium_vector_env_with_consistent_spaces():
    env = gym_vector_env("5v5", num_envs=4, seed=1)
    assert isinstance(env, VectorEnv) and env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert env.single_observation_space.shape == (5, env.core.obs_dim)
    assert env.observation_space.shape == (4, 5, env.core.obs_dim) and env.action_space.shape == (4, 5)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    step_keys = None
    for _ in range(3):
        obs, reward, term, trunc, info_step = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs) and reward.shape == (4,)
        step_keys = set(info_step)
    assert set(info) == step_keys  # reset's infos have step's keys
    env.close()
    assert env.closed


def test_same_numbers_as_the_core_and_seeded_like_it():
    gym, core = gym_vector_env("3v3", num_envs=3, seed=5), vector_env("3v3", num_envs=3, seed=5)
    o1, _ = gym.reset()
    o2, _ = core.reset()
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.integers(0, 5, size=(3, 3))
        r1, r2 = gym.step(a), core.step(a)
        np.testing.assert_array_equal(r1[0], r2[0])
        np.testing.assert_array_equal(r1[1], r2[1])
    again = gym_vector_env("3v3", num_envs=3, seed=5)
    np.testing.assert_array_equal(again.reset()[0], o1)
    assert not np.array_equal(gym_vector_env("3v3", num_envs=3, seed=6).reset()[0], o1)


def test_next_step_autoreset_starts_the_next_episodes():
    env = gym_vector_env("3v3", num_envs=2, seed=0, episode_limit=5)
    first, _ = env.reset()
    actions = np.full((2, 3), 2)
    for t in range(5):
        obs, reward, term, trunc, _ = env.step(actions)
        assert trunc.all() == (t == 4) and not term.any()
    obs, reward, term, trunc, info = env.step(actions)  # the autoreset step
    assert (reward == 0).all() and not trunc.any() and info["t"] == 0
    assert not np.array_equal(obs, first)  # the second episode of each env, not the first again
    reference = vector_env("3v3", num_envs=2, seed=0, episode_limit=5)
    reference.reset()
    np.testing.assert_array_equal(obs, reference.reset()[0])
    obs, reward, *_ = env.step(actions)  # and it steps on normally
    assert env.core.t == 1


def test_gymnasium_vector_wrappers_run_on_it():
    from gymnasium.wrappers.vector import RecordEpisodeStatistics

    env = RecordEpisodeStatistics(gym_vector_env("3v3", num_envs=2, seed=0, episode_limit=4))
    env.reset(seed=1)
    for _ in range(4):
        *_, info = env.step(env.action_space.sample())
    assert info["episode"]["l"].tolist() == [4, 4] and "_episode" in info
