"""The grids of ``swarmtrack reproduce``: which (scenario, learner, seed) runs each profile trains.

``full`` is the paper's protocol (section 6, Table 4). ``quick`` keeps every learner and scenario at a
tenth of the budget and two seeds, about an hour on a 2-core machine. ``smoke`` is the same pipeline
at a few thousand steps, for CI. Every profile also trains FMASAC on 3v3 at the spawn fractions of
:data:`SPAWN_FRACTIONS` (the preset is 0.25, ``3v3-uniform`` is 1.0), for the spawn-fraction figure.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..env.config import make_config
from ..errors import SwarmtrackError

LEARNERS = ("fmasac", "masac", "mappo", "maddpg")
ABLATIONS = ("fmasac-fixed-alpha", "fmasac-no-ser")
ABLATION_SCENARIO = "3v3"  # the paper runs its ablations on 3v3 only
SPAWN_FRACTIONS = (0.25, 0.5, 1.0)
SPAWN_SCENARIO = "3v3"
PRESET_SPAWN_FRACTION = 0.25  # the preset's own: its runs are that point of the figure (checked by a test)


@dataclass(frozen=True)
class GridEntry:
    """One run of a grid. ``env_overrides`` is empty except for the spawn-fraction runs."""

    scenario: str
    algo: str
    seed: int
    env_overrides: tuple[tuple[str, Any], ...] = ()

    @property
    def variant(self) -> str:
        """The scenario with its overrides, as a table row names it (``3v3``, ``3v3 spawn_fraction=0.5``)."""
        return " ".join([self.scenario, *(f"{k}={v}" for k, v in self.env_overrides)])

    @property
    def base_scenario(self) -> str:
        """The paper's preset this run belongs to (``3v3-uniform`` is 3v3 at spawn fraction 1)."""
        return self.scenario.removesuffix("-uniform")

    @property
    def is_spawn_variant(self) -> bool:
        """A run of the spawn-fraction figure beyond the preset's own (not a Table 5 row)."""
        return bool(self.env_overrides) or self.scenario != self.base_scenario

    @property
    def spawn_fraction(self) -> float:
        return make_config(self.scenario, **dict(self.env_overrides)).spawn_fraction

    @property
    def name(self) -> str:
        suffix = "".join(f"-{k.replace('_', '')}{v}" for k, v in self.env_overrides)
        return f"{self.scenario}{suffix}_{self.algo}_seed{self.seed}"


@dataclass(frozen=True)
class Profile:
    name: str
    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    total_steps: int
    train: dict[str, Any] = field(default_factory=dict)  # TrainConfig fields changed for every run
    spawn_seeds: tuple[int, ...] = (0,)
    about: str = ""

    def entries(self) -> list[GridEntry]:
        """The grid, seed-major: every learner's seed 0 comes before any seed 1, so a grid stopped
        early still has every row; scenarios in order of cost. The spawn-fraction runs come after the
        first seed (fraction 0.25 is the preset's own run)."""
        out: list[GridEntry] = []
        for scenario in self.scenarios:
            algos = LEARNERS + (ABLATIONS if scenario == ABLATION_SCENARIO else ())
            for seed in self.seeds:
                out += [GridEntry(scenario, algo, seed) for algo in algos]
                if scenario == SPAWN_SCENARIO and seed == self.seeds[0]:  # early: one seed makes the figure
                    out += [self.spawn_entry(f, s) for s in self.spawn_seeds for f in SPAWN_FRACTIONS
                            if f != PRESET_SPAWN_FRACTION]
        return out

    @staticmethod
    def spawn_entry(fraction: float, seed: int) -> GridEntry:
        if fraction == 1.0:
            return GridEntry(f"{SPAWN_SCENARIO}-uniform", "fmasac", seed)
        return GridEntry(SPAWN_SCENARIO, "fmasac", seed, (("spawn_fraction", fraction),))


PROFILES: dict[str, Profile] = {
    "smoke": Profile("smoke", ("3v3", "5v5"), (0, 1), 1_600,
                     train={"batch_size": 8, "eval_interval": 800, "eval_episodes": 8, "checkpoint_interval": 800},
                     about="the whole pipeline at 1,600 steps a run (CI)"),
    "quick": Profile("quick", ("3v3", "5v5", "10v10"), (0, 1), 100_000,
                     train={"eval_interval": 10_000},
                     about="every learner and scenario, 2 seeds, 100k steps a run (about an hour on 2 cores)"),
    "full": Profile("full", ("3v3", "5v5", "10v10"), (0, 1, 2, 3, 4), 1_005_000,
                    about="the paper's protocol: 5 seeds, 1,005,000 steps a run"),
}


def get_profile(name: str) -> Profile:
    if name not in PROFILES:
        raise SwarmtrackError(f"unknown profile {name!r}; known: {', '.join(PROFILES)}")
    return PROFILES[name]
