"""The shared training loop: run folders, checkpoints, exact resume, SIGKILL safety, the CLI verbs."""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from helpers import hold_run_lock, settings_for

from swarmtrack.algos import ALGOS
from swarmtrack.cli import main
from swarmtrack.env.config import PARAMETERS as ENV_PARAMETERS
from swarmtrack.train import Run, RunSpec, TrainConfig, load_trained_policy
from swarmtrack.train.checkpoint import latest_checkpoint, load_state
from swarmtrack.train.loop import RunBusyError

# A tiny run: 1 UAV, 1 target, 10-step episodes, 2 episodes per rollout, updates from the 4th episode.
TINY = {"n_uavs": 1, "n_targets": 1, "map_size": 800.0, "episode_limit": 10, "success_steps": 5,
        "num_envs": 2, "batch_size": 4, "buffer_size": 50, "updates_per_episode": 1.0, "eval_interval": 40,
        "eval_episodes": 4, "checkpoint_interval": 20, "hidden_dim": 8, "mixer_hidden_dim": 8,
        "target_update_interval": 4}


def tiny_spec(steps: int = 120, seed: int = 0, algo: str = "fmasac", **extra) -> RunSpec:
    entry = ALGOS[algo]
    names = {f.name for f in dataclasses.fields(entry.config)} | {f.name for f in dataclasses.fields(TrainConfig)}
    settings = {k: v for k, v in {**TINY, **extra}.items() if k in names or k in ENV_PARAMETERS}
    settings.setdefault("num_envs", 2)
    return RunSpec.from_settings(algo, "3v3", seed, settings_for(algo, settings), total_steps=steps)


def read_metrics(run_dir: Path) -> list[dict[str, str]]:
    with open(run_dir / "metrics.csv", newline="") as f:
        return list(csv.DictReader(f))


def learner_params(run: Run) -> list[torch.Tensor]:
    return [p.detach().clone() for m in run.learner.networks.values() for p in m.parameters()]


def test_run_folder_holds_config_metrics_events_checkpoints(tmp_path):
    run = Run.create(tmp_path / "r", tiny_spec())
    run.train(progress=False)
    d = tmp_path / "r"
    cfg = yaml.safe_load((d / "config.yaml").read_text())
    assert cfg["algo"] == "fmasac" and cfg["env"]["n_uavs"] == 1 and cfg["train"]["total_steps"] == 120
    assert cfg["algo_config"]["actor_lr"] == 1e-3 and cfg["provenance"]["swarmtrack"]
    rows = read_metrics(d)
    assert [int(r["env_steps"]) for r in rows] == [40, 80, 120]
    assert all(r["success_rate"] != "" and r["losses/critic"] != "" for r in rows[1:])
    assert any(p.name.startswith("events") for p in (d / "tb").iterdir())
    ckpt = latest_checkpoint(d)
    assert ckpt.name == "step_000000120" and len(list((d / "checkpoints").glob("step_*"))) == 2
    state = load_state(ckpt)  # weights_only: plain tensors and values
    assert state["env_steps"] == 120 and state["episodes"] == 12


def test_same_seed_same_run_and_a_different_seed_differs(tmp_path):
    runs = []
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        run = Run.create(tmp_path / name, tiny_spec(80, seed=seed))
        run.train(progress=False)
        runs.append(run)
    assert all(torch.equal(x, y) for x, y in zip(learner_params(runs[0]), learner_params(runs[1]), strict=True))
    assert not all(torch.equal(x, y) for x, y in zip(learner_params(runs[0]), learner_params(runs[2]), strict=True))


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_resume_continues_exactly(tmp_path, monkeypatch, algo):
    whole = Run.create(tmp_path / "whole", tiny_spec(algo=algo))
    whole.train(progress=False)

    calls = {"n": 0}
    original = Run._iteration

    def dies_on_the_fourth_rollout(self):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt  # as a kill would, after the checkpoint at 60 steps
        original(self)

    monkeypatch.setattr(Run, "_iteration", dies_on_the_fourth_rollout)
    broken = Run.create(tmp_path / "broken", tiny_spec(algo=algo))
    with pytest.raises(KeyboardInterrupt):
        broken.train(progress=False)
    monkeypatch.setattr(Run, "_iteration", original)
    resumed = Run.resume(tmp_path / "broken")
    assert resumed.env_steps == 60 and resumed.buffer.size == (6 if resumed.learner.off_policy else 0)
    (record,) = [json.loads(line) for line in (tmp_path / "broken" / "resumes.jsonl").read_text().splitlines()]
    assert record["env_steps"] == 60 and "commit" in record
    resumed.train(progress=False)
    assert all(torch.equal(x, y) for x, y in zip(learner_params(whole), learner_params(resumed), strict=True))
    assert getattr(resumed.learner, "alpha", None) == getattr(whole.learner, "alpha", None)
    ckpts = lambda d: sorted(p.name for p in (d / "checkpoints").glob("step_*"))  # noqa: E731
    assert ckpts(tmp_path / "whole") == ckpts(tmp_path / "broken")  # no extra checkpoint after resuming
    drop = {"wall_time"}
    strip = [{k: v for k, v in r.items() if k not in drop} for r in read_metrics(tmp_path / "whole")]
    assert strip == [{k: v for k, v in r.items() if k not in drop} for r in read_metrics(tmp_path / "broken")]


