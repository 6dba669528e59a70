"""REPORT.md: our Table 5 beside the paper's, the references, the figures and how they were made.

Generated from the aggregated files only; rerunning ``swarmtrack reproduce --stage aggregate``
rewrites it from whatever runs have finished.
"""

from __future__ import annotations

import json
import os
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from ..io import atomic_write_bytes, provenance
from ..tables import markdown_table
from .profiles import PRESET_SPAWN_FRACTION, Profile
from .results import HISTORY_FILE, PAPER_TABLE5, short_commit

WHY = """\
Why rows fall short of the paper, as far as we know: docs/learning.md, with the runs behind it. In
short, with the paper's settings (the `-paper` learners) the learners first learn to avoid the
collision and boundary penalties and start to hold targets only late in the budget (figures 5 and 7
show where each one stands); the project's defaults (body-frame inputs, a reachable entropy target,
one update per episode, individual credit, target memory, entity-set encoders) are each measured
against them in results/learning_ablation.md. The paper's code is not public and its environment
was built on MPE, so its reward scale need not match ours: compare success rates and tracked
targets, not returns. The oracle policy and the reachability bound (below) show how much of each
scenario can be won at all."""


def _pct(x: float) -> str:
    return "" if x is None or not np.isfinite(x) else f"{100 * x:.1f}%"


def _num(text: str) -> float:
    return float(text) if text not in ("", None) else float("nan")


