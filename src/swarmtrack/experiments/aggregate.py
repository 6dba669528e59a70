"""Aggregate a grid's finished runs: table5.csv, the reference policies, the figures and REPORT.md.

Every number written here is read from files the runs wrote (eval.json, metrics.csv, eval_traces.npz,
config.yaml) or measured here (the greedy and oracle references and the reachability bound, on the
same held-out episodes as the runs); the paper's numbers are quoted from its Table 5 as such.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..errors import SwarmtrackError
from ..eval.figures import read_metrics
from ..io import atomic_write_bytes
from ..layout import CONFIG_FILE, EVAL_FILE, METRICS_FILE, TRACES_FILE
from .grid import run_dir, status
from .profiles import ABLATIONS, LEARNERS, PRESET_SPAWN_FRACTION, SPAWN_FRACTIONS, SPAWN_SCENARIO, GridEntry, Profile
from .stats import bootstrap_ci, iqm

# Yue et al., Drones 2023, 7(3):150, Table 5: (mean reward, reward std, avg tracked targets, success rate).
PAPER_TABLE5: dict[str, dict[str, tuple[float, float, float, float]]] = {
    "3v3": {"fmasac": (172.63, 1.11, 3, 1.0), "masac": (144.54, 18.84, 2.44, 0.8125),
            "mappo": (160.5, 1.26, 2.96, 0.9875), "maddpg": (154.28, 8.07, 1.05, 0.35)},
    "5v5": {"fmasac": (315.23, 1.32, 4.88, 0.975), "masac": (289.72, 16.95, 4.19, 0.8375),
            "mappo": (308.88, 1.45, 4.81, 0.9625), "maddpg": (124.36, 9.87, 1.56, 0.3125)},
    "10v10": {"fmasac": (611.97, 1.64, 9.5, 0.95), "masac": (457.42, 23.63, 7.38, 0.7375),
              "mappo": (543.83, 1.58, 8.63, 0.8625), "maddpg": (277.19, 13.42, 4.13, 0.4125)},
}
TABLE5_COLUMNS = ("scenario", "algo", "seeds", "env_steps", "mean_return", "return_std", "tracked_targets",
                  "success_rate", "success_ci95_low", "success_ci95_high", "reachability_bound",
                  # beyond the paper's columns (docs/formats.md): robust and interval statistics, and what made the row
                  "success_iqm", "mean_return_iqm", "return_ci95_low", "return_ci95_high", "seed_list",
                  "profile", "profile_steps", "train_minutes_per_run", "commit",
                  "state")  # 'finished', or 'in progress': no seed finished, running ones at their latest checkpoint
REFERENCE_POLICIES = ("random", "greedy", "tracker", "oracle")


@dataclass
class RunResult:
    entry: GridEntry
    folder: Path
    eval: dict[str, Any]
    metrics: dict[str, np.ndarray]
    commit: str
    checkpoint: Path | None = None  # set for a run still training: the checkpoint it was evaluated at

    @property
    def finished(self) -> bool:
        return self.checkpoint is None

    @property
    def env_steps(self) -> int:
        from ..train.checkpoint import checkpoint_steps

        return int(self.metrics["env_steps"][-1]) if self.finished else checkpoint_steps(self.checkpoint)

    @property
    def train_minutes(self) -> float:
        """Training wall time up to the evaluated policy (the last metrics row at or before its checkpoint)."""
        upto = np.flatnonzero(self.metrics["env_steps"] <= self.env_steps)
        return float(self.metrics["wall_time"][upto[-1] if len(upto) else -1]) / 60


def collect(profile: Profile, out: str) -> list[RunResult]:
    """The grid's finished runs (those with an eval.json), in grid order."""
    found = []
    for entry in profile.entries():
        folder = run_dir(out, entry)
        if status(out, entry, profile) != "done":  # raises for a folder with other settings
            continue
        found.append(RunResult(entry, folder, json.loads((folder / EVAL_FILE).read_text()), read_metrics(folder),
                               run_commits(folder)))
    return found


CHECKPOINT_EVALS = "checkpoint_evals"  # OUT/checkpoint_evals/<run>_step_<N>.json


def collect_in_progress(profile: Profile, out: str, finished: list[RunResult]) -> list[RunResult]:
    """The running seeds of each row of the paper's grid that has no finished seed yet, evaluated like a
    finished run (greedy, the same 100 held-out episodes) at their latest checkpoint: what a grid still
    training can already show, labelled as such. Each evaluation is cached by checkpoint under
    OUT/checkpoint_evals/, outside the run folders, which belong to the training (an eval.json there
    would mark the run done)."""
    from ..eval import EVAL_SEED
    from ..io import atomic_write_json
    from ..train.checkpoint import latest_checkpoint
    from .grid import heldout_evaluation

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


