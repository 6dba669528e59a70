"""The networks' input featurisation (nn/features.py), reward scaling, and old runs loading as trained."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import yaml

from swarmtrack.algos import ALGOS, FMASAC, FMASACConfig
from swarmtrack.algos.base import EnvSpec
from swarmtrack.env import make_config, vector_env
from swarmtrack.env.observations import ObsLayout
from swarmtrack.nn import Featuriser, body_frame
from swarmtrack.nn.features import MEMORY_FEATURES
from swarmtrack.train import RunSpec
from swarmtrack.train.loop import env_spec

LAYOUT = ObsLayout(n_uavs=2, n_targets=1)  # own 4, one target 5, one teammate 6: 15 values


def hand_obs(heading: float) -> torch.Tensor:
    obs = torch.zeros(LAYOUT.obs_dim)
    obs[:4] = torch.tensor([0.2, 0.0, math.cos(heading), math.sin(heading)])  # 0.2 east of the centre
    obs[4:9] = torch.tensor([1.0, 0.5, 0.0, 0.0, 0.6])  # target seen: 0.5 east, moving north
    obs[9:15] = torch.tensor([1.0, 0.0, -0.25, -1.0, 0.0, 0.5])  # teammate 0.25 south, flying west, rate 0.5
    return obs


def test_body_frame_by_hand_for_a_uav_facing_north():
    # facing north (+y): east is to the right (-y in the body frame), north is straight ahead (+x),
    # south is behind (-x), west is to the left (+y)
    out = body_frame(hand_obs(math.pi / 2), LAYOUT).numpy()
    expected = [0.0, -0.2, 0.0, 1.0,  # own position 0.2 to the right; cos, sin of the heading kept
                1.0, 0.0, -0.5, 0.6, 0.0,  # target 0.5 to the right, moving ahead
                1.0, -0.25, 0.0, 0.0, 1.0, 0.5]  # teammate 0.25 behind, flying to the left; flags and rate kept
    np.testing.assert_allclose(out, expected, atol=1e-6)


def test_body_frame_is_the_identity_facing_east_and_a_rotation_otherwise():
    np.testing.assert_allclose(body_frame(hand_obs(0.0), LAYOUT).numpy(), hand_obs(0.0).numpy(), atol=1e-7)
    env = vector_env("3v3", num_envs=32, seed=3)
    obs, _ = env.reset()
    rng = np.random.default_rng(0)
    for _ in range(8):
        obs, *_ = env.step(rng.integers(0, 5, size=(32, 3)))
    layout = ObsLayout(3, 3)
    world = torch.as_tensor(obs)
    body = body_frame(world, layout)
    # every 2-vector keeps its length, and rotating back by +phi gives the world frame again
    pairs = [(0, 1)] + [(s + a, s + b) for s in range(layout.target_start, layout.uav_start, 5) for a, b in
                        ((1, 2), (3, 4))] + [(s + a, s + b) for s in range(layout.uav_start, layout.obs_dim, 6)
                                             for a, b in ((1, 2), (3, 4))]
    c, s = world[..., 2], world[..., 3]
    for a, b in pairs:
        torch.testing.assert_close(body[..., a].hypot(body[..., b]), world[..., a].hypot(world[..., b]))
        torch.testing.assert_close(c * body[..., a] - s * body[..., b], world[..., a], atol=1e-6, rtol=0)
    untouched = [i for i in range(layout.obs_dim) if all(i not in p for p in pairs)]
    torch.testing.assert_close(body[..., untouched], world[..., untouched])


def test_world_frame_and_opaque_observations_pass_through_and_bad_values_are_refused():
    obs = hand_obs(1.0)
    assert Featuriser("world", LAYOUT)(obs) is obs
    assert Featuriser("body", None)(obs) is obs  # an observation of some other env: no layout to rotate
    with pytest.raises(ValueError, match="obs_frame must be one of body, world"):
        Featuriser("nose", LAYOUT)
    with pytest.raises(ValueError, match="obs_frame"):
        FMASACConfig(obs_frame="nose")
    with pytest.raises(ValueError, match="observation has 14 values"):
        body_frame(obs[:14], LAYOUT)


def test_the_policy_acts_on_the_same_features_it_was_trained_on():
    # ten steps of acting, then the same episode as training sees it: every action must be the argmax
    # of the training-path logits, so the frame and the memory (stepwise while acting, one scan over
    # the sequence in training) agree
    spec = env_spec(RunSpec.from_settings("fmasac", "3v3", 0, {}).env_config)
    for frame, memory in (("body", True), ("body", False), ("world", False)):
        learner = FMASAC(spec, FMASACConfig(obs_frame=frame, target_memory=memory, hidden_dim=8,
                                            mixer_hidden_dim=8), seed=0)
        policy = learner.policy(deterministic=True)
        env = vector_env("3v3", num_envs=4, seed=1)
        obs, _ = env.reset()
        policy.reset(4)
        seen, acted = [], []
        for _ in range(10):
            seen.append(obs)
            acted.append(policy.act(obs))
            obs, *_ = env.step(acted[-1])
        batch = {"obs": torch.as_tensor(np.stack(seen, 1)), "actions": torch.as_tensor(np.stack(acted, 1))[:, :-1]}
        logits, _ = learner.actor(learner.inputs(batch))
        np.testing.assert_array_equal(np.stack(acted, 1), logits.argmax(-1).numpy())
    assert learner.features.frame == "world" and learner.features.memory is None


MEMORY_ENV = make_config("3v3", n_uavs=2, n_targets=1)  # 2000 m map, d_o 200 m, targets at 40 m/s


def memory_obs(own_xy, heading, target=None) -> torch.Tensor:
    """One UAV's observation in LAYOUT: own position in metres, heading; target (dx, dy, psi) if seen."""
    obs = torch.zeros(LAYOUT.obs_dim, dtype=torch.float64)
    obs[:4] = torch.tensor([own_xy[0] / 1000 - 1, own_xy[1] / 1000 - 1, math.cos(heading), math.sin(heading)])
    if target is not None:
        dx, dy, psi = target
        obs[4:9] = torch.tensor([1.0, dx / 200, dy / 200, 2 / 3 * math.cos(psi), 2 / 3 * math.sin(psi)])
    return obs


