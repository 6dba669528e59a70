"""BenchMARL's learners on swarmtrack's 3v3, beside swarmtrack's own, on the same held-out episodes.

    pip install torch==2.13.0 -e ".[benchmarl]"
    python scripts/benchmarl_compare.py train [--algos mappo qmix] [--seeds 0 1 2] [--frames 1005000]
    python scripts/benchmarl_compare.py table

``train`` runs ``examples/benchmarl_task.py`` (the batched route, BenchMARL's own default settings and
MLP networks, one torch thread) for each learner and seed that has no result yet, and writes
``runs/benchmarl/<algo>_3v3_<frames>_seed<k>/held_out.json``: the trained policy's most likely action on the
100 held-out 3v3 episodes (seed 12345), the frames, the wall time, and the versions, commit and machine.
``table`` writes ``results/benchmarl_compare.md`` from those files, beside swarmtrack's learners at
the same budget, 300,000 or 1,005,000 steps (``results/learning_ablation.csv``: today's defaults, and
MAPPO with the team reward and fixed slots, the setting closest to what BenchMARL gets;
``results/table5.csv``: the paper's settings) and the reference policies (``results/heuristics.csv``),
all on the same episodes. Nothing in the table is typed by hand.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import sys
import time
from importlib.metadata import version
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "runs" / "benchmarl"
RESULTS = ROOT / "results"
FRAMES = 1_005_000  # the paper's budget, as for swarmtrack's runs
# swarmtrack's rows: (label, learning_ablation.csv variant) at the full budget
OURS = (("swarmtrack FMASAC, defaults", "+ individual credit, target memory, sets"),
        ("swarmtrack MAPPO, defaults", "mappo defaults + target memory, sets"),
        ("swarmtrack MAPPO, team reward, body frame, fixed slots, no memory", "mappo + body, 64 episodes/rollout"))
PAPER = (("swarmtrack FMASAC, paper's settings", "fmasac"), ("swarmtrack MAPPO, paper's settings", "mappo"))
REFERENCES = ("random", "greedy", "tracker", "oracle")


def example():
    spec = importlib.util.spec_from_file_location("benchmarl_task", ROOT / "examples" / "benchmarl_task.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["benchmarl_task"] = module  # BenchMARL pickles the task class by its module's name
    spec.loader.exec_module(module)
    return module


def train(algos: list[str], seeds: list[int], frames: int, extra: list[str]) -> None:
    from swarmtrack.io import atomic_write_json, provenance

    task = example()
    for seed in seeds:  # seed-major, so a stopped sweep still fills every row
        for algo in algos:
            out = RUNS / f"{algo}_3v3_{frames}_seed{seed}"
            if (out / "held_out.json").exists():
                continue
            start = time.perf_counter()
            result = task.main(["--algo", algo, "--seed", str(seed), "--frames", str(frames), "--out", str(out),
                                *extra])
            record = {"algo": algo, "seed": seed, "frames": frames, "extra": extra, **result,
                      "wall_s": time.perf_counter() - start,
                      "versions": {k: version(k) for k in ("benchmarl", "torchrl", "tensordict", "torch")},
                      "provenance": provenance()}
            atomic_write_json(out / "held_out.json", record)
            print(f"{algo} seed {seed}: success {result['success_rate']:.3f} in {record['wall_s'] / 60:.0f} min")


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def row(label: str, seeds: list[int], success: list[float], targets: list[float], returns: list[float],
        note: str) -> str:
    each = f" ({' '.join(f'{s:.3f}' for s in success)})" if len(success) > 1 else ""
    return (f"| {label} | {' '.join(map(str, seeds))} | {np.mean(success):.3f}{each} | {np.mean(targets):.2f} "
            f"| {np.mean(returns):.1f} | {note} |")


def table() -> Path:
    from swarmtrack.io import atomic_write_bytes

    lines = ["# BenchMARL's learners beside swarmtrack's, 3v3", "",
             "Made by `python scripts/benchmarl_compare.py table`. Every row is scored on the same 100 held-out "
             "3v3 episodes (seed 12345) with the policy's most likely action; a learned row is the mean over "
             "seeds, then each seed.", "",
             "| policy | seeds | success | targets tracked (of 3) | return | notes |",
             "|---|---|---|---|---|---|"]
    records = [json.loads(p.read_text()) for p in sorted(RUNS.glob("*/held_out.json"))]
    ablation = read_csv(RESULTS / "learning_ablation.csv")
    for budget, milestone in ((300_000, "300000"), (FRAMES, "1005000")):  # learning_ablation's milestones
        for algo in sorted({r["algo"] for r in records if r["frames"] == budget}):
            mine = sorted((r for r in records if r["algo"] == algo and r["frames"] == budget), key=lambda r: r["seed"])
            lines.append(row(f"BenchMARL {algo.upper()} (its defaults, MLP)", [r["seed"] for r in mine],
                             [r["success_rate"] for r in mine], [r["tracked_targets"] for r in mine],
                             [r["mean_return"] for r in mine],
                             f"{budget:,} frames; team reward, the observation as given (world frame); "
                             f"{np.mean([r['wall_s'] for r in mine]) / 60:.0f} min a run"))
        for label, variant in OURS:
            mine = [r for r in ablation if r["variant"] == variant and r["milestone"] == milestone]
            lines.append(row(label, [int(r["seed"]) for r in mine], [float(r["success"]) for r in mine],
                             [float(r["tracked_targets"]) for r in mine], [float(r["return"]) for r in mine],
                             f"{budget:,} steps (results/learning_ablation.csv)"))
    grid = {r["algo"]: r for r in read_csv(RESULTS / "table5.csv") if r["scenario"] == "3v3"}
    for label, algo in PAPER:
        r = grid[algo]
        lines.append(f"| {label} | {r['seed_list']} | {float(r['success_rate']):.3f} "
                     f"| {float(r['tracked_targets']):.2f} | {float(r['mean_return']):.1f} "
                     f"| team reward, world frame; {int(r['env_steps']):,} steps (results/table5.csv) |")
    references = {r["policy"]: r for r in read_csv(RESULTS / "heuristics.csv") if r["scenario"] == "3v3"}
    for name in REFERENCES:
        r = references[name]
        lines.append(f"| {name} | | {float(r['success_rate']):.3f} | {float(r['tracked_targets']):.2f} "
                     f"| {float(r['mean_return']):.1f} | no training |")
    if records:
        first = records[0]
        lines += ["", f"BenchMARL runs: {', '.join(f'{k} {v}' for k, v in first['versions'].items())}; "
                      f"swarmtrack commit {first['provenance']['commit']}; {first['provenance']['machine']['cpu']}, "
                      f"{first['provenance']['machine']['cores']} cores, one torch thread a run."]
    else:
        lines += ["", "No BenchMARL run has finished yet (`python scripts/benchmarl_compare.py train`)."]
    dest = RESULTS / "benchmarl_compare.md"
    atomic_write_bytes(dest, ("\n".join(lines) + "\n").encode())
    return dest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("train")
    p.add_argument("--algos", nargs="+", default=["mappo", "qmix"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--frames", type=int, default=FRAMES, help="1,005,000 (the paper's budget) or 300,000")
    p.add_argument("extra", nargs="*", help="after --: more options for examples/benchmarl_task.py")
    sub.add_parser("table")
    args = parser.parse_args()
    if args.command == "train":
        train(args.algos, args.seeds, args.frames, args.extra)
    print(f"wrote {table()}")


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "src"))
    main()
