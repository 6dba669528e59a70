"""BenchMARL's learners on swarmtrack's 3v3, beside swarmtrack's own, on the same held-out episodes.

    pip install torch==2.13.0 -e ".[benchmarl]"
    python scripts/benchmarl_compare.py train [--algos mappo qmix] [--seeds 0 1 2] [--frames 1005000]
                                              [--credit team|individual] [--features raw|learner]
    python scripts/benchmarl_compare.py table

``train`` runs ``examples/benchmarl_task.py`` (the batched route, BenchMARL's own default settings and
MLP networks, one torch thread) for each learner and seed that has no result yet, continuing from the
run's newest checkpoint where a stopped sweep left one, and writes
``runs/benchmarl/<algo>_3v3_<frames>[_individual][_learnerfeatures]_seed<k>/held_out.json``: the trained policy's most
likely action on the 100 held-out 3v3 episodes (seed 12345), the frames, the wall time, and the
versions, commit and machine.
``table`` first adds every ``held_out.json`` on disk to ``results/benchmarl_compare.json``, which is kept
in the repository, so that the table outlives the run folders (rows whose folders were gone before
that record began are carried at the precision the table printed them, and say so). It then writes
``results/benchmarl_compare.md`` from that record, beside swarmtrack's learners at
the same budget, 300,000 or 1,005,000 steps (``results/learning_ablation.csv``: today's defaults;
MAPPO with the team reward and fixed slots, the setting closest to what BenchMARL gets by default; and
MAPPO with fixed slots on the inputs and credit that ``--credit individual --features learner`` give
BenchMARL;
``results/table5.csv``: the paper's settings) and the reference policies (``results/heuristics.csv``),
all on the same episodes. Nothing in the table is typed by hand.
"""

from __future__ import annotations

import argparse
import csv
import importlib
import json
import re
import sys
import time
from importlib.metadata import version
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "runs" / "benchmarl"
RESULTS = ROOT / "results"
RECORD = RESULTS / "benchmarl_compare.json"
TABLE = RESULTS / "benchmarl_compare.md"
FRAMES = 1_005_000  # the paper's budget, as for swarmtrack's runs
# swarmtrack's rows: (label, learning_ablation.csv variant) at the full budget
OURS = (("swarmtrack FMASAC, defaults", "+ individual credit, target memory, sets"),
        ("swarmtrack MAPPO, defaults", "mappo defaults + target memory, sets"),
        ("swarmtrack MAPPO, team reward, body frame, fixed slots, no memory", "mappo + body, 64 episodes/rollout"),
        ("swarmtrack MAPPO, own share, body frame, target memory, fixed slots", "mappo defaults + target memory"),
        ("swarmtrack MASAC, defaults", "masac defaults"))
PAPER = (("swarmtrack FMASAC, paper's settings", "fmasac"), ("swarmtrack MAPPO, paper's settings", "mappo"))
REFERENCES = ("random", "greedy", "tracker", "oracle")
# FMASAC is in the README's results table above this one; the team-reward MAPPO row is in the .md file
README_LEAVES_OUT = (OURS[0][0], OURS[2][0])
README_SEEDS = 3  # the README shows a budget once a BenchMARL row has this many seeds there (the md shows all)


def example():
    """examples/benchmarl_task.py, imported by its own name (BenchMARL pickles the task class by it)."""
    sys.path.insert(0, str(ROOT / "examples"))  # the examples are scripts, not a package
    return importlib.import_module("benchmarl_task")


def run_name(algo: str, frames: int, credit: str, features: str, seed: int) -> str:
    return (f"{algo}_3v3_{frames}{'' if credit == 'team' else '_' + credit}"
            f"{'' if features == 'raw' else '_' + features + 'features'}_seed{seed}")


