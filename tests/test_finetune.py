"""Fine-tuning (``train --init-from``): which weights a new run starts from, and what it refuses."""

from __future__ import annotations

import pytest
import torch
import yaml
from helpers import same

from swarmtrack.cli import main
from swarmtrack.train import Run, RunSpec
from swarmtrack.train.checkpoint import latest_checkpoint, load_state

TINY = ["episode_limit=10", "num_envs=2", "batch_size=4", "buffer_size=50", "eval_interval=20", "eval_episodes=2",
        "checkpoint_interval=20"]


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    """A 2v2 entity-set FMASAC run trained for 40 steps (two checkpoints)."""
    out = tmp_path_factory.mktemp("finetune") / "src"
    assert main(["train", "--algo", "fmasac", "--steps", "40", "--out", str(out), "--no-progress", "--set",
                 "n_uavs=2", "n_targets=2", "hidden_dim=8", "encoder=sets", *TINY]) == 0
    return out


def weights(state: dict, name: str) -> list[torch.Tensor]:
    return list(state["learner"][name].values())


def test_another_swarm_size_keeps_the_agent_networks_and_temperature_and_a_fresh_mixer(source, tmp_path):
    spec = RunSpec.fine_tuned(source, {"n_uavs": 3, "n_targets": 3}, total_steps=20)
    assert spec.algo == "fmasac" and spec.algo_config.hidden_dim == 8 and spec.algo_config.encoder == "sets"
    run = Run.create(tmp_path / "ft", spec)
    saved = load_state(latest_checkpoint(source))
    for name in ("actor", "critic", "target_actor", "target_critic"):
        assert same(list(run.learner.networks[name].state_dict().values()), weights(saved, name))
    assert torch.equal(run.learner.log_alpha.detach(), saved["learner"]["log_alpha"])
    mixer_inputs = saved["learner"]["mixer"]["hyper_w.0.weight"].shape[1]
    assert run.learner.networks["mixer"].hyper_w[0].in_features != mixer_inputs  # the state is sized by n, m
    # a fresh optimiser: no moments carried over
    assert not run.learner.actor_opt.state_dict()["state"]
    record = yaml.safe_load((tmp_path / "ft" / "config.yaml").read_text())["init_from"]
    assert record["copied"] == ["actor", "critic", "target_actor", "target_critic", "temperature"]
    assert record["env_steps"] == 40 and record["checkpoint"] == "step_000000040" and len(record["sha256"]) == 64
    run.close()


def test_the_same_size_copies_every_network_and_a_named_checkpoint_is_used(source, tmp_path):
    first = source / "checkpoints" / "step_000000020"
    spec = RunSpec.fine_tuned(first, {}, total_steps=20)
    run = Run.create(tmp_path / "ft", spec)
    assert set(run.spec.init_from["copied"]) == {*run.learner.networks, "temperature"}
    assert same(list(run.learner.mixer.state_dict().values()), weights(load_state(first), "mixer"))
    assert not same(list(run.learner.actor.state_dict().values()), weights(load_state(latest_checkpoint(source)),
                                                                            "actor"))
    run.close()


def test_a_resume_before_the_first_checkpoint_starts_from_the_source_again(source, tmp_path):
    run = Run.create(tmp_path / "ft", RunSpec.fine_tuned(source, {"n_uavs": 3}, total_steps=20))
    run.close()  # killed before any checkpoint
    again = Run.resume(tmp_path / "ft")
    assert again.env_steps == 0
    assert same(list(again.learner.actor.state_dict().values()), weights(load_state(latest_checkpoint(source)),
                                                                          "actor"))
    again.close()


def test_a_changed_source_file_is_refused_on_restart(source, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(source, copy)
    run = Run.create(tmp_path / "ft", RunSpec.fine_tuned(copy, {}, total_steps=20))
    run.close()
    state = latest_checkpoint(copy) / "state.pt"
    state.write_bytes(state.read_bytes() + b"x")
    with pytest.raises(ValueError, match="has changed since this run recorded it"):
        Run.resume(tmp_path / "ft")


def test_refusals_name_the_problem(source, tmp_path, capsys):
    with pytest.raises(ValueError, match="does not fit this run's actor"):  # fixed slots of another size
        Run.create(tmp_path / "a", RunSpec.fine_tuned(source, {"encoder": "slots", "n_uavs": 3}))
    with pytest.raises(ValueError, match="does not fit this run's actor"):
        Run.create(tmp_path / "b", RunSpec.fine_tuned(source, {"hidden_dim": 16}))
    assert not (tmp_path / "a" / "config.yaml").exists() and not (tmp_path / "b" / "config.yaml").exists()
    with pytest.raises(ValueError, match="trained fmasac, whose weights mappo cannot use"):
        RunSpec.fine_tuned(source, {}, algo="mappo")
    with pytest.raises(ValueError, match="not a run folder"):
        RunSpec.fine_tuned(tmp_path, {})
    assert main(["train", "--init-from", str(source), "--resume", str(source)]) == 2
    assert "--init-from" in capsys.readouterr().err
    assert main(["train", "--init-from", str(tmp_path / "nothing"), "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not a run folder" in err


def test_cli_fine_tunes_on_another_size_and_says_what_it_copied(source, tmp_path, capsys):
    out = tmp_path / "ft"
    assert main(["train", "--init-from", str(source), "--scenario", "3v3", "--steps", "20", "--out", str(out),
                 "--no-progress", "--set", *TINY]) == 0
    err = capsys.readouterr().err
    assert "(3 UAVs, 3 targets" in err and "copied actor, critic, target_actor, target_critic, temperature" in err
    spec = RunSpec.load(out)
    assert spec.scenario == "3v3" and spec.env_config.n_uavs == 3 and spec.algo_config.encoder == "sets"
    assert spec.init_from["run"] == str(source)
