"""Train BenchMARL's learners on swarmtrack: a task class, by the batched route or the PettingZoo route.

    pip install torch==2.13.0 -e ".[benchmarl]"
    python examples/benchmarl_task.py [--algo mappo|qmix|masac|...] [--route batched|pettingzoo]
                                      [--scenario 3v3] [--frames 1000000] [--seed 0] [--out DIR]
                                      [--credit team|individual] [--features raw|learner]
                                      [--resume]

``SwarmtrackTask`` is a BenchMARL ``TaskClass`` (BenchMARL 1.5; it holds TorchRL at 0.11). Its two
routes give the same environment:

- ``batched`` (default, fast): one ``swarmtrack.env.torchrl_env`` with ``batch_size=[num_envs]``. Episode
  e of entry b is a function of (seed, b, e) only, so the entries of a batch never share a target path.
- ``pettingzoo``: TorchRL's ``PettingZooWrapper`` over the PettingZoo env, which BenchMARL runs
  ``num_envs`` copies of in a ``SerialEnv``. BenchMARL hands every copy the same seed, so each would
  draw the same episodes; the task gives copy i its own seed, ``SeedSequence([seed, i])``, instead.

Either way the UAVs are one group, ``"agents"``, sharing one team reward (what the environment gives),
or, on the batched route with ``credit="individual"`` (``--credit individual``), each UAV its own share
of it, as swarmtrack's own learners train by default (docs/algorithms.md, "Credit"); the global state is under
``"state"`` for centralised critics and mixers. ``--features learner`` (batched route) hands BenchMARL's
networks, in place of the raw observation, what swarmtrack's learners read by default: every vector in
the UAV's body frame and its memory of each target (``swarmtrack.nn.features.Featuriser``, computed
from each UAV's own observations only, so acting stays decentralised). With it and ``--credit
individual``, the difference left between BenchMARL's learners and swarmtrack's is the learners and
their networks (an MLP here, a GRU and a set encoder there). The per-UAV infos (``tracked`` and the reward terms
tracking, collision and boundary) are in the task's ``info_spec``, so BenchMARL logs them with every
batch (``collection/agents/info/*``) beside its return.

After training, ``held_out`` scores the trained policy (its most likely action) on swarmtrack's
held-out episodes, with the same metrics as ``swarmtrack evaluate``: the numbers can be put beside
swarmtrack's learners and reference policies (scripts/benchmarl_compare.py does that). BenchMARL's own
evaluation during training builds its env with the training seed, so its episodes are drawn from the
training stream; only ``held_out``'s come from the evaluation seed domain, which training never uses.
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path
from typing import Any

import numpy as np
import torch
from benchmarl.algorithms import IppoConfig, IqlConfig, MaddpgConfig, MappoConfig, MasacConfig, QmixConfig, VdnConfig
from benchmarl.environments.common import Task, TaskClass
from benchmarl.experiment import Experiment, ExperimentConfig
from benchmarl.models.mlp import MlpConfig
from tensordict import TensorDict
from torchrl.data import Composite
from torchrl.envs import EnvBase
from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.envs.utils import ExplorationType, set_exploration_type

from swarmtrack.env import make_config
from swarmtrack.env.observations import ObsLayout
from swarmtrack.env.pettingzoo_env import TrackingParallelEnv
from swarmtrack.env.torchrl_env import CREDITS, torchrl_env
from swarmtrack.eval.evaluate import run_episodes
from swarmtrack.nn.features import Featuriser

ALGORITHMS = {"mappo": MappoConfig, "ippo": IppoConfig, "qmix": QmixConfig, "vdn": VdnConfig, "iql": IqlConfig,
              "masac": MasacConfig, "maddpg": MaddpgConfig}
GROUP = "agents"
FEATURES = ("raw", "learner")


def learner_features(cfg) -> Featuriser:
    """What swarmtrack's learners read by default: the body frame and the target memory."""
    return Featuriser("body", ObsLayout.of(cfg), memory=True, env=cfg)


def featuriser_for(features: str, cfg) -> Featuriser | None:
    """The featuriser of a ``features`` setting: none for the raw observation."""
    if features not in FEATURES:
        raise ValueError(f"features must be {' or '.join(map(repr, FEATURES))}, got {features!r}")
    return learner_features(cfg) if features == "learner" else None


def _only(spec: Composite, keep: str) -> Composite:
    """The group's entry ``keep`` of an unbatched spec, without the other group keys and the state."""
    spec = spec.clone()
    for key in list(spec[GROUP].keys()):
        if key != keep:
            del spec[GROUP, key]
    for key in list(spec.keys()):
        if key != GROUP:
            del spec[key]
    return spec


