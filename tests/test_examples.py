"""Every script in examples/ runs for a few iterations whenever its library is installed."""

from __future__ import annotations

import importlib.util
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
import torch

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # BenchMARL pickles the task class, by its module's name
    spec.loader.exec_module(module)
    return module


def test_torchrl_collector_collects_whole_episodes(capsys):
    pytest.importorskip("torchrl", reason="torchrl is not installed (pip install -e '.[integrations]')")
    summary = load("torchrl_collector").main(["--num-envs", "4", "--batches", "2", "--episode-limit", "10"])
    assert 0 <= summary["tracking_fraction"] <= 1
    out = capsys.readouterr().out
    assert "batch 1: (4, 10) steps" in out


def test_sb3_supersuit_ppo_trains_and_its_workers_draw_their_own_episodes(capsys, tmp_path, monkeypatch):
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
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # where SB3's default logger makes its folder
    result = example.main(["--workers", "2", "--steps", "600", "--episode-limit", "10", "--eval-episodes", "2"])
    assert 0 <= result["tracking_fraction"] <= 1
    assert "PPO (shared) after 600 UAV-steps on 3v3" in capsys.readouterr().out
    assert not list(tmp_path.glob("SB3-*"))  # no empty log folder left behind per run


def benchmarl_example():
    pytest.importorskip("benchmarl", reason="benchmarl is not installed (pip install -e '.[benchmarl]')")
    return load("benchmarl_task")


@pytest.mark.parametrize("route", ["batched", "pettingzoo"])
def test_benchmarl_task_gives_every_worker_its_own_episodes(route):
    example = benchmarl_example()
    from torchrl.envs import SerialEnv

    def first_observations(seed):
        task = example.Swarmtrack.TRACKING.get_task(config={"scenario": "3v3", "route": route})
        make = task.get_env_fun(num_envs=2, continuous_actions=False, seed=seed, device="cpu")
        env = make() if route == "batched" else SerialEnv(2, make)  # what BenchMARL does with each route
        obs = env.reset()["agents", "observation"]
        env.close()
        return obs

    obs = first_observations(3)
    assert obs.shape[:2] == (2, 3) and not obs[0].equal(obs[1])  # worker 0's UAVs against worker 1's
    assert obs.equal(first_observations(3)) and not obs.equal(first_observations(4))


def test_benchmarl_task_can_train_each_uav_on_its_own_share():
    example = benchmarl_example()

    def rewards(credit):
        task = example.Swarmtrack.TRACKING.get_task(config={"scenario": "3v3", "credit": credit})
        env = task.get_env_fun(num_envs=4, continuous_actions=False, seed=2, device="cpu")()
        torch.manual_seed(0)  # the same random actions for both
        return env.rollout(5, break_when_any_done=False)["next", "agents", "reward"]  # [4, 5, 3, 1]

    team, own = rewards("team"), rewards("individual")
    assert (team == team[..., :1, :]).all() and not (own == own[..., :1, :]).all()
    torch.testing.assert_close(own.sum(-2), team[..., 0, :])
    for refused in ({"credit": "individual"}, {"features": "learner"}):
        task = example.Swarmtrack.TRACKING.get_task(config={"route": "pettingzoo", **refused})
        with pytest.raises(ValueError, match="the PettingZoo route gives the team reward and the raw observation only"):
            task.get_env_fun(num_envs=2, continuous_actions=False, seed=0, device="cpu")


@pytest.mark.parametrize(("algo", "route"), [("mappo", "batched"), ("qmix", "pettingzoo"), ("masac", "batched")])
def test_benchmarl_trains_and_is_scored_on_held_out_episodes(tmp_path, capsys, algo, route):
    example = benchmarl_example()
    result = example.main(["--algo", algo, "--route", route, "--frames", "400", "--frames-per-batch", "200",
                           "--train-iters", "2", "--episode-limit", "10", "--eval-episodes", "4",
                           "--out", str(tmp_path)])
    assert 0 <= result["success_rate"] <= 1 and 0 <= result["tracked_targets"] <= 3
    assert f"BenchMARL {algo} ({route}) after 400 frames on 3v3" in capsys.readouterr().out
    logged = {p.stem for p in tmp_path.glob("*/*/scalars/*.csv")}
    assert {"collection_agents_info_tracked", "collection_agents_info_collision"} <= logged  # the task's infos


