"""PPO from RLlib with one policy shared by every UAV, through RLlib's PettingZoo wrapper.

    pip install torch==2.13.0 "ray[rllib]==2.61.0" -e .      # about 2 GB; not in the test extras
    PYTHONHASHSEED=0 python examples/rllib_ppo.py [--scenario 3v3] [--iterations 20] [--seed 0]

RLlib's ``ParallelPettingZooEnv`` turns the PettingZoo env into a ``MultiAgentEnv``; every UAV maps to
the one module ``"shared"`` (parameter sharing), and the team reward is each UAV's reward. Seeding:
``config.debugging(seed=s)`` seeds the torch modules and gives each env runner's env its own seed
from s. Within one Python process that makes a run repeat exactly; across processes RLlib's results
also depend on Python's string hashing (measured here: the same seed gave three different returns in
three processes, and the same return twice with ``PYTHONHASHSEED=0``), so fix ``PYTHONHASHSEED`` too.
``render()`` works (RLlib calls ``render(mode)``).

After training, ``held_out`` scores the shared module's most likely action on swarmtrack's held-out
episodes, with the metrics of ``swarmtrack evaluate``.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
import ray
import torch
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.columns import Columns
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
from ray.tune.registry import register_env

from swarmtrack.env import make_config, parallel_env
from swarmtrack.eval.evaluate import run_episodes

ENV_NAME = "swarmtrack"


def make_env(env_config: dict[str, Any]) -> ParallelPettingZooEnv:
    """The RLlib env: ``env_config`` holds ``scenario`` and any environment parameters."""
    settings = dict(env_config)
    return ParallelPettingZooEnv(parallel_env(settings.pop("scenario", "3v3"), **settings))


def ppo_config(scenario: str, seed: int, episode_limit: int | None = None) -> PPOConfig:
    env_config = {"scenario": scenario, **({} if episode_limit is None else {"episode_limit": episode_limit})}
    register_env(ENV_NAME, make_env)
    return (PPOConfig()
            .environment(ENV_NAME, env_config=env_config)
            .framework("torch")
            .env_runners(num_env_runners=0, rollout_fragment_length="auto")  # sample in this process
            .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, *args, **kwargs: "shared")
            .debugging(seed=seed))


class SharedModulePolicy:
    """The trained shared module behind swarmtrack's ``Policy`` interface (``act(obs) -> actions``)."""

    privileged = False

    def __init__(self, module, name: str = "rllib-ppo"):
        self.module, self.name = module, name

    def reset(self, num_envs: int) -> None:
        pass  # the default PPO module is an MLP, with no state between steps

    def act(self, obs: np.ndarray, world: dict[str, Any] | None = None) -> np.ndarray:
        B, n = obs.shape[:2]
        with torch.no_grad():
            out = self.module.forward_inference({Columns.OBS: torch.from_numpy(obs.reshape(B * n, -1))})
        return out[Columns.ACTION_DIST_INPUTS].argmax(-1).reshape(B, n).numpy()


def held_out(algo, scenario: str, episodes: int = 100, **overrides: Any) -> dict[str, float]:
    m = run_episodes(SharedModulePolicy(algo.get_module("shared")), make_config(scenario, **overrides), episodes)
    return {"success_rate": float(m.success_rate), "tracked_targets": float(m.tracked_targets.mean()),
            "mean_return": float(m.returns.mean())}


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="3v3")
    parser.add_argument("--iterations", type=int, default=20, help="RLlib training iterations (4,000 steps each)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episode-limit", type=int, default=None, help="shorter episodes, for a quick try")
    parser.add_argument("--batch", type=int, default=None, help="env steps per iteration (default RLlib's 4,000)")
    parser.add_argument("--eval-episodes", type=int, default=100)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    ray.init(num_cpus=1, include_dashboard=False, ignore_reinit_error=True, log_to_driver=False)
    config = ppo_config(args.scenario, args.seed, args.episode_limit)
    if args.batch is not None:
        config = config.training(train_batch_size_per_learner=args.batch, minibatch_size=min(128, args.batch))
    algo = config.build_algo()
    for k in range(args.iterations):
        result = algo.train()
        ret = result["env_runners"].get("episode_return_mean", float("nan"))
        print(f"iteration {k}: {result['num_env_steps_sampled_lifetime']:,} env steps, team return {ret:.1f}")
    overrides = {} if args.episode_limit is None else {"episode_limit": args.episode_limit}
    summary = held_out(algo, args.scenario, args.eval_episodes, **overrides)
    print(f"RLlib PPO (shared) after {args.iterations} iterations on {args.scenario}: held-out success "
          f"{summary['success_rate']:.3f}, targets {summary['tracked_targets']:.2f}, return "
          f"{summary['mean_return']:.1f}")
    algo.stop()
    ray.shutdown()
    return summary


if __name__ == "__main__":
    main()