def train(algos: list[str], seeds: list[int], frames: int, credit: str, features: str, extra: list[str]) -> None:
    from swarmtrack.io import atomic_write_json, provenance

    task = example()
    for seed in seeds:  # seed-major, so a stopped sweep still fills every row
        for algo in algos:
            out = RUNS / run_name(algo, frames, credit, features, seed)
            if (out / "held_out.json").exists():
                continue
            made_by = provenance()  # the code as the run starts (or resumes), not as it ends
            start = time.perf_counter()
            result = task.main(["--algo", algo, "--seed", str(seed), "--frames", str(frames), "--out", str(out),
                                "--credit", credit, "--features", features, "--resume", *extra])
            # "frames" is the budget asked for, as in the folder's name; BenchMARL collects whole batches past it
            record = {"algo": algo, "seed": seed, "credit": credit, "features": features, "extra": extra, **result,
                      "frames": frames, "frames_collected": result["frames"],
                      "wall_s": time.perf_counter() - start + result["train_s_before"],
                      "versions": {k: version(k) for k in ("benchmarl", "torchrl", "tensordict", "torch")},
                      "provenance": made_by}
            atomic_write_json(out / "held_out.json", record)
            print(f"{algo} seed {seed}: success {result['success_rate']:.3f} in {record['wall_s'] / 60:.0f} min")


def kind_of(label: str) -> tuple[str, str, str]:
    """(algo, credit, features) of a BenchMARL row's label, as ``rows_at`` writes it."""
    return (label.split()[1].lower(), "individual" if "own share" in label else "team",
            "learner" if "swarmtrack's features" in label else "raw")


def carried_rows(table: str) -> dict[str, dict]:
    """The BenchMARL rows of a table written before ``RECORD`` began, at the precision it printed them."""
    where = table.rstrip().splitlines()[-1]
    versions, commits, machine = where.removeprefix("BenchMARL runs: ").rstrip(".").split("; ")[:3]
    provenance = {"versions": dict(v.split(" ") for v in versions.split(", ")),
                  "commits": commits.split(" ", 2)[2].split(", "), "machine": machine.split(", one torch")[0]}
    carried = {}
    for line in table.splitlines():
        if not line.startswith("| BenchMARL"):
            continue
        label, seeds, success, targets, returns, note = (c.strip() for c in line.strip("|").split(" | "))
        each = success.split("(")[1].rstrip(")").split() if "(" in success else [success]
        algo, credit, features = kind_of(label)
        carried[f"{label}, {note.split(';')[0]}, seeds {seeds} (carried as printed)"] = {
            "algo": algo, "credit": credit, "features": features, "frames": int(note.split()[0].replace(",", "")),
            "seeds": [int(k) for k in seeds.split()], "success": [float(x) for x in each],
            "tracked_targets": float(targets), "mean_return": float(returns),
            "minutes": int(note.split("; ")[-1].split()[0]), "provenance": provenance}
    return carried


def with_budget(name: str, run: dict) -> dict:
    """A run's result with "frames" the budget it was asked for (the number in its folder's name): results
    written before "frames_collected" existed hold the frames BenchMARL collected there instead."""
    if "frames_collected" in run:
        return run
    from swarmtrack.errors import SwarmtrackError

    budget = re.search(r"_3v3_(\d+)(?:_|$)", name)  # run_name's layout
    if budget is None:
        raise SwarmtrackError(f"{RUNS / name}: the folder's name gives no frame budget (run_name's "
                              "<algo>_3v3_<frames>_...)")
    return {**run, "frames": int(budget.group(1)), "frames_collected": run["frames"]}


def updated_record() -> dict:
    """``RECORD`` with every finished run on disk added (a run folder's own file wins over the record)."""
    from swarmtrack.io import atomic_write_json, read_json

    if RECORD.exists():
        record = read_json(RECORD)
    else:
        record = {"runs": {}, "carried": carried_rows(TABLE.read_text()) if TABLE.exists() else {}}
    on_disk = {p.parent.name: with_budget(p.parent.name, json.loads(p.read_text()))
               for p in sorted(RUNS.glob("*/held_out.json"))}
    if any(record["runs"].get(name) != run for name, run in on_disk.items()) or not RECORD.exists():
        record["runs"].update(on_disk)
        atomic_write_json(RECORD, {"runs": dict(sorted(record["runs"].items())), "carried": record["carried"]})
    return record


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def row(label: str, seeds: list[int], success: list[float], targets: list[float], returns: list[float],
        note: str) -> dict:
    return {"label": label, "seeds": seeds, "success": success, "targets": targets, "returns": returns,
            "note": note}


