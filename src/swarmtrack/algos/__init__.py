"""The learners, by name. A new learner is one file with a config dataclass and a class, and one line here."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..errors import SwarmtrackError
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


# The paper's settings as this project first implemented them (Table 4, world-frame inputs), for each
# learner: what `<algo>-paper` restores over today's defaults. Measured in results/learning_ablation.md.
# (credit "team": every UAV learns from the team reward)
PAPER_INPUTS = {"obs_frame": "world", "target_memory": False, "credit": "team", "encoder": "slots",
                "state_encoder": "flat"}
PAPER_SOFT = {**PAPER_INPUTS, "target_entropy_fraction": None, "actor_lr": 1e-4}
PAPER_TRAIN = {"relabel_ser": False}  # replayed rewards as collected
FMASAC_TRAIN = {"updates_per_episode": 1.0, "batch_size": 32}  # ours; TrainConfig holds the paper's

ALGOS: dict[str, AlgoEntry] = {
    "fmasac": AlgoEntry(FMASAC, FMASACConfig, train_overrides=FMASAC_TRAIN,
                        about="factored multi-agent soft actor-critic (the paper's method, our settings)"),
    "fmasac-fixed-alpha": AlgoEntry(FMASAC, FMASACConfig, {"learn_alpha": False}, train_overrides=FMASAC_TRAIN,
                                    about="ablation: the temperature is never updated"),
    "fmasac-no-ser": AlgoEntry(FMASAC, FMASACConfig, train_overrides={**FMASAC_TRAIN, "use_ser": False},
                               about="ablation: SER weight kappa = 0 throughout training"),
    "masac": AlgoEntry(MASAC, MASACConfig, train_overrides=FMASAC_TRAIN,
                       about="per-agent centralised soft critics, no mixer (paper 3.2)"),
    "maddpg": AlgoEntry(MADDPG, MADDPGConfig, train_overrides=FMASAC_TRAIN,
                        about="centralised critics, straight-through Gumbel-softmax actors"),
    "mappo": AlgoEntry(MAPPO, MAPPOConfig, train_overrides={"num_envs": 64},  # ours: measured better than 16
                       about="on-policy: clipped surrogate, GAE, centralised V(s); 64 fresh episodes a batch"),
    # the paper's settings, one flag away
    "fmasac-paper": AlgoEntry(FMASAC, FMASACConfig, PAPER_SOFT, train_overrides=PAPER_TRAIN,
                              about="FMASAC with the paper's Table 4 settings"),
    "fmasac-paper-fixed-alpha": AlgoEntry(FMASAC, FMASACConfig, {**PAPER_SOFT, "learn_alpha": False},
                                          train_overrides=PAPER_TRAIN,
                                          about="the paper's ablation: fixed temperature, paper settings"),
    "fmasac-paper-no-ser": AlgoEntry(FMASAC, FMASACConfig, PAPER_SOFT,
                                     train_overrides={**PAPER_TRAIN, "use_ser": False},
                                     about="the paper's ablation: no SER, paper settings"),
    "masac-paper": AlgoEntry(MASAC, MASACConfig, PAPER_SOFT, train_overrides=PAPER_TRAIN,
                             about="MASAC with the paper's settings"),
    "maddpg-paper": AlgoEntry(MADDPG, MADDPGConfig, {**PAPER_INPUTS, "critic_input": "state"},
                              train_overrides=PAPER_TRAIN,
                              about="MADDPG with world-frame inputs, critics on the state and rewards replayed "
                                    "as collected"),
    "mappo-paper": AlgoEntry(MAPPO, MAPPOConfig, PAPER_INPUTS,
                             train_overrides={**PAPER_TRAIN, "num_envs": 16},
                             about="MAPPO with world-frame inputs (its published settings otherwise)"),
}


def algo_entry(name: str) -> AlgoEntry:
    if name not in ALGOS:
        raise SwarmtrackError(f"unknown algo {name!r}; known: {', '.join(ALGOS)}")
    return ALGOS[name]


__all__ = ["ALGOS", "AlgoEntry", "FMASAC", "FMASACConfig", "MADDPG", "MADDPGConfig", "MAPPO", "MAPPOConfig",
           "MASAC", "MASACConfig", "algo_entry"]
