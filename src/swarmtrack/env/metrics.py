"""The paper's section-6 metrics, vectorised over batches of episodes, and the reachability bound.

Inputs are whole episodes recorded step by step with the time axis first: ``tracked [T, B, n]``
(UAV i had some target within d_o after step t), ``target_tracked [T, B, m]``, rewards ``[T, B]``,
positions ``[T + 1, B, ...]`` including the start.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .config import EnvConfig


def tracking_steps(tracked: np.ndarray) -> np.ndarray:
    """[T, B, n] bool -> [B, n]: the number of steps after which each UAV had a target within d_o."""
    return tracked.sum(axis=0)


def uav_success(steps: np.ndarray, cfg: EnvConfig) -> np.ndarray:
    """A UAV succeeds with MORE than success_steps tracking steps."""
    return steps > cfg.success_steps


def tracked_targets(target_tracked: np.ndarray, cfg: EnvConfig) -> np.ndarray:
    """[T, B, m] bool -> [B]: targets that had some UAV within d_o for more than success_steps steps."""
    return (target_tracked.sum(axis=0) > cfg.success_steps).sum(axis=-1)


def reachable(uav_start: np.ndarray, target_path: np.ndarray, cfg: EnvConfig) -> np.ndarray:
    """Which UAVs could possibly succeed: [B, n] bool.

    UAV i can have more than s = success_steps tracking steps only if its first one comes at some step
    t <= T - s; then some target k is within d_o of a point the UAV can reach in t steps, so
    |p_k(t) - u_i(0)| <= v t dt + d_o. ``target_path`` is [T + 1, B, m, 2] (the start first), the
    realised paths; ``uav_start`` is [B, n, 2].
    """
    last = cfg.episode_limit - cfg.success_steps
    steps = np.arange(1, last + 1)  # [t]
    reach = cfg.uav_speed * steps * cfg.dt + cfg.obs_range  # [t]
    path = target_path[1 : last + 1]  # [t, B, m, 2]
    gap = path[:, :, None, :, :] - uav_start[None, :, :, None, :]  # [t, B, n, m, 2]
    dist = np.sqrt((gap**2).sum(axis=-1))  # [t, B, n, m]
    return (dist <= reach[:, None, None, None]).any(axis=(0, 3))


@dataclass
class EpisodeRecorder:
    """Collects what the metrics need while a batch of episodes is stepped through the core."""

    cfg: EnvConfig
    rewards: list[np.ndarray] = field(default_factory=list)
    tracked: list[np.ndarray] = field(default_factory=list)
    target_tracked: list[np.ndarray] = field(default_factory=list)
    nearest_target: list[np.ndarray] = field(default_factory=list)
    nearest_uav: list[np.ndarray] = field(default_factory=list)
    target_path: list[np.ndarray] = field(default_factory=list)
    uav_start: np.ndarray | None = None

    def start(self, env) -> None:
        self.uav_start = env.uav_xy.copy()
        self.target_path.append(env.target_xy.copy())

    def record(self, env, reward: np.ndarray, info: dict) -> None:
        self.rewards.append(reward)
        self.tracked.append(info["tracked"])
        self.target_tracked.append(info["target_tracked"])
        self.nearest_target.append(info["nearest_target_distance"])
        self.nearest_uav.append(info["nearest_uav_distance"])
        self.target_path.append(env.target_xy.copy())

    def summary(self) -> EpisodeMetrics:
        return EpisodeMetrics.from_arrays(
            self.cfg, np.stack(self.rewards), np.stack(self.tracked), np.stack(self.target_tracked),
            np.stack(self.nearest_target), np.stack(self.nearest_uav), self.uav_start,
            np.stack(self.target_path),
        )


@dataclass
class EpisodeMetrics:
    """Per-episode results of a batch of B episodes, and their means."""

    returns: np.ndarray  # [B] undiscounted team return
    uav_tracking_steps: np.ndarray  # [B, n]
    tracked_targets: np.ndarray  # [B]
    reachable: np.ndarray  # [B, n] bool
    nearest_target_distance: np.ndarray  # [T, B, n]
    nearest_uav_distance: np.ndarray  # [T, B, n] (inf when n == 1)
    success_steps: int

    @classmethod
    def from_arrays(cls, cfg, rewards, tracked, target_tracked, nearest_target, nearest_uav, uav_start,
                    target_path) -> EpisodeMetrics:
        return cls(
            returns=rewards.sum(axis=0),
            uav_tracking_steps=tracking_steps(tracked),
            tracked_targets=tracked_targets(target_tracked, cfg),
            reachable=reachable(uav_start, target_path, cfg),
            nearest_target_distance=nearest_target,
            nearest_uav_distance=nearest_uav,
            success_steps=cfg.success_steps,
        )

    def traces(self) -> dict[str, np.ndarray]:
        """The per-step distances and tracking steps behind figures 8 and 9 (float32 distances)."""
        return {"nearest_target_distance": self.nearest_target_distance.astype(np.float32),
                "nearest_uav_distance": self.nearest_uav_distance.astype(np.float32),
                "uav_tracking_steps": self.uav_tracking_steps}

    @property
    def success(self) -> np.ndarray:
        return self.uav_tracking_steps > self.success_steps

    @property
    def success_rate(self) -> float:
        return float(self.success.mean())

    @property
    def reachability_bound(self) -> float:
        return float(self.reachable.mean())

    @property
    def mean_uav_target_distance(self) -> float:
        """Mean over steps, episodes and working UAVs (a failed UAV's distances are NaN)."""
        return float(np.nanmean(self.nearest_target_distance))

    @property
    def mean_uav_uav_distance(self) -> float:
        d = self.nearest_uav_distance[~np.isnan(self.nearest_uav_distance)]
        return float(d.mean()) if d.size and np.isfinite(d).all() else float("nan")
