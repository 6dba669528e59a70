"""Collect swarmtrack episodes with TorchRL: a Collector over the batched env, one shared policy.

    pip install torch==2.13.0 -e ".[integrations]"
    python examples/torchrl_collector.py [--scenario 3v3] [--num-envs 64] [--batches 4]

The env (``swarmtrack.env.torchrl_env``) has ``batch_size=[num_envs]``: every batch the collector
returns is ``[num_envs, episode_limit]`` whole episodes of the UAV group ``"agents"``. The policy here is
an untrained MLP shared by every UAV (TorchRL's ``MultiAgentMLP``), sampling its action from a
categorical over the heading-rate choices; put your loss and optimiser where the comment says.
"""

from __future__ import annotations

import argparse
from inspect import signature

import torch
from tensordict.nn import TensorDictModule
from torch.distributions import Categorical
from torchrl.collectors import Collector
from torchrl.modules import MultiAgentMLP, ProbabilisticActor

from swarmtrack.env.torchrl_env import torchrl_env


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="3v3")
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--batches", type=int, default=4)
    parser.add_argument("--episode-limit", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    torch.manual_seed(args.seed)

    env = torchrl_env(args.scenario, num_envs=args.num_envs, episode_limit=args.episode_limit)
    env.set_seed(args.seed)
    n, obs_dim = env.n_agents, env.observation_spec["agents", "observation"].shape[-1]
    logits = TensorDictModule(
        MultiAgentMLP(obs_dim, env.config.n_actions, n_agents=n, centralized=False, share_params=True,
                      depth=2, num_cells=64),
        in_keys=[("agents", "observation")], out_keys=[("agents", "logits")])
    policy = ProbabilisticActor(logits, in_keys={"logits": ("agents", "logits")}, out_keys=[("agents", "action")],
                                distribution_class=Categorical, return_log_prob=True,
                                log_prob_key=("agents", "log_prob"))

    frames = args.num_envs * args.episode_limit  # one batch = one episode of every env
    # torchrl 0.15 warns unless told whether to add recurrent-policy transforms (this MLP needs none);
    # 0.11, which BenchMARL 1.5 holds to, has no such option
    quiet = {"auto_register_policy_transforms": False} if "auto_register_policy_transforms" in signature(
        Collector.__init__).parameters else {}
    collector = Collector(env, policy, frames_per_batch=frames, total_frames=frames * args.batches, **quiet)
    summary = {}
    for k, batch in enumerate(collector):  # batch: [num_envs, episode_limit]
        # ... your loss on `batch` and optimiser step go here ...
        reward = batch["next", "agents", "reward"][..., 0, 0].sum(-1).mean().item()  # team return per episode
        tracking = batch["next", "agents", "info", "tracked"].float().mean().item()
        summary = {"episode_return": reward, "tracking_fraction": tracking}
        print(f"batch {k}: {tuple(batch.batch_size)} steps, team return {reward:.1f}, UAV-steps tracking "
              f"{tracking:.3f}")
    collector.shutdown()
    return summary


if __name__ == "__main__":
    main()
