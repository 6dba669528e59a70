"""Figures made from run folders and evaluations: learning curves over training (the paper's figures
5-7 style), one test episode's distances (figure 8) and violins over many test episodes (figure 9)."""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import SwarmtrackError
from ..io import atomic_write_with
from ..layout import METRICS_FILE


def read_metrics(run_dir: str | os.PathLike) -> dict[str, np.ndarray]:
    """metrics.csv as columns of floats (empty cells are NaN)."""
    with open(Path(run_dir) / METRICS_FILE, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SwarmtrackError(f"{run_dir}/metrics.csv has no rows yet")
    return {k: np.array([float(r[k]) if r[k] not in ("", None) else np.nan for r in rows]) for k in rows[0]}


def plot_learning_curves(run_dirs: Sequence[str | os.PathLike], path: str | os.PathLike, title: str,
                         references: dict[str, float] | None = None, mean_of: Sequence[str] | None = None,
                         mean_label: str = "mean") -> Path:
    """Success rate, return and distances over training, one line per run plus the mean of the runs
    named in ``mean_of`` (default: all of them, when there are several).

    ``references`` draws horizontal lines on the success panel (e.g. greedy, oracle, the bound).
    """
    runs = [(Path(d).name, read_metrics(d)) for d in run_dirs]
    panels = [("success_rate", "success rate: held-out greedy (solid), training (dotted)"),
              ("mean_return", "team return (kappa = 0)"),
              ("mean_uav_target_distance", "UAV-nearest-target distance (m)"), ("alpha", "temperature alpha")]
    fig, axes = new_figure(1, len(panels), size=(13, 3.8))
    axes = axes[0]
    for ax, (key, label) in zip(axes, panels, strict=True):
        for i, (name, m) in enumerate(runs):
            line = ax.plot(m["env_steps"] / 1e3, m[key], lw=1.2, alpha=0.8, label=name, color=f"C{i}")
            if key == "success_rate":  # the paper's training success (stochastic, 80-episode window)
                ax.plot(m["env_steps"] / 1e3, m["train_success_rate"], lw=1, ls=":", color=line[0].get_color())
        group = [m for name, m in runs if mean_of is None or name in mean_of]
        if len(group) > 1:
            steps = min(len(m["env_steps"]) for m in group)
            mean = np.nanmean([m[key][:steps] for m in group], axis=0)
            ax.plot(group[0]["env_steps"][:steps] / 1e3, mean, color="black", lw=2, label=mean_label)
        if key == "success_rate":
            for ref, value in (references or {}).items():
                ax.axhline(value, ls="--", lw=1, color="gray")
                ax.text(0, value, f" {ref}", va="bottom", fontsize=7, color="dimgray")
            ax.set_ylim(-0.02, 1.02)
        if key == "mean_uav_target_distance":
            ax.axhline(200, ls=":", color="green", lw=1)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("environment steps (thousands)", fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    axes[0].legend(fontsize=7, loc="upper left")
    fig.suptitle(title, fontsize=10)
    return save_png(fig, path)


def new_figure(rows: int, cols: int, size: tuple[float, float]):
    """A matplotlib Figure with no GUI backend (safe in workers and on servers), and its axes as a 2-D array."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=120)
    return fig, np.atleast_2d(np.asarray(fig.subplots(rows, cols, squeeze=False)))


def save_png(fig, path: str | os.PathLike) -> Path:
    fig.tight_layout()
    return atomic_write_with(path, lambda tmp: fig.savefig(tmp, format="png"))


def range_marks(cfg) -> dict[str, tuple[float, str]]:
    """The distances the paper's figures 7-9 mark, with their labels: sensing, safe, communication."""
    return {"sensing": (cfg.obs_range, f"sensing {cfg.obs_range:.0f} m"),
            "safe": (cfg.safe_distance, f"safe {cfg.safe_distance:.0f} m"),
            "communication": (cfg.comm_range, f"communication {cfg.comm_range:.0f} m")}


def range_lines(ax, lines) -> None:
    for value, text in lines:
        ax.axhline(value, ls="--", lw=1, color="gray")
        ax.text(0, value, f" {text}", va="bottom", fontsize=7, color="dimgray")


def plot_episode_distances(traces: dict[str, np.ndarray], cfg, path: str | os.PathLike, title: str,
                           episode: int = 0) -> Path:
    """Figure 8: each UAV's distance to its nearest target and to its nearest UAV over one test episode.

    ``traces`` holds ``nearest_target_distance`` and ``nearest_uav_distance`` as [T, B, n]."""
    fig, axes = new_figure(1, 2, size=(11, 3.8))
    t = np.arange(1, traces["nearest_target_distance"].shape[0] + 1)
    marks = range_marks(cfg)
    for key, ax, label, lines in (
            ("nearest_target_distance", axes[0, 0], "(a) UAV to nearest target (m)", [marks["sensing"]]),
            ("nearest_uav_distance", axes[0, 1], "(b) UAV to nearest UAV (m)",
             [marks["safe"], marks["communication"]])):
        d = traces[key][:, episode]
        for i in range(d.shape[1]):
            ax.plot(t, d[:, i], lw=1, label=f"uav_{i}")
        range_lines(ax, lines)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("step", fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    if d.shape[1] <= 10:
        axes[0, 0].legend(fontsize=6, ncol=2)
    fig.suptitle(title, fontsize=10)
    return save_png(fig, path)


def plot_test_episodes(traces: dict[str, np.ndarray], cfg, path: str | os.PathLike, title: str) -> Path:
    """Figure 9: violins over all steps of all test episodes of each UAV's distance to its nearest target
    and to its nearest UAV, and each UAV's success rate (more than success_steps tracking steps)."""
    near_target, near_uav = traces["nearest_target_distance"], traces["nearest_uav_distance"]
    n = near_target.shape[2]
    success = (traces["uav_tracking_steps"] > cfg.success_steps).mean(axis=0)
    fig, axes = new_figure(1, 3, size=(min(18.0, 9 + 0.9 * n), 4.0))
    positions = np.arange(n)
    marks = range_marks(cfg)
    for ax, d, label, lines in ((axes[0, 0], near_target, "(a) UAV to nearest target (m)", [marks["sensing"]]),
                                (axes[0, 1], near_uav, "(b) UAV to nearest UAV (m)", [marks["communication"]])):
        columns = [d[:, :, i].ravel() for i in range(n)]
        columns = [c[np.isfinite(c)] for c in columns]
        if all(c.size for c in columns):
            ax.violinplot(columns, positions=positions, showmedians=True, widths=0.8)
        range_lines(ax, lines)
        ax.set_title(label, fontsize=9)
    axes[0, 2].bar(positions, success, color="C2")
    axes[0, 2].set_ylim(0, 1.02)
    axes[0, 2].set_title(f"(c) success rate per UAV (> {cfg.success_steps} tracking steps)", fontsize=9)
    for ax in axes[0]:
        ax.set_xticks(positions, [f"uav_{i}" for i in range(n)], fontsize=7, rotation=45 if n > 5 else 0)
        ax.grid(alpha=0.3, axis="y")
        ax.tick_params(labelsize=7)
    episodes = near_target.shape[1]
    fig.suptitle(f"{title} ({episodes} episodes; mean success {success.mean():.3f})", fontsize=10)
    return save_png(fig, path)