def memory_features(featuriser, observations):
    """The appended memory block [T, 7] of one UAV (the first of two; the second sees nothing)."""
    seq = torch.stack([torch.stack([o, memory_obs((1000, 1000), 0.0)]) for o in observations])  # [T, 2, 15]
    return featuriser(seq)[:, 0, LAYOUT.obs_dim:]


def test_target_memory_by_hand():
    world = Featuriser("world", LAYOUT, memory=True, env=MEMORY_ENV)
    assert world.out_dim == LAYOUT.obs_dim + MEMORY_FEATURES
    # step 0 nothing seen; step 1 the target is 100 m east of a UAV at (1000, 1000), heading north;
    # steps 2-3 it is out of sight while the UAV stays put: the estimate moves 40 m north a step
    obs = [memory_obs((1000, 1000), 0.0), memory_obs((1000, 1000), 0.0, (100, 0, math.pi / 2)),
           memory_obs((1000, 1000), 0.0), memory_obs((1000, 1000), 0.0)]
    mem = memory_features(world, obs).numpy()
    np.testing.assert_allclose(mem[0], np.zeros(7))  # not seen yet: all zeros
    np.testing.assert_allclose(mem[1], [1, 1, 0, math.log(1.5), 0, 1, 0], atol=1e-6)
    d = math.hypot(100, 80)  # two steps later the estimate is at (1100, 1080)
    np.testing.assert_allclose(mem[3], [1, 100 / d, 80 / d, math.log1p(d / 200), 0, 1, 0.02], atol=1e-6)
    # in the body frame of a UAV heading north the same estimate lies ahead and to the right,
    # and the target's heading is straight ahead
    body = Featuriser("body", LAYOUT, memory=True, env=MEMORY_ENV)
    obs_n = [memory_obs((1000, 1000), math.pi / 2, o) for o in (None, (100, 0, math.pi / 2), None, None)]
    np.testing.assert_allclose(memory_features(body, obs_n)[3].numpy(),
                               [1, 80 / d, -100 / d, math.log1p(d / 200), 1, 0, 0.02], atol=1e-6)