class SwarmtrackTask(TaskClass):
    """config: ``scenario`` (a preset), ``route`` (``batched`` or ``pettingzoo``), ``credit`` (``team`` or,
    batched only, ``individual``), ``features`` (``raw`` or, batched only, ``learner``) and ``overrides``
    (env parameters, as for ``swarmtrack.env.make_config``)."""

    def env_config(self):
        return make_config(self.config.get("scenario", "3v3"), **self.config.get("overrides", {}))

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device) -> Any:
        cfg, route, seed = self.env_config(), self.config.get("route", "batched"), seed or 0
        credit, features = self.config.get("credit", "team"), self.config.get("features", "raw")
        featuriser = featuriser_for(features, cfg)
        if route == "batched":
            return lambda: torchrl_env(cfg, num_envs=num_envs, seed=seed, credit=credit, featuriser=featuriser)
        if route != "pettingzoo":
            raise ValueError(f"route must be 'batched' or 'pettingzoo', got {route!r}")
        if credit != "team" or features != "raw":
            raise ValueError("the PettingZoo route gives the team reward and the raw observation only; use route "
                             f"'batched' for credit {credit!r} and features {features!r}")
        copies = itertools.count()  # BenchMARL calls the function once per SerialEnv copy

        def make() -> EnvBase:
            own_seed = int(np.random.SeedSequence([seed, next(copies)]).generate_state(1)[0] % 2**31)
            env = TrackingParallelEnv(cfg)
            return PettingZooWrapper(env, return_state=True, group_map={GROUP: env.possible_agents},
                                     categorical_actions=True, seed=own_seed, device=device)

        return make

    def supports_continuous_actions(self) -> bool:
        return False

    def supports_discrete_actions(self) -> bool:
        return True

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return self.env_config().episode_limit

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return {GROUP: [f"uav_{i}" for i in range(self.env_config().n_uavs)]}

    def observation_spec(self, env: EnvBase) -> Composite:
        return _only(env.full_observation_spec_unbatched, "observation")

    def info_spec(self, env: EnvBase) -> Composite:
        return _only(env.full_observation_spec_unbatched, "info")

    def state_spec(self, env: EnvBase) -> Composite:
        return Composite({"state": env.full_observation_spec_unbatched["state"].clone()})

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env: EnvBase) -> None:
        return None

    @staticmethod
    def env_name() -> str:
        return "swarmtrack"


class Swarmtrack(Task):
    """The task enum BenchMARL expects; build it with ``Swarmtrack.TRACKING.get_task(config={...})``."""

    TRACKING = None

    @staticmethod
    def associated_class():
        return SwarmtrackTask


class HeldOutPolicy:
    """A BenchMARL policy behind swarmtrack's ``Policy`` interface (``act(obs) -> actions``), reading the
    observation through ``featuriser`` if it was trained on one."""

    privileged = False

    def __init__(self, policy, name: str, featuriser: Featuriser | None = None):
        self.policy, self.name, self.featuriser, self.state = policy, name, featuriser, None

    def reset(self, num_envs: int) -> None:
        # the MLP keeps no state between steps; the featuriser's memory starts each episode afresh
        self.state = None if self.featuriser is None else self.featuriser.initial_state(num_envs)

    def act(self, obs: np.ndarray, world: dict[str, Any] | None = None) -> np.ndarray:
        x = torch.from_numpy(obs)
        if self.featuriser is not None:
            x, self.state = self.featuriser.step(x, self.state)
        td = TensorDict({GROUP: TensorDict({"observation": x}, batch_size=obs.shape[:2])}, batch_size=obs.shape[:1])
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            return self.policy(td)[GROUP, "action"].numpy()


def held_out(experiment: Experiment, scenario: str, episodes: int = 100, features: str = "raw",
             **overrides: Any) -> dict[str, float]:
    """The trained policy's metrics on swarmtrack's held-out episodes (the evaluation seed domain)."""
    cfg = make_config(scenario, **overrides)
    m = run_episodes(HeldOutPolicy(experiment.policy, "benchmarl", featuriser_for(features, cfg)), cfg, episodes)
    return {"success_rate": float(m.success_rate), "tracked_targets": float(m.tracked_targets.mean()),
            "mean_return": float(m.returns.mean())}


def latest_checkpoint(out: Path) -> Path | None:
    """The newest BenchMARL checkpoint under ``out`` that loads, if any (BenchMARL writes them in place, so a
    run killed while writing one leaves it cut short; the one before it is then the newest)."""
    for path in sorted(out.glob("*/checkpoints/checkpoint_*.pt"), key=lambda p: -int(p.stem.rsplit("_", 1)[1])):
        try:
            torch.load(path, map_location="cpu", weights_only=False)
        except (RuntimeError, EOFError, OSError) as e:
            print(f"skipping {path}: it does not load ({e})")
            continue
        return path
    return None


