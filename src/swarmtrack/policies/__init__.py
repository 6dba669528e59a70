"""Policies behind one interface: the untrained heuristics here, learned ones from saved runs."""

from __future__ import annotations

from functools import partial

from ..env.config import EnvConfig
from ..errors import SwarmtrackError
from .base import Policy
from .heuristics import GreedyPolicy, OraclePolicy, RandomPolicy
from .pooled import PooledPolicy
from .tracker import TrackerPolicy

POLICIES = {"random": RandomPolicy, "greedy": GreedyPolicy, "tracker": TrackerPolicy, "oracle": OraclePolicy,
            # central planners over every UAV's sightings (docs/environment.md#reference-policies)
            "pooled": PooledPolicy, "pooled-share": partial(PooledPolicy, share=True)}


def make_policy(name: str, cfg: EnvConfig, seed: int = 0) -> Policy:
    """A heuristic policy by name; unknown names raise ValueError."""
    if name not in POLICIES:
        raise SwarmtrackError(f"unknown policy {name!r}; known: {', '.join(POLICIES)}")
    return POLICIES[name](cfg, seed=seed)


__all__ = ["POLICIES", "Policy", "make_policy", "GreedyPolicy", "OraclePolicy", "PooledPolicy", "RandomPolicy",
           "TrackerPolicy"]
