"""The committed pretrained/ policies load with evaluate and give exactly the numbers recorded beside them:
the table's (evaluation seed 12345, in each eval.json) and the check on new episodes (checks.json)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from swarmtrack.eval import EVAL_SEED
from swarmtrack.eval.evaluate import evaluate
from swarmtrack.train import load_trained_policy

PRETRAINED = Path(__file__).resolve().parents[1] / "pretrained"
CHECKS = json.loads((PRETRAINED / "checks.json").read_text()) if (PRETRAINED / "checks.json").exists() else []


def test_pretrained_policies_are_committed():
    names = {c["policy"] for c in CHECKS}
    assert "fmasac_3v3" in names
    for name in names:
        folder = PRETRAINED / name
        assert not list(folder.rglob("buffer.npz"))
        assert sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()) < 5e6


@pytest.fixture
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as the grid's workers and `swarmtrack evaluate`
    yield
    torch.set_num_threads(threads)


@pytest.mark.parametrize("check", CHECKS, ids=[c["policy"] for c in CHECKS])
def test_pretrained_policy_reproduces_its_recorded_numbers(check, one_thread):
    folder = PRETRAINED / check["policy"]
    spec, policy = load_trained_policy(folder, deterministic=True)
    assert (spec.scenario, spec.algo, spec.seed) == (check["scenario"], check["algo"], check["seed"])
    table = json.loads((folder / "eval.json").read_text())
    for seed, episodes, expected in ((EVAL_SEED, table["episodes"], table),
                                     (check["new_seed"], check["new_episodes"], None)):
        got = evaluate(policy, spec.env_config, scenario=spec.scenario, overrides=spec.env_overrides,
                       policy_name=str(folder), episodes=episodes, seed=seed)
        if expected is not None:
            assert got["per_episode"] == expected["per_episode"]
        else:
            assert got["success_rate"] == check["new_success"]
            assert got["mean_return"] == pytest.approx(check["new_return"], abs=1e-9)
