"""What aggregation measures itself, on the runs' held-out episodes: the reference policies and the
reachability bound on every scenario, and the seeds still training at their latest checkpoint."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..env.config import make_config
from ..eval import run_episodes
from ..eval.figures import read_metrics
from ..io import atomic_write_json
from ..layout import EVAL_SEED
from ..policies import make_policy
from ..train.checkpoint import latest_checkpoint
from .grid import heldout_evaluation, run_dir, status
from .profiles import PRESET_SPAWN_FRACTION, SPAWN_FRACTIONS, SPAWN_SCENARIO, Profile
from .results import REFERENCE_POLICIES, RunResult, run_commits

CHECKPOINT_EVALS = "checkpoint_evals"  # OUT/checkpoint_evals/<run>_step_<N>.json


def collect_in_progress(profile: Profile, out: str, finished: list[RunResult]) -> list[RunResult]:
    """The running seeds of each row of the paper's grid that has no finished seed yet, evaluated like a
    finished run (greedy, the same 100 held-out episodes) at their latest checkpoint: what a grid still
    training can already show, labelled as such. Each evaluation is cached by checkpoint under
    OUT/checkpoint_evals/, outside the run folders, which belong to the training (an eval.json there
    would mark the run done)."""
    have = {(r.entry.scenario, r.entry.algo) for r in finished}
    found = []
    for entry in profile.entries():
        if entry.is_spawn_variant or (entry.scenario, entry.algo) in have or status(out, entry, profile) != "partial":
            continue
        folder = run_dir(out, entry)
        checkpoint = latest_checkpoint(folder)
        if checkpoint is None:
            continue
        cache = Path(out) / CHECKPOINT_EVALS / f"{entry.name}_{checkpoint.name}.json"
        if cache.exists():
            result = json.loads(cache.read_text())
        else:
            try:
                result, _ = heldout_evaluation(folder, EVAL_SEED, checkpoint=checkpoint)
            except (OSError, ValueError):  # the training pruned that checkpoint meanwhile: next time
                continue
            atomic_write_json(cache, result)
        found.append(RunResult(entry, folder, result, read_metrics(folder), run_commits(folder), checkpoint))
    return found


def reference_rows(scenarios, episodes: int = 100) -> list[dict[str, Any]]:
    """random, greedy, tracker and oracle on each scenario's held-out episodes, and the reachability bound.

    The spawn-fraction variants of the figure are included for 3v3."""
    variants = [(s, {}) for s in scenarios]
    if SPAWN_SCENARIO in scenarios:
        variants += [(SPAWN_SCENARIO, {"spawn_fraction": f}) for f in SPAWN_FRACTIONS if f != PRESET_SPAWN_FRACTION]
    rows = []
    for scenario, overrides in variants:
        cfg = make_config(scenario, **overrides)
        for name in REFERENCE_POLICIES:
            m = run_episodes(make_policy(name, cfg, seed=0), cfg, episodes=episodes, seed=EVAL_SEED)
            rows.append({"scenario": scenario, "spawn_fraction": cfg.spawn_fraction, "policy": name,
                         "episodes": episodes, "mean_return": round(float(m.returns.mean()), 2),
                         "success_rate": round(m.success_rate, 4),
                         "tracked_targets": round(float(m.tracked_targets.mean()), 3),
                         "reachability_bound": round(m.reachability_bound, 4)})
    return rows
