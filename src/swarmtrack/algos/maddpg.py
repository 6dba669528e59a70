"""MADDPG for discrete actions (Lowe et al., 2017): per-agent centralised critics Q_i(s, a_1..a_n) and
deterministic actors trained through a straight-through Gumbel-softmax, with soft target updates.

- critic target: ``y_i = r + gamma Q_i'(s', a')``, a' the target actors' (hard Gumbel-softmax) actions;
- critic loss: ``mean (Q_i(s, a) - y_i)^2`` over agents and steps;
- actor loss: ``-mean Q_i(s, a_1 .. a_i^ST .. a_n) + reg * mean(logits^2)``, agent i's action a
  straight-through Gumbel-softmax sample of its current actor and the others' actions as stored
  (``others_actions="stored"``, Lowe et al.'s) or drawn from their current actors, held fixed
  (``"current"``, as EPyMARL's MADDPG and our MASAC do);
- after every gradient step: ``theta' <- (1 - tau) theta' + tau theta``.

The critic reads the flat state, the joint action and agent i's id (``JointActionCritic``), or, with
``state_encoder=sets``, the state as sets seen from UAV i with each UAV's action in its token
(``SetJointActionCritic``); with ``critic_input=histories`` it reads every UAV's observation history
instead of the state, through MASAC's set critic (``HistoryJointActionCritic``).

Acting samples from softmax(logits) (the Gumbel-max trick makes that the hard Gumbel-softmax
sample); evaluation is greedy. Shapes as in fmasac.py.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch
from torch import nn
from torch.nn import functional as F

from ..nn.sets import StateLayout, StateSetEncoder
from ..settings import Bound, above, at_least, between, one_of
from .base import EnvSpec, LearnerConfig, RecurrentLearner, gradient_step
from .masac import SetCentralCritic

OTHERS_ACTIONS = ("stored", "current")
CRITIC_INPUTS = ("state", "histories")


@dataclass(frozen=True)
class MADDPGConfig(LearnerConfig):
    """MADDPG settings: EPyMARL's published MADDPG defaults (Papoudakis et al., 2021: learning rates 5e-4,
    soft target updates with tau 0.01, logits regularisation 1e-3, Gumbel temperature 1), with the
    paper's gamma 0.99 and the same networks and replay buffer as FMASAC, trained as EPyMARL does (one
    update per episode on minibatches of 32 episodes, the registry's training overrides). Ours, from
    LearnerConfig and measured on FMASAC and MAPPO only (``maddpg-paper`` restores the original inputs
    and the project's first schedule): body-frame inputs, individual credit, the target memory and the
    entity-set encoder of the actor."""

    actor_lr: float = 5e-4
    """Actor learning rate (EPyMARL)."""
    critic_lr: float = 5e-4
    """Critic learning rate (EPyMARL)."""
    tau: float = 0.01
    """Soft target update rate per gradient step (EPyMARL; Lowe et al. use 0.01 too)."""
    gumbel_temperature: float = 1.0
    """Temperature of the Gumbel-softmax relaxation (EPyMARL)."""
    logits_reg: float = 1e-3
    """Weight of the mean squared logits in the actor loss (Lowe et al.'s implementation, EPyMARL)."""
    others_actions: str = "stored"
    """The other agents' actions in critic i during the actor step: "stored", those of the replay buffer
    (Lowe et al.); "current", straight-through samples of their current actors with the gradient
    stopped (EPyMARL's MADDPG), so that agent i learns its best reply to what its teammates do now rather
    than to what they did when the episode was collected."""
    critic_input: str = "histories"
    """What critic i reads beside the joint action: "histories" (ours), every UAV's observation history
    through a recurrent network like the actor's (MASAC's set critic, ``HistoryJointActionCritic``), so
    that the critic's value, like MASAC's and FMASAC's, depends on what the UAVs have seen; "state", the
    global state of each step (Lowe et al., EPyMARL, ``maddpg-paper``), read flat or as sets by
    ``state_encoder``. On 3v3 at 300k steps MADDPG tracks with it and not with the state (docs/learning.md
    point 7)."""

    BOUNDS: ClassVar[dict[str, Bound]] = {"tau": between(0, 1, low_open=True), "gumbel_temperature": above(0),
                                          "logits_reg": at_least(0), "others_actions": one_of(OTHERS_ACTIONS),
                                          "critic_input": one_of(CRITIC_INPUTS)}


class JointActionCritic(nn.Module):
    """Q_i(s, a_1..a_n): an MLP over the global state, every agent's one-hot action and agent i's id
    (``state_encoder=flat``, the paper's reading)."""

    def __init__(self, spec: EnvSpec, hidden_dim: int):
        super().__init__()
        n, A = spec.n_agents, spec.n_actions
        self.net = nn.Sequential(nn.Linear(spec.state_dim + n * A + n, hidden_dim), nn.ReLU(),
                                 nn.Linear(hidden_dim, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, 1))
        self.n = n

    def forward(self, state: torch.Tensor, own: torch.Tensor, others: torch.Tensor) -> torch.Tensor:
        """state [B, T, S], own and others one-hot [B, T, n, A] -> [B, T, n]: critic i reads agent i's action
        from ``own`` and every other agent's from ``others`` (the same tensor but in the actor step)."""
        B, T, n, A = others.shape
        if own is others:
            joint = others.reshape(B, T, 1, n * A).expand(B, T, n, n * A)
        else:
            mask = torch.eye(n, dtype=own.dtype).reshape(1, 1, n, n, 1)  # [.., critic i, agent j, 1]
            joint = (mask * own.unsqueeze(2) + (1 - mask) * others.unsqueeze(2)).reshape(B, T, n, n * A)
        ids = torch.eye(n, dtype=state.dtype).expand(B, T, n, n)
        return self.net(torch.cat([state.unsqueeze(2).expand(B, T, n, -1), joint, ids], -1)).squeeze(-1)


class SetJointActionCritic(nn.Module):
    """Q_i(s, a_1..a_n) read as sets from UAV i's point of view (``state_encoder=sets``): the state set
    encoder (nn/sets.py) with each UAV's one-hot action in its token, UAV i's own action in its own
    token, then a 2-layer head. Critic i needs no id to find its own UAV's part of the state and of the
    joint action, and no weight depends on n or m."""

    def __init__(self, layout: StateLayout, n_actions: int, hidden_dim: int):
        super().__init__()
        self.encode = StateSetEncoder(layout, hidden_dim, action_dim=n_actions)
        self.head = nn.Sequential(nn.Linear(hidden_dim, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, 1))

    def forward(self, state: torch.Tensor, own: torch.Tensor, others: torch.Tensor) -> torch.Tensor:
        """As JointActionCritic.forward: [B, T, n]."""
        return self.head(self.encode(state, own, others)).squeeze(-1)


class HistoryJointActionCritic(nn.Module):
    """Q_i(tau, a_1..a_n) from every UAV's observation history (``critic_input=histories``): MASAC's set
    critic gives Q_i(tau, a_-i, .), one value per own action, and critic i reads it at UAV i's own
    (one-hot) action, so the straight-through gradient to that action is the vector of those values."""

    def __init__(self, sizes: EnvSpec, cfg: MADDPGConfig):
        super().__init__()
        self.per_action = SetCentralCritic(sizes, cfg)

    def forward(self, x: torch.Tensor, own: torch.Tensor, others: torch.Tensor) -> torch.Tensor:
        """Agent inputs x [B, T, n, in], own and others one-hot [B, T, n, A] -> [B, T, n], as
        JointActionCritic.forward with x in place of the state."""
        q = self.per_action.values(self.per_action.history(x), others)  # [B, T, n, A]; a_i of `others` unused
        return (q * own).sum(-1)


def soft_update(target: nn.Module, online: nn.Module, tau: float) -> None:
    with torch.no_grad():
        for t, o in zip(target.parameters(), online.parameters(), strict=True):
            t.lerp_(o, tau)


class MADDPG(RecurrentLearner):
    name = "maddpg"

    def __init__(self, spec: EnvSpec, cfg: MADDPGConfig, seed: int = 0):
        torch.manual_seed(seed)
        layout = spec.state_layout(cfg)

        def critic(sizes: EnvSpec) -> nn.Module:
            if cfg.critic_input == "histories":
                return HistoryJointActionCritic(sizes, cfg)
            if layout is None:
                return JointActionCritic(sizes, cfg.hidden_dim)
            return SetJointActionCritic(layout, spec.n_actions, cfg.hidden_dim)

        self.init_actor_critic(spec, cfg, lambda sizes: {"critic": critic(sizes)})

    def critic_inputs(self, x: torch.Tensor, batch: dict[str, torch.Tensor], T: int | None = None) -> torch.Tensor:
        """What the critics read beside the actions, over the first T steps (all by default): the agent
        inputs x [B, T, n, in] (``critic_input=histories``) or the state [B, T, S]."""
        full = x if self.cfg.critic_input == "histories" else batch["state"]
        return full if T is None else full[:, :T]

    @torch.no_grad()
    def targets(self, x: torch.Tensor, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """y_i,t = r_t + gamma Q_i'(s_{t+1}, a'_{t+1}), a' hard Gumbel-softmax actions of the target actors."""
        logits, _ = self.target_actor(x)  # [B, T+1, n, A]
        next_actions = F.gumbel_softmax(logits, tau=self.cfg.gumbel_temperature, hard=True)
        q_next = self.target_critic(self.critic_inputs(x, batch), next_actions, next_actions)  # [B, T+1, n]
        reward = self.agent_rewards(batch)  # the team reward for every agent, or each one's own share
        return reward + self.cfg.gamma * q_next[:, 1:]  # a time-limit end bootstraps

    def critic_step(self, x: torch.Tensor, batch: dict[str, torch.Tensor], y: torch.Tensor):
        T = y.shape[1]
        onehot = F.one_hot(batch["actions"], self.spec.n_actions).float()
        q = self.critic(self.critic_inputs(x, batch, T), onehot, onehot)  # [B, T, n]
        loss = F.mse_loss(q, y)
        grad = gradient_step(self.critic_opt, loss, self.critic.parameters(), self.cfg.grad_clip)
        return loss.detach(), grad

    def actor_step(self, x: torch.Tensor, batch: dict[str, torch.Tensor]):
        T = batch["actions"].shape[1]
        logits, _ = self.actor(x[:, :T])  # [B, T, n, A]
        own = F.gumbel_softmax(logits, tau=self.cfg.gumbel_temperature, hard=True)  # straight-through
        others = (own.detach() if self.cfg.others_actions == "current"
                  else F.one_hot(batch["actions"], self.spec.n_actions).float())
        self.critic.requires_grad_(False)  # gradients flow through the critic to the actions only
        q = self.critic(self.critic_inputs(x, batch, T), own, others)  # critic i: own action i, the rest fixed
        self.critic.requires_grad_(True)
        loss = -q.mean() + self.cfg.logits_reg * (logits**2).mean()
        grad = gradient_step(self.actor_opt, loss, self.actor.parameters(), self.cfg.grad_clip)
        return loss.detach(), grad

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        x = self.inputs(batch)
        critic_loss, critic_grad = self.critic_step(x, batch, self.targets(x, batch))
        actor_loss, actor_grad = self.actor_step(x, batch)
        soft_update(self.target_actor, self.actor, self.cfg.tau)
        soft_update(self.target_critic, self.critic, self.cfg.tau)
        self.updates += 1
        return {"losses/critic": float(critic_loss), "losses/actor": float(actor_loss),
                "grad_norm/critic": float(critic_grad), "grad_norm/actor": float(actor_grad)}