def run_commits(folder: Path) -> str:
    """The commit that started a run, then '+' and each other commit that resumed it."""
    from ..train.loop import RESUMES_FILE

    config = yaml.safe_load((folder / CONFIG_FILE).read_text())
    commits = [str((config.get("provenance") or {}).get("commit"))]
    if (folder / RESUMES_FILE).exists():
        for line in filter(str.strip, (folder / RESUMES_FILE).read_text().splitlines()):
            commit = str(json.loads(line)["commit"])
            if commit not in commits:
                commits.append(commit)
    return "+".join(commits)


def table_runs(runs: list[RunResult]) -> dict[tuple[str, str], list[RunResult]]:
    """Runs of the paper's grid (no spawn-fraction variants) by (scenario, algo), in grid order."""
    rows: dict[tuple[str, str], list[RunResult]] = {}
    for r in runs:
        if not r.entry.is_spawn_variant:
            rows.setdefault((r.entry.scenario, r.entry.algo), []).append(r)
    return rows


def short_commit(commit: str | None) -> str:
    """12 hex digits of each '+'-joined commit, keeping the '-dirty' mark of a modified tree."""
    return "+".join(c[:12] + ("-dirty" if c.endswith("-dirty") else "") for c in str(commit).split("+"))


def _fmt(x: float, digits: int = 4) -> str:
    return "" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def table5_rows(runs: list[RunResult], profile: Profile) -> list[dict[str, str]]:
    rows = []
    for (scenario, algo), group in table_runs(runs).items():
        success = np.array([r.eval["success_rate"] for r in group])
        returns = np.array([r.eval["mean_return"] for r in group])
        s_low, s_high = bootstrap_ci(success)
        r_low, r_high = bootstrap_ci(returns)
        rows.append({
            "scenario": scenario, "algo": algo, "seeds": str(len(group)),
            "env_steps": str(min(r.env_steps for r in group)),
            "mean_return": _fmt(returns.mean(), 2),
            "return_std": _fmt(returns.std(ddof=1) if len(group) > 1 else np.nan, 2),
            "tracked_targets": _fmt(np.mean([r.eval["tracked_targets"] for r in group]), 3),
            "success_rate": _fmt(success.mean()), "success_ci95_low": _fmt(s_low), "success_ci95_high": _fmt(s_high),
            "reachability_bound": _fmt(np.mean([r.eval["reachability_bound"] for r in group])),
            "success_iqm": _fmt(iqm(success)), "mean_return_iqm": _fmt(iqm(returns), 2),
            "return_ci95_low": _fmt(r_low, 2), "return_ci95_high": _fmt(r_high, 2),
            "seed_list": " ".join(str(r.entry.seed) for r in group), "profile": profile.name,
            "profile_steps": str(profile.total_steps),
            "train_minutes_per_run": _fmt(np.mean([r.train_minutes for r in group]), 1),
            "commit": " ".join(sorted({short_commit(r.commit) for r in group})),
            "state": "finished" if all(r.finished for r in group) else "in progress",
        })
    return rows


def run_rows(runs: list[RunResult]) -> list[dict[str, Any]]:
    """One row per finished run: what every aggregate is computed from."""
    return [{"run": r.entry.name, "scenario": r.entry.variant, "algo": r.entry.algo, "seed": r.entry.seed,
             "env_steps": r.env_steps, "success_rate": r.eval["success_rate"],
             "tracked_targets": r.eval["tracked_targets"], "mean_return": round(r.eval["mean_return"], 2),
             "return_std_over_episodes": round(r.eval["return_std"], 2),
             "train_minutes": round(r.train_minutes, 1), "commit": short_commit(r.commit)} for r in runs]


RUN_RECORDS = (CONFIG_FILE, METRICS_FILE)  # and the held-out evaluation


CHECKPOINT_EVAL_RECORD = "checkpoint_eval.json"  # an in-progress run's archived evaluation, in place of eval.json


