"""Failure tolerance on 3v3: success when a UAV fails mid-episode, and when messages are lost.

    python scripts/robustness.py        # evaluates what is missing (cached), writes the table and figure

Each policy is evaluated unchanged (trained without failures) on the same 100 held-out episodes (seed
12345) with the environment's robustness options: ``failure_step`` (one UAV, the last, stops at that
step and no longer senses, tracks or talks) and ``message_loss`` (each neighbour message lost with
that probability at every step). Learned policies: the final checkpoint of each finished seed of the
rows below of ``scripts/learning_ablation.py``. Writes ``results/robustness.md`` and ``results/robustness.png``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from transfer import RESULTS, evaluate, finished_runs

FAILURE_STEPS = (0, 25, 50, 75, -1)  # -1: no failure
MESSAGE_LOSS = (0.0, 0.25, 0.5, 0.75, 1.0)
LEARNED = {"FMASAC (memory)": "individual-credit-target-memory", "MAPPO (memory)": "mappo-defaults--target-memory",
           "FMASAC (sets, memory)": "individual-credit-target-memory-sets",
           "MAPPO (sets, memory)": "mappo-defaults--target-memory-sets"}
REFERENCES = ("greedy", "tracker")


def policies():
    """label -> [(cache name, factory cfg -> policy)] over seeds."""
    from swarmtrack.policies import make_policy
    from swarmtrack.train import load_trained_policy
    from swarmtrack.train.checkpoint import latest_checkpoint

    out = {}
    for label, prefix in LEARNED.items():
        for folder in finished_runs(prefix):
            ckpt = latest_checkpoint(folder)
            out.setdefault(label, []).append((f"{folder.name}@{ckpt.name}", lambda cfg, f=folder, c=ckpt:
                                              load_trained_policy(f, deterministic=True, checkpoint=c, env=cfg)[1]))
    for ref in REFERENCES:
        out[ref] = [(ref, lambda cfg, r=ref: make_policy(r, cfg, seed=0))]
    return out


def main() -> int:
    import torch

    torch.set_num_threads(1)
    sweeps = {"failure_step": [{"failure_step": s} for s in FAILURE_STEPS],
              "message_loss": [{"message_loss": p} for p in MESSAGE_LOSS]}
    table: dict[str, dict[str, list[list[dict]]]] = {}
    for label, members in policies().items():
        for sweep, settings in sweeps.items():
            table.setdefault(label, {})[sweep] = [[evaluate(name, make, "3v3", over) for name, make in members]
                                                  for over in settings]
        print(f"evaluated {label} ({len(members)} seed(s))", file=sys.stderr)
    write_table(table)
    write_figure(table)
    return 0


def mean(results: list[dict], key: str) -> float:
    return float(np.mean([r[key] for r in results]))


def write_table(table) -> None:
    seeds = {label: len(by["failure_step"][0]) for label, by in table.items()}
    lines = ["# Failure tolerance, 3v3", "",
             "Made by `python scripts/robustness.py`. Policies trained without failures, evaluated unchanged on "
             "the same 100 held-out episodes (seed 12345) with one UAV failing at a given step (it stops and no "
             "longer senses, tracks or talks; `--set failure_step=T`) or each message between UAVs lost with "
             "probability p (`--set message_loss=p`). Success rate over all 3 UAVs (a failed UAV succeeds only "
             "if it had already tracked more than 70 steps), then distinct targets tracked (of 3); learned cells "
             "are means over seeds.", "",
             "Seeds: " + ", ".join(f"{label} {n}" for label, n in seeds.items()) + ".", ""]
    for sweep, values, name in (("failure_step", FAILURE_STEPS, "UAV 3 fails at step"),
                                ("message_loss", MESSAGE_LOSS, "message loss p")):
        cols = [("never" if v == -1 else str(v)) for v in values]
        lines += [f"| {name} | " + " | ".join(cols) + " |", "|" + "---|" * (len(cols) + 1)]
        for label, by in table.items():
            lines.append(f"| {label} | " + " | ".join(
                f"{mean(r, 'success'):.3f} / {mean(r, 'targets'):.2f}" for r in by[sweep]) + " |")
        lines.append("")
    (RESULTS / "robustness.md").write_text("\n".join(lines))
    print(f"wrote {RESULTS / 'robustness.md'}")


def write_figure(table) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4), dpi=110)
    axes = fig.subplots(1, 2, sharey=True)
    steps = [100 if s == -1 else s for s in FAILURE_STEPS]
    for label, by in table.items():
        style = "--s" if label in REFERENCES else "-o"
        axes[0].plot(steps, [mean(r, "targets") for r in by["failure_step"]], style, label=label)
        axes[1].plot(MESSAGE_LOSS, [mean(r, "targets") for r in by["message_loss"]], style, label=label)
    axes[0].set_xlabel("step at which UAV 3 fails (100: never)")
    axes[1].set_xlabel("probability that each message is lost")
    axes[0].set_ylabel("distinct targets tracked (of 3)")
    axes[0].set_title("One of three UAVs fails")
    axes[1].set_title("Messages between UAVs are lost")
    for ax in axes:
        ax.set_ylim(0, 3.05)
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7)
    fig.suptitle("3v3, 100 held-out episodes, policies trained without failures")
    fig.tight_layout()
    fig.savefig(RESULTS / "robustness.png")
    print(f"wrote {RESULTS / 'robustness.png'}")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
    sys.exit(main())
