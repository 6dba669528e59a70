"""The pooled planner (docs/environment.md#policies-that-need-no-training), and why it never shares."""

from __future__ import annotations

import numpy as np
import pytest

from swarmtrack.env import compute_rewards, make_config, vector_env
from swarmtrack.eval import run_episodes
from swarmtrack.policies import make_policy
from swarmtrack.policies.base import pursuit_heading, steer


def _start(env, uav_xy, target_xy, uav_heading=None, target_heading=None):
    n, m = len(uav_xy), len(target_xy)
    obs, _ = env.reset(options={
        "uav_xy": np.array([uav_xy], float), "target_xy": np.array([target_xy], float),
        "uav_heading": np.zeros((1, n)) if uav_heading is None else np.array([uav_heading], float),
        "target_heading": np.zeros((1, m)) if target_heading is None else np.array([target_heading], float)})
    return obs


def test_a_target_one_uav_sees_is_given_to_a_uav_out_of_its_range():
    # UAV 0 sees both targets; UAV 1 is 2 km away (beyond the 800 m communication range) and sees none.
    cfg = make_config("5v5", n_uavs=2, n_targets=2)
    env = vector_env(cfg, num_envs=1)
    obs = _start(env, [[2500, 2500], [2500, 4500]], [[2600, 2500], [2500, 2650]])
    pooled = make_policy("pooled", cfg)
    pooled.reset(1)
    actions = pooled.act(obs, None)  # it reads no world state
    # one target each, the least total intercept time: UAV 0 the target ahead of it, UAV 1 the other,
    # which it cannot see and no teammate in range has told it of
    np.testing.assert_array_equal(pooled.assigned, [[0, 1]])
    rel = np.array([2500.0, 2650.0]) - np.array([2500.0, 4500.0])
    want = steer(np.zeros(1), pursuit_heading(rel[None], np.zeros(1), np.zeros(1), cfg), cfg)
    assert actions[0, 1] == want[0]
    # the tracker's UAV 1 knows nothing of either target, so it searches instead
    tracker = make_policy("tracker", cfg)
    tracker.reset(1)
    tracker.act(obs)
    assert (tracker.committed[0, 1], tracker.unseen[0, 1].min()) == (-1, 1 << 40)


def test_each_target_is_held_by_one_uav_at_most():
    cfg = make_config("5v5")
    env = vector_env(cfg, num_envs=32, seed=3, seed_domain="eval")
    obs, _ = env.reset()
    policy = make_policy("pooled", cfg)
    policy.reset(32)
    held_steps = 0
    for _ in range(cfg.episode_limit):
        obs, *_ = env.step(policy.act(obs, env.snapshot()))
        for row in policy.assigned:
            held = row[row >= 0]
            assert len(np.unique(held)) == len(held)
            held_steps += len(held)
    assert held_steps > 32 * cfg.episode_limit  # it does hold targets: more than one UAV-step in five


@pytest.mark.parametrize("name", ["pooled", "tracker"])  # the two share the check (policies/base.py)
def test_acting_on_another_batch_size_without_reset_is_refused(name):
    cfg = make_config("3v3")
    env = vector_env(cfg, num_envs=4)
    obs, _ = env.reset()
    policy = make_policy(name, cfg)
    policy.reset(2)
    with pytest.raises(ValueError, match=r"reset\(4\) first"):
        policy.act(obs)


def test_sharing_sends_a_spare_uav_to_the_known_target():
    cfg = make_config("5v5", n_uavs=2, n_targets=1)
    env = vector_env(cfg, num_envs=1)
    obs = _start(env, [[2500, 2500], [2500, 3500]], [[2600, 2500]])
    alone, shared = make_policy("pooled", cfg), make_policy("pooled-share", cfg)
    for policy in (alone, shared):
        policy.reset(1)
    a, s = alone.act(obs), shared.act(obs)
    np.testing.assert_array_equal(alone.assigned, [[0, -1]])
    assert a[0, 0] == s[0, 0]
    rel = np.array([2600.0, 2500.0]) - np.array([2500.0, 3500.0])
    want = steer(np.zeros(1), pursuit_heading(rel[None], np.zeros(1), np.zeros(1), cfg), cfg)[0]
    assert s[0, 1] == want  # UAV 1 heads for UAV 0's target


