"""Property tests of the batched core over many random states and action sequences.

The invariants come from the environment model (docs/model.md): positions stay on the map, headings in [-pi, pi),
every reward part within the range the model derives for it, the team reward is
sum_i(tracking + collision + boundary) + kappa * ser, episodes are reproducible from the seed and do
not depend on the batch size, and nothing outside a UAV's sensing / communication range reaches its
observation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from swarmtrack.env import vector_env

PI = math.pi
MOTIONS = ("straight", "random_turn", "evasive")
SETTINGS = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ---------------------------------------------------------------------------------------- strategies
def _xy(n: int, size: float):
    return hnp.arrays(np.float64, (n, 2), elements=st.floats(0.0, size, allow_nan=False))


def _headings(n: int):
    return hnp.arrays(np.float64, (n,), elements=st.floats(-PI, PI, exclude_max=True, allow_nan=False))


@st.composite
def cases(draw, max_batch: int = 3, motions=MOTIONS):
    """A config (as overrides), a batch of given or random starts, kappa, and an action sequence."""
    n = draw(st.integers(1, 6))
    m = draw(st.integers(1, 6))
    size = draw(st.sampled_from([300.0, 1000.0, 2000.0, 5000.0]) | st.floats(250.0, 6000.0))
    n_actions = draw(st.integers(2, 7))
    overrides = {
        "n_uavs": n, "n_targets": m, "map_size": size, "n_actions": n_actions,
        "target_motion": draw(st.sampled_from(motions)),
        "spawn_fraction": draw(st.sampled_from([0.25, 1.0]) | st.floats(0.01, 1.0)),
        "obs_range": draw(st.sampled_from([200.0]) | st.floats(20.0, 600.0)),
        "comm_range": draw(st.sampled_from([800.0]) | st.floats(50.0, 1500.0)),
    }
    batch = draw(st.integers(1, max_batch))
    options = {}
    if draw(st.booleans()):  # given starts (otherwise the seeded random draw)
        options["uav_xy"] = draw(_xy(n, size).map(lambda a: np.broadcast_to(a, (batch, n, 2)).copy()))
        options["target_xy"] = draw(_xy(m, size))
        options["uav_heading"] = draw(_headings(n))
        options["target_heading"] = draw(_headings(m))
    kappa = draw(st.floats(0.0, 1.0))
    options["kappa"] = kappa
    steps = draw(st.integers(1, 25))
    actions = draw(hnp.arrays(np.int64, (steps, batch, n), elements=st.integers(0, n_actions - 1)))
    seed = draw(st.integers(0, 2**32))
    return overrides, batch, seed, options, actions


def _boundary_floor(size: float, scale: float = 1000.0) -> float:
    """The most negative boundary_i: d_iO is at most L/sqrt(2) (a corner)."""
    return 1.0 - math.exp((size / math.sqrt(2) - size / 2) / scale)


def _reference_parts(uav_xy, target_xy, cfg):
    """The model's step-5 reward parts from positions, in plain numpy (one env)."""
    n = uav_xy.shape[0]
    d_ut = np.linalg.norm(uav_xy[:, None, :] - target_xy[None, :, :], axis=-1)
    r = np.where(d_ut <= cfg.obs_range, (cfg.obs_range - d_ut) / cfg.obs_range + 1.0, 0.0)
    tracking = r.max(axis=1)
    d_uu = np.linalg.norm(uav_xy[:, None, :] - uav_xy[None, :, :], axis=-1)
    c = np.where(d_uu <= cfg.safe_distance, (d_uu - cfg.safe_distance) / cfg.safe_distance - 0.5, 0.0)
    np.fill_diagonal(c, 0.0)
    collision = c.min(axis=1) if n > 1 else np.zeros(1)
    half = cfg.map_size / 2
    d_o = np.linalg.norm(uav_xy - half, axis=-1)
    boundary = np.where(d_o > half, 1.0 - np.exp((d_o - half) / cfg.boundary_scale), 0.0)
    iu = np.triu_indices(n, 1)
    close = d_uu[iu][d_uu[iu] <= cfg.comm_range]
    ser = (close.mean() - cfg.safe_distance) / (cfg.ser_distance - cfg.safe_distance) if close.size else 0.0
    return tracking, collision, boundary, ser


