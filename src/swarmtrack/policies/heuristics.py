"""Policies that need no training: random, greedy (decentralised) and oracle (privileged).

Each acts for a batch: ``act(obs [B, n, D]) -> [B, n]`` ints. ``greedy`` reads nothing but each UAV's
own observation, so it is a baseline a learned policy must beat; ``oracle`` also sees every target
(``privileged``) and is the reference point for what good tracking looks like.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..env.config import EnvConfig
from ..env.core import check_seed
from ..env.observations import ObsLayout
from ..errors import SwarmtrackError
from .base import avoid_crowding, intercept_time, pursuit_heading, ring_search_heading, steer


class RandomPolicy:
    """Uniform random actions from a seeded generator."""

    name = "random"
    privileged = False

    def __init__(self, cfg: EnvConfig, seed: int = 0):
        self.cfg = cfg
        self.rng = np.random.default_rng(check_seed(seed))

    def reset(self, num_envs: int) -> None:
        pass

    def act(self, obs: np.ndarray, world: dict[str, Any] | None = None) -> np.ndarray:
        return self.rng.integers(0, self.cfg.n_actions, size=obs.shape[:2])


class GreedyPolicy:
    """Search and pursue from each UAV's own observation only.

    Pursue the nearest visible target that no visible teammate is closer to; with none, circle the map
    centre at the edge of the spawn area (where targets start), turning away from any teammate inside
    the safe distance.
    """

    name = "greedy"
    privileged = False

    def __init__(self, cfg: EnvConfig, seed: int = 0):
        self.cfg = cfg
        self.layout = ObsLayout.of(cfg)
        half_side = 0.5 * cfg.spawn_fraction * cfg.map_size
        self.search_radius = min(half_side + cfg.obs_range, 0.45 * cfg.map_size)

    def reset(self, num_envs: int) -> None:
        pass

    def act(self, obs: np.ndarray, world: dict[str, Any] | None = None) -> np.ndarray:
        cfg, lay = self.cfg, self.layout
        own = lay.own(obs).astype(np.float64)
        xy = (own[..., :2] + 1.0) * cfg.center  # [B, n, 2] metres
        heading = np.arctan2(own[..., 3], own[..., 2])  # [B, n]
        tgt = lay.targets(obs).astype(np.float64)  # [B, n, m, 5]
        seen = tgt[..., 0] > 0.5
        t_rel = tgt[..., 1:3] * cfg.obs_range  # [B, n, m, 2]
        t_heading = np.arctan2(tgt[..., 4], tgt[..., 3])
        t_dist = np.where(seen, np.sqrt((t_rel**2).sum(-1)), np.inf)  # [B, n, m]
        mates = lay.uavs(obs).astype(np.float64)  # [B, n, n-1, 6]
        mate_seen = mates[..., 0] > 0.5
        m_rel = mates[..., 1:3] * cfg.comm_range  # [B, n, n-1, 2]
        # a teammate's distance to each target I see: |t_rel - m_rel|
        mate_to_target = np.sqrt(((t_rel[..., None, :, :] - m_rel[..., :, None, :]) ** 2).sum(-1))
        claimed = (mate_seen[..., :, None] & (mate_to_target < t_dist[..., None, :])).any(axis=-2)
        free = np.where(claimed, np.inf, t_dist)
        choice = free.argmin(-1)  # [B, n]
        chosen = np.take_along_axis(free, choice[..., None], -1)[..., 0]
        pursue = np.isfinite(chosen)
        rel = np.take_along_axis(t_rel, choice[..., None, None], -2)[..., 0, :]
        th = np.take_along_axis(t_heading, choice[..., None], -1)[..., 0]
        desired = np.where(pursue, pursuit_heading(rel, th, heading, cfg),
                           ring_search_heading(xy, cfg, self.search_radius))
        return steer(heading, avoid_crowding(desired, pursue, m_rel, mate_seen, cfg), cfg)


class OraclePolicy:
    """Knows every target: assigns UAVs to targets one to one (least total distance, fixed for the
    episode; spare UAVs double up on their nearest target) and tracks with `pursuit_heading`."""

    name = "oracle"
    privileged = True

    def __init__(self, cfg: EnvConfig, seed: int = 0):
        self.cfg = cfg
        self.assignment: np.ndarray | None = None

    def reset(self, num_envs: int) -> None:
        self.assignment = None

    def _assign(self, world: dict[str, Any]) -> np.ndarray:
        cfg = self.cfg
        uav_xy, target_xy = world["uav_xy"], world["target_xy"]
        B = uav_xy.shape[0]
        rel = target_xy[:, None] - uav_xy[:, :, None]  # [B, n, m, 2]
        tau = intercept_time(rel, world["target_heading"][:, None, :], cfg)  # [B, n, m] seconds
        # A UAV must be on its target by step T - success_steps to succeed: first make as many
        # assignments as possible meet that deadline, then make them early.
        deadline = (cfg.episode_limit - cfg.success_steps) * cfg.dt
        cost = tau + 1e6 * (tau > deadline)
        out = cost.argmin(-1)  # spare UAVs (n > m) keep their quickest target
        for b in range(B):  # one Hungarian solve per episode, at its first step only
            rows, cols = linear_sum_assignment(cost[b])
            out[b, rows] = cols
        return out

    def act(self, obs: np.ndarray, world: dict[str, Any] | None = None) -> np.ndarray:
        if world is None:
            raise SwarmtrackError("the oracle policy needs the world state (it is privileged)")
        uav_xy, target_xy = world["uav_xy"], world["target_xy"]
        if self.assignment is None:
            self.assignment = self._assign(world)
        t_xy = np.take_along_axis(target_xy, self.assignment[..., None], 1)  # [B, n, 2]
        t_heading = np.take_along_axis(world["target_heading"], self.assignment, 1)
        rel = t_xy - uav_xy
        desired = pursuit_heading(rel, t_heading, world["uav_heading"], self.cfg)
        return steer(world["uav_heading"], desired, self.cfg)
