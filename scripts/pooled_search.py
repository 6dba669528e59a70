"""How much the pooled planner's success depends on how it searches and assigns.

The ``pooled`` reference (src/swarmtrack/policies/pooled.py) never puts two UAVs on one target. Its success
on 5v5 and 10v10 is the best measured here for a swarm that does not share targets, so this script checks
that the number is not an artefact of its settings: each variant changes one thing, on 100 episodes of
evaluation seed 999 (not the tables' 12345, so that nothing is chosen on the held-out episodes).

    python scripts/pooled_search.py     # writes results/pooled_search.md
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SEED = 999
EPISODES = 100


def variants(cfg):
    """(label, policy) for each variant of the pooled planner, the shipped settings first."""
    from swarmtrack.policies import pooled
    from swarmtrack.policies.tracker import best_search_bearing

    class Unsplit(pooled.PooledPolicy):  # every searcher weighs every hypothetical target left
        def _search(self, xy, searching):
            p = self.paths[min(self.t, self.cfg.episode_limit)]
            dx, dy = p[:, 0] - xy[..., 0, None], p[:, 1] - xy[..., 1, None]
            d2 = dx * dx + dy * dy
            self.alive &= ~(d2 <= self.cfg.obs_range**2).any(1)
            mine = np.broadcast_to(self.alive[:, None, :], d2.shape)
            weight = np.where(mine, np.exp(-np.sqrt(d2) / self.search_scale), 0.0)
            return best_search_bearing(dx, dy, weight), mine.any(-1)

    class Resolved(pooled.PooledPolicy):  # the whole assignment solved afresh every step
        def _assign(self, tau, known):
            self.assigned[:] = -1
            super()._assign(tau, known)

    yield "shipped: weight falls off over 400 m, give up after 20 unseen steps, 512 particles", \
        pooled.PooledPolicy(cfg)
    for scale in (200.0, 800.0, 1600.0):
        yield f"weight falls off over {scale:,.0f} m", pooled.PooledPolicy(cfg, search_scale=scale)
    for steps in (10, 40):
        yield f"give up after {steps} unseen steps", pooled.PooledPolicy(cfg, give_up_steps=steps)
    yield "2,048 particles", pooled.PooledPolicy(cfg, particles=2048)
    yield "search not split: every searcher weighs every particle", Unsplit(cfg)
    yield "assignment solved afresh every step", Resolved(cfg)
    yield "with sharing (pooled-share)", pooled.PooledPolicy(cfg, share=True)


def main() -> int:
    import torch

    from swarmtrack.env import make_config
    from swarmtrack.eval import run_episodes
    from swarmtrack.io import atomic_write_bytes, provenance

    torch.set_num_threads(1)
    prov = provenance()
    rows: dict[str, dict[str, tuple[float, float, float]]] = {}
    for size in ("5v5", "10v10"):
        cfg = make_config(size)
        for label, policy in variants(cfg):
            m = run_episodes(policy, cfg, episodes=EPISODES, seed=SEED)
            rows.setdefault(label, {})[size] = (m.success_rate, float(m.tracked_targets.mean()),
                                                float(m.returns.mean()))
            print(f"{size} {label}: success {m.success_rate:.3f}", flush=True)
    lines = ["# The pooled planner's settings", "",
             f"Made by `python scripts/pooled_search.py` at commit {prov['commit']} on {prov['machine']['cpu']}. "
             f"{EPISODES} episodes of evaluation seed {SEED} per cell (not the tables' held-out 12345); each row "
             "changes one thing from the first. Success, distinct targets tracked, return under the standard reward.",
             "", "| variant | 5v5 success | targets | return | 10v10 success | targets | return |",
             "|---|---|---|---|---|---|---|"]
    for label, cells in rows.items():
        lines.append(f"| {label} | " + " | ".join(f"{s:.3f} | {t:.2f} | {r:.0f}" for s, t, r in cells.values()) + " |")
    atomic_write_bytes(ROOT / "results" / "pooled_search.md", ("\n".join(lines) + "\n").encode())
    print("wrote results/pooled_search.md")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "src"))
    sys.exit(main())
