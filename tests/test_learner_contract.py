"""A new learner is one class and one registry line: a toy learner defined here trains, resumes,
evaluates and renders through the same command line as the project's own. And a bug inside a
learner reaches the user as a traceback, not as a one-line "bad input"."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
import torch

from swarmtrack.algos import ALGOS, AlgoEntry
from swarmtrack.algos.base import EnvSpec, Learner, LearnerConfig, RecurrentLearner, gradient_step
from swarmtrack.cli import main


@dataclass(frozen=True)
class ToyConfig(LearnerConfig):
    """Only what the shared base needs."""


class Toy(RecurrentLearner):
    """REINFORCE-like: push up the log-probability of the actions taken, weighted by the team reward."""

    name = "toy"

    def __init__(self, spec: EnvSpec, cfg: ToyConfig, seed: int = 0):
        torch.manual_seed(seed)
        self.init_actor(spec, cfg)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.networks, self.optimizers = {"actor": self.actor}, {"actor": self.actor_opt}

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        T = batch["actions"].shape[1]
        logits, _ = self.actor(self.inputs(batch)[:, :T])
        log_pi = torch.log_softmax(logits, -1).gather(-1, batch["actions"].unsqueeze(-1)).squeeze(-1)
        loss = -(log_pi.sum(-1) * batch["reward"]).mean()
        gradient_step(self.actor_opt, loss, self.actor.parameters(), self.cfg.grad_clip)
        self.updates += 1
        return {"losses/actor": float(loss)}


class Broken(Toy):
    name = "broken"

    def update(self, batch):
        raise ValueError("an internal bug, not the user's input")


TINY = ["n_uavs=2", "n_targets=2", "episode_limit=10", "num_envs=2", "batch_size=2", "buffer_size=20",
        "hidden_dim=8", "eval_interval=20", "eval_episodes=2", "checkpoint_interval=20"]


@pytest.fixture
def registry(monkeypatch):
    monkeypatch.setitem(ALGOS, "toy", AlgoEntry(Toy, ToyConfig, about="a test learner"))  # the one line
    monkeypatch.setitem(ALGOS, "broken", AlgoEntry(Broken, ToyConfig, about="a learner with a bug"))


def test_every_learner_of_the_registry_implements_the_contract():
    for name, entry in ALGOS.items():
        assert issubclass(entry.learner, Learner), name
    with pytest.raises(TypeError):  # an update is not optional
        type("NoUpdate", (RecurrentLearner,), {"name": "x"})()


def test_a_toy_learner_trains_resumes_evaluates_and_renders(registry, tmp_path):
    out = tmp_path / "toy"
    assert main(["train", "--algo", "toy", "--steps", "20", "--out", str(out), "--no-progress", "--set", *TINY]) == 0
    assert main(["train", "--resume", str(out), "--steps", "40", "--no-progress"]) == 0
    assert (out / "checkpoints" / "step_000000040").is_dir()
    assert main(["evaluate", str(out), "--episodes", "2"]) == 0
    assert main(["render", str(out), "--out", str(tmp_path / "toy.png")]) == 0
    assert main(["config", "--algo", "toy"]) == 0


def test_a_value_error_inside_a_learner_is_a_traceback_not_bad_input(registry, tmp_path, capsys):
    with pytest.raises(ValueError, match="an internal bug"):
        main(["train", "--algo", "broken", "--steps", "40", "--out", str(tmp_path / "b"), "--no-progress",
              "--set", *TINY])
    assert "swarmtrack: error" not in capsys.readouterr().err
