"""Bad input is a ValueError that names the problem, and a rejected call changes nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarmtrack.env import make_config, parallel_env, vector_env

FACTORIES = {
    "vector_env": lambda scenario="3v3", **kw: vector_env(scenario, **kw),
    "parallel_env": lambda scenario="3v3", **kw: parallel_env(scenario, **kw),
}
factory = pytest.mark.parametrize("make", list(FACTORIES.values()), ids=list(FACTORIES))

# (override, value, pattern the message must match)
BAD_PARAMETERS = [
    *[(name, value, name) for name in ("obs_range", "comm_range", "safe_distance", "uav_speed", "target_speed",
                                       "map_size", "max_turn_rate", "dt", "boundary_scale")
      for value in (0.0, -1.0)],
    ("n_uavs", 0, "n_uavs"),
    ("n_uavs", -2, "n_uavs"),
    ("n_targets", 0, "n_targets"),
    ("n_actions", 1, "n_actions"),
    ("n_actions", 0, "n_actions"),
    ("spawn_fraction", 0.0, "spawn_fraction"),
    ("spawn_fraction", -0.25, "spawn_fraction"),
    ("spawn_fraction", 1.01, "spawn_fraction"),
    ("episode_limit", 0, "episode_limit"),
    ("ser_anneal_episodes", 0, "ser_anneal_episodes"),
    ("target_max_turn_rate", -0.1, "target_max_turn_rate"),
    ("success_steps", -1, "success_steps"),
    ("ser_distance", 400.0, "ser_distance"),
    ("target_motion", "teleport", "target_motion"),
    ("target_motion", 1, "target_motion"),
    ("obs_range", math.nan, "obs_range"),
    ("uav_speed", math.inf, "uav_speed"),
    ("map_size", math.nan, "map_size"),
    ("n_uavs", math.nan, "n_uavs"),
    ("n_uavs", True, "n_uavs"),
    ("n_targets", False, "n_targets"),
    ("n_actions", True, "n_actions"),
    ("episode_limit", 2.5, "episode_limit"),
    ("n_uavs", "3", "n_uavs"),
    ("obs_range", True, "obs_range"),
    ("obs_range", "200", "obs_range"),
    ("bogus_parameter", 1, "bogus_parameter"),
    ("nuavs", 3, "nuavs"),
]


@factory
@pytest.mark.parametrize(("name", "value", "pattern"), BAD_PARAMETERS,
                         ids=[f"{n}={v!r}" for n, v, _ in BAD_PARAMETERS])
def test_impossible_parameter(make, name, value, pattern):
    with pytest.raises(ValueError, match=pattern):
        make(**{name: value})


@factory
@pytest.mark.parametrize("scenario", ["4v4", "3V3", "", "10v10-Uniform"])
def test_unknown_scenario(make, scenario):
    with pytest.raises(ValueError, match=f"unknown scenario '{scenario}'"):
        make(scenario)


@factory
@pytest.mark.parametrize("scenario", [None, 3, ["3v3"]])
def test_a_scenario_that_is_not_a_name_or_config(make, scenario):
    with pytest.raises(ValueError, match="must be a preset name"):
        make(scenario)


def test_step_without_actions_is_a_value_error():
    env = vector_env("3v3")
    env.reset()
    with pytest.raises(ValueError, match="actions must have shape"):
        env.step(None)


@factory
def test_valid_edge_parameters_accepted(make):
    env = make(spawn_fraction=1.0, n_uavs=1, n_targets=1, n_actions=2, target_max_turn_rate=0.0,
               episode_limit=1, success_steps=0, obs_range=1e-3)
    cfg = env.config
    assert (cfg.n_uavs, cfg.n_targets, cfg.n_actions, cfg.spawn_fraction) == (1, 1, 2, 1.0)
    # integral floats (from YAML) are accepted for int parameters, ints for float ones
    cfg2 = make(n_uavs=4.0, map_size=3000).config
    assert cfg2.n_uavs == 4 and isinstance(cfg2.n_uavs, int) and cfg2.map_size == 3000.0
    assert isinstance(cfg2.map_size, float)


@factory
def test_numpy_scalar_parameters_accepted(make):
    cfg = make(n_uavs=np.int64(4), obs_range=np.float32(250.0)).config
    assert cfg.n_uavs == 4 and cfg.obs_range == 250.0


def test_vector_env_arguments():
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="num_envs"):
            vector_env("3v3", num_envs=bad)
    for bad in (-1, 1.5, "1", True):
        with pytest.raises(ValueError, match="seed"):
            vector_env("3v3", seed=bad)
    with pytest.raises(ValueError, match="seed_domain"):
        vector_env("3v3", seed_domain="test")


# ---------------------------------------------------------------------------------------- core actions
def _twins(num_envs=2, **overrides):
    a = vector_env("3v3", num_envs=num_envs, seed=11, **overrides)
    b = vector_env("3v3", num_envs=num_envs, seed=11, **overrides)
    a.reset()
    b.reset()
    a.step(np.full((num_envs, 3), 1))
    b.step(np.full((num_envs, 3), 1))
    return a, b


def _assert_snap_equal(x, y):
    assert x.keys() == y.keys()
    for key in x:
        np.testing.assert_array_equal(x[key], y[key])


BAD_CORE_ACTIONS = [
    ("too big", np.array([[0, 5, 2], [2, 2, 2]]), r"actions must be in \[0, 5\)"),
    ("too big in env 1", np.array([[2, 2, 2], [2, 2, 99]]), r"actions must be in \[0, 5\).*env 1"),
    ("negative", np.array([[-1, 2, 2], [2, 2, 2]]), r"actions must be in \[0, 5\)"),
    ("huge uint", np.array([[2**63, 2, 2], [2, 2, 2]], dtype=np.uint64), r"actions must be in \[0, 5\)"),
    ("NaN", np.array([[np.nan, 2, 2], [2, 2, 2]]), "NaN"),
    ("float dtype", np.array([[1.0, 2.0, 2.0], [2.0, 2.0, 2.0]]), "integers.*float64"),
    ("bool dtype", np.ones((2, 3), dtype=bool), "integers.*bool"),
    ("strings", np.array([["1", "2", "2"], ["2", "2", "2"]]), "integers"),
    ("flat", np.array([2, 2, 2, 2, 2, 2]), r"shape \(2, 3\)"),
    ("too many uavs", np.full((2, 4), 2), r"shape \(2, 3\), got \(2, 4\)"),
    ("too few envs", np.full((1, 3), 2), r"shape \(2, 3\), got \(1, 3\)"),
    ("scalar", 2, r"shape \(2, 3\), got \(\)"),
]


@pytest.mark.parametrize(("what", "actions", "pattern"), BAD_CORE_ACTIONS, ids=[c[0] for c in BAD_CORE_ACTIONS])
def test_core_rejects_bad_actions_and_changes_nothing(what, actions, pattern):
    env, twin = _twins()
    before = env.snapshot()
    rate, kappa = env.last_rate.copy(), env.kappa.copy()
    with pytest.raises(ValueError, match=pattern):
        env.step(actions)
    _assert_snap_equal(env.snapshot(), before)
    np.testing.assert_array_equal(env.last_rate, rate)
    np.testing.assert_array_equal(env.kappa, kappa)
    assert env.t == 1
    # still usable, and exactly as if the bad call had never happened
    good = np.array([[0, 4, 3], [1, 2, 0]])
    out_a, out_b = env.step(good), twin.step(good)
    _assert_snap_equal(env.snapshot(), twin.snapshot())
    np.testing.assert_array_equal(out_a[0], out_b[0])
    np.testing.assert_array_equal(out_a[1], out_b[1])
    assert env.t == 2


def test_core_accepts_other_integer_dtypes():
    env, twin = _twins()
    env.step(np.array([[0, 4, 3], [1, 2, 0]], dtype=np.uint8))
    twin.step([[0, 4, 3], [1, 2, 0]])
    _assert_snap_equal(env.snapshot(), twin.snapshot())


# ---------------------------------------------------------------------------------------- wrapper actions
def _wrapper_twins():
    a, b = parallel_env("3v3"), parallel_env("3v3")
    a.reset(seed=3)
    b.reset(seed=3)
    for env in (a, b):
        env.step({"uav_0": 1, "uav_1": 2, "uav_2": 3})
    return a, b


OK = {"uav_0": 2, "uav_1": 2, "uav_2": 2}
BAD_WRAPPER_ACTIONS = [
    ("unknown agent", {**OK, "uav_9": 2}, "unknown agent 'uav_9'"),
    ("unknown agent name", {**OK, "drone_0": 2}, "drone_0"),
    ("missing agent", {"uav_0": 2, "uav_2": 2}, "no action for agent 'uav_1'"),
    ("empty", {}, "uav_0"),
    ("NaN", {**OK, "uav_2": float("nan")}, "uav_2 is NaN"),
    ("numpy NaN", {**OK, "uav_1": np.float64("nan")}, "uav_1 is NaN"),
    ("float", {**OK, "uav_1": 1.5}, "uav_1 must be an integer"),
    ("integral float", {**OK, "uav_1": 1.0}, "uav_1 must be an integer"),
    ("bool", {**OK, "uav_0": True}, "uav_0 must be an integer"),
    ("string", {**OK, "uav_0": "2"}, "uav_0 must be an integer"),
    ("None", {**OK, "uav_0": None}, "uav_0"),
    ("array", {**OK, "uav_0": np.array([1, 2])}, r"uav_0 must be a single integer, got shape \(2,\)"),
    ("one-element array", {**OK, "uav_2": np.array([1])}, r"uav_2 must be a single integer, got shape \(1,\)"),
    ("list", {**OK, "uav_1": [2]}, "uav_1 must be a single integer"),
    ("too big", {**OK, "uav_1": 5}, r"must be in \[0, 5\)"),
    ("negative", {**OK, "uav_2": -1}, r"must be in \[0, 5\)"),
    ("numpy too big", {**OK, "uav_0": np.int64(17)}, r"must be in \[0, 5\)"),
]


@pytest.mark.parametrize(("what", "actions", "pattern"), BAD_WRAPPER_ACTIONS,
                         ids=[c[0] for c in BAD_WRAPPER_ACTIONS])
def test_wrapper_rejects_bad_actions_and_changes_nothing(what, actions, pattern):
    env, twin = _wrapper_twins()
    before = env.snapshot()
    with pytest.raises(ValueError, match=pattern):
        env.step(actions)
    _assert_snap_equal(env.snapshot(), before)
    assert env.agents == env.possible_agents
    good = {"uav_0": 0, "uav_1": 4, "uav_2": 3}
    obs_a, rew_a, *_ = env.step(good)
    obs_b, rew_b, *_ = twin.step(good)
    _assert_snap_equal(env.snapshot(), twin.snapshot())
    assert rew_a == rew_b
    for a in env.agents:
        np.testing.assert_array_equal(obs_a[a], obs_b[a])


@pytest.mark.parametrize(("agent", "value"), [("uav_1", 5), ("uav_2", -1)])
def test_wrapper_out_of_range_action_names_the_agent(agent, value):
    env, _ = _wrapper_twins()
    with pytest.raises(ValueError, match=agent):
        env.step({**OK, agent: value})


def test_wrapper_accepts_numpy_integer_actions():
    env, twin = _wrapper_twins()
    env.step({"uav_0": np.int64(0), "uav_1": np.uint8(4), "uav_2": np.array(3)})
    twin.step({"uav_0": 0, "uav_1": 4, "uav_2": 3})
    _assert_snap_equal(env.snapshot(), twin.snapshot())


# ---------------------------------------------------------------------------------------- reset options
L = 2000.0
XY = np.full((3, 2), 1000.0)
BAD_OPTIONS = [
    ("uav_xy too few rows", {"uav_xy": np.full((2, 2), 1000.0)}, r"uav_xy must have shape \(3, 2\)"),
    ("uav_xy 3 columns", {"uav_xy": np.full((3, 3), 1000.0)}, r"uav_xy must have shape"),
    ("uav_xy flat", {"uav_xy": np.full(6, 1000.0)}, r"uav_xy must have shape"),
    ("target_xy wrong batch", {"target_xy": np.full((2, 3, 2), 1000.0)}, r"target_xy must have shape"),
    ("uav_heading shape", {"uav_heading": np.zeros(4)}, r"uav_heading must have shape \(3,\)"),
    ("target_heading shape", {"target_heading": np.zeros((3, 1))}, r"target_heading must have shape"),
    ("kappa shape", {"kappa": [0.1, 0.2]}, r"kappa must have shape"),
    ("uav x < 0", {"uav_xy": np.array([[1000.0, 1000.0], [-0.5, 1000.0], [1000.0, 1000.0]])},
     r"uav_xy lies outside the map \[0, 2000\]"),
    ("uav y > L", {"uav_xy": np.array([[1000.0, 1000.0], [1000.0, 1000.0], [1000.0, L + 1e-9]])},
     r"uav_xy lies outside the map"),
    ("target x > L", {"target_xy": np.array([[L + 1, 0.0], [0.0, 0.0], [0.0, 0.0]])},
     r"target_xy lies outside the map"),
    ("target y < 0", {"target_xy": np.array([[0.0, 0.0], [0.0, -1e-9], [0.0, 0.0]])},
     r"target_xy lies outside the map"),
    ("uav_xy NaN", {"uav_xy": np.array([[1000.0, np.nan], [1.0, 1.0], [1.0, 1.0]])}, "uav_xy must be finite"),
    ("target_xy inf", {"target_xy": np.array([[np.inf, 1.0], [1.0, 1.0], [1.0, 1.0]])},
     "target_xy must be finite"),
    ("uav_heading NaN", {"uav_heading": [0.0, np.nan, 0.0]}, "uav_heading must be finite"),
    ("target_heading inf", {"target_heading": [0.0, 0.0, -np.inf]}, "target_heading must be finite"),
    ("uav_xy strings", {"uav_xy": "middle"}, "uav_xy must be numeric"),
    ("kappa < 0", {"kappa": -0.01}, r"kappa must be in \[0, 1\]"),
    ("kappa > 1", {"kappa": 1.5}, r"kappa must be in \[0, 1\]"),
    ("kappa NaN", {"kappa": np.nan}, "kappa must be finite"),
    ("kappa string", {"kappa": "high"}, "kappa must be numeric"),
    ("good xy, bad kappa", {"uav_xy": XY, "kappa": 2.0}, "kappa"),
]


def _assert_reset_rejected(env, snap_of, options, pattern, seed=None):
    before = snap_of()
    with pytest.raises(ValueError, match=pattern):
        env.reset(seed=seed, options=options)
    _assert_snap_equal(snap_of(), before)


@pytest.mark.parametrize(("what", "options", "pattern"), BAD_OPTIONS, ids=[c[0] for c in BAD_OPTIONS])
@pytest.mark.parametrize("seed", [None, 99], ids=["no-seed", "seed"])
def test_core_rejects_bad_reset_options_and_keeps_state(what, options, pattern, seed):
    env, twin = _twins(num_envs=1)
    env.reset(options={"uav_xy": XY, "kappa": 0.25})
    twin.reset(options={"uav_xy": XY, "kappa": 0.25})
    env.step(np.full((1, 3), 3))
    twin.step(np.full((1, 3), 3))
    rate = env.last_rate.copy()
    _assert_reset_rejected(env, env.snapshot, options, pattern, seed)
    assert env.t == 1 and env.seed == twin.seed
    np.testing.assert_array_equal(env.last_rate, rate)
    np.testing.assert_array_equal(env.kappa, [0.25])
    np.testing.assert_array_equal(env.episode_index, twin.episode_index)
    # the episode goes on as if nothing happened ...
    out_a, out_b = env.step(np.full((1, 3), 0)), twin.step(np.full((1, 3), 0))
    np.testing.assert_array_equal(out_a[1], out_b[1])
    _assert_snap_equal(env.snapshot(), twin.snapshot())
    # ... and the next reset draws the same episode as in the twin (no episode or seed was consumed)
    env.reset()
    twin.reset()
    _assert_snap_equal(env.snapshot(), twin.snapshot())


def test_core_rejects_unknown_reset_option():
    env, twin = _twins(num_envs=1)
    for options in ({"bogus": 1}, {"uav_xy": XY, "kapa": 0.5}, {"uav_positions": XY}):
        name = sorted(set(options) - {"uav_xy"})[0]
        _assert_reset_rejected(env, env.snapshot, options, f"unknown reset option '{name}'")
        assert env.t == 1
    env.reset()
    twin.reset()
    _assert_snap_equal(env.snapshot(), twin.snapshot())


def test_core_rejects_bad_reset_seed():
    env, _ = _twins(num_envs=1)
    for seed in (-1, 1.5, "7", True):
        _assert_reset_rejected(env, env.snapshot, None, "seed", seed)
    assert env.t == 1


def test_core_accepts_edge_reset_options():
    env = vector_env("3v3", num_envs=2, seed=0)
    corner = np.array([[0.0, 0.0], [L, L], [0.0, L]])
    env.reset(options={"uav_xy": corner, "target_xy": np.broadcast_to(corner, (2, 3, 2)), "kappa": [0.0, 1.0]})
    np.testing.assert_array_equal(env.uav_xy[1], corner)
    np.testing.assert_array_equal(env.kappa, [0.0, 1.0])
    env.reset(options={"kappa": 1, "uav_xy": None})
    np.testing.assert_array_equal(env.kappa, [1.0, 1.0])


@pytest.mark.parametrize(("what", "options", "pattern"), BAD_OPTIONS, ids=[c[0] for c in BAD_OPTIONS])
def test_wrapper_rejects_bad_reset_options_and_keeps_state(what, options, pattern):
    env, twin = _wrapper_twins()
    _assert_reset_rejected(env, env.snapshot, options, pattern, seed=5)
    assert env.agents == env.possible_agents
    good = {"uav_0": 0, "uav_1": 4, "uav_2": 3}
    assert env.step(good)[1] == twin.step(good)[1]
    _assert_snap_equal(env.snapshot(), twin.snapshot())
    # no seed was applied and no episode consumed
    env.reset()
    twin.reset()
    _assert_snap_equal(env.snapshot(), twin.snapshot())


def test_wrapper_rejected_first_reset_leaves_env_unstarted():
    env = parallel_env("3v3")
    with pytest.raises(ValueError, match="kappa"):
        env.reset(seed=0, options={"kappa": 3.0})
    assert env.agents == []
    with pytest.raises(RuntimeError):
        env.step(OK)


def test_wrapper_only_warns_on_unknown_reset_option():
    env, twin = _wrapper_twins()
    with pytest.warns(UserWarning, match="kapa"):
        obs, infos = env.reset(seed=4, options={"kapa": 0.5, "uav_xy": XY})
    twin.reset(seed=4, options={"uav_xy": XY})
    _assert_snap_equal(env.snapshot(), twin.snapshot())
    assert set(obs) == set(env.possible_agents)
    _, _, _, _, infos = env.step(OK)
    assert infos["uav_0"]["kappa"] == 0.0  # the misspelt kappa was not applied


@pytest.mark.parametrize(("uav", "target", "pattern"), [
    (np.full((3_000_000, 3, 2), 1000.0), np.full((1, 3, 2), 1000.0), "target_xy must have shape"),
    (np.zeros((4, 3, 1)), np.zeros((4, 3, 1)), "uav_xy must have shape"),
    (np.full((1, 3, 2), np.nan), np.zeros((1, 3, 2)), "must be finite"),
    ("abc", np.zeros((1, 3, 2)), "numeric array"),
])
def test_public_reward_helper_checks_shapes_before_the_kernels(uav, target, pattern):
    from swarmtrack.env import compute_rewards

    with pytest.raises(ValueError, match=pattern):
        compute_rewards(make_config("3v3"), uav, target)


def test_observation_helper_checks_the_config_sizes():
    from swarmtrack.env import compute_observations

    with pytest.raises(ValueError, match="uav_heading must have shape"):
        compute_observations(make_config("3v3"), np.zeros((2, 3, 2)), np.zeros((2, 4)), np.zeros((2, 3, 2)),
                             np.zeros((2, 3)))


@pytest.mark.parametrize("setting", ["updates_per_episode=inf", "target_entropy=nan", "initial_alpha=1e300",
                                     "actor_lr=1e300"])
def test_non_finite_or_absurd_learner_numbers_are_refused(setting, capsys):
    from swarmtrack.cli import main

    assert main(["train", "--algo", "fmasac", "--steps", "800", "--out", "/nonexistent/x", "--set", setting]) == 2
    assert "finite number of reasonable size" in capsys.readouterr().err
