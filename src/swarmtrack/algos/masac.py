"""MASAC: multi-agent soft actor-critic with per-agent centralised critics (the paper's section 3.2, eq. 1-3).

Each agent i has a soft critic over every agent's observation history and action,
``Q_i(tau, a_1..a_n)``, and no mixer. For discrete actions the critic outputs one value per own action
given the others' actions, ``Q_i(tau, a_-i, .)``, so the expectation over agent i's own action is an
exact sum while the other agents' actions are drawn from their policies, as in the paper:

- critic target (eq. 2): ``y_i = r + gamma (Q_i'(tau', a') - alpha log pi_i(a_i'|tau_i'))`` with the next
  actions a' from the target policies (own action: exact expectation; others: sampled);
- actor (eq. 3): ``E_{a_-i ~ pi} sum_a pi_i(a) (alpha log pi_i(a) - Q_i(tau, a_-i, a))`` with the other
  agents' actions drawn from their current policies;
- one global temperature, as in FMASAC; hard target copies every target_update_interval episodes.

The critic reads every agent's observations flat with agent i's one-hot id (``CentralCritic``, the
paper's reading), or, with ``state_encoder=sets``, each agent's own history beside the others' pooled
with their actions (``SetCentralCritic``: no id, no weight sized by n).

Shapes as in fmasac.py: ``obs [B, T+1, n, D]``, ``state [B, T+1, S]``, ``actions [B, T, n]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from ..nn.sets import pool_others
from .base import EnvSpec, gradient_step
from .soft import SoftActorCritic, SoftConfig


@dataclass(frozen=True)
class MASACConfig(SoftConfig):
    """MASAC settings: the paper's Table 4 values where they apply (shared with FMASAC); one-step targets
    (eq. 2), so no TD(lambda) and no mixer settings. Ours, the same as FMASAC's and measured on FMASAC
    (and the inputs on MAPPO too) only (results/learning_ablation.md; ``masac-paper`` restores the
    paper's): body-frame inputs, individual credit, the target memory and the entity-set encoder of the
    actor, the entropy target and actor learning rate below, and, in the registry's training overrides,
    one update per episode on minibatches of 32 episodes."""

    actor_lr: float = 1e-3
    """Actor learning rate (ours, as FMASAC's; the paper's 1e-4 is ``masac-paper``'s)."""
    target_entropy_fraction: float | None = 0.3
    """H_target = 0.3 log N_a (ours, as FMASAC's; the paper's -1 cannot be reached by a categorical
    policy: ``masac-paper``)."""
    state_encoder: str = "sets"
    """The critic reads each UAV's view as sets (ours, ``SetCentralCritic``) instead of every UAV's
    observations flat with the one-hot id (``flat``, the paper's reading and ``masac-paper``'s): 3v3
    held-out success at 300k steps 0.030 (flat, seeds 0-2) against 0.790 (seeds 0-2), docs/learning.md
    point 7."""


class CentralCritic(nn.Module):
    """Q_i(tau, a_-i, .): a GRU over every agent's observations (plus agent i's id), then a head that also
    sees the other agents' actions (one-hot), giving one value per own action."""

    def __init__(self, spec: EnvSpec, hidden_dim: int):
        super().__init__()
        n, A = spec.n_agents, spec.n_actions
        self.spec = spec
        self.encoder = nn.Linear(n * spec.obs_dim + n, hidden_dim)
        self.gru = nn.GRU(hidden_dim, hidden_dim)
        self.head = nn.Sequential(nn.Linear(hidden_dim + (n - 1) * A, hidden_dim), nn.ReLU(),
                                  nn.Linear(hidden_dim, A))
        self.hidden_dim = hidden_dim

    def history(self, x: torch.Tensor) -> torch.Tensor:
        """Agent inputs x [B, T, n, in] (their featurised observations [.., :D] are read) -> per-agent
        summaries of the joint history [B, T, n, H]."""
        obs = x[..., : self.spec.obs_dim]
        B, T, n, _ = obs.shape
        joint = obs.reshape(B, T, 1, -1).expand(B, T, n, -1)
        ids = torch.eye(n, dtype=obs.dtype).expand(B, T, n, n)
        z = F.relu(self.encoder(torch.cat([joint, ids], -1))).permute(1, 0, 2, 3).reshape(T, B * n, -1)
        y, _ = self.gru(z)
        return y.reshape(T, B, n, -1).permute(1, 0, 2, 3)

    def values(self, hist: torch.Tensor, actions_onehot: torch.Tensor) -> torch.Tensor:
        """hist [B, T, n, H], actions one-hot [B, T, n, A] -> Q_i(tau, a_-i, .) [B, T, n, A]."""
        B, T, n, A = actions_onehot.shape
        others = torch.stack([torch.cat([actions_onehot[:, :, j] for j in range(n) if j != i], -1)
                              if n > 1 else actions_onehot.new_zeros(B, T, 0) for i in range(n)], dim=2)
        return self.head(torch.cat([hist, others], -1))


class SetCentralCritic(nn.Module):
    """Q_i(tau, a_-i, .) read as sets (``state_encoder=sets``): each UAV's own history through a recurrent
    network like the actor's (the entity-set encoder with ``encoder=sets``), h_j; the other UAVs as a
    set of tokens relu(Linear([h_j, onehot(a_j)])), pooled by mean and max over j != i; a 2-layer head
    over [h_i, pooled] gives one value per own action. Still centralised (every UAV's history and action
    reaches critic i), but UAV i's part is its own by construction instead of found by the one-hot id,
    and no weight depends on n or m."""

    def __init__(self, sizes: EnvSpec, cfg: MASACConfig):
        super().__init__()
        H, A = cfg.hidden_dim, sizes.n_actions
        self.own = sizes.agent_net(cfg, H)
        self.other = nn.Linear(H + A, H)
        self.head = nn.Sequential(nn.Linear(3 * H, H), nn.ReLU(), nn.Linear(H, A))

    def history(self, x: torch.Tensor) -> torch.Tensor:
        """Agent inputs x [B, T, n, in] -> each UAV's history h [B, T, n, H]."""
        return self.own(x)[0]

    def values(self, hist: torch.Tensor, actions_onehot: torch.Tensor) -> torch.Tensor:
        """hist [B, T, n, H], actions one-hot [B, T, n, A] -> Q_i(tau, a_-i, .) [B, T, n, A]."""
        others = pool_others(F.relu(self.other(torch.cat([hist, actions_onehot], -1))))
        return self.head(torch.cat([hist, others], -1))


class MASAC(SoftActorCritic):
    name = "masac"

    def __init__(self, spec: EnvSpec, cfg: MASACConfig, seed: int = 0):
        torch.manual_seed(seed)
        self.init_actor_critic(spec, cfg, lambda sizes: {
            "critic": CentralCritic(sizes, cfg.hidden_dim) if spec.state_layout(cfg) is None
            else SetCentralCritic(sizes, cfg)})
        self.init_temperature(spec, cfg)
        self.generator = torch.Generator().manual_seed(seed + 7)  # the sampled other agents' actions

    def _sample(self, probs: torch.Tensor) -> torch.Tensor:
        """One-hot actions drawn from probs [..., A]."""
        flat = probs.reshape(-1, probs.shape[-1])
        idx = torch.multinomial(flat, 1, generator=self.generator).reshape(probs.shape[:-1])
        return F.one_hot(idx, probs.shape[-1]).to(probs.dtype)

    @torch.no_grad()
    def targets(self, x: torch.Tensor, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """y_i,t = r_t + gamma sum_a pi_i'(a) (Q_i'(tau_{t+1}, a'_-i, a) - alpha log pi_i'(a)) (eq. 2): [B, T, n]."""
        alpha = self.log_alpha.exp()
        logits, _ = self.target_actor(x)  # [B, T+1, n, A]
        log_pi = F.log_softmax(logits, -1)
        pi = log_pi.exp()
        hist = self.target_critic.history(x)  # [B, T+1, n, H]
        q = self.target_critic.values(hist, self._sample(pi))  # others' next actions drawn from pi'
        v = (pi * (q - alpha * log_pi)).sum(-1)  # [B, T+1, n]
        reward = self.agent_rewards(batch)  # the team reward for every agent, or each one's own share
        return reward + self.cfg.gamma * v[:, 1:]  # a time-limit end bootstraps

    def critic_step(self, x: torch.Tensor, batch: dict[str, torch.Tensor], y: torch.Tensor):
        T = y.shape[1]
        onehot = F.one_hot(batch["actions"], self.spec.n_actions).float()  # [B, T, n, A]
        hist = self.critic.history(x[:, :T])
        q = self.critic.values(hist, onehot)  # [B, T, n, A]
        q_taken = q.gather(-1, batch["actions"].unsqueeze(-1)).squeeze(-1)
        loss = F.mse_loss(q_taken, y)  # eq. 1, averaged over agents and steps
        grad = gradient_step(self.critic_opt, loss, self.critic.parameters(), self.cfg.grad_clip)
        return loss.detach(), grad

    def actor_step(self, x: torch.Tensor, batch: dict[str, torch.Tensor], T: int):
        """Actor (eq. 3): the others' actions drawn from their current policies, against the critic as
        the critic step left it, held fixed (its history features recomputed: the step changed them)."""
        alpha = self.log_alpha.exp().detach()
        logits, _ = self.actor(x[:, :T])
        log_pi = F.log_softmax(logits, -1)
        pi = log_pi.exp()
        with torch.no_grad():
            hist = self.critic.history(x[:, :T])
            q = self.critic.values(hist, self._sample(pi.detach()))  # [B, T, n, A]
        loss = (pi * (alpha * log_pi - q)).sum(-1).sum(-1).mean()
        grad = gradient_step(self.actor_opt, loss, self.actor.parameters(), self.cfg.grad_clip)
        return loss.detach(), grad, -(pi * log_pi).sum(-1).mean().detach()

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        x = self.inputs(batch)
        y = self.targets(x, batch)
        critic_loss, critic_grad = self.critic_step(x, batch, y)
        actor_loss, actor_grad, entropy = self.actor_step(x, batch, y.shape[1])
        alpha_loss = self.alpha_step(entropy)
        self.updates += 1
        return {"losses/critic": float(critic_loss), "losses/actor": float(actor_loss),
                "losses/alpha": float(alpha_loss), "alpha": self.alpha, "entropy": float(entropy),
                "grad_norm/critic": float(critic_grad), "grad_norm/actor": float(actor_grad)}

    def extra_state(self) -> dict:
        return {**super().extra_state(), "generator": self.generator.get_state()}

    def load_extra_state(self, state: dict) -> None:
        super().load_extra_state(state)
        self.generator.set_state(state["generator"])