def test_resume_drops_rows_logged_after_the_last_checkpoint(tmp_path):
    run = Run.create(tmp_path / "r", tiny_spec(checkpoint_interval=80))
    run.train(progress=False)  # checkpoints at 80 and 120
    rows = read_metrics(tmp_path / "r")
    with open(tmp_path / "r" / "metrics.csv", "a") as f:  # a row from beyond the checkpoint, as after a kill
        f.write("160,16,1.0,0,0,0,0,0,0,0,,,,,\n")
    resumed = Run.resume(tmp_path / "r")
    assert resumed.env_steps == 120
    assert read_metrics(tmp_path / "r") == rows


def test_kill_9_at_any_moment_leaves_a_loadable_checkpoint(tmp_path):
    """SIGKILL the CLI at several moments; each resume continues; metrics stay monotone without duplicates."""
    out = tmp_path / "run"
    settings = [f"--set={k}={v}" for k, v in {**TINY, "episode_limit": 20, "checkpoint_interval": 40,
                                                 "eval_interval": 40}.items()]
    base = [sys.executable, "-m", "swarmtrack.cli", "train"]
    cmd = [*base, "--algo", "fmasac", "--steps", "2400", "--out", str(out), "--no-progress", *settings]
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    rng = np.random.default_rng(0)
    kills = 0
    for attempt in range(6):  # five kills at random moments (start-up included), then a run to the end
        started = (out / "config.yaml").exists()  # a kill during start-up may come before anything is written
        proc = subprocess.Popen([*base, "--resume", str(out), "--no-progress"] if started else cmd, env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            limit = 600.0 if attempt == 5 else float(rng.uniform(1.0, 3.0) if attempt == 0 else rng.uniform(2.0, 7.0))
            proc.wait(timeout=limit)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            kills += 1
            ckpt = latest_checkpoint(out)
            if ckpt is not None:
                load_state(ckpt)  # always loadable
            continue
        assert proc.returncode == 0, proc.stderr.read().decode()[-2000:]
        if (out / "checkpoints" / "latest").exists() and load_state(latest_checkpoint(out))["env_steps"] == 2400:
            break
    assert kills >= 1
    steps = [int(r["env_steps"]) for r in read_metrics(out)]
    assert steps == sorted(set(steps)) and steps[-1] == 2400
    assert load_state(latest_checkpoint(out))["env_steps"] == 2400
    # TensorBoard, read back with its own reader, has the same points: none dropped, none twice
    events = tb_steps(out)
    assert events["eval/success_rate"] == steps and events["train/mean_return"] == steps
    assert not list((out / "checkpoints").glob(".*.tmp"))


def test_a_run_folder_is_trained_by_one_process_at_a_time(tmp_path, capsys):
    """While another process holds a run, resuming it is refused with one line naming that process, and
    nothing in the folder changes; the lock dies with its holder (SIGKILL too), so it never blocks a
    later resume."""
    folder = tmp_path / "r"
    run = Run.create(folder, tiny_spec(120))
    while run.env_steps < 40:
        run._iteration()
    run.evaluate_and_log()
    run.checkpoint()
    run.close()
    before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file() and p.name != ".lock"}
    holder = hold_run_lock(folder)
    try:
        with pytest.raises(RunBusyError, match=f"being trained by another process \\(pid {holder.pid}\\)"):
            Run.resume(folder)
        assert main(["train", "--resume", str(folder), "--no-progress"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"pid {holder.pid}" in err[0]
        assert {p: p.read_bytes() for p in folder.rglob("*") if p.is_file() and p.name != ".lock"} == before
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    resumed = Run.resume(folder)  # the holder is gone, and so is its lock
    resumed.train(progress=False)
    assert resumed.env_steps == 120


def test_trained_policy_loads_and_acts(tmp_path):
    run = Run.create(tmp_path / "r", tiny_spec(40))
    run.train(progress=False)
    spec, policy = load_trained_policy(tmp_path / "r")
    policy.reset(3)
    actions = policy.act(np.zeros((3, 1, run.env.obs_dim), dtype=np.float32))
    assert actions.shape == (3, 1) and spec.algo == "fmasac"


def test_cli_train_evaluate_render_and_bad_input(tmp_path, capsys):
    out = tmp_path / "cli"
    sets = [x for k, v in TINY.items() for x in ("--set", f"{k}={v}")]
    assert main(["train", "--algo", "fmasac-fixed-alpha", "--steps", "40", "--out", str(out), "--no-progress",
                 *sets, "--set", "encoder=slots"]) == 0  # fixed slots: refused on another swarm size below
    assert yaml.safe_load((out / "config.yaml").read_text())["algo_config"]["learn_alpha"] is False
    assert main(["evaluate", str(out), "--episodes", "5"]) == 0
    rec = yaml.safe_load((out / "eval.json").read_text())
    assert rec["policy"] == str(out) and rec["episodes"] == 5 and rec["deterministic"] is True
    assert main(["evaluate", str(out), "--episodes", "5", "--stochastic", "--out", str(tmp_path / "s.json")]) == 0
    assert main(["render", str(out), "--out", str(tmp_path / "ep.png")]) == 0
    capsys.readouterr()
    config_before = (out / "config.yaml").read_text()
    for argv, pattern in [
        (["train", "--algo", "fmasac", "--out", str(out)], "already holds a run"),
        (["train", "--algo", "nope"], "unknown algo 'nope'"),
        (["train", "--algo", "fmasac", "--set", "actor_lr=fast"], "actor_lr must be a number"),
        (["train", "--algo", "fmasac", "--set", "algo.bogus=1"], "unknown algo setting 'bogus'"),
        (["train", "--resume", str(tmp_path / "missing")], "not a run folder"),
        (["evaluate", str(out), "--scenario", "5v5"], "cannot act with 5 UAVs, 5 targets and 5 actions"),
        (["evaluate", str(out), "--policy", "greedy"], "either RUN_DIR or --policy"),
    ]:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and pattern in err, (argv, err)
    assert (out / "config.yaml").read_text() == config_before


def test_ablations_change_one_setting(tmp_path):
    for algo, check in (("fmasac-no-ser", lambda s: not s.train.use_ser and s.algo_config.learn_alpha),
                        ("fmasac-fixed-alpha", lambda s: s.train.use_ser and not s.algo_config.learn_alpha),
                        ("fmasac", lambda s: s.train.use_ser and s.algo_config.learn_alpha)):
        assert check(RunSpec.from_settings(algo, "3v3", 0, {}))
    run = Run.create(tmp_path / "noser", RunSpec.from_settings("fmasac-no-ser", "3v3", 0, TINY, total_steps=20))
    seen = []
    original = run.env.reset

    def spy(seed=None, options=None):
        seen.append(np.asarray(options["kappa"]).copy())
        return original(seed=seed, options=options)

    run.env.reset = spy
    run.train(progress=False)
    assert seen and all((k == 0).all() for k in seen)


def test_resume_with_steps_extends_a_finished_run_and_never_cuts_one_back(tmp_path, capsys):
    out = tmp_path / "ext"
    sets = [x for k, v in TINY.items() for x in ("--set", f"{k}={v}")]
    assert main(["train", "--algo", "fmasac", "--steps", "40", "--out", str(out), "--no-progress", *sets]) == 0
    first = (out / "config.yaml").read_text()
    assert main(["train", "--resume", str(out), "--steps", "20"]) == 2
    assert "never cut back" in capsys.readouterr().err and (out / "config.yaml").read_text() == first
    assert main(["train", "--resume", str(out), "--steps", "80", "--no-progress"]) == 0
    record = yaml.safe_load((out / "config.yaml").read_text())
    assert record["train"]["total_steps"] == 80
    assert record["provenance"] == yaml.safe_load(first)["provenance"]  # still the commit that started it
    assert latest_checkpoint(out).name == "step_000000080"
    steps = [int(r["env_steps"]) for r in read_metrics(out)]
    assert steps == sorted(set(steps)) and steps[-1] == 80
    last = json.loads((out / "resumes.jsonl").read_text().splitlines()[-1])
    assert (last["env_steps"], last["total_steps"]) == (40, 80)
    assert main(["train", "--resume", str(out), "--set", "gamma=0.9"]) == 2
    assert "give no --algo, --set or --init-from" in capsys.readouterr().err


def tb_steps(run_dir: Path) -> dict[str, list[int]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run_dir / "tb"))
    acc.Reload()
    return {tag: [e.step for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def test_tensorboard_keeps_one_point_per_step_through_a_crash_and_resume(tmp_path):
    import shutil

    spec = tiny_spec(steps=80, checkpoint_interval=40, eval_interval=20, keep_checkpoints=5)
    run = Run.create(tmp_path / "tb", spec)
    run.train(progress=False)
    run.close()
    # as if killed after the events of steps 60 and 80 but before the checkpoint at 80 was written
    shutil.rmtree(tmp_path / "tb" / "checkpoints" / "step_000000080")
    (tmp_path / "tb" / "checkpoints" / "latest").write_text("step_000000040")
    resumed = Run.resume(tmp_path / "tb")
    assert resumed.env_steps == 40
    resumed.train(progress=False)
    resumed.close()
    steps = tb_steps(tmp_path / "tb")
    assert {"eval/success_rate", "train/mean_return", "loss/critic"} <= set(steps)
    assert steps["eval/success_rate"] == [20, 40, 60, 80]  # none dropped (40 kept), none twice (60, 80)
    events = list((tmp_path / "tb" / "tb").iterdir())
    noop = Run.resume(tmp_path / "tb")  # finished: nothing to train, no new event file
    noop.train(progress=False)
    noop.close()
    assert sorted((tmp_path / "tb" / "tb").iterdir()) == sorted(events)


def test_an_on_policy_run_writes_no_replay_buffer_and_resumes_without_warning(tmp_path, capsys):
    from swarmtrack.cli import main

    out = tmp_path / "mappo"
    tiny = ["n_uavs=2", "n_targets=2", "episode_limit=10", "num_envs=2", "hidden_dim=8", "eval_interval=20",
            "eval_episodes=2", "checkpoint_interval=20"]
    assert main(["train", "--algo", "mappo", "--steps", "20", "--out", str(out), "--no-progress", "--set", *tiny]) == 0
    assert list(out.rglob("state.pt")) and not list(out.rglob("buffer.npz"))
    capsys.readouterr()
    assert main(["train", "--resume", str(out), "--steps", "40", "--no-progress"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_reward_safe_distance_changes_the_training_reward_only(tmp_path, capsys):
    """train.reward_safe_distance=D trains exactly as the environment override safe_distance=D would
    (the same weights), while the run's environment, and so its evaluations, keep the preset's 400 m."""
    two = {"n_uavs": 2, "n_targets": 1}
    runs = {}
    for name, extra in (("env", {"safe_distance": 150.0}), ("train", {"reward_safe_distance": 150.0}),
                        ("preset", {})):
        runs[name] = Run.create(tmp_path / name, tiny_spec(80, **two, **extra))
        runs[name].train(progress=False)
    same_weights = [torch.equal(x, y) for x, y in zip(learner_params(runs["env"]), learner_params(runs["train"]),
                                                       strict=True)]
    assert all(same_weights)
    assert not all(torch.equal(x, y) for x, y in zip(learner_params(runs["env"]), learner_params(runs["preset"]),
                                                      strict=True))
    saved = yaml.safe_load((tmp_path / "train" / "config.yaml").read_text())
    assert saved["env"]["safe_distance"] == 400.0 and saved["train"]["reward_safe_distance"] == 150.0
    assert RunSpec.load(tmp_path / "train").training_env_config.safe_distance == 150.0
    assert runs["train"].env.config.safe_distance == 150.0 and runs["train"].spec.env_config.safe_distance == 400.0
    # the same policy at each evaluation, scored on two rewards: the same successes, the preset's return
    by_env, by_train = read_metrics(tmp_path / "env"), read_metrics(tmp_path / "train")
    assert [r["success_rate"] for r in by_env] == [r["success_rate"] for r in by_train]
    assert [r["mean_return"] for r in by_env] != [r["mean_return"] for r in by_train]
    tiny = [f"{k}={v}" for k, v in {**TINY, **two}.items()]
    assert main(["train", "--algo", "fmasac", "--steps", "20", "--set", *tiny, "reward_safe_distance=150",
                 "--out", str(tmp_path / "cli"), "--no-progress"]) == 0
    assert "trains on a reward with safe distance 150 m; evaluations score the environment's (400 m)" in \
        capsys.readouterr().err
    for bad, why in (("0", "reward_safe_distance must be > 0"), ("5000", "ser_distance must be > safe_distance"),
                     ("far", "must be a number")):
        args = ["train", "--algo", "fmasac", "--set", f"reward_safe_distance={bad}", "--out", str(tmp_path / "x")]
        assert main(args) == 2
        err = capsys.readouterr().err
        assert "reward_safe_distance" in err and why in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_reward_pair_weight_scales_the_pair_penalty_of_the_training_reward_only(tmp_path, capsys):
    """train.reward_pair_weight=w adds (w - 1) x each UAV's collision term to what the learner is paid, in
    the team reward and in each UAV's share alike, and leaves the episode metrics on the environment's own
    reward. Checked by linearity on the same episodes: weight 0 removes the term, weight 3 adds it twice."""
    from swarmtrack.env import make_config, vector_env
    from swarmtrack.policies import make_policy
    from swarmtrack.train.rollout import collect_episodes

    cfg = make_config("3v3")  # UAVs start within 500 m of each other, inside the 400 m penalty often
    rolled = {}
    for weight in (0.0, 1.0, 3.0):
        rolled[weight] = collect_episodes(vector_env(cfg, num_envs=4, seed=5), make_policy("random", cfg, seed=1),
                                          np.full(4, 0.5), pair_weight=weight)
    (zero, m0), (one, m1), (three, m3) = rolled[0.0], rolled[1.0], rolled[3.0]
    penalty = one["reward"] - zero["reward"]  # the team's collision terms, summed over the UAVs, each step
    assert penalty.min() < -0.5 and penalty.max() <= 0.0
    np.testing.assert_allclose(three["reward"] - one["reward"], 2 * penalty, atol=1e-4)
    np.testing.assert_allclose(three["agent_reward"] - one["agent_reward"],
                               2 * (one["agent_reward"] - zero["agent_reward"]), atol=1e-4)
    for episodes in (zero, three):
        np.testing.assert_allclose(episodes["agent_reward"].sum(-1), episodes["reward"], atol=1e-4)
        np.testing.assert_array_equal(episodes["obs"], one["obs"])
    np.testing.assert_array_equal(m0.returns, m1.returns)
    np.testing.assert_array_equal(m3.returns, m1.returns)
    tiny = [f"{k}={v}" for k, v in TINY.items()]
    assert main(["train", "--algo", "fmasac", "--steps", "20", "--set", *tiny, "reward_pair_weight=10",
                 "--out", str(tmp_path / "cli"), "--no-progress"]) == 0
    assert "pair penalty weighted 10; evaluations score the environment's (weight 1)" in capsys.readouterr().err
    assert yaml.safe_load((tmp_path / "cli" / "config.yaml").read_text())["train"]["reward_pair_weight"] == 10.0
    assert RunSpec.load(tmp_path / "cli").train.reward_pair_weight == 10.0
    args = ["train", "--algo", "fmasac", "--set", "reward_pair_weight=-1", "--out", str(tmp_path / "x")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "reward_pair_weight" in err and len(err.strip().splitlines()) == 1 and not (tmp_path / "x").exists()
