"""PettingZoo ParallelEnv for cooperative multi-target tracking by a UAV swarm.

| | |
|---|---|
| agents | ``uav_0`` ... ``uav_{n-1}`` (n = ``n_uavs``, 3 in the default ``3v3`` preset) |
| actions | ``Discrete(n_actions)``: heading rates evenly spread over [-a_max, a_max]; the middle goes straight |
| observations | ``Box(obs_dim,)`` float32, the layout of ``swarmtrack.env.observations`` |
| reward | the shared team reward, the same for every agent (fully cooperative) |
| episode | truncated after ``episode_limit`` steps; never terminated |
| infos | per agent: ``tracking``, ``collision``, ``boundary`` (floats), ``tracked`` (bool), and the shared ``ser``, ``kappa``; ``reset`` gives the same keys with neutral values (0, False, and the episode's kappa) |
| state | ``state()`` float32 in ``state_space`` (a Box), the global state for centralised critics |
| arguments | ``scenario`` (a preset name of ``SCENARIOS`` or an ``EnvConfig``), ``render_mode`` (None, "rgb_array", "human"), any ``EnvConfig`` field by name, and ``max_cycles`` (PettingZoo's name for ``episode_limit``) |

It is a thin adapter over the batched core with one env: the numbers are the core's, step for step.

Reset options (each optional): ``uav_xy`` (n, 2), ``uav_heading`` (n,), ``target_xy`` (m, 2),
``target_heading`` (m,), ``kappa`` (the SER weight, 0 by default). Unknown option names are ignored
with a warning (PettingZoo's API test passes arbitrary options); bad values raise ValueError.

Version history: v0 (swarmtrack 0.1.0), first release.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from ..errors import SwarmtrackError
from .config import EnvConfig, make_config
from .core import RESET_OPTIONS, EpisodeOverError, VectorTrackingEnv

RENDER_MODES = ("rgb_array", "human")


def _action_value(agent: str, value: Any, n_actions: int) -> int:
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        action = int(value)
    else:
        arr = np.asarray(value)
        if arr.shape != ():
            raise SwarmtrackError(f"action for {agent} must be a single integer, got shape {arr.shape}")
        if arr.dtype.kind == "f" and np.isnan(arr):
            raise SwarmtrackError(f"action for {agent} is NaN")
        if arr.dtype.kind not in "iu":
            raise SwarmtrackError(f"action for {agent} must be an integer, got {value!r}")
        action = int(arr)
    if not 0 <= action < n_actions:
        raise SwarmtrackError(f"action for {agent} must be in [0, {n_actions}), got {action}")
    return action


class TrackingParallelEnv(ParallelEnv):
    metadata = {"name": "swarmtrack_tracking_v0", "render_modes": list(RENDER_MODES), "render_fps": 10,
                "is_parallelizable": True}

    def __init__(self, config: EnvConfig, render_mode: str | None = None):
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise SwarmtrackError(f"render_mode must be None or one of {', '.join(RENDER_MODES)}, got {render_mode!r}")
        self.config = config
        self.render_mode = render_mode
        self.core = VectorTrackingEnv(config, num_envs=1, seed=0)
        self.possible_agents = [f"uav_{i}" for i in range(config.n_uavs)]
        self._index = {agent: i for i, agent in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        low, high = self.core.layout.bounds(config)
        self.observation_spaces = {a: spaces.Box(low, high, dtype=np.float32) for a in self.possible_agents}
        self.action_spaces = {a: spaces.Discrete(config.n_actions) for a in self.possible_agents}
        # the global state's values are positions and velocities scaled to about [-1, 1], headings as
        # cos/sin and the time fraction; its exact bounds are not tabulated, so the Box is loose
        self.state_space = spaces.Box(-np.inf, np.inf, shape=(self.core.state_dim,), dtype=np.float32)
        self._seeded = False
        self._history: list[dict[str, Any]] = []
        self._figure = None

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]  # the same object every call, as the API test wants

    def action_space(self, agent: str) -> spaces.Discrete:
        return self.action_spaces[agent]

    @property
    def num_agents(self) -> int:
        return len(self.agents)

    @property
    def max_num_agents(self) -> int:
        return len(self.possible_agents)

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            warnings.warn(f"ignoring unknown reset options {unknown}", stacklevel=2)
            options = {k: v for k, v in options.items() if k in RESET_OPTIONS}
        if seed is None and not self._seeded:
            seed = int(np.random.SeedSequence().generate_state(1, dtype=np.uint64)[0])
        obs, _ = self.core.reset(seed=seed, options=options)
        self._seeded = True
        self.agents = self.possible_agents[:]
        self._history = [self.snapshot()]
        kappa = float(self.core.kappa[0])
        neutral = {"tracking": 0.0, "collision": 0.0, "boundary": 0.0, "tracked": False, "ser": 0.0, "kappa": kappa}
        return self._obs_dict(obs), {agent: dict(neutral) for agent in self.agents}

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise EpisodeOverError("the episode is over (or was never started): call reset() first")
        unknown = [a for a in actions if a not in self._index]
        if unknown:
            raise SwarmtrackError(f"unknown agent {unknown[0]!r}; agents are {', '.join(self.agents)}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise SwarmtrackError(f"no action for agent {missing[0]!r}")
        joint = np.array([[_action_value(a, actions[a], self.config.n_actions) for a in self.possible_agents]], dtype=np.int64)
        obs, reward, terminated, truncated, info = self.core.step(joint)
        r = float(reward[0])
        done = bool(truncated[0])
        tracking, collision, boundary = info["tracking"][0], info["collision"][0], info["boundary"][0]
        ser, kappa = float(info["ser"][0]), float(info["kappa"][0])
        infos = {
            a: {"tracking": float(tracking[i]), "collision": float(collision[i]), "boundary": float(boundary[i]),
                "tracked": bool(tracking[i] > 0.0), "ser": ser, "kappa": kappa}
            for i, a in enumerate(self.possible_agents)
        }
        rewards = dict.fromkeys(self.possible_agents, r)
        terminations = dict.fromkeys(self.possible_agents, False)
        truncations = dict.fromkeys(self.possible_agents, done)
        observations = self._obs_dict(obs)
        if self.render_mode is not None:
            self._history.append(self.snapshot())
        if done:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def _obs_dict(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return {a: obs[0, i] for i, a in enumerate(self.possible_agents)}

    def snapshot(self) -> dict[str, Any]:
        """Raw numpy state: uav_xy (n, 2), uav_heading (n,), target_xy (m, 2), target_heading (m,), t."""
        snap = self.core.snapshot()
        return {k: (v[0] if isinstance(v, np.ndarray) else v) for k, v in snap.items()}

    def state(self) -> np.ndarray:
        """The global state (for centralised critics and mixers)."""
        return self.core.state()[0]

    def render(self, mode: str | None = None):
        """The last frame (``rgb_array``) or a window (``human``); ``mode`` is accepted and ignored for
        callers of the old Gym API (RLlib passes it): the env's ``render_mode`` decides."""
        if self.render_mode is None:
            warnings.warn("render() called without a render_mode", stacklevel=2)
            return None
        from .render import render_frame

        frame = render_frame(self.config, self._history)
        if self.render_mode == "rgb_array":
            return frame
        import matplotlib.pyplot as plt

        if self._figure is None:
            self._figure = plt.figure("swarmtrack")
        plt.figure(self._figure.number)
        plt.clf()
        plt.imshow(frame)
        plt.axis("off")
        plt.pause(0.001)
        return None

    def close(self) -> None:
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = None


def parallel_env(scenario: str | EnvConfig = "3v3", render_mode: str | None = None,
                 **overrides: Any) -> TrackingParallelEnv:
    """The PettingZoo ParallelEnv for a named preset (or a config) with parameter overrides
    (``max_cycles``, PettingZoo's name, sets ``episode_limit``)."""
    if "max_cycles" in overrides:
        cycles = overrides.pop("max_cycles")
        if "episode_limit" in overrides and overrides["episode_limit"] != cycles:
            raise SwarmtrackError(f"max_cycles={cycles!r} and episode_limit={overrides['episode_limit']!r} disagree")
        overrides["episode_limit"] = cycles
    return TrackingParallelEnv(make_config(scenario, **overrides), render_mode=render_mode)


def aec_env(scenario: str | EnvConfig = "3v3", render_mode: str | None = None, **overrides: Any):
    """The same environment as a PettingZoo AEC env (agents act in turn; PettingZoo's standard
    conversion of the ParallelEnv)."""
    return parallel_to_aec(parallel_env(scenario, render_mode=render_mode, **overrides))