def test_benchmarl_policy_is_scored_on_its_most_likely_action(tmp_path):
    example = benchmarl_example()
    from swarmtrack.env.torchrl_env import torchrl_env

    task = example.Swarmtrack.TRACKING.get_task(config={"scenario": "3v3"})
    experiment = example.experiment_for("mappo", task, 400, 0, tmp_path, frames_per_batch=200, train_iters=2)
    td = torchrl_env("3v3", num_envs=16, seed=1).reset()
    actions = example.HeldOutPolicy(experiment.policy, "mappo").act(td["agents", "observation"].numpy())
    logits = experiment.policy(td)["agents", "logits"]  # [16, 3, N_a], the same whatever is sampled
    assert actions.shape == (16, 3) and np.array_equal(actions, logits.argmax(-1).numpy())


def test_benchmarl_reads_swarmtrack_learners_features_in_training_and_on_held_out_episodes(tmp_path):
    example = benchmarl_example()
    from swarmtrack.env.torchrl_env import torchrl_env

    cfg = example.make_config("3v3")
    task = example.Swarmtrack.TRACKING.get_task(config={"scenario": "3v3", "features": "learner",
                                                        "credit": "individual"})
    featured = task.get_env_fun(num_envs=4, continuous_actions=False, seed=1, device="cpu")()
    assert featured.observation_spec["agents", "observation"].shape[-1] == example.learner_features(cfg).out_dim
    experiment = example.experiment_for("mappo", task, 400, 0, tmp_path, frames_per_batch=200, train_iters=2)
    policy = example.HeldOutPolicy(experiment.policy, "mappo", example.learner_features(cfg))
    raw, policy_td = torchrl_env(cfg, num_envs=4, seed=1), featured.reset()
    raw_td = raw.reset()
    policy.reset(4)
    for _ in range(5):  # held-out scoring reads the raw observation and featurises it as training did
        actions = policy.act(raw_td["agents", "observation"].numpy())
        assert np.array_equal(actions, experiment.policy(policy_td)["agents", "logits"].argmax(-1).numpy())
        policy_td["agents", "action"] = raw_td["agents", "action"] = torch.from_numpy(actions)
        policy_td, raw_td = featured.step(policy_td)["next"], raw.step(raw_td)["next"]
    with pytest.raises(ValueError, match="features must be 'raw' or 'learner'"):
        example.Swarmtrack.TRACKING.get_task(config={"features": "sets"}).get_env_fun(
            num_envs=1, continuous_actions=False, seed=0, device="cpu")


def test_a_stopped_benchmarl_run_resumes_from_its_newest_checkpoint_that_loads(tmp_path, capsys):
    example = benchmarl_example()
    quick = ["--frames-per-batch", "200", "--train-iters", "2", "--episode-limit", "10", "--eval-episodes", "2",
             "--out", str(tmp_path)]
    first = example.main(["--frames", "400", "--resume", *quick])  # nothing to resume yet: a fresh start
    assert first["frames"] == 400 and first["resumed_at_frames"] == 0
    (newest,) = tmp_path.glob("*/checkpoints/checkpoint_400.pt")
    assert example.latest_checkpoint(tmp_path) == newest
    again = example.main(["--frames", "800", "--resume", *quick])
    assert again["frames"] == 800 and again["resumed_at_frames"] == 400 and again["train_s_before"] > 0
    assert f"resuming from {newest} at 400 frames" in capsys.readouterr().out
    frames = (newest.parents[1] / newest.parents[1].name / "scalars" / "counters_total_frames.csv").read_text()
    assert [line.split(",")[1] for line in frames.split()] == ["200.0", "400.0", "600.0", "800.0"]  # one log
    cut = newest.parent / "checkpoint_1000.pt"
    cut.write_bytes(newest.read_bytes()[:100])  # a run killed while writing its next checkpoint
    assert example.latest_checkpoint(tmp_path) == newest.parent / "checkpoint_800.pt"
    assert "does not load" in capsys.readouterr().out


