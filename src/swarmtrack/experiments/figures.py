"""The grid's figures (the paper's 5, 6, 7, 8, 9 and 10, and the spawn-fraction figure), as PNG.

Curves are the held-out greedy evaluations in each run's metrics.csv (kappa = 0), averaged over
seeds with a percentile-bootstrap 95% band (none for a single seed).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..env.config import make_config
from ..eval.figures import new_figure, plot_episode_distances, plot_test_episodes, range_lines, range_marks, save_png
from ..tables import counted
from .profiles import ABLATIONS, LEARNERS, PRESET_SPAWN_FRACTION, SPAWN_FRACTIONS
from .results import PAPER_TABLE5, load_traces, representative
from .stats import bootstrap_ci


def curve(group, key: str):
    """(steps, mean, low, high) of one metrics column over the seeds of a row, cut to the shortest run."""
    length = min(len(r.metrics["env_steps"]) for r in group)
    values = np.array([r.metrics[key][:length] for r in group])
    low, high = bootstrap_ci(values)
    return group[0].metrics["env_steps"][:length], np.nanmean(values, axis=0), low, high


def _draw(ax, group, key: str, label: str, color: str) -> None:
    steps, mean, low, high = curve(group, key)
    x = steps / 1e6
    ax.plot(x, mean, color=color, lw=1.5, label=f"{label} ({counted(len(group), 'seed')})",
            marker="o" if len(x) < 4 else None, ms=3)  # a marker, so a curve of one point still shows
    if len(group) > 1:
        ax.fill_between(x, low, high, color=color, alpha=0.2, lw=0)
    ax.set_xlim(left=0)  # training starts at 0; also keeps a one-point curve's axis from collapsing


def _style(ax, title: str, ylabel: str) -> None:
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("environment steps (millions)", fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=7)


def learners_over_training(grouped, algos, scenarios, path: Path, title: str) -> Path | None:
    """Figure 5 (learners) or 6 (ablations): held-out return and success rate over training."""
    scenarios = [s for s in scenarios if any((s, a) in grouped for a in algos)]
    if not scenarios:
        return None
    fig, axes = new_figure(2, len(scenarios), size=(4.2 * len(scenarios), 6.4))
    for col, scenario in enumerate(scenarios):
        for i, algo in enumerate(algos):
            if (scenario, algo) in grouped:
                _draw(axes[0, col], grouped[scenario, algo], "mean_return", algo, f"C{i}")
                _draw(axes[1, col], grouped[scenario, algo], "success_rate", algo, f"C{i}")
        _style(axes[0, col], f"{scenario}: mean team return (held-out, 95% band)", "return")
        _style(axes[1, col], f"{scenario}: success rate (held-out)", "success rate")
        axes[1, col].set_ylim(-0.02, 1.02)
        axes[0, col].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return save_png(fig, path)


def distances_over_training(grouped, scenario: str, path: Path) -> Path | None:
    """Figure 7: UAV-target and UAV-UAV distances and success over training, the four learners on one
    scenario (the ablations have figure 6)."""

    algos = [a for a in LEARNERS if (scenario, a) in grouped]
    if not algos:
        return None
    marks = range_marks(make_config(scenario))
    fig, axes = new_figure(1, 3, size=(13.5, 3.8))
    panels = [("mean_uav_target_distance", "(a) UAV to nearest target (m)", [marks["sensing"]]),
              ("mean_uav_uav_distance", "(b) UAV to nearest UAV (m)", [marks["safe"], marks["communication"]]),
              ("success_rate", "(c) success rate (held-out)", [])]
    for ax, (key, label, lines) in zip(axes[0], panels, strict=True):
        for i, algo in enumerate(algos):
            _draw(ax, grouped[scenario, algo], key, algo, f"C{i}")
        range_lines(ax, lines)
        _style(ax, label, "")
    axes[0, 2].set_ylim(-0.02, 1.02)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"Figure 7: distances and success over training, {scenario} (mean over seeds, 95% band)",
                 fontsize=10)
    return save_png(fig, path)


def by_scenario(grouped, references: list[dict[str, Any]], path: Path) -> Path | None:
    """Figure 10: tracked targets and success rate against swarm size, per learner (95% interval over seeds),
    the paper's Table 5 beside them (hollow), and greedy and oracle on every scenario, run or not."""

    scenarios = list(dict.fromkeys([s for s, _ in grouped] + [r["scenario"] for r in references]))
    if not grouped:
        return None
    sizes = {s: make_config(s).n_uavs for s in scenarios}
    fig, axes = new_figure(1, 2, size=(10, 3.8))
    for i, algo in enumerate(LEARNERS):
        offset = (i - 1.5) * 0.12
        paper = [s for s in scenarios if algo in PAPER_TABLE5.get(s, {})]
        for ax, column in zip(axes[0], (2, 3), strict=True):  # Table 5's tracked targets and success rate
            ax.plot(np.array([sizes[s] for s in paper]) + offset, [PAPER_TABLE5[s][algo][column] for s in paper],
                    "o", mfc="none", color=f"C{i}", ms=6, label="paper (hollow, same colour)" if i == 0 else None)
        have = [s for s in scenarios if (s, algo) in grouped]
        if not have:
            continue
        x = np.array([sizes[s] for s in have]) + offset
        for ax, key in zip(axes[0], ("tracked_targets", "success_rate"), strict=True):
            values = [np.array([r.eval[key] for r in grouped[s, algo]]) for s in have]
            mean = np.array([v.mean() for v in values])
            ci = np.array([bootstrap_ci(v) for v in values])
            err = np.abs(np.nan_to_num(ci.T - mean, nan=0.0))
            ax.errorbar(x, mean, yerr=err, marker="o", capsize=3, color=f"C{i}", label=algo, lw=1)
    for name, style in (("oracle", "kx--"), ("greedy", "k+:")):
        rows = {r["scenario"]: r for r in references if r["policy"] == name
                and r["spawn_fraction"] == PRESET_SPAWN_FRACTION}
        have = [s for s in scenarios if s in rows]
        for ax, key in zip(axes[0], ("tracked_targets", "success_rate"), strict=True):
            ax.plot([sizes[s] for s in have], [rows[s][key] for s in have], style, lw=1, label=name)
    axes[0, 1].set_ylim(-0.02, 1.02)
    for ax, label in zip(axes[0], ("average tracked targets", "success rate"), strict=True):
        _style(ax, label, label)
        ax.set_xlabel("UAVs (= targets)", fontsize=8)
        ax.set_xticks(sorted(sizes.values()))
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Figure 10: by swarm size, 100 held-out episodes per run (mean over seeds, 95% interval; "
                 "hollow: the paper's Table 5)",
                 fontsize=10)
    return save_png(fig, path)


