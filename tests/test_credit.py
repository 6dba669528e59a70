"""Individual credit (``credit="individual"``): each UAV learns from its own share of the team reward."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from helpers import random_batch
from torch.nn import functional as F

from swarmtrack.algos import FMASAC, FMASACConfig
from swarmtrack.algos.base import EnvSpec
from swarmtrack.algos.fmasac import td_lambda_targets
from swarmtrack.train.buffer import EpisodeBuffer

SPEC = EnvSpec(n_agents=3, n_actions=5, obs_dim=7, state_dim=9, episode_limit=6)


def individual_batch(seed: int = 0) -> dict[str, torch.Tensor]:
    batch = random_batch(SPEC, B=2, seed=seed)
    batch["agent_reward"] = torch.randn(2, SPEC.episode_limit, 3, generator=torch.Generator().manual_seed(seed + 1))
    batch["reward"] = batch["agent_reward"].sum(-1)
    return batch


def test_fmasac_individual_targets_are_each_uavs_own_soft_return():
    learner = FMASAC(SPEC, FMASACConfig(credit="individual", hidden_dim=8, mixer_hidden_dim=8), seed=0)
    batch = individual_batch()
    x = learner.inputs(batch)
    G = learner.soft_targets(x, batch)
    assert G.shape == (2, SPEC.episode_limit, 3)
    # brute force, one UAV at a time: V_i = sum_a pi_i(a) Q_i(a) + alpha H(pi_i), from the target networks
    with torch.no_grad():
        q, _ = learner.target_critic(x)
        logits, _ = learner.target_actor(x)
        pi, log_pi = F.softmax(logits, -1), F.log_softmax(logits, -1)
        alpha = learner.log_alpha.exp()
        for i in range(3):
            v = (pi[:, 1:, i] * (q[:, 1:, i] - alpha * log_pi[:, 1:, i])).sum(-1)
            expected = td_lambda_targets(batch["agent_reward"][..., i], v, 0.99, 0.6)
            torch.testing.assert_close(G[..., i], expected)
    # another UAV's reward does not move this one's target; its own does
    other = {**batch, "agent_reward": batch["agent_reward"].clone()}
    other["agent_reward"][..., 1] += 5.0
    G2 = learner.soft_targets(x, other)
    torch.testing.assert_close(G2[..., [0, 2]], G[..., [0, 2]])
    assert (G2[..., 1] - G[..., 1]).abs().min() > 1.0


def test_fmasac_individual_update_trains_the_critic_and_leaves_the_mixer():
    learner = FMASAC(SPEC, FMASACConfig(credit="individual", hidden_dim=8, mixer_hidden_dim=8), seed=0)
    mixer = [p.detach().clone() for p in learner.mixer.parameters()]
    critic = [p.detach().clone() for p in learner.critic.parameters()]
    out = learner.update(individual_batch())
    assert all(torch.equal(a, b) for a, b in zip(mixer, learner.mixer.parameters(), strict=True))
    assert not all(torch.equal(a, b) for a, b in zip(critic, learner.critic.parameters(), strict=True))
    assert np.isfinite(out["losses/critic"]) and np.isfinite(out["losses/actor"])
    with pytest.raises(ValueError, match="credit"):
        FMASACConfig(credit="everyone")


def test_relabelled_agent_rewards_carry_a_third_of_todays_ser_each():
    buf = EpisodeBuffer(capacity=4, episode_limit=2, n_agents=3, obs_dim=1, state_dim=1)
    ser = np.array([[0.6, 0.3]], dtype=np.float32)
    own = np.array([[[1.0, 0.0, -1.0], [2.0, 1.0, 0.0]]], dtype=np.float32)
    kappa_then = 0.9
    buf.add({"obs": np.zeros((1, 3, 3, 1)), "state": np.zeros((1, 3, 1)), "actions": np.zeros((1, 2, 3)),
             "reward": own.sum(-1) + kappa_then * ser, "ser": ser, "kappa": np.array([kappa_then]),
             "agent_reward": own + kappa_then * ser[..., None] / 3})
    batch = buf.sample(1, np.random.default_rng(0), kappa=0.3)
    # by hand: own terms + 0.3 * ser / 3 each, and they still sum to the relabelled team reward
    np.testing.assert_allclose(batch["agent_reward"].numpy(), own + 0.1 * ser[..., None], atol=1e-6)
    np.testing.assert_allclose(batch["agent_reward"].sum(-1).numpy(), batch["reward"].numpy(), atol=1e-6)


@pytest.mark.parametrize("algo", ["masac", "maddpg"])
def test_per_agent_critics_swap_the_team_reward_for_each_agents_own(algo):
    # same networks and the same sampled next actions: the two targets differ by exactly r_i - r
    from swarmtrack.algos import ALGOS

    entry = ALGOS[algo]
    batch = individual_batch(seed=3)
    targets = {}
    for credit in ("team", "individual"):
        learner = entry.learner(SPEC, entry.config(credit=credit, hidden_dim=8), seed=0)
        torch.manual_seed(5)
        targets[credit] = learner.targets(learner.inputs(batch), batch)
    torch.testing.assert_close(targets["individual"] - targets["team"],
                               batch["agent_reward"] - batch["reward"].unsqueeze(-1), rtol=1e-5, atol=1e-5)


def test_the_loop_stores_each_uavs_reward_beside_the_team_reward(tmp_path):
    from swarmtrack.train import Run, RunSpec

    tiny = {"n_uavs": 2, "n_targets": 2, "map_size": 800.0, "episode_limit": 10, "success_steps": 5, "num_envs": 2,
            "batch_size": 4, "buffer_size": 50, "eval_interval": 1000, "eval_episodes": 2, "hidden_dim": 8,
            "mixer_hidden_dim": 8, "ser_anneal_episodes": 1000}
    run = Run.create(tmp_path / "run", RunSpec.from_settings("fmasac", "3v3", 0, tiny, total_steps=60))
    run.train(progress=False)
    data, size = run.buffer.data, run.buffer.size
    assert size == 6
    np.testing.assert_allclose(data["agent_reward"][:size].sum(-1), data["reward"][:size], atol=1e-4)
    assert np.abs(data["agent_reward"][:size, :, 0] - data["agent_reward"][:size, :, 1]).max() > 0
    run.close()