def _check_state(env) -> None:
    L = env.config.map_size
    for xy in (env.uav_xy, env.target_xy):
        assert np.all(xy >= 0.0) and np.all(xy <= L), xy
    for h in (env.uav_heading, env.target_heading):
        assert np.all(h >= -PI) and np.all(h < PI), h


# ---------------------------------------------------------------------------------------- invariants
@SETTINGS
@given(cases())
def test_state_and_reward_invariants(case):
    overrides, batch, seed, options, actions = case
    env = vector_env("3v3", num_envs=batch, seed=seed, **overrides)
    cfg = env.config
    n, L = cfg.n_uavs, cfg.map_size
    obs, _ = env.reset(options=options)
    if "uav_xy" in options:
        np.testing.assert_array_equal(env.uav_xy, options["uav_xy"])
        want = np.broadcast_to(options["target_xy"], env.target_xy.shape)
        np.testing.assert_array_equal(env.target_xy, want)
    _check_state(env)
    assert obs.shape == (batch, n, env.obs_dim) and obs.dtype == np.float32
    kappa = options["kappa"]
    ser_lo = (0.0 - cfg.safe_distance) / (cfg.ser_distance - cfg.safe_distance)
    ser_hi = (cfg.comm_range - cfg.safe_distance) / (cfg.ser_distance - cfg.safe_distance)
    floor = _boundary_floor(L, cfg.boundary_scale)
    for t, act in enumerate(actions, start=1):
        before = env.snapshot()
        obs, reward, terminated, truncated, info = env.step(act)
        _check_state(env)
        assert np.all(np.isfinite(obs))
        assert reward.shape == (batch,) and not terminated.any()
        assert np.array_equal(truncated, np.full(batch, t >= cfg.episode_limit))
        # Spec step 2: UAVs move with the heading they had before this action, clipped to the map.
        step = cfg.uav_speed * cfg.dt
        want_x = np.clip(before["uav_xy"][..., 0] + step * np.cos(before["uav_heading"]), 0, L)
        want_y = np.clip(before["uav_xy"][..., 1] + step * np.sin(before["uav_heading"]), 0, L)
        np.testing.assert_allclose(env.uav_xy[..., 0], want_x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(env.uav_xy[..., 1], want_y, rtol=0, atol=1e-9)
        # Targets move at v_T (a wall mirror only shortens the displacement).
        moved = np.linalg.norm(env.target_xy - before["target_xy"], axis=-1)
        assert np.all(moved <= cfg.target_speed * cfg.dt + 1e-9)
        tr, co, bo, ser = info["tracking"], info["collision"], info["boundary"], info["ser"]
        assert np.all((tr == 0.0) | ((tr >= 1.0) & (tr <= 2.0))), tr
        assert np.all((co == 0.0) | ((co >= -1.5) & (co <= -0.5))), co
        if n == 1:
            assert np.all(co == 0.0) and np.all(ser == 0.0)
        assert np.all(bo <= 0.0) and np.all(bo >= floor - 1e-12), (bo, floor)
        assert np.all((ser == 0.0) | ((ser >= ser_lo - 1e-12) & (ser <= ser_hi + 1e-12))), ser
        np.testing.assert_array_equal(info["kappa"], np.full(batch, kappa))
        want = (tr + co + bo).sum(axis=1) + kappa * ser
        np.testing.assert_allclose(reward, want, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(info["tracked"], tr > 0.0)
        for b in range(batch):
            ref = _reference_parts(env.uav_xy[b], env.target_xy[b], cfg)
            for got, exp in zip((tr[b], co[b], bo[b], ser[b]), ref, strict=True):
                np.testing.assert_allclose(got, exp, rtol=1e-9, atol=1e-9)
        # The observation is a pure function of the state.
        np.testing.assert_array_equal(obs, env.observe())


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 6), st.floats(-50.0, 50.0), st.integers(0, 2**32))
def test_wide_heading_options_are_wrapped_and_preserve_direction(n, heading, seed):
    env = vector_env("3v3", seed=seed, n_uavs=n, target_motion="straight")
    env.reset(options={"uav_heading": np.full(n, heading), "target_heading": np.full(3, heading)})
    for h in (env.uav_heading, env.target_heading):
        assert np.all(h >= -PI) and np.all(h < PI), h
        np.testing.assert_allclose(np.cos(h), math.cos(heading), atol=1e-12)
        np.testing.assert_allclose(np.sin(h), math.sin(heading), atol=1e-12)