def _table5(rows: list[dict[str, str]], profile: Profile, references: list[dict[str, Any]]) -> str:
    """Every row of the profile's grid in grid order: measured rows, and those with no finished seed yet,
    which show the paper's numbers and the scenario's reachability bound alone."""
    bounds = {r["scenario"]: r["reachability_bound"] for r in references
              if r["spawn_fraction"] == PRESET_SPAWN_FRACTION}
    grid = Counter((e.scenario, e.algo) for e in profile.entries() if not e.is_spawn_variant)  # planned seeds
    measured = {(r["scenario"], r["algo"]): r for r in rows}
    lines = ["| scenario | learner | seeds | env steps | success rate [95% CI] | IQM | paper | gap (points) "
             "| tracked targets | paper | mean return ± std over seeds | paper | bound |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for (scenario, algo), planned in grid.items():
        paper = PAPER_TABLE5.get(scenario, {}).get(algo)
        if (scenario, algo) not in measured:
            lines.append(f"| {scenario} | {algo} | 0 of {planned} | - | not run yet | | "
                         f"{_pct(paper[3]) if paper else '-'} | | | {paper[2] if paper else '-'} | | "
                         f"{f'{paper[0]} ± {paper[1]}' if paper else '-'} | {_pct(bounds.get(scenario))} |")
            continue
        r = measured[scenario, algo]
        success = _num(r["success_rate"])
        ci = (f" [{_pct(_num(r['success_ci95_low']))}, {_pct(_num(r['success_ci95_high']))}]"
              if r["success_ci95_low"] else " (1 seed: no interval)")
        std = f" ± {r['return_std']}" if r["return_std"] else ""
        gap = f"{100 * (paper[3] - success):+.1f}" if paper else ""
        running = r["state"] != "finished"
        steps = f"{int(r['env_steps']):,}" + (f" of {int(r['profile_steps']):,}" if running else "")
        lines.append(
            f"| {scenario} | {algo} | {r['seeds']} of {planned} ({r['seed_list']}){', in progress' if running else ''} "
            f"| {steps} "
            f"| {_pct(success)}{ci} | {_pct(_num(r['success_iqm']))} | {_pct(paper[3]) if paper else '-'} | {gap} "
            f"| {r['tracked_targets']} | {paper[2] if paper else '-'} | {r['mean_return']}{std} "
            f"| {f'{paper[0]} ± {paper[1]}' if paper else '-'} | {_pct(_num(r['reachability_bound']))} |")
    return "\n".join(lines)


def _history(out: str) -> list[str]:
    """The invocations recorded in OUT/history.jsonl (older grids may predate the record)."""


    path = Path(out) / HISTORY_FILE
    if not path.exists():
        return []
    calls = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    aggregations = [c for c in calls if c.get("stage") == "aggregate"]
    calls = [c for c in calls if c.get("stage") != "aggregate"] + aggregations[-1:]  # training, and this report
    return ["- Invocations that trained this grid, and the latest aggregation (all in `history.jsonl`):", *(
        f"  - {c['time']}: `{c.get('command') or 'reproduce() from Python'}` (commit {short_commit(c['commit'])})"
        for c in calls)]


def _references(references: list[dict[str, Any]]) -> str:
    header = ["scenario", "spawn_fraction", "policy", "success rate", "tracked targets", "mean return", "bound"]
    return markdown_table(header,
                     [[r["scenario"], r["spawn_fraction"], r["policy"], _pct(r["success_rate"]), r["tracked_targets"],
                       r["mean_return"], _pct(r["reachability_bound"])] for r in references])


def _spawn(spawn: list[dict[str, Any]]) -> str:
    header = ["spawn_fraction", "seed", "env steps", "success rate", "tracked targets", "mean return", "bound"]
    return markdown_table(header, [[r["spawn_fraction"], r["seed"], f"{r['env_steps']:,}", _pct(r["success_rate"]),
                                    f"{r['tracked_targets']:.2f}", r["mean_return"], _pct(r["reachability_bound"])]
                                   for r in spawn])


def _run_cells(runs) -> list[list[Any]]:
    return [[f"`{r.entry.name}`", r.entry.seed, f"{r.env_steps:,}", f"{r.eval['success_rate']:.3f}",
             f"{r.eval['tracked_targets']:.2f}", f"{r.eval['mean_return']:.1f}", f"{r.train_minutes:.1f}",
             short_commit(r.commit)] for r in runs]


def write_report(profile: Profile, out: str, runs, rows: list[dict[str, str]], references, spawn, results: Path,
                 written: list[Path], in_progress=(), here: dict[str, Any] | None = None) -> Path:
    """``rows`` are table5.csv's rows as written (strings); ``in_progress`` the runs behind its rows that
    are still training, evaluated at their latest checkpoint; ``here`` the aggregation's provenance,
    taken before it wrote anything (after, its own outputs would mark the tree modified)."""
    expected = profile.entries()
    machines = sorted({f"{r.eval.get('provenance', {}).get('machine', {}).get('cpu')} "
                       f"({r.eval.get('provenance', {}).get('machine', {}).get('cores')} cores)" for r in runs})
    commits = sorted({r.commit for r in runs})
    total_minutes = sum(r.train_minutes for r in runs)
    finished = {r.entry.name for r in runs}
    missing: dict[str, dict[str, list[int]]] = {}
    for e in expected:
        if e.name not in finished:
            missing.setdefault(e.variant, {}).setdefault(e.algo, []).append(e.seed)
    missing_text = "; ".join(f"{variant}: " + ", ".join(f"{algo} seeds {' '.join(map(str, seeds))}"
                                                        for algo, seeds in algos.items())
                             for variant, algos in missing.items())
    rel = lambda p: os.path.relpath(p, results)  # noqa: E731
    figures = [p for p in written if p.suffix == ".png"]
    here = here or provenance()
    parts = [
        f"# Reproducing Yue et al. (Drones 2023), section 6: profile `{profile.name}`",
        "",
        f"Profile `{profile.name}`: {profile.about}. **{len(runs)} of the grid's {len(expected)} runs have "
        f"finished**; every row below says how many seeds and steps are behind it. "
        + (f"Not finished yet: {missing_text}." if missing else "The grid is complete."),
        "",
        "## How this was made",
        "",
        "```",
        f"swarmtrack reproduce --profile {profile.name} --out {out}            # train the grid (resumable)",
        f"swarmtrack reproduce --profile {profile.name} --out {out} --stage aggregate --results {results}",
        "```",
        "",
        *_history(out),
        f"- Runs: `{out}/runs/<scenario>_<learner>_seed<N>/` (config.yaml, metrics.csv, checkpoints, eval.json); "
        "each run's config.yaml, metrics.csv and eval.json are copied to `grid/<run>/` beside this report.",
        f"- Machine of the runs: {'; '.join(machines)}; one torch thread per run.",
        f"- Commit of the runs: {', '.join(short_commit(c) for c in commits)}; aggregated at commit "
        f"{short_commit(here['commit'])} (swarmtrack {here['swarmtrack']}).",
        f"- Training wall time: {total_minutes / 60:.1f} h in all over {len(runs)} runs (per row: "
        "`train_minutes_per_run` in table5.csv), measured inside each run while the grid ran `--workers` "
        "runs side by side.",
        "- Evaluation: each finished run's greedy policy on 100 held-out episodes (evaluation seed 12345, the "
        "same episodes for every run of a scenario, none of them seen in training), SER weight 0.",
        "- Statistics over seeds: mean, percentile-bootstrap 95% interval (10,000 resamples), interquartile "
        "mean (IQM); return std is the sample std of the per-seed mean returns (the paper's most plausible "
        "reading). With 2 or 3 seeds a bootstrap interval is too narrow (it can only resample the seeds it has): "
        "read those rows as a range of the seeds, not as a 95% interval.",
        "",
        "## Table 5: ours beside the paper's",
        "",
        _table5(rows, profile, references),
        "",
        "Gap = paper minus ours, in percentage points of success rate. Seeds: finished of planned (which). "
        "A row *in progress* has no finished seed yet: its running seeds are evaluated the same way at their "
        "latest checkpoint, and its env steps say how far they are (`state` in table5.csv). "
        "Machine-readable (measured rows only): `table5.csv`.",
        "",
        WHY,
        "",
        "## Policies that need no training, on the same held-out episodes",
        "",
        _references(references),
        "",
    ]
    if spawn:
        parts += ["## Success against where episodes start (3v3)", "",
                  "FMASAC trained and evaluated at each spawn fraction (0.25 is the preset's own run, 1.0 is "
                  "`3v3-uniform`):", "", _spawn(spawn), ""]
    parts += ["## Figures", ""]
    parts += [f"![{p.stem}]({rel(p)})\n" for p in figures]
    parts += ["", "## Every finished run", "",
              "From `runs.csv`: the held-out evaluation of each run's final policy.", "",
              markdown_table(["run", "seed", "env steps", "success rate", "tracked targets", "mean return",
                         "training minutes", "commit"], _run_cells(runs))]
    if in_progress:
        parts += ["", "## Runs in progress", "",
                  "Evaluated at their latest checkpoint on the same held-out episodes (cached in "
                  "`checkpoint_evals/` of the grid); they count in Table 5 only for rows with no finished seed.",
                  "", markdown_table(["run", "seed", "env steps", "success rate", "tracked targets", "mean return",
                                 "training minutes", "commit"], _run_cells(in_progress))]
    parts += ["", "## Pretrained policies", "",
              "The exported folder `<learner>_<scenario>/` (beside the grid's `runs/`, or where `--pretrained` "
              "says) holds the final policy of the median seed of each FMASAC and MAPPO row, checked on 100 new "
              "episodes in its README. `swarmtrack evaluate pretrained/fmasac_3v3 --out eval.json --violins "
              "figure9.png` redraws figure 9 from it.", ""]
    text = "\n".join(parts)
    return atomic_write_bytes(results / "REPORT.md", text.encode())


__all__ = ["write_report"]
