"""A TorchRL ``EnvBase`` over the batched core, for training with TorchRL or BenchMARL at its speed.

Needs ``torchrl`` (``pip install -e ".[integrations]"``). The env has ``batch_size=[B]``, one
entry per episode of the batch, and follows the multi-agent conventions of TorchRL's VMAS env: the
UAVs are one group, ``"agents"``, and every key is batch-first.

| key | shape | |
|---|---|---|
| ``("agents", "observation")`` | ``[B, n, obs_dim]`` | float32, bounded as in observations.py (or ``featuriser``'s) |
| ``("agents", "action")`` | ``[B, n]`` | int64 in ``[0, N_a)`` (categorical) |
| ``("agents", "reward")`` | ``[B, n, 1]`` | the team reward for every UAV, or each UAV's own share (``credit``) |
| ``("agents", "info", K)`` | ``[B, n]`` | K: tracking, collision, boundary (each UAV's reward terms), tracked |
| ``"state"`` | ``[B, state_dim]`` | the global state, for centralised critics and mixers |
| ``"done"``, ``"terminated"``, ``"truncated"`` | ``[B, 1]`` | episodes end by the time limit only |

``featuriser`` puts an input featurisation in place of the raw observation: any object with
``out_dim``, ``initial_state(num_envs)`` and ``step(obs [B, n, obs_dim], state) -> (features, state)``,
such as ``swarmtrack.nn.features.Featuriser`` (the body frame and target memory that swarmtrack's
learners read). Its state starts afresh at every reset, so a memory sees each episode from its start,
and it is a function of each UAV's own observations only, so acting on it stays decentralised. This
is how a library's stock networks (BenchMARL's MLPs, say) can be given the same inputs as
swarmtrack's learners (``examples/benchmarl_task.py --features learner``).

Every episode of the batch has the same length, so the batch is done (and resets) together: a
reset of only some of its episodes is refused. Seeding is the core's: ``env.set_seed(s)`` makes
episode e of env b a function of (s, b, e) only, whatever else runs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from ..errors import SwarmtrackError
from .config import EnvConfig, make_config
from .core import CREDITS, VectorTrackingEnv, reward_shares

AGENT_INFO_KEYS = ("tracking", "collision", "boundary", "tracked")


class TrackingTorchRLEnv(EnvBase):
    """``batch_size=[B]`` episodes of one swarm preset, as a TorchRL environment."""

    def __init__(self, config: EnvConfig, num_envs: int = 1, seed: int = 0, seed_domain: str = "train",
                 credit: str = "team", featuriser: Any = None):
        if credit not in CREDITS:
            raise SwarmtrackError(f"credit must be {' or '.join(map(repr, CREDITS))}, got {credit!r}")
        self.credit = credit
        self.core = VectorTrackingEnv(config, num_envs=num_envs, seed=seed, seed_domain=seed_domain)
        B, n = self.core.num_envs, config.n_uavs
        super().__init__(batch_size=torch.Size([B]), device="cpu")
        self.config, self.n_agents = config, n
        self._next_seed: int | None = None
        self.featuriser, self._features_state = featuriser, None
        agent = torch.Size([B, n])
        if featuriser is None:
            low, high = self.core.layout.bounds(config)
            observation = Bounded(torch.as_tensor(np.broadcast_to(low, (B, n, len(low))).copy()),
                                  torch.as_tensor(np.broadcast_to(high, (B, n, len(high))).copy()),
                                  shape=(B, n, len(low)), dtype=torch.float32)
        else:
            observation = Unbounded((B, n, featuriser.out_dim), dtype=torch.float32)
        self.observation_spec = Composite(
            agents=Composite(
                observation=observation,
                info=Composite({k: Unbounded(agent, dtype=torch.bool if k == "tracked" else torch.float32)
                                for k in AGENT_INFO_KEYS}, shape=agent),
                shape=agent),
            state=Unbounded((B, self.core.state_dim), dtype=torch.float32), shape=self.batch_size)
        self.action_spec = Composite(agents=Composite(action=Categorical(config.n_actions, agent), shape=agent),
                                     shape=self.batch_size)
        self.reward_spec = Composite(agents=Composite(reward=Unbounded((B, n, 1)), shape=agent),
                                     shape=self.batch_size)
        self.done_spec = Composite({k: Categorical(2, (B, 1), dtype=torch.bool)
                                    for k in ("done", "terminated", "truncated")}, shape=self.batch_size)

    def _observation(self, info: dict[str, Any] | None, reward: torch.Tensor | None = None) -> TensorDict:
        """The observation keys (and the reward, after a step) of the current state; infos of zeros at a
        reset, so that reset and step give the same keys."""
        agent = torch.Size([self.core.num_envs, self.n_agents])
        agent_info = TensorDict({k: torch.as_tensor(info[k], dtype=torch.bool if k == "tracked" else torch.float32)
                                 if info is not None else
                                 torch.zeros(agent, dtype=torch.bool if k == "tracked" else torch.float32)
                                 for k in AGENT_INFO_KEYS}, batch_size=agent)
        obs = torch.from_numpy(self.core.observe())
        if self.featuriser is not None:
            obs, self._features_state = self.featuriser.step(obs, self._features_state)
        agents = TensorDict({"observation": obs, "info": agent_info}, batch_size=agent)
        if reward is not None:
            agents["reward"] = reward
        return TensorDict({"agents": agents, "state": torch.from_numpy(self.core.state())}, batch_size=self.batch_size)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        if tensordict is not None and "_reset" in tensordict:
            mask = tensordict["_reset"]
            if mask.any() and not mask.all():
                raise SwarmtrackError("the episodes of a batch start and end together: reset all of them or none")
        self.core.reset(seed=self._next_seed)
        self._next_seed = None
        if self.featuriser is not None:
            self._features_state = self.featuriser.initial_state(self.core.num_envs)
        out = self._observation(None)
        done = torch.zeros(*self.batch_size, 1, dtype=torch.bool)
        out.update({"done": done, "terminated": done.clone(), "truncated": done.clone()})
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = tensordict["agents", "action"]
        _, reward, terminated, truncated, info = self.core.step(actions.numpy())
        B, n = self.core.num_envs, self.n_agents
        if self.credit == "team":
            shared = torch.as_tensor(reward, dtype=torch.float32).reshape(B, 1, 1).expand(B, n, 1).clone()
        else:  # each UAV's own terms, as swarmtrack's learners train by default (docs/algorithms.md, Credit)
            shared = torch.as_tensor(reward_shares(info), dtype=torch.float32).reshape(B, n, 1)
        terminated = torch.as_tensor(terminated).reshape(B, 1)
        truncated = torch.as_tensor(truncated).reshape(B, 1)
        out = self._observation(info, shared)
        out.update({"done": terminated | truncated, "terminated": terminated, "truncated": truncated})
        return out

    def _set_seed(self, seed: int | None) -> None:
        self._next_seed = seed  # applied at the next reset, which restarts the episode counters

    def state_array(self) -> np.ndarray:
        return self.core.state()


def torchrl_env(scenario: str | EnvConfig = "3v3", num_envs: int = 1, seed: int = 0, seed_domain: str = "train",
                credit: str = "team", featuriser: Any = None, **overrides: Any) -> TrackingTorchRLEnv:
    """The TorchRL env of a preset (or config) with parameter overrides."""
    return TrackingTorchRLEnv(make_config(scenario, **overrides), num_envs=num_envs, seed=seed,
                              seed_domain=seed_domain, credit=credit, featuriser=featuriser)
