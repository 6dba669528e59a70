"""The batched core: B independent episodes of the tracking Dec-POMDP stepped at once from arrays.

Conventions (VMAS / Gymnasium vector style): every array has the batch as leading axis; actions are
ints of shape [B, n]; ``step`` returns ``(obs [B, n, D], reward [B], terminated [B], truncated [B],
info)`` with ``info`` a dict of arrays. All B episodes run in lockstep (there are no terminal states,
every episode is truncated after T steps), so ``reset`` resets the whole batch.

Seeding: env b of a batch built with ``seed`` draws its e-th episode from the key
(seed, domain, b, e) only, so its episodes do not depend on the batch size. ``domain`` separates
training from evaluation streams: no evaluation episode can repeat a training episode.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import SwarmtrackError
from . import kernels as K
from .config import EnvConfig, make_config
from .observations import ObsLayout

SEED_DOMAINS = {"train": 0, "eval": 1}
RESET_OPTIONS = ("uav_xy", "uav_heading", "target_xy", "target_heading", "kappa")


class EpisodeOverError(RuntimeError):
    """step() was called on a batch whose episodes are finished (or never reset)."""


def _params(cfg: EnvConfig) -> np.ndarray:
    p = np.zeros(K.N_PARAMS)
    p[K.P_MAP] = cfg.map_size
    p[K.P_OBS] = cfg.obs_range
    p[K.P_COMM] = cfg.comm_range
    p[K.P_SAFE] = cfg.safe_distance
    p[K.P_V] = cfg.uav_speed
    p[K.P_AMAX] = cfg.max_turn_rate
    p[K.P_VT] = cfg.target_speed
    p[K.P_WT] = cfg.target_max_turn_rate
    p[K.P_DT] = cfg.dt
    p[K.P_SER_D] = cfg.ser_distance
    p[K.P_BSCALE] = cfg.boundary_scale
    p[K.P_MOTION] = K.MOTION_CODES[cfg.target_motion]
    p[K.P_NA] = cfg.n_actions
    return p


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap to [-pi, pi), leaving angles already inside untouched (bit for bit): the kernels' wrap."""
    angle = np.asarray(angle, dtype=np.float64)
    return K.wrap_angles(np.ascontiguousarray(angle)).reshape(angle.shape)


def check_seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise SwarmtrackError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed) % (1 << 64)


