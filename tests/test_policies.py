"""The untrained policies: interface, decentralisation, and that the oracle really tracks."""

from __future__ import annotations

import numpy as np
import pytest

from swarmtrack.env import make_config, vector_env
from swarmtrack.eval import evaluate, run_episodes
from swarmtrack.policies import POLICIES, make_policy
from swarmtrack.policies.base import intercept_time, pursuit_heading, steer


@pytest.mark.parametrize("overrides", [{}, {"n_uavs": 1, "n_targets": 1}, {"n_uavs": 4, "n_targets": 2}])
@pytest.mark.parametrize("name", sorted(POLICIES))
def test_policy_interface(name, overrides):
    cfg = make_config("3v3", **overrides)
    n = cfg.n_uavs
    env = vector_env(cfg, num_envs=4)
    obs, _ = env.reset()
    policy = make_policy(name, cfg)
    policy.reset(4)
    world = env.snapshot() if policy.privileged else None
    actions = policy.act(obs, world)
    assert actions.shape == (4, n) and actions.dtype.kind == "i"
    assert actions.min() >= 0 and actions.max() < cfg.n_actions
    env.step(actions)


def test_unknown_policy():
    with pytest.raises(ValueError, match="unknown policy 'nope'"):
        make_policy("nope", make_config("3v3"))


def test_greedy_reads_only_its_own_observation():
    cfg = make_config("3v3")
    env = vector_env(cfg, num_envs=16, seed=4)
    obs, _ = env.reset()
    greedy = make_policy("greedy", cfg)
    assert not greedy.privileged
    full = greedy.act(obs)
    # each UAV's action is a function of its own row: acting on one UAV's observation alone agrees
    for i in range(3):
        single = greedy.act(np.repeat(obs[:, i : i + 1], 3, axis=1))[:, 0]
        np.testing.assert_array_equal(single, full[:, i])


def test_steer_picks_the_closest_turn():
    cfg = make_config("3v3")  # turns per step: -30, -15, 0, 15, 30 degrees
    heading = np.zeros(5)
    desired = np.radians([-90.0, -14.0, 2.0, 20.0, 170.0])
    np.testing.assert_array_equal(steer(heading, desired, cfg), [0, 1, 2, 3, 4])


def test_intercept_time_by_hand():
    cfg = make_config("3v3")
    # target 1000 m ahead moving away at 40: closing at 20 m/s -> 50 s; moving towards: 1000/100 = 10 s
    rel = np.array([[1000.0, 0.0], [1000.0, 0.0]])
    np.testing.assert_allclose(intercept_time(rel, np.array([0.0, np.pi]), cfg), [50.0, 10.0])


@pytest.mark.parametrize("motion", ["straight", "random_turn", "evasive"])
def test_pursuit_holds_a_40mps_target_within_sensing_range(motion):
    # One UAV starting within 150 m of its target, in a map too large for walls to matter.
    B = 400
    env = vector_env("3v3", num_envs=B, seed=5, n_uavs=1, n_targets=1, target_motion=motion, map_size=20000.0)
    rng = np.random.default_rng(0)
    target = np.full((B, 1, 2), 10000.0)
    env.reset(options={"uav_xy": target + rng.uniform(-100, 100, (B, 1, 2)), "target_xy": target})
    dist = []
    for _ in range(100):
        rel = env.target_xy - env.uav_xy
        desired = pursuit_heading(rel, env.target_heading, env.uav_heading, env.config)
        _, _, _, _, info = env.step(steer(env.uav_heading, desired, env.config))
        dist.append(info["nearest_target_distance"][:, 0])
    dist = np.array(dist)  # [T, B]
    success = ((dist <= 200).sum(0) > 70).mean()
    assert success >= 0.99
    # after it has caught up (25 steps), the UAV is within 200 m on nearly every step
    assert (dist[25:] <= 200).mean() >= (0.999 if motion != "random_turn" else 0.99)


def test_heuristics_are_ordered_on_3v3():
    cfg = make_config("3v3")
    rates = {name: run_episodes(make_policy(name, cfg), cfg, episodes=50).success_rate for name in POLICIES}
    assert rates["random"] < 0.05
    assert rates["greedy"] > rates["random"] + 0.2
    assert rates["oracle"] >= 0.95


def test_evaluate_record_matches_the_interface():
    cfg = make_config("3v3")
    rec = evaluate(make_policy("greedy", cfg), cfg, scenario="3v3", overrides={}, policy_name="greedy",
                   episodes=5, seed=7)
    for key in ("scenario", "overrides", "policy", "episodes", "seed", "deterministic", "mean_return",
                "return_std", "success_rate", "tracked_targets", "reachability_bound", "per_episode"):
        assert key in rec
    assert len(rec["per_episode"]) == 5
    ep = rec["per_episode"][0]
    assert set(ep) == {"return", "uav_tracking_steps", "tracked_targets"} and len(ep["uav_tracking_steps"]) == 3
    assert rec["mean_return"] == pytest.approx(np.mean([e["return"] for e in rec["per_episode"]]))
    terms = rec["reward_terms"]
    assert set(terms) == {"tracking", "collision", "boundary", "collision_tracking"}
    assert terms["tracking"] + terms["collision"] + terms["boundary"] == pytest.approx(rec["mean_return"])
    assert terms["collision"] <= terms["collision_tracking"] <= 0.0 < terms["tracking"]
    # the same seed gives the same record; evaluation never reuses a training episode
    again = evaluate(make_policy("greedy", cfg), cfg, scenario="3v3", overrides={}, policy_name="greedy",
                     episodes=5, seed=7)
    assert again == rec
    train = vector_env(cfg, num_envs=5, seed=7)
    test = vector_env(cfg, num_envs=5, seed=7, seed_domain="eval")
    train.reset()
    test.reset()
    assert not np.isin(train.uav_xy, test.uav_xy).any()
