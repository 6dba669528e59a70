"""Environment parameters, the paper's scenario presets, and their validation.

Defaults are the paper's Tables 3 and 4 (Yue et al., Drones 2023, 7(3):150) as the project reads
them (``docs/model.md``, which restores the signs the published text lost); the comments say where
the paper is silent and the value is ours.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any, ClassVar

from ..errors import SwarmtrackError
from ..settings import Bound, above, at_least, between, check_fields, one_of

TARGET_MOTIONS = ("straight", "random_turn", "evasive")


@dataclass(frozen=True)
class EnvConfig:
    """Every parameter of the tracking Dec-POMDP. Units: metres, seconds, radians."""

    n_uavs: int = 3
    """n: number of UAVs (agents)."""
    n_targets: int = 3
    """m: number of moving targets."""
    map_size: float = 2000.0
    """L = d_bound: the map is the square [0, L] x [0, L]; its centre O = (L/2, L/2)."""
    obs_range: float = 200.0
    """d_o: a UAV senses (and tracks) targets within this distance."""
    comm_range: float = 800.0
    """d_c: UAVs within this distance exchange messages."""
    safe_distance: float = 400.0
    """d_s: UAV pairs closer than this are penalised."""
    uav_speed: float = 60.0
    """v: constant UAV speed (m/s)."""
    max_turn_rate: float = math.pi / 6
    """a_max: bound on the UAV heading rate (rad/s)."""
    target_speed: float = 40.0
    """v_T: constant target speed (m/s)."""
    target_motion: str = "random_turn"
    """How targets turn: "straight", "random_turn" or "evasive"."""
    target_max_turn_rate: float = math.pi / 12
    """w: bound on a target's heading rate for random_turn / evasive (the paper is silent)."""
    n_actions: int = 5
    """N_a: discrete heading-rate actions, evenly spread over [-a_max, a_max] (the paper is silent)."""
    dt: float = 1.0
    """Time step in seconds (the paper is silent)."""
    episode_limit: int = 100
    """T: steps per episode; the episode is truncated after T steps (no terminal states)."""
    success_steps: int = 70
    """A UAV succeeds in an episode with MORE than this many tracking steps."""
    ser_distance: float = 500.0
    """d_SE: the "equivalent spatial entropy distance" of the SER reward."""
    ser_anneal_episodes: int = 1000
    """The SER weight kappa falls linearly from 1 to 0 over this many training episodes."""
    boundary_scale: float = 1000.0
    """Metres per unit inside the boundary penalty's exponent (our choice; keeps it dimensionless)."""
    spawn_fraction: float = 0.25
    """f: start positions are uniform in the central square of side f * L."""
    failure_step: int = -1
    """Robustness tests (ours, not the paper's): at this time step (after this many steps) the last
    ``failed_uavs`` UAVs fail: from then on they stay where they are and no longer sense, track, talk
    or count in any reward term or metric (the others carry on as a smaller swarm). -1 (the
    default): no UAV fails."""
    failed_uavs: int = 1
    """How many UAVs (the highest-numbered) fail at ``failure_step``."""
    message_loss: float = 0.0
    """Robustness tests (ours): each message between UAVs in communication range (a neighbour slot of
    the observation) is lost with this probability at every step, independently. 0: none (default)."""

    BOUNDS: ClassVar[dict[str, Bound]] = {
        **dict.fromkeys(("map_size", "obs_range", "comm_range", "safe_distance", "uav_speed", "target_speed",
                         "max_turn_rate", "dt", "boundary_scale"), above(0)),
        **dict.fromkeys(("n_uavs", "n_targets", "episode_limit", "ser_anneal_episodes"), at_least(1)),
        "n_actions": at_least(2),
        "success_steps": at_least(0),  # >= episode_limit is allowed: then no UAV can succeed (bound 0)
        "target_max_turn_rate": at_least(0),
        "spawn_fraction": between(0, 1, low_open=True),
        "message_loss": between(0, 1),
        "target_motion": one_of(TARGET_MOTIONS),
    }

    def __post_init__(self) -> None:
        check_fields(self)  # each value in its field's type and bound (numpy scalars, 3.0 from YAML), or an error
        validate(self)

    @property
    def center(self) -> float:
        """Both coordinates of the map centre O."""
        return self.map_size / 2

    def replace(self, **overrides: Any) -> EnvConfig:
        """A copy with the named parameters changed (validated like the constructor)."""
        return make_config(self, **overrides)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