class VectorTrackingEnv:
    """B episodes of n UAVs tracking m targets. See the README for the full signature and shapes."""

    def __init__(self, config: EnvConfig, num_envs: int = 1, seed: int = 0, seed_domain: str = "train"):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise SwarmtrackError(f"num_envs must be a positive integer, got {num_envs!r}")
        if seed_domain not in SEED_DOMAINS:
            raise SwarmtrackError(f"seed_domain must be one of {', '.join(SEED_DOMAINS)}, got {seed_domain!r}")
        self.config = config
        self.num_envs = int(num_envs)
        self.n_uavs, self.n_targets = config.n_uavs, config.n_targets
        self.n_actions = config.n_actions
        self.layout = ObsLayout.of(config)
        self.obs_dim, self.state_dim = self.layout.obs_dim, self.layout.state_dim
        self.seed_domain = seed_domain
        self._p = _params(config)
        self._seed(check_seed(seed))
        self.t = 0
        self._needs_reset = True
        B, n, m = self.num_envs, self.n_uavs, self.n_targets
        self.uav_xy = np.zeros((B, n, 2))
        self.uav_heading = np.zeros((B, n))
        self.last_rate = np.zeros((B, n))  # a(t-1), the heading rate of the last action
        self.target_xy = np.zeros((B, m, 2))
        self.target_heading = np.zeros((B, m))
        self.kappa = np.zeros(B)
        self._observed: tuple[int, np.ndarray] | None = None

    # ------------------------------------------------------------------ seeding
    def _seed(self, seed: int) -> None:
        self.seed = seed
        self._env_keys = K.env_keys(np.uint64(seed), SEED_DOMAINS[self.seed_domain], self.num_envs)
        self.episode_index = np.zeros(self.num_envs, dtype=np.int64)  # episodes started per env

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start a new episode in every env. Returns (obs [B, n, D], info)."""
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise SwarmtrackError(f"unknown reset option {unknown[0]!r}; known: {', '.join(RESET_OPTIONS)}")
        given = self._check_options(options)  # before any state changes
        if seed is not None:
            self._seed(check_seed(seed))
        self._episode_keys = K.episode_keys(self._env_keys, self.episode_index)
        self.episode_index += 1
        uav_xy, uav_heading, target_xy, target_heading = K.draw_start(
            self._episode_keys, self._p, self.n_uavs, self.n_targets, self.config.spawn_fraction
        )
        starts = {"uav_xy": uav_xy, "uav_heading": uav_heading,
                  "target_xy": target_xy, "target_heading": target_heading}
        starts.update({k: v for k, v in given.items() if k != "kappa"})
        self.uav_xy = np.ascontiguousarray(starts["uav_xy"], dtype=np.float64)
        self.uav_heading = np.ascontiguousarray(starts["uav_heading"], dtype=np.float64)
        self.target_xy = np.ascontiguousarray(starts["target_xy"], dtype=np.float64)
        self.target_heading = np.ascontiguousarray(starts["target_heading"], dtype=np.float64)
        self.last_rate = np.zeros((self.num_envs, self.n_uavs))  # "straight" is rate 0
        self.kappa = given.get("kappa", np.zeros(self.num_envs))
        self.t = 0
        self._needs_reset = False
        self._observed = None  # this step's observation, once drawn (lost messages)
        if self.config.message_loss > 0:  # one stream per env and episode, like every other draw
            self._loss_rngs = [np.random.default_rng([int(k), 0x6D5]) for k in np.atleast_1d(self._episode_keys)]
        return self.observe(), {"t": 0}

    @property
    def alive(self) -> int:
        """UAVs still working now (all of them unless ``failure_step`` has come): the first ``alive``."""
        cfg = self.config
        return self.n_uavs - cfg.failed_uavs if 0 <= cfg.failure_step <= self.t else self.n_uavs

    def _check_options(self, options: dict[str, Any]) -> dict[str, np.ndarray]:
        B, n, m, L = self.num_envs, self.n_uavs, self.n_targets, self.config.map_size
        shapes = {"uav_xy": (n, 2), "uav_heading": (n,), "target_xy": (m, 2), "target_heading": (m,),
                  "kappa": ()}
        out = {}
        for name, value in options.items():
            if value is None:
                continue
            if np.iscomplexobj(value):  # a float conversion would drop the imaginary part with a warning
                raise SwarmtrackError(f"reset option {name} must be real, got a complex value")
            try:
                arr = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                raise SwarmtrackError(f"reset option {name} must be numeric, got {value!r}") from None
            shape = shapes[name]
            if arr.shape == shape:
                arr = np.broadcast_to(arr, (B, *shape))
            elif arr.shape != (B, *shape):
                want = f"{shape}" if B == 1 else f"{shape} or {(B, *shape)}"
                raise SwarmtrackError(f"reset option {name} must have shape {want}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise SwarmtrackError(f"reset option {name} must be finite")
            if name.endswith("_xy") and (arr.min() < 0 or arr.max() > L):
                raise SwarmtrackError(f"reset option {name} lies outside the map [0, {L:g}]")
            if name == "kappa" and (arr.min() < 0 or arr.max() > 1):
                raise SwarmtrackError(f"reset option kappa must be in [0, 1], got {value!r}")
            if name.endswith("_heading"):
                arr = wrap_angle(arr)
            out[name] = np.array(arr)
        return out

    # ------------------------------------------------------------------ step
    def step(self, actions):
        """Advance every env by one step. actions: ints [B, n] in [0, n_actions)."""
        if self._needs_reset:
            raise EpisodeOverError("the episode is over (or was never started): call reset() first")
        actions = self._check_actions(actions)
        B = self.num_envs
        # the failed UAVs (the last n - alive) stay where they are, and evasive targets see them there
        bad = K.step_dynamics(self.uav_xy, self.uav_heading, self.last_rate, self.target_xy,
                              self.target_heading, actions, self._episode_keys, self.t, self._p, self.alive)
        if bad >= 0:
            raise SwarmtrackError(f"actions must be in [0, {self.n_actions}), got {actions[bad].tolist()} "
                             f"in env {bad}")
        self.t += 1
        reward, info = self._rewards(self.alive)
        info["tracked"] = info["tracking"] > 0.0
        info["kappa"] = self.kappa.copy()
        info["t"] = self.t
        truncated = np.full(B, self.t >= self.config.episode_limit)
        self._needs_reset = bool(truncated[0])
        return self.observe(), reward, np.zeros(B, dtype=np.bool_), truncated, info

    def _rewards(self, alive: int) -> tuple[np.ndarray, dict[str, Any]]:
        """The team reward [B] and the per-UAV reward terms and distances of the current state. With
        failed UAVs, those of the first ``alive`` UAVs as a swarm of their own; the failed ones get zeros
        (nothing tracked, no penalty) and NaN distances (the metrics average over the working UAVs)."""
        B, n, m, a = self.num_envs, self.n_uavs, self.n_targets, alive
        per_uav = ("tracking", "collision", "boundary", "nearest_target_distance", "nearest_uav_distance")
        info: dict[str, Any] = {k: np.empty((B, a)) for k in per_uav}
        info.update(ser=np.empty(B), target_tracked=np.empty((B, m), dtype=np.bool_))
        reward = np.empty(B)
        uav_xy = self.uav_xy if a == n else np.ascontiguousarray(self.uav_xy[:, :a])
        K.rewards(uav_xy, self.target_xy, self.kappa, self._p, info["tracking"], info["collision"],
                  info["boundary"], info["ser"], reward, info["nearest_target_distance"],
                  info["nearest_uav_distance"], info["target_tracked"])
        if a < n:
            for key in per_uav:
                full = np.full((B, n), np.nan if key.startswith("nearest") else 0.0)
                full[:, :a] = info[key]
                info[key] = full
        return reward, info

    def _check_actions(self, actions) -> np.ndarray:
        arr = np.asarray(actions)
        if arr.shape != (self.num_envs, self.n_uavs):
            raise SwarmtrackError(f"actions must have shape {(self.num_envs, self.n_uavs)}, got {arr.shape}")
        if arr.dtype.kind not in "iu":
            if arr.dtype.kind == "f" and np.isnan(arr).any():
                raise SwarmtrackError("actions contain NaN")
            raise SwarmtrackError(f"actions must be integers, got dtype {arr.dtype}")
        return arr.astype(np.int64, copy=False)

    # ------------------------------------------------------------------ views
    def observe(self) -> np.ndarray:
        """Observations of the current state: float32 [B, n, obs_dim] (layout in observations.py)."""
        if self.config.message_loss > 0 and self._observed is not None and self._observed[0] == self.t:
            return self._observed[1].copy()  # which messages are lost is drawn once per step
        obs = np.empty((self.num_envs, self.n_uavs, self.obs_dim), dtype=np.float32)
        alive = self.alive
        if alive == self.n_uavs:
            K.observe(self.uav_xy, self.uav_heading, self.last_rate, self.target_xy, self.target_heading,
                      self._p, obs)
        else:  # the working UAVs observe each other as a smaller swarm; failed ones fill the last slots
            sub = np.empty((self.num_envs, alive, ObsLayout(alive, self.n_targets).obs_dim), dtype=np.float32)
            K.observe(np.ascontiguousarray(self.uav_xy[:, :alive]), np.ascontiguousarray(self.uav_heading[:, :alive]),
                      np.ascontiguousarray(self.last_rate[:, :alive]), self.target_xy, self.target_heading, self._p,
                      sub)
            obs[:] = 0.0  # a failed UAV observes nothing and is never anyone's neighbour
            obs[:, :alive, : sub.shape[-1]] = sub
        if self.config.message_loss > 0 and self.n_uavs > 1:
            lay = self.layout
            slots = obs[:, :, lay.uav_start :].reshape(self.num_envs, self.n_uavs, self.n_uavs - 1, -1)
            lost = np.stack([rng.random((self.n_uavs, self.n_uavs - 1)) for rng in self._loss_rngs])
            slots[lost < self.config.message_loss] = 0.0
            self._observed = (self.t, obs.copy())
        return obs

    def state(self) -> np.ndarray:
        """The global state for critics and mixers: float32 [B, state_dim]."""
        out = np.empty((self.num_envs, self.state_dim), dtype=np.float32)
        K.global_state(self.uav_xy, self.uav_heading, self.last_rate, self.target_xy, self.target_heading,
                       self.t / self.config.episode_limit, self._p, out)
        return out

    def snapshot(self) -> dict[str, Any]:
        """Copies of the raw state arrays (batch-first) and the step count t."""
        return {"uav_xy": self.uav_xy.copy(), "uav_heading": self.uav_heading.copy(),
                "target_xy": self.target_xy.copy(), "target_heading": self.target_heading.copy(),
                "t": self.t}


def vector_env(scenario: str | EnvConfig = "3v3", num_envs: int = 1, seed: int = 0,
               seed_domain: str = "train", **overrides: Any) -> VectorTrackingEnv:
    """The batched core for a named preset (or a config) with parameter overrides."""
    return VectorTrackingEnv(make_config(scenario, **overrides), num_envs=num_envs, seed=seed,
                             seed_domain=seed_domain)


def _batched(arr: Any, tail: int, name: str = "input") -> np.ndarray:
    try:
        a = np.ascontiguousarray(arr, dtype=np.float64)
    except (TypeError, ValueError):
        raise SwarmtrackError(f"{name} must be a numeric array, got {type(arr).__name__}") from None
    if not np.isfinite(a).all():
        raise SwarmtrackError(f"{name} must be finite (no NaN or inf)")
    return a[None] if a.ndim == tail else a


def _check_state(B: int | None, **arrays: tuple[np.ndarray, tuple[int, ...]]) -> int:
    """Each array must have shape (B, *tail); returns B. The compiled kernels trust shapes, so nothing
    unchecked reaches them."""
    for name, (arr, tail) in arrays.items():
        if arr.ndim != len(tail) + 1 or arr.shape[1:] != tail or (B is not None and arr.shape[0] != B):
            want = f"({'B' if B is None else B}, {', '.join(map(str, tail))})"
            raise SwarmtrackError(f"{name} must have shape {want} (or unbatched {tail}), got {arr.shape}")
        B = arr.shape[0] if B is None else B
    return B


def compute_rewards(cfg: EnvConfig, uav_xy, target_xy, kappa=0.0) -> dict[str, np.ndarray]:
    """The reward parts (spec steps 4-5) for given positions, [B, n, 2] and [B, m, 2] (or unbatched).

    Returns tracking, collision, boundary [B, n], ser [B], reward [B] and the distances the metrics use.
    """
    uav_xy, target_xy = _batched(uav_xy, 2, "uav_xy"), _batched(target_xy, 2, "target_xy")
    if uav_xy.ndim != 3 or target_xy.ndim != 3:
        raise SwarmtrackError(f"uav_xy and target_xy must be [B, n, 2] and [B, m, 2], got {uav_xy.shape} and "
                              f"{target_xy.shape}")
    B, n, m = uav_xy.shape[0], uav_xy.shape[1], target_xy.shape[1]
    _check_state(B, uav_xy=(uav_xy, (n, 2)), target_xy=(target_xy, (m, 2)))
    try:
        kappa = np.broadcast_to(np.asarray(kappa, dtype=np.float64), (B,)).copy()
    except (TypeError, ValueError):
        raise SwarmtrackError(f"kappa must be a number or one per episode ({B}), got {kappa!r}") from None
    if not np.all((kappa >= 0) & (kappa <= 1)):  # NaN fails both
        raise SwarmtrackError(f"kappa must be in [0, 1], got {kappa.tolist() if B < 8 else kappa}")
    out = {name: np.empty((B, n)) for name in ("tracking", "collision", "boundary", "nearest_target_distance",
                                               "nearest_uav_distance")}
    out.update(ser=np.empty(B), reward=np.empty(B), target_tracked=np.empty((B, m), dtype=np.bool_))
    K.rewards(uav_xy, target_xy, kappa, _params(cfg),
              out["tracking"], out["collision"], out["boundary"], out["ser"], out["reward"],
              out["nearest_target_distance"], out["nearest_uav_distance"], out["target_tracked"])
    return out


CREDITS = ("team", "individual")  # whose reward trains a UAV: the team's, or its own share (reward_shares)


def reward_shares(info: dict[str, Any]) -> np.ndarray:
    """Each UAV's own share of the team reward, [B, n], from a step's infos: its tracking, collision and
    boundary terms plus an equal share of the SER term, ``kappa ser / n``; the shares sum to the reward."""
    n = info["tracking"].shape[-1]
    return info["tracking"] + info["collision"] + info["boundary"] + (info["kappa"] * info["ser"])[:, None] / n


def compute_observations(cfg: EnvConfig, uav_xy, uav_heading, target_xy, target_heading,
                         last_rate=None) -> np.ndarray:
    """Observations [B, n, obs_dim] of a given state (batched or unbatched inputs)."""
    uav_xy, target_xy = _batched(uav_xy, 2, "uav_xy"), _batched(target_xy, 2, "target_xy")
    uav_heading, target_heading = _batched(uav_heading, 1, "uav_heading"), _batched(target_heading, 1, "target_heading")
    last_rate = np.zeros_like(uav_heading) if last_rate is None else _batched(last_rate, 1, "last_rate")
    n, m = cfg.n_uavs, cfg.n_targets  # the observation layout is the config's
    _check_state(None, uav_xy=(uav_xy, (n, 2)), uav_heading=(uav_heading, (n,)), target_xy=(target_xy, (m, 2)),
                 target_heading=(target_heading, (m,)), last_rate=(last_rate, (n,)))
    obs = np.empty((*uav_heading.shape, ObsLayout.of(cfg).obs_dim), dtype=np.float32)
    K.observe(uav_xy, uav_heading, last_rate, target_xy, target_heading, _params(cfg), obs)
    return obs
