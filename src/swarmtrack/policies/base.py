"""The interface every policy has, learned or not, and steering helpers shared by the heuristics.

A policy acts for a whole batch at once: ``act(obs [B, n, D]) -> actions [B, n]`` (ints), after
``reset(num_envs)`` at the start of each batch of episodes. A decentralised policy sees only the
observations; one that declares ``privileged = True`` (the oracle) is also handed the raw world
state (``VectorTrackingEnv.snapshot()``) and is a reference point, not a deployable policy.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

from ..env.config import EnvConfig
from ..env.core import wrap_angle
from ..env.kernels import heading_rate
from ..errors import SwarmtrackError


class Policy(Protocol):
    name: str
    privileged: bool

    def reset(self, num_envs: int) -> None: ...

    def act(self, obs: np.ndarray, world: dict[str, Any] | None = None) -> np.ndarray: ...


def require_batch(obs: np.ndarray, expected: tuple[int, ...]) -> None:
    """Refuse, in one line, observations for another (envs, UAVs) than a stateful policy was reset for."""
    if obs.shape[:2] != tuple(expected):
        raise SwarmtrackError(f"observations for {obs.shape[:2]} (envs, UAVs); reset({obs.shape[0]}) first")


def heading_rates(cfg: EnvConfig) -> np.ndarray:
    """[N_a]: the heading rate of each action (model step 1), from the kernel that steps the UAVs."""
    return heading_rate(np.arange(cfg.n_actions), cfg.n_actions, cfg.max_turn_rate)


def steer(heading: np.ndarray, desired: np.ndarray, cfg: EnvConfig) -> np.ndarray:
    """The action whose turn over one step brings `heading` closest to `desired` (same shapes)."""
    turn = wrap_angle(desired - heading)[..., None]  # [..., 1]
    options = heading_rates(cfg) * cfg.dt  # [N_a]
    return np.abs(options - turn).argmin(axis=-1)


def pursuit_heading(rel: np.ndarray, target_heading: np.ndarray, heading: np.ndarray, cfg: EnvConfig,
                    gain: float = 0.2, switch_offset: float = 50.0) -> np.ndarray:
    """A heading that catches a slower target and then stays on it despite the turn-rate limit.

    ``rel`` [..., 2] is the target's position minus the UAV's; ``target_heading`` and the UAV's
    ``heading`` are [...]. The wanted UAV velocity is the target's plus ``gain * rel`` (closing on
    the target in its own frame). When that is slower than the UAV's fixed speed, the UAV cannot
    hover, so it flies that velocity plus the excess across it, weaving from side to side: it keeps
    its current side until it is ``switch_offset`` metres past the line of the wanted velocity.
    A U-turn would take 6 s at 60 m/s and pi/6 rad/s and carry it out of sensing range; the weave
    holds a 40 m/s target within about 100-150 m (measured in tests/test_policies.py).
    """
    v, vt = cfg.uav_speed, cfg.target_speed
    target_dir = np.stack([np.cos(target_heading), np.sin(target_heading)], axis=-1)  # [..., 2]
    wanted = vt * target_dir + gain * rel
    speed = np.sqrt((wanted**2).sum(-1))
    unit = wanted / np.maximum(speed, 1e-9)[..., None]
    across = np.stack([-unit[..., 1], unit[..., 0]], axis=-1)
    offset = -(rel * across).sum(-1)  # the UAV's side of the wanted line, in metres
    side = np.sign(np.cos(heading) * across[..., 0] + np.sin(heading) * across[..., 1])
    side = np.where(side == 0, 1.0, side)
    side = np.where(offset * side > switch_offset, -side, side)
    excess = np.arccos(np.clip(speed / v, 0.0, 1.0))  # 0 when the UAV must fly flat out to keep up
    return np.arctan2(unit[..., 1], unit[..., 0]) + side * excess


def avoid_crowding(desired: np.ndarray, busy: np.ndarray, mate_rel: np.ndarray, mate_seen: np.ndarray,
                   cfg: EnvConfig) -> np.ndarray:
    """``desired`` [B, n], except that a UAV not ``busy`` (pursuing) with a teammate it sees inside the safe
    distance turns straight away from the nearest one; ``mate_rel`` [B, n, n-1, 2] is teammate minus self."""
    if cfg.n_uavs == 1:
        return desired
    dist = np.where(mate_seen, np.sqrt((mate_rel**2).sum(-1)), np.inf)
    nearest = dist.argmin(-1)
    crowd = ~busy & (np.take_along_axis(dist, nearest[..., None], -1)[..., 0] < cfg.safe_distance)
    away = -np.take_along_axis(mate_rel, nearest[..., None, None], -2)[..., 0, :]
    return np.where(crowd, np.arctan2(away[..., 1], away[..., 0]), desired)


def intercept_time(rel: np.ndarray, target_heading: np.ndarray, cfg: EnvConfig) -> np.ndarray:
    """Seconds until a UAV flying straight at full speed can meet a target holding its heading.

    Smallest tau >= 0 with |rel + v_T tau u_T| = v tau; ``rel`` [..., 2] is target minus UAV.
    """
    v, vt = cfg.uav_speed, cfg.target_speed
    u = np.stack([np.cos(target_heading), np.sin(target_heading)], axis=-1)
    dist2 = (rel**2).sum(-1)
    b = vt * (rel * u).sum(-1)
    a = v * v - vt * vt
    if a <= 0:  # a target at least as fast as the UAV: only a head-on meeting
        return np.where(b < 0, dist2 / np.maximum(-2 * b, 1e-9), np.inf)
    return (b + np.sqrt(b * b + a * dist2)) / a


def ring_search_heading(xy: np.ndarray, cfg: EnvConfig, radius: float) -> np.ndarray:
    """Circle the map centre at about `radius`, spiralling towards that ring from inside or outside."""
    rel = xy - cfg.center
    r = np.sqrt((rel**2).sum(-1))
    bearing = np.arctan2(rel[..., 1], rel[..., 0])
    drift = np.clip((r - radius) / max(radius, 1.0), -1.0, 1.0) * (math.pi / 3)
    return bearing + math.pi / 2 + drift