def markdown(r: dict, notes: bool = True) -> str:
    each = f" ({' '.join(f'{s:.3f}' for s in r['success'])})" if len(r["success"]) > 1 else ""
    cells = [r["label"], " ".join(map(str, r["seeds"])), f"{np.mean(r['success']):.3f}{each}",
             f"{np.mean(r['targets']):.2f}", f"{np.mean(r['returns']):.1f}"] + ([r["note"]] if notes else [])
    return "| " + " | ".join(cells) + " |"


def rows_at(budget: int, record: dict, ablation: list[dict[str, str]]) -> list[dict]:
    """BenchMARL's learners and swarmtrack's at one budget (learning_ablation's milestones)."""
    out = []
    def kind(r: dict) -> tuple[str, str, str]:
        return r["algo"], r.get("credit", "team"), r.get("features", "raw")

    runs = [r for r in record["runs"].values() if r["frames"] == budget]
    carried = [c for c in record["carried"].values() if c["frames"] == budget]
    for algo, credit, features in sorted({kind(r) for r in runs + carried},
                                         key=lambda k: (k[0], k[1] != "team", k[2] != "raw")):
        mine = sorted((r for r in runs if kind(r) == (algo, credit, features)), key=lambda r: r["seed"])
        reward = "team reward" if credit == "team" else "each UAV on its own share of the reward"
        inputs = ("the observation as given (world frame)" if features == "raw" else
                  "swarmtrack's input features (body frame, target memory)")
        label = "".join([f"BenchMARL {algo.upper()} (its defaults, MLP", "" if credit == "team" else ", own share",
                         "" if features == "raw" else ", swarmtrack's features", ")"])
        about = f"{budget:,} frames; {reward}, {inputs}; "
        for c in carried:  # a carried row gives way once every one of its seeds has a run of its own
            if kind(c) == (algo, credit, features) and not set(c["seeds"]) <= {r["seed"] for r in mine}:
                out.append(row(label, c["seeds"], c["success"], [c["tracked_targets"]], [c["mean_return"]],
                               about + f"{c['minutes']} min a run; carried from an earlier table as printed"))
        if mine:
            out.append(row(label, [r["seed"] for r in mine], [r["success_rate"] for r in mine],
                           [r["tracked_targets"] for r in mine], [r["mean_return"] for r in mine],
                           about + f"{np.mean([r['wall_s'] for r in mine]) / 60:.0f} min a run"))
    for label, variant in OURS:
        mine = [r for r in ablation if r["variant"] == variant and r["milestone"] == str(budget)]
        if mine:  # a row not run to this budget is left out
            out.append(row(label, [int(r["seed"]) for r in mine], [float(r["success"]) for r in mine],
                           [float(r["tracked_targets"]) for r in mine], [float(r["return"]) for r in mine],
                           f"{budget:,} steps (results/learning_ablation.csv)"))
    return out


