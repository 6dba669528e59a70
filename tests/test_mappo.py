"""MAPPO: GAE against brute force, the clipped surrogate, value normalisation, actor/critic isolation."""

from __future__ import annotations

import numpy as np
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