PARAMETERS = tuple(f.name for f in fields(EnvConfig))


def validate(cfg: EnvConfig) -> None:
    """Raise SwarmtrackError naming the first parameter whose value is impossible given the others (each
    field's type and bound are checked first, by ``check_fields``)."""
    if cfg.ser_distance <= cfg.safe_distance:
        raise SwarmtrackError(
            f"ser_distance must be > safe_distance ({cfg.safe_distance}), got {cfg.ser_distance!r}"
        )
    if cfg.failure_step < -1:  # a bound of one field, written out so that its line says what -1 means
        raise SwarmtrackError(f"failure_step must be -1 (no failure) or a step >= 0, got {cfg.failure_step}")
    if cfg.failure_step >= 0 and not 1 <= cfg.failed_uavs < cfg.n_uavs:
        raise SwarmtrackError(f"failed_uavs must be between 1 and n_uavs - 1 ({cfg.n_uavs - 1}), got {cfg.failed_uavs}")


def _preset(n: int, map_size: float, spawn_fraction: float = 0.25) -> EnvConfig:
    return EnvConfig(n_uavs=n, n_targets=n, map_size=map_size, spawn_fraction=spawn_fraction)


# The paper's Table 5 scenarios. The plain presets start everything in the central quarter-side square
# (the reading under which the paper's figures 7a and 8a are possible); the -uniform twins spawn over
# the whole map, the other reading of "initialized randomly". See docs/model.md (presets).
SCENARIOS: dict[str, EnvConfig] = {
    "3v3": _preset(3, 2000.0),
    "5v5": _preset(5, 5000.0),
    "10v10": _preset(10, 10000.0),
    "3v3-uniform": _preset(3, 2000.0, 1.0),
    "5v5-uniform": _preset(5, 5000.0, 1.0),
    "10v10-uniform": _preset(10, 10000.0, 1.0),
}


def make_config(base: str | EnvConfig = "3v3", **overrides: Any) -> EnvConfig:
    """The preset (or config) ``base`` with ``overrides`` applied; unknown names raise ValueError."""
    if isinstance(base, str):
        if base not in SCENARIOS:
            raise SwarmtrackError(f"unknown scenario {base!r}; known: {', '.join(SCENARIOS)}")
        base = SCENARIOS[base]
    elif not isinstance(base, EnvConfig):
        raise SwarmtrackError(f"the scenario must be a preset name ({', '.join(SCENARIOS)}) or an EnvConfig, "
                              f"got {base!r}")
    unknown = sorted(set(overrides) - set(PARAMETERS))
    if unknown:
        raise SwarmtrackError(f"unknown environment parameter {unknown[0]!r}; known: {', '.join(PARAMETERS)}")
    return dataclasses.replace(base, **overrides)


def ser_weight(episodes_done: int, cfg: EnvConfig) -> float:
    """kappa = max(1 - e / ser_anneal_episodes, 0), e = training episodes completed before this one."""
    if episodes_done < 0:
        raise SwarmtrackError(f"episodes_done must be >= 0, got {episodes_done}")
    return max(1.0 - episodes_done / cfg.ser_anneal_episodes, 0.0)


__all__ = ["EnvConfig", "SCENARIOS", "PARAMETERS", "TARGET_MOTIONS", "make_config", "ser_weight", "validate"]
