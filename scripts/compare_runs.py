"""Two or more runs side by side at the evaluation points they share (validation episodes, greedy).

Usage: python scripts/compare_runs.py OUT.md RUN_DIR RUN_DIR [...]
Writes OUT.md: for each shared env_steps, every run's success rate, return and UAV-target distance,
with each run's updates per episode (from its config.yaml) and gradient steps made so far.
"""

from __future__ import annotations

import sys
from pathlib import Path

from swarmtrack.eval.figures import read_metrics
from swarmtrack.io import atomic_write_bytes, provenance
from swarmtrack.train import RunSpec


def main() -> None:
    out, dirs = Path(sys.argv[1]), [Path(d) for d in sys.argv[2:]]
    specs = [RunSpec.load(d) for d in dirs]
    metrics = [read_metrics(d) for d in dirs]
    shared = sorted(set.intersection(*(set(m["env_steps"].astype(int)) for m in metrics)))
    head = "| env steps | " + " | ".join(
        f"{d.name} (updates/episode {s.train.updates_per_episode:g}): success, return, distance, updates"
        for d, s in zip(dirs, specs, strict=True)) + " |"
    lines = [f"# {' vs '.join(d.name for d in dirs)}", "",
             f"Made by `python scripts/compare_runs.py` at commit {provenance()['commit']}; 32 validation episodes "
             "per point (seed 54321), greedy.", "", head, "|" + "---|" * (len(dirs) + 1)]
    for step in shared:
        cells = []
        for s, m in zip(specs, metrics, strict=True):
            i = list(m["env_steps"].astype(int)).index(step)
            episodes = int(m["episodes"][i])
            updates = int(s.train.updates_per_episode * max(episodes - s.train.batch_size, 0))
            cells.append(f"{m['success_rate'][i]:.3f}, {m['mean_return'][i]:.1f}, "
                         f"{m['mean_uav_target_distance'][i]:.0f} m, ~{updates}")
        lines.append(f"| {step:,} | " + " | ".join(cells) + " |")
    atomic_write_bytes(out, ("\n".join(lines) + "\n").encode())
    print("\n".join(lines))


if __name__ == "__main__":
    main()
