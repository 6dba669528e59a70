"""MAPPO (Yu et al., 2022): a shared GRU actor, a centralised value V(s), the clipped surrogate, GAE and
value normalisation, with several epochs over each batch of fresh episodes (on-policy).

- advantages (GAE): ``delta_t = r_t + gamma V(s_{t+1}) - V(s_t)``, ``A_t = sum_k (gamma lambda)^k delta_{t+k}``;
  a time-limit end bootstraps from V(s_T); values are de-normalised by the running return statistics;
- actor: ``-mean min(rho A, clip(rho, 1 - eps, 1 + eps) A) - c_H H(pi)``, rho = pi / pi_old, advantages
  normalised over the batch;
- value: Huber loss between V(s_t) and the normalised return A_t + V_old(s_t).
- ``credit="individual"``: one centralised value per UAV, V_i(s) (the state and the UAV's one-hot id
  in), GAE on the UAV's own reward share, and each UAV's own advantage in its surrogate.

The behaviour policy's log-probabilities are recomputed at the start of an update, which is exact:
the actor has not changed since it collected the episodes, and training unrolls from the same zero
state the rollout started from.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch
from torch import nn
from torch.nn import functional as F

from ..nn.sets import SetValue
from ..settings import Bound, above, at_least, between
from .base import EnvSpec, LearnerConfig, RecurrentLearner, gradient_step


@dataclass(frozen=True)
class MAPPOConfig(LearnerConfig):
    """MAPPO settings: the defaults of Yu et al.'s published implementation (on-policy repo config.py:
    learning rates 5e-4, 15 PPO epochs over 1 minibatch, clip 0.2, GAE lambda 0.95, entropy coefficient
    0.01, Huber value loss with delta 10, gradient clip 10, ValueNorm), with the paper's gamma 0.99.
    Ours, measured in results/learning_ablation.md (``mappo-paper`` restores the original): body-frame
    inputs, individual credit, the target memory and the entity-set encoder (LearnerConfig) and, in the
    registry, 64 fresh episodes per update."""

    gae_lambda: float = 0.95
    """GAE lambda."""
    actor_lr: float = 5e-4
    """Actor learning rate."""
    critic_lr: float = 5e-4
    """Value network learning rate."""
    ppo_epochs: int = 15
    """Gradient epochs over each batch of fresh episodes (one minibatch: the whole batch)."""
    clip: float = 0.2
    """Surrogate clipping epsilon."""
    entropy_coef: float = 0.01
    """Entropy bonus weight."""
    huber_delta: float = 10.0
    """Huber loss threshold of the value loss (on normalised returns)."""
    value_norm_beta: float = 0.99999
    """Decay of the running return statistics (ValueNorm)."""

    BOUNDS: ClassVar[dict[str, Bound]] = {
        "gae_lambda": between(0, 1), "ppo_epochs": at_least(1), "clip": above(0), "entropy_coef": at_least(0),
        "huber_delta": above(0), "value_norm_beta": between(0, 1, low_open=True, high_open=True)}


def gae(reward: torch.Tensor, value: torch.Tensor, gamma: float, lam: float) -> torch.Tensor:
    """reward [B, T, ...], value [B, T+1, ...] (V(s_0) .. V(s_T)) -> advantages [B, T, ...]; the end
    bootstraps."""
    adv = torch.empty_like(reward)
    running = torch.zeros_like(reward[:, 0])
    for t in range(reward.shape[1] - 1, -1, -1):
        delta = reward[:, t] + gamma * value[:, t + 1] - value[:, t]
        running = delta + gamma * lam * running
        adv[:, t] = running
    return adv


class ValueNorm(nn.Module):
    """Running mean and variance of the value targets (debiased exponential averages, as MAPPO's)."""

    def __init__(self, beta: float):
        super().__init__()
        self.beta = beta
        self.register_buffer("mean", torch.zeros(()))
        self.register_buffer("mean_sq", torch.zeros(()))
        self.register_buffer("debias", torch.zeros(()))

    def update(self, x: torch.Tensor) -> None:
        with torch.no_grad():
            self.mean.mul_(self.beta).add_(x.mean() * (1 - self.beta))
            self.mean_sq.mul_(self.beta).add_((x**2).mean() * (1 - self.beta))
            self.debias.mul_(self.beta).add_(1 - self.beta)

    def stats(self) -> tuple[torch.Tensor, torch.Tensor]:
        d = self.debias.clamp(min=1e-5)
        mean = self.mean / d
        var = (self.mean_sq / d - mean**2).clamp(min=1e-2)
        return mean, var.sqrt()

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        mean, std = self.stats()
        return (x - mean) / std

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        mean, std = self.stats()
        return x * std + mean


class MAPPO(RecurrentLearner):
    name = "mappo"
    off_policy = False

    def __init__(self, spec: EnvSpec, cfg: MAPPOConfig, seed: int = 0):
        torch.manual_seed(seed)
        self.init_actor(spec, cfg)
        layout = spec.state_layout(cfg)
        if layout is not None:  # set networks over the state: one value per UAV, seen from it
            self.value = SetValue(layout, cfg.hidden_dim, per_uav=self.individual_credit)
        else:
            value_in = spec.state_dim + (spec.n_agents if self.individual_credit else 0)  # + the UAV's one-hot id
            self.value = nn.Sequential(nn.Linear(value_in, cfg.hidden_dim), nn.ReLU(),
                                       nn.Linear(cfg.hidden_dim, cfg.hidden_dim), nn.ReLU(),
                                       nn.Linear(cfg.hidden_dim, 1))
        self.value_norm = ValueNorm(cfg.value_norm_beta)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.value_opt = torch.optim.Adam(self.value.parameters(), lr=cfg.critic_lr)
        self.networks = {"actor": self.actor, "value": self.value, "value_norm": self.value_norm}
        self.optimizers = {"actor": self.actor_opt, "value": self.value_opt}

    def values(self, state: torch.Tensor) -> torch.Tensor:
        """state [B, T, S] -> V [B, T] (team credit) or one V per UAV [B, T, n] (individual credit)."""
        if isinstance(self.value, SetValue):
            return self.value(state)
        if not self.individual_credit:
            return self.value(state).squeeze(-1)
        n = self.spec.n_agents
        lead = state.shape[:-1]
        ids = torch.eye(n, dtype=state.dtype).expand(*lead, n, n)
        per_uav = state.unsqueeze(-2).expand(*lead, n, state.shape[-1])
        return self.value(torch.cat([per_uav, ids], -1)).squeeze(-1)

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        """Several epochs of PPO on one batch of fresh whole episodes."""
        cfg = self.cfg
        x = self.inputs(batch)
        T = batch["actions"].shape[1]
        with torch.no_grad():
            old_logits, _ = self.actor(x[:, :T])
            old_logp = F.log_softmax(old_logits, -1).gather(-1, batch["actions"].unsqueeze(-1)).squeeze(-1)
            values = self.value_norm.denormalize(self.values(batch["state"]))  # [B, T+1] or [B, T+1, n]
            reward = batch["agent_reward"] if self.individual_credit else batch["reward"]
            adv = gae(cfg.reward_scale * reward, values, cfg.gamma, cfg.gae_lambda)
            returns = adv + values[:, :T]
            self.value_norm.update(returns)
            target = self.value_norm.normalize(returns)
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        for _ in range(cfg.ppo_epochs):
            logits, _ = self.actor(x[:, :T])
            log_pi = F.log_softmax(logits, -1)
            logp = log_pi.gather(-1, batch["actions"].unsqueeze(-1)).squeeze(-1)  # [B, T, n]
            ratio = (logp - old_logp).exp()
            a = adv if self.individual_credit else adv.unsqueeze(-1)  # or the team advantage for every agent
            surrogate = torch.min(ratio * a, ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * a)
            entropy = -(log_pi.exp() * log_pi).sum(-1).mean()
            actor_loss = -surrogate.mean() - cfg.entropy_coef * entropy
            actor_grad = gradient_step(self.actor_opt, actor_loss, self.actor.parameters(), cfg.grad_clip)
            v = self.values(batch["state"][:, :T])
            value_loss = F.huber_loss(v, target, delta=cfg.huber_delta)
            value_grad = gradient_step(self.value_opt, value_loss, self.value.parameters(), cfg.grad_clip)
            self.updates += 1
        return {"losses/actor": float(actor_loss.detach()), "losses/critic": float(value_loss.detach()),
                "entropy": float(entropy.detach()),
                "clip_fraction": float(((ratio.detach() - 1).abs() > cfg.clip).float().mean()),
                "grad_norm/actor": float(actor_grad), "grad_norm/critic": float(value_grad)}
