"""The learners, by name. A new learner is one file with a config dataclass and a class, and one line here."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .fmasac import FMASAC, FMASACConfig
from .maddpg import MADDPG, MADDPGConfig
from .mappo import MAPPO, MAPPOConfig
from .masac import MASAC, MASACConfig


@dataclass(frozen=True)
class AlgoEntry:
    learner: type
    config: type
    overrides: dict[str, Any] = field(default_factory=dict)  # algo-config fields changed by this entry
    train_overrides: dict[str, Any] = field(default_factory=dict)  # training-config fields changed
    about: str = ""


ALGOS: dict[str, AlgoEntry] = {
    "fmasac": AlgoEntry(FMASAC, FMASACConfig, about="factored multi-agent soft actor-critic (the paper's)"),
    "fmasac-fixed-alpha": AlgoEntry(FMASAC, FMASACConfig, {"learn_alpha": False},
                                    about="ablation: the temperature is never updated"),
    "fmasac-no-ser": AlgoEntry(FMASAC, FMASACConfig, train_overrides={"use_ser": False},
                               about="ablation: SER weight kappa = 0 throughout training"),
    "masac": AlgoEntry(MASAC, MASACConfig, about="per-agent centralised soft critics, no mixer (paper 3.2)"),
    "maddpg": AlgoEntry(MADDPG, MADDPGConfig, about="centralised critics, straight-through Gumbel-softmax actors"),
    "mappo": AlgoEntry(MAPPO, MAPPOConfig, train_overrides={"num_envs": 16},
                       about="on-policy: clipped surrogate, GAE, centralised V(s); 16 fresh episodes a batch"),
}


def algo_entry(name: str) -> AlgoEntry:
    if name not in ALGOS:
        raise ValueError(f"unknown algo {name!r}; known: {', '.join(ALGOS)}")
    return ALGOS[name]


__all__ = ["ALGOS", "AlgoEntry", "FMASAC", "FMASACConfig", "MADDPG", "MADDPGConfig", "MAPPO", "MAPPOConfig",
           "MASAC", "MASACConfig", "algo_entry"]
