"""MAPPO: GAE against brute force, the clipped surrogate, value normalisation, actor/critic isolation."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from helpers import random_batch as _random_batch

from swarmtrack.algos import MAPPO, MAPPOConfig
from swarmtrack.algos.base import EnvSpec
from swarmtrack.algos.mappo import ValueNorm, gae

SPEC = EnvSpec(n_agents=2, n_actions=3, obs_dim=4, state_dim=6, episode_limit=6)



def test_gae_matches_brute_force():
    rng = np.random.default_rng(0)
    r, v = rng.normal(size=(2, 7)), rng.normal(size=(2, 8))
    gamma, lam = 0.99, 0.95
    adv = gae(torch.tensor(r), torch.tensor(v), gamma, lam).numpy()
    for b in range(2):
        for t in range(7):
            deltas = [r[b, k] + gamma * v[b, k + 1] - v[b, k] for k in range(t, 7)]
            expected = sum((gamma * lam) ** j * d for j, d in enumerate(deltas))
            assert abs(adv[b, t] - expected) < 1e-10
    # lambda = 1 is the bootstrapped discounted return minus V(s_t); lambda = 0 the one-step TD error
    a1 = gae(torch.tensor(r), torch.tensor(v), gamma, 1.0).numpy()
    ret = sum(gamma**j * r[0, j] for j in range(7)) + gamma**7 * v[0, 7]
    assert abs(a1[0, 0] - (ret - v[0, 0])) < 1e-10
    a0 = gae(torch.tensor(r), torch.tensor(v), gamma, 0.0).numpy()
    np.testing.assert_allclose(a0, r + gamma * v[:, 1:] - v[:, :-1])


def test_value_norm_tracks_mean_and_std():
    norm = ValueNorm(beta=0.9)
    for _ in range(200):
        norm.update(torch.tensor([4.0, 6.0]))  # mean 5, std 1
    mean, std = norm.stats()
    assert abs(float(mean) - 5.0) < 1e-3 and abs(float(std) - 1.0) < 1e-2
    x = torch.tensor([3.0, 7.0])
    torch.testing.assert_close(norm.denormalize(norm.normalize(x)), x)


def test_actor_step_leaves_the_value_net_and_a_full_update_moves_the_actor():
    learner = MAPPO(SPEC, MAPPOConfig(ppo_epochs=1), seed=0)
    batch = random_batch()
    value = [p.detach().clone() for p in learner.value.parameters()]
    actor = [p.detach().clone() for p in learner.actor.parameters()]
    x = learner.inputs(batch)
    # an actor-only step: the value net does not move (separate optimisers, separate losses)
    logits, _ = learner.actor(x[:, :6])
    loss = -torch.log_softmax(logits, -1).mean()
    learner.actor_opt.zero_grad()
    loss.backward()
    learner.actor_opt.step()
    assert all(torch.equal(a, b) for a, b in zip(value, learner.value.parameters(), strict=True))
    out = MAPPO(SPEC, MAPPOConfig(), seed=0).update(batch)
    assert 0.0 <= out["clip_fraction"] <= 1.0 and np.isfinite(out["losses/critic"])
    assert not all(torch.equal(a, b) for a, b in zip(actor, learner.actor.parameters(), strict=True))


def test_clipped_surrogate_stops_pushing_past_the_clip():
    # With a positive advantage the objective is flat (zero gradient) once the ratio exceeds 1 + eps.
    ratio = torch.tensor([0.5, 1.0, 1.3], requires_grad=True)
    adv = torch.tensor(1.0)
    surrogate = torch.min(ratio * adv, ratio.clamp(0.8, 1.2) * adv).sum()
    surrogate.backward()
    np.testing.assert_allclose(ratio.grad.numpy(), [1.0, 1.0, 0.0])


def test_same_seed_same_update():
    a = MAPPO(SPEC, MAPPOConfig(), seed=3).update(random_batch())
    b = MAPPO(SPEC, MAPPOConfig(), seed=3).update(random_batch())
    assert a == b


def random_batch(B: int = 4, seed: int = 0, spec: EnvSpec | None = None) -> dict[str, torch.Tensor]:
    return _random_batch(spec or SPEC, B, seed)


def test_individual_credit_gives_each_uav_the_advantage_of_its_own_reward():
    # agent 0 earns everything, agent 1 nothing: with team credit both get the same advantage, with
    # individual credit agent 1's return is 0 and its advantage comes from its own value alone
    batch = random_batch(B=3, seed=4)
    own = torch.zeros(3, SPEC.episode_limit, 2)
    own[..., 0] = batch["reward"]
    batch["agent_reward"] = own
    learner = MAPPO(SPEC, MAPPOConfig(credit="individual", ppo_epochs=1), seed=0)
    values = learner.values(batch["state"])
    assert values.shape == (3, SPEC.episode_limit + 1, 2)
    # the per-UAV GAE is the single-stream GAE of each UAV's column
    v = learner.value_norm.denormalize(values).detach()
    adv = gae(own, v, 0.99, 0.95)
    for i in range(2):
        torch.testing.assert_close(adv[..., i], gae(own[..., i], v[..., i], 0.99, 0.95))
    # agent 1 earned nothing: its advantages are pure bootstrapping on its own values
    torch.testing.assert_close(adv[..., 1], gae(torch.zeros(3, SPEC.episode_limit), v[..., 1], 0.99, 0.95))
    assert learner.update(batch)["losses/critic"] >= 0
    team = MAPPO(SPEC, MAPPOConfig(credit="team"), seed=0)
    assert team.values(batch["state"]).shape == (3, SPEC.episode_limit + 1)
    with pytest.raises(ValueError, match="credit"):
        MAPPOConfig(credit="mine")


def test_agent_rewards_of_a_rollout_sum_to_the_team_reward():
    from swarmtrack.env import make_config, vector_env
    from swarmtrack.train.loop import env_spec
    from swarmtrack.train.rollout import collect_episodes

    cfg = make_config("3v3")
    learner = MAPPO(env_spec(cfg), MAPPOConfig(hidden_dim=8), seed=0)
    episodes, _ = collect_episodes(vector_env(cfg, num_envs=4, seed=2), learner.policy(False), np.full(4, 0.6))
    assert episodes["agent_reward"].shape == (4, cfg.episode_limit, 3)
    np.testing.assert_allclose(episodes["agent_reward"].sum(-1), episodes["reward"], atol=1e-4)
    assert np.ptp(episodes["agent_reward"], axis=-1).max() > 0  # the UAVs' shares differ