def archive_runs(runs: list[RunResult], dest: Path) -> list[Path]:
    """Copy each run's small records (config, learning curve, held-out evaluation) beside the table, so
    the committed results keep what every number came from; checkpoints and traces stay in the grid.
    A run still in progress leaves its checkpoint's evaluation as checkpoint_eval.json, removed once
    the run has finished and has an eval.json."""
    written = []
    for r in runs:
        folder = dest / r.entry.name
        for name in RUN_RECORDS:
            written.append(atomic_write_bytes(folder / name, (r.folder / name).read_bytes()))
        if r.finished:
            written.append(atomic_write_bytes(folder / EVAL_FILE, (r.folder / EVAL_FILE).read_bytes()))
            (folder / CHECKPOINT_EVAL_RECORD).unlink(missing_ok=True)
        else:
            written.append(atomic_write_bytes(folder / CHECKPOINT_EVAL_RECORD,
                                              (json.dumps(r.eval, indent=1) + "\n").encode()))
    return written


def write_csv(path: Path, rows: list[dict[str, Any]], columns) -> Path:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return atomic_write_bytes(path, buf.getvalue().encode())


def reference_rows(scenarios, episodes: int = 100) -> list[dict[str, Any]]:
    """random, greedy, tracker and oracle on each scenario's held-out episodes, and the reachability bound.

    The spawn-fraction variants of the figure are included for 3v3."""
    from ..env.config import make_config
    from ..eval import EVAL_SEED, run_episodes
    from ..policies import make_policy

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


def spawn_rows(runs: list[RunResult]) -> list[dict[str, Any]]:
    """FMASAC trained (and evaluated) at each spawn fraction on 3v3, one row per run."""
    rows = []
    for r in runs:
        if r.entry.algo != "fmasac" or r.entry.base_scenario != SPAWN_SCENARIO:
            continue
        rows.append({"spawn_fraction": r.entry.spawn_fraction, "seed": r.entry.seed, "env_steps": r.env_steps,
                     "success_rate": r.eval["success_rate"], "tracked_targets": r.eval["tracked_targets"],
                     "mean_return": round(r.eval["mean_return"], 2),
                     "reachability_bound": r.eval["reachability_bound"], "run": r.entry.name})
    return sorted(rows, key=lambda row: (row["spawn_fraction"], row["seed"]))


def representative(group: list[RunResult]) -> RunResult:
    """The seed whose held-out success is the median of its row (the lower one for an even count):
    the run whose policy stands for the row in figures 8 and 9 and in pretrained/."""
    ordered = sorted(group, key=lambda r: (r.eval["success_rate"], r.eval["mean_return"]))
    return ordered[(len(ordered) - 1) // 2]


def load_traces(run: RunResult) -> dict[str, np.ndarray]:
    with np.load(run.folder / TRACES_FILE, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def aggregate(profile: Profile, out: str, results: str, pretrained: str | None = None) -> list[Path]:
    """Write everything under ``results`` (and the exported policies under ``pretrained``, if given);
    returns the paths written."""
    from ..io import provenance
    from . import figures, report
    from .pretrained import export_all

    here = provenance()  # before anything is written: the outputs themselves would make the tree dirty
    results_dir = Path(results)
    runs = collect(profile, out)
    if not runs:
        raise SwarmtrackError(f"no finished runs of profile {profile.name!r} in {Path(out) / 'runs'} yet")
    per_run = run_rows(runs)
    in_progress = collect_in_progress(profile, out, runs)
    order = {e.name: i for i, e in enumerate(profile.entries())}
    table = table5_rows(sorted(runs + in_progress, key=lambda r: order[r.entry.name]), profile)
    written = [write_csv(results_dir / "table5.csv", table, TABLE5_COLUMNS),
               write_csv(results_dir / "runs.csv", per_run, per_run[0].keys())]
    # every scenario of the profile, run or not: what can be won there is known before any learner ran
    references = reference_rows(list(dict.fromkeys(e.base_scenario for e in profile.entries())))
    written.append(write_csv(results_dir / "reference_policies.csv", references, references[0].keys()))
    spawn = spawn_rows(runs)
    if spawn:
        written.append(write_csv(results_dir / "spawn_fraction.csv", spawn, spawn[0].keys()))
    grouped = table_runs(runs)
    archive_runs(runs + in_progress, results_dir / "grid")
    written.append(results_dir / "grid")
    written += figures.grid_figures(grouped, references, spawn, results_dir)
    if pretrained:  # a row still in progress gets its policy too, labelled as such
        written += export_all(table_runs(runs + in_progress), Path(pretrained))
    written.append(report.write_report(profile, out, runs, table, references, spawn, results_dir, written,
                                       in_progress, here))
    return written


__all__ = ["ABLATIONS", "LEARNERS", "PAPER_TABLE5", "TABLE5_COLUMNS", "aggregate", "collect", "collect_in_progress",
           "representative"]