def experiment_for(algo: str, task: TaskClass, frames: int, seed: int, out: Path,
                   frames_per_batch: int | None = None, train_iters: int | None = None,
                   restore: Path | None = None) -> Experiment:
    """BenchMARL's own defaults for ``algo`` and the experiment, with the budget, CPU devices, CSV logs
    and no rendering; evaluation (BenchMARL's own, on its env) every fifth of the budget, and a checkpoint
    every tenth (the two newest kept), so that ``restore`` can continue a run that was stopped.
    ``frames_per_batch`` and ``train_iters`` (minibatch passes on-policy, optimiser steps off-policy)
    replace BenchMARL's 6,000 frames and 45 or 1,000 iterations per batch, for a quick try."""
    config = ExperimentConfig.get_from_yaml()
    config.max_n_frames = frames
    if frames_per_batch is not None:
        config.on_policy_collected_frames_per_batch = config.off_policy_collected_frames_per_batch = frames_per_batch
        config.on_policy_minibatch_size = min(config.on_policy_minibatch_size, frames_per_batch)
    if train_iters is not None:
        config.on_policy_n_minibatch_iters = config.off_policy_n_optimizer_steps = train_iters
    config.sampling_device = config.train_device = config.buffer_device = "cpu"
    config.loggers = ["csv"]
    config.render = False
    batch = config.collected_frames_per_batch(ALGORITHMS[algo].on_policy())
    config.evaluation_interval = max(1, frames // 5 // batch) * batch  # BenchMARL wants a multiple of a batch
    config.evaluation_episodes = 4
    config.checkpoint_interval = max(1, frames // 10 // batch) * batch
    config.keep_checkpoints_num = 2
    config.checkpoint_at_end = True
    config.restore_file = None if restore is None else str(restore)
    config.save_folder = str(out)
    out.mkdir(parents=True, exist_ok=True)
    return Experiment(task=task, algorithm_config=ALGORITHMS[algo].get_from_yaml(),
                      model_config=MlpConfig.get_from_yaml(), critic_model_config=MlpConfig.get_from_yaml(),
                      seed=seed, config=config)


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", default="mappo", choices=sorted(ALGORITHMS))
    parser.add_argument("--route", default="batched", choices=["batched", "pettingzoo"])
    parser.add_argument("--scenario", default="3v3")
    parser.add_argument("--credit", default="team", choices=CREDITS,
                        help="each UAV trained on the team reward, or on its own share (batched route)")
    parser.add_argument("--features", default="raw", choices=FEATURES,
                        help="the raw observation, or swarmtrack's body frame and target memory (batched route)")
    parser.add_argument("--frames", type=int, default=1_000_000, help="environment steps (BenchMARL's frames)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episode-limit", type=int, default=None, help="shorter episodes, for a quick try")
    parser.add_argument("--eval-episodes", type=int, default=100)
    parser.add_argument("--frames-per-batch", type=int, default=None, help="default: BenchMARL's (6,000)")
    parser.add_argument("--train-iters", type=int, default=None, help="default: BenchMARL's (45 or 1,000)")
    parser.add_argument("--out", type=Path, default=Path("runs/benchmarl"))
    parser.add_argument("--resume", action="store_true",
                        help="continue from the newest checkpoint under --out, if there is one")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    overrides = {} if args.episode_limit is None else {"episode_limit": args.episode_limit}
    task = Swarmtrack.TRACKING.get_task(config={"scenario": args.scenario, "route": args.route,
                                                "credit": args.credit, "features": args.features,
                                                "overrides": overrides})
    restore = latest_checkpoint(args.out) if args.resume else None
    experiment = experiment_for(args.algo, task, args.frames, args.seed, args.out, args.frames_per_batch,
                                args.train_iters, restore)
    # the learners, optimisers, buffers and frame count continue; the environments start new episodes
    resumed = {"resumed_at_frames": experiment.total_frames, "train_s_before": experiment.total_time}
    if restore is not None:
        print(f"resuming from {restore} at {experiment.total_frames:,} frames")
    experiment.run()
    result = held_out(experiment, args.scenario, args.eval_episodes, args.features, **overrides)
    result.update(frames=experiment.total_frames, **resumed)
    print(f"BenchMARL {args.algo} ({args.route}) after {experiment.total_frames:,} frames on {args.scenario}: "
          f"held-out success {result['success_rate']:.3f}, targets {result['tracked_targets']:.2f}, "
          f"return {result['mean_return']:.1f}")
    return result


if __name__ == "__main__":
    main()
