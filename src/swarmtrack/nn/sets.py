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

import math
from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from ..env.observations import OWN_FEATURES, TARGET_FEATURES, TARGET_STATE_FEATURES, UAV_FEATURES, UAV_STATE_FEATURES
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
        """x [..., in] -> (own and last action [..., 4 + N_a], target tokens [..., m, F_t] as the tuple of
        their parts (the observation's block and, with memory, the memory's: joined only for the tokens
        that are encoded), their mask, neighbour tokens [..., n - 1, 6], their mask)."""
        m, k = self.n_targets, self.n_uavs - 1
        lead = x.shape[:-1]
        t0 = OWN_FEATURES
        u0 = t0 + TARGET_FEATURES * m
        m0 = u0 + UAV_FEATURES * k
        a0 = m0 + (MEMORY_FEATURES * m if self.memory else 0)
        expected = a0 + self.n_actions + self.n_uavs
        if x.shape[-1] != expected:
            raise SwarmtrackError(f"agent input has {x.shape[-1]} values, the layout {self} has {expected}")
        targets = (x[..., t0:u0].reshape(*lead, m, TARGET_FEATURES),)
        target_mask = targets[0][..., 0] > 0.5
        if self.memory:
            targets += (x[..., m0:a0].reshape(*lead, m, MEMORY_FEATURES),)
            target_mask = target_mask | (targets[1][..., 0] > 0.5)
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


def encode_and_pool(layer: nn.Linear, tokens: torch.Tensor | tuple[torch.Tensor, ...],
                    mask: torch.Tensor) -> torch.Tensor:
    """masked_pool(relu(layer(tokens)), mask), computed on the masked-in tokens only.

    tokens [..., k, F] (or a tuple of parts [..., k, F_i], joined along F), mask [..., k] -> [..., 2H].
    A masked-out token adds nothing to the mean or the max, so it need not go through the layer: on
    10v10 about one token in ten is in sight or remembered, and the dense form spent most of an
    update encoding and pooling empty slots (docs/speed.md). The max is the dense form's to the bit;
    the mean and the gradients differ from it only in the order of a sum (``tests/test_sets.py``)."""
    parts = tokens if isinstance(tokens, tuple) else (tokens,)
    lead, k = mask.shape[:-1], mask.shape[-1]
    rows = math.prod(lead)
    H = layer.out_features
    where = mask.reshape(-1).nonzero().squeeze(1)  # the masked-in tokens, in order
    owner = where // k  # the set each belongs to
    chosen = torch.cat([part.reshape(-1, part.shape[-1]).index_select(0, where) for part in parts], -1)  # [P, F]
    h = F.relu(layer(chosen))  # [P, H]
    total = h.new_zeros(rows, H).index_add(0, owner, h)
    count = torch.bincount(owner, minlength=rows).clamp(min=1).to(h.dtype)
    # include_self: the max starts at 0, an empty set's value; no token is negative after the ReLU
    peak = h.new_zeros(rows, H).scatter_reduce(0, owner.unsqueeze(1).expand(-1, H), h, "amax", include_self=True)
    return torch.cat([total / count.unsqueeze(1), peak], -1).reshape(*lead, 2 * H)