def table() -> Path:
    from swarmtrack.io import atomic_write_bytes, replace_marked_block

    header = ["| policy | seeds | success | targets tracked (of 3) | return | notes |", "|---|---|---|---|---|---|"]
    lines = ["# BenchMARL's learners beside swarmtrack's, 3v3", "",
             "Made by `python scripts/benchmarl_compare.py table`. Every row is scored on the same 100 held-out "
             "3v3 episodes (seed 12345) with the policy's most likely action; a learned row is the mean over "
             "seeds, then each seed.", "", *header]
    record = updated_record()
    ablation = read_csv(RESULTS / "learning_ablation.csv")
    learned = {budget: rows_at(budget, record, ablation) for budget in (300_000, FRAMES)}
    lines += [markdown(r) for rs in learned.values() for r in rs]
    grid = {r["algo"]: r for r in read_csv(RESULTS / "table5.csv") if r["scenario"] == "3v3"}
    for label, algo in PAPER:
        r = grid[algo]
        lines.append(markdown(row(label, [int(s) for s in r["seed_list"].split()], [float(r["success_rate"])],
                                  [float(r["tracked_targets"])], [float(r["mean_return"])],
                                  f"team reward, world frame; {int(r['env_steps']):,} steps (results/table5.csv)")))
    heuristics = {r["policy"]: r for r in read_csv(RESULTS / "heuristics.csv") if r["scenario"] == "3v3"}
    references = [row(name, [], [float(heuristics[name]["success_rate"])],
                      [float(heuristics[name]["tracked_targets"])], [float(heuristics[name]["mean_return"])],
                      "no training") for name in REFERENCES]
    lines += [markdown(r) for r in references]
    made = [(r["versions"], r["provenance"]["machine"]) for r in record["runs"].values()]
    made += [(c["provenance"]["versions"], c["provenance"]["machine"]) for c in record["carried"].values()]
    if made:
        commits = sorted({r["provenance"]["commit"][:7] + "-dirty" * r["provenance"]["commit"].endswith("-dirty")
                          for r in record["runs"].values()}
                         | {k for c in record["carried"].values() for k in c["provenance"]["commits"]})
        versions, machine = made[0]
        if isinstance(machine, dict):
            machine = f"{machine['cpu']}, {machine['cores']} cores"
        where = (f"BenchMARL runs: {', '.join(f'{k} {v}' for k, v in versions.items())}; "
                 f"swarmtrack commit{'s' * (len(commits) > 1)} {', '.join(commits)}; {machine}, "
                 "one torch thread a run")
    else:
        where = "No BenchMARL run has finished yet (`python scripts/benchmarl_compare.py train`)."
    lines += ["", where + "."]
    dest = TABLE
    atomic_write_bytes(dest, ("\n".join(lines) + "\n").encode())
    # the README's short version: the largest budget at which a BenchMARL row has its seeds, and the tracker
    reached = [b for b, rs in learned.items()
               if any(r["label"].startswith("BenchMARL") and len(r["seeds"]) >= README_SEEDS for r in rs)]
    if reached:
        readme = [markdown(r, notes=False) for r in learned[max(reached)] if r["label"] not in README_LEAVES_OUT]
        block = "\n".join([f"3v3 at {max(reached):,} steps, the same 100 held-out episodes (made by "
                           "`python scripts/benchmarl_compare.py table`; versions, commit, machine and more rows in "
                           "[results/benchmarl_compare.md](results/benchmarl_compare.md)):", "",
                           header[0].rsplit(" notes |", 1)[0], "|---|---|---|---|---|", *readme,
                           markdown(references[REFERENCES.index("tracker")], notes=False)])
        if replace_marked_block(ROOT / "README.md", "benchmarl", block):
            print(f"updated the BenchMARL table in {ROOT / 'README.md'}")
    return dest


def main() -> None:
    from swarmtrack.env.core import CREDITS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("train")
    p.add_argument("--algos", nargs="+", default=["mappo", "qmix"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--frames", type=int, default=FRAMES, help="1,005,000 (the paper's budget) or 300,000")
    p.add_argument("--credit", default="team", choices=CREDITS,
                   help="train each UAV on the team reward (BenchMARL's usual) or on its own share (swarmtrack's)")
    p.add_argument("--features", default="raw", choices=["raw", "learner"],
                   help="the raw observation (BenchMARL's usual) or swarmtrack's body frame and target memory")
    p.add_argument("extra", nargs="*", help="after --: more options for examples/benchmarl_task.py")
    sub.add_parser("table")
    args = parser.parse_args()
    if args.command == "train":
        train(args.algos, args.seeds, args.frames, args.credit, args.features, args.extra)
    print(f"wrote {table()}")


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "src"))
    from swarmtrack.errors import exit_status

    sys.exit(exit_status(main, "benchmarl_compare.py"))