def compare_script():
    spec = importlib.util.spec_from_file_location("benchmarl_compare", EXAMPLES.parent / "scripts" /
                                                  "benchmarl_compare.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


OLD_TABLE = """| policy | seeds | success | targets tracked (of 3) | return | notes |
|---|---|---|---|---|---|
| BenchMARL MAPPO (its defaults, MLP, own share, swarmtrack's features) | 0 1 | 0.400 (0.370 0.430) | 0.96 | \
151.4 | 300,000 frames; each UAV on its own share of the reward, swarmtrack's input features (body frame, target \
memory); 23 min a run |
| BenchMARL QMIX (its defaults, MLP) | 0 | 0.000 | 0.00 | -57.4 | 300,000 frames; team reward, the observation \
as given (world frame); 14 min a run |
| tracker |  | 0.783 | 1.86 | 184.7 | no training |

BenchMARL runs: benchmarl 1.5.2, torchrl 0.11.1; swarmtrack commits 06146a0-dirty, d7645e3; AMD EPYC, 2 cores, \
one torch thread a run.
"""  # a backslash at the end of a line continues it


def test_the_benchmarl_table_outlives_its_run_folders(tmp_path, monkeypatch):
    compare = compare_script()
    for name, path in (("RUNS", tmp_path / "runs"), ("RECORD", tmp_path / "record.json"),
                       ("TABLE", tmp_path / "table.md")):
        monkeypatch.setattr(compare, name, path)
    compare.TABLE.write_text(OLD_TABLE)
    record = compare.updated_record()  # no record yet, no run folder: the old table's rows are carried
    (mappo, qmix) = record["carried"].values()
    assert (mappo["algo"], mappo["credit"], mappo["features"], mappo["frames"]) == ("mappo", "individual",
                                                                                    "learner", 300_000)
    assert mappo["seeds"] == [0, 1] and mappo["success"] == [0.370, 0.430] and mappo["mean_return"] == 151.4
    assert (qmix["algo"], qmix["credit"], qmix["features"], qmix["minutes"]) == ("qmix", "team", "raw", 14)
    assert qmix["provenance"]["commits"] == ["06146a0-dirty", "d7645e3"]

    def finish(seed: int, success: float, frames: dict) -> None:
        run = {"algo": "mappo", "seed": seed, **frames, "credit": "individual", "features": "learner",
               "success_rate": success, "tracked_targets": 1.0, "mean_return": 150.0, "wall_s": 600.0}
        folder = compare.RUNS / compare.run_name("mappo", 300_000, "individual", "learner", seed)
        folder.mkdir(parents=True)
        (folder / "held_out.json").write_text(json.dumps(run))

    def mappo_rows(record: dict) -> list[tuple[list[int], list[float]]]:
        return [(r["seeds"], r["success"]) for r in compare.rows_at(300_000, record, [])
                if r["label"].startswith("BenchMARL MAPPO")]

    finish(0, 0.5, {"frames": 300_000, "frames_collected": 306_000})
    record = compare.updated_record()
    assert mappo_rows(record) == [([0, 1], [0.370, 0.430]), ([0], [0.5])]  # seed 1 has no run yet
    finish(1, 0.6, {"frames": 306_000})  # written before frames_collected: the frames BenchMARL collected
    assert compare.updated_record()["runs"][compare.run_name("mappo", 300_000, "individual", "learner", 1)][
        "frames"] == 300_000  # the budget, from the folder's name
    for folder in compare.RUNS.iterdir():  # the run folders are lost: the record keeps their results
        (folder / "held_out.json").unlink()
    assert mappo_rows(compare.updated_record()) == [([0, 1], [0.5, 0.6])]  # the carried row gave way


def test_rllib_ppo_trains_repeats_with_its_seed_and_renders(capsys):
    """Not in CI (RLlib is a 2 GB install); README says when it last ran."""
    pytest.importorskip("ray.rllib", reason="RLlib is not installed (pip install 'ray[rllib]==2.61.0')")
    example = load("rllib_ppo")
    quick = ["--iterations", "2", "--episode-limit", "10", "--batch", "200", "--eval-episodes", "4"]
    first = example.main(quick)
    assert 0 <= first["success_rate"] <= 1
    assert example.main(quick) == first  # the same seed in one process: the same run
    assert "RLlib PPO (shared) after 2 iterations on 3v3" in capsys.readouterr().out
    env = example.make_env({"scenario": "3v3", "episode_limit": 10})
    env.reset(seed=0)
    env.render()  # RLlib's render(mode) call
