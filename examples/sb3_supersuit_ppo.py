"""Parameter-shared PPO from Stable-Baselines3 on swarmtrack, through SuperSuit.

    pip install torch==2.13.0 -e ".[integrations]"
    python examples/sb3_supersuit_ppo.py [--scenario 3v3] [--workers 4] [--steps 200000]

SuperSuit turns the PettingZoo env into a vector env with one entry per UAV, so one SB3 policy acts
for every UAV (parameter sharing), and concatenates ``--workers`` copies of it.

Seeding: ``PPO(..., seed=s)`` fails on SuperSuit's vector env (it has no ``seed`` method). Seed the
libraries with SB3's ``set_random_seed(s)`` and the workers with one seeded reset of the concatenated
env, which gives worker i the seed s + i: every worker then draws its own episodes, the same ones
on every run, and each later reset continues its own sequence. (Left unseeded, each worker seeds
itself from the operating system, as Gymnasium envs do, and no two runs see the same episodes.)
"""

from __future__ import annotations

import argparse

import numpy as np
import supersuit as ss
from stable_baselines3 import PPO
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.utils import set_random_seed

from swarmtrack.env import parallel_env


def make_vec_env(scenario: str, workers: int, seed: int, **overrides):
    """UAV-level SB3 vector env: workers x n_uavs entries, worker i seeded with seed + i."""
    env = parallel_env(scenario, **overrides)
    venv = ss.pettingzoo_env_to_vec_env_v1(env)
    venv = ss.concat_vec_envs_v1(venv, workers, num_cpus=0, base_class="stable_baselines3")
    venv.venv.reset(seed=seed)  # the concatenated env under SB3's wrapper: worker i gets seed + i
    return venv


def evaluate(model: PPO, scenario: str, episodes: int, seed: int, **overrides) -> dict[str, float]:
    """Team return and the fraction of UAV-steps tracking, with the shared policy's most likely action."""
    env = parallel_env(scenario, **overrides)
    returns, tracking = [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        total, steps = 0.0, []
        while env.agents:
            names = list(obs)
            actions, _ = model.predict(np.stack([obs[a] for a in names]), deterministic=True)
            obs, rewards, _, _, infos = env.step(dict(zip(names, actions.tolist(), strict=True)))
            total += rewards[names[0]]  # the team reward, the same for every UAV
            steps.append(np.mean([infos[a]["tracked"] for a in names]))
        returns.append(total)
        tracking.append(np.mean(steps))
    return {"episode_return": float(np.mean(returns)), "tracking_fraction": float(np.mean(tracking))}


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="3v3")
    parser.add_argument("--workers", type=int, default=4)
    parser.add_argument("--steps", type=int, default=200_000, help="UAV-steps of training")
    parser.add_argument("--episode-limit", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-episodes", type=int, default=10)
    args = parser.parse_args(argv)

    set_random_seed(args.seed)  # python, numpy and torch
    venv = make_vec_env(args.scenario, args.workers, args.seed, episode_limit=args.episode_limit)
    model = PPO("MlpPolicy", venv, n_steps=args.episode_limit, batch_size=args.episode_limit, verbose=0)
    # SB3's own quiet logger still makes an empty tempdir/SB3-<time> folder on every run; this one writes nothing
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.learn(total_timesteps=args.steps)
    venv.close()
    # held-out episodes: seeds far from the training workers'
    result = evaluate(model, args.scenario, args.eval_episodes, seed=10_000 + args.seed,
                      episode_limit=args.episode_limit)
    print(f"PPO (shared) after {args.steps:,} UAV-steps on {args.scenario}: team return "
          f"{result['episode_return']:.1f}, UAV-steps tracking {result['tracking_fraction']:.3f}")
    return result


if __name__ == "__main__":
    main()
