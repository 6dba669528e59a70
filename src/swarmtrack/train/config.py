"""The training settings of a run, and ``key=value`` overrides resolved onto the three config dataclasses.

A run is fully described by (scenario + environment overrides, algo + algo config, train config);
``config.yaml`` in the run folder holds all three with the package version and git commit.
"""

from __future__ import annotations

import ast
import dataclasses
import difflib
import inspect
import textwrap
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

from ..env.config import PARAMETERS as ENV_PARAMETERS
from ..errors import SwarmtrackError
from ..settings import Bound, above, at_least, check_fields


@dataclass(frozen=True)
class TrainConfig:
    """The experiment loop's settings; the defaults are the paper's protocol (Table 4)."""

    total_steps: int = 1_005_000
    """Environment steps to train for (Table 4: max steps 1,005,000)."""
    num_envs: int = 8
    """Episodes collected in parallel per rollout (batched core)."""
    batch_size: int = 64
    """Episodes per minibatch (Table 4)."""
    buffer_size: int = 5000
    """Replay buffer capacity in episodes (Table 4)."""
    updates_per_episode: float = 0.5
    """Gradient steps per collected episode (not in the paper; chosen for CPU time, see the README)."""
    reward_safe_distance: float | None = None
    """The safe distance d_s (m) of the reward the learner trains on: the pair penalty's reach and SER's
    zero point. None: the environment's ``safe_distance`` (the paper's 400 m). Ours, for large swarms:
    a shorter reach lets two UAVs share a target (docs/learning.md). Evaluation, during training and
    after, always scores the environment's own reward."""
    reward_pair_weight: float = 1.0
    """Multiplies the pair penalty (each UAV's collision term) in the reward the learner trains on; 1: the
    environment's reward. Ours, to ask whether a short-reach penalty is ignored for being too small
    (docs/learning.md). Like ``reward_safe_distance``, it leaves every evaluation's reward alone."""
    use_ser: bool = True
    """Add the SER reward with kappa annealed over training episodes (False: fmasac-no-ser)."""
    relabel_ser: bool = True
    """Replayed rewards carry today's kappa * ser instead of the kappa they were collected with (ours;
    off-policy learners only; False keeps rewards as collected, the paper's reading)."""
    eval_interval: int = 25_000
    """Environment steps between evaluations (a row of metrics.csv)."""
    eval_episodes: int = 32
    """Held-out greedy episodes per evaluation during training."""
    checkpoint_interval: int = 50_000
    """Environment steps between checkpoints (one is always written at the end)."""
    keep_checkpoints: int = 2
    """Checkpoints kept on disk (the newest ones)."""
    save_buffer: bool = True
    """Save the replay buffer in checkpoints, so resume continues exactly (large for 10v10)."""
    threads: int = 1
    """torch threads for this process (one per worker: measured faster than sharing two cores)."""

    BOUNDS: ClassVar[dict[str, Bound]] = {
        **dict.fromkeys(("total_steps", "num_envs", "batch_size", "buffer_size", "eval_interval", "eval_episodes",
                         "checkpoint_interval", "keep_checkpoints", "threads"), at_least(1)),
        "reward_safe_distance": above(0),  # metres; none: the environment's safe_distance
        "updates_per_episode": above(0),
        "reward_pair_weight": at_least(0),
    }

    def __post_init__(self) -> None:
        check_fields(self, "train.")
        if self.batch_size > self.buffer_size:
            raise SwarmtrackError("train.batch_size must not exceed train.buffer_size")


@dataclass
class Overrides:
    """``--set`` values sorted by the config they belong to."""

    env: dict[str, Any] = field(default_factory=dict)
    algo: dict[str, Any] = field(default_factory=dict)
    train: dict[str, Any] = field(default_factory=dict)


def choices(name: str, valid: set[str]) -> str:
    """'did you mean ...? valid: ...', the closest names first (for an unknown setting's message)."""
    close = difflib.get_close_matches(name, sorted(valid), n=3, cutoff=0.6)
    rest = sorted(valid - set(close))
    return (f"did you mean {' or '.join(close)}? " if close else "") + f"valid: {', '.join(close + rest)}"


def split_overrides(values: dict[str, Any], algo_config: type) -> Overrides:
    """Sort ``key=value`` pairs onto env / algo / train. Keys may carry the section (``algo.actor_lr``);
    a bare key must name exactly one field. Unknown keys raise ValueError."""
    sections = {"env": set(ENV_PARAMETERS), "algo": {f.name for f in fields(algo_config)},
                "train": {f.name for f in fields(TrainConfig)}}
    out = Overrides()
    for key, value in values.items():
        section, _, name = key.rpartition(".")
        if section:
            if section not in sections:
                raise SwarmtrackError(f"unknown config section {section!r} in {key!r}; use env., algo. or train.")
            if name not in sections[section]:
                raise SwarmtrackError(f"unknown {section} setting {name!r}; {choices(name, sections[section])}")
        else:
            owners = [s for s, names in sections.items() if name in names]
            if not owners:
                raise SwarmtrackError(f"unknown setting {name!r} (not an env, algo or train field); "
                                      f"{choices(name, set().union(*sections.values()))}")
            if len(owners) > 1:
                raise SwarmtrackError(f"setting {name!r} is ambiguous: "
                                      f"write {' or '.join(f'{s}.{name}' for s in owners)}")
            section = owners[0]
        getattr(out, section)[name] = value
    return out


def build(config_type: type, values: dict[str, Any], base: Any = None) -> Any:
    """A config dataclass from overrides; its ``__post_init__`` checks each value against the field's
    declared type (``check_fields``), then against the dataclass's own ranges."""
    base = base if base is not None else config_type()
    return dataclasses.replace(base, **{f.name: values[f.name] for f in fields(config_type) if f.name in values})


def field_docs(config_type: type) -> dict[str, str]:
    """Each field's docstring (the string literal under it in the class body), through the base classes."""

    docs: dict[str, str] = {}
    for cls in reversed(config_type.__mro__):
        if not dataclasses.is_dataclass(cls):
            continue
        body = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0].body
        for node, after in zip(body, body[1:], strict=False):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(after, ast.Expr)
                    and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str)):
                docs[node.target.id] = " ".join(after.value.value.split())
    return docs
