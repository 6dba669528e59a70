"""FMASAC: factored multi-agent soft actor-critic (Yue et al., Drones 2023, section 5, Algorithm 1).

Reads top to bottom as the paper: networks, then the three losses of one update, each beside its
equation. Because the mixer is linear in the per-agent Q_i and the policy is factored over agents,
every expectation over joint actions is an exact sum over each agent's N_a actions: no action is
sampled in any loss.

Shapes: B episodes of T steps, n agents, A = N_a actions. ``obs [B, T+1, n, D]`` and
``state [B, T+1, S]`` include the state after the last step (for the time-limit bootstrap).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import torch
from torch.nn import functional as F

from ..nn import LinearMonotonicMixer, RecurrentAgentNet, agent_inputs
from .base import EnvSpec, RecurrentPolicy


@dataclass(frozen=True)
class FMASACConfig:
    """FMASAC settings; defaults are the paper's Table 4 where it gives them."""

    gamma: float = 0.99
    """Discount (Table 4)."""
    td_lambda: float = 0.6
    """lambda of the TD(lambda) critic target (Table 4)."""
    actor_lr: float = 1e-4
    """Actor learning rate (Table 4)."""
    critic_lr: float = 5e-4
    """Critic and mixer learning rate (Table 4)."""
    alpha_lr: float = 3e-4
    """Temperature learning rate (not in the paper; the usual SAC value)."""
    initial_alpha: float = 0.2
    """Initial temperature (not in the paper; the usual SAC value)."""
    learn_alpha: bool = True
    """Update the temperature (False: the fmasac-fixed-alpha ablation)."""
    target_entropy: float = -1.0
    """H_target, the paper's "minimum policy entropy". A categorical entropy is never negative, so -1
    only anneals alpha slowly; see target_entropy_fraction."""
    target_entropy_fraction: float | None = None
    """If set, H_target = this fraction of log(N_a) (the maximum entropy), overriding target_entropy."""
    hidden_dim: int = 64
    """GRU width of actor and critic."""
    mixer_hidden_dim: int = 64
    """Hidden width of the mixer's hypernetworks."""
    target_update_interval: int = 200
    """Hard copy of actor, critic and mixer into their targets every this many EPISODES (Table 4)."""
    grad_clip: float = 10.0
    """Gradient-norm clip of each optimiser (not in the paper; pymarl's default)."""
    separate_actors: bool = False
    """One actor per UAV instead of one shared actor (the agent id is an input either way)."""
    per_step_gru: bool = False
    """Unroll training episodes with a plain per-step GRUCell loop instead of the fused GRU (same
    numbers, slower: the reference `swarmtrack bench` times the fused one against)."""

    def __post_init__(self) -> None:
        checks = {"gamma": 0 <= self.gamma <= 1, "td_lambda": 0 <= self.td_lambda <= 1,
                  "actor_lr": self.actor_lr > 0, "critic_lr": self.critic_lr > 0, "alpha_lr": self.alpha_lr > 0,
                  "initial_alpha": self.initial_alpha > 0, "hidden_dim": self.hidden_dim >= 1,
                  "mixer_hidden_dim": self.mixer_hidden_dim >= 1,
                  "target_update_interval": self.target_update_interval >= 1, "grad_clip": self.grad_clip > 0}
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"{name} has an impossible value: {getattr(self, name)!r}")


def td_lambda_targets(reward: torch.Tensor, next_value: torch.Tensor, gamma: float, lam: float) -> torch.Tensor:
    """G_t = r_t + gamma [(1 - lambda) V(s_{t+1}) + lambda G_{t+1}], with G_T = V(s_T) (eq. 22).

    reward [B, T], next_value [B, T] = V(s_1) ... V(s_T). The episode ends by the time limit only, so
    the last step bootstraps from V(s_T): a truncation is not a terminal state.
    """
    G = torch.empty_like(reward)
    g = next_value[:, -1]
    for t in range(reward.shape[1] - 1, -1, -1):
        g = reward[:, t] + gamma * ((1 - lam) * next_value[:, t] + lam * g)
        G[:, t] = g
    return G


