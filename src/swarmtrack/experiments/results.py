"""What a grid's runs hold, read back: their held-out evaluations, learning curves, commits and traces,
and the paper's Table 5 to put beside them. Read by aggregation, the figures, the report and the
exports alike; nothing here trains or evaluates."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..eval.figures import read_metrics
from ..layout import CONFIG_FILE, EVAL_FILE, RESUMES_FILE, TRACES_FILE
from ..train.checkpoint import checkpoint_steps
from .grid import run_dir, status
from .profiles import GridEntry, Profile

HISTORY_FILE = "history.jsonl"  # OUT/history.jsonl: a line per `reproduce` invocation

# Yue et al., Drones 2023, 7(3):150, Table 5: (mean reward, reward std, avg tracked targets, success rate).
PAPER_TABLE5: dict[str, dict[str, tuple[float, float, float, float]]] = {
    "3v3": {"fmasac": (172.63, 1.11, 3, 1.0), "masac": (144.54, 18.84, 2.44, 0.8125),
            "mappo": (160.5, 1.26, 2.96, 0.9875), "maddpg": (154.28, 8.07, 1.05, 0.35)},
    "5v5": {"fmasac": (315.23, 1.32, 4.88, 0.975), "masac": (289.72, 16.95, 4.19, 0.8375),
            "mappo": (308.88, 1.45, 4.81, 0.9625), "maddpg": (124.36, 9.87, 1.56, 0.3125)},
    "10v10": {"fmasac": (611.97, 1.64, 9.5, 0.95), "masac": (457.42, 23.63, 7.38, 0.7375),
              "mappo": (543.83, 1.58, 8.63, 0.8625), "maddpg": (277.19, 13.42, 4.13, 0.4125)},
}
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


def run_commits(folder: Path) -> str:
    """The commit that started a run, then '+' and each other commit that resumed it."""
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


def representative(group: list[RunResult]) -> RunResult:
    """The seed whose held-out success is the median of its row (the lower one for an even count):
    the run whose policy stands for the row in figures 8 and 9 and in pretrained/."""
    ordered = sorted(group, key=lambda r: (r.eval["success_rate"], r.eval["mean_return"]))
    return ordered[(len(ordered) - 1) // 2]


def load_traces(run: RunResult) -> dict[str, np.ndarray]:
    with np.load(run.folder / TRACES_FILE, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}
