"""The tracker heuristic: decentralised, remembers and dead-reckons lost targets, resets, beats greedy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarmtrack.env import compute_observations, make_config, vector_env
from swarmtrack.eval import run_episodes
from swarmtrack.policies import make_policy
from swarmtrack.policies.base import pursuit_heading, steer
from swarmtrack.policies.tracker import TrackerPolicy

FAR = np.array([[100.0, 100.0]])  # where a hidden target is put: out of sensing range of every UAV below


def rollout(cfg, policy, B: int, steps: int, seed: int = 3):
    """Observations [steps, B, n, D] seen and actions [steps, B, n] taken by `policy` on one batch."""
    env = vector_env(cfg, num_envs=B, seed=seed)
    obs, _ = env.reset()
    policy.reset(B)
    seen, acts = [], []
    for _ in range(steps):
        a = policy.act(obs)
        seen.append(obs)
        acts.append(a)
        obs, *_ = env.step(a)
    return np.array(seen), np.array(acts)


@pytest.mark.parametrize("scenario", ["3v3", "5v5"])
def test_each_uav_acts_on_its_own_observation_history(scenario):
    cfg = make_config(scenario)
    n = cfg.n_uavs
    tracker = make_policy("tracker", cfg)
    obs, full = rollout(cfg, tracker, B=12, steps=40)
    assert (full != full[:, :, :1]).any()  # the UAVs do not all act alike
    # every UAV's history replicated into all n rows: a fresh tracker must act as UAV i did, step by step
    for i in range(n):
        alone = make_policy("tracker", cfg)
        alone.reset(obs.shape[1])
        for t in range(obs.shape[0]):
            single = alone.act(np.repeat(obs[t, :, i : i + 1], n, axis=1))
            np.testing.assert_array_equal(single, np.repeat(full[t, :, i : i + 1], n, axis=1), err_msg=f"uav {i} t {t}")


def one_uav(cfg, uav_xy, uav_heading, target_xy, target_heading):
    return compute_observations(cfg, np.array([uav_xy]), np.array([uav_heading]), np.array(target_xy),
                                np.array([target_heading]))


def test_a_lost_target_is_dead_reckoned_then_given_up():
    cfg = make_config("3v3", n_uavs=1, n_targets=1)
    v_t, dt = cfg.target_speed, cfg.dt
    uav, phi = (1500.0, 1000.0), math.pi / 2  # heading north, 150 m east of the target
    start, psi = np.array([1350.0, 1000.0]), -math.pi / 2  # the target heads south
    tracker, ring, greedy = make_policy("tracker", cfg), TrackerPolicy(cfg, search="ring"), make_policy("greedy", cfg)
    for p in (tracker, ring, greedy):
        p.reset(1)
        p.act(one_uav(cfg, uav, phi, [start], psi))
    assert tracker.committed[0, 0] == 0
    hidden = one_uav(cfg, uav, phi, FAR, psi)
    assert not (hidden[0, 0, 4:9] != 0).any()  # the target slot is empty
    for s in range(1, tracker.give_up_steps + 1):
        a_tracker, a_ring, a_greedy = (p.act(hidden)[0, 0] for p in (tracker, ring, greedy))
        expected = start + v_t * dt * s * np.array([0.0, -1.0])  # s steps of 40 m south
        np.testing.assert_allclose(tracker.est_xy[0, 0, 0], expected, atol=0.05)
        if s < tracker.give_up_steps:
            assert tracker.committed[0, 0] == 0 and tracker.unseen[0, 0, 0] == s
            want = steer(np.array(phi), pursuit_heading(expected - np.array(uav), np.array(psi), np.array(phi), cfg),
                         cfg)
            assert a_tracker == want == a_ring
        else:  # unseen for give_up_steps steps: the commitment is dropped and the ring tracker is greedy again
            assert tracker.committed[0, 0] == -1 and ring.committed[0, 0] == -1
            assert a_ring == a_greedy
        if s == 1:
            assert a_tracker != a_greedy  # greedy has forgotten the target and circles the centre


def test_dead_reckoning_mirrors_at_the_walls():
    cfg = make_config("3v3", n_uavs=1, n_targets=1)
    tracker = make_policy("tracker", cfg)
    tracker.reset(1)
    tracker.act(one_uav(cfg, (1000.0, 150.0), 0.0, [(1000.0, 50.0)], -math.pi / 2))  # 50 m from the wall, going south
    for _ in range(3):
        tracker.act(one_uav(cfg, (1000.0, 150.0), 0.0, FAR, 0.0))
    # 120 m south from y = 50 is y = -70, reflected: y = 70, now heading north
    np.testing.assert_allclose(tracker.est_xy[0, 0, 0], [1000.0, 70.0], atol=0.05)
    assert tracker.est_heading[0, 0, 0] == pytest.approx(math.pi / 2)


def test_reset_clears_the_memory():
    cfg = make_config("3v3")
    used = make_policy("tracker", cfg)
    obs, _ = rollout(cfg, used, B=8, steps=30, seed=9)
    assert (used.committed >= 0).any() and (used.unseen < 10).any() and not used.alive.all()
    replay, _ = rollout(cfg, make_policy("tracker", cfg), B=8, steps=15, seed=11)
    fresh = make_policy("tracker", cfg)
    used.reset(8)
    fresh.reset(8)
    for t in range(replay.shape[0]):
        np.testing.assert_array_equal(used.act(replay[t]), fresh.act(replay[t]))


def test_act_needs_a_reset_for_its_batch():
    cfg = make_config("3v3")
    tracker = make_policy("tracker", cfg)
    tracker.reset(2)
    with pytest.raises(ValueError, match="reset"):
        tracker.act(np.zeros((3, cfg.n_uavs, tracker.layout.obs_dim), dtype=np.float32))


def test_tracker_beats_greedy_on_held_out_3v3():
    cfg = make_config("3v3")
    greedy = run_episodes(make_policy("greedy", cfg), cfg, episodes=100, seed=12345)
    tracker = run_episodes(make_policy("tracker", cfg), cfg, episodes=100, seed=12345)
    assert tracker.success_rate > greedy.success_rate + 0.15
    assert tracker.tracked_targets.mean() > greedy.tracked_targets.mean() + 0.5
    assert tracker.returns.mean() > greedy.returns.mean()
