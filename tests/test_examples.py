"""Every script in examples/ runs for a few iterations whenever its library is installed."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_torchrl_collector_collects_whole_episodes(capsys):
    pytest.importorskip("torchrl", reason="torchrl is not installed (pip install -e '.[integrations]')")
    summary = load("torchrl_collector").main(["--num-envs", "4", "--batches", "2", "--episode-limit", "10"])
    assert 0 <= summary["tracking_fraction"] <= 1
    out = capsys.readouterr().out
    assert "batch 1: (4, 10) steps" in out


def test_sb3_supersuit_ppo_trains_and_its_workers_draw_their_own_episodes(capsys):
    for library in ("stable_baselines3", "supersuit"):
        pytest.importorskip(library, reason=f"{library} is not installed (pip install -e '.[integrations]')")
    example = load("sb3_supersuit_ppo")

    def first_observations(seed):
        venv = example.make_vec_env("3v3", workers=2, seed=seed, episode_limit=10)
        obs = venv.reset()  # worker 0's UAVs are entries 0-2, worker 1's 3-5
        venv.close()
        return obs

    obs = first_observations(3)
    assert obs.shape[0] == 6 and not np.array_equal(obs[:3], obs[3:])
    assert np.array_equal(obs, first_observations(3)) and not np.array_equal(obs, first_observations(4))
    result = example.main(["--workers", "2", "--steps", "600", "--episode-limit", "10", "--eval-episodes", "2"])
    assert 0 <= result["tracking_fraction"] <= 1
    assert "PPO (shared) after 600 UAV-steps on 3v3" in capsys.readouterr().out
