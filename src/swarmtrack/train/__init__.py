"""Training: configs, the episode replay buffer, rollouts, checkpoints, logging and the shared loop."""

from .config import TrainConfig
from .loop import Run, RunSpec, make_learner

__all__ = ["Run", "RunSpec", "TrainConfig", "load_trained_policy", "make_learner"]


def load_trained_policy(run_dir, deterministic: bool = True, seed: int = 0, checkpoint=None):
    """(spec, policy) of a run folder's latest checkpoint (or of ``checkpoint``, one of its
    ``checkpoints/step_*`` folders); the policy acts like any other."""
    from .checkpoint import latest_checkpoint, load_state

    spec = RunSpec.load(run_dir)
    ckpt = latest_checkpoint(run_dir) if checkpoint is None else checkpoint
    if ckpt is None:
        raise ValueError(f"{run_dir} has no checkpoint yet")
    learner = make_learner(spec)
    learner.load_state_dict(load_state(ckpt)["learner"])
    return spec, learner.policy(deterministic=deterministic, seed=seed)
