"""Evaluation of policies on held-out episodes."""

from .evaluate import EVAL_SEED, RewardTerms, evaluate, record_episode, run_episodes

__all__ = ["EVAL_SEED", "RewardTerms", "evaluate", "record_episode", "run_episodes"]
