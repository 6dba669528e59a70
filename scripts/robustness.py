"""Failure tolerance on 3v3: success when a UAV fails mid-episode, and when messages are lost.

    python scripts/robustness.py        # evaluates what is missing (cached), writes the table and figure

Each policy is evaluated unchanged (trained without failures) on the same 100 held-out episodes (seed
12345) with the environment's robustness options: ``failure_step`` (one UAV, the last, stops at that
step and no longer senses, tracks or talks) and ``message_loss`` (each neighbour message lost with
that probability at every step). Learned policies: the final checkpoint of each finished seed of the
rows below of ``scripts/learning_ablation.py``. Writes ``results/robustness.md`` and ``results/robustness.png``
from ``results/robustness.json``, the record of every evaluation (with the SHA-256 of each checkpoint), so that
they are re-made once the run folders are gone. The rows measured before the record began are carried into it
from the table, as it printed them: there, each cell is the mean over the row's seeds.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
from transfer import RESULTS, EvaluationRecord, finished_runs, reference_policy, run_entry, trained_policy

FAILURE_STEPS = (0, 25, 50, 75, -1)  # -1: no failure
MESSAGE_LOSS = (0.0, 0.25, 0.5, 0.75, 1.0)
LEARNED = {"FMASAC (memory)": "individual-credit-target-memory", "MAPPO (memory)": "mappo-defaults--target-memory",
           "FMASAC (sets, memory)": "individual-credit-target-memory-sets",
           "MAPPO (sets, memory)": "mappo-defaults--target-memory-sets"}
REFERENCES = ("greedy", "tracker")


RECORD = RESULTS / "robustness.json"
CARRIED = "as printed in results/robustness.md before the record began: the mean over the row's seeds"
SWEEPS = {"failure_step": FAILURE_STEPS, "message_loss": MESSAGE_LOSS}
TITLES = {"failure_step": "UAV 3 fails at step", "message_loss": "message loss p"}


def column(sweep: str, value) -> str:
    return "never" if sweep == "failure_step" and value == -1 else str(value)


def carried_robustness(table: Path) -> dict[str, dict]:
    """The learned rows of a robustness.md made before the record began, one entry per row and setting: its
    success and targets (means over seeds) as printed, and how many seeds they are over. References are not
    carried: they are measured again."""
    if not table.exists():
        return {}
    text = table.read_text()
    line = text.split("Seeds: ", 1)[1].split(".\n", 1)[0]  # "FMASAC (sets, memory) 1, greedy 1": no digit in a label
    seeds = {label.strip(", "): int(n) for label, n in re.findall(r"(\D+) (\d+)", line)}
    entries = {}
    for sweep, values in SWEEPS.items():
        block = next(b for b in text.split("\n\n") if b.startswith(f"| {TITLES[sweep]} |"))
        for line in block.splitlines()[2:]:
            label, *cells = (c.strip() for c in line.strip("|").split("|"))
            if label not in LEARNED:
                continue
            for value, cell in zip(values, cells, strict=True):
                success, targets = (float(x) for x in cell.split(" / "))
                entries[f"{label} (carried) on 3v3 {sweep}={value}"] = {
                    "label": label, "sweep": sweep, "value": value, "success": success, "targets": targets,
                    "seeds": seeds[label], "carried": CARRIED}
    return entries


def measure_all(record: EvaluationRecord) -> None:
    """Every finished seed of the learned rows and every reference, on every setting the record lacks."""
    members = {label: [(run_entry(f, label), trained_policy(f)) for f in finished_runs(prefix)]
               for label, prefix in LEARNED.items()}
    members.update({ref: [({"label": ref}, reference_policy(ref))] for ref in REFERENCES})
    for label, found in members.items():
        for entry, make in found:
            for sweep, values in SWEEPS.items():
                for value in values:
                    record.measure(f"{entry.get('run', label)} on 3v3 {sweep}={value}",
                                   {**entry, "sweep": sweep, "value": value}, make, "3v3", {sweep: value})


def robustness_rows(entries: dict[str, dict]) -> dict[str, dict[str, list[list[dict]]]]:
    """label -> sweep -> per setting, the entries its cell is the mean of: a row's measured seeds, or, for
    a row with none measured, its carried means."""
    table = {}
    for label in (*LEARNED, *REFERENCES):
        mine = [e for e in entries.values() if e["label"] == label]
        measured = [e for e in mine if "carried" not in e]
        if chosen := measured or mine:
            table[label] = {sweep: [sorted((e for e in chosen if e["sweep"] == sweep and e["value"] == value),
                                           key=lambda e: e.get("seed", 0)) for value in values]
                            for sweep, values in SWEEPS.items()}
    return table


def seed_count(cells: list[dict]) -> int:
    return cells[0]["seeds"] if "carried" in cells[0] else len(cells)


def main() -> int:
    import torch

    torch.set_num_threads(1)
    record = EvaluationRecord(RECORD, carried=lambda: carried_robustness(RESULTS / "robustness.md"))
    measure_all(record)
    table = robustness_rows(record.entries)
    write_table(table)
    write_figure(table)
    return 0


def mean(results: list[dict], key: str) -> float:
    return float(np.mean([r[key] for r in results]))


def write_table(table) -> None:
    from swarmtrack.io import atomic_write_bytes

    seeds = {label: seed_count(by["failure_step"][0]) for label, by in table.items()}
    lines = ["# Failure tolerance, 3v3", "",
             "Made by `python scripts/robustness.py`. Policies trained without failures, evaluated unchanged on "
             "the same 100 held-out episodes (seed 12345) with one UAV failing at a given step (it stops and no "
             "longer senses, tracks or talks; `--set failure_step=T`) or each message between UAVs lost with "
             "probability p (`--set message_loss=p`). Success rate over all 3 UAVs (a failed UAV succeeds only "
             "if it had already tracked more than 70 steps), then distinct targets tracked (of 3); learned cells "
             "are means over seeds.", "",
             "Seeds: " + ", ".join(f"{label} {n}" for label, n in seeds.items()) + ".", ""]
    for sweep, values in SWEEPS.items():
        cols = [column(sweep, v) for v in values]
        lines += [f"| {TITLES[sweep]} | " + " | ".join(cols) + " |", "|" + "---|" * (len(cols) + 1)]
        for label, by in table.items():
            lines.append(f"| {label} | " + " | ".join(
                f"{mean(r, 'success'):.3f} / {mean(r, 'targets'):.2f}" for r in by[sweep]) + " |")
        lines.append("")
    atomic_write_bytes(RESULTS / "robustness.md", "\n".join(lines).encode())
    print(f"wrote {RESULTS / 'robustness.md'}")


def write_figure(table) -> None:
    """Success (top) and distinct targets (bottom) against the failure step and the message-loss probability."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 7), dpi=110)
    axes = fig.subplots(2, 2, sharex="col", sharey="row")
    x = {"failure_step": [100 if s == -1 else s for s in FAILURE_STEPS], "message_loss": list(MESSAGE_LOSS)}
    for label, by in table.items():
        style = "--s" if label in REFERENCES else "-o"
        for row, key in enumerate(("success", "targets")):
            for col, sweep in enumerate(SWEEPS):
                axes[row, col].plot(x[sweep], [mean(r, key) for r in by[sweep]], style, label=label)
    axes[1, 0].set_xlabel("step at which UAV 3 fails (100: never)")
    axes[1, 1].set_xlabel("probability that each message is lost")
    axes[0, 0].set_ylabel("success rate (of 3 UAVs)")
    axes[1, 0].set_ylabel("distinct targets tracked (of 3)")
    axes[0, 0].set_title("One of three UAVs fails")
    axes[0, 1].set_title("Messages between UAVs are lost")
    for ax in axes[0]:
        ax.set_ylim(0, 1.02)
    for ax in axes[1]:
        ax.set_ylim(0, 3.05)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    axes[0, 1].legend(fontsize=7)
    fig.suptitle("3v3, 100 held-out episodes, policies trained without failures")
    fig.tight_layout()
    fig.savefig(RESULTS / "robustness.png")
    print(f"wrote {RESULTS / 'robustness.png'}")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
    sys.exit(main())
