"""Failure tolerance on 3v3 and 10v10: success when UAVs fail mid-episode, and when messages are lost.

    python scripts/robustness.py        # evaluates what the record lacks, writes the tables and figures

Each policy is evaluated unchanged (trained without failures) on the same 100 held-out episodes (seed
12345) with the environment's robustness options: ``failure_step`` (a third of the swarm, the last UAVs
(1 of 3, 3 of 10: ``failed_uavs``), stop at that step and no longer sense, track or talk) and
``message_loss`` (each neighbour message lost with that probability at every step). Learned policies on
3v3: the final checkpoint of each finished seed of the rows below of ``scripts/learning_ablation.py``; on
10v10: the exported policies of ``pretrained/``, trained on 10v10 and trained on 3v3. Writes
``results/robustness.md``, ``results/robustness.png`` (3v3) and ``results/robustness_10v10.png`` from
``results/robustness.json``, the record of every evaluation (with the SHA-256 of each checkpoint), so that
they are re-made once the run folders are gone. The 3v3 rows measured before the record began are carried
into it from the table, as it printed them: there, each cell is the mean over the row's seeds.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
from transfer import PRETRAINED, RESULTS, EvaluationRecord, finished_runs, reference_policy, run_entry, trained_policy

FAILURE_STEPS = (0, 25, 50, 75, -1)  # -1: no failure
MESSAGE_LOSS = (0.0, 0.25, 0.5, 0.75, 1.0)
LEARNED = {"FMASAC (memory)": "individual-credit-target-memory", "MAPPO (memory)": "mappo-defaults--target-memory",
           "FMASAC (sets, memory)": "individual-credit-target-memory-sets",
           "MAPPO (sets, memory)": "mappo-defaults--target-memory-sets"}
# 10v10: the exported policy trained on the size (the median of its seeds) and the 3v3 one acting zero-shot
LEARNED_10V10 = {"FMASAC trained on 10v10 without the collision penalty (pretrained, median seed)":
                 "fmasac_10v10_nocollision", "FMASAC trained on 3v3 (pretrained), zero-shot": "fmasac_3v3_defaults"}
REFERENCES = ("greedy", "tracker")
FAILED = {"3v3": 1, "10v10": 3}  # UAVs that fail: a third of the swarm


RECORD = RESULTS / "robustness.json"
CARRIED = "as printed in results/robustness.md before the record began: the mean over the row's seeds"
SWEEPS = {"failure_step": FAILURE_STEPS, "message_loss": MESSAGE_LOSS}
TITLES = {"failure_step": "UAV 3 fails at step", "message_loss": "message loss p"}


def title(sweep: str, scenario: str) -> str:
    """A sweep's table header on a scenario: "UAV 3 fails at step", "UAVs 8-10 fail at step"."""
    n, k = int(scenario.split("v")[0]), FAILED[scenario]
    if sweep == "failure_step" and k > 1:
        return f"UAVs {n - k + 1}-{n} fail at step"
    return TITLES[sweep]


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
                    "label": label, "scenario": "3v3", "sweep": sweep, "value": value, "success": success,
                    "targets": targets, "seeds": seeds[label], "carried": CARRIED}
    return entries


def overrides(scenario: str, sweep: str, value) -> dict:
    """The environment settings of one point of a sweep (a failure needs the count of UAVs that fail)."""
    failing = sweep == "failure_step" and value >= 0 and FAILED[scenario] > 1
    return {sweep: value, **({"failed_uavs": FAILED[scenario]} if failing else {})}


def measure_all(record: EvaluationRecord) -> None:
    """Every finished seed of the learned rows and every reference, on every setting the record lacks."""
    members = {"3v3": {label: [(run_entry(f, label), trained_policy(f)) for f in finished_runs(prefix)]
                       for label, prefix in LEARNED.items()},
               "10v10": {label: [(run_entry(PRETRAINED / name, label), trained_policy(PRETRAINED / name))]
                         for label, name in LEARNED_10V10.items()}}
    for scenario, found in members.items():
        found.update({ref: [({"label": ref}, reference_policy(ref))] for ref in REFERENCES})
        for label, policies in found.items():
            for entry, make in policies:
                for sweep, values in SWEEPS.items():
                    for value in values:
                        record.measure(f"{entry.get('run', label)} on {scenario} {sweep}={value}",
                                       {**entry, "scenario": scenario, "sweep": sweep, "value": value}, make,
                                       scenario, overrides(scenario, sweep, value))


