"""One-core timing of a full FMASAC run at today's defaults, part by part.

    python scripts/run_timing.py                      # on a quiet machine; writes results/run_timing.json
    python scripts/run_timing.py --scenario 10v10     # writes results/run_timing_10v10.json
    python scripts/run_timing.py --scenario 10v10 --out before.json   # e.g. from a checkout of an older commit
    python scripts/run_timing.py --scenario 10v10 --set batch_size=10 --out b10.json   # settings as `train --set`

Times the run's own code (a rollout of 8 episodes, one update on a minibatch of 32 episodes, one
32-episode validation, one checkpoint) with one torch thread, after a warm-up, and multiplies each
by how often a full 1,005,600-step run calls it (`--set` settings included, e.g. the minibatch size and
updates per episode). It also splits one update into its phases (``update_parts_s``), and times the GRU
forward and backward over the update's sequences twice against once over twice as many (``gru_s``): the
two cost the same when arithmetic, not per-step overhead, sets the GRU's time, and then running two
networks' sequences as one batch would save nothing. Nothing else should run meanwhile.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STEPS = 1_005_600


def timed(call, repeats: int) -> float:
    start = time.perf_counter()
    for _ in range(repeats):
        call()
    return (time.perf_counter() - start) / repeats


def update_parts(learner, batch, repeats: int) -> dict[str, float]:
    """Seconds per call of each phase of one FMASAC update, in the order ``update`` runs them: the network
    inputs (featurisation), the TD(lambda) targets (target actor and critic over T+1 steps, no gradient),
    the critic's step and the actor's step (each a forward and a backward through an encoder and a GRU)."""
    x = learner.inputs(batch)
    G = learner.soft_targets(x, batch)
    q, w = learner.critic_step(x, batch, G)[3:]
    return {"inputs": timed(lambda: learner.inputs(batch), repeats),
            "targets": timed(lambda: learner.soft_targets(x, batch), repeats),
            "critic_step": timed(lambda: learner.critic_step(x, batch, G), repeats),
            "actor_step": timed(lambda: learner.actor_step(x, q, w), repeats)}


def gru_scaling(hidden: int, rows: int, steps: int, repeats: int) -> dict[str, float]:
    """Seconds of a GRU's forward and backward over `rows` sequences of `steps`, done twice, against once
    over 2 * rows sequences."""
    import torch

    gru = torch.nn.GRU(hidden, hidden)
    one, two = torch.randn(steps, rows, hidden), torch.randn(steps, 2 * rows, hidden)

    def twice() -> None:
        for _ in range(2):
            gru(one)[0].sum().backward()

    return {f"2 x {rows} sequences": timed(twice, repeats),
            f"1 x {2 * rows} sequences": timed(lambda: gru(two)[0].sum().backward(), repeats)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="3v3")
    parser.add_argument("--out", type=Path, help="where to write (default results/run_timing[_SCENARIO].json)")
    parser.add_argument("--set", nargs="*", metavar="KEY=VALUE", help="settings, as for `swarmtrack train --set`")
    args = parser.parse_args()
    import numpy as np
    import torch

    from swarmtrack.cli import parse_overrides
    from swarmtrack.env.config import ser_weight
    from swarmtrack.io import atomic_write_json, provenance
    from swarmtrack.train.loop import Run, RunSpec
    from swarmtrack.train.rollout import collect_episodes

    torch.set_num_threads(1)
    settings = parse_overrides(args.set)
    out = Path(tempfile.mkdtemp()) / "run"
    run = Run.create(out, RunSpec.from_settings("fmasac", args.scenario, 0, settings,
                                                 total_steps=1_005_000))
    tc, cfg = run.spec.train, run.spec.env_config

    def rollout() -> None:
        kappa = np.array([ser_weight(run.episodes + b, cfg) for b in range(tc.num_envs)])
        episodes, _ = collect_episodes(run.env, run.policy, kappa)
        run.buffer.add(episodes)
        run.episodes += tc.num_envs

    def update() -> None:
        run.learner.update(run.buffer.sample(tc.batch_size, run.rng, 0.5))

    timed(rollout, 2)  # warm-up: the first calls load the compiled kernels
    per = {"rollout": timed(rollout, 6)}
    run.env_steps = run.episodes * cfg.episode_limit
    timed(update, 3)
    per["update"] = timed(update, 30)
    parts_of_update = update_parts(run.learner, run.buffer.sample(tc.batch_size, run.rng, 0.5), 20)
    gru = gru_scaling(run.learner.cfg.hidden_dim, tc.batch_size * cfg.n_uavs, cfg.episode_limit + 1, 20)
    run.evaluate_and_log()
    per["validation"] = timed(run.evaluate_and_log, 3)
    per["checkpoint"] = timed(run.checkpoint, 2)
    run.close()
    shutil.rmtree(out.parent, ignore_errors=True)

    episodes = STEPS // cfg.episode_limit
    counts = {"rollout": episodes // tc.num_envs, "update": round((episodes - tc.batch_size) * tc.updates_per_episode),
              # updates start once a minibatch is in
              "validation": STEPS // tc.eval_interval + 1, "checkpoint": STEPS // tc.checkpoint_interval + 1}
    parts = {k: counts[k] * per[k] for k in per}
    total = sum(parts.values())
    result = {"scenario": args.scenario, "settings": settings, "per_call_s": per, "calls": counts,
              "parts_s": parts, "total_s": total, "total_min": total / 60, "update_parts_s": parts_of_update,
              "gru_s": gru,
              "provenance": provenance()}
    dest = args.out or ROOT / "results" / ("run_timing.json" if args.scenario == "3v3" else
                                           f"run_timing_{args.scenario}.json")
    atomic_write_json(dest, result)
    print(json.dumps({k: v for k, v in result.items() if k != "provenance"}, indent=1))
    print(f"wrote {dest}")


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "src"))
    main()
