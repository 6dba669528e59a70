"""Entity-set input encoder: one set of weights for every slot, so slot order and count do not matter.

With ``encoder = "slots"`` (the paper's) a network reads the flat input through one Linear layer, so
target slot k has weights of its own: what is learned about chasing target 0 must be learned again
for target 1, and the network's size is fixed by n and m. ``encoder = "sets"`` reads the same flat
input as three parts:

- the UAV itself: its own block of the observation and its last action (one-hot);
- a set of target tokens, one per target slot: the slot's observation block (present, offset,
  velocity) and, with ``target_memory``, its memory block (known, bearing, distance, heading, age);
- a set of neighbour tokens, one per other UAV: the slot's block (present, offset, velocity, last
  turn rate).

Every token of a set goes through the same Linear layer and ReLU; the set is pooled by a masked mean
and a masked max over the tokens that hold something (a target in sight or remembered, a neighbour in
communication range), an empty set giving zeros. One Linear layer then mixes the UAV's own values with
the pooled sets. (One layer per token, not two: the second doubled the update's time and the tokens
are only 5 to 12 numbers.) The agent id one-hot at the end of the input is not
read: the UAVs share one policy and tell themselves apart by what they see.

Pooling is symmetric, so permuting target slots (or neighbour slots) leaves the output unchanged, and
no weight's shape depends on n or m (``tests/test_sets.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from ..env.observations import OWN_FEATURES, TARGET_FEATURES, UAV_FEATURES
from ..errors import SwarmtrackError
from .features import MEMORY_FEATURES


@dataclass(frozen=True)
class InputLayout:
    """Where each part sits in a flat agent input: [own | targets | neighbours | memory | last action | id]."""

    n_uavs: int
    n_targets: int
    n_actions: int
    memory: bool

    @property
    def target_token(self) -> int:
        return TARGET_FEATURES + (MEMORY_FEATURES if self.memory else 0)

    def split(self, x: torch.Tensor):
        """x [..., in] -> (own and last action [..., 4 + N_a], target tokens [..., m, F_t], their mask,
        neighbour tokens [..., n - 1, 6], their mask)."""
        m, k = self.n_targets, self.n_uavs - 1
        lead = x.shape[:-1]
        t0 = OWN_FEATURES
        u0 = t0 + TARGET_FEATURES * m
        m0 = u0 + UAV_FEATURES * k
        a0 = m0 + (MEMORY_FEATURES * m if self.memory else 0)
        expected = a0 + self.n_actions + self.n_uavs
        if x.shape[-1] != expected:
            raise SwarmtrackError(f"agent input has {x.shape[-1]} values, the layout {self} has {expected}")
        targets = x[..., t0:u0].reshape(*lead, m, TARGET_FEATURES)
        target_mask = targets[..., 0] > 0.5
        if self.memory:
            memory = x[..., m0:a0].reshape(*lead, m, MEMORY_FEATURES)
            targets = torch.cat([targets, memory], -1)
            target_mask = target_mask | (memory[..., 0] > 0.5)
        uavs = x[..., u0:m0].reshape(*lead, k, UAV_FEATURES)
        own = torch.cat([x[..., :t0], x[..., a0 : a0 + self.n_actions]], -1)
        return own, targets, target_mask, uavs, uavs[..., 0] > 0.5


def masked_pool(tokens: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """tokens [..., k, H] >= 0 (after a ReLU), mask [..., k] -> [..., 2H]: the mean and the max over the
    masked-in tokens, 0 if there are none. Zeroing the masked-out tokens is enough for the max because
    no token is negative."""
    if tokens.shape[-2] == 0:
        return tokens.new_zeros(*tokens.shape[:-2], 2 * tokens.shape[-1])
    weight = mask.unsqueeze(-1).to(tokens.dtype)
    kept = tokens * weight
    mean = kept.sum(-2) / weight.sum(-2).clamp(min=1.0)
    return torch.cat([mean, kept.amax(-2)], -1)


class EntitySetEncoder(nn.Module):
    """Flat agent input -> [..., hidden]: the UAV's own values and the pooled target and neighbour sets,
    mixed by one Linear layer (the recurrent network applies its ReLU and GRU after it)."""

    def __init__(self, layout: InputLayout, hidden_dim: int):
        super().__init__()
        self.layout = layout  # not a weight: another layout (swarm size) can use the same weights
        self.target = nn.Linear(layout.target_token, hidden_dim)
        self.neighbour = nn.Linear(UAV_FEATURES, hidden_dim)
        self.mix = nn.Linear(OWN_FEATURES + layout.n_actions + 4 * hidden_dim, hidden_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        own, targets, target_mask, uavs, uav_mask = self.layout.split(x)
        return self.mix(torch.cat([own, masked_pool(F.relu(self.target(targets)), target_mask),
                                   masked_pool(F.relu(self.neighbour(uavs)), uav_mask)], -1))
