"""Aggregate a grid's finished runs: table5.csv, the reference policies, the figures and REPORT.md.

Every number written here is read from files the runs wrote (eval.json, metrics.csv, eval_traces.npz,
config.yaml) or measured here (the greedy and oracle references and the reachability bound, on the
same held-out episodes as the runs); the paper's numbers are quoted from its Table 5 as such.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SwarmtrackError
from ..io import atomic_write_bytes, provenance
from ..layout import CONFIG_FILE, EVAL_FILE, METRICS_FILE
from . import figures, report
from .evaluations import CHECKPOINT_EVALS, collect_in_progress, reference_rows
from .pretrained import export_all
from .profiles import ABLATIONS, LEARNERS, SPAWN_SCENARIO, Profile
from .results import PAPER_TABLE5, RunResult, collect, representative, short_commit, table_runs
from .stats import bootstrap_ci, iqm

TABLE5_COLUMNS = ("scenario", "algo", "seeds", "env_steps", "mean_return", "return_std", "tracked_targets",
                  "success_rate", "success_ci95_low", "success_ci95_high", "reachability_bound",
                  # beyond the paper's columns (docs/formats.md): robust and interval statistics, and what made the row
                  "success_iqm", "mean_return_iqm", "return_ci95_low", "return_ci95_high", "seed_list",
                  "profile", "profile_steps", "train_minutes_per_run", "commit",
                  "state")  # 'finished', or 'in progress': no seed finished, running ones at their latest checkpoint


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


def aggregate(profile: Profile, out: str, results: str, pretrained: str | None = None) -> list[Path]:
    """Write everything under ``results`` (and the exported policies under ``pretrained``, if given);
    returns the paths written."""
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


__all__ = ["ABLATIONS", "CHECKPOINT_EVALS", "LEARNERS", "PAPER_TABLE5", "TABLE5_COLUMNS", "aggregate", "collect",
           "collect_in_progress", "representative"]