def spawn_fraction(spawn: list[dict[str, Any]], references: list[dict[str, Any]], path: Path) -> Path | None:
    """Success against the spawn fraction on 3v3: FMASAC trained at each fraction, greedy, oracle, bound."""
    if not spawn:
        return None
    fig, axes = new_figure(1, 1, size=(6, 4))
    ax = axes[0, 0]
    fractions = np.array(SPAWN_FRACTIONS)
    for name, style in (("oracle", "s--"), ("greedy", "^:")):
        rows = {r["spawn_fraction"]: r for r in references if r["policy"] == name and r["scenario"] == "3v3"}
        ax.plot(fractions, [rows[f]["success_rate"] if f in rows else np.nan for f in fractions], style,
                color="gray", label=name)
    bound = {r["spawn_fraction"]: r["reachability_bound"] for r in references if r["scenario"] == "3v3"}
    ax.plot(fractions, [bound.get(f, np.nan) for f in fractions], "-", color="black", lw=1,
            label="reachability bound")
    x = np.array([r["spawn_fraction"] for r in spawn])
    y = np.array([r["success_rate"] for r in spawn])
    ax.scatter(x, y, color="C0", zorder=3, label="FMASAC, each seed")
    means = [(f, y[x == f].mean()) for f in fractions if (x == f).any()]
    ax.plot([f for f, _ in means], [m for _, m in means], "o-", color="C0", label="FMASAC, mean of seeds")
    _style(ax, "3v3: success on 100 held-out episodes against where episodes start", "success rate")
    ax.set_xlabel("spawn_fraction (side of the start square / map side)", fontsize=8)
    ax.set_xticks(fractions)
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=7)
    return save_png(fig, path)


def grid_figures(grouped, references, spawn, results: Path) -> list[Path]:
    scenarios = list(dict.fromkeys(s for s, _ in grouped))
    made = [
        learners_over_training(grouped, LEARNERS, scenarios, results / "figure5_learners.png",
                               "Figure 5: the four learners over training"),
        learners_over_training(grouped, ("fmasac",) + ABLATIONS, ["3v3"], results / "figure6_ablations.png",
                               "Figure 6: FMASAC and its ablations, 3v3"),
        distances_over_training(grouped, "3v3" if "3v3" in scenarios else scenarios[0],
                                results / "figure7_training.png"),
        by_scenario(grouped, references, results / "figure10_by_scenario.png"),
        spawn_fraction(spawn, references, results / "figure_spawn_fraction.png"),
    ]
    for scenario in scenarios:
        if (scenario, "fmasac") not in grouped:
            continue
        run = representative(grouped[scenario, "fmasac"])
        traces, cfg = load_traces(run), make_config(scenario)
        who = f"FMASAC {scenario}, seed {run.entry.seed} (the median seed)"
        made.append(plot_episode_distances(traces, cfg, results / f"figure8_episode_{scenario}.png",
                                           f"Figure 8: the first held-out episode, {who}"))
        made.append(plot_test_episodes(traces, cfg, results / f"figure9_test_episodes_{scenario}.png",
                                       f"Figure 9: 100 held-out episodes, {who}"))
    return [p for p in made if p is not None]
