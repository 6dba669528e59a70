"""FMASAC: factored multi-agent soft actor-critic (Yue et al., Drones 2023, section 5, Algorithm 1).

Reads top to bottom as the paper: networks, then the three losses of one update, each beside its
equation. Because the mixer is linear in the per-agent Q_i and the policy is factored over agents,
every expectation over joint actions is an exact sum over each agent's N_a actions: no action is
sampled in any loss.

With ``credit="team"`` (the paper's) the mixer's Q_tot is fitted to the team return. With
``credit="individual"`` each Q_i is fitted to the UAV's own soft return (its own reward share and its
own policy's entropy) and pi_i is improved against Q_i alone: Q_tot = sum_i Q_i then holds by
construction, and the mixer is not used.

Shapes: B episodes of T steps, n agents, A = N_a actions. ``obs [B, T+1, n, D]`` and
``state [B, T+1, S]`` include the state after the last step (for the time-limit bootstrap).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch
from torch.nn import functional as F

from ..nn import LinearMonotonicMixer
from ..nn.sets import SetMonotonicMixer
from ..settings import Bound, at_least, between
from .base import EnvSpec, gradient_step
from .soft import SoftActorCritic, SoftConfig


@dataclass(frozen=True)
class FMASACConfig(SoftConfig):
    """FMASAC settings. Paper's (Table 4): gamma, critic_lr, td_lambda, target_update_interval, the
    buffer and minibatch sizes' units. Ours, each measured against the paper's value in
    results/learning_ablation.md (``fmasac-paper`` restores the paper's): body-frame inputs
    (``obs_frame``), individual credit (``credit``), the target memory (``target_memory``) and the
    entity-set encoder (``encoder``), all in LearnerConfig; the entropy target, the actor learning
    rate, and, in the registry's training overrides, one update per episode on minibatches of 32
    episodes (TrainConfig: 0.5 and 64)."""

    actor_lr: float = 1e-3
    """Actor learning rate (ours; the paper's 1e-4 leaves the actor far behind its critic)."""
    target_entropy_fraction: float | None = 0.3
    """H_target = 0.3 log N_a (ours; a target a categorical policy can reach, so that alpha tracks the
    policy's entropy instead of falling on a fixed clock; the paper's -1 is target_entropy)."""

    td_lambda: float = 0.6
    """lambda of the TD(lambda) critic target (Table 4)."""
    mixer_hidden_dim: int = 64
    """Hidden width of the mixer's hypernetworks."""

    BOUNDS: ClassVar[dict[str, Bound]] = {"td_lambda": between(0, 1), "mixer_hidden_dim": at_least(1)}


def td_lambda_targets(reward: torch.Tensor, next_value: torch.Tensor, gamma: float, lam: float) -> torch.Tensor:
    """G_t = r_t + gamma [(1 - lambda) V(s_{t+1}) + lambda G_{t+1}], with G_T = V(s_T) (eq. 22).

    reward [B, T, ...], next_value [B, T, ...] = V(s_1) ... V(s_T) (trailing axes: one target per agent).
    The episode ends by the time limit only, so the last step bootstraps from V(s_T): a truncation is
    not a terminal state.
    """
    G = torch.empty_like(reward)
    g = next_value[:, -1]
    for t in range(reward.shape[1] - 1, -1, -1):
        g = reward[:, t] + gamma * ((1 - lam) * next_value[:, t] + lam * g)
        G[:, t] = g
    return G


class FMASAC(SoftActorCritic):
    """The learner: actor(s), per-agent critic, linear monotonic mixer, their targets, temperature."""

    name = "fmasac"

    def __init__(self, spec: EnvSpec, cfg: FMASACConfig, seed: int = 0):
        torch.manual_seed(seed)
        self.init_actor_critic(spec, cfg, lambda sizes: {  # + target copies of each
            "critic": sizes.agent_net(cfg, spec.n_actions),
            "mixer": (LinearMonotonicMixer(spec.state_dim, spec.n_agents, cfg.mixer_hidden_dim)
                      if spec.state_layout(cfg) is None else SetMonotonicMixer(spec.state_layout(cfg),
                                                                               cfg.mixer_hidden_dim))})
        self.init_temperature(spec, cfg)

    @torch.no_grad()
    def soft_targets(self, x: torch.Tensor, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """TD(lambda) targets G [B, T] from the soft value of the next states (eq. 22-24).

        V(s) = sum_i w_i(s) <pi_i, Q_i> + b(s) + alpha sum_i H(pi_i), with the target critic, mixer and
        actors; the expectation over each agent's actions is an exact sum. With individual credit, one
        target per agent [B, T, n]: V_i = <pi_i, Q_i> + alpha H(pi_i) and the agent's own reward.
        """
        alpha = self.log_alpha.exp()
        q_next, _ = self.target_critic(x)  # [B, T+1, n, A]
        logits_next, _ = self.target_actor(x)
        pi_next = F.softmax(logits_next, -1)
        entropy_next = -(pi_next * F.log_softmax(logits_next, -1)).sum(-1)  # [B, T+1, n]
        v_agent = (pi_next * q_next).sum(-1) + alpha * entropy_next  # [B, T+1, n]
        if self.individual_credit:
            return td_lambda_targets(self.cfg.reward_scale * batch["agent_reward"], v_agent[:, 1:], self.cfg.gamma,
                                     self.cfg.td_lambda)
        w_next, b_next = self.target_mixer.weights(batch["state"])  # [B, T+1, n], [B, T+1]
        v = (w_next * (pi_next * q_next).sum(-1)).sum(-1) + b_next + alpha * entropy_next.sum(-1)
        return td_lambda_targets(self.cfg.reward_scale * batch["reward"], v[:, 1:], self.cfg.gamma, self.cfg.td_lambda)

    def critic_step(self, x: torch.Tensor, batch: dict[str, torch.Tensor], G: torch.Tensor):
        """Critic and mixer: mean (Q_tot(s_t, a_t) - G_t)^2 over the filled steps (eq. 22).

        Returns (loss, grad norm, Q_tot [B, T], and for the actor the per-agent Q [B, T, n, A] and mixing
        weights w [B, T, n], detached: both from the same online parameters, before this step)."""
        T = G.shape[1]
        q, _ = self.critic(x[:, :T])  # [B, T, n, A]
        q_taken = q.gather(-1, batch["actions"].unsqueeze(-1)).squeeze(-1)  # [B, T, n]
        if self.individual_credit:  # each Q_i against its own target; Q_tot = sum_i Q_i, w = 1
            w = torch.ones_like(q_taken)
            loss = F.mse_loss(q_taken, G)
            q_tot = q_taken.sum(-1)
        else:
            w, b = self.mixer.weights(batch["state"][:, :T])  # [B, T, n], [B, T]
            q_tot = (w * q_taken).sum(-1) + b  # the mixer's forward, keeping w for the actor
            loss = F.mse_loss(q_tot, G)
        grad = gradient_step(self.critic_opt, loss, [*self.critic.parameters(), *self.mixer.parameters()],
                             self.cfg.grad_clip)
        return loss.detach(), grad, q_tot.detach(), q.detach(), w.detach()

    def actor_step(self, x: torch.Tensor, q_fixed: torch.Tensor, w: torch.Tensor):
        """Actor: mean sum_i sum_a pi_i(a) (alpha log pi_i(a) - w_i(s) Q_i(tau_i, a)), with w and Q of the
        online critic and mixer held constant (eq. 25): factored soft policy improvement, exact over
        each agent's actions. Returns (loss, grad norm, mean policy entropy)."""
        T = q_fixed.shape[1]
        alpha = self.log_alpha.exp().detach()
        logits, _ = self.actor(x[:, :T])
        log_pi = F.log_softmax(logits, -1)  # [B, T, n, A]
        pi = log_pi.exp()
        loss = (pi * (alpha * log_pi - w.unsqueeze(-1) * q_fixed)).sum(-1).sum(-1).mean()
        grad = gradient_step(self.actor_opt, loss, self.actor.parameters(), self.cfg.grad_clip)
        return loss.detach(), grad, -(pi * log_pi).sum(-1).mean().detach()

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        """One gradient step of each loss on a batch of whole episodes."""
        x = self.inputs(batch)
        G = self.soft_targets(x, batch)
        critic_loss, critic_grad, q_tot, q, w = self.critic_step(x, batch, G)
        actor_loss, actor_grad, entropy = self.actor_step(x, q, w)
        alpha_loss = self.alpha_step(entropy)  # eq. 26, shared with MASAC (soft.py)
        self.updates += 1
        return {"losses/critic": float(critic_loss), "losses/actor": float(actor_loss),
                "losses/alpha": float(alpha_loss), "alpha": self.alpha, "entropy": float(entropy),
                "q_tot_mean": float(q_tot.mean()),
                "target_mean": float((G.sum(-1) if self.individual_credit else G).mean()),  # of Q_tot's target
                "grad_norm/critic": float(critic_grad), "grad_norm/actor": float(actor_grad)}
