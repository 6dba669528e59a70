"""Where learned policies lose against the tracker: finding targets, holding them, or sharing them.

    python scripts/tracking_behaviour.py train     # the ladder's 1v1 runs (resumable, niced)
    python scripts/tracking_behaviour.py table     # results/tracking_behaviour.md
    python scripts/tracking_behaviour.py sizes     # results/tracking_behaviour_sizes.md (5v5 and 10v10)

Every number comes from the same held-out episodes (evaluation seed 12345, 100 episodes) as the
learning ablation, with learned policies acting on their most likely action. Per UAV-step, "tracking"
means some target within the 200 m sensing range and "near a teammate" another UAV within the 400 m
safe distance. The 3v3 rows read the final checkpoints of the learning ablation's runs
(``scripts/learning_ablation.py``), the 1v1 rows those of this script's ladder runs. Nothing is typed
by hand. ``sizes`` does the same on 5v5 and 10v10 for the policies of ``scripts/transfer.py sizes``
(the 3v3 policy zero-shot, fine-tuned and size-specific runs, each at its latest checkpoint), all on the
standard preset, whatever environment settings a run trained with.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
import learning_ablation as ablation  # noqa: E402  (the 3v3 run folders and their settings)

LADDER = ROOT.parent / "runs" / "ladder"
ONE_V_ONE = {"n_uavs": 1, "n_targets": 1}  # the 3v3 map and spawn square, one UAV and one target
LADDER_RUNS = {"mappo_1v1": ("mappo", 500_000, ablation.MAPPO_BODY64),
               "fmasac_1v1": ("fmasac", 500_000, ablation.RELABEL)}
REFERENCES = ("random", "greedy", "tracker", "oracle")
ABLATION_ROWS = ("+ SER relabelled, 1M steps", "+ SER relabelled, target memory", "+ individual credit",
                 "mappo + body, 64 episodes/rollout", "mappo + body, 64/rollout, target memory",
                 "mappo + body, 64/rollout, individual credit")


def behaviour(metrics, cfg) -> dict[str, float]:
    """Finding, holding and sharing statistics of a batch of held-out episodes."""
    tracking = metrics.nearest_target_distance <= cfg.obs_range  # [T, B, n]
    near = metrics.nearest_uav_distance <= cfg.safe_distance
    steps = tracking.sum(0)  # [B, n]
    sighted = tracking.any(0)
    first = np.where(sighted, tracking.argmax(0), cfg.episode_limit)
    lost = tracking[:-1] & ~tracking[1:]  # tracking at t, not at t + 1
    alone, crowded = tracking[:-1] & ~near[:-1], tracking[:-1] & near[:-1]
    held = steps[sighted] / (cfg.episode_limit - first[sighted])
    return {"success": metrics.success_rate, "targets": float(metrics.tracked_targets.mean()),
            "return": float(metrics.returns.mean()), "first_30": float(np.mean(first < 30)),
            "held": float(held.mean()) if held.size else float("nan"),
            "lose_alone": float(lost[alone].mean()) if alone.any() else float("nan"),
            "lose_near": float(lost[crowded].mean()) if crowded.any() else float("nan"),
            "near_share": float(near[tracking].mean()) if tracking.any() and cfg.n_uavs > 1 else float("nan")}


def measure(policy, cfg) -> dict[str, float]:
    from swarmtrack.eval import EVAL_SEED, run_episodes

    return behaviour(run_episodes(policy, cfg, episodes=100, seed=EVAL_SEED), cfg)


def final_checkpoints(folders: list[Path], steps: int) -> list[tuple[Path, Path]]:
    found = [(f, ablation.checkpoint_at(f, steps)) for f in folders if (f / "config.yaml").exists()]
    return [(f, c) for f, c in found if c is not None]


def learned_row(label: str, runs: list[tuple[Path, Path]], cfg=None) -> tuple[str, str, dict[str, float]] | None:
    """Mean over seeds of each statistic, for the runs' final checkpoints, on their own environment (or
    on ``cfg``)."""
    from swarmtrack.train import RunSpec, load_trained_policy

    stats = []
    for folder, ckpt in runs:
        spec, policy = load_trained_policy(folder, deterministic=True, checkpoint=ckpt, env=cfg)
        stats.append(measure(policy, cfg or spec.env_config))
    if not stats:
        return None
    seeds = " ".join(str(RunSpec.load(f).seed) for f, _ in runs)
    return label, seeds, {k: float(np.mean([s[k] for s in stats])) for k in stats[0]}


COLUMNS = (("success", "success", 3), ("targets", "targets tracked", 2), ("return", "return", 0),
           ("first_30", "sighted a target in the first 30 steps", 2),
           ("held", "share of steps tracking after first sight", 2),
           ("lose_alone", "P(lose the target next step), no teammate within 400 m", 3),
           ("lose_near", "the same, a teammate within 400 m", 3),
           ("near_share", "share of tracking steps with a teammate within 400 m", 2))


def markdown(title: str, rows: list[tuple[str, str, dict[str, float]]]) -> list[str]:
    head = "| policy | seeds | " + " | ".join(c[1] for c in COLUMNS) + " |"
    lines = [f"## {title}", "", head, "|" + "---|" * (len(COLUMNS) + 2)]
    for label, seeds, s in rows:
        cells = " | ".join("" if np.isnan(s[k]) else f"{s[k]:.{d}f}" for k, _, d in COLUMNS)
        lines.append(f"| {label} | {seeds} | {cells} |")
    return lines + [""]


def table() -> None:
    from swarmtrack.env import make_config
    from swarmtrack.io import atomic_write_bytes
    from swarmtrack.policies import make_policy

    lines = ["# Finding, holding and sharing targets", "",
             "Made by `python scripts/tracking_behaviour.py table`. Held-out episodes (seed 12345, 100 "
             "episodes); learned rows are the mean over their seeds' final checkpoints. `targets tracked` is "
             "the number of distinct targets some UAV kept in range for more than 70 steps; `success` counts "
             "UAVs, so two UAVs on one target both succeed.", ""]
    for title, cfg, learned in (
            ("3v3", make_config("3v3"),
             [(name, final_checkpoints([ablation.run_dir(name, s) for s in ablation.SEEDS], ablation.VARIANTS[name][1]))
              for name in ABLATION_ROWS]),
            ("1v1 (3v3's map, one UAV, one target)", make_config("3v3", **ONE_V_ONE),
             [(name, final_checkpoints([LADDER / f"{name}_seed0"], LADDER_RUNS[name][1])) for name in LADDER_RUNS])):
        rows = [(name, "", measure(make_policy(name, cfg, seed=0), cfg)) for name in REFERENCES]
        rows += [r for r in (learned_row(label, runs) for label, runs in learned) if r is not None]
        lines += markdown(title, rows)
    out = ROOT.parent / "results" / "tracking_behaviour.md"
    atomic_write_bytes(out, "\n".join(lines).encode())
    print("\n".join(lines))


def sizes() -> None:
    import transfer

    from swarmtrack.env import make_config
    from swarmtrack.io import atomic_write_bytes
    from swarmtrack.policies import make_policy
    from swarmtrack.train.checkpoint import latest_checkpoint

    lines = ["# Finding, holding and sharing targets on 5v5 and 10v10", "",
             "Made by `python scripts/tracking_behaviour.py sizes`, with the columns of `tracking_behaviour.md`, "
             "on the standard presets' held-out episodes (seed 12345, 100 episodes). Learned rows are the mean over "
             "their seeds' latest checkpoints (the policies and steps of `transfer_sizes.md`).", ""]
    found = transfer.size_policies()
    for size in ("5v5", "10v10"):
        cfg = make_config(size)
        rows = [(name, "", measure(make_policy(name, cfg, seed=0), cfg)) for name in REFERENCES]
        for label in dict.fromkeys(lab for lab, _, sz in found if sz == size):
            if label == transfer.SIZE_SPECIFIC_PAPER:
                continue  # nothing tracked: every column empty
            runs = [(f, latest_checkpoint(f)) for lab, f, sz in found if lab == label and sz == size]
            row = learned_row(label, [(f, c) for f, c in runs if c is not None], cfg)
            if row is not None:
                rows.append(row)
        lines += markdown(size, rows)
    out = ROOT.parent / "results" / "tracking_behaviour_sizes.md"
    atomic_write_bytes(out, "\n".join(lines).encode())
    print("\n".join(lines))


def train() -> None:
    exe = str(Path(sys.executable).with_name("swarmtrack"))
    LADDER.mkdir(parents=True, exist_ok=True)
    for name, (algo, steps, settings) in LADDER_RUNS.items():
        folder = LADDER / f"{name}_seed0"
        if (folder / "config.yaml").exists():
            cmd = [exe, "train", "--resume", str(folder), "--no-progress"]
        else:
            sets = {**ablation.BOOKKEEPING, **settings, **ONE_V_ONE}
            cmd = [exe, "train", "--algo", algo, "--scenario", ablation.SCENARIO, "--seed", "0", "--steps", str(steps),
                   "--out", str(folder), "--no-progress",
                   *[a for k, v in sets.items() for a in ("--set", f"{k}={'null' if v is None else v}")]]
        with open(folder.with_suffix(".log"), "a") as log:
            subprocess.run(["nice", "-n", "19", *cmd], stdout=log, stderr=subprocess.STDOUT, check=False)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stage", choices=["train", "table", "sizes"])
    args = ap.parse_args()
    {"train": train, "table": table, "sizes": sizes}[args.stage]()


if __name__ == "__main__":
    main()
