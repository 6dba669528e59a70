"""Replay buffer of whole episodes (the paper's buffer of 5000 and minibatch of 64 count episodes).

Plain preallocated numpy arrays, a ring over episodes, sampled with the run's own generator. Saved
and loaded as one ``.npz`` (no pickle) so that a resumed run continues from the same buffer.

Each episode also keeps its SER term per step and the kappa it was collected with, so that a sample
can relabel the SER share of its rewards with today's kappa (``sample(..., kappa=...)``). Without that,
rewards collected while kappa was near 1 stay in a 5000-episode buffer long after kappa reached 0,
and the critic keeps paying for the spreading-out that SER shapes (seen in renders; measured in
results/learning_ablation.md).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import torch

from ..errors import SwarmtrackError

FIELDS = ("obs", "state", "actions", "reward")
SER_FIELDS = ("ser", "kappa")  # absent from buffers saved before relabelling existed: loaded as zeros
AGENT_FIELDS = ("agent_reward",)  # each UAV's share of the reward; absent from older buffers: zeros
OPTIONAL_FIELDS = SER_FIELDS + AGENT_FIELDS


class EpisodeBuffer:
    def __init__(self, capacity: int, episode_limit: int, n_agents: int, obs_dim: int, state_dim: int):
        T = episode_limit
        self.capacity = capacity
        self.data = {
            "obs": np.zeros((capacity, T + 1, n_agents, obs_dim), dtype=np.float32),
            "state": np.zeros((capacity, T + 1, state_dim), dtype=np.float32),
            "actions": np.zeros((capacity, T, n_agents), dtype=np.int64),
            "reward": np.zeros((capacity, T), dtype=np.float32),
            "ser": np.zeros((capacity, T), dtype=np.float32),
            "kappa": np.zeros(capacity, dtype=np.float32),
            "agent_reward": np.zeros((capacity, T, n_agents), dtype=np.float32),
        }
        self.size = 0
        self.next = 0  # ring position

    def add(self, episodes: dict[str, np.ndarray]) -> None:
        """Add a batch of whole episodes: obs [E, T+1, n, D], state [E, T+1, S], actions [E, T, n], reward [E, T]
        (kappa * ser included), and where given ser [E, T], kappa [E] and agent_reward [E, T, n]."""
        count = episodes["reward"].shape[0]
        idx = (self.next + np.arange(count)) % self.capacity
        for key in FIELDS + OPTIONAL_FIELDS:
            self.data[key][idx] = episodes.get(key, 0.0)
        self.next = int((self.next + count) % self.capacity)
        self.size = int(min(self.size + count, self.capacity))

    def sample(self, batch_size: int, rng: np.random.Generator, kappa: float | None = None) -> dict[str, torch.Tensor]:
        """A minibatch of whole episodes; with ``kappa``, rewards carry kappa * ser instead of the SER share
        they were collected with (and each UAV's reward 1/n of that)."""
        idx = rng.integers(0, self.size, size=batch_size)
        batch = {key: torch.from_numpy(self.data[key][idx]) for key in (*FIELDS, "agent_reward")}
        if kappa is not None:
            ser = self.data["ser"][idx]
            relabel = (np.float32(kappa) - self.data["kappa"][idx])[:, None] * ser
            batch["reward"] = torch.from_numpy(self.data["reward"][idx] + relabel)
            n = self.data["agent_reward"].shape[-1]
            batch["agent_reward"] = torch.from_numpy(self.data["agent_reward"][idx] + relabel[..., None] / n)
        return batch

    def save(self, path: Path) -> None:
        with open(path, "wb") as f:
            np.savez(f, size=self.size, next=self.next, **{k: v[: self.size] for k, v in self.data.items()})

    def load(self, path: Path) -> None:
        """Load a saved buffer; a truncated, foreign or incomplete file raises ValueError naming it."""

        try:
            self._load(path)
        except (OSError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            raise SwarmtrackError(f"cannot load the replay buffer {path}: {type(exc).__name__}: {exc}") from None

    def _load(self, path: Path) -> None:
        with np.load(path, allow_pickle=False) as z:
            size = int(z["size"])
            if size > self.capacity:
                raise SwarmtrackError(f"{path}: buffer of {size} episodes exceeds the capacity {self.capacity}")
            for key in FIELDS + OPTIONAL_FIELDS:
                if key not in z.files and key in OPTIONAL_FIELDS:
                    self.data[key][:size] = 0.0
                    continue
                if z[key].shape[1:] != self.data[key].shape[1:]:
                    raise SwarmtrackError(f"{path}: {key} has shape {z[key].shape[1:]}, "
                                          f"expected {self.data[key].shape[1:]}")
                self.data[key][:size] = z[key]
            self.size, self.next = size, int(z["next"])
