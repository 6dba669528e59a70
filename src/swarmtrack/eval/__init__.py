"""Evaluation of policies on held-out episodes."""

from .evaluate import EVAL_SEED, evaluate, record_episode, run_episodes

__all__ = ["EVAL_SEED", "evaluate", "record_episode", "run_episodes"]