def robustness_rows(entries: dict[str, dict], scenario: str = "3v3") -> dict[str, dict[str, list[list[dict]]]]:
    """label -> sweep -> per setting, the entries its cell is the mean of, on one scenario: a row's measured
    seeds, or, for a row with none measured, its carried means."""
    table = {}
    for label in (*(LEARNED if scenario == "3v3" else LEARNED_10V10), *REFERENCES):
        mine = [e for e in entries.values() if e["label"] == label and e["scenario"] == scenario]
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
    tables = {scenario: robustness_rows(record.entries, scenario) for scenario in FAILED}
    write_table(tables)
    for scenario, table in tables.items():
        write_figure(table, scenario)
    return 0


def mean(results: list[dict], key: str) -> float:
    return float(np.mean([r[key] for r in results]))


def write_table(tables: dict[str, dict]) -> None:
    """results/robustness.md: per scenario, one table per sweep, a row per policy."""
    from swarmtrack.io import atomic_write_bytes

    lines = ["# Failure tolerance", "",
             "Made by `python scripts/robustness.py` from `results/robustness.json`. Policies trained without "
             "failures, evaluated unchanged on the same 100 held-out episodes (seed 12345) with a third of the "
             "UAVs (1 of 3, 3 of 10) failing at a given step (they stop and no longer sense, track or talk; "
             "`--set failure_step=T failed_uavs=k`) or each message between UAVs lost with probability p "
             "(`--set message_loss=p`). Success rate over all n UAVs (a failed UAV succeeds only if it had "
             "already tracked more than 70 steps), then distinct targets tracked (of m); learned cells are "
             "means over seeds.", ""]
    for scenario, table in tables.items():
        seeds = {label: seed_count(by["failure_step"][0]) for label, by in table.items()}
        if scenario != "3v3":
            lines += [f"## {scenario}", ""]
        lines += ["Seeds: " + ", ".join(f"{label} {n}" for label, n in seeds.items()) + ".", ""]
        for sweep, values in SWEEPS.items():
            cols = [column(sweep, v) for v in values]
            lines += [f"| {title(sweep, scenario)} | " + " | ".join(cols) + " |", "|" + "---|" * (len(cols) + 1)]
            for label, by in table.items():
                lines.append(f"| {label} | " + " | ".join(
                    f"{mean(r, 'success'):.3f} / {mean(r, 'targets'):.2f}" for r in by[sweep]) + " |")
            lines.append("")
    atomic_write_bytes(RESULTS / "robustness.md", "\n".join(lines).encode())
    print(f"wrote {RESULTS / 'robustness.md'}")


def write_figure(table, scenario: str) -> None:
    """Success (top) and distinct targets (bottom) against the failure step and the message-loss probability."""
    from matplotlib.figure import Figure

    n, m = (int(x) for x in scenario.split("v"))
    fig = Figure(figsize=(10, 7), dpi=110)
    axes = fig.subplots(2, 2, sharex="col", sharey="row")
    x = {"failure_step": [100 if s == -1 else s for s in FAILURE_STEPS], "message_loss": list(MESSAGE_LOSS)}
    for label, by in table.items():
        style = "--s" if label in REFERENCES else "-o"
        for row, key in enumerate(("success", "targets")):
            for col, sweep in enumerate(SWEEPS):
                axes[row, col].plot(x[sweep], [mean(r, key) for r in by[sweep]], style, label=label)
    failing = title("failure_step", scenario).removesuffix(" at step")
    axes[1, 0].set_xlabel(f"step at which {failing} (100: never)")
    axes[1, 1].set_xlabel("probability that each message is lost")
    axes[0, 0].set_ylabel(f"success rate (of {n} UAVs)")
    axes[1, 0].set_ylabel(f"distinct targets tracked (of {m})")
    axes[0, 0].set_title(f"{FAILED[scenario]} of {n} UAVs fail{'s' if FAILED[scenario] == 1 else ''}")
    axes[0, 1].set_title("Messages between UAVs are lost")
    for ax in axes[0]:
        ax.set_ylim(0, 1.02)
    for ax in axes[1]:
        ax.set_ylim(0, m + 0.05)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8)  # below the panels, hiding no line
    fig.suptitle(f"{scenario}, 100 held-out episodes, policies trained without failures")
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    dest = RESULTS / ("robustness.png" if scenario == "3v3" else f"robustness_{scenario}.png")
    fig.savefig(dest)
    print(f"wrote {dest}")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
    from swarmtrack.errors import exit_status

    sys.exit(exit_status(main, "robustness.py"))