def test_reset_heading_just_below_minus_pi_wraps_into_range():
    env = vector_env("3v3", seed=0, target_motion="straight")
    h = np.nextafter(-PI, -np.inf)
    env.reset(options={"uav_heading": [h, 0.0, 0.0], "target_heading": [h, 0.0, 0.0]})
    assert env.uav_heading[0, 0] < PI
    assert env.target_heading[0, 0] < PI


def test_info_arrays_do_not_alias_the_state():
    env = vector_env("3v3", seed=0)
    env.reset(options={"kappa": 0.5})
    _, _, _, _, info = env.step(np.full((1, 3), 2))
    info["kappa"][:] = 1.0
    info["tracking"][:] = 99.0
    np.testing.assert_array_equal(env.kappa, [0.5])


# ---------------------------------------------------------------------------------------- seeding
def _run(env, actions, options=None, episodes=2):
    """Snapshots, obs, rewards and info parts of `episodes` consecutive episodes."""
    out = []
    for _ in range(episodes):
        obs, _ = env.reset(options=options)
        out.append((env.snapshot(), obs))
        for act in actions:
            obs, reward, _, _, info = env.step(act)
            out.append((env.snapshot(), obs, reward, info["tracking"], info["collision"], info["boundary"],
                        info["ser"]))
    return out


def _assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            if isinstance(u, dict):
                assert u.keys() == v.keys()
                for key in u:
                    np.testing.assert_array_equal(u[key], v[key])
            else:
                np.testing.assert_array_equal(u, v)


@SETTINGS
@given(cases(max_batch=4, motions=("random_turn", "evasive", "straight")))
def test_same_seed_same_episodes(case):
    overrides, batch, seed, options, actions = case
    options = {k: v for k, v in options.items() if k == "kappa"}  # random starts exercise the seeded draw
    a = vector_env("3v3", num_envs=batch, seed=seed, **overrides)
    b = vector_env("3v3", num_envs=batch, seed=seed, **overrides)
    run_a = _run(a, actions, options)
    _assert_same(run_a, _run(b, actions, options))
    # Re-seeding a used env restarts the same episode stream.
    a.reset(seed=seed)
    first = a.snapshot()
    np.testing.assert_array_equal(first["uav_xy"], run_a[0][0]["uav_xy"])
    np.testing.assert_array_equal(first["target_heading"], run_a[0][0]["target_heading"])


def test_different_seeds_or_episodes_differ():
    a, b = vector_env("3v3", seed=1), vector_env("3v3", seed=2)
    a.reset()
    b.reset()
    assert not np.array_equal(a.uav_xy, b.uav_xy)
    first = a.snapshot()
    a.reset()
    assert not np.array_equal(a.uav_xy, first["uav_xy"])
    # random_turn targets turn, with different draws in different envs of one batch
    c = vector_env("3v3", num_envs=2, seed=3, target_motion="random_turn")
    same = {"target_heading": np.zeros(3), "target_xy": np.full((3, 2), 1000.0)}
    c.reset(options=same)
    c.step(np.full((2, 3), 2))
    assert np.all(c.target_heading != 0.0)
    assert not np.array_equal(c.target_heading[0], c.target_heading[1])


