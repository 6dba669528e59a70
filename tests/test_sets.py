"""The entity-set input encoder (nn/sets.py): pooling by hand, slot permutations, any swarm size."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from swarmtrack.algos import FMASAC, MAPPO, FMASACConfig, MAPPOConfig
from swarmtrack.env import make_config, vector_env
from swarmtrack.env.observations import TARGET_FEATURES, UAV_FEATURES, ObsLayout
from swarmtrack.nn import EntitySetEncoder, InputLayout
from swarmtrack.nn.features import MEMORY_FEATURES
from swarmtrack.nn.sets import encode_and_pool, masked_pool
from swarmtrack.train.loop import env_spec


def test_masked_pool_by_hand():
    tokens = torch.tensor([[1.0, 0.0], [3.0, 4.0], [100.0, 100.0]])  # the third is masked out
    mask = torch.tensor([True, True, False])
    np.testing.assert_allclose(masked_pool(tokens, mask).numpy(), [2.0, 2.0, 3.0, 4.0])
    # nothing in the set: zeros, not -inf or nan
    np.testing.assert_array_equal(masked_pool(tokens, torch.zeros(3, dtype=torch.bool)).numpy(), [0.0] * 4)
    # an empty set (one UAV: no neighbour slots)
    assert masked_pool(torch.zeros(5, 0, 2), torch.zeros(5, 0, dtype=torch.bool)).shape == (5, 4)


def test_split_reads_each_block_and_refuses_a_wrong_width():
    layout = InputLayout(n_uavs=2, n_targets=2, n_actions=3, memory=False)
    width = 4 + 2 * TARGET_FEATURES + UAV_FEATURES + 3 + 2
    x = torch.arange(width, dtype=torch.float32)
    own, (targets,), target_mask, uavs, _ = layout.split(x)  # without memory a target token has one part
    assert own.tolist() == [0, 1, 2, 3, 20, 21, 22]  # own block, then the last action (the id is not read)
    assert targets[1].tolist() == [9, 10, 11, 12, 13] and uavs[0].tolist() == [14, 15, 16, 17, 18, 19]
    assert target_mask.tolist() == [True, True]
    with pytest.raises(ValueError, match="agent input has"):
        layout.split(torch.zeros(width + 1))


def test_split_with_memory_gives_each_target_its_observation_and_memory_parts():
    layout = InputLayout(n_uavs=2, n_targets=2, n_actions=3, memory=True)
    width = 4 + 2 * TARGET_FEATURES + UAV_FEATURES + 2 * MEMORY_FEATURES + 3 + 2
    x = torch.arange(width, dtype=torch.float32)
    _, (seen, memory), target_mask, _, _ = layout.split(x)
    assert seen[0].tolist() == [4, 5, 6, 7, 8] and memory[1].tolist() == [27, 28, 29, 30, 31, 32, 33]
    assert target_mask.tolist() == [True, True]


def test_encoding_only_the_masked_in_tokens_matches_the_dense_form():
    """encode_and_pool skips the empty slots; the dense form encodes every slot and masks after. The
    same max to the bit, the same mean and weight gradients up to the rounding of a sum's order."""
    torch.manual_seed(0)
    layer = torch.nn.Linear(7, 16)
    parts = (torch.randn(4, 9, 6, 3), torch.randn(4, 9, 6, 4))
    mask = torch.rand(4, 9, 6) < 0.3
    mask[0, 0] = False  # an empty set
    mask[1, 2] = True  # a full one
    dense = masked_pool(torch.relu(layer(torch.cat(parts, -1))), mask)
    sparse = encode_and_pool(layer, parts, mask)
    assert torch.equal(dense[..., 16:], sparse[..., 16:]) and torch.equal(sparse[0, 0], torch.zeros(32))
    torch.testing.assert_close(dense, sparse, rtol=1e-6, atol=1e-6)
    assert not torch.equal(sparse[1, 2], torch.zeros(32))
    for a, b in zip(torch.autograd.grad(dense.square().sum(), [layer.weight, layer.bias]),
                    torch.autograd.grad(sparse.square().sum(), [layer.weight, layer.bias]), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
    # nothing in any set (no target in sight yet): zeros
    assert torch.equal(encode_and_pool(layer, parts, torch.zeros_like(mask)), torch.zeros(4, 9, 32))
    # a set with no slots at all (one UAV has no neighbours)
    assert encode_and_pool(layer, torch.zeros(5, 0, 7), torch.zeros(5, 0, dtype=torch.bool)).shape == (5, 32)


def test_the_encoder_is_one_linear_layer_over_the_joined_parts():
    """forward sums each part through its own columns of mix's weight: the same as mix(cat(parts)),
    on the inputs of real 3v3 episodes (targets in sight and remembered, neighbours in range)."""
    learner = sets_learner("3v3")
    obs = rollout_obs("3v3")
    actions = torch.randint(0, 5, (obs.shape[0], obs.shape[1] - 1, 3), generator=torch.Generator().manual_seed(0))
    x = learner.inputs({"obs": obs, "actions": actions})
    enc = learner.actor.nets[0].encoder
    own, targets, target_mask, uavs, uav_mask = enc.layout.split(x)
    assert target_mask.any() and uav_mask.any() and not target_mask.all()
    joined = torch.cat([own, encode_and_pool(enc.target, targets, target_mask),
                        encode_and_pool(enc.neighbour, uavs, uav_mask)], -1)
    torch.testing.assert_close(enc(x), enc.mix(joined), rtol=1e-5, atol=1e-6)


def rollout_obs(scenario: str, steps: int = 30, seed: int = 1) -> torch.Tensor:
    """[B, T, n, obs_dim] of random-action episodes from their start: real masks, memory that fills."""
    env = vector_env(scenario, num_envs=6, seed=seed)
    obs, _ = env.reset()
    rng = np.random.default_rng(seed)
    frames = [obs]
    for _ in range(steps - 1):
        obs, *_ = env.step(rng.integers(0, 5, size=(6, env.n_uavs)))
        frames.append(obs)
    return torch.as_tensor(np.stack(frames, 1))


def permute_slots(obs: torch.Tensor, layout: ObsLayout, targets: list[int], uavs: list[int]) -> torch.Tensor:
    t = obs[..., layout.target_start : layout.uav_start].reshape(*obs.shape[:-1], layout.n_targets, -1)
    u = obs[..., layout.uav_start :].reshape(*obs.shape[:-1], layout.n_uavs - 1, -1)
    return torch.cat([obs[..., : layout.target_start], t[..., targets, :].flatten(-2), u[..., uavs, :].flatten(-2)], -1)


def sets_learner(scenario: str, memory: bool = True, seed: int = 0) -> FMASAC:
    spec = env_spec(make_config(scenario))
    return FMASAC(spec, FMASACConfig(encoder="sets", target_memory=memory, hidden_dim=16), seed=seed)


@pytest.mark.parametrize("memory", [False, True])
def test_permuting_target_or_neighbour_slots_leaves_actor_and_critic_unchanged(memory):
    learner = sets_learner("3v3", memory)
    obs = rollout_obs("3v3")
    B, T1, n = obs.shape[:3]  # T + 1 observations, T actions
    actions = torch.randint(0, 5, (B, T1 - 1, n), generator=torch.Generator().manual_seed(0))
    layout = ObsLayout(3, 3)

    def outputs(o):
        x = learner.inputs({"obs": o, "actions": actions})
        return learner.actor(x)[0], learner.critic(x)[0]

    logits, q = outputs(obs)
    assert (obs[..., layout.target_start] > 0.5).any()  # some target in sight, so the test can fail
    for targets, uavs in (([2, 0, 1], [0, 1]), ([0, 1, 2], [1, 0]), ([1, 2, 0], [1, 0])):
        p_logits, p_q = outputs(permute_slots(obs, layout, targets, uavs))
        torch.testing.assert_close(p_logits, logits, atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(p_q, q, atol=1e-5, rtol=1e-5)
    # the fixed-slot encoder is not invariant: the same permutation moves its outputs
    slots = FMASAC(learner.spec, FMASACConfig(encoder="slots", target_memory=memory, hidden_dim=16), seed=0)
    x, px = (slots.inputs({"obs": o, "actions": actions}) for o in (obs, permute_slots(obs, layout, [2, 0, 1], [1, 0])))
    assert not torch.allclose(slots.actor(x)[0], slots.actor(px)[0], atol=1e-4)


def test_one_set_of_weights_acts_on_three_swarm_sizes():
    trained = sets_learner("3v3")
    weights = trained.actor.state_dict()
    for scenario in ("3v3", "5v5", "10v10"):
        other = sets_learner(scenario, seed=7)
        other.actor.load_state_dict(weights)  # strict: same names and shapes whatever n and m
        policy = other.policy(deterministic=True)
        env = vector_env(scenario, num_envs=2, seed=0)
        obs, _ = env.reset()
        policy.reset(2)
        action = policy.act(obs)
        assert action.shape == (2, env.n_uavs) and ((action >= 0) & (action < 5)).all()
    assert all(p.shape[0] <= 64 for p in weights.values())  # no weight sized by n or m (16 wide here)


def test_set_encoder_ignores_the_agent_id():
    layout = InputLayout(n_uavs=3, n_targets=3, n_actions=5, memory=False)
    enc = EntitySetEncoder(layout, 8)
    x = torch.randn(4, ObsLayout(3, 3).obs_dim + 5 + 3)
    y = x.clone()
    y[..., -3:] = torch.eye(3)[[2, 0, 1, 1]]
    torch.testing.assert_close(enc(x), enc(y))


def test_mappo_and_fmasac_train_with_the_set_encoder():
    from helpers import random_batch

    spec = env_spec(make_config("3v3", episode_limit=12))
    fm = FMASAC(spec, FMASACConfig(encoder="sets", hidden_dim=8), seed=0)
    before = [p.detach().clone() for p in fm.actor.parameters()]
    losses = fm.update(random_batch(spec))
    assert np.isfinite(losses["losses/critic"]) and any(
        not torch.equal(a, b) for a, b in zip(before, fm.actor.parameters(), strict=True))
    mappo = MAPPO(spec, MAPPOConfig(encoder="sets", hidden_dim=8), seed=0)
    assert isinstance(mappo.actor.nets[0].encoder, EntitySetEncoder)
    with pytest.raises(ValueError, match="encoder"):
        FMASACConfig(encoder="graph")


def test_a_set_run_evaluates_and_renders_on_other_swarm_sizes(tmp_path, capsys):
    from swarmtrack.cli import main

    out = tmp_path / "sets"
    tiny = ["n_uavs=2", "n_targets=2", "episode_limit=10", "num_envs=2", "batch_size=4", "buffer_size=50",
            "hidden_dim=8", "eval_interval=20", "eval_episodes=2", "checkpoint_interval=20", "target_memory=true"]
    assert main(["train", "--algo", "fmasac", "--steps", "40", "--out", str(out), "--no-progress",
                 "--set", "encoder=sets", *tiny]) == 0
    assert main(["evaluate", str(out), "--scenario", "5v5", "--episodes", "2", "--out", str(tmp_path / "e.json")]) == 0
    import json

    assert len(json.loads((tmp_path / "e.json").read_text())["per_episode"][0]["uav_tracking_steps"]) == 5
    assert main(["render", str(out), "--scenario", "3v3", "--set", "n_uavs=4", "n_targets=1",
                 "--out", str(tmp_path / "r.png")]) == 0
    assert main(["evaluate", str(out), "--scenario", "3v3", "--set", "n_actions=3", "--episodes", "2"]) == 2
    assert "chooses among 5 actions, not 3" in capsys.readouterr().err


def random_state(n: int, m: int, lead=(4, 6)) -> torch.Tensor:
    return torch.randn(*lead, 5 * n + 4 * m + 1)


def permute_state(state: torch.Tensor, n: int, m: int, uavs: list[int], targets: list[int]) -> torch.Tensor:
    u = state[..., : 5 * n].reshape(*state.shape[:-1], n, 5)[..., uavs, :]
    t = state[..., 5 * n : 5 * n + 4 * m].reshape(*state.shape[:-1], m, 4)[..., targets, :]
    return torch.cat([u.flatten(-2), t.flatten(-2), state[..., -1:]], -1)


def test_the_state_encoder_follows_a_permutation_of_uavs_and_ignores_one_of_targets():
    from swarmtrack.nn.sets import StateLayout, StateSetEncoder

    torch.manual_seed(0)
    enc = StateSetEncoder(StateLayout(4, 3), 16)
    state = random_state(4, 3)
    e = enc(state)  # [4, 6, n, H]
    moved = enc(permute_state(state, 4, 3, [2, 0, 3, 1], [1, 2, 0]))
    torch.testing.assert_close(moved, e[..., [2, 0, 3, 1], :])
    with pytest.raises(ValueError, match="the state has"):
        enc(random_state(3, 3))


def test_set_mixer_and_value_act_on_three_swarm_sizes_with_one_set_of_weights():
    from swarmtrack.nn.sets import SetMonotonicMixer, SetValue, StateLayout

    mixer, value = SetMonotonicMixer(StateLayout(3, 3), 8), SetValue(StateLayout(3, 3), 8, per_uav=True)
    for n, m in ((3, 3), (5, 5), (10, 10)):
        mixer.encode.layout = value.encode.layout = StateLayout(n, m)
        w, b = mixer.weights(random_state(n, m))
        assert w.shape == (4, 6, n) and (w >= 0).all() and b.shape == (4, 6)
        assert value(random_state(n, m)).shape == (4, 6, n)


def test_every_whole_learner_is_size_agnostic_with_state_encoder_sets(tmp_path):
    from swarmtrack.cli import main
    from swarmtrack.train import RunSpec

    tiny = ["n_uavs=2", "n_targets=2", "episode_limit=10", "num_envs=2", "hidden_dim=8", "eval_interval=20",
            "eval_episodes=2", "checkpoint_interval=20", "state_encoder=sets"]
    off_policy = ["batch_size=4", "buffer_size=50"]
    for algo, extra in (("fmasac", [*off_policy, "credit=team"]), ("mappo", []), ("masac", off_policy),
                        ("maddpg", off_policy), ("maddpg", [*off_policy, "critic_input=state"])):
        out = tmp_path / f"{algo}{len(extra)}"
        assert main(["train", "--algo", algo, "--steps", "40", "--out", str(out), "--no-progress",
                     "--set", *tiny, *extra]) == 0
        from swarmtrack.train import Run

        run = Run.create(tmp_path / f"{out.name}_3v3", RunSpec.fine_tuned(out, {"n_uavs": 3, "n_targets": 3},
                                                                         total_steps=20))
        assert set(run.spec.init_from["copied"]) >= set(run.learner.networks)  # every network fits another size
        run.close()
    with pytest.raises(ValueError, match="state_encoder"):
        FMASACConfig(state_encoder="graph")


def test_pool_others_by_brute_force():
    from swarmtrack.nn.sets import pool_others

    tokens = torch.relu(torch.randn(2, 4, 8, generator=torch.Generator().manual_seed(0)))  # [.., n=4, H]
    tokens[0, 1] = tokens[0, 3]  # a tie for the max: excluding either one leaves the other's value
    pooled = pool_others(tokens)
    for b in range(2):
        for i in range(4):
            rest = tokens[b, [j for j in range(4) if j != i]]
            torch.testing.assert_close(pooled[b, i], torch.cat([rest.mean(0), rest.amax(0)]))
    assert torch.equal(pool_others(tokens[:, :1]), torch.zeros(2, 1, 16))  # one UAV: nobody else


def set_critic_learner(algo: str, n: int = 3, m: int = 2, encoder: str = "sets"):
    from swarmtrack.algos import MADDPG, MASAC, MADDPGConfig, MASACConfig

    cls, cfg = {"masac": (MASAC, MASACConfig), "maddpg": (MADDPG, MADDPGConfig)}[algo]
    extra = {"critic_input": "state"} if algo == "maddpg" else {}  # MADDPG's critic on the state
    return cls(env_spec(make_config("3v3", n_uavs=n, n_targets=m)), cfg(state_encoder=encoder, hidden_dim=16, **extra),
               seed=0)


def masac_q(learner, x: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    onehot = torch.nn.functional.one_hot(actions, 5).float()
    return learner.critic.values(learner.critic.history(x), onehot)


def test_the_masac_set_critic_follows_a_permutation_of_uavs_and_the_flat_one_does_not():
    from helpers import random_batch

    perm = [2, 0, 1]
    for encoder, follows in (("sets", True), ("flat", False)):
        learner = set_critic_learner("masac", encoder=encoder)
        batch = random_batch(learner.spec, B=2)
        x, actions = learner.inputs(batch)[:, :-1], batch["actions"]
        q = masac_q(learner, x, actions)  # [B, T, n, A]
        moved = masac_q(learner, x[:, :, perm], actions[:, :, perm])
        assert torch.allclose(moved, q[:, :, perm], atol=1e-5) == follows


def test_the_masac_set_critic_is_centralised_and_reads_no_own_action():
    from helpers import random_batch

    learner = set_critic_learner("masac")
    batch = random_batch(learner.spec, B=2)
    x, actions = learner.inputs(batch)[:, :-1], batch["actions"]
    q = masac_q(learner, x, actions)
    changed = actions.clone()
    changed[:, :, 1] = (changed[:, :, 1] + 1) % 5
    q_changed = masac_q(learner, x, changed)
    torch.testing.assert_close(q_changed[:, :, 1], q[:, :, 1])  # UAV 1's own action is its output axis
    assert not torch.allclose(q_changed[:, :, 0], q[:, :, 0])  # UAV 0's critic sees UAV 1's action
    seen = x.clone()
    seen[:, 3:, 2] += 1.0  # UAV 2's observations from step 3 on
    q_seen = masac_q(learner, seen, actions)
    torch.testing.assert_close(q_seen[:, :3], q[:, :3])  # causal
    assert not torch.allclose(q_seen[:, 3:, 0], q[:, 3:, 0])  # and UAV 0's critic sees them


def test_the_maddpg_set_critic_follows_uavs_ignores_target_order_and_puts_own_actions_in_own_view():
    learner = set_critic_learner("maddpg", n=4, m=3)
    g = torch.Generator().manual_seed(1)
    state = random_state(4, 3, lead=(2, 5))
    stored = torch.nn.functional.one_hot(torch.randint(0, 5, (2, 5, 4), generator=g), 5).float()
    own = torch.nn.functional.one_hot(torch.randint(0, 5, (2, 5, 4), generator=g), 5).float()
    q = learner.critic(state, own, stored)  # [B, T, n]
    uavs, targets = [2, 0, 3, 1], [1, 2, 0]
    moved = learner.critic(permute_state(state, 4, 3, uavs, targets), own[:, :, uavs], stored[:, :, uavs])
    torch.testing.assert_close(moved, q[:, :, uavs])
    # critic i reads UAV i's action from `own` and the others' from `stored`
    own_changed = own.clone()
    own_changed[:, :, 1] = torch.roll(own_changed[:, :, 1], 1, dims=-1)
    q_own = learner.critic(state, own_changed, stored)
    assert not torch.allclose(q_own[:, :, 1], q[:, :, 1])
    torch.testing.assert_close(q_own[:, :, [0, 2, 3]], q[:, :, [0, 2, 3]])
    stored_changed = stored.clone()
    stored_changed[:, :, 1] = torch.roll(stored_changed[:, :, 1], 1, dims=-1)
    q_stored = learner.critic(state, own, stored_changed)
    torch.testing.assert_close(q_stored[:, :, 1], q[:, :, 1])
    assert not torch.allclose(q_stored[:, :, [0, 2, 3]], q[:, :, [0, 2, 3]])
    with pytest.raises(ValueError, match="own_actions and other_actions"):
        learner.critic.encode(state)


def test_the_maddpg_history_critic_reads_masacs_values_at_the_own_action_and_every_uavs_history():
    """critic_input=histories: Q_i(tau, a) is the per-action value of MASAC's set critic at UAV i's own
    action, with the others' actions from `others`; it follows a permutation of UAVs, reads every UAV's
    history causally, and learns with the whole learner."""
    from helpers import random_batch

    from swarmtrack.algos import MADDPG, MADDPGConfig

    learner = MADDPG(env_spec(make_config("3v3", n_uavs=3, n_targets=2)),
                     MADDPGConfig(critic_input="histories", hidden_dim=16), seed=0)
    batch = random_batch(learner.spec, B=2)
    x, actions = learner.inputs(batch)[:, :-1], batch["actions"]
    g = torch.Generator().manual_seed(2)
    own = torch.nn.functional.one_hot(torch.randint(0, 5, actions.shape, generator=g), 5).float()
    stored = torch.nn.functional.one_hot(actions, 5).float()
    q = learner.critic(x, own, stored)  # [B, T, n]
    per_action = learner.critic.per_action
    values = per_action.values(per_action.history(x), stored)  # [B, T, n, A]
    for i in range(3):
        at_own = values[:, :, i].gather(-1, own[:, :, i].argmax(-1, keepdim=True))[..., 0]
        torch.testing.assert_close(q[:, :, i], at_own)
    perm = [2, 0, 1]
    torch.testing.assert_close(learner.critic(x[:, :, perm], own[:, :, perm], stored[:, :, perm]), q[:, :, perm])
    stored_changed = stored.clone()
    stored_changed[:, :, 1] = torch.roll(stored_changed[:, :, 1], 1, dims=-1)
    q_stored = learner.critic(x, own, stored_changed)
    torch.testing.assert_close(q_stored[:, :, 1], q[:, :, 1])  # UAV 1's own action comes from `own`
    assert not torch.allclose(q_stored[:, :, 0], q[:, :, 0])
    seen = x.clone()
    seen[:, 3:, 2] += 1.0  # UAV 2's observations from step 3 on
    q_seen = learner.critic(seen, own, stored)
    torch.testing.assert_close(q_seen[:, :3], q[:, :3])
    assert not torch.allclose(q_seen[:, 3:, 0], q[:, 3:, 0])
    before = [p.detach().clone() for p in learner.critic.parameters()]
    stats = learner.update(random_batch(learner.spec, B=2))
    assert np.isfinite(stats["losses/critic"]) and np.isfinite(stats["losses/actor"])
    assert not all(torch.equal(a, b) for a, b in zip(before, learner.critic.parameters(), strict=True))
    with pytest.raises(ValueError, match="critic_input"):
        MADDPGConfig(critic_input="observations")