def test_target_memory_mirrors_at_the_walls_as_targets_do():
    world = Featuriser("world", LAYOUT, memory=True, env=MEMORY_ENV)
    # a target seen 20 m from the east wall, heading east: after one step it has bounced to 1980 m
    # (40 m of travel, 20 m to the wall and 20 m back), heading west
    obs = [memory_obs((1800, 1000), 0.0, (180, 0, 0.0)), memory_obs((1800, 1000), 0.0)]
    mem = memory_features(world, obs)[1].numpy()
    np.testing.assert_allclose(mem, [1, 1, 0, math.log1p(180 / 200), -1, 0, 0.01], atol=1e-6)


def test_target_memory_matches_the_tracker_policys_estimates():
    # the same dead reckoning as policies/tracker.py, checked on real episodes with turning targets
    from swarmtrack.policies import make_policy

    cfg = make_config("3v3")
    spec = env_spec(cfg)
    featuriser = spec.featuriser("world", memory=True)
    env = vector_env("3v3", num_envs=8, seed=5)
    tracker = make_policy("tracker", cfg, seed=0)
    obs, _ = env.reset()
    tracker.reset(8)
    state = featuriser.initial_state(8)
    checked, seen, stepped = 0, [], []
    for _ in range(60):
        seen.append(obs)
        feats, state = featuriser.step(torch.as_tensor(obs), state)
        stepped.append(feats)
        actions = tracker.act(obs)
        mem = feats[..., spec.obs_dim:].reshape(8, 3, 3, MEMORY_FEATURES).double()
        known = mem[..., 0] > 0
        own = (torch.as_tensor(obs[..., :2]).double() + 1) * 1000
        dist = torch.expm1(mem[..., 3]) * cfg.obs_range
        est = own[:, :, None] + dist[..., None] * mem[..., 1:3]
        np.testing.assert_allclose(est[known].numpy(), tracker.est_xy[known.numpy()], atol=0.05)
        np.testing.assert_array_equal(known.numpy(), tracker.unseen < 1 << 40)
        checked += int(known.sum())
        obs, *_ = env.step(actions)
    assert checked > 500  # most slots have been seen at some point, so the check is not vacuous
    # training's one pass over the sequence gives exactly what acting computed step by step
    torch.testing.assert_close(featuriser(torch.as_tensor(np.stack(seen, 1))), torch.stack(stepped, 1), rtol=0, atol=0)


def test_target_memory_needs_whole_sequences_and_the_environment():
    with pytest.raises(ValueError, match="environment config"):
        Featuriser("body", LAYOUT, memory=True)
    with pytest.raises(ValueError, match="sequences"):
        Featuriser("body", LAYOUT, memory=True, env=MEMORY_ENV)(hand_obs(0.0))


