"""What every learner provides, and the recurrent policy that acts for a trained actor.

A learner is built from the environment's sizes and its own config dataclass, and has a small
interface (BenchMARL's shape): ``policy(deterministic)`` for acting, ``update(batch)`` for one
gradient step on a sampled batch (returning named losses), ``on_episodes(total)`` for schedules
counted in episodes, and ``state_dict`` / ``load_state_dict`` for checkpoints. Capability flags say
how the training loop must feed it.
"""

from __future__ import annotations

import abc
import copy
import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch
from torch.nn import functional as F

from ..env.config import EnvConfig
from ..env.core import CREDITS
from ..env.observations import ObsLayout
from ..nn import ActorSet, EntitySetEncoder, Featuriser, InputLayout, RecurrentAgentNet, agent_inputs
from ..nn.features import FRAMES
from ..nn.sets import StateLayout
from ..settings import Bound, above, at_least, between, check_fields, one_of


@dataclass(frozen=True)
class EnvSpec:
    """The sizes a learner is built from."""

    n_agents: int
    n_actions: int
    obs_dim: int
    state_dim: int
    episode_limit: int
    n_targets: int | None = None
    """Targets in the tracking observation's layout; None for an observation the learner treats as
    opaque (no featurisation applies)."""
    env: EnvConfig | None = None
    """The tracking environment's parameters (the target memory dead-reckons with them); None for
    another environment."""

    @property
    def input_dim(self) -> int:
        return self.obs_dim + self.n_actions + self.n_agents

    def featuriser(self, frame: str, memory: bool = False) -> Featuriser:
        """The network input featurisation of this observation (nn/features.py)."""
        layout = None if self.n_targets is None else ObsLayout(self.n_agents, self.n_targets)
        return Featuriser(frame, layout, memory=memory and layout is not None, env=self.env, obs_dim=self.obs_dim)

    def for_networks(self, features: Featuriser) -> EnvSpec:
        """The sizes the networks are built with: obs_dim becomes the featurised width."""
        return dataclasses.replace(self, obs_dim=features.out_dim)

    def agent_net(self, cfg: Any, n_out: int) -> RecurrentAgentNet:
        """A recurrent per-agent network over these (featurised) sizes, with the input encoder that
        ``cfg.encoder`` names (``make_encoder``)."""
        make = self.make_encoder(cfg)
        return RecurrentAgentNet(self.input_dim, n_out, cfg.hidden_dim, cfg.per_step_gru, make() if make else None)

    def state_layout(self, cfg: Any) -> StateLayout | None:
        """The global state's layout for set networks over it (``state_encoder="sets"`` on the tracking
        environment), else None: flat MLPs over the state."""
        if getattr(cfg, "state_encoder", "flat") != "sets" or self.n_targets is None:
            return None
        return StateLayout(self.n_agents, self.n_targets)

    def make_encoder(self, cfg: Any) -> Any:
        """None for the flat Linear encoder (``encoder="slots"``, and any observation of another
        environment, whose layout is opaque), else a factory of entity-set encoders (nn/sets.py) for
        this layout."""
        if cfg.encoder == "slots" or self.n_targets is None:
            return None
        layout = InputLayout(self.n_agents, self.n_targets, self.n_actions, cfg.target_memory)
        return lambda: EntitySetEncoder(layout, cfg.hidden_dim)


ENCODERS = ("slots", "sets")
STATE_ENCODERS = ("flat", "sets")