class ActorSet(torch.nn.Module):
    """One shared recurrent actor, or one per agent (same interface)."""

    def __init__(self, spec: EnvSpec, hidden_dim: int, separate: bool, per_step: bool = False):
        super().__init__()
        count = spec.n_agents if separate else 1
        self.nets = torch.nn.ModuleList(RecurrentAgentNet(spec.input_dim, spec.n_actions, hidden_dim, per_step)
                                        for _ in range(count))
        self.hidden_dim = hidden_dim

    def forward(self, x: torch.Tensor, h0: torch.Tensor | None = None):
        if len(self.nets) == 1:
            return self.nets[0](x, h0)
        n = x.shape[2]
        B = x.shape[0]
        hs = None if h0 is None else h0.reshape(1, B, n, -1)
        outs = [net(x[:, :, i : i + 1], None if hs is None else hs[:, :, i].contiguous()) for i, net in
                enumerate(self.nets)]
        logits = torch.cat([o for o, _ in outs], dim=2)
        if any(hh is None for _, hh in outs):  # whole-episode per-step unrolls return no state
            return logits, None
        h = torch.stack([hh.reshape(1, B, -1) for _, hh in outs], dim=2).reshape(1, B * n, -1)
        return logits, h

    def initial_state(self, batch: int) -> torch.Tensor:
        return torch.zeros(1, batch, self.hidden_dim)


