"""``pooled``: a central planner that pools every UAV's sightings and gives each target one UAV.

A reference point between the tracker and the oracle. It sees no more of the targets than the swarm
does (only what is within some UAV's sensing range), but it shares every sighting with every UAV
whatever the distance between them, and it plans for the swarm as one: each target seen is given to
one UAV, and the UAVs left over search apart. Under the environment's reward two UAVs on one target
never pay (the pair penalty within ``safe_distance`` costs the team more than the second UAV's
tracking earns), so with ``share=False`` (the default) it shows how far a swarm gets that never puts
two UAVs on one target: its success rate is, up to the last steps' handovers, its distinct targets
over n. ``share=True`` lets a UAV left without a target of its own follow the nearest known one, as
the learned policies trained without the pair penalty do.

Not deployable under the communication model: it reads every row of the observation at once
(``privileged``), though never the world state.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..env.config import EnvConfig
from ..env.observations import ObsLayout
from .base import avoid_crowding, intercept_time, pursuit_heading, require_batch, ring_search_heading, steer
from .tracker import NEVER, SEARCH_SCALE, TrackerPolicy, _mirror, best_search_bearing

UNREACHABLE = 1e6  # cost of an assignment whose target cannot be reached in time


class PooledPolicy:
    """Pooled memory, one UAV per target (least total intercept time), and a partitioned search.

    Memory: one estimate per target for the whole swarm: where some UAV last saw it, dead-reckoned
    along its heading at ``target_speed`` since (mirrored at the walls), and the steps since.

    Assignment: a target seen within ``give_up_steps`` is known. A UAV keeps its target while it stays
    known. Free UAVs and known targets nobody holds are matched one to one each step
    (``linear_sum_assignment`` on the intercept time to the estimate).

    Search: hypothetical targets drawn from the start distribution (the tracker's particles) are ruled
    out where any UAV has had them in sensing range. Each one left counts for the searching UAV
    nearest to it only, so the searchers split what is left between them instead of all heading for
    the same bearing; each heads for the bearing bin worth most to it, and circles the centre when it
    has none left. A searcher turns away from a teammate it sees inside the safe distance.
    """

    name = "pooled"
    privileged = True

    def __init__(self, cfg: EnvConfig, seed: int = 0, give_up_steps: int = 20, share: bool = False,
                 particles: int = 512, search_scale: float = SEARCH_SCALE):
        self.cfg = cfg
        self.layout = ObsLayout.of(cfg)
        self.give_up_steps = give_up_steps
        self.share = share
        self.search_scale = search_scale  # metres: a hypothetical target this much nearer counts e times more
        half_side = 0.5 * cfg.spawn_fraction * cfg.map_size
        self.search_radius = min(half_side + cfg.obs_range, 0.45 * cfg.map_size)
        # the same hypothetical target paths as the tracker, drawn from the same seed
        self.paths = TrackerPolicy(cfg, seed=seed, particles=particles).paths
        self.reset(1)

    def reset(self, num_envs: int) -> None:
        n, m, P = self.cfg.n_uavs, self.cfg.n_targets, self.paths.shape[1]
        self.est_xy = np.zeros((num_envs, m, 2))
        self.est_heading = np.zeros((num_envs, m))
        self.unseen = np.full((num_envs, m), NEVER, dtype=np.int64)
        self.assigned = np.full((num_envs, n), -1, dtype=np.int64)  # target slot, -1 for none
        self.alive = np.ones((num_envs, P), dtype=bool)
        self.t = 0

    def _remember(self, xy: np.ndarray, tgt: np.ndarray) -> np.ndarray:
        """Update the pooled memory from this step's sightings; [B, m] whether each target is seen now."""
        cfg = self.cfg
        seen = tgt[..., 0] > 0.5  # [B, n, m]
        step = cfg.target_speed * cfg.dt * np.stack([np.cos(self.est_heading), np.sin(self.est_heading)], -1)
        self.est_xy, self.est_heading = _mirror(self.est_xy + step, self.est_heading, cfg.map_size)
        seen_any = seen.any(1)
        who = seen.argmax(1)  # [B, m]: a UAV that sees the target (every one sees it exactly)
        sight = np.take_along_axis(tgt, who[:, None, :, None], 1)[:, 0]  # [B, m, 5]
        spotter = np.take_along_axis(xy, who[..., None], 1)  # [B, m, 2]
        self.est_xy = np.where(seen_any[..., None], spotter + sight[..., 1:3] * cfg.obs_range, self.est_xy)
        self.est_heading = np.where(seen_any, np.arctan2(sight[..., 4], sight[..., 3]), self.est_heading)
        self.unseen = np.where(seen_any, 0, np.minimum(self.unseen + 1, NEVER))
        return seen_any

    def _assign(self, tau: np.ndarray, known: np.ndarray) -> None:
        """Keep each UAV's known target; match the free UAVs to the free known targets one to one."""
        held = np.take_along_axis(known, np.maximum(self.assigned, 0), 1) & (self.assigned >= 0)
        self.assigned = np.where(held, self.assigned, -1)
        deadline = (self.cfg.episode_limit - self.cfg.success_steps) * self.cfg.dt
        for b in range(tau.shape[0]):
            free_uavs = np.flatnonzero(self.assigned[b] < 0)
            taken = self.assigned[b][self.assigned[b] >= 0]
            free_targets = np.setdiff1d(np.flatnonzero(known[b]), taken)
            if free_uavs.size == 0 or free_targets.size == 0:
                continue
            cost = tau[b][np.ix_(free_uavs, free_targets)]
            # past the deadline a UAV can no longer succeed on a newly found target, but it still tracks
            if self.t * self.cfg.dt + cost.min() <= deadline:
                cost = cost + UNREACHABLE * (self.t * self.cfg.dt + cost > deadline)
            rows, cols = linear_sum_assignment(cost)
            self.assigned[b, free_uavs[rows]] = free_targets[cols]

    def _search(self, xy: np.ndarray, searching: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(heading [B, n], whether the UAV has any hypothetical target of its own [B, n])."""
        cfg = self.cfg
        p = self.paths[min(self.t, cfg.episode_limit)]  # [P, 2]
        dx, dy = p[:, 0] - xy[..., 0, None], p[:, 1] - xy[..., 1, None]  # [B, n, P]
        d2 = dx * dx + dy * dy
        self.alive &= ~(d2 <= cfg.obs_range**2).any(1)  # ruled out by any UAV
        owner = np.where(searching[..., None], d2, np.inf).argmin(1)  # [B, P] the nearest searcher
        mine = self.alive[:, None, :] & (owner[:, None, :] == np.arange(cfg.n_uavs)[None, :, None])
        weight = np.where(mine, np.exp(-np.sqrt(d2) / self.search_scale), 0.0)
        return best_search_bearing(dx, dy, weight), mine.any(-1)

    def act(self, obs: np.ndarray, world: dict[str, Any] | None = None) -> np.ndarray:
        cfg, lay = self.cfg, self.layout
        require_batch(obs, self.assigned.shape)
        own = lay.own(obs).astype(np.float64)
        xy = (own[..., :2] + 1.0) * cfg.center  # [B, n, 2] metres
        heading = np.arctan2(own[..., 3], own[..., 2])
        self._remember(xy, lay.targets(obs).astype(np.float64))
        known = self.unseen < self.give_up_steps  # [B, m]
        rel = self.est_xy[:, None] - xy[:, :, None]  # [B, n, m, 2]
        tau = intercept_time(rel, self.est_heading[:, None, :], cfg)  # [B, n, m] seconds
        self._assign(tau, known)

        goal = self.assigned
        pursue = goal >= 0
        if self.share:  # a UAV with no target of its own follows the quickest known one
            spare = np.where(known[:, None, :], tau, np.inf).argmin(-1)
            goal = np.where(pursue | ~known.any(-1, keepdims=True), goal, spare)
            pursue = goal >= 0
        goal = np.maximum(goal, 0)
        g_rel = np.take_along_axis(rel, goal[..., None, None], 2)[:, :, 0]
        g_heading = np.take_along_axis(self.est_heading, goal, 1)
        search, any_left = self._search(xy, ~pursue)
        search = np.where(any_left, search, ring_search_heading(xy, cfg, self.search_radius))
        self.t += 1

        mates = lay.uavs(obs).astype(np.float64)
        desired = np.where(pursue, pursuit_heading(g_rel, g_heading, heading, cfg), search)
        desired = avoid_crowding(desired, pursue, mates[..., 1:3] * cfg.comm_range, mates[..., 0] > 0.5, cfg)
        return steer(heading, desired, cfg)

