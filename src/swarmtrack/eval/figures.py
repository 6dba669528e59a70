"""Figures made from run folders: learning curves over training (the paper's figures 5-7 style)."""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..io import atomic_write_with


def read_metrics(run_dir: str | os.PathLike) -> dict[str, np.ndarray]:
    """metrics.csv as columns of floats (empty cells are NaN)."""
    with open(Path(run_dir) / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{run_dir}/metrics.csv has no rows yet")
    return {k: np.array([float(r[k]) if r[k] not in ("", None) else np.nan for r in rows]) for k in rows[0]}


def plot_learning_curves(run_dirs: Sequence[str | os.PathLike], path: str | os.PathLike, title: str,
                         references: dict[str, float] | None = None, mean_of: Sequence[str] | None = None,
                         mean_label: str = "mean") -> Path:
    """Success rate, return and distances over training, one line per run plus the mean of the runs
    named in ``mean_of`` (default: all of them, when there are several).

    ``references`` draws horizontal lines on the success panel (e.g. greedy, oracle, the bound).
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    runs = [(Path(d).name, read_metrics(d)) for d in run_dirs]
    fig = Figure(figsize=(13, 3.8), dpi=120)
    panels = [("success_rate", "success rate: held-out greedy (solid), training (dotted)"),
              ("mean_return", "team return (kappa = 0)"),
              ("mean_uav_target_distance", "UAV-nearest-target distance (m)"), ("alpha", "temperature alpha")]
    axes = fig.subplots(1, len(panels))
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
    fig.tight_layout()
    return atomic_write_with(path, lambda tmp: fig.savefig(tmp, format="png"))