def test_reward_scale_scales_the_critic_targets():
    spec = EnvSpec(n_agents=2, n_actions=3, obs_dim=4, state_dim=5, episode_limit=4)
    torch.manual_seed(0)
    batch = {"obs": torch.randn(2, 5, 2, 4), "state": torch.randn(2, 5, 5),
             "actions": torch.randint(0, 3, (2, 4, 2)), "reward": torch.randn(2, 4) * 10}
    targets = {}
    for scale in (1.0, 0.25):
        learner = FMASAC(spec, FMASACConfig(reward_scale=scale, credit="team"), seed=0)
        targets[scale] = learner.soft_targets(learner.inputs(batch), batch)
    # same networks (same seed): the difference is the reward's share of the TD(lambda) target
    zero = FMASAC(spec, FMASACConfig(reward_scale=1.0, credit="team"), seed=0)
    no_reward = {**batch, "reward": torch.zeros(2, 4)}
    g0 = zero.soft_targets(zero.inputs(no_reward), no_reward)
    torch.testing.assert_close(targets[0.25] - g0, 0.25 * (targets[1.0] - g0), rtol=1e-5, atol=1e-5)
    for bad in (0.0, -1.0, float("inf")):
        with pytest.raises(ValueError, match="reward_scale"):
            FMASACConfig(reward_scale=bad)


def test_a_run_saved_before_a_setting_existed_loads_with_the_value_it_was_trained_with(tmp_path):
    spec = RunSpec.from_settings("fmasac", "3v3", 0, {})
    record = yaml.safe_load(spec.to_yaml())
    for legacy in ("obs_frame", "reward_scale", "target_memory", "credit"):
        del record["algo_config"][legacy]
    del record["train"]["relabel_ser"]
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(record))
    loaded = RunSpec.load(tmp_path)
    assert loaded.algo_config.obs_frame == "world" and loaded.algo_config.reward_scale == 1.0
    assert not loaded.algo_config.target_memory and loaded.algo_config.credit == "team"
    assert spec.algo_config.credit == "individual"
    assert not loaded.train.relabel_ser
    assert spec.algo_config.obs_frame == "body"  # today's default, for new runs only
    masac = yaml.safe_load(RunSpec.from_settings("masac", "3v3", 0, {}).to_yaml())
    del masac["algo_config"]["state_encoder"]  # a MASAC run from before the sets critic: trained flat
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(masac))
    assert RunSpec.load(tmp_path).algo_config.state_encoder == "flat"
    maddpg = yaml.safe_load(RunSpec.from_settings("maddpg", "3v3", 0, {}).to_yaml())
    del maddpg["algo_config"]["critic_input"]  # a MADDPG run from before the history critic: on the state
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(maddpg))
    assert RunSpec.load(tmp_path).algo_config.critic_input == "state"
    for name, entry in ALGOS.items():
        assert hasattr(entry.config(), "obs_frame"), name


def test_the_paper_settings_are_one_flag_away():
    paper = RunSpec.from_settings("fmasac-paper", "3v3", 0, {})
    a, t = paper.algo_config, paper.train
    # Table 4, and the inputs as the environment gives them
    assert (a.obs_frame, a.target_memory, a.actor_lr, a.critic_lr, a.target_entropy, a.target_entropy_fraction) == (
        "world", False, 1e-4, 5e-4, -1.0, None)
    assert a.credit == "team"
    assert (a.td_lambda, a.gamma, a.target_update_interval, a.reward_scale, a.learn_alpha) == (
        0.6, 0.99, 200, 1.0, True)
    assert (t.updates_per_episode, t.batch_size, t.buffer_size, t.num_envs, t.use_ser, t.relabel_ser) == (
        0.5, 64, 5000, 8, True, False)
    ours = RunSpec.from_settings("fmasac", "3v3", 0, {})
    assert (ours.algo_config.obs_frame, ours.algo_config.actor_lr, ours.algo_config.target_entropy_fraction) == (
        "body", 1e-3, 0.3)
    assert (ours.train.updates_per_episode, ours.train.batch_size, ours.train.relabel_ser) == (1.0, 32, True)
    assert RunSpec.from_settings("mappo", "3v3", 0, {}).train.num_envs == 64
    assert RunSpec.from_settings("mappo-paper", "3v3", 0, {}).train.num_envs == 16
    for algo in ("masac", "maddpg", "mappo"):
        paper_inputs = RunSpec.from_settings(f"{algo}-paper", "3v3", 0, {}).algo_config
        assert (paper_inputs.obs_frame, paper_inputs.target_memory, paper_inputs.credit, paper_inputs.encoder,
                paper_inputs.state_encoder) == ("world", False, "team", "slots", "flat")
        our_inputs = RunSpec.from_settings(algo, "3v3", 0, {}).algo_config
        assert (our_inputs.obs_frame, our_inputs.target_memory, our_inputs.credit, our_inputs.encoder) == (
            "body", True, "individual", "sets")
    assert RunSpec.from_settings("masac", "3v3", 0, {}).algo_config.state_encoder == "sets"  # ours, measured
    for algo in ("fmasac", "mappo", "maddpg"):  # the sets critic is one flag away for them (docs/learning.md)
        assert RunSpec.from_settings(algo, "3v3", 0, {}).algo_config.state_encoder == "flat"
    assert RunSpec.from_settings("maddpg", "3v3", 0, {}).algo_config.critic_input == "histories"  # ours, measured
    assert RunSpec.from_settings("maddpg-paper", "3v3", 0, {}).algo_config.critic_input == "state"
    # the ablations change one setting of the learner they ablate
    assert not RunSpec.from_settings("fmasac-paper-no-ser", "3v3", 0, {}).train.use_ser
    assert not RunSpec.from_settings("fmasac-paper-fixed-alpha", "3v3", 0, {}).algo_config.learn_alpha
    assert RunSpec.from_settings("fmasac-no-ser", "3v3", 0, {}).train.batch_size == 32