class FMASAC:
    """The learner: actor(s), per-agent critic, linear monotonic mixer, their targets, temperature."""

    name = "fmasac"
    off_policy = True
    centralised_critic = True

    def __init__(self, spec: EnvSpec, cfg: FMASACConfig, seed: int = 0):
        torch.manual_seed(seed)
        self.spec, self.cfg = spec, cfg
        self.actor = ActorSet(spec, cfg.hidden_dim, cfg.separate_actors, cfg.per_step_gru)
        self.critic = RecurrentAgentNet(spec.input_dim, spec.n_actions, cfg.hidden_dim, cfg.per_step_gru)
        self.mixer = LinearMonotonicMixer(spec.state_dim, spec.n_agents, cfg.mixer_hidden_dim)
        self.target_actor = copy.deepcopy(self.actor).requires_grad_(False)
        self.target_critic = copy.deepcopy(self.critic).requires_grad_(False)
        self.target_mixer = copy.deepcopy(self.mixer).requires_grad_(False)
        self.log_alpha = torch.tensor(math.log(cfg.initial_alpha), requires_grad=True)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.critic_opt = torch.optim.Adam([*self.critic.parameters(), *self.mixer.parameters()], lr=cfg.critic_lr)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.alpha_lr)
        self.target_entropy = (cfg.target_entropy if cfg.target_entropy_fraction is None
                               else cfg.target_entropy_fraction * math.log(spec.n_actions))
        self.last_target_update = 0  # episodes done at the last hard copy
        self.updates = 0

    @property
    def alpha(self) -> float:
        return float(self.log_alpha.detach().exp())

    def policy(self, deterministic: bool, seed: int = 0) -> RecurrentPolicy:
        return RecurrentPolicy(self.actor, self.spec, deterministic, seed, name=self.name)

    # ------------------------------------------------------------------ one update
    def inputs(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """Agent inputs [B, T+1, n, in]: obs, last action (none at t = 0), agent id."""
        actions = batch["actions"]
        last = torch.cat([torch.full_like(actions[:, :1], -1), actions], dim=1)  # [B, T+1, n]
        return agent_inputs(batch["obs"], last, self.spec.n_actions)

    @torch.no_grad()
    def soft_targets(self, x: torch.Tensor, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """TD(lambda) targets G [B, T] from the soft value of the next states (eq. 22-24).

        V(s) = sum_i w_i(s) <pi_i, Q_i> + b(s) + alpha sum_i H(pi_i), with the target critic, mixer and
        actors; the expectation over each agent's actions is an exact sum.
        """
        alpha = self.log_alpha.exp()
        q_next, _ = self.target_critic(x)  # [B, T+1, n, A]
        logits_next, _ = self.target_actor(x)
        pi_next = F.softmax(logits_next, -1)
        entropy_next = -(pi_next * F.log_softmax(logits_next, -1)).sum(-1)  # [B, T+1, n]
        w_next, b_next = self.target_mixer.weights(batch["state"])  # [B, T+1, n], [B, T+1]
        v = (w_next * (pi_next * q_next).sum(-1)).sum(-1) + b_next + alpha * entropy_next.sum(-1)
        return td_lambda_targets(batch["reward"], v[:, 1:], self.cfg.gamma, self.cfg.td_lambda)

    def critic_step(self, x: torch.Tensor, batch: dict[str, torch.Tensor], G: torch.Tensor):
        """Critic and mixer: mean (Q_tot(s_t, a_t) - G_t)^2 over the filled steps (eq. 22).

        Returns (loss, grad norm, Q_tot [B, T], and for the actor the per-agent Q [B, T, n, A] and mixing
        weights w [B, T, n], detached: both from the same online parameters, before this step)."""
        T = G.shape[1]
        q, _ = self.critic(x[:, :T])  # [B, T, n, A]
        q_taken = q.gather(-1, batch["actions"].unsqueeze(-1)).squeeze(-1)  # [B, T, n]
        w, b = self.mixer.weights(batch["state"][:, :T])  # [B, T, n], [B, T]
        q_tot = (w * q_taken).sum(-1) + b  # the mixer's forward, keeping w for the actor
        loss = F.mse_loss(q_tot, G)
        self.critic_opt.zero_grad(set_to_none=True)
        loss.backward()
        grad = torch.nn.utils.clip_grad_norm_([*self.critic.parameters(), *self.mixer.parameters()],
                                              self.cfg.grad_clip)
        self.critic_opt.step()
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
        self.actor_opt.zero_grad(set_to_none=True)
        loss.backward()
        grad = torch.nn.utils.clip_grad_norm_(self.actor.parameters(), self.cfg.grad_clip)
        self.actor_opt.step()
        return loss.detach(), grad, -(pi * log_pi).sum(-1).mean().detach()

    def alpha_step(self, entropy: torch.Tensor) -> torch.Tensor:
        """Temperature: log_alpha (H_mean - H_target), entropy held constant (eq. 26): alpha rises when
        the policy's entropy falls below the target, and falls above it."""
        loss = self.log_alpha * (entropy.detach() - self.target_entropy)
        if self.cfg.learn_alpha:
            self.alpha_opt.zero_grad(set_to_none=True)
            loss.backward()
            self.alpha_opt.step()
        return loss.detach()

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        """One gradient step of each loss on a batch of whole episodes."""
        x = self.inputs(batch)
        G = self.soft_targets(x, batch)
        critic_loss, critic_grad, q_tot, q, w = self.critic_step(x, batch, G)
        actor_loss, actor_grad, entropy = self.actor_step(x, q, w)
        alpha_loss = self.alpha_step(entropy)
        self.updates += 1
        return {"losses/critic": float(critic_loss), "losses/actor": float(actor_loss),
                "losses/alpha": float(alpha_loss), "alpha": self.alpha, "entropy": float(entropy),
                "q_tot_mean": float(q_tot.mean()), "target_mean": float(G.mean()),
                "grad_norm/critic": float(critic_grad), "grad_norm/actor": float(actor_grad)}

    def on_episodes(self, episodes_done: int) -> None:
        """Hard target copies every target_update_interval episodes (Algorithm 1)."""
        interval = self.cfg.target_update_interval
        if episodes_done - self.last_target_update >= interval:
            self.target_actor.load_state_dict(self.actor.state_dict())
            self.target_critic.load_state_dict(self.critic.state_dict())
            self.target_mixer.load_state_dict(self.mixer.state_dict())
            self.last_target_update = episodes_done // interval * interval  # no drift when it doesn't divide

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, Any]:
        return {
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(), "mixer": self.mixer.state_dict(),
            "target_actor": self.target_actor.state_dict(), "target_critic": self.target_critic.state_dict(),
            "target_mixer": self.target_mixer.state_dict(), "log_alpha": self.log_alpha.detach().clone(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "alpha_opt": self.alpha_opt.state_dict(), "last_target_update": self.last_target_update,
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for name in ("actor", "critic", "mixer", "target_actor", "target_critic", "target_mixer"):
            getattr(self, name).load_state_dict(state[name])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.alpha_opt.load_state_dict(state["alpha_opt"])
        self.last_target_update = int(state["last_target_update"])
        self.updates = int(state["updates"])