@dataclass(frozen=True)
class LearnerConfig:
    """Settings every learner here has; the defaults are the paper's Table 4 where it gives them
    (a learner's config may change a default, and says whose value it follows)."""

    gamma: float = 0.99
    """Discount (Table 4)."""
    actor_lr: float = 1e-4
    """Actor learning rate (Table 4)."""
    critic_lr: float = 5e-4
    """Critic (and mixer, or value network) learning rate (Table 4)."""
    hidden_dim: int = 64
    """GRU width of the actor, and width of the critic's layers."""
    grad_clip: float = 10.0
    """Gradient-norm clip of each optimiser (not in the paper; pymarl's default)."""
    separate_actors: bool = False
    """One actor per UAV instead of one shared actor (the agent id is an input either way)."""
    reward_scale: float = 1.0
    """The team reward is multiplied by this before it enters any loss (value normalisation's simplest
    form: it sets the scale of Q against the entropy bonus; not in the paper, which trains on r)."""
    obs_frame: str = "body"
    """Network input featurisation (nn/features.py): "body" rotates the observation's world-frame
    vectors into each UAV's heading frame (ours; measured in results/learning_ablation.md), "world"
    feeds the observation as it is (the paper's setting)."""
    target_memory: bool = True
    """Append each UAV's memory of every target it has seen (last-seen position and heading,
    dead-reckoned, as the tracker policy keeps it; nn/features.py) to its network inputs (ours; the
    paper's networks see the current observation only, ``-paper`` entries turn it off). With
    individual credit it helps every learner measured (results/learning_ablation.md, 3v3 at 1M steps,
    the same seeds with and without): FMASAC 0.670 -> 0.750 (seeds 0 1), MAPPO 0.664 -> 0.734 (seeds
    0-4); with team
    credit it did not help (FMASAC 0.087 against 0.263 at 300k steps, seed 0). It needs the tracking
    environment's layout: an opaque observation gets no memory."""
    credit: str = "individual"
    """Whose reward trains each UAV: "individual" (ours), the UAV's own reward terms (tracking,
    collision, boundary) plus an equal share of the SER term; "team", the team reward for every UAV
    (the paper's). The team reward is their sum, so what leaves a UAV's learning signal is the other
    UAVs' terms, which its own action barely moves: MAPPO 0.310 -> 0.591 at 300k steps, FMASAC 0.498
    -> 0.679 at 1M (results/learning_ablation.md). Each learner's file says how it uses it."""
    encoder: str = "sets"
    """How the recurrent networks read their input (nn/sets.py): "sets" (ours), one shared encoder per
    target and per neighbour, pooled, so that slot order does not matter and no weight depends on the
    swarm's size; "slots" (the paper's, and ``-paper``), one Linear layer over the flat input, each
    target and neighbour slot with weights of its own. Measured in results/learning_ablation.md on top
    of target memory, 3v3 held-out success: FMASAC 0.593 -> 0.814 at 300k steps (seeds 0 1 against
    0-3), 0.750 -> 0.833 at 1M (seeds 0 1 against 0); MAPPO 0.674 -> 0.817 at 300k and 0.734 -> 0.795
    at 1M (seeds 0-4). An update costs about twice as much."""
    state_encoder: str = "flat"
    """How the centralised networks read the swarm: "flat" (the paper's, and the default of every learner
    but MASAC, whose config changes it), networks over the flat global state (FMASAC's mixer, MAPPO's
    value, MADDPG's critic) or over every UAV's observations side by side (MASAC's critic), whose size
    fixes n and m and whose per-UAV critics find their own UAV's part by its one-hot id; "sets" (ours,
    nn/sets.py and each learner's file), each UAV's view with the other UAVs and the targets as sets of
    tokens, pooled, so that with ``encoder=sets`` the whole learner has no weight that depends on the
    swarm's size (a fine-tuned run on another size keeps them too). Measured against "flat" on MASAC and
    MADDPG (docs/learning.md)."""
    per_step_gru: bool = False
    """Unroll training episodes with a plain per-step GRUCell loop instead of the fused GRU (same
    numbers, slower: the reference `swarmtrack bench` times the fused one against)."""

    BOUNDS: ClassVar[dict[str, Bound]] = {
        "gamma": between(0, 1), "actor_lr": above(0), "critic_lr": above(0), "hidden_dim": at_least(1),
        "grad_clip": above(0), "reward_scale": above(0), "obs_frame": one_of(FRAMES), "credit": one_of(CREDITS),
        "encoder": one_of(ENCODERS), "state_encoder": one_of(STATE_ENCODERS),
    }
    """Each field's allowed values beyond its type; a learner's config adds its own fields' (``settings.py``)."""

    def __post_init__(self) -> None:
        check_fields(self)  # every field of the learner's config, by its declared type and its bound


def gradient_step(optimizer: torch.optim.Optimizer, loss: torch.Tensor, parameters, clip: float) -> torch.Tensor:
    """zero_grad, backward, clip the gradient norm, step; returns the norm before clipping."""
    parameters = list(parameters)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    norm = torch.nn.utils.clip_grad_norm_(parameters, clip)
    optimizer.step()
    return norm


