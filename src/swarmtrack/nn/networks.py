"""Per-agent recurrent networks and the linear monotonic mixer of FMASAC.

Agent inputs follow the pymarl convention: observation, last action (one-hot; zeros before the first
action) and agent id (one-hot). Shapes are batch-first ``[B, T, n, ...]`` outside the networks;
``nn.GRU`` runs time-first over ``B * n`` sequences, from a zero state over whole episodes, and the
same module steps one time step at a time when acting.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F


def agent_inputs(obs: torch.Tensor, last_action: torch.Tensor, n_actions: int) -> torch.Tensor:
    """obs [..., n, D], last_action [..., n] long (-1 = none yet) -> [..., n, D + N_a + n]."""
    n = obs.shape[-2]
    onehot = F.one_hot(last_action.clamp(min=0), n_actions).to(obs.dtype)
    onehot = onehot * (last_action >= 0).unsqueeze(-1).to(obs.dtype)
    ids = torch.eye(n, dtype=obs.dtype, device=obs.device).expand(*obs.shape[:-1], n)
    return torch.cat([obs, onehot, ids], dim=-1)


class RecurrentAgentNet(nn.Module):
    """input -> encoder -> ReLU -> GRU -> Linear(n_out): an actor's logits or a critic's Q per action.

    The encoder is one Linear layer over the flat input (fixed slots), unless another module is given
    (``sets.EntitySetEncoder``: the same weights for every target and neighbour slot)."""

    def __init__(self, input_dim: int, n_out: int, hidden_dim: int = 64, per_step: bool = False,
                 encoder: nn.Module | None = None):
        super().__init__()
        self.hidden_dim = hidden_dim
        self.per_step = per_step  # unroll whole episodes as a GRUCell loop (the benchmark's reference)
        self.encoder = encoder if encoder is not None else nn.Linear(input_dim, hidden_dim)
        self.gru = nn.GRU(hidden_dim, hidden_dim)
        self.head = nn.Linear(hidden_dim, n_out)

    def forward(self, x: torch.Tensor, h0: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """x [B, T, n, in] (whole episodes from a zero state, or T = 1 with h0) -> ([B, T, n, out], h)."""
        B, T, n, _ = x.shape
        if self.per_step and h0 is None and T > 1:
            return unroll_per_step(self, x), None
        if getattr(self.encoder, "time_major", False):  # it reads a time-major view as cheaply: no copy after
            z = F.relu(self.encoder(x.transpose(0, 1))).reshape(T, B * n, self.hidden_dim)
        else:
            z = F.relu(self.encoder(x)).permute(1, 0, 2, 3).reshape(T, B * n, self.hidden_dim)
        y, h = self.gru(z, h0)
        out = self.head(y).reshape(T, B, n, -1).permute(1, 0, 2, 3)
        return out, h

    def initial_state(self, batch: int) -> torch.Tensor:
        """Zero hidden state for `batch` = B * n sequences: [1, B * n, H]."""
        return torch.zeros(1, batch, self.hidden_dim)


def unroll_per_step(net: RecurrentAgentNet, x: torch.Tensor) -> torch.Tensor:
    """The same forward as `net(x)`, as a plain per-step GRUCell loop sharing the GRU's weights.

    The reference implementation a fused GRU is checked and benchmarked against.
    """
    B, T, n, _ = x.shape
    cell = nn.GRUCell(net.hidden_dim, net.hidden_dim)
    cell.weight_ih, cell.weight_hh = net.gru.weight_ih_l0, net.gru.weight_hh_l0
    cell.bias_ih, cell.bias_hh = net.gru.bias_ih_l0, net.gru.bias_hh_l0
    z = F.relu(net.encoder(x))
    h = torch.zeros(B * n, net.hidden_dim, dtype=x.dtype)
    outs = []
    for t in range(T):
        h = cell(z[:, t].reshape(B * n, -1), h)
        outs.append(net.head(h).reshape(B, n, -1))
    return torch.stack(outs, dim=1)


class LinearMonotonicMixer(nn.Module):
    """Q_tot(s, a) = sum_i w_i(s) Q_i(tau_i, a_i) + b(s), w_i(s) = |hyper_w(s)| (paper eq. 20-21).

    No activation on the mixing itself, so Q_tot is linear and monotonic in every Q_i, and the
    expectations over the factored policy are exact.
    """

    def __init__(self, state_dim: int, n_agents: int, hidden_dim: int = 64):
        super().__init__()
        self.hyper_w = nn.Sequential(nn.Linear(state_dim, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, n_agents))
        self.hyper_b = nn.Sequential(nn.Linear(state_dim, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, 1))

    def weights(self, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """state [..., S] -> (w [..., n] >= 0, b [...])."""
        return self.hyper_w(state).abs(), self.hyper_b(state).squeeze(-1)

    def forward(self, q: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """q [..., n] (each agent's Q of its own action), state [..., S] -> Q_tot [...]."""
        w, b = self.weights(state)
        return (w * q).sum(-1) + b


class ActorSet(nn.Module):
    """One shared recurrent actor, or one per agent (same interface)."""

    def __init__(self, spec, hidden_dim: int, separate: bool, per_step: bool = False, make_encoder=None):
        super().__init__()
        count = spec.n_agents if separate else 1
        self.nets = nn.ModuleList(RecurrentAgentNet(spec.input_dim, spec.n_actions, hidden_dim, per_step,
                                                    make_encoder() if make_encoder else None)
                                  for _ in range(count))
        self.hidden_dim = hidden_dim

    def forward(self, x: torch.Tensor, h0: torch.Tensor | None = None):
        if len(self.nets) == 1:
            return self.nets[0](x, h0)
        n = x.shape[2]
        B = x.shape[0]
        hs = None if h0 is None else h0.reshape(1, B, n, -1)
        outs = [net(x[:, :, i : i + 1], None if hs is None else hs[:, :, i].contiguous()) for i, net in
                enumerate(self.nets)]
        logits = torch.cat([o for o, _ in outs], dim=2)
        if any(hh is None for _, hh in outs):  # whole-episode per-step unrolls return no state
            return logits, None
        h = torch.stack([hh.reshape(1, B, -1) for _, hh in outs], dim=2).reshape(1, B * n, -1)
        return logits, h

    def initial_state(self, batch: int) -> torch.Tensor:
        return torch.zeros(1, batch, self.hidden_dim)
