"""FMASAC's losses against brute force (docs/algorithms.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from helpers import params, same
from helpers import random_batch as _random_batch

from swarmtrack.algos import FMASAC, FMASACConfig
from swarmtrack.algos.base import EnvSpec
from swarmtrack.algos.fmasac import td_lambda_targets
from swarmtrack.nn import LinearMonotonicMixer, RecurrentAgentNet, agent_inputs, unroll_per_step

SPEC = EnvSpec(n_agents=3, n_actions=5, obs_dim=7, state_dim=9, episode_limit=6)





# ---------------------------------------------------------------- TD(lambda)
def brute_force_lambda_return(r: np.ndarray, v_next: np.ndarray, gamma: float, lam: float) -> np.ndarray:
    """The lambda-return as the (1 - lambda)-weighted mix of n-step returns, the last one bootstrapped
    from V(s_T) (a time-limit end is not terminal): G_t = (1-lam) sum_{k<K} lam^(k-1) G^(k) + lam^(K-1) G^(K)."""
    T = len(r)
    out = np.zeros(T)
    for t in range(T):
        K = T - t  # steps left
        nstep = [sum(gamma**j * r[t + j] for j in range(k)) + gamma**k * v_next[t + k - 1] for k in range(1, K + 1)]
        out[t] = (1 - lam) * sum(lam ** (k - 1) * nstep[k - 1] for k in range(1, K)) + lam ** (K - 1) * nstep[K - 1]
    return out


@pytest.mark.parametrize(("gamma", "lam"), [(0.99, 0.6), (0.9, 0.0), (0.95, 1.0), (1.0, 0.3)])
def test_td_lambda_matches_brute_force(gamma, lam):
    rng = np.random.default_rng(1)
    r, v = rng.normal(size=(3, 9)), rng.normal(size=(3, 9))  # V(s_1) ... V(s_T)
    G = td_lambda_targets(torch.tensor(r), torch.tensor(v), gamma, lam).numpy()
    for b in range(3):
        np.testing.assert_allclose(G[b], brute_force_lambda_return(r[b], v[b], gamma, lam), rtol=1e-10)


def test_td_lambda_by_hand_with_truncation():
    # T = 2, gamma = 0.5, lambda = 0.5: G_1 = r_1 + 0.5 V_2 = 1 + 0.5*4 = 3 (the truncated end bootstraps);
    # G_0 = r_0 + 0.5 (0.5 V_1 + 0.5 G_1) = 2 + 0.5 (0.5*2 + 0.5*3) = 3.25
    G = td_lambda_targets(torch.tensor([[2.0, 1.0]]), torch.tensor([[2.0, 4.0]]), 0.5, 0.5)
    np.testing.assert_allclose(G.numpy(), [[3.25, 3.0]])


# ---------------------------------------------------------------- the mixer
def test_mixer_is_linear_and_monotonic_in_every_q():
    torch.manual_seed(0)
    mixer = LinearMonotonicMixer(state_dim=9, n_agents=3)
    state = torch.randn(50, 9)
    q = torch.randn(50, 3, requires_grad=True)
    q_tot = mixer(q, state)
    (grad,) = torch.autograd.grad(q_tot.sum(), q)
    w, b = mixer.weights(state)
    assert (grad >= 0).all() and (w >= 0).all()
    torch.testing.assert_close(grad, w)  # dQ_tot/dQ_i = w_i(s): linear, no activation
    torch.testing.assert_close(q_tot, (w * q).sum(-1) + b)
    for i in range(3):  # raising any one Q_i never lowers Q_tot
        bumped = q.detach().clone()
        bumped[:, i] += 1.0
        assert (mixer(bumped, state) >= q_tot.detach() - 1e-6).all()


def test_exact_expectation_equals_monte_carlo():
    # E_{a ~ prod_i pi_i}[Q_tot(s, a)] = sum_i w_i <pi_i, Q_i> + b: the identity the losses rely on.
    torch.manual_seed(1)
    mixer = LinearMonotonicMixer(state_dim=9, n_agents=3)
    state = torch.randn(9)
    q = torch.randn(3, 5)  # Q_i(tau_i, a) for each agent and action
    pi = torch.softmax(torch.randn(3, 5), -1)
    w, b = mixer.weights(state)
    exact = (w * (pi * q).sum(-1)).sum() + b
    g = torch.Generator().manual_seed(2)
    samples = torch.stack([torch.multinomial(pi[i], 200_000, replacement=True, generator=g) for i in range(3)], -1)
    q_taken = torch.stack([q[i, samples[:, i]] for i in range(3)], -1)  # [S, 3]
    with torch.no_grad():
        values = mixer(q_taken, state.expand(len(samples), 9))
        exact = exact.detach()
    mc = values.mean()
    assert abs(float(mc - exact)) < 4 * float(values.std()) / math.sqrt(len(samples))  # within 4 standard errors
    assert abs(float(mc - exact)) < 0.02


# ---------------------------------------------------------------- the networks
def test_fused_gru_equals_a_per_step_gru_cell_and_acting_step_by_step():
    torch.manual_seed(3)
    net = RecurrentAgentNet(input_dim=11, n_out=5, hidden_dim=16)
    x = torch.randn(2, 7, 3, 11)  # [B, T, n, in]
    fused, _ = net(x)
    torch.testing.assert_close(unroll_per_step(net, x), fused, rtol=1e-5, atol=1e-6)
    h = net.initial_state(2 * 3)
    steps = []
    for t in range(7):  # the same cell acting one step at a time, as RecurrentPolicy does
        out, h = net(x[:, t : t + 1], h)
        steps.append(out)
    torch.testing.assert_close(torch.cat(steps, 1), fused, rtol=1e-5, atol=1e-6)


def test_agent_inputs_layout():
    obs = torch.zeros(1, 2, 4)  # [B, n, D]
    x = agent_inputs(obs, torch.tensor([[-1, 3]]), n_actions=5)
    assert x.shape == (1, 2, 4 + 5 + 2)
    np.testing.assert_array_equal(x[0, 0, 4:].numpy(), [0, 0, 0, 0, 0, 1, 0])  # no action yet, agent 0
    np.testing.assert_array_equal(x[0, 1, 4:].numpy(), [0, 0, 0, 1, 0, 0, 1])  # action 3, agent 1


# ---------------------------------------------------------------- the losses
def test_soft_targets_by_hand_use_target_networks_and_exact_sums():
    learner = FMASAC(SPEC, FMASACConfig(credit="team"), seed=0)  # the paper's team target
    batch = random_batch()
    x = learner.inputs(batch)
    G = learner.soft_targets(x, batch)
    with torch.no_grad():
        q, _ = learner.target_critic(x)
        logits, _ = learner.target_actor(x)
        pi = torch.softmax(logits, -1)
        w, b = learner.target_mixer.weights(batch["state"])
        alpha = learner.alpha
        v = torch.zeros(4, SPEC.episode_limit + 1)
        for bi in range(4):  # loops over episodes, steps, agents and actions
            for t in range(SPEC.episode_limit + 1):
                total = float(b[bi, t])
                for i in range(SPEC.n_agents):
                    for a in range(SPEC.n_actions):
                        p = float(pi[bi, t, i, a])
                        total += float(w[bi, t, i]) * p * float(q[bi, t, i, a]) - alpha * p * math.log(p)
                v[bi, t] = total
    expected = td_lambda_targets(batch["reward"], v[:, 1:], 0.99, 0.6)
    torch.testing.assert_close(G, expected, rtol=1e-4, atol=1e-4)
    # the online networks are not used: changing them leaves the targets alone
    with torch.no_grad():
        for p in learner.critic.parameters():
            p.add_(1.0)
    torch.testing.assert_close(learner.soft_targets(x, batch), G)


def test_actor_step_leaves_critic_and_mixer_unchanged():
    learner = FMASAC(SPEC, FMASACConfig(), seed=0)
    batch = random_batch()
    x = learner.inputs(batch)
    _, _, _, q, w = learner.critic_step(x, batch, learner.soft_targets(x, batch))
    learner.critic_opt.zero_grad(set_to_none=True)
    critic, mixer, actor = params(learner.critic), params(learner.mixer), params(learner.actor)
    learner.actor_step(x, q, w)
    assert same(critic, params(learner.critic)) and same(mixer, params(learner.mixer))
    assert not same(actor, params(learner.actor))
    assert all(p.grad is None for p in [*learner.critic.parameters(), *learner.mixer.parameters()])


def test_critic_step_leaves_actor_unchanged():
    learner = FMASAC(SPEC, FMASACConfig(), seed=0)
    batch = random_batch()
    x = learner.inputs(batch)
    actor, critic = params(learner.actor), params(learner.critic)
    learner.critic_step(x, batch, learner.soft_targets(x, batch))
    assert same(actor, params(learner.actor)) and not same(critic, params(learner.critic))


def test_actor_loss_by_hand():
    # One agent, one step, a linear check: with Q and w fixed the loss is sum_a pi(a)(alpha log pi(a) - w Q(a)).
    spec = EnvSpec(n_agents=1, n_actions=3, obs_dim=2, state_dim=2, episode_limit=1)
    learner = FMASAC(spec, FMASACConfig(actor_lr=1e-9), seed=0)
    batch = random_batch(B=1, spec=spec)
    x = learner.inputs(batch)
    q = torch.tensor([[[[1.0, 2.0, 3.0]]]])
    w = torch.tensor([[[0.7]]])
    with torch.no_grad():
        logits, _ = learner.actor(x[:, :1])
        pi = torch.softmax(logits, -1)[0, 0, 0]
    expected = sum(float(pi[a]) * (learner.alpha * math.log(float(pi[a])) - 0.7 * (a + 1)) for a in range(3))
    loss, _, entropy = learner.actor_step(x, q, w)
    assert float(loss) == pytest.approx(expected, rel=1e-5)
    assert float(entropy) == pytest.approx(-sum(float(p) * math.log(float(p)) for p in pi), rel=1e-5)


@pytest.mark.parametrize(("target", "direction"), [(0.0, -1), (2.0, +1)])
def test_alpha_moves_towards_the_entropy_target(target, direction):
    # entropy of a 5-action policy lies in [0, log 5 = 1.609]: above a target of 0, below a target of 2
    learner = FMASAC(SPEC, FMASACConfig(target_entropy=target, target_entropy_fraction=None, alpha_lr=1e-2), seed=0)
    before = learner.alpha
    for _ in range(5):
        learner.update(random_batch())
    assert (learner.alpha - before) * direction > 0


def test_the_default_entropy_target_is_one_a_categorical_policy_can_reach():
    # the paper's -1 is below every categorical entropy (>= 0), so alpha could only ever fall
    assert FMASAC(SPEC, FMASACConfig(), seed=0).target_entropy == pytest.approx(0.3 * math.log(5))
    assert FMASAC(SPEC, FMASACConfig(target_entropy_fraction=None), seed=0).target_entropy == -1.0
    # a policy sharper than the target (entropy ~0.2 < 0.48 nats) makes alpha rise
    learner = FMASAC(SPEC, FMASACConfig(alpha_lr=1e-2), seed=0)
    before = learner.alpha
    learner.alpha_step(torch.tensor(0.2))
    assert learner.alpha > before


def test_fixed_alpha_never_moves_and_fraction_sets_the_target():
    learner = FMASAC(SPEC, FMASACConfig(learn_alpha=False, alpha_lr=1e-1), seed=0)
    learner.update(random_batch())
    assert learner.alpha == pytest.approx(0.2)
    assert FMASAC(SPEC, FMASACConfig(target_entropy_fraction=0.5), seed=0).target_entropy == pytest.approx(
        0.5 * math.log(5))


def test_same_seed_same_first_losses_and_different_seed_differs():
    losses = [FMASAC(SPEC, FMASACConfig(), seed=s).update(random_batch()) for s in (7, 7, 8)]
    assert losses[0] == losses[1]
    assert losses[0]["losses/critic"] != losses[2]["losses/critic"]


def test_target_copies_do_not_drift_when_the_rollout_size_does_not_divide_the_interval():
    learner = FMASAC(SPEC, FMASACConfig(target_update_interval=200), seed=0)
    copies = []
    for episodes in range(16, 1001, 16):  # 16 episodes per rollout
        before = learner.last_target_update
        learner.on_episodes(episodes)
        if learner.last_target_update != before:
            copies.append(episodes)
    assert copies == [208, 400, 608, 800]


def test_per_step_gru_gives_the_same_update():
    a = FMASAC(SPEC, FMASACConfig(), seed=3).update(random_batch())
    b = FMASAC(SPEC, FMASACConfig(per_step_gru=True), seed=3).update(random_batch())
    for key in ("losses/critic", "losses/actor", "entropy"):
        assert a[key] == pytest.approx(b[key], rel=1e-4)


def test_hard_target_copy_every_interval_episodes():
    learner = FMASAC(SPEC, FMASACConfig(target_update_interval=200, critic_lr=1e-2), seed=0)
    learner.update(random_batch())
    learner.on_episodes(199)
    assert not same(params(learner.critic), params(learner.target_critic))
    learner.on_episodes(200)
    assert same(params(learner.critic), params(learner.target_critic))
    assert same(params(learner.actor), params(learner.target_actor))
    assert same(params(learner.mixer), params(learner.target_mixer))


@pytest.mark.parametrize("per_step", [False, True])
def test_separate_actors_act_and_update(per_step):
    learner = FMASAC(SPEC, FMASACConfig(separate_actors=True, per_step_gru=per_step), seed=0)
    assert len(learner.actor.nets) == 3
    out = learner.update(random_batch())
    assert math.isfinite(out["losses/actor"])
    policy = learner.policy(deterministic=True)
    policy.reset(2)
    actions = policy.act(np.zeros((2, 3, SPEC.obs_dim), dtype=np.float32))
    assert actions.shape == (2, 3)


def test_bad_config_values():
    for bad in ({"gamma": 1.5}, {"actor_lr": 0.0}, {"target_update_interval": 0}, {"initial_alpha": -1.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            FMASACConfig(**bad)


def random_batch(B: int = 4, seed: int = 0, spec: EnvSpec | None = None) -> dict[str, torch.Tensor]:
    return _random_batch(spec or SPEC, B, seed)