@SETTINGS
@given(cases(max_batch=1, motions=("random_turn", "evasive", "straight")), st.integers(2, 6), st.booleans())
def test_episode_does_not_depend_on_batch_size(case, big, given_starts):
    overrides, _, seed, options, actions = case
    if not given_starts:
        options = {"kappa": options["kappa"]}
    elif "uav_xy" in options:
        options = {**options, "uav_xy": options["uav_xy"][0]}
    n = overrides["n_uavs"]
    rng = np.random.default_rng(seed)
    others = rng.integers(0, overrides["n_actions"], size=(len(actions), big - 1, n))
    actions_big = np.concatenate([actions, others], axis=1)
    small = vector_env("3v3", num_envs=1, seed=seed, **overrides)
    large = vector_env("3v3", num_envs=big, seed=seed, **overrides)
    run_small = _run(small, actions, options)
    run_large = _run(large, actions_big, options)
    env0 = [tuple({k: (v[:1] if isinstance(v, np.ndarray) else v) for k, v in x.items()}
                  if isinstance(x, dict) else x[:1] for x in rec) for rec in run_large]
    _assert_same(run_small, env0)
    # and env b of a batch of `big` is env b of a batch of big + 3
    larger = vector_env("3v3", num_envs=big + 3, seed=seed, **overrides)
    extra = rng.integers(0, overrides["n_actions"], size=(len(actions), 3, n))
    run_larger = _run(larger, np.concatenate([actions_big, extra], axis=1), options)
    head = [tuple({k: (v[:big] if isinstance(v, np.ndarray) else v) for k, v in x.items()}
                  if isinstance(x, dict) else x[:big] for x in rec) for rec in run_larger]
    _assert_same(run_large, head)


# ---------------------------------------------------------------------------------------- locality
@st.composite
def locality_cases(draw):
    n = draw(st.integers(1, 6))
    m = draw(st.integers(1, 6))
    size = draw(st.sampled_from([2000.0, 5000.0]))
    overrides = {"n_uavs": n, "n_targets": m, "map_size": size,
                 "target_motion": draw(st.sampled_from(["straight", "random_turn"])),
                 "obs_range": draw(st.floats(50.0, 400.0)), "comm_range": draw(st.floats(100.0, 900.0))}
    return (overrides, draw(_xy(n, size)), draw(_headings(n)), draw(_xy(m, size)), draw(_headings(m)),
            draw(st.integers(0, n - 1)), draw(st.integers(0, 2**32)))


def _dist(a, b) -> float:
    return float(np.hypot(*(np.asarray(a) - np.asarray(b))))


@SETTINGS
@given(locality_cases(), st.data())
def test_far_target_does_not_reach_observation(case, data):
    overrides, uav_xy, uav_h, tgt_xy, tgt_h, i, seed = case
    m = overrides["n_targets"]
    size = overrides["map_size"]
    k = data.draw(st.integers(0, m - 1), label="k")
    moved_xy = data.draw(st.tuples(st.floats(0.0, size), st.floats(0.0, size)), label="moved_xy")
    moved_h = data.draw(st.floats(-PI, PI, exclude_max=True), label="moved_h")
    d_o = overrides["obs_range"]
    assume(_dist(tgt_xy[k], uav_xy[i]) > d_o and _dist(moved_xy, uav_xy[i]) > d_o)
    other_xy, other_h = tgt_xy.copy(), tgt_h.copy()
    other_xy[k], other_h[k] = moved_xy, moved_h
    a = vector_env("3v3", seed=seed, **overrides)
    b = vector_env("3v3", seed=seed, **overrides)
    obs_a, _ = a.reset(options={"uav_xy": uav_xy, "uav_heading": uav_h, "target_xy": tgt_xy,
                                "target_heading": tgt_h})
    obs_b, _ = b.reset(options={"uav_xy": uav_xy, "uav_heading": uav_h, "target_xy": other_xy,
                                "target_heading": other_h})
    assert np.array_equal(obs_a[:, i], obs_b[:, i])
    assert np.array_equal(a.observe()[:, i], b.observe()[:, i])
    assert np.all(obs_a[0, i, 4 + 5 * k: 9 + 5 * k] == 0.0)
    actions = data.draw(hnp.arrays(np.int64, (3, 1, overrides["n_uavs"]), elements=st.integers(0, 4)),
                        label="actions")
    for act in actions:
        obs_a = a.step(act)[0]
        obs_b = b.step(act)[0]
        np.testing.assert_array_equal(a.uav_xy, b.uav_xy)  # targets do not move UAVs
        if min(_dist(a.target_xy[0, k], a.uav_xy[0, i]), _dist(b.target_xy[0, k], b.uav_xy[0, i])) <= d_o:
            break  # came into range: nothing more to check
        assert np.array_equal(obs_a[:, i], obs_b[:, i])


