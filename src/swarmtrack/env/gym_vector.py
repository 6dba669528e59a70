"""A ``gymnasium.vector.VectorEnv`` face of the batched core, for libraries that take Gymnasium vector envs.

Each of the ``num_envs`` sub-environments is a whole swarm seen as one agent: its observation is the
stack of every UAV's observation ``[n, obs_dim]``, its action one heading-rate choice per UAV
(``MultiDiscrete([N_a] * n)``), its reward the team reward. The spaces:

| | single | batched (``[B, ...]``) |
|---|---|---|
| observation | ``Box(n, obs_dim)`` float32 | ``Box(B, n, obs_dim)`` |
| action | ``MultiDiscrete([N_a] * n)`` | ``MultiDiscrete`` of shape ``(B, n)`` |

``infos`` are the core's per-step arrays (``tracking``, ``collision``, ``boundary``, ``tracked`` [B, n],
``ser``, ``kappa`` [B], ...), with ``reset`` giving the same keys with neutral values.

Autoreset follows Gymnasium's default ``NEXT_STEP`` mode: the step after an episode ends resets it and
returns the first observation of the next one, with reward 0 and neither terminated nor truncated (the
action given to that step is ignored). Every episode of the batch has the same length, so the batch
stays in lockstep and resets together; seeding is the core's (episode e of env b is a function of
(seed, domain, b, e) only).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .config import EnvConfig, make_config
from .core import VectorTrackingEnv

INFO_KEYS_BY_AGENT = ("tracking", "collision", "boundary", "nearest_target_distance", "nearest_uav_distance")


class TrackingVectorEnv(VectorEnv):
    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, config: EnvConfig, num_envs: int = 1, seed: int = 0, seed_domain: str = "train"):
        self.core = VectorTrackingEnv(config, num_envs=num_envs, seed=seed, seed_domain=seed_domain)
        self.config, self.num_envs = config, self.core.num_envs
        n = config.n_uavs
        low, high = self.core.layout.bounds(config)
        self.single_observation_space = spaces.Box(np.broadcast_to(low, (n, len(low))).copy(),
                                                   np.broadcast_to(high, (n, len(high))).copy(), dtype=np.float32)
        self.single_action_space = spaces.MultiDiscrete(np.full(n, config.n_actions))
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._autoreset = False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, _ = self.core.reset(seed=seed, options=options)
        self._autoreset = False
        return obs, self._neutral_info()

    def step(self, actions):
        if self._autoreset:  # NEXT_STEP: this step starts the next episodes
            obs, info = self.reset()
            B = self.num_envs
            return obs, np.zeros(B), np.zeros(B, dtype=np.bool_), np.zeros(B, dtype=np.bool_), info
        obs, reward, terminated, truncated, info = self.core.step(np.asarray(actions))
        self._autoreset = bool(np.any(terminated | truncated))
        return obs, reward, terminated, truncated, info

    def _neutral_info(self) -> dict[str, Any]:
        B, n, m = self.num_envs, self.config.n_uavs, self.config.n_targets
        info: dict[str, Any] = {k: np.zeros((B, n)) for k in INFO_KEYS_BY_AGENT}
        info.update(tracked=np.zeros((B, n), dtype=np.bool_), target_tracked=np.zeros((B, m), dtype=np.bool_),
                    ser=np.zeros(B), kappa=self.core.kappa.copy(), t=0)
        return info

    def state(self) -> np.ndarray:
        """The global state of every sub-environment, [B, state_dim] (for centralised critics)."""
        return self.core.state()

    def close(self, **kwargs: Any) -> None:
        self.closed = True


def gym_vector_env(scenario: str | EnvConfig = "3v3", num_envs: int = 1, seed: int = 0, seed_domain: str = "train",
                   **overrides: Any) -> TrackingVectorEnv:
    """The Gymnasium vector env of a preset (or config) with parameter overrides."""
    return TrackingVectorEnv(make_config(scenario, **overrides), num_envs=num_envs, seed=seed, seed_domain=seed_domain)
