"""Section-6 metrics and the reachability bound, on hand-made episodes."""

from __future__ import annotations

import numpy as np
import pytest

from swarmtrack.env import make_config
from swarmtrack.env.metrics import EpisodeMetrics, reachable, tracked_targets, tracking_steps, uav_success

CFG = make_config("3v3")  # T = 100, success_steps = 70, v = 60, d_o = 200


def test_success_needs_more_than_success_steps():
    tracked = np.zeros((100, 2, 3), dtype=bool)  # [T, B, n]
    tracked[:70, 0, 0] = True  # exactly 70: not a success
    tracked[:71, 0, 1] = True  # 71: success
    tracked[::2, 1, 2] = True  # 50
    steps = tracking_steps(tracked)
    np.testing.assert_array_equal(steps, [[70, 71, 0], [0, 0, 50]])
    np.testing.assert_array_equal(uav_success(steps, CFG), [[False, True, False], [False, False, False]])


def test_tracked_targets_counts_targets_held_long_enough():
    seen = np.zeros((100, 2, 3), dtype=bool)  # [T, B, m]
    seen[:, 0, 0] = True
    seen[29:, 0, 1] = True  # 71 steps
    seen[30:, 0, 2] = True  # 70 steps: not counted
    seen[:, 1, :] = True
    np.testing.assert_array_equal(tracked_targets(seen, CFG), [2, 3])


def test_reachability_bound_by_hand():
    # The first tracking step must come by t = T - success_steps = 30; the UAV covers at most 60 t metres,
    # so a target sitting 60*30 + 200 = 2000 m away is (just) reachable, 2000.01 m is not.
    T = CFG.episode_limit
    uav = np.zeros((1, 4, 2))  # [B, n, 2], all UAVs at the origin
    uav[0, :, 1] = [0.0, 0.0, 0.0, 500.0]
    path = np.zeros((T + 1, 1, 1, 2))  # [T+1, B, m, 2]
    path[..., 0] = 2000.0
    ok = reachable(uav[:, :1], path, CFG)
    assert ok.tolist() == [[True]]
    path[..., 0] = 2000.01
    assert reachable(uav[:, :1], path, CFG).tolist() == [[False]]
    # A target that only comes close after step 30 does not count: near at t = 31..100, far before.
    path[..., 0] = 1e6
    path[31:, ..., 0] = 100.0
    assert reachable(uav[:, :1], path, CFG).tolist() == [[False]]
    path[30, ..., 0] = 100.0
    assert reachable(uav[:, :1], path, CFG).tolist() == [[True]]
    # success_steps >= T: nobody can succeed
    assert not reachable(uav, path, CFG.replace(success_steps=100)).any()


def test_episode_metrics_means():
    T, B, n = 100, 2, 2
    tracked = np.zeros((T, B, n), dtype=bool)
    tracked[:, 0, :] = True
    rewards = np.ones((T, B))
    rewards[:, 1] = -1.0
    near = np.full((T, B, n), 150.0)
    m = EpisodeMetrics(returns=rewards.sum(0), uav_tracking_steps=tracking_steps(tracked),
                       tracked_targets=np.array([2, 0]), reachable=np.array([[True, True], [True, False]]),
                       nearest_target_distance=near, nearest_uav_distance=near * 2, success_steps=70)
    assert m.success_rate == 0.5
    assert m.reachability_bound == 0.75
    assert m.returns.tolist() == [100.0, -100.0]
    assert m.mean_uav_target_distance == pytest.approx(150.0)
    assert m.mean_uav_uav_distance == pytest.approx(300.0)


def test_run_episodes_hands_each_step_to_on_step_and_the_terms_add_up_to_the_return():
    # Evaluation has no SER bonus, so each episode's return is its tracking, collision and boundary terms
    # summed over steps and UAVs (docs/model.md, "Team reward").
    from swarmtrack.eval import run_episodes
    from swarmtrack.policies import make_policy

    seen = []
    metrics = run_episodes(make_policy("greedy", CFG), CFG, episodes=6, on_step=seen.append)
    assert len(seen) == CFG.episode_limit
    assert [info["t"] for info in seen] == list(range(1, CFG.episode_limit + 1))
    terms = sum((info["tracking"] + info["collision"] + info["boundary"]).sum(-1) for info in seen)
    np.testing.assert_allclose(terms, metrics.returns, rtol=1e-9, atol=1e-9)
    assert all(np.all(info["kappa"] == 0.0) for info in seen)
    assert np.any(terms != terms[0])  # six different episodes, not one repeated