@SETTINGS
@given(locality_cases(), st.data())
def test_far_uav_does_not_reach_observation(case, data):
    overrides, uav_xy, uav_h, tgt_xy, tgt_h, i, seed = case
    n = overrides["n_uavs"]
    assume(n >= 2)
    size = overrides["map_size"]
    j = data.draw(st.integers(0, n - 1).filter(lambda x: x != i), label="j")
    moved_xy = data.draw(st.tuples(st.floats(0.0, size), st.floats(0.0, size)), label="moved_xy")
    moved_h = data.draw(st.floats(-PI, PI, exclude_max=True), label="moved_h")
    rates = data.draw(st.tuples(st.integers(0, 4), st.integers(0, 4)), label="last actions")
    d_c = overrides["comm_range"]
    assume(_dist(uav_xy[j], uav_xy[i]) > d_c and _dist(moved_xy, uav_xy[i]) > d_c)
    other_xy, other_h = uav_xy.copy(), uav_h.copy()
    other_xy[j], other_h[j] = moved_xy, moved_h
    a = vector_env("3v3", seed=seed, **overrides)
    b = vector_env("3v3", seed=seed, **overrides)
    a.reset(options={"uav_xy": uav_xy, "uav_heading": uav_h, "target_xy": tgt_xy, "target_heading": tgt_h})
    b.reset(options={"uav_xy": other_xy, "uav_heading": other_h, "target_xy": tgt_xy,
                     "target_heading": tgt_h})
    amax = a.config.max_turn_rate
    a.last_rate[0, j] = (rates[0] - 2) / 2 * amax
    b.last_rate[0, j] = (rates[1] - 2) / 2 * amax
    obs_a, obs_b = a.observe(), b.observe()
    assert np.array_equal(obs_a[:, i], obs_b[:, i])
    slot = j if j < i else j - 1
    start = 4 + 5 * overrides["n_targets"] + 6 * slot
    assert np.all(obs_a[0, i, start: start + 6] == 0.0)
    # ... and after steps where j's action differs too (targets straight or random_turn: they ignore UAVs)
    actions = data.draw(hnp.arrays(np.int64, (3, 1, n), elements=st.integers(0, 4)), label="actions")
    for act in actions:
        act_b = act.copy()
        act_b[0, j] = (act[0, j] + 1 + rates[1]) % 5
        obs_a = a.step(act)[0]
        obs_b = b.step(act_b)[0]
        np.testing.assert_array_equal(a.target_xy, b.target_xy)
        if min(_dist(a.uav_xy[0, j], a.uav_xy[0, i]), _dist(b.uav_xy[0, j], b.uav_xy[0, i])) <= d_c:
            break
        assert np.array_equal(obs_a[:, i], obs_b[:, i])


def test_near_objects_do_reach_observation():
    """The converse (so the locality tests can fail): a target within d_o and a UAV within d_c show."""
    env = vector_env("3v3", seed=0, target_motion="straight")
    uav_xy = np.array([[1000.0, 1000.0], [1500.0, 1000.0], [1900.0, 1900.0]])
    tgt_xy = np.array([[1100.0, 1000.0], [1000.0, 1300.0], [100.0, 100.0]])
    obs, _ = env.reset(options={"uav_xy": uav_xy, "uav_heading": np.zeros(3), "target_xy": tgt_xy,
                                "target_heading": np.array([0.0, PI / 2, 0.0])})
    o = obs[0, 0]
    np.testing.assert_allclose(o[:4], [0.0, 0.0, 1.0, 0.0])
    np.testing.assert_allclose(o[4:9], [1.0, 0.5, 0.0, 40 / 60, 0.0], atol=1e-7)
    np.testing.assert_array_equal(o[9:19], np.zeros(10))  # targets 1 (300 m) and 2 are out of range
    np.testing.assert_allclose(o[19:25], [1.0, 500 / 800, 0.0, 1.0, 0.0, 0.0], atol=1e-7)
    np.testing.assert_array_equal(o[25:31], np.zeros(6))  # UAV 2 is 1273 m away
    env.last_rate[0, 1] = env.config.max_turn_rate
    assert env.observe()[0, 0, 24] == pytest.approx(1.0)