class Learner(abc.ABC):
    """The contract the training loop (train/loop.py) relies on; every learner of the registry implements
    it, most through `RecurrentLearner` below.

    ``networks`` (name -> module) are what checkpoints save and fine-tuning copies, ``"actor"`` among
    them; ``off_policy`` says whether ``update`` gets minibatches from a replay buffer of episodes or
    the episodes just collected."""

    name: str
    off_policy: bool = True
    networks: dict[str, torch.nn.Module]
    updates: int = 0  # gradient updates made (each learner counts its own)

    @abc.abstractmethod
    def policy(self, deterministic: bool, seed: int = 0) -> RecurrentPolicy:
        """A decentralised policy acting with the current actor."""

    @abc.abstractmethod
    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        """One update from a batch of whole episodes; named losses and statistics."""

    def on_episodes(self, episodes_done: int) -> None:  # noqa: B027 (optional: most learners have none)
        """Schedules counted in training episodes (target copies); nothing by default."""

    @abc.abstractmethod
    def state_dict(self) -> dict[str, Any]:
        """Everything a resume needs: tensors and plain values only."""

    @abc.abstractmethod
    def load_state_dict(self, state: dict[str, Any]) -> None: ...


class RecurrentPolicy:
    """Decentralised acting with a GRU actor: each UAV's action depends on its own history only.

    Implements the ``swarmtrack.policies.Policy`` interface, so trained and untrained policies are
    evaluated and rendered by the same code.
    """

    privileged = False

    def __init__(self, actor: RecurrentAgentNet, spec: EnvSpec, deterministic: bool, featurise: Featuriser,
                 seed: int = 0, name: str = "trained"):
        self.actor, self.spec, self.deterministic, self.name = actor, spec, deterministic, name
        self.featurise = featurise  # the learner's own, so that acting sees what training saw
        self.generator = torch.Generator().manual_seed(int(seed))
        self.hidden: torch.Tensor | None = None
        self.last_action: torch.Tensor | None = None
        self.feature_state: Any = None

    def reset(self, num_envs: int) -> None:
        self.hidden = self.actor.initial_state(num_envs * self.spec.n_agents)
        self.last_action = torch.full((num_envs, self.spec.n_agents), -1, dtype=torch.long)
        self.feature_state = self.featurise.initial_state(num_envs)

    @torch.no_grad()
    def act(self, obs: np.ndarray, world: dict[str, Any] | None = None) -> np.ndarray:
        features, self.feature_state = self.featurise.step(torch.as_tensor(obs), self.feature_state)
        x = agent_inputs(features, self.last_action, self.spec.n_actions)  # [B, n, in]
        logits, self.hidden = self.actor(x.unsqueeze(1), self.hidden)
        logits = logits[:, 0]  # [B, n, N_a]
        if self.deterministic:
            action = logits.argmax(-1)
        else:
            probs = F.softmax(logits, -1).reshape(-1, self.spec.n_actions)
            action = torch.multinomial(probs, 1, generator=self.generator).reshape(logits.shape[:-1])
        self.last_action = action
        return action.numpy()


class RecurrentLearner(Learner):
    """Acting with a recurrent actor, the pymarl-style inputs, and checkpoints of ``networks`` and
    ``optimizers`` plus whatever ``extra_state`` adds (tensors and plain values only)."""

    optimizers: dict[str, torch.optim.Optimizer]

    def init_actor(self, spec: EnvSpec, cfg: Any) -> EnvSpec:
        """The featurisation and the recurrent actor(s), built first from the seed; returns the sizes the
        networks see (``EnvSpec.for_networks``), for the critics built next."""
        self.spec, self.cfg = spec, cfg
        self.features = spec.featuriser(cfg.obs_frame, cfg.target_memory)
        sizes = spec.for_networks(self.features)
        self.actor = ActorSet(sizes, cfg.hidden_dim, cfg.separate_actors, cfg.per_step_gru, sizes.make_encoder(cfg))
        return sizes

    def init_actor_critic(self, spec: EnvSpec, cfg: Any,
                          make_critics: Callable[[EnvSpec], dict[str, torch.nn.Module]]) -> None:
        """The recurrent actor(s), then the critic networks ``make_critics()`` builds (all trained by one
        optimiser; built after the actor, so a seed gives the same weights as before this helper) from
        the sizes the networks see (``EnvSpec.for_networks``), a
        frozen target copy of each, and the two Adam optimisers. Call after torch.manual_seed(seed)."""
        sizes = self.init_actor(spec, cfg)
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
