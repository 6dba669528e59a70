"""How far an FMASAC actor is from the policy its own critic implies, on episodes from its replay buffer.

The factored soft policy improvement step (eq. 25) moves pi_i towards softmax(w_i Q_i / alpha). This
prints, over a sample of stored episodes: the spread w_i (max_a Q_i - min_a Q_i) against alpha, the
entropy of pi_i and of that target policy, KL(pi_i || target) and how often their best actions agree.
Usage: python scripts/actor_gap.py RUN_DIR [EPISODES]
"""

from __future__ import annotations

import sys

import numpy as np
import torch
from torch.nn import functional as F

from swarmtrack.train import Run, RunSpec
from swarmtrack.train.checkpoint import latest_checkpoint


def main() -> None:
    run = Run(sys.argv[1], RunSpec.load(sys.argv[1]))  # read-only: no logger, nothing written
    run.load(latest_checkpoint(sys.argv[1]))  # networks, temperature and replay buffer
    episodes = int(sys.argv[2]) if len(sys.argv) > 2 else 64
    learner = run.learner
    batch = run.buffer.sample(episodes, np.random.default_rng(0))
    T = batch["actions"].shape[1]
    with torch.no_grad():
        x = learner.inputs(batch)
        q, _ = learner.critic(x[:, :T])  # [B, T, n, A]
        w, _ = learner.mixer.weights(batch["state"][:, :T])
        logits, _ = learner.actor(x[:, :T])
        log_pi = F.log_softmax(logits, -1)
        target_logits = w.unsqueeze(-1) * q / learner.alpha
        log_target = F.log_softmax(target_logits, -1)
        kl = (log_pi.exp() * (log_pi - log_target)).sum(-1)
        spread = (w.unsqueeze(-1) * q).amax(-1) - (w.unsqueeze(-1) * q).amin(-1)
        agree = (logits.argmax(-1) == target_logits.argmax(-1)).float()
        entropy = -(log_pi.exp() * log_pi).sum(-1)
        target_entropy = -(log_target.exp() * log_target).sum(-1)
    print(f"{sys.argv[1]} at {run.env_steps} steps ({learner.updates} updates), {episodes} stored episodes:")
    print(f"  alpha {learner.alpha:.3f}; w_i (max Q_i - min Q_i): mean {float(spread.mean()):.3f}")
    print(f"  entropy of pi_i {float(entropy.mean()):.3f}, of softmax(w_i Q_i / alpha) "
          f"{float(target_entropy.mean()):.3f} (max log N_a = {np.log(learner.spec.n_actions):.3f})")
    print(f"  KL(pi_i || softmax(w_i Q_i / alpha)) {float(kl.mean()):.3f} nats; best actions agree "
          f"{float(agree.mean()):.1%} (chance {1 / learner.spec.n_actions:.0%})")


if __name__ == "__main__":
    main()
