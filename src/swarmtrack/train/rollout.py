"""Collect whole episodes on the batched core with a learner's stochastic policy."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..env.core import VectorTrackingEnv, reward_shares
from ..env.metrics import EpisodeRecorder


def collect_episodes(env: VectorTrackingEnv, policy: Any, kappa: np.ndarray,
                     pair_weight: float = 1.0) -> tuple[dict[str, np.ndarray], Any]:
    """Run env.num_envs episodes to their time limit. Returns (episodes for the buffer, their metrics).

    The buffer holds rewards with kappa * ser included (what the learner optimises), and the SER term and
    kappa apart (for relabelling); the metrics' returns leave it out (kappa = 0, as the paper reports them).
    ``agent_reward`` [B, T, n] splits the team reward into each UAV's own terms (tracking + collision +
    boundary) plus an equal share of kappa * ser; it sums to ``reward`` over the UAVs.
    ``pair_weight`` multiplies the collision terms in both (``train.reward_pair_weight``); the metrics
    keep the environment's own reward.
    """
    B, T, n = env.num_envs, env.config.episode_limit, env.n_uavs
    obs, _ = env.reset(options={"kappa": kappa})
    policy.reset(B)
    out = {"obs": np.empty((B, T + 1, n, env.obs_dim), dtype=np.float32),
           "state": np.empty((B, T + 1, env.state_dim), dtype=np.float32),
           "actions": np.empty((B, T, n), dtype=np.int64), "reward": np.empty((B, T), dtype=np.float32),
           "ser": np.empty((B, T), dtype=np.float32), "kappa": np.broadcast_to(kappa, (B,)).astype(np.float32),
           "agent_reward": np.empty((B, T, n), dtype=np.float32)}
    recorder = EpisodeRecorder(env.config)
    recorder.start(env)
    for t in range(T):
        out["obs"][:, t] = obs
        out["state"][:, t] = env.state()
        actions = policy.act(obs)
        obs, reward, _, _, info = env.step(actions)
        extra_penalty = (pair_weight - 1.0) * info["collision"]  # [B, n]; zero at the default weight
        out["actions"][:, t] = actions
        out["reward"][:, t] = reward + extra_penalty.sum(axis=1)
        out["ser"][:, t] = info["ser"]
        out["agent_reward"][:, t] = reward_shares(info) + extra_penalty
        recorder.record(env, reward - info["kappa"] * info["ser"], info)
    out["obs"][:, T] = obs
    out["state"][:, T] = env.state()
    return out, recorder.summary()