def test_replayed_rewards_carry_todays_ser_weight_when_relabelled():
    from swarmtrack.train.buffer import EpisodeBuffer

    buf = EpisodeBuffer(4, episode_limit=2, n_agents=1, obs_dim=1, state_dim=1)
    ser = np.array([[2.0, 4.0]], dtype=np.float32)
    base = np.array([[1.0, -1.0]], dtype=np.float32)
    for kappa in (1.0, 0.5):  # two episodes collected at different kappa: reward = base + kappa * ser
        buf.add({"obs": np.zeros((1, 3, 1, 1), np.float32), "state": np.zeros((1, 3, 1), np.float32),
                 "actions": np.zeros((1, 2, 1), np.int64), "reward": base + kappa * ser, "ser": ser,
                 "kappa": np.array([kappa], np.float32)})
    rng = np.random.default_rng(0)
    stored = buf.sample(64, rng)["reward"].numpy()
    assert {tuple(r) for r in stored} == {(3.0, 3.0), (2.0, 1.0)}  # as collected
    for now in (0.0, 0.25):
        relabelled = buf.sample(64, rng, kappa=now)["reward"].numpy()
        np.testing.assert_allclose(relabelled, np.repeat(base + now * ser, 64, axis=0), atol=1e-6)


def test_the_loop_relabels_with_the_kappa_of_the_next_episode(tmp_path):
    from swarmtrack.env.config import ser_weight
    from swarmtrack.train import Run

    tiny = {"n_uavs": 1, "n_targets": 1, "map_size": 800.0, "episode_limit": 10, "success_steps": 5, "num_envs": 2,
            "batch_size": 4, "buffer_size": 50, "eval_interval": 1000, "eval_episodes": 2, "hidden_dim": 8,
            "mixer_hidden_dim": 8, "ser_anneal_episodes": 10}
    for relabel in (True, False):
        run = Run.create(tmp_path / str(relabel), RunSpec.from_settings(
            "fmasac", "3v3", 0, {**tiny, "relabel_ser": relabel}, total_steps=120))
        seen = []
        original = run.buffer.sample

        def spy(batch_size, rng, kappa=None, _run=run, _sample=original, _seen=seen):
            _seen.append((_run.episodes, kappa))
            return _sample(batch_size, rng, kappa)

        run.buffer.sample = spy
        run.train(progress=False)
        assert seen
        for episodes, kappa in seen:
            assert kappa == (ser_weight(episodes, run.spec.env_config) if relabel else None)
        run.close()
