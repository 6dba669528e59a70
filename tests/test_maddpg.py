"""MADDPG for discrete actions: centralised critics, straight-through Gumbel-softmax actors, soft targets."""

from __future__ import annotations

import io

import torch
from helpers import params
from helpers import random_batch as _random_batch
from torch.nn import functional as F

from swarmtrack.algos import MADDPG, MADDPGConfig
from swarmtrack.algos.base import EnvSpec
from swarmtrack.algos.maddpg import soft_update

SPEC = EnvSpec(n_agents=3, n_actions=4, obs_dim=5, state_dim=7, episode_limit=5)




def test_targets_by_brute_force():
    learner = MADDPG(SPEC, MADDPGConfig(credit="team", critic_input="state"), seed=0)  # the paper's: team reward
    batch = random_batch()
    x = learner.inputs(batch)
    rng = torch.get_rng_state()
    y = learner.targets(x, batch)
    torch.set_rng_state(rng)  # the same Gumbel noise again
    with torch.no_grad():
        logits, _ = learner.target_actor(x)
        a = F.gumbel_softmax(logits, tau=1.0, hard=True)  # [B, T+1, n, A]
        for b in range(3):
            for t in range(5):
                joint = a[b, t + 1].reshape(-1)  # every agent's next action
                for i in range(3):
                    inp = torch.cat([batch["state"][b, t + 1], joint, torch.eye(3)[i]])
                    expected = batch["reward"][b, t] + 0.99 * learner.target_critic.net(inp)[0]
                    assert abs(float(y[b, t, i] - expected)) < 1e-5


def test_critic_sees_every_agents_action():
    learner = MADDPG(SPEC, MADDPGConfig(critic_input="state"), seed=0)
    state = torch.randn(1, 1, 7)
    base = F.one_hot(torch.tensor([[[0, 1, 2]]]), 4).float()
    q0 = learner.critic(state, base, base)
    for j in range(3):
        changed = base.clone()
        changed[0, 0, j] = torch.roll(changed[0, 0, j], 1)
        assert not torch.allclose(q0, learner.critic(state, changed, changed))


def test_actor_step_trains_through_the_straight_through_sample_and_leaves_the_critic():
    learner = MADDPG(SPEC, MADDPGConfig(), seed=0)
    batch = random_batch()
    x = learner.inputs(batch)
    critic, actor = params(learner.critic), params(learner.actor)
    learner.actor_step(x, batch)
    assert all(torch.equal(a, b) for a, b in zip(critic, params(learner.critic), strict=True))
    assert all(p.grad is None for p in learner.critic.parameters())
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in learner.actor.parameters())
    assert not all(torch.equal(a, b) for a, b in zip(actor, params(learner.actor), strict=True))


def test_actor_loss_with_the_others_current_or_stored_actions_by_brute_force():
    """others_actions="current": critic i sees agent i's straight-through sample and every other agent's
    sample of its current actor, so the stored actions do not enter; "stored": they do."""
    batch = random_batch()
    other_actions = {**batch, "actions": (batch["actions"] + 1) % SPEC.n_actions}
    for mode in ("current", "stored"):
        losses = []
        for b in (batch, other_actions):
            learner = MADDPG(SPEC, MADDPGConfig(others_actions=mode, critic_input="state"), seed=0)
            x = learner.inputs(batch)  # the same actor inputs (they hold the last actions): only the stored differ
            torch.manual_seed(3)
            with torch.no_grad():
                logits, _ = learner.actor(x[:, :5])
                a = F.gumbel_softmax(logits, tau=1.0, hard=True)  # [B, T, n, A]
                stored = F.one_hot(b["actions"], 4).float()
                q = torch.zeros(3, 5, 3)
                for bb in range(3):
                    for t in range(5):
                        for i in range(3):
                            joint = (a if mode == "current" else stored)[bb, t].clone()
                            joint[i] = a[bb, t, i]
                            inp = torch.cat([b["state"][bb, t], joint.reshape(-1), torch.eye(3)[i]])
                            q[bb, t, i] = learner.critic.net(inp)[0]
                expected = -q.mean() + 1e-3 * (logits**2).mean()
            torch.manual_seed(3)
            loss, _ = learner.actor_step(x, b)
            assert abs(float(loss - expected)) < 1e-5
            losses.append(float(loss))
        assert (losses[0] == losses[1]) == (mode == "current")


def test_actor_step_with_the_others_current_actions_moves_each_agent_through_its_own_slot_only():
    learner = MADDPG(SPEC, MADDPGConfig(others_actions="current", critic_input="state"), seed=0)
    batch = random_batch()
    logits, _ = learner.actor(learner.inputs(batch)[:, :5])
    own = F.gumbel_softmax(logits, tau=1.0, hard=True)
    q = learner.critic(batch["state"][:, :5], own, own.detach())  # [B, T, n]
    grad = torch.autograd.grad(q[..., 0].sum(), own)[0]  # critic 0's value
    assert grad[..., 0, :].abs().sum() > 0 and grad[..., 1:, :].abs().sum() == 0


def test_critic_step_leaves_the_actor():
    learner = MADDPG(SPEC, MADDPGConfig(), seed=0)
    batch = random_batch()
    actor = params(learner.actor)
    x = learner.inputs(batch)
    learner.critic_step(x, batch, learner.targets(x, batch))
    assert all(torch.equal(a, b) for a, b in zip(actor, params(learner.actor), strict=True))


def test_soft_update_by_hand():
    online, target = torch.nn.Linear(1, 1, bias=False), torch.nn.Linear(1, 1, bias=False)
    with torch.no_grad():
        online.weight.fill_(1.0)
        target.weight.fill_(0.0)
    soft_update(target, online, 0.01)
    assert abs(float(target.weight.detach()) - 0.01) < 1e-7  # (1 - 0.01) * 0 + 0.01 * 1 (float32)
    soft_update(target, online, 0.01)
    assert abs(float(target.weight.detach()) - 0.0199) < 1e-7


def test_same_seed_same_losses_and_checkpoint_round_trip():
    torch.manual_seed(0)
    a = MADDPG(SPEC, MADDPGConfig(), seed=5)
    la = a.update(random_batch())
    b = MADDPG(SPEC, MADDPGConfig(), seed=5)
    assert la == b.update(random_batch())
    c = MADDPG(SPEC, MADDPGConfig(), seed=9)
    buf = io.BytesIO()
    torch.save(a.state_dict(), buf)
    buf.seek(0)
    c.load_state_dict(torch.load(buf, weights_only=True))
    rng = torch.get_rng_state()
    ra = a.update(random_batch(seed=1))
    torch.set_rng_state(rng)
    assert ra == c.update(random_batch(seed=1))


def random_batch(B: int = 3, seed: int = 0, spec: EnvSpec | None = None) -> dict[str, torch.Tensor]:
    return _random_batch(spec or SPEC, B, seed)