class EntitySetEncoder(nn.Module):
    """Flat agent input -> [..., hidden]: the UAV's own values and the pooled target and neighbour sets,
    mixed by one Linear layer (the recurrent network applies its ReLU and GRU after it)."""

    time_major = True  # the tokens are gathered row by row, so a [T, B, ...] view of the input costs no copy

    def __init__(self, layout: InputLayout, hidden_dim: int):
        super().__init__()
        self.layout = layout  # not a weight: another layout (swarm size) can use the same weights
        self.target = nn.Linear(layout.target_token, hidden_dim)
        self.neighbour = nn.Linear(UAV_FEATURES, hidden_dim)
        self.mix = nn.Linear(OWN_FEATURES + layout.n_actions + 4 * hidden_dim, hidden_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        own, targets, target_mask, uavs, uav_mask = self.layout.split(x)
        pooled = (encode_and_pool(self.target, targets, target_mask), encode_and_pool(self.neighbour, uavs, uav_mask))
        # mix([own | pooled targets | pooled neighbours]) as the sum of each part through its columns of the
        # weight: the same layer, without writing (and back-propagating) the joined 265-wide input
        a, width = own.shape[-1], pooled[0].shape[-1]
        weight, lead = self.mix.weight, own.shape[:-1]
        out = torch.addmm(self.mix.bias, own.reshape(-1, a), weight[:, :a].T)
        for k, part in enumerate(pooled):
            out = out + part.reshape(-1, width) @ weight[:, a + k * width : a + (k + 1) * width].T
        return out.reshape(*lead, -1)


@dataclass(frozen=True)
class StateLayout:
    """Where each part sits in the global state: [UAVs (x, y, cos, sin, last rate) | targets (x, y, cos,
    sin) | t/T] (env/observations.py)."""

    n_uavs: int
    n_targets: int

    def split(self, state: torch.Tensor):
        """state [..., S] -> (UAVs [..., n, 5], targets [..., m, 4], time [..., 1])."""
        n, m = self.n_uavs, self.n_targets
        u1 = UAV_STATE_FEATURES * n
        t1 = u1 + TARGET_STATE_FEATURES * m
        if state.shape[-1] != t1 + 1:
            raise ValueError(f"the state has {state.shape[-1]} values, the layout {self} has {t1 + 1}")
        lead = state.shape[:-1]
        return (state[..., :u1].reshape(*lead, n, UAV_STATE_FEATURES),
                state[..., u1:t1].reshape(*lead, m, TARGET_STATE_FEATURES), state[..., t1:])


class StateSetEncoder(nn.Module):
    """Global state -> one embedding per UAV [..., n, H], seen from that UAV: its own values and the time,
    the other UAVs and every target as sets of tokens (their position relative to it, heading, and a
    UAV's last turn), each set through one Linear layer and ReLU and pooled by mean and max, mixed by
    one Linear layer and ReLU. No weight depends on n or m, and permuting UAVs or targets permutes the
    embeddings the same way (``tests/test_sets.py``).

    With ``action_dim`` > 0 (MADDPG's critic) each UAV's token also carries an action (one-hot): UAV i's
    own token ``own_actions[..., i, :]``, and its token in the others' sets ``other_actions[..., i, :]``,
    so that a critic can put a sampled action in UAV i's own view beside the others' stored ones."""

    def __init__(self, layout: StateLayout, hidden_dim: int, action_dim: int = 0):
        super().__init__()
        self.layout = layout  # not a weight
        self.action_dim = action_dim
        self.own = nn.Linear(UAV_STATE_FEATURES + 1 + action_dim, hidden_dim)
        self.uav = nn.Linear(UAV_STATE_FEATURES + action_dim, hidden_dim)
        self.target = nn.Linear(TARGET_STATE_FEATURES, hidden_dim)
        self.mix = nn.Linear(5 * hidden_dim, hidden_dim)

    def forward(self, state: torch.Tensor, own_actions: torch.Tensor | None = None,
                other_actions: torch.Tensor | None = None) -> torch.Tensor:
        """state [..., S] (and, with action_dim, own_actions and other_actions [..., n, A]) -> [..., n, H]."""
        uavs, targets, time = self.layout.split(state)
        n = uavs.shape[-2]
        own_values = torch.cat([uavs, time[..., None, :].expand(*uavs.shape[:-1], 1)], -1)
        seen_values = uavs[..., 2:]  # what another UAV sees of one, besides its relative position
        if self.action_dim:
            if own_actions is None or other_actions is None:
                raise ValueError("this state encoder reads every UAV's action: give own_actions and other_actions")
            lead = torch.broadcast_shapes(uavs.shape[:-1], own_actions.shape[:-1], other_actions.shape[:-1])
            own_values = torch.cat([own_values.expand(*lead, -1), own_actions.expand(*lead, -1)], -1)
            seen_values = torch.cat([seen_values.expand(*lead, -1), other_actions.expand(*lead, -1)], -1)
        lead = seen_values.shape[:-2]
        here = uavs[..., :, None, :2]  # [..., n, 1, 2]
        others = torch.cat([(uavs[..., None, :, :2] - here).expand(*lead, n, n, 2),
                            seen_values[..., None, :, :].expand(*lead, n, n, seen_values.shape[-1])], -1)
        not_self = ~torch.eye(n, dtype=torch.bool).expand(*lead, n, n)
        seen = torch.cat([targets[..., None, :, :2] - here,
                          targets[..., None, :, 2:].expand(*uavs.shape[:-1], targets.shape[-2], 2)], -1)
        own = F.relu(self.own(own_values))
        pooled_uavs = masked_pool(F.relu(self.uav(others)), not_self)
        pooled_targets = masked_pool(F.relu(self.target(seen)), torch.ones(seen.shape[:-1], dtype=torch.bool))
        return F.relu(self.mix(torch.cat([own, pooled_uavs, pooled_targets.expand(*lead, n, -1)], -1)))


def pool_others(tokens: torch.Tensor) -> torch.Tensor:
    """tokens [..., n, H] >= 0 -> [..., n, 2H]: for each i, the mean and the max over the tokens j != i
    (zeros for a single UAV). The leave-one-out max is the largest token unless that is i's own, then
    the second largest; no [n, n] tensor is made."""
    n = tokens.shape[-2]
    if n == 1:
        return tokens.new_zeros(*tokens.shape[:-1], 2 * tokens.shape[-1])
    mean = (tokens.sum(-2, keepdim=True) - tokens) / (n - 1)
    top, where = tokens.topk(2, dim=-2)  # [..., 2, H]
    own = torch.arange(n, device=tokens.device).reshape(n, 1)
    peak = torch.where(where[..., :1, :] == own, top[..., 1:, :], top[..., :1, :])
    return torch.cat([mean, peak], -1)


class SetMonotonicMixer(nn.Module):
    """The linear monotonic mixer with set hypernetworks: Q_tot = sum_i w_i(s) Q_i + b(s), with
    w_i = |head_w(e_i)| from UAV i's state embedding and b from the mean embedding, so that one set of
    weights mixes any swarm (``encoder=sets``)."""

    def __init__(self, layout: StateLayout, hidden_dim: int):
        super().__init__()
        self.encode = StateSetEncoder(layout, hidden_dim)
        self.hyper_w = nn.Linear(hidden_dim, 1)
        self.hyper_b = nn.Linear(hidden_dim, 1)

    def weights(self, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """state [..., S] -> (w [..., n] >= 0, b [...])."""
        e = self.encode(state)
        return self.hyper_w(e).squeeze(-1).abs(), self.hyper_b(e.mean(-2)).squeeze(-1)

    def forward(self, q: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        w, b = self.weights(state)
        return (w * q).sum(-1) + b


class SetValue(nn.Module):
    """A centralised value from the set state embedding: one value per UAV [..., n] (individual credit),
    or one for the team [...] from the mean embedding."""

    def __init__(self, layout: StateLayout, hidden_dim: int, per_uav: bool):
        super().__init__()
        self.encode = StateSetEncoder(layout, hidden_dim)
        self.head = nn.Sequential(nn.Linear(hidden_dim, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, 1))
        self.per_uav = per_uav

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        e = self.encode(state)
        return self.head(e if self.per_uav else e.mean(-2)).squeeze(-1)
