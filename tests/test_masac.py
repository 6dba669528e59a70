"""MASAC's losses against brute force: centralised per-agent soft critics, no mixer (paper eq. 1-3)."""

from __future__ import annotations

import io
import math

import torch
from helpers import params
from helpers import random_batch as _random_batch

from swarmtrack.algos import MASAC, MASACConfig
from swarmtrack.algos.base import EnvSpec

SPEC = EnvSpec(n_agents=3, n_actions=4, obs_dim=5, state_dim=7, episode_limit=5)




def test_critic_is_centralised_over_others_observations_and_actions():
    learner = MASAC(SPEC, MASACConfig(), seed=0)
    batch = random_batch()
    onehot = torch.nn.functional.one_hot(batch["actions"], 4).float()
    q = learner.critic.values(learner.critic.history(batch["obs"][:, :5]), onehot)  # [B, T, n, A]
    # another agent's action changes Q_0; agent 0's own action (its output axis) does not enter its input
    other = onehot.clone()
    other[:, :, 1] = torch.roll(other[:, :, 1], 1, dims=-1)
    q_other = learner.critic.values(learner.critic.history(batch["obs"][:, :5]), other)
    assert not torch.allclose(q[:, :, 0], q_other[:, :, 0])
    torch.testing.assert_close(q[:, :, 1], q_other[:, :, 1])
    # another agent's observation changes Q_0 too (centralised), at that step and after
    obs = batch["obs"].clone()
    obs[:, 2, 2] += 1.0
    q_obs = learner.critic.values(learner.critic.history(obs[:, :5]), onehot)
    torch.testing.assert_close(q[:, :2], q_obs[:, :2])  # the past is untouched (causal)
    assert not torch.allclose(q[:, 2:, 0], q_obs[:, 2:, 0])


def test_targets_by_brute_force():
    learner = MASAC(SPEC, MASACConfig(credit="team"), seed=0)  # the paper's: the team reward
    batch = random_batch()
    x = learner.inputs(batch)
    state = learner.generator.get_state()
    y = learner.targets(x, batch)
    learner.generator.set_state(state)  # replay the same sampled next actions of the other agents
    with torch.no_grad():
        logits, _ = learner.target_actor(x)
        pi = torch.softmax(logits, -1)
        sampled = learner._sample(pi)
        hist = learner.target_critic.history(batch["obs"])
        q = learner.target_critic.values(hist, sampled)
    B, T, n, A = 3, 5, 3, 4
    for b in range(B):
        for t in range(T):
            for i in range(n):
                v = sum(float(pi[b, t + 1, i, a]) * (float(q[b, t + 1, i, a]) - learner.alpha *
                        math.log(float(pi[b, t + 1, i, a]))) for a in range(A))
                expected = float(batch["reward"][b, t]) + 0.99 * v
                assert abs(float(y[b, t, i]) - expected) < 1e-4


def test_actor_step_leaves_the_critic_unchanged_and_critic_step_the_actor():
    learner = MASAC(SPEC, MASACConfig(), seed=0)
    batch = random_batch()
    x = learner.inputs(batch)
    actor = params(learner.actor)
    learner.critic_step(x, batch, learner.targets(x, batch))
    assert all(torch.equal(a, b) for a, b in zip(actor, params(learner.actor), strict=True))
    critic = params(learner.critic)
    learner.actor_step(x, batch, 5)
    assert all(torch.equal(a, b) for a, b in zip(critic, params(learner.critic), strict=True))
    assert not all(torch.equal(a, b) for a, b in zip(actor, params(learner.actor), strict=True))


def test_actor_loss_by_hand_against_the_critic_as_its_step_left_it():
    learner = MASAC(SPEC, MASACConfig(), seed=0)
    batch = random_batch()
    x = learner.inputs(batch)
    learner.critic_step(x, batch, learner.targets(x, batch))
    state = learner.generator.get_state()
    with torch.no_grad():  # eq. 3 with every piece of the critic after its step
        log_pi = torch.log_softmax(learner.actor(x[:, :5])[0], -1)
        pi = log_pi.exp()
        q = learner.critic.values(learner.critic.history(batch["obs"][:, :5]), learner._sample(pi))
    B, T, n, A = 3, 5, 3, 4
    expected = sum(float(pi[b, t, i, a]) * (learner.alpha * float(log_pi[b, t, i, a]) - float(q[b, t, i, a]))
                   for b in range(B) for t in range(T) for i in range(n) for a in range(A)) / (B * T)
    learner.generator.set_state(state)  # the same sampled actions of the other agents
    loss, _, _ = learner.actor_step(x, batch, 5)
    assert abs(float(loss) - expected) < 1e-4


def test_same_seed_same_losses_and_checkpoint_round_trip():
    a, b = MASAC(SPEC, MASACConfig(), seed=5), MASAC(SPEC, MASACConfig(), seed=5)
    assert a.update(random_batch()) == b.update(random_batch())
    c = MASAC(SPEC, MASACConfig(), seed=9)
    buf = io.BytesIO()
    torch.save(a.state_dict(), buf)  # as a checkpoint does (a live state dict would share Adam's tensors)
    buf.seek(0)
    c.load_state_dict(torch.load(buf, weights_only=True))
    assert a.update(random_batch(seed=1)) == c.update(random_batch(seed=1))


def test_single_agent_has_no_other_actions():
    spec = EnvSpec(n_agents=1, n_actions=3, obs_dim=4, state_dim=4, episode_limit=3)
    learner = MASAC(spec, MASACConfig(credit="team"), seed=0)
    g = torch.Generator().manual_seed(0)
    batch = {"obs": torch.randn(2, 4, 1, 4, generator=g), "state": torch.randn(2, 4, 4, generator=g),
             "actions": torch.randint(0, 3, (2, 3, 1), generator=g), "reward": torch.randn(2, 3, generator=g)}
    assert math.isfinite(learner.update(batch)["losses/critic"])


def random_batch(B: int = 3, seed: int = 0, spec: EnvSpec | None = None) -> dict[str, torch.Tensor]:
    return _random_batch(spec or SPEC, B, seed)
