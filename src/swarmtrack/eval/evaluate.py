"""Run a policy on fresh episodes and summarise them as the paper's section-6 metrics (eval.json).

Evaluation episodes come from the core's "eval" seed domain, which no training run draws from, so no
evaluation episode repeats a training one whatever the two seeds are. SER weight kappa is 0.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from tqdm import tqdm

from ..env.config import EnvConfig
from ..env.core import VectorTrackingEnv
from ..env.metrics import EpisodeMetrics, EpisodeRecorder
from ..errors import SwarmtrackError
from ..layout import EVAL_SEED
from ..policies.base import Policy


def _world(env: VectorTrackingEnv, policy: Policy) -> dict[str, Any] | None:
    return env.snapshot() if getattr(policy, "privileged", False) else None


MAX_EPISODES = 100_000


class RewardTerms:
    """An ``on_step`` hook for :func:`run_episodes`: each episode's reward terms summed over its steps and
    UAVs (docs/model.md, "Reward"). ``tracking``, ``collision`` and ``boundary`` add up to the return
    (evaluation has no SER bonus); ``collision_tracking`` is the part of ``collision`` charged to UAVs with
    a target in sensing range at that step."""

    def __init__(self):
        self.sums: dict[str, np.ndarray] = {}

    def __call__(self, info: dict[str, Any]) -> None:
        parts = {"tracking": info["tracking"], "collision": info["collision"], "boundary": info["boundary"],
                 "collision_tracking": np.where(info["tracked"], info["collision"], 0.0)}
        for name, per_uav in parts.items():  # [B, n] -> [B]
            self.sums[name] = self.sums.get(name, 0.0) + per_uav.sum(-1)

    def means(self) -> dict[str, float]:
        """Each term's mean over the episodes."""
        return {name: float(np.mean(per_episode)) for name, per_episode in self.sums.items()}


def run_episodes(policy: Policy, cfg: EnvConfig, episodes: int = 100, seed: int = EVAL_SEED,
                 progress: bool = False, on_step: Callable[[dict[str, Any]], None] | None = None) -> EpisodeMetrics:
    """`episodes` evaluation episodes stepped together in one batch; their metrics.

    ``on_step``, if given, receives each step's ``info`` (its reward terms per env and UAV, among others:
    docs/environment.md), for statistics the metrics do not keep.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise SwarmtrackError(f"episodes must be a positive integer, got {episodes!r}")
    if episodes > MAX_EPISODES:  # one batch: every episode's state and per-step traces are held at once
        raise SwarmtrackError(f"episodes must be at most {MAX_EPISODES:,} (they run as one batch), got {episodes:,}")
    env = VectorTrackingEnv(cfg, num_envs=int(episodes), seed=seed, seed_domain="eval")
    obs, _ = env.reset()
    policy.reset(env.num_envs)
    recorder = EpisodeRecorder(cfg)
    recorder.start(env)
    steps = range(cfg.episode_limit)
    if progress:
        steps = tqdm(steps, desc="evaluating", unit="step", leave=False)
    for _ in steps:
        actions = policy.act(obs, _world(env, policy))
        obs, reward, _, _, info = env.step(actions)
        recorder.record(env, reward, info)
        if on_step is not None:
            on_step(info)
    return recorder.summary()


def record_episode(policy: Policy, cfg: EnvConfig, seed: int = EVAL_SEED) -> list[dict[str, Any]]:
    """One evaluation episode as a list of unbatched snapshots, the reset state first (for render)."""
    env = VectorTrackingEnv(cfg, num_envs=1, seed=seed, seed_domain="eval")
    obs, _ = env.reset()
    policy.reset(1)

    def snap() -> dict[str, Any]:
        return {k: (v[0] if isinstance(v, np.ndarray) else v) for k, v in env.snapshot().items()}

    history = [snap()]
    for _ in range(cfg.episode_limit):
        obs, *_ = env.step(policy.act(obs, _world(env, policy)))
        history.append(snap())
    return history


def evaluate(policy: Policy, cfg: EnvConfig, *, scenario: str, overrides: dict[str, Any], policy_name: str,
             episodes: int = 100, seed: int = EVAL_SEED, deterministic: bool = True,
             progress: bool = False) -> dict[str, Any]:
    """The eval.json record (docs/formats.md) for `episodes` fresh episodes."""
    return evaluate_metrics(policy, cfg, scenario=scenario, overrides=overrides, policy_name=policy_name,
                            episodes=episodes, seed=seed, deterministic=deterministic, progress=progress)[0]


def evaluate_metrics(policy: Policy, cfg: EnvConfig, *, scenario: str, overrides: dict[str, Any], policy_name: str,
                     episodes: int = 100, seed: int = EVAL_SEED, deterministic: bool = True,
                     progress: bool = False) -> tuple[dict[str, Any], EpisodeMetrics]:
    """:func:`evaluate`'s record and the per-step metrics behind it (for distance figures)."""
    terms = RewardTerms()
    m = run_episodes(policy, cfg, episodes=episodes, seed=seed, progress=progress, on_step=terms)
    return {
        "scenario": scenario,
        "overrides": dict(overrides),
        "policy": policy_name,
        "episodes": int(episodes),
        "seed": int(seed),
        "deterministic": bool(deterministic),
        "mean_return": float(m.returns.mean()),
        "return_std": float(m.returns.std()),
        "reward_terms": terms.means(),
        "success_rate": m.success_rate,
        "tracked_targets": float(m.tracked_targets.mean()),
        "reachability_bound": m.reachability_bound,
        "mean_uav_target_distance": m.mean_uav_target_distance,
        "mean_uav_uav_distance": m.mean_uav_uav_distance,
        "per_episode": [
            {"return": float(r), "uav_tracking_steps": [int(s) for s in steps], "tracked_targets": int(k)}
            for r, steps, k in zip(m.returns, m.uav_tracking_steps, m.tracked_targets, strict=True)
        ],
    }, m
