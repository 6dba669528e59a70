"""The observation and global-state layouts: the one place they are documented.

A UAV's observation (paper section 4.2.1) is a flat float32 vector of ``obs_dim = 4 + 5m + 6(n-1)``
values, the same in the batched core and the PettingZoo wrapper:

| slice | size | contents |
|---|---|---|
| own | 4 | ``(x - L/2)/(L/2)``, ``(y - L/2)/(L/2)``, ``cos(phi)``, ``sin(phi)`` |
| target slot k (k = 0..m-1) | 5 | ``present``, ``dx/d_o``, ``dy/d_o``, ``vx/v``, ``vy/v`` |
| UAV slot s (the other UAVs in index order) | 6 | ``present``, ``dx/d_c``, ``dy/d_c``, ``vx/v``, ``vy/v``, ``a(t-1)/a_max`` |

A target slot is filled when that target is within ``obs_range`` (d_ik <= d_o), a UAV slot when that
UAV is within ``comm_range``; otherwise the slot is all zeros (``present`` = 0 is the mask). ``dx, dy``
are the other's position minus the observer's: the paper's absolute x, y re-expressed relative to the
UAV's own position (which is in the observation, so no information is added or lost), and scaled so
that every present value lies in [-1, 1]. Slot k always holds target k, so identities are stable.

The learners do not have to see these numbers as they are: their input featurisation
(``swarmtrack/nn/features.py``, setting ``obs_frame``) rotates every relative vector above, and the own
position, into the UAV's heading frame by default; ``obs_frame=world`` feeds this layout unchanged.

The global state for critics and mixers is ``state_dim = 5n + 4m + 1`` values: for each UAV
``x, y`` (scaled as above), ``cos, sin`` of its heading and ``a(t-1)/a_max``; for each target
``x, y, cos, sin``; then ``t / T``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import EnvConfig
from .kernels import (  # the values per block, defined once, where the kernels that write them compile them in
    OWN_FEATURES,
    TARGET_FEATURES,
    TARGET_STATE_FEATURES,
    UAV_FEATURES,
    UAV_STATE_FEATURES,
)


@dataclass(frozen=True)
class ObsLayout:
    """Named views into the flat observation vector."""

    n_uavs: int
    n_targets: int

    @classmethod
    def of(cls, cfg: EnvConfig) -> ObsLayout:
        return cls(cfg.n_uavs, cfg.n_targets)

    @property
    def target_start(self) -> int:
        return OWN_FEATURES

    @property
    def uav_start(self) -> int:
        return OWN_FEATURES + TARGET_FEATURES * self.n_targets

    @property
    def obs_dim(self) -> int:
        return self.uav_start + UAV_FEATURES * (self.n_uavs - 1)

    @property
    def state_dim(self) -> int:
        return UAV_STATE_FEATURES * self.n_uavs + TARGET_STATE_FEATURES * self.n_targets + 1

    def own(self, obs: np.ndarray) -> np.ndarray:
        """[..., 4]: own position and heading."""
        return obs[..., :OWN_FEATURES]

    def targets(self, obs: np.ndarray) -> np.ndarray:
        """[..., m, 5]: (present, dx, dy, vx, vy) per target slot."""
        block = obs[..., self.target_start : self.uav_start]
        return block.reshape(*obs.shape[:-1], self.n_targets, TARGET_FEATURES)

    def uavs(self, obs: np.ndarray) -> np.ndarray:
        """[..., n-1, 6]: (present, dx, dy, vx, vy, last rate) per other-UAV slot."""
        block = obs[..., self.uav_start : self.obs_dim]
        return block.reshape(*obs.shape[:-1], self.n_uavs - 1, UAV_FEATURES)

    def target_mask(self, obs: np.ndarray) -> np.ndarray:
        return self.targets(obs)[..., 0] > 0.5

    def uav_mask(self, obs: np.ndarray) -> np.ndarray:
        return self.uavs(obs)[..., 0] > 0.5

    def bounds(self, cfg: EnvConfig) -> tuple[np.ndarray, np.ndarray]:
        """Elementwise low/high of the observation (for Gymnasium Box spaces)."""
        low = np.full(self.obs_dim, -1.0, dtype=np.float32)
        high = np.ones(self.obs_dim, dtype=np.float32)
        speed_ratio = cfg.target_speed / cfg.uav_speed
        targets = slice(self.target_start, self.uav_start)
        low[targets] = np.tile([0.0, -1.0, -1.0, -speed_ratio, -speed_ratio], self.n_targets)
        high[targets] = np.tile([1.0, 1.0, 1.0, speed_ratio, speed_ratio], self.n_targets)
        uav_mask_idx = self.uav_start + UAV_FEATURES * np.arange(self.n_uavs - 1)
        low[uav_mask_idx] = 0.0
        return low, high
