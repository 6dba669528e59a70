"""``tracker``: a decentralised heuristic with memory (greedy's claim rule, commitment, dead reckoning)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..env.config import EnvConfig
from ..env.observations import ObsLayout
from ..errors import SwarmtrackError
from .base import avoid_crowding, pursuit_heading, require_batch, ring_search_heading, steer

NEVER = 1 << 40  # "steps since seen" of a target slot not seen this episode
SEARCH_BINS = 16  # bearings a searching UAV chooses among
SEARCH_SCALE = 400.0  # metres: hypothetical targets this much nearer count e times more


def _mirror(xy: np.ndarray, psi: np.ndarray, L: float) -> tuple[np.ndarray, np.ndarray]:
    """Reflect positions that left [0, L]^2, and their headings, as the env does to targets."""
    x, y = xy[..., 0], xy[..., 1]
    psi = np.where((x < 0) | (x > L), math.pi - psi, psi)
    psi = np.where((y < 0) | (y > L), -psi, psi)
    x = np.where(x < 0, -x, np.where(x > L, 2 * L - x, x))
    y = np.where(y < 0, -y, np.where(y > L, 2 * L - y, y))
    return np.clip(np.stack([x, y], -1), 0.0, L), psi


def best_search_bearing(dx: np.ndarray, dy: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """[B, n]: the centre of the bearing bin (of SEARCH_BINS) holding the most weight.

    ``dx``, ``dy`` and ``weight`` are [B, n, P]: each hypothetical target's offset from each UAV and
    what it is worth to that UAV (0 for one ruled out).
    """
    bearing = np.arctan2(dy, dx)
    k = ((bearing + math.pi) * (SEARCH_BINS / (2 * math.pi))).astype(np.int64) % SEARCH_BINS
    rows = np.arange(weight.shape[0] * weight.shape[1]).reshape(weight.shape[:2])[..., None]
    score = np.bincount((rows * SEARCH_BINS + k).ravel(), weights=weight.ravel(), minlength=rows.size * SEARCH_BINS)
    best = score.reshape(*weight.shape[:2], SEARCH_BINS).argmax(-1)
    return -math.pi + (best + 0.5) * (2 * math.pi / SEARCH_BINS)


class TrackerPolicy:
    """Greedy's pursuit rule with a memory of every target, a commitment to one, and a guided search.

    Memory: each UAV remembers, per target slot k, where it last saw target k (its own position plus
    the observed dx, dy), the target's heading then and the steps since. An unseen target's estimate
    is dead-reckoned at ``target_speed`` along that heading, mirrored at the walls as targets are.

    Commitment: a UAV with none commits to the nearest target it sees that no teammate it sees is
    closer to (greedy's claim). It then pursues that target, seen or estimated, with
    ``pursuit_heading``, ignoring other targets, until the target has gone ``give_up_steps`` steps
    unseen. It keeps the commitment when a teammate comes closer to the same target (releasing
    measured worse: a UAV already tracking beats one sent back to search).

    With no commitment, and ``shadow`` on, it follows the target it saw most recently (within
    ``give_up_steps``), even one a teammate has claimed: tracking a shared target still counts for
    this UAV. It stops shadowing once it has missed too many steps to reach ``success_steps``.
    Otherwise it searches: with ``search="particles"`` it heads for the bearing with the most
    hypothetical targets it has not ruled out (paths drawn from the start distribution, the same for
    every UAV; ruled out where it, or a teammate it sees, has had them in sensing range); with
    ``"ring"`` it circles the centre as greedy does. A searching UAV turns away from a teammate
    inside the safe distance.

    Every decision uses only the UAV's own observations (this step's and, through the memory, earlier
    ones), so row i of the actions is a function of row i of the observation history.
    """

    name = "tracker"
    privileged = False

    def __init__(self, cfg: EnvConfig, seed: int = 0, give_up_steps: int = 20, search: str = "particles",
                 shadow: bool = True, particles: int = 512):
        if search not in ("particles", "ring"):
            raise SwarmtrackError(f"search must be 'particles' or 'ring', got {search!r}")
        self.cfg = cfg
        self.layout = ObsLayout.of(cfg)
        half_side = 0.5 * cfg.spawn_fraction * cfg.map_size
        self.search_radius = min(half_side + cfg.obs_range, 0.45 * cfg.map_size)
        self.give_up_steps = give_up_steps
        self.search = search
        self.shadow = shadow
        self.n_particles = particles if search == "particles" else 0
        self._draw_particles(seed)
        self.reset(1)

    def _draw_particles(self, seed: int) -> None:
        """Paths [T + 1, P] of hypothetical targets moving as targets do from the start distribution.

        They depend on no observation, so they are drawn once, for all envs and UAVs alike: a UAV's
        only particle state is which ones it has ruled out.
        """
        cfg = self.cfg
        rng = np.random.default_rng(seed)
        P, T = self.n_particles, cfg.episode_limit + 1
        side = cfg.spawn_fraction * cfg.map_size
        xy = cfg.center + side * (rng.random((P, 2)) - 0.5)
        psi = rng.uniform(-math.pi, math.pi, P)
        w = 0.0 if cfg.target_motion == "straight" else cfg.target_max_turn_rate * cfg.dt
        self.paths = np.empty((T, P, 2))
        for t in range(T):
            self.paths[t] = xy
            xy, psi = _mirror(xy + cfg.target_speed * cfg.dt * np.stack([np.cos(psi), np.sin(psi)], -1), psi,
                              cfg.map_size)
            psi = psi + rng.uniform(-w, w, P)

    def reset(self, num_envs: int) -> None:
        n, m = self.cfg.n_uavs, self.cfg.n_targets
        self.est_xy = np.zeros((num_envs, n, m, 2))  # world position estimate of each target
        self.est_heading = np.zeros((num_envs, n, m))
        self.unseen = np.full((num_envs, n, m), NEVER, dtype=np.int64)  # steps since last seen
        self.committed = np.full((num_envs, n), -1, dtype=np.int64)  # target slot, -1 for none
        self.missed = np.zeros((num_envs, n), dtype=np.int64)  # steps with no target in sight
        self.alive = np.ones((num_envs, n, self.n_particles), dtype=bool)  # particles not ruled out
        self.t = 0

    def _particle_search(self, xy: np.ndarray, m_rel: np.ndarray, mate_seen: np.ndarray) -> tuple:
        """(heading [B, n], whether any particle is left [B, n]) after ruling out what is in sight."""
        cfg = self.cfg
        p = self.paths[min(self.t, cfg.episode_limit)]
        # per-coordinate arithmetic: summing over a trailing axis of 2 is several times slower
        dx, dy = p[:, 0] - xy[..., 0, None], p[:, 1] - xy[..., 1, None]  # [B, n, P]
        d2 = dx * dx + dy * dy
        r2 = cfg.obs_range**2
        alive = self.alive & (d2 > r2)
        for s in range(m_rel.shape[-2]):  # a teammate would have seen (and claimed) a target near it
            ex, ey = dx - m_rel[..., s, 0, None], dy - m_rel[..., s, 1, None]
            alive &= ~((ex * ex + ey * ey <= r2) & mate_seen[..., s, None])
        self.alive = alive
        return best_search_bearing(dx, dy, np.where(alive, np.exp(-np.sqrt(d2) / SEARCH_SCALE), 0.0)), alive.any(-1)

    def act(self, obs: np.ndarray, world: dict[str, Any] | None = None) -> np.ndarray:
        cfg, lay = self.cfg, self.layout
        require_batch(obs, self.unseen.shape[:2])
        own = lay.own(obs).astype(np.float64)
        xy = (own[..., :2] + 1.0) * cfg.center  # [B, n, 2] metres
        heading = np.arctan2(own[..., 3], own[..., 2])
        tgt = lay.targets(obs).astype(np.float64)  # [B, n, m, 5]
        seen = tgt[..., 0] > 0.5
        t_heading = np.arctan2(tgt[..., 4], tgt[..., 3])

        # memory: move every estimate on one step, then overwrite those seen now
        step = cfg.target_speed * cfg.dt * np.stack([np.cos(self.est_heading), np.sin(self.est_heading)], -1)
        self.est_xy, self.est_heading = _mirror(self.est_xy + step, self.est_heading, cfg.map_size)
        self.est_xy = np.where(seen[..., None], xy[..., None, :] + tgt[..., 1:3] * cfg.obs_range, self.est_xy)
        self.est_heading = np.where(seen, t_heading, self.est_heading)
        self.unseen = np.where(seen, 0, np.minimum(self.unseen + 1, NEVER))
        if self.t > 0:  # the reset state is not a tracking step
            self.missed += ~seen.any(-1)
        rel = self.est_xy - xy[..., None, :]  # [B, n, m, 2] estimate minus me
        dist = np.sqrt((rel**2).sum(-1))

        mates = lay.uavs(obs).astype(np.float64)  # [B, n, n-1, 6]
        mate_seen = mates[..., 0] > 0.5
        m_rel = mates[..., 1:3] * cfg.comm_range
        # greedy's claim: some teammate I see is closer to the target than I am
        mate_to = np.sqrt(((rel[..., None, :, :] - m_rel[..., :, None, :]) ** 2).sum(-1))  # [B, n, n-1, m]
        claimed = (mate_seen[..., None] & (mate_to < dist[..., None, :])).any(-2)

        # drop a commitment lost too long, then commit afresh to the nearest free target in sight
        c = self.committed
        lost = np.take_along_axis(self.unseen, np.maximum(c, 0)[..., None], -1)[..., 0] >= self.give_up_steps
        c = np.where(lost, -1, c)
        free = np.where(seen & ~claimed, dist, np.inf)
        choice = free.argmin(-1)
        found = np.isfinite(np.take_along_axis(free, choice[..., None], -1)[..., 0])
        self.committed = c = np.where((c < 0) & found, choice, c)

        pursue, goal = c >= 0, np.maximum(c, 0)
        if self.shadow:
            recent = self.unseen.argmin(-1)
            follow = (~pursue & (np.take_along_axis(self.unseen, recent[..., None], -1)[..., 0] < self.give_up_steps)
                      & (self.missed < cfg.episode_limit - cfg.success_steps))
            goal = np.where(follow, recent, goal)
            pursue = pursue | follow
        g_rel = np.take_along_axis(rel, goal[..., None, None], -2)[..., 0, :]
        g_heading = np.take_along_axis(self.est_heading, goal[..., None], -1)[..., 0]
        search = ring_search_heading(xy, cfg, self.search_radius)
        if self.search == "particles":
            guided, any_left = self._particle_search(xy, m_rel, mate_seen)
            search = np.where(any_left, guided, search)
        self.t += 1
        desired = np.where(pursue, pursuit_heading(g_rel, g_heading, heading, cfg), search)
        return steer(heading, avoid_crowding(desired, pursue, m_rel, mate_seen, cfg), cfg)
