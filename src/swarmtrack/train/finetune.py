"""Fine-tuning: start a new run from another run's trained weights (``swarmtrack train --init-from``).

The new run is an ordinary run (its own folder, seed, environment and budget); only its starting
weights come from the source checkpoint. Every network of the new learner whose weights have the
same names and shapes as the source's is copied, its target copy included; the others start fresh
from the run's seed. An entity-set learner (``encoder="sets"``) trained on one swarm size therefore
keeps its actor and its per-agent critics on any other size, while a centralised network read flat
(FMASAC's mixer, MAPPO's value, MASAC's and MADDPG's critics) starts fresh when n or m changes; with
``state_encoder="sets"`` (MASAC's default), or MADDPG's ``critic_input="histories"`` (its default),
those are kept too. The temperature of a soft learner is copied too, so a
fine-tuned policy keeps the entropy it was trained to; optimiser moments, counters and the replay buffer start empty.

config.yaml records where the weights came from (``init_from``: the source run, its checkpoint, the
steps it had trained, the SHA-256 of its state file, and which networks were copied), so a fine-tuned
run can be rebuilt from its folder; a resume before the first checkpoint copies them again.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from ..errors import SwarmtrackError
from ..layout import CHECKPOINTS_DIR, CONFIG_FILE, STATE_FILE
from .checkpoint import checkpoint_digest, checkpoint_steps, latest_checkpoint, load_state


def resolve_source(source: str | Path) -> tuple[Path, Path]:
    """(run folder, checkpoint folder) of RUN_DIR (its latest checkpoint) or RUN_DIR/checkpoints/step_N."""
    path = Path(source)
    if (path / CONFIG_FILE).is_file():
        ckpt = latest_checkpoint(path)
        if ckpt is None:
            raise SwarmtrackError(f"--init-from {source}: the run has no checkpoint yet")
        return path, ckpt
    run = path.parent.parent
    if path.parent.name == CHECKPOINTS_DIR and (run / CONFIG_FILE).is_file() and (path / STATE_FILE).is_file():
        return run, path
    raise SwarmtrackError(f"--init-from {source}: not a run folder, nor one of a run's checkpoints/step_* folders")


def describe_source(source: str | Path) -> dict[str, Any]:
    """What config.yaml records of the source (``init_from``), before any weight is copied."""
    run, ckpt = resolve_source(source)
    return {"run": str(run), "checkpoint": ckpt.name, "env_steps": checkpoint_steps(ckpt),
            "sha256": checkpoint_digest(ckpt)}


def fits(module: torch.nn.Module, weights: Any) -> bool:
    """Whether ``weights`` (a saved state dict) has exactly the module's names and shapes."""
    own = module.state_dict()
    return (isinstance(weights, dict) and weights.keys() == own.keys()
            and all(torch.is_tensor(w) and w.shape == own[k].shape for k, w in weights.items()))


def warm_start(learner: Any, init_from: dict[str, Any]) -> list[str]:
    """Copy the source checkpoint's fitting networks (and temperature) into ``learner``; return the names
    copied. Raises ValueError when the file changed since it was recorded, or when not even the actor
    fits (another learner, another width, or fixed-slot inputs on another swarm size)."""
    ckpt = Path(init_from["run"]) / CHECKPOINTS_DIR / init_from["checkpoint"]
    if not (ckpt / STATE_FILE).is_file():
        raise SwarmtrackError(f"init_from: {ckpt} is gone; this run starts from its weights")
    if checkpoint_digest(ckpt) != init_from["sha256"]:
        raise SwarmtrackError(f"init_from: {ckpt / STATE_FILE} has changed since this run recorded it")
    saved = load_state(ckpt).get("learner")
    if not isinstance(saved, dict):
        raise SwarmtrackError(f"init_from: {ckpt / STATE_FILE} holds no learner state")
    if not fits(learner.actor, saved.get("actor")):
        raise SwarmtrackError(f"init_from: the actor in {ckpt} does not fit this run's actor (another learner, "
                              "hidden_dim or input settings, or fixed-slot inputs (encoder=slots) on another "
                              "swarm size)")
    copied = []
    for name, net in learner.networks.items():
        if fits(net, saved.get(name)):
            if any(not torch.isfinite(w).all() for w in saved[name].values()):
                raise SwarmtrackError(f"init_from: {ckpt} has non-finite weights in {name}")
            net.load_state_dict(saved[name])
            copied.append(name)
    log_alpha = saved.get("log_alpha")
    if hasattr(learner, "log_alpha") and torch.is_tensor(log_alpha) and log_alpha.shape == learner.log_alpha.shape:
        with torch.no_grad():
            learner.log_alpha.copy_(log_alpha)
        copied.append("temperature")
    return copied

