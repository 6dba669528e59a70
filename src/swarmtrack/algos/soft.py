"""What the soft actor-critic learners share: temperature, acting, hard target copies, checkpoints.

A learner built on `SoftActorCritic` lists its networks in ``networks`` (name -> module; a name with a
``target_`` twin is hard-copied into it every target_update_interval episodes) and its optimisers in
``optimizers``; the losses stay in the learner's own file.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch

from ..nn import ActorSet, agent_inputs
from .base import EnvSpec, LearnerConfig, RecurrentPolicy, check_config


@dataclass(frozen=True)
class SoftConfig(LearnerConfig):
    """Settings every soft actor-critic learner here shares; defaults are the paper's Table 4 where it
    gives them."""

    alpha_lr: float = 3e-4
    """Temperature learning rate (not in the paper; the usual SAC value)."""
    initial_alpha: float = 0.2
    """Initial temperature (not in the paper; the usual SAC value)."""
    learn_alpha: bool = True
    """Update the temperature (False: the fixed-alpha ablation)."""
    target_entropy: float = -1.0
    """H_target, the paper's "minimum policy entropy". A categorical entropy is never negative, so -1
    only anneals alpha slowly; see target_entropy_fraction."""
    target_entropy_fraction: float | None = None
    """If set, H_target = this fraction of log(N_a) (the maximum entropy), overriding target_entropy."""
    target_update_interval: int = 200
    """Hard copy of the networks into their targets every this many EPISODES (Table 4)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_config(self, {"alpha_lr": self.alpha_lr > 0, "initial_alpha": self.initial_alpha > 0,
                            "target_update_interval": self.target_update_interval >= 1})


class RecurrentLearner:
    """Acting with a recurrent actor, the pymarl-style inputs, and checkpoints of ``networks`` and
    ``optimizers`` plus whatever ``extra_state`` adds (tensors and plain values only)."""

    off_policy = True
    centralised_critic = True
    networks: dict[str, torch.nn.Module]
    optimizers: dict[str, torch.optim.Optimizer]
    updates: int = 0

    def init_actor_critic(self, spec: EnvSpec, cfg: Any,
                          make_critics: Callable[[EnvSpec], dict[str, torch.nn.Module]]) -> None:
        """The recurrent actor(s), then the critic networks ``make_critics()`` builds (all trained by one
        optimiser; built after the actor, so a seed gives the same weights as before this helper) from
        the sizes the networks see (``EnvSpec.for_networks``), a
        frozen target copy of each, and the two Adam optimisers. Call after torch.manual_seed(seed)."""
        self.spec, self.cfg = spec, cfg
        self.features = spec.featuriser(cfg.obs_frame, cfg.target_memory)
        sizes = spec.for_networks(self.features)
        self.actor = ActorSet(sizes, cfg.hidden_dim, cfg.separate_actors, cfg.per_step_gru, sizes.make_encoder(cfg))
        critics = make_critics(sizes)
        self.networks = {"actor": self.actor, **critics}
        for name, net in list(self.networks.items()):
            self.networks[f"target_{name}"] = copy.deepcopy(net).requires_grad_(False)
            setattr(self, name, net)
            setattr(self, f"target_{name}", self.networks[f"target_{name}"])
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.critic_opt = torch.optim.Adam([p for net in critics.values() for p in net.parameters()],
                                           lr=cfg.critic_lr)
        self.optimizers = {"actor": self.actor_opt, "critic": self.critic_opt}

    def policy(self, deterministic: bool, seed: int = 0) -> RecurrentPolicy:
        return RecurrentPolicy(self.actor, self.spec, deterministic, self.features, seed, name=self.name)

    def inputs(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """Agent inputs [B, T+1, n, in]: featurised obs, last action (none at t = 0), agent id."""
        actions = batch["actions"]
        last = torch.cat([torch.full_like(actions[:, :1], -1), actions], dim=1)  # [B, T+1, n]
        return agent_inputs(self.features(batch["obs"]), last, self.spec.n_actions)

    @property
    def individual_credit(self) -> bool:
        """Whether each UAV learns from its own reward share (``credit="individual"``)."""
        return self.cfg.credit == "individual"

    def agent_rewards(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """The scaled reward each agent's critic learns from, [B, T, n] (individual credit) or the team
        reward broadcast to every agent, [B, T, 1]."""
        reward = batch["agent_reward"] if self.individual_credit else batch["reward"].unsqueeze(-1)
        return self.cfg.reward_scale * reward

    def on_episodes(self, episodes_done: int) -> None:
        pass

    def extra_state(self) -> dict[str, Any]:
        return {}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        pass

    def state_dict(self) -> dict[str, Any]:
        state = {name: net.state_dict() for name, net in self.networks.items()}
        state.update({f"{name}_opt": opt.state_dict() for name, opt in self.optimizers.items()})
        return {**state, "updates": self.updates, **self.extra_state()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for name, net in self.networks.items():
            net.load_state_dict(state[name])
        for name, opt in self.optimizers.items():
            opt.load_state_dict(state[f"{name}_opt"])
        self.updates = int(state["updates"])
        self.load_extra_state(state)


class SoftActorCritic(RecurrentLearner):
    """Adds one global temperature and hard target copies (FMASAC and MASAC)."""

    def init_temperature(self, spec: EnvSpec, cfg: Any) -> None:
        self.log_alpha = torch.tensor(math.log(cfg.initial_alpha), requires_grad=True)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.alpha_lr)
        self.target_entropy = (cfg.target_entropy if cfg.target_entropy_fraction is None
                               else cfg.target_entropy_fraction * math.log(spec.n_actions))
        self.last_target_update = 0  # episodes done at the last hard copy
        self.updates = 0

    @property
    def alpha(self) -> float:
        return float(self.log_alpha.detach().exp())

    def alpha_step(self, entropy: torch.Tensor) -> torch.Tensor:
        """Temperature: log_alpha (H_mean - H_target), entropy held constant (paper eq. 26): alpha rises
        when the policy's entropy falls below the target, and falls above it."""
        loss = self.log_alpha * (entropy.detach() - self.target_entropy)
        if self.cfg.learn_alpha:
            self.alpha_opt.zero_grad(set_to_none=True)
            loss.backward()
            self.alpha_opt.step()
        return loss.detach()

    def on_episodes(self, episodes_done: int) -> None:
        """Hard target copies every target_update_interval episodes (Algorithm 1)."""
        interval = self.cfg.target_update_interval
        if episodes_done - self.last_target_update >= interval:
            for name, net in self.networks.items():
                if f"target_{name}" in self.networks:
                    self.networks[f"target_{name}"].load_state_dict(net.state_dict())
            self.last_target_update = episodes_done // interval * interval  # no drift when it doesn't divide

    def extra_state(self) -> dict[str, Any]:
        return {"log_alpha": self.log_alpha.detach().clone(), "alpha_opt": self.alpha_opt.state_dict(),
                "last_target_update": self.last_target_update}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.alpha_opt.load_state_dict(state["alpha_opt"])
        self.last_target_update = int(state["last_target_update"])
