"""The TorchRL env over the batched core (env/torchrl_env.py)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

pytest.importorskip("torchrl", reason="torchrl is not installed (pip install -e '.[integrations]')")

from torchrl.envs.utils import check_env_specs  # noqa: E402

from swarmtrack.env import make_config, vector_env  # noqa: E402
from swarmtrack.env.torchrl_env import AGENT_INFO_KEYS, torchrl_env  # noqa: E402


def test_check_env_specs_passes_on_three_sizes():
    for scenario in ("3v3", "5v5", "10v10"):
        check_env_specs(torchrl_env(scenario, num_envs=3, episode_limit=6), seed=4)


def test_a_rollout_is_the_core_step_for_step():
    cfg = make_config("3v3", episode_limit=8)
    env, core = torchrl_env(cfg, num_envs=2, seed=11), vector_env(cfg, num_envs=2, seed=11)
    td = env.reset()
    obs, _ = core.reset()
    torch.testing.assert_close(td["agents", "observation"], torch.from_numpy(obs))
    rng = np.random.default_rng(0)
    for t in range(8):
        actions = rng.integers(0, cfg.n_actions, (2, cfg.n_uavs))
        td["agents", "action"] = torch.from_numpy(actions)
        out = env.step(td)["next"]
        obs, reward, _, truncated, info = core.step(actions)
        torch.testing.assert_close(out["agents", "observation"], torch.from_numpy(obs))
        torch.testing.assert_close(out["state"], torch.from_numpy(core.state()))
        for b in range(2):  # the team reward, shared by every UAV
            assert torch.allclose(out["agents", "reward"][b], torch.tensor(reward[b], dtype=torch.float32))
        for key in AGENT_INFO_KEYS:
            assert np.array_equal(out["agents", "info", key].numpy(), info[key].astype(out["agents", "info", key]
                                                                                         .numpy().dtype))
        assert out["done"].squeeze(-1).tolist() == truncated.tolist() == [t == 7] * 2
        td = out


def test_seeds_fix_the_episodes_and_the_batch_differs():
    def straight(td):  # every UAV flies straight: the observations then depend on the seed only
        td["agents", "action"] = torch.full((3, 3), 2)
        return td

    def first_obs(seed):
        env = torchrl_env("3v3", num_envs=3)
        env.set_seed(seed)
        return env.rollout(4, policy=straight, break_when_any_done=False)["agents", "observation"]

    a, b = first_obs(5), first_obs(5)
    torch.testing.assert_close(a, b)
    assert not torch.equal(a, first_obs(6))
    assert not torch.equal(a[0, 0], a[1, 0])  # each episode of the batch has its own start


def test_reset_and_step_give_the_same_keys_and_a_partial_reset_is_refused():
    env = torchrl_env("3v3", num_envs=2, episode_limit=3)
    reset = env.reset()
    keys = set(reset.keys(True, True))
    step = env.step(env.rand_action(reset))["next"]
    assert keys == set(step.keys(True, True)) - {("agents", "reward")}
    from tensordict import TensorDict

    with pytest.raises(ValueError, match="start and end together"):
        env.reset(TensorDict({"_reset": torch.tensor([[True], [False]])}, batch_size=[2]))


def test_individual_credit_gives_each_uav_its_own_terms_which_sum_to_the_team_reward():
    cfg = make_config("3v3", episode_limit=6)
    team, own = torchrl_env(cfg, num_envs=3, seed=5), torchrl_env(cfg, num_envs=3, seed=5, credit="individual")
    td_team, td_own = team.reset(), own.reset()
    rng, nonzero = np.random.default_rng(1), 0
    for _ in range(6):
        actions = torch.from_numpy(rng.integers(0, cfg.n_actions, (3, cfg.n_uavs)))
        td_team["agents", "action"], td_own["agents", "action"] = actions, actions.clone()
        td_team, td_own = team.step(td_team)["next"], own.step(td_own)["next"]
        info = td_own["agents", "info"]
        mine = td_own["agents", "reward"].squeeze(-1)
        # kappa is 0 outside swarmtrack's own loop, so a UAV's share is its tracking, collision and boundary
        torch.testing.assert_close(mine, info["tracking"] + info["collision"] + info["boundary"])
        torch.testing.assert_close(mine.sum(-1), td_team["agents", "reward"][:, 0, 0])
        nonzero += int((mine != 0).sum())
    assert nonzero > 0  # the shares were not all zero, so the sums above compared something
    with pytest.raises(ValueError, match="credit must be 'team' or 'individual', got 'own'"):
        torchrl_env("3v3", credit="own")


def test_a_featuriser_replaces_the_observation_and_its_memory_starts_afresh_each_episode():
    from swarmtrack.env.observations import ObsLayout
    from swarmtrack.nn.features import Featuriser

    cfg = make_config("3v3", episode_limit=6)
    features = Featuriser("body", ObsLayout.of(cfg), memory=True, env=cfg)
    env, raw = torchrl_env(cfg, num_envs=2, seed=5, featuriser=features), torchrl_env(cfg, num_envs=2, seed=5)
    check_env_specs(env, seed=5)
    assert env.observation_spec["agents", "observation"].shape == (2, 3, features.out_dim)
    for _ in range(2):  # two episodes: the second must not remember the first's targets
        env.set_seed(9), raw.set_seed(9)
        torch.manual_seed(0)
        got = env.rollout(6, break_when_any_done=False)
        torch.manual_seed(0)  # the same random actions
        want = raw.rollout(6, break_when_any_done=False)
        obs = torch.cat([want["agents", "observation"][:, :1], want["next", "agents", "observation"]], 1)
        expected = features(obs)  # the whole episode at once, [B, T+1, n, F]
        torch.testing.assert_close(got["agents", "observation"], expected[:, :-1])
        torch.testing.assert_close(got["next", "agents", "observation"], expected[:, 1:])
    seen = expected[..., -features.memory.layout.n_targets * 7 :: 7]  # each slot's "known" flag
    assert seen.any() and not seen.all()  # the check is not vacuous: some targets seen, some not
