"""Input featurisation: the environment's observation as the networks see it.

The observation (``env/observations.py``) gives every relative vector in the world frame: a
target's offset ``dx, dy`` and velocity ``vx, vy``, a neighbour's offset and velocity, and the
UAV's own position from the map centre. A UAV steers relative to its own nose, so a network fed
world-frame vectors must first learn the trigonometry that turns them into "left" and "right".

``frame = "body"`` rotates each of those 2-vectors by minus the UAV's heading phi (read from the
observation's own ``cos phi, sin phi``), so that +x points along the nose and +y to its left:

    (u, v) -> (cos(phi) u + sin(phi) v, -sin(phi) u + cos(phi) v)

Nothing is added or lost: the heading stays in the input, so the rotation can be undone, presence
flags and the neighbours' last turn rates pass through, and the input size is unchanged.
``frame = "world"`` passes the observation through as it is (the paper's setting).
"""

from __future__ import annotations

import torch

from ..env.observations import OWN_FEATURES, TARGET_FEATURES, UAV_FEATURES, ObsLayout

FRAMES = ("body", "world")

# Column pairs that are 2-vectors, inside each block of the layout.
OWN_VECTORS = ((0, 1),)  # position from the map centre
TARGET_VECTORS = ((1, 2), (3, 4))  # offset, velocity
UAV_VECTORS = ((1, 2), (3, 4))  # offset, velocity


def _rotate_block(block: torch.Tensor, pairs, cos: torch.Tensor, sin: torch.Tensor) -> torch.Tensor:
    """block [..., k, F]; cos, sin [..., 1] -> the block with each column pair rotated by -phi."""
    out = block.clone()
    for a, b in pairs:
        u, v = block[..., a], block[..., b]
        out[..., a] = cos * u + sin * v
        out[..., b] = -sin * u + cos * v
    return out


def body_frame(obs: torch.Tensor, layout: ObsLayout) -> torch.Tensor:
    """obs [..., obs_dim] in the world frame -> the same values with every 2-vector in the UAV's frame."""
    if obs.shape[-1] != layout.obs_dim:
        raise ValueError(f"observation has {obs.shape[-1]} values, the layout {layout} has {layout.obs_dim}")
    lead = obs.shape[:-1]
    cos, sin = obs[..., 2:3], obs[..., 3:4]  # [..., 1]
    own = _rotate_block(obs[..., :OWN_FEATURES].unsqueeze(-2), OWN_VECTORS, cos, sin).reshape(*lead, -1)
    targets = obs[..., layout.target_start : layout.uav_start].reshape(*lead, layout.n_targets, TARGET_FEATURES)
    uavs = obs[..., layout.uav_start :].reshape(*lead, layout.n_uavs - 1, UAV_FEATURES)
    targets = _rotate_block(targets, TARGET_VECTORS, cos, sin).reshape(*lead, -1)
    uavs = _rotate_block(uavs, UAV_VECTORS, cos, sin).reshape(*lead, -1)
    return torch.cat([own, targets, uavs], dim=-1)


class Featuriser:
    """obs -> network input features, for one frame and layout (layout None: an opaque observation of
    some other environment, always passed through)."""

    def __init__(self, frame: str, layout: ObsLayout | None):
        if frame not in FRAMES:
            raise ValueError(f"obs_frame must be one of {', '.join(FRAMES)}, got {frame!r}")
        self.frame, self.layout = frame, layout

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        if self.frame == "world" or self.layout is None:
            return obs
        return body_frame(obs, self.layout)
