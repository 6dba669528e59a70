"""Each equation of the environment model (docs/model.md) against numbers worked out by hand (in the comments)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from swarmtrack.env import (
    SCENARIOS,
    compute_observations,
    compute_rewards,
    make_config,
    ser_weight,
    vector_env,
)
from swarmtrack.policies.base import heading_rates

PI = math.pi
CFG = make_config("3v3")  # L = 2000, d_o = 200, d_c = 800, d_s = 400, v = 60, v_T = 40, a_max = pi/6


def one_step(actions, *, target_motion="straight", **start):
    """Reset a single env at a given start, take one step, return (env, reward, info)."""
    n = len(start["uav_xy"])
    m = len(start["target_xy"])
    env = vector_env("3v3", num_envs=1, n_uavs=n, n_targets=m, target_motion=target_motion)
    env.reset(options=start)
    _, reward, _, _, info = env.step(np.array([actions]))
    return env, reward, info


# ---------------------------------------------------------------- parameters and presets
def test_presets_are_the_papers_table5():
    assert {k: (c.n_uavs, c.n_targets, c.map_size, c.spawn_fraction) for k, c in SCENARIOS.items()} == {
        "3v3": (3, 3, 2000.0, 0.25), "5v5": (5, 5, 5000.0, 0.25), "10v10": (10, 10, 10000.0, 0.25),
        "3v3-uniform": (3, 3, 2000.0, 1.0), "5v5-uniform": (5, 5, 5000.0, 1.0),
        "10v10-uniform": (10, 10, 10000.0, 1.0),
    }
    c = SCENARIOS["3v3"]
    assert (c.obs_range, c.comm_range, c.safe_distance, c.uav_speed, c.target_speed) == (200, 800, 400, 60, 40)
    assert (c.max_turn_rate, c.target_max_turn_rate) == (PI / 6, PI / 12)
    assert (c.n_actions, c.dt, c.episode_limit, c.success_steps) == (5, 1.0, 100, 70)
    assert (c.ser_distance, c.ser_anneal_episodes, c.boundary_scale) == (500, 1000, 1000)


# ---------------------------------------------------------------- step 1: actions
def test_heading_rate_of_each_action():
    # a = (2(k+1) - N_a - 1)/(N_a - 1) * a_max: N_a = 5 -> -1, -1/2, 0, 1/2, 1 times pi/6
    np.testing.assert_allclose(heading_rates(CFG), [-PI / 6, -PI / 12, 0, PI / 12, PI / 6], atol=1e-15)
    # N_a = 2 -> -a_max, +a_max ; N_a = 7 -> k = 3 is straight, k = 0 is -a_max
    np.testing.assert_allclose(heading_rates(make_config(n_actions=2)), [-PI / 6, PI / 6])
    r7 = heading_rates(make_config(n_actions=7))
    assert r7[3] == 0 and r7[0] == pytest.approx(-PI / 6) and r7[6] == pytest.approx(PI / 6)
    # the rate the environment applies is the same function: one step of action k turns by rate_k dt
    env = vector_env(CFG, num_envs=1)
    for k, rate in enumerate(heading_rates(CFG)):
        env.reset(options={"uav_xy": [[1000.0, 1000.0]] * 3, "uav_heading": [0.0] * 3})
        env.step(np.full((1, 3), k))
        assert env.snapshot()["uav_heading"][0, 0] == pytest.approx(rate * CFG.dt, abs=1e-15)


# ---------------------------------------------------------------- step 2: UAV motion
def test_uav_moves_with_old_heading_then_turns():
    start = dict(uav_xy=[[1000.0, 1000.0]], uav_heading=[0.0], target_xy=[[100.0, 100.0]], target_heading=[0.0])
    env = vector_env("3v3", num_envs=1, n_uavs=1, n_targets=1, target_motion="straight")
    env.reset(options=start)
    env.step(np.array([[4]]))  # moves east 60 m, then heading 0 + pi/6
    np.testing.assert_allclose(env.uav_xy[0, 0], [1060.0, 1000.0])
    assert env.uav_heading[0, 0] == pytest.approx(PI / 6)
    env.step(np.array([[2]]))  # moves 60 m along pi/6: (+51.961524, +30), heading unchanged
    np.testing.assert_allclose(env.uav_xy[0, 0], [1111.9615242270663, 1030.0], rtol=0, atol=1e-9)
    assert env.uav_heading[0, 0] == pytest.approx(PI / 6)


def test_uav_is_clipped_to_the_map_and_heading_wrapped():
    # x = 1990 + 60 -> clipped to 2000; heading 3.0 + pi/6 = 3.5235988 -> wrapped to -2.7595865
    env, _, _ = one_step([4], uav_xy=[[1990.0, 500.0]], uav_heading=[0.0], target_xy=[[100.0, 100.0]],
                         target_heading=[0.0])
    np.testing.assert_allclose(env.uav_xy[0, 0], [2000.0, 500.0])
    env, _, _ = one_step([4], uav_xy=[[1000.0, 500.0]], uav_heading=[3.0], target_xy=[[100.0, 100.0]],
                         target_heading=[0.0])
    assert env.uav_heading[0, 0] == pytest.approx(3.0 + PI / 6 - 2 * PI)
    assert -PI <= env.uav_heading[0, 0] < PI


# ---------------------------------------------------------------- step 3: targets
def test_straight_target_and_wall_mirroring():
    uav = dict(uav_xy=[[1000.0, 1000.0]], uav_heading=[0.0])
    # (500, 500) heading pi/2 -> (500, 540)
    env, _, _ = one_step([2], **uav, target_xy=[[500.0, 500.0]], target_heading=[PI / 2])
    np.testing.assert_allclose(env.target_xy[0, 0], [500.0, 540.0], atol=1e-12)
    # east wall: 1980 + 40 = 2020 -> 2*2000 - 2020 = 1980, heading 0 -> pi - 0 = pi (wrapped to -pi)
    env, _, _ = one_step([2], **uav, target_xy=[[1980.0, 1000.0]], target_heading=[0.0])
    np.testing.assert_allclose(env.target_xy[0, 0], [1980.0, 1000.0], atol=1e-12)
    assert abs(abs(env.target_heading[0, 0]) - PI) < 1e-12
    # south wall: 10 - 40 = -30 -> 30, heading -pi/2 -> pi/2
    env, _, _ = one_step([2], **uav, target_xy=[[1000.0, 10.0]], target_heading=[-PI / 2])
    np.testing.assert_allclose(env.target_xy[0, 0], [1000.0, 30.0], atol=1e-12)
    assert env.target_heading[0, 0] == pytest.approx(PI / 2)
    # corner: (10, 10) heading -3pi/4 -> each coordinate 10 - 28.284271 = -18.284271 -> 18.284271,
    # both velocity components flip: heading pi/4
    env, _, _ = one_step([2], **uav, target_xy=[[10.0, 10.0]], target_heading=[-3 * PI / 4])
    np.testing.assert_allclose(env.target_xy[0, 0], [18.284271247461902, 18.284271247461902], atol=1e-9)
    assert env.target_heading[0, 0] == pytest.approx(PI / 4)


def test_random_turn_is_bounded_and_random():
    env = vector_env("3v3", num_envs=64, seed=3, target_motion="random_turn")
    env.reset()
    before = env.target_heading.copy()
    env.step(np.full((64, 3), 2))
    turn = (env.target_heading - before + PI) % (2 * PI) - PI
    far_from_walls = ((env.target_xy > 100) & (env.target_xy < 1900)).all(-1)
    turn = turn[far_from_walls]
    assert np.abs(turn).max() <= PI / 12 + 1e-12
    assert turn.std() > 0.05  # uniform on [-pi/12, pi/12] has std 0.151
    assert turn.min() < -0.1 and turn.max() > 0.1


def test_evasive_target_turns_at_most_w_away_from_the_nearest_uav():
    # UAV (1000, 1000) heading -pi/2 -> (1000, 940); target (1100, 1000) heading pi/2 -> (1100, 1040).
    # Distance sqrt(100^2 + 100^2) = 141 m <= 200: the bearing away is atan2(100, 100) = pi/4, the wanted
    # turn pi/4 - pi/2 = -pi/4 is clipped to -w dt = -pi/12: heading pi/2 - pi/12 = 5 pi/12.
    env, _, _ = one_step([2], target_motion="evasive", uav_xy=[[1000.0, 1000.0]], uav_heading=[-PI / 2],
                         target_xy=[[1100.0, 1000.0]], target_heading=[PI / 2])
    np.testing.assert_allclose(env.target_xy[0, 0], [1100.0, 1040.0], atol=1e-9)
    assert env.target_heading[0, 0] == pytest.approx(5 * PI / 12)
    # A small wanted turn is taken whole: target (1100, 940) heading 0.1 moves to (1139.8, 944.0); the
    # bearing away from the UAV at (1000, 940) is atan2(3.99, 139.8) = 0.02855 -> heading 0.02855.
    env, _, _ = one_step([2], target_motion="evasive", uav_xy=[[1000.0, 1000.0]], uav_heading=[-PI / 2],
                         target_xy=[[1100.0, 940.0]], target_heading=[0.1])
    tx, ty = env.target_xy[0, 0]
    assert env.target_heading[0, 0] == pytest.approx(math.atan2(ty - 940.0, tx - 1000.0), abs=1e-12)
    assert env.target_heading[0, 0] == pytest.approx(0.028553, abs=1e-5)


def test_evasive_target_without_a_uav_in_range_turns_randomly():
    kw = dict(uav_xy=[[200.0, 200.0]], uav_heading=[PI], target_xy=[[1000.0, 1000.0]], target_heading=[0.0])
    env_e, _, _ = one_step([2], target_motion="evasive", **kw)
    env_r, _, _ = one_step([2], target_motion="random_turn", **kw)
    assert env_e.target_heading[0, 0] == env_r.target_heading[0, 0] != 0.0


# ---------------------------------------------------------------- steps 4-5: rewards
def test_tracking_reward():
    # r_ik = (d_o - d)/d_o + 1 within d_o: d = 50 -> 1.75, d = 150 -> 1.25, d = 200 -> 1.0, d = 250 -> 0
    uav = [[1000.0, 1000.0]]
    cases = {50.0: 1.75, 150.0: 1.25, 200.0: 1.0, 250.0: 0.0, 0.0: 2.0}
    for d, expected in cases.items():
        parts = compute_rewards(CFG.replace(n_uavs=1, n_targets=1), uav, [[1000.0 + d, 1000.0]])
        assert parts["tracking"][0, 0] == pytest.approx(expected)
    # the max over targets: targets at 150 and 50 -> 1.75
    parts = compute_rewards(CFG.replace(n_uavs=1, n_targets=2), uav, [[1150.0, 1000.0], [1000.0, 1050.0]])
    assert parts["tracking"][0, 0] == pytest.approx(1.75)


def test_collision_ser_and_team_reward():
    # UAVs at (1000,1000), (1300,1000), (1000,1100): d01 = 300, d02 = 100, d12 = sqrt(300^2+100^2) = 316.2278
    # c01 = -100/400 - 0.5 = -0.75, c02 = -300/400 - 0.5 = -1.25, c12 = -83.7722/400 - 0.5 = -0.7094305
    # collision = min over the others: [-1.25, -0.75, -1.25]
    # ser: all three pairs within 800: dbar = (300 + 100 + 316.2278)/3 = 238.74258; (238.74258 - 400)/100
    uav = [[1000.0, 1000.0], [1300.0, 1000.0], [1000.0, 1100.0]]
    targets = [[1000.0, 1050.0], [1700.0, 1700.0], [300.0, 300.0]]
    parts = compute_rewards(CFG, uav, targets, kappa=0.5)
    np.testing.assert_allclose(parts["collision"][0], [-1.25, -0.75, -1.25])
    assert parts["ser"][0] == pytest.approx(-1.6125741, abs=1e-6)
    # tracking: target 0 is 50 m from UAVs 0 and 2 -> 1.75 each; UAV 1 sees nothing
    np.testing.assert_allclose(parts["tracking"][0], [1.75, 0.0, 1.75])
    np.testing.assert_allclose(parts["boundary"][0], [0.0, 0.0, 0.0])
    # team: 3.5 - 3.25 + 0 + 0.5 * -1.6125741 = -0.5562871
    assert parts["reward"][0] == pytest.approx(-0.5562871, abs=1e-6)
    # pairs beyond d_c are left out of dbar: UAV 2 moved far away -> only d01 = 300 counts: (300-400)/100
    far = [[1000.0, 1000.0], [1300.0, 1000.0], [100.0, 1900.0]]
    assert compute_rewards(CFG, far, targets)["ser"][0] == pytest.approx(-1.0)
    # no pair within d_c, or a single UAV: ser = 0, collision = 0
    alone = compute_rewards(CFG.replace(n_uavs=1), [[1000.0, 1000.0]], targets)
    assert alone["ser"][0] == 0.0 and alone["collision"][0, 0] == 0.0


def test_boundary_reward():
    # centre O = (1000, 1000), L/2 = 1000: (1900, 1000) is 900 m out -> 0; (1900, 1900) is 1272.7922 m out
    # -> 1 - exp(0.2727922) = 1 - 1.309964 * 1.0027961 = -0.313627; (2000, 2000): 1 - exp(0.4142136)
    # = 1 - 1.4918247 * 1.0143151 = -0.513180
    uav = [[1900.0, 1000.0], [1900.0, 1900.0], [2000.0, 2000.0]]
    parts = compute_rewards(CFG, uav, [[0.0, 0.0]] * 3)
    np.testing.assert_allclose(parts["boundary"][0], [0.0, -0.313627, -0.513180], atol=2e-6)


def test_ser_weight_anneals_by_training_episodes():
    assert [ser_weight(e, CFG) for e in (0, 250, 500, 1000, 5000)] == [1.0, 0.75, 0.5, 0.0, 0.0]
    with pytest.raises(ValueError, match="episodes_done"):
        ser_weight(-1, CFG)


def test_kappa_scales_ser_in_the_team_reward():
    start = dict(uav_xy=[[1000.0, 1000.0], [1300.0, 1000.0], [1000.0, 1100.0]], uav_heading=[0.0, 0.0, 0.0],
                 target_xy=[[300.0, 300.0]] * 3, target_heading=[0.0] * 3)
    rewards = {}
    for kappa in (0.0, 1.0):
        env = vector_env("3v3", num_envs=1, target_motion="straight")
        env.reset(options={**start, "kappa": kappa})
        _, r, _, _, info = env.step(np.array([[2, 2, 2]]))
        rewards[kappa] = (r[0], info["ser"][0])
    assert rewards[1.0][0] - rewards[0.0][0] == pytest.approx(rewards[1.0][1])
    assert rewards[1.0][1] != 0


# ---------------------------------------------------------------- step 6: truncation
def test_episode_is_truncated_after_T_steps_and_then_needs_reset():
    env = vector_env("3v3", num_envs=2, episode_limit=5)
    env.reset()
    for t in range(5):
        _, _, terminated, truncated, _ = env.step(np.full((2, 3), 2))
        assert not terminated.any()
        assert truncated.all() == (t == 4)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.full((2, 3), 2))
    env.reset()
    env.step(np.full((2, 3), 2))


# ---------------------------------------------------------------- reset
def test_reset_draws_starts_in_the_central_square():
    env = vector_env("3v3", num_envs=500, seed=1)
    env.reset()
    # f = 0.25, L = 2000: the square [750, 1250]^2
    for xy in (env.uav_xy, env.target_xy):
        assert xy.min() >= 750 and xy.max() <= 1250
        assert xy.min() < 760 and xy.max() > 1240  # and fills it
    assert env.uav_heading.min() >= -PI and env.uav_heading.max() < PI
    assert (env.last_rate == 0).all()  # last action "straight"
    uniform = vector_env("3v3-uniform", num_envs=500, seed=1)
    uniform.reset()
    assert uniform.uav_xy.min() < 50 and uniform.uav_xy.max() > 1950


def test_reset_options_replace_the_draw_and_successive_episodes_differ():
    env = vector_env("3v3", num_envs=2, seed=0)
    env.reset(options={"uav_xy": [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]], "target_heading": [0.5, 0.5, 4.0]})
    np.testing.assert_array_equal(env.uav_xy[1], [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    np.testing.assert_allclose(env.target_heading[0], [0.5, 0.5, 4.0 - 2 * PI])
    first = env.snapshot()
    env.reset()
    assert not np.array_equal(first["target_xy"], env.target_xy)
    again = vector_env("3v3", num_envs=2, seed=0)
    again.reset()
    np.testing.assert_array_equal(again.target_xy, first["target_xy"])  # same seed, same first episode


# ---------------------------------------------------------------- observations and state
def test_observation_values_by_hand():
    # UAV 0 at (1000, 1000) heading 0. Target 0 at (1100, 1000) heading pi/2 (in range, 100 m): slot
    # [1, 100/200, 0, 40 cos(pi/2)/60, 40 sin(pi/2)/60] = [1, 0.5, 0, 0, 0.6667]. Target 1 at (1500, 1000) is
    # 500 m away: zeros. UAV 1 at (1600, 1000) heading pi, last rate pi/12, 600 m (within 800):
    # [1, 600/800, 0, cos(pi), sin(pi), (pi/12)/(pi/6)] = [1, 0.75, 0, -1, 0, 0.5].
    cfg = CFG.replace(n_uavs=2, n_targets=2)
    obs = compute_observations(cfg, [[1000.0, 1000.0], [1600.0, 1000.0]], [0.0, PI],
                               [[1100.0, 1000.0], [1500.0, 1000.0]], [PI / 2, 0.0], last_rate=[0.0, PI / 12])
    expected0 = [0, 0, 1, 0, 1, 0.5, 0, 0, 2 / 3, 0, 0, 0, 0, 0, 1, 0.75, 0, -1, 0, 0.5]
    np.testing.assert_allclose(obs[0, 0], expected0, atol=1e-6)
    # UAV 1 (own (1600,1000) -> ((1600-1000)/1000, 0) = (0.6, 0); heading pi -> cos -1): target 1 is
    # 100 m west: [1, -0.5, 0, 40/60, 0]; UAV 0 is 600 m west: [1, -0.75, 0, 1, 0, 0].
    expected1 = [0.6, 0, -1, 0, 0, 0, 0, 0, 0, 1, -0.5, 0, 2 / 3, 0, 1, -0.75, 0, 1, 0, 0]
    np.testing.assert_allclose(obs[0, 1], expected1, atol=1e-6)


def test_global_state_holds_every_uav_and_target():
    env = vector_env("3v3", num_envs=1, target_motion="straight")
    env.reset(options=dict(uav_xy=[[1000.0, 1500.0], [0.0, 0.0], [2000.0, 2000.0]], uav_heading=[0.0, PI / 2, 0.0],
                           target_xy=[[500.0, 1000.0]] * 3, target_heading=[0.0] * 3))
    s = env.state()[0]
    assert s.shape == (5 * 3 + 4 * 3 + 1,)
    np.testing.assert_allclose(s[:5], [0.0, 0.5, 1.0, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(s[5:10], [-1.0, -1.0, 0.0, 1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(s[15:19], [-0.5, 0.0, 1.0, 0.0], atol=1e-6)
    assert s[-1] == 0.0
    env.step(np.array([[4, 2, 2]]))
    assert env.state()[0, 4] == pytest.approx(1.0)  # last rate / a_max
    assert env.state()[0, -1] == pytest.approx(0.01)  # t / T


# ---------------------------------------------------------------- golden episodes
# Expected states and reward parts of whole episodes, computed step by step from the model (docs/model.md).
GOLDEN = Path(__file__).resolve().parent / "data" / "golden_steps.json"


def _golden_cases():
    return json.loads(GOLDEN.read_text())["cases"]


@pytest.mark.parametrize("case", _golden_cases(), ids=lambda c: f"{c['scenario']}-{c['overrides']}")
def test_golden_episodes(case):
    env = vector_env(case["scenario"], num_envs=1, target_motion=case["target_motion"], **case["overrides"])
    env.reset(options={**case["start"], "kappa": case["kappa"]})
    for step in case["steps"]:
        _, reward, _, _, info = env.step(np.array([step["actions"]]))
        for key in ("uav_xy", "uav_heading", "target_xy", "target_heading"):
            np.testing.assert_allclose(getattr(env, key)[0], step[key], rtol=0, atol=1e-9, err_msg=key)
        for key in ("tracking", "collision", "boundary"):
            np.testing.assert_allclose(info[key][0], step[key], rtol=0, atol=1e-9, err_msg=key)
        assert info["ser"][0] == pytest.approx(step["ser"], abs=1e-9)
        assert reward[0] == pytest.approx(step["team_reward"], abs=1e-9)
