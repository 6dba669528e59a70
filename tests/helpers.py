"""Small helpers the tests share."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import torch

from swarmtrack.algos.base import EnvSpec


def random_batch(spec: EnvSpec, B: int = 4, seed: int = 0) -> dict[str, torch.Tensor]:
    """A batch of B random whole episodes shaped like the replay buffer's."""
    g = torch.Generator().manual_seed(seed)
    T, n = spec.episode_limit, spec.n_agents
    batch = {"obs": torch.randn(B, T + 1, n, spec.obs_dim, generator=g),
             "state": torch.randn(B, T + 1, spec.state_dim, generator=g),
             "actions": torch.randint(0, spec.n_actions, (B, T, n), generator=g),
             "agent_reward": torch.randn(B, T, n, generator=g)}
    return {**batch, "reward": batch["agent_reward"].sum(-1)}  # the team reward is the UAVs' sum


def params(module: torch.nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def same(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


HOLD_LOCK = ("import sys, time; from swarmtrack.train.loop import lock_run_dir; "
             "held = lock_run_dir(sys.argv[1]); print('held', flush=True); time.sleep(300)")


def hold_run_lock(folder: Path) -> subprocess.Popen:
    """Another process that holds a run folder's lock, as one training it would, until killed."""
    proc = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(folder)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


def settings_for(algo: str, settings: dict) -> dict:
    """``settings`` without the replay settings, for a learner that trains on fresh episodes (it refuses them)."""
    from swarmtrack.algos import algo_entry
    from swarmtrack.train.loop import OFF_POLICY_SETTINGS

    if algo_entry(algo).learner.off_policy:
        return dict(settings)
    return {k: v for k, v in settings.items() if k.rpartition(".")[2] not in OFF_POLICY_SETTINGS}
