"""Training: configs, the episode replay buffer, rollouts, checkpoints, logging and the shared loop."""

from ..errors import SwarmtrackError
from .checkpoint import latest_checkpoint, load_state
from .config import TrainConfig
from .loop import (
    CHECKPOINT_MISMATCH,
    Run,
    RunSpec,
    check_portable,
    checkpoint_mismatch,
    load_learner_state,
    make_learner,
    same_sizes,
)

__all__ = ["Run", "RunSpec", "TrainConfig", "load_trained_policy", "make_learner"]


def load_trained_policy(run_dir, deterministic: bool = True, seed: int = 0, checkpoint=None, env=None):
    """(spec, policy) of a run folder's latest checkpoint (or of ``checkpoint``, one of its
    ``checkpoints/step_*`` folders); the policy acts like any other.

    ``env`` (an EnvConfig) acts in another environment than the run's. With other swarm sizes only an
    entity-set actor (``encoder="sets"``) can: its weights do not depend on n or m, and are loaded into an
    actor built for ``env``; any other run raises ValueError saying why."""

    spec = RunSpec.load(run_dir)
    if env is not None:
        check_portable(spec, env, str(run_dir))
    ckpt = latest_checkpoint(run_dir) if checkpoint is None else checkpoint
    if ckpt is None:
        raise SwarmtrackError(f"{run_dir} has no checkpoint yet")
    try:
        state = load_state(ckpt)
    except ValueError:
        # a run still training prunes old checkpoints: the one found may have gone since, and a newer one
        # is the latest now
        newer = latest_checkpoint(run_dir) if checkpoint is None and not ckpt.exists() else None
        if newer is None:
            raise
        ckpt, state = newer, load_state(newer)
    learner = make_learner(spec, env)
    # another swarm size: the actor alone (the critics' centralised inputs are sized by n and m)
    actor_only = env is not None and not same_sizes(spec.env_config, env)
    try:
        load_learner_state(learner, state, ckpt, actor_only=actor_only)
    except CHECKPOINT_MISMATCH as exc:
        raise checkpoint_mismatch(ckpt, run_dir, exc) from None
    return spec, learner.policy(deterministic=deterministic, seed=seed)
