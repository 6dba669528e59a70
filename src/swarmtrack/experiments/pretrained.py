"""pretrained/: the policy of a grid run as a small folder that ``swarmtrack evaluate`` loads.

An exported folder is a run folder cut to what acting needs: config.yaml, the final checkpoint's
state.pt (networks and optimiser state, about 1 MB for 3v3; no replay buffer), metrics.csv and the
eval.json behind its table row. Each export is checked on 100 new held-out episodes (another
evaluation seed than the table's), and pretrained/README.md lists both figures.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import torch

from ..errors import SwarmtrackError
from ..eval.evaluate import evaluate
from ..io import atomic_write_bytes
from ..layout import CHECK_SEED, CHECKPOINTS_DIR, CONFIG_FILE, EVAL_FILE, LATEST_FILE, METRICS_FILE
from ..train import RunSpec, load_trained_policy
from ..train.checkpoint import STATE_FILE, checkpoint_steps, latest_checkpoint
from .results import representative

PRETRAINED_ALGOS = ("fmasac", "mappo")  # the paper's learner, and the strongest baseline here


def export_policy(run_folder: Path, dest: Path, checkpoint: Path | None = None,
                  evaluation: dict[str, Any] | None = None) -> Path:
    """Copy what acting needs from a finished run into ``dest`` (replacing it whole, atomically).

    For a run still training, ``checkpoint`` and its held-out ``evaluation`` say which policy to take;
    its metrics.csv is cut at that checkpoint."""

    ckpt = checkpoint or latest_checkpoint(run_folder)
    if ckpt is None or (evaluation is None and not (run_folder / EVAL_FILE).exists()):
        raise SwarmtrackError(f"{run_folder} is not a finished, evaluated run")
    dest = Path(dest)
    tmp = dest.parent / f".{dest.name}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / CHECKPOINTS_DIR / ckpt.name).mkdir(parents=True)
    shutil.copy2(run_folder / CONFIG_FILE, tmp / CONFIG_FILE)
    if evaluation is None:
        shutil.copy2(run_folder / METRICS_FILE, tmp / METRICS_FILE)
        shutil.copy2(run_folder / EVAL_FILE, tmp / EVAL_FILE)
    else:
        steps = checkpoint_steps(ckpt)
        header, *rows = (run_folder / METRICS_FILE).read_text().splitlines(keepends=True)
        kept = [row for row in rows if float(row.split(",", 1)[0]) <= steps]
        (tmp / METRICS_FILE).write_text(header + "".join(kept))
        (tmp / EVAL_FILE).write_text(json.dumps(evaluation, indent=1) + "\n")
    shutil.copy2(ckpt / STATE_FILE, tmp / CHECKPOINTS_DIR / ckpt.name / STATE_FILE)
    (tmp / CHECKPOINTS_DIR / LATEST_FILE).write_text(ckpt.name + "\n")
    old = dest.parent / f".{dest.name}.old"
    shutil.rmtree(old, ignore_errors=True)
    if dest.exists():
        os.replace(dest, old)
    os.replace(tmp, dest)
    shutil.rmtree(old, ignore_errors=True)
    return dest


def check_policy(folder: Path, episodes: int = 100, seed: int = CHECK_SEED) -> dict[str, Any]:
    """The exported policy on new episodes, beside the table's evaluation of the same policy."""


    torch.set_num_threads(1)  # as the grid's workers, so the numbers do not depend on the machine's cores
    spec, policy = load_trained_policy(folder, deterministic=True)
    fresh = evaluate(policy, spec.env_config, scenario=spec.scenario, overrides=spec.env_overrides,
                     policy_name=str(folder), episodes=episodes, seed=seed)
    table = json.loads((folder / EVAL_FILE).read_text())
    return {"policy": folder.name, "scenario": spec.scenario, "algo": spec.algo, "seed": spec.seed,
            "settings": spec.settings_name(),
            "table_success": table["success_rate"], "table_episodes": table["episodes"],
            "new_success": fresh["success_rate"], "new_episodes": episodes, "new_seed": seed,
            "table_tracked": table["tracked_targets"], "new_tracked": fresh["tracked_targets"],
            "table_return": table["mean_return"], "new_return": fresh["mean_return"]}


def export_all(grouped, dest_root: Path) -> list[Path]:
    """The median seed of every (scenario, algo in PRETRAINED_ALGOS) row, and pretrained/README.md."""

    dest_root = Path(dest_root)
    checks, written = [], []
    for (scenario, algo), group in grouped.items():
        if algo not in PRETRAINED_ALGOS:
            continue
        run = representative(group)
        folder = export_policy(run.folder, dest_root / f"{algo}_{scenario}", run.checkpoint,
                               None if run.finished else run.eval)
        checks.append({**check_policy(folder), "seeds_in_row": len(group), "env_steps": run.env_steps,
                       "state": "finished" if run.finished else "in progress", "row": "results/table5.csv"})
        written.append(folder)
    return written + write_index(dest_root, checks)


def write_index(dest_root: Path, checks: list[dict[str, Any]]) -> list[Path]:
    """pretrained/README.md and checks.json: these checks, and the earlier ones of other folders still there."""

    dest_root = Path(dest_root)
    if not checks:
        return []
    index = dest_root / "checks.json"
    names = {c["policy"] for c in checks}
    kept = [c for c in (json.loads(index.read_text()) if index.exists() else [])
            if c["policy"] not in names and (dest_root / c["policy"]).is_dir()]
    for c in kept:  # written before checks named their settings
        c.setdefault("settings", RunSpec.load(dest_root / c["policy"]).settings_name())
        c.setdefault("row", "results/table5.csv")
    checks = kept + checks
    lines = ["# Pretrained policies", "",
             "Each folder is the final policy of the median seed of a row of the table it names, made by "
             "`swarmtrack reproduce ... --stage aggregate` (`results/table5.csv`), "
             "`python scripts/learning_ablation.py export` (`results/learning_ablation.md`) or "
             "`python scripts/transfer.py export` (`results/transfer_sizes.md`); for a row still *in "
             "progress* (no seed has finished its budget), the policy of the checkpoint that row was evaluated "
             "at, replaced once a seed finishes. Evaluate one with "
             "`swarmtrack evaluate pretrained/fmasac_3v3 --out eval.json --violins figure9.png` "
             "(greedy, 100 held-out episodes, evaluation seed 12345 unless `--seed`).", "",
             "| policy | scenario | settings | training seed | env steps | success, table's episodes (seed 12345) "
             f"| success, new episodes (seed {CHECK_SEED}) | tracked targets (table / new) "
             "| mean return (table / new) | row of |", "|---|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| `{c['policy']}` | {c['scenario']} | {c['settings']} | {c['seed']} "
              f"| {c['env_steps']:,}{' (in progress)' if c['state'] != 'finished' else ''} "
              f"| {c['table_success']:.3f} "
              f"| {c['new_success']:.3f} | {c['table_tracked']:.2f} / {c['new_tracked']:.2f} "
              f"| {c['table_return']:.1f} / {c['new_return']:.1f} | {c['row']} |"
              for c in checks]
    return [atomic_write_bytes(dest_root / "README.md", ("\n".join(lines) + "\n").encode()),
            atomic_write_bytes(index, (json.dumps(checks, indent=1) + "\n").encode())]
