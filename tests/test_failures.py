"""Robustness options of the environment: UAVs that fail mid-episode, and lost messages."""

from __future__ import annotations

import numpy as np
import pytest

from swarmtrack.env import compute_observations, compute_rewards, make_config
from swarmtrack.env.core import VectorTrackingEnv
from swarmtrack.env.observations import ObsLayout


def rollout(cfg, steps=40, B=6, seed=2):
    env = VectorTrackingEnv(cfg, num_envs=B, seed=seed)
    obs, _ = env.reset()
    rng = np.random.default_rng(0)
    out = []
    for _ in range(steps):
        actions = rng.integers(0, cfg.n_actions, size=(B, cfg.n_uavs))
        snap = env.snapshot()
        obs, reward, _, _, info = env.step(actions)
        out.append((snap, obs, reward, info, env.snapshot()))
    return out


def test_a_failed_uav_stops_and_drops_out_of_every_term():
    base, failing = make_config("3v3"), make_config("3v3", failure_step=10, failed_uavs=1)
    plain, failed = rollout(base), rollout(failing)
    # rollout()[k] is the step to time k + 1; the UAV fails at time 10, so times 1-9 are the same
    # episode bit for bit, and from time 10 on it stays where it was and counts for nothing
    for t in range(9):
        np.testing.assert_array_equal(plain[t][1], failed[t][1])
        np.testing.assert_array_equal(plain[t][2], failed[t][2])
    np.testing.assert_array_equal(plain[9][4]["uav_xy"], failed[9][4]["uav_xy"])  # it flew to time 10
    where = failed[9][4]["uav_xy"][:, 2]
    for t in range(9, 40):
        before, obs, reward, info, after = failed[t]
        np.testing.assert_array_equal(after["uav_xy"][:, 2], where)  # it stays where it failed
        assert (info["tracking"][:, 2] == 0).all() and (info["collision"][:, 2] == 0).all()
        assert np.isnan(info["nearest_target_distance"][:, 2]).all()
        # the other two are a 2-UAV swarm: rewards and observations as computed for one, by the public helpers
        two = make_config("3v3", n_uavs=2)
        ref = compute_rewards(two, after["uav_xy"][:, :2], after["target_xy"])
        np.testing.assert_allclose(reward, ref["reward"])
        np.testing.assert_allclose(info["tracking"][:, :2], ref["tracking"])
        np.testing.assert_array_equal(info["target_tracked"], ref["target_tracked"])
        assert (obs[:, 2] == 0).all()  # it observes nothing
        sub = ObsLayout(2, 3).obs_dim
        assert (obs[:, :2, sub:] == 0).all()  # and is nobody's neighbour (the last slot is empty)
    moving = [failed[t][4]["uav_xy"][:, 0] for t in (20, 21)]
    assert not np.allclose(*moving)  # the working UAVs fly on
    obs_ref = compute_observations(make_config("3v3", n_uavs=2), failed[-1][4]["uav_xy"][:, :2],
                                   failed[-1][4]["uav_heading"][:, :2], failed[-1][4]["target_xy"],
                                   failed[-1][4]["target_heading"])
    np.testing.assert_allclose(failed[-1][1][:, :2, :sub], obs_ref[..., :sub], atol=1e-6)


def test_lost_messages_empty_neighbour_slots_at_the_rate_asked_and_nothing_else():
    lay = ObsLayout(5, 5)
    plain, lossy = rollout(make_config("5v5"), B=16), rollout(make_config("5v5", message_loss=0.3), B=16)
    present = lost = 0
    for (_, o_plain, r_plain, *_), (_, o_lossy, r_lossy, *_) in zip(plain, lossy, strict=True):
        np.testing.assert_array_equal(o_plain[..., : lay.uav_start], o_lossy[..., : lay.uav_start])
        np.testing.assert_array_equal(r_plain, r_lossy)  # messages change what UAVs see, not the world
        slots_p = o_plain[..., lay.uav_start :].reshape(16, 5, 4, 6)
        slots_l = o_lossy[..., lay.uav_start :].reshape(16, 5, 4, 6)
        kept = slots_l[..., 0] > 0.5
        np.testing.assert_array_equal(slots_l[kept], slots_p[kept])  # a message that arrives is intact
        present += int((slots_p[..., 0] > 0.5).sum())
        lost += int(((slots_p[..., 0] > 0.5) & ~kept).sum())
    assert present > 1000 and abs(lost / present - 0.3) < 0.04
    everything = rollout(make_config("5v5", message_loss=1.0), steps=5)
    assert all((o[..., lay.uav_start :] == 0).all() for _, o, *_ in everything)


@pytest.mark.parametrize(("over", "pattern"), [
    ({"failure_step": -2}, "failure_step must be -1"), ({"failure_step": 5, "failed_uavs": 3}, "failed_uavs"),
    ({"failure_step": 5, "failed_uavs": 0}, "failed_uavs"), ({"message_loss": 1.5}, "message_loss"),
])
def test_bad_failure_settings_are_refused(over, pattern):
    with pytest.raises(ValueError, match=pattern):
        make_config("3v3", **over)


def test_metrics_average_over_the_working_uavs():
    from swarmtrack.eval import run_episodes
    from swarmtrack.policies import make_policy

    cfg = make_config("3v3", failure_step=0, failed_uavs=2)  # one UAV from the start
    m = run_episodes(make_policy("tracker", cfg), cfg, episodes=20)
    assert np.isfinite(m.mean_uav_target_distance) and np.isnan(m.mean_uav_uav_distance)
    assert (m.uav_tracking_steps[:, 1:] == 0).all() and m.success_rate <= 1 / 3


def test_evasive_targets_see_a_failed_uav_where_it_stays():
    # UAV 1 has failed 10 m behind the target, pointing at it; had it flown on (v dt = 60 m) it would be
    # in front of it, and the target would turn round. Where it really is, the target flees straight on.
    cfg = make_config("3v3", n_uavs=2, n_targets=1, target_motion="evasive", failure_step=0, failed_uavs=1)
    assert cfg.uav_speed * cfg.dt > 10 + cfg.target_speed * cfg.dt
    env = VectorTrackingEnv(cfg, num_envs=1)
    env.reset(options={"uav_xy": [[100.0, 100.0], [990.0, 1000.0]], "uav_heading": [0.0, 0.0],
                       "target_xy": [[1000.0, 1000.0]], "target_heading": [0.0]})
    env.step(np.full((1, 2), 2))
    assert env.snapshot()["uav_xy"][0, 1].tolist() == [990.0, 1000.0]
    assert abs(env.snapshot()["target_heading"][0, 0]) < 1e-12


def test_lost_messages_are_drawn_once_per_step_however_often_one_observes():
    cfg = make_config("3v3", message_loss=0.5)
    plain, watched = VectorTrackingEnv(cfg, num_envs=4, seed=3), VectorTrackingEnv(cfg, num_envs=4, seed=3)
    plain.reset()
    first, _ = watched.reset()
    np.testing.assert_array_equal(watched.observe(), first)  # the same messages lost at this step
    actions = np.full((4, 3), 2)
    for _ in range(5):
        a, *_ = plain.step(actions)
        b, *_ = watched.step(actions)
        np.testing.assert_array_equal(watched.observe(), b)
        np.testing.assert_array_equal(a, b)  # extra looks change nothing later
