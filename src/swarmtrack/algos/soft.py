"""What the soft actor-critic learners share: the temperature and hard target copies.

A learner built on `SoftActorCritic` (a `RecurrentLearner`, algos/base.py) lists its networks in
``networks`` (name -> module; a name with a ``target_`` twin is hard-copied into it every
target_update_interval episodes) and its optimisers in ``optimizers``; the losses stay in the
learner's own file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import torch

from ..settings import Bound, above, at_least, between
from .base import EnvSpec, LearnerConfig, RecurrentLearner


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

    BOUNDS: ClassVar[dict[str, Bound]] = {
        "alpha_lr": above(0), "initial_alpha": above(0), "target_update_interval": at_least(1),
        # a categorical policy's entropy lies in [0, log N_a]: a target above it could never be met
        "target_entropy_fraction": between(0, 1, low_open=True)}


class SoftActorCritic(RecurrentLearner):
    """Adds one global temperature and hard target copies (FMASAC and MASAC)."""

    def init_temperature(self, spec: EnvSpec, cfg: Any) -> None:
        self.log_alpha = torch.tensor(math.log(cfg.initial_alpha), requires_grad=True)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.alpha_lr)
        self.target_entropy = (cfg.target_entropy if cfg.target_entropy_fraction is None
                               else cfg.target_entropy_fraction * math.log(spec.n_actions))
        self.last_target_update = 0  # episodes done at the last hard copy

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
