"""The PettingZoo wrapper: API compliance, spaces, step-for-step equality with the core, infos, episode end."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo.test import parallel_api_test, parallel_seed_test

import swarmtrack.env
from swarmtrack.env import EpisodeOverError, parallel_env, vector_env

INFO_KEYS = {"tracking", "collision", "boundary", "tracked", "ser", "kappa"}
# (scenario, overrides) pairs: the presets and a 1v1 override.
SETUPS = [("3v3", {}), ("3v3", {"n_uavs": 1, "n_targets": 1}), ("5v5", {})]
IDS = ["3v3", "1v1", "5v5"]
# PettingZoo's API test resets with options={"options": 1}; the wrapper warns about it by design.
pytestmark = pytest.mark.filterwarnings("ignore:ignoring unknown reset options:UserWarning")


def test_parallel_env_is_exported():  # docs/environment.md
    assert "parallel_env" in swarmtrack.env.__all__
    assert swarmtrack.env.parallel_env is parallel_env


@pytest.mark.parametrize(("scenario", "overrides"), SETUPS, ids=IDS)
def test_parallel_api(scenario, overrides):
    parallel_api_test(parallel_env(scenario, **overrides), num_cycles=200)


@pytest.mark.parametrize(("scenario", "overrides"), SETUPS, ids=IDS)
def test_parallel_seed(scenario, overrides):
    parallel_seed_test(lambda: parallel_env(scenario, **overrides))


@pytest.mark.parametrize(("scenario", "overrides"), SETUPS + [("3v3-uniform", {"target_motion": "evasive"})],
                         ids=[*IDS, "3v3-uniform-evasive"])
def test_spaces_and_observations_inside_them(scenario, overrides):
    env = parallel_env(scenario, **overrides)
    cfg = env.config
    n, m = cfg.n_uavs, cfg.n_targets
    assert env.possible_agents == [f"uav_{i}" for i in range(n)]
    obs_dim = 4 + 5 * m + 6 * (n - 1)
    for a in env.possible_agents:
        box, disc = env.observation_space(a), env.action_space(a)
        assert isinstance(box, spaces.Box) and box.dtype == np.float32 and box.shape == (obs_dim,)
        assert isinstance(disc, spaces.Discrete) and disc.n == cfg.n_actions
        assert np.all(box.low <= box.high)
    rng = np.random.default_rng(0)
    present = 0
    for episode in range(2):
        if episode == 0:  # everyone close together: every slot filled
            c = cfg.map_size / 2
            obs, infos = env.reset(seed=7, options={"uav_xy": np.full((n, 2), c) + rng.uniform(-30, 30, (n, 2)),
                                                    "target_xy": np.full((m, 2), c)})
        else:
            obs, infos = env.reset(seed=8)
        assert set(obs) == set(env.agents) == set(env.possible_agents)
        assert set(infos) == set(env.agents) and all(set(i) == INFO_KEYS for i in infos.values())
        assert all(not i["tracked"] and i["tracking"] == 0.0 for i in infos.values())
        steps = 0
        while env.agents:
            for a in env.agents:
                assert obs[a].dtype == np.float32 and obs[a].shape == (obs_dim,)
                assert env.observation_space(a).contains(obs[a]), (a, obs[a])
                present += int(obs[a][4::5][:m].sum() > 0)
            actions = {a: int(rng.integers(cfg.n_actions)) for a in env.agents}
            obs, rewards, terms, truncs, infos = env.step(actions)
            steps += 1
        assert steps == cfg.episode_limit
        for a in env.possible_agents:
            assert env.observation_space(a).contains(obs[a])
    assert present > 0  # the target slots were exercised, not only the all-zero padding


def _core_and_wrapper(seed, **overrides):
    core = vector_env("3v3", num_envs=1, seed=seed, **overrides)
    wrapper = parallel_env("3v3", **overrides)
    return core, wrapper


@pytest.mark.parametrize("seed", [0, 1, 12345, 2**40 + 3])
@pytest.mark.parametrize("motion", ["random_turn", "evasive", "straight"])
@pytest.mark.parametrize("given", [False, True], ids=["random-start", "given-start"])
def test_wrapper_equals_core(seed, motion, given):
    core, wrapper = _core_and_wrapper(seed, target_motion=motion, n_uavs=4, n_targets=2)
    n = 4
    rng = np.random.default_rng(seed % 1000)
    options = {"kappa": 0.3}
    if given:
        options |= {"uav_xy": rng.uniform(800, 1200, (n, 2)), "uav_heading": rng.uniform(-np.pi, np.pi, n),
                    "target_xy": rng.uniform(900, 1100, (2, 2)), "target_heading": rng.uniform(-4, 4, 2)}
    core_obs, _ = core.reset(options=options)
    w_obs, _ = wrapper.reset(seed=seed, options=options)

    def compare(core_obs, w_obs):
        snap_c, snap_w = core.snapshot(), wrapper.snapshot()
        assert set(snap_w) == {"uav_xy", "uav_heading", "target_xy", "target_heading", "t"}
        assert snap_w["uav_xy"].shape == (n, 2) and snap_w["target_heading"].shape == (2,)
        assert isinstance(snap_w["t"], int) and snap_w["t"] == snap_c["t"]
        for key in ("uav_xy", "uav_heading", "target_xy", "target_heading"):
            np.testing.assert_array_equal(snap_w[key], snap_c[key][0])
        for i, a in enumerate(wrapper.possible_agents):
            np.testing.assert_array_equal(w_obs[a], core_obs[0, i])
        np.testing.assert_array_equal(wrapper.state(), core.state()[0])

    compare(core_obs, w_obs)
    if given:
        np.testing.assert_array_equal(wrapper.snapshot()["uav_xy"], options["uav_xy"])
    tracked_any = False
    for _ in range(40):
        act = rng.integers(0, 5, size=n)
        core_obs, reward, _, core_trunc, info = core.step(act[None, :])
        w_obs, rewards, terms, truncs, infos = wrapper.step({f"uav_{i}": int(act[i]) for i in range(n)})
        compare(core_obs, w_obs)
        assert rewards == dict.fromkeys(wrapper.possible_agents, float(reward[0]))
        assert all(type(r) is float for r in rewards.values())
        assert terms == dict.fromkeys(wrapper.possible_agents, False)
        assert truncs == dict.fromkeys(wrapper.possible_agents, bool(core_trunc[0]))
        assert set(infos) == set(wrapper.possible_agents)
        for i, a in enumerate(wrapper.possible_agents):
            inf = infos[a]
            assert set(inf) == INFO_KEYS
            for key in ("tracking", "collision", "boundary", "ser", "kappa"):
                assert type(inf[key]) is float, (key, type(inf[key]))
            assert type(inf["tracked"]) is bool
            assert inf["tracking"] == info["tracking"][0, i]
            assert inf["collision"] == info["collision"][0, i]
            assert inf["boundary"] == info["boundary"][0, i]
            assert inf["tracked"] == bool(info["tracked"][0, i]) == (inf["tracking"] > 0)
            assert inf["ser"] == info["ser"][0]
            assert inf["kappa"] == info["kappa"][0] == 0.3
            tracked_any |= inf["tracked"]
        parts = sum(infos[a]["tracking"] + infos[a]["collision"] + infos[a]["boundary"] for a in infos)
        assert rewards["uav_0"] == pytest.approx(parts + 0.3 * infos["uav_0"]["ser"], rel=1e-12, abs=1e-12)
    if given:
        assert tracked_any  # the start puts targets within range: the tracking fields were exercised


def test_wrapper_seed_reproduces_and_differs():
    a, b = parallel_env("3v3"), parallel_env("3v3")
    a.reset(seed=5)
    b.reset(seed=5)
    np.testing.assert_array_equal(a.snapshot()["uav_xy"], b.snapshot()["uav_xy"])
    b.reset(seed=6)
    assert not np.array_equal(a.snapshot()["uav_xy"], b.snapshot()["uav_xy"])
    # reset without a seed continues the stream: a new episode, reproducible from the first seed
    a.reset()
    c = parallel_env("3v3")
    c.reset(seed=5)
    c.reset()
    np.testing.assert_array_equal(a.snapshot()["target_xy"], c.snapshot()["target_xy"])


@pytest.mark.parametrize("limit", [1, 5])
def test_episode_ends_after_episode_limit(limit):
    env = parallel_env("3v3", episode_limit=limit, success_steps=0)
    env.reset(seed=0)
    for t in range(1, limit + 1):
        assert env.agents == env.possible_agents
        _, _, terms, truncs, _ = env.step(dict.fromkeys(env.agents, 2))
        assert terms == dict.fromkeys(env.possible_agents, False)
        assert truncs == dict.fromkeys(env.possible_agents, t == limit)
        assert env.snapshot()["t"] == t
    assert env.agents == []
    assert env.num_agents == 0 and env.max_num_agents == 3
    snap = env.snapshot()
    with pytest.raises(EpisodeOverError, match="reset"):
        env.step(dict.fromkeys(env.possible_agents, 2))
    assert issubclass(EpisodeOverError, RuntimeError)
    with pytest.raises(RuntimeError):
        env.step({})
    np.testing.assert_array_equal(env.snapshot()["uav_xy"], snap["uav_xy"])
    # reset revives it
    obs, _ = env.reset(seed=1)
    assert env.agents == env.possible_agents and env.snapshot()["t"] == 0 and set(obs) == set(env.agents)
    env.step(dict.fromkeys(env.agents, 0))
    assert env.snapshot()["t"] == 1


def test_step_before_reset_raises():
    with pytest.raises(EpisodeOverError):
        parallel_env("3v3").step({"uav_0": 2, "uav_1": 2, "uav_2": 2})
    with pytest.raises(EpisodeOverError):
        vector_env("3v3").step(np.full((1, 3), 2))


def test_core_episode_ends_after_episode_limit():
    env = vector_env("3v3", num_envs=2, seed=0, episode_limit=3, success_steps=1)
    env.reset()
    for t in range(1, 4):
        _, _, term, trunc, info = env.step(np.full((2, 3), 2))
        assert info["t"] == t
        np.testing.assert_array_equal(trunc, [t == 3, t == 3])
        np.testing.assert_array_equal(term, [False, False])
    with pytest.raises(EpisodeOverError):
        env.step(np.full((2, 3), 2))
    env.reset()
    assert env.t == 0


def test_default_episode_is_100_steps():
    env = parallel_env("3v3")
    env.reset(seed=0)
    steps = 0
    while env.agents:
        env.step(dict.fromkeys(env.agents, 2))
        steps += 1
    assert steps == 100


def test_unknown_reset_option_warns_and_known_ones_apply():
    env = parallel_env("3v3")
    xy = np.full((3, 2), 700.0)
    with pytest.warns(UserWarning, match="bogus"):
        env.reset(seed=0, options={"bogus": 1, "uav_xy": xy})
    np.testing.assert_array_equal(env.snapshot()["uav_xy"], xy)


def test_render_rgb_array():
    pytest.importorskip("swarmtrack.env.render")
    env = parallel_env("3v3", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(3):
        env.step(dict.fromkeys(env.agents, 1))
    frame = env.render()
    assert isinstance(frame, np.ndarray)
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.shape[0] > 0 and frame.shape[1] > 0
    assert frame.dtype == np.uint8
    assert frame.min() < frame.max()  # something is drawn
    env.close()


def test_bad_render_mode():
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env("3v3", render_mode="ascii")


def test_state_space_holds_state_and_max_cycles_sets_the_episode_limit():
    env = parallel_env("3v3", max_cycles=25)
    assert env.config.episode_limit == 25
    env.reset(seed=3)
    for _ in range(25):
        assert env.state_space.contains(env.state())
        env.step({a: 4 for a in env.agents})
    assert not env.agents  # truncated after max_cycles steps
    with pytest.raises(ValueError, match="disagree"):
        parallel_env("3v3", max_cycles=25, episode_limit=30)


def test_max_cycles_test_of_pettingzoo():
    from pettingzoo.test import max_cycles_test

    class Module:  # max_cycles_test wants a module with env() and parallel_env() taking max_cycles
        parallel_env = staticmethod(parallel_env)
        env = staticmethod(swarmtrack.env.aec_env)

    max_cycles_test(Module)


def test_render_accepts_a_legacy_mode_argument():
    env = parallel_env("3v3", render_mode="rgb_array")
    env.reset(seed=0)
    assert env.render("rgb_array").ndim == 3 and env.render().ndim == 3


def test_spaces_do_not_keep_envs_alive():
    import gc
    import weakref

    env = parallel_env("10v10")
    env.observation_space("uav_0"), env.action_space("uav_0")
    ref = weakref.ref(env)
    del env
    gc.collect()
    assert ref() is None