@pytest.mark.parametrize("seed", range(3))
def test_a_second_uav_on_a_target_never_raises_the_team_reward(seed):
    # Brute force over geometry (docs/learning.md#any-swarm-size): UAV A tracks a target within d_o;
    # UAV B, somewhere else within d_o of the same target, adds tracking_B but costs collision to both.
    # Against B far from everyone (reward 0), the team reward never rises.
    cfg = make_config("3v3", n_uavs=2, n_targets=1)
    rng = np.random.default_rng(seed)
    B = 20000
    target = np.full((B, 1, 2), 1000.0)

    def near(k):
        r = cfg.obs_range * np.sqrt(rng.random(k))
        a = rng.uniform(-np.pi, np.pi, k)
        return np.stack([r * np.cos(a), r * np.sin(a)], -1)

    a, b = target[:, 0] + near(B), target[:, 0] + near(B)
    far = target[:, 0] + np.array([cfg.safe_distance + cfg.obs_range + 1.0, 0.0])
    both = compute_rewards(cfg, np.stack([a, b], 1), target)
    alone = compute_rewards(cfg, np.stack([a, np.broadcast_to(far, a.shape)], 1), target)
    gain = both["reward"] - alone["reward"]
    assert (alone["collision"] == 0).all() and (alone["tracking"][:, 1] == 0).all()
    assert gain.max() <= 1e-9
    # by hand: the gain is (d_AB - d_Bk) / d_o - 1 <= d_Ak / d_o - 1 <= 0
    d_ab = np.linalg.norm(a - b, axis=-1)
    d_bk = np.linalg.norm(b - target[:, 0], axis=-1)
    np.testing.assert_allclose(gain, (d_ab - d_bk) / cfg.obs_range - 1.0, atol=1e-9)


def test_pooling_tracks_more_distinct_targets_than_the_tracker_on_5v5():
    cfg = make_config("5v5")
    tracker = run_episodes(make_policy("tracker", cfg), cfg, episodes=30, seed=99)
    pooled = run_episodes(make_policy("pooled", cfg), cfg, episodes=30, seed=99)
    shared = run_episodes(make_policy("pooled-share", cfg), cfg, episodes=30, seed=99)
    assert pooled.tracked_targets.mean() > tracker.tracked_targets.mean() + 0.3
    assert pooled.returns.mean() > tracker.returns.mean()
    assert shared.success_rate > pooled.success_rate + 0.15  # sharing is what buys success


def test_crowds_of_three_or_more_can_out_earn_one_uav():
    # The pair penalty charges each UAV for its nearest teammate only, and at most 1.5 a step.
    target = np.array([[[1000.0, 1000.0]]])
    # three UAVs 120 degrees apart, 190 m from the target: tracking 2 - 190/200 = 1.05 each, and each pair
    # 190 * sqrt(3) = 329.1 m apart: collision 329.1/400 - 1.5 = -0.677 each
    ring = 1000.0 + 190.0 * np.stack([np.cos(np.radians([0, 120, 240])), np.sin(np.radians([0, 120, 240]))], -1)
    three = compute_rewards(make_config("3v3", n_uavs=3, n_targets=1), ring[None], target)
    np.testing.assert_allclose(three["tracking"], np.full((1, 3), 1.05), atol=1e-9)
    np.testing.assert_allclose(three["collision"], np.full((1, 3), 190 * np.sqrt(3) / 400 - 1.5), atol=1e-9)
    assert three["reward"][0] == pytest.approx(3 * (1.05 + 190 * np.sqrt(3) / 400 - 1.5))  # 1.118 > 1.05 alone
    # five UAVs on top of the target: tracking 2, collision -1.5 each: 2.5 against 2 for one alone
    five = compute_rewards(make_config("3v3", n_uavs=5, n_targets=1), np.repeat(target, 5, axis=1), target)
    assert five["reward"][0] == pytest.approx(2.5)
    # a pair on top of it earns 2 * 0.5 = 1, less than one UAV alone
    two = compute_rewards(make_config("3v3", n_uavs=2, n_targets=1), np.repeat(target, 2, axis=1), target)
    assert two["reward"][0] == pytest.approx(1.0)
