"""The learning ablation on 3v3: which change makes the learners track, each measured on held-out episodes.

    python scripts/learning_ablation.py train [--jobs 2] [--only NAME ...]   # runs (resumable), niced
    python scripts/learning_ablation.py table                               # results/learning_ablation.{md,csv}
    python scripts/learning_ablation.py export                              # median seeds -> pretrained/, renders

Each variant is a learner and its ``--set`` settings; the FMASAC rows add one change at a time to the
paper's settings. Every run keeps a weights-only checkpoint every 100k steps, and the table evaluates
the first checkpoint at or after each milestone (300k, and 1,005,000 where a variant runs that long)
on the same 100 held-out greedy episodes (seed 12345) as the reference policies. Nothing in the
table is typed by hand: it is read from the run folders' config.yaml and checkpoints.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "runs" / "ablation"
RECORD = ROOT / "results" / "learning_ablation.json"  # every run's held-out numbers, kept in the repository
SCENARIO = "3v3"
SEEDS = (0, 1, 2, 3, 4)  # the table shows whichever of these each variant has run
MILESTONES = (300_000, 1_005_000)
# The paper's settings (Table 4 and the inputs as the environment gives them), written out in full so
# that a run means the same whatever the package's defaults are when it starts.
PAPER = {"obs_frame": "world", "target_entropy_fraction": None, "actor_lr": 1e-4, "reward_scale": 1.0,
         "updates_per_episode": 0.5, "batch_size": 64, "num_envs": 8, "relabel_ser": False,
         "target_memory": False, "credit": "team", "encoder": "slots"}
MAPPO_PAPER = {"obs_frame": "world", "reward_scale": 1.0, "num_envs": 16, "target_memory": False, "credit": "team",
               "encoder": "slots"}
BODY = {**PAPER, "obs_frame": "body"}
ENTROPY = {**BODY, "target_entropy_fraction": 0.3}
ACTOR_LR = {**ENTROPY, "actor_lr": 1e-3}
UPDATES = {**ACTOR_LR, "updates_per_episode": 1.0, "batch_size": 32}

RELABEL = {**UPDATES, "relabel_ser": True}
MEMORY = {**RELABEL, "target_memory": True}
MAPPO_BODY64 = {**MAPPO_PAPER, "obs_frame": "body", "num_envs": 64}
MAPPO_MEMORY = {**MAPPO_BODY64, "target_memory": True}
INDIVIDUAL = {**RELABEL, "credit": "individual"}  # + target memory = today's fmasac defaults (checked by `table`)
MAPPO_INDIVIDUAL = {**MAPPO_BODY64, "credit": "individual"}  # + target memory = today's mappo defaults


def maddpg_settings(**extra) -> dict:
    """FMASAC's treatment of the inputs for MADDPG (no entropy target, its own actor learning rate), plus
    ``extra``."""
    return {**{k: v for k, v in INDIVIDUAL.items() if k not in ("target_entropy_fraction", "actor_lr")},
            "target_memory": True, "encoder": "sets", **extra}


# today's MASAC and MADDPG defaults (checked by `table`): MASAC's critic reads the UAVs' views as sets, MADDPG's
# critic their observation histories
MASAC_DEFAULTS = {**INDIVIDUAL, "target_memory": True, "encoder": "sets", "state_encoder": "sets"}
MADDPG_DEFAULTS = maddpg_settings(critic_input="histories")
# name -> (algo, steps, settings); the FMASAC rows are cumulative, each adds one change to the row above
# ("+ no SER" replaces the SER reward altogether, as the paper's fmasac-no-ser ablation does).
VARIANTS: dict[str, tuple[str, int, dict]] = {
    "fmasac paper": ("fmasac", 300_000, PAPER),
    "+ body frame": ("fmasac", 300_000, BODY),
    "+ H_target 0.3 log N_a": ("fmasac", 300_000, ENTROPY),
    "+ actor lr 1e-3": ("fmasac", 300_000, ACTOR_LR),
    "+ 1 update/episode, batch 32": ("fmasac", 300_000, UPDATES),
    "+ no SER": ("fmasac", 300_000, {**UPDATES, "use_ser": False}),
    "+ SER relabelled": ("fmasac", 300_000, RELABEL),
    "+ SER relabelled, 1M steps": ("fmasac", 1_005_000, RELABEL),
    "+ SER relabelled, target memory": ("fmasac", 1_005_000, MEMORY),
    "+ individual credit": ("fmasac", 1_005_000, INDIVIDUAL),
    "+ individual credit, target memory": ("fmasac", 1_005_000, {**INDIVIDUAL, "target_memory": True}),
    "+ individual credit, target memory, sets": ("fmasac", 1_005_000,
                                                 {**INDIVIDUAL, "target_memory": True, "encoder": "sets"}),
    "+ target copy every 50 episodes": ("fmasac", 300_000, {**UPDATES, "target_update_interval": 50}),
    "+ SER relabelled, td_lambda 0.9": ("fmasac", 300_000, {**RELABEL, "td_lambda": 0.9}),
    "+ SER relabelled, reward scale 0.1": ("fmasac", 300_000, {**RELABEL, "reward_scale": 0.1}),
    "mappo + body frame": ("mappo", 1_005_000, {**MAPPO_PAPER, "obs_frame": "body"}),
    "mappo + body, 64 episodes/rollout": ("mappo", 1_005_000, MAPPO_BODY64),
    "mappo + body, 64/rollout, target memory": ("mappo", 1_005_000, MAPPO_MEMORY),
    "mappo + memory, entropy 0.003": ("mappo", 1_005_000, {**MAPPO_MEMORY, "entropy_coef": 0.003}),
    "mappo + memory, 128 episodes/rollout": ("mappo", 1_005_000, {**MAPPO_MEMORY, "num_envs": 128}),
    "mappo + memory, 5 epochs": ("mappo", 1_005_000, {**MAPPO_MEMORY, "ppo_epochs": 5}),
    "mappo + memory, gamma 0.95": ("mappo", 1_005_000, {**MAPPO_MEMORY, "gamma": 0.95}),
    "mappo + body, 64/rollout, individual credit": ("mappo", 1_005_000, MAPPO_INDIVIDUAL),
    "mappo defaults + target memory": ("mappo", 1_005_000, {**MAPPO_INDIVIDUAL, "target_memory": True}),
    "mappo defaults + target memory, sets": ("mappo", 1_005_000,
                                             {**MAPPO_INDIVIDUAL, "target_memory": True, "encoder": "sets"}),
    "mappo defaults + entropy 0.003": ("mappo", 1_005_000, {**MAPPO_INDIVIDUAL, "entropy_coef": 0.003}),
    "mappo + body, GRU 128": ("mappo", 1_005_000, {**MAPPO_PAPER, "obs_frame": "body", "hidden_dim": 128}),
    # the other two baselines at today's defaults (FMASAC's treatment): the table's last rows
    "masac defaults": ("masac", 1_005_000, {**INDIVIDUAL, "target_memory": True, "encoder": "sets",
                                            "state_encoder": "flat"}),  # the defaults before the sets critic
    # (the defaults before the history critic)
    "maddpg defaults": ("maddpg", 1_005_000, maddpg_settings(critic_input="state")),
    # one change to each: the critic (MAPPO: the value) reads every UAV's view as sets (no id to find its
    # own part by)
    "mappo defaults + value as sets": ("mappo", 1_005_000, {**MAPPO_INDIVIDUAL, "target_memory": True,
                                                            "encoder": "sets", "state_encoder": "sets"}),
    "masac defaults + critic as sets": ("masac", 300_000, MASAC_DEFAULTS),
    "maddpg defaults + critic as sets": ("maddpg", 300_000, maddpg_settings(state_encoder="sets",
                                                                             critic_input="state")),
    # MADDPG's actor step against the others' current actions (EPyMARL's, and MASAC's) instead of the stored
    "maddpg defaults + others' current actions": ("maddpg", 300_000, maddpg_settings(others_actions="current",
                                                                                       critic_input="state")),
    # MADDPG's critic over every UAV's observation history (MASAC's set critic) instead of the state
    "maddpg defaults + critic on histories": ("maddpg", 300_000, MADDPG_DEFAULTS),
    # the same two (today's MASAC and MADDPG defaults) to the full budget
    "masac defaults + critic as sets, 1M steps": ("masac", 1_005_000, MASAC_DEFAULTS),
    "maddpg defaults + critic on histories, 1M steps": ("maddpg", 1_005_000, MADDPG_DEFAULTS),
}
# Training order: the most informative runs first, so a stopped queue has answered the main question.
TRAIN_ORDER = (("maddpg defaults + critic on histories", (0, 1, 2)),
               ("maddpg defaults + others' current actions", (0, 1, 2)),
               ("masac defaults + critic as sets", (0, 1, 2)), ("maddpg defaults + critic as sets", (0, 1, 2)),
               ("masac defaults", (0, 1, 2)), ("maddpg defaults", (0, 1, 2)),  # the newest rows, first
               ("mappo defaults + value as sets", (0, 1, 2)),
               ("+ individual credit", (0, 1)), ("mappo + body, 64/rollout, individual credit", (0, 1, 2, 3, 4)),
               ("mappo defaults + target memory", (0, 1, 2)), ("mappo defaults + entropy 0.003", (0,)),
               ("+ individual credit", (2, 3, 4)), ("+ individual credit, target memory", (0, 1)),
               ("mappo defaults + target memory", (3, 4)), ("+ individual credit, target memory, sets", (0,)),
               ("mappo defaults + target memory, sets", (0, 1)), ("+ individual credit, target memory, sets", (1, 2)),
               ("mappo defaults + target memory, sets", (2,)),
               ("+ individual credit, target memory, sets", (3, 4)), ("mappo defaults + target memory, sets", (3, 4)),
               ("+ individual credit, target memory", (2, 3, 4)),
               ("+ SER relabelled, target memory", (0,)), ("mappo + body, 64/rollout, target memory", (0,)),
               ("+ SER relabelled, target memory", (1, 2, 3, 4)),
               ("mappo + body, 64/rollout, target memory", (1, 2, 3, 4)),
               ("mappo + memory, entropy 0.003", (0,)), ("mappo + memory, 128 episodes/rollout", (0,)),
               ("mappo + body, 64/rollout, individual credit", (0, 1, 2)),
               ("mappo + memory, 5 epochs", (0,)), ("mappo + memory, gamma 0.95", (0,)),
               ("+ SER relabelled, 1M steps", (0, 1, 2, 3, 4)),
               ("mappo + body, 64 episodes/rollout", (1, 2, 3, 4)), ("fmasac paper", (0, 1, 2)), ("+ no SER", (1, 2)),
               ("+ body frame", (0,)), ("+ H_target 0.3 log N_a", (0,)), ("+ actor lr 1e-3", (0,)),
               ("+ SER relabelled", (3, 4)), ("+ SER relabelled, td_lambda 0.9", (0,)),
               ("+ SER relabelled, reward scale 0.1", (0,)), ("+ 1 update/episode, batch 32", (1, 2)),
               ("masac defaults + critic as sets, 1M steps", (0,)),
               ("maddpg defaults + critic on histories, 1M steps", (0, 1, 2)))
BOOKKEEPING = {"checkpoint_interval": 100_000, "keep_checkpoints": 12, "save_buffer": False}
REFERENCES = ("random", "greedy", "tracker", "oracle")
# paper-settings rows of the committed reproduction grid: its folder's algo -> today's name of those settings
GRID_ROWS = {"fmasac": "fmasac-paper", "fmasac-no-ser": "fmasac-paper-no-ser", "mappo": "mappo-paper"}


def slug(name: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in name).strip("-").replace("--", "-")


# rows renamed after their runs started keep their folders' names
FOLDERS = {"+ SER relabelled, target memory": "target-memory-fmasac-defaults",
           "+ SER relabelled, td_lambda 0.9": "defaults--td-lambda-0-9",
           "+ SER relabelled, reward scale 0.1": "defaults--reward-scale-0-1"}
# today's defaults (check_defaults makes sure they are)
DEFAULT_ROWS = ("+ individual credit, target memory, sets", "mappo defaults + target memory, sets")
# also today's defaults, checked like the two above
BASELINE_ROWS = ("masac defaults + critic as sets", "maddpg defaults + critic on histories")
# the same two at the full budget, also checked
BASELINE_ROWS_1M = ("masac defaults + critic as sets, 1M steps", "maddpg defaults + critic on histories, 1M steps")
# every row marked (defaults), each checked against today's defaults
CHECKED_ROWS = DEFAULT_ROWS + BASELINE_ROWS + BASELINE_ROWS_1M


def run_dir(name: str, seed: int) -> Path:
    return RUNS / f"{FOLDERS.get(name, slug(name))}_seed{seed}"


# rows whose runs keep a checkpoint every 50k steps (steep early learning; the main job's budget is read off them)
FINE_CHECKPOINTS = {"+ individual credit, target memory, sets": {"checkpoint_interval": 50_000, "keep_checkpoints": 25}}


def train_command(name: str, seed: int) -> list[str]:
    algo, steps, settings = VARIANTS[name]
    settings = {**settings, **FINE_CHECKPOINTS.get(name, {})}
    exe = str(Path(sys.executable).with_name("swarmtrack"))
    folder = run_dir(name, seed)
    if (folder / "config.yaml").exists():
        return [exe, "train", "--resume", str(folder), "--no-progress", "--nice", "19"]
    sets = [f"{k}={'null' if v is None else v}" for k, v in {**BOOKKEEPING, **settings}.items()]
    return [exe, "train", "--nice", "19", "--algo", algo, "--scenario", SCENARIO, "--seed", str(seed),
            "--steps", str(steps), "--out", str(folder), "--no-progress", *[a for s in sets for a in ("--set", s)]]


def finished(name: str, seed: int) -> bool:
    from swarmtrack.train.checkpoint import checkpoint_steps, latest_checkpoint

    ckpt = latest_checkpoint(run_dir(name, seed))
    return ckpt is not None and checkpoint_steps(ckpt) >= VARIANTS[name][1]


def training_now(name: str, seed: int) -> bool:
    """Whether some process (an earlier queue's) is training this run folder now."""
    out = subprocess.run(["pgrep", "-f", f"/{run_dir(name, seed).name} "], capture_output=True, text=True).stdout
    return bool(out.split())


def running_trainings() -> int:
    """Trainings on the machine, each counted once: `train --nice` works in a forked child of the same
    command line, which is not another training."""
    table = subprocess.run(["ps", "-eo", "pid=,ppid=,args="], capture_output=True, text=True).stdout
    rows = [line.split(None, 2) for line in table.splitlines()]
    pids = {row[0] for row in rows if len(row) == 3 and "swarmtrack train" in row[2]}
    return sum(1 for row in rows if row[0] in pids and row[1] not in pids)


def train(only: list[str] | None, jobs: int) -> None:
    queue = [(n, s) for n, seeds in TRAIN_ORDER for s in seeds
             if (not only or n in only or slug(n) in only) and not finished(n, s) and not training_now(n, s)]
    RUNS.mkdir(parents=True, exist_ok=True)

    slot = threading.Lock()

    def one(item):
        name, seed = item
        log = run_dir(name, seed).with_suffix(".log")
        with slot:  # never more than `jobs` trainings on the machine, counting those of an earlier queue
            while running_trainings() >= jobs:
                time.sleep(5)
            f = open(log, "a")  # noqa: SIM115 (closed below, after the child ends)
            child = subprocess.Popen(train_command(name, seed), stdout=f, stderr=subprocess.STDOUT)
            time.sleep(2)  # let it show up in the process table before the next check
        code = child.wait()
        f.close()
        print(f"{'done' if code == 0 else f'FAILED ({code})'}: {name} seed {seed}", flush=True)

    with ThreadPoolExecutor(jobs) as pool:
        list(pool.map(one, queue))


def checkpoint_at(folder: Path, milestone: int) -> Path | None:
    """The first checkpoint at or after `milestone` (runs step in whole rollouts)."""
    from swarmtrack.train.checkpoint import checkpoint_steps

    found = sorted((checkpoint_steps(p), p) for p in (folder / "checkpoints").glob("step_*"))
    return next((p for steps, p in found if steps >= milestone), None)


def heldout(folder: Path, ckpt: Path) -> dict:
    """Success and return of a checkpoint on the held-out episodes, cached beside the run folder."""
    from swarmtrack.eval import EVAL_SEED, run_episodes
    from swarmtrack.io import atomic_write_bytes
    from swarmtrack.train import load_trained_policy
    from swarmtrack.train.checkpoint import checkpoint_digest

    cache = RUNS / "evals" / f"{folder.name}_{ckpt.name}.json"
    digest = checkpoint_digest(ckpt)  # a folder trained again is not reused
    if cache.exists():
        cached = json.loads(cache.read_text())
        if "tracked_targets" in cached and cached.get("sha256", digest) == digest:  # older caches lack both
            if "sha256" not in cached:  # from before the hash was kept: record the checkpoint it belongs to
                atomic_write_bytes(cache, json.dumps({**cached, "sha256": digest}).encode())
            return cached
    spec, policy = load_trained_policy(folder, deterministic=True, checkpoint=ckpt)
    m = run_episodes(policy, spec.env_config, episodes=100, seed=EVAL_SEED)
    out = {"success": m.success_rate, "return": float(m.returns.mean()),
           "tracked_targets": float(m.tracked_targets.mean()), "sha256": digest}
    cache.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(cache, json.dumps(out).encode())
    return out


def fmt(rs: list[dict], key: str, digits: int) -> str:
    """The mean over seeds in bold, then each seed's value."""
    if not rs:
        return ""
    vals = " ".join(f"{r[key]:.{digits}f}" for r in rs)
    return f"**{np.mean([r[key] for r in rs]):.{digits}f}** ({vals})"


def differences_from_paper(algo: str, folder: Path) -> dict:
    """The settings of a run folder that differ from ``<algo>-paper``'s (budget and bookkeeping aside)."""
    from swarmtrack.train import RunSpec

    return RunSpec.load(folder).differences(RunSpec.from_settings(f"{algo}-paper", SCENARIO, 0, {}))


def check_defaults() -> None:
    """The rows marked as today's defaults must be them."""
    from swarmtrack.train import RunSpec

    for name in CHECKED_ROWS:
        algo, _steps, settings = VARIANTS[name]
        spec = RunSpec.from_settings(algo, SCENARIO, 0, {})
        for key, value in settings.items():
            actual = getattr(spec.algo_config, key, getattr(spec.train, key, None))
            if actual != value:
                raise SystemExit(f"{name!r} has {key}={value!r} but the {algo} default is {actual!r}")


def minutes(folder: Path) -> float | None:
    import csv

    path = folder / "metrics.csv"
    if not path.exists():
        return None
    rows = list(csv.DictReader(path.open()))
    return float(rows[-1]["wall_time"]) / 60 if rows else None


def measured(name: str, seed: int) -> dict | None:
    """A run folder's entry of the record: its settings, training minutes, steps and held-out milestones."""
    from swarmtrack.train.checkpoint import checkpoint_steps, latest_checkpoint

    folder = run_dir(name, seed)
    if not (folder / "config.yaml").exists():
        return None
    algo = VARIANTS[name][0]
    latest = latest_checkpoint(folder)
    changed = ", ".join(f"{k}={v}" for k, v in differences_from_paper(algo, folder).items())
    milestones = {}
    for m in MILESTONES:
        ckpt = checkpoint_at(folder, m)
        if ckpt is not None:
            milestones[str(m)] = {"checkpoint": ckpt.name, **heldout(folder, ckpt)}
    return {"algo": algo, "changed": changed or "none", "minutes": minutes(folder),
            "steps": checkpoint_steps(latest) if latest else 0, "milestones": milestones}


def carried_runs(table_md: str, table_csv: str) -> dict[str, dict[str, dict]]:
    """The record's entries for a table written before ``RECORD`` began: each seed's held-out numbers from the
    CSV (full precision); its settings, minutes (the row's mean) and state from the table, as printed."""
    import csv
    import io

    held = {}
    for r in csv.DictReader(io.StringIO(table_csv)):
        held.setdefault((r["variant"], r["seed"]), {})[r["milestone"]] = {
            "checkpoint": r["checkpoint"], "success": float(r["success"]), "return": float(r["return"]),
            "tracked_targets": float(r["tracked_targets"])}
    carried: dict[str, dict[str, dict]] = {}
    for line in table_md.split("\n\nThe paper's settings")[0].splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        name = cells[0].removesuffix(" **(defaults)**")
        if name not in VARIANTS:
            continue
        seeds, _, state = cells[2].partition(" (")
        stopped = {w.split()[1]: int(w.split()[-1].rstrip("k")) * 1000 for w in state.rstrip(")").split(", ") if w}
        for seed in seeds.split():
            carried.setdefault(name, {})[seed] = {
                "algo": VARIANTS[name][0], "changed": cells[1], "minutes": float(cells[-1]) if cells[-1] else None,
                "steps": stopped.get(seed, VARIANTS[name][1]), "milestones": held.get((name, seed), {}),
                "carried": "as printed in results/learning_ablation.md"}
    return carried


def updated_record() -> dict:
    """``RECORD`` with every run folder on disk measured again (a folder wins over the record), so that the
    table outlives the folders; a folder trained again is evaluated afresh (``heldout`` checks its hash)."""
    from swarmtrack.io import atomic_write_json, read_json

    if RECORD.exists():
        record = read_json(RECORD)
    else:
        md, csv_path = ROOT / "results" / "learning_ablation.md", ROOT / "results" / "learning_ablation.csv"
        record = {"runs": carried_runs(md.read_text(), csv_path.read_text()) if md.exists() and csv_path.exists()
                  else {}}
    for name in VARIANTS:
        for seed in SEEDS:
            run = measured(name, seed)
            if run is not None:
                record["runs"].setdefault(name, {})[str(seed)] = run
    names = [n for n in VARIANTS if n in record["runs"]] + sorted(set(record["runs"]) - set(VARIANTS))
    # a variant renamed or dropped from VARIANTS keeps its measurements, at the end; the table shows VARIANTS
    ordered = {n: dict(sorted(record["runs"][n].items(), key=lambda kv: int(kv[0]))) for n in names}
    atomic_write_json(RECORD, {"runs": ordered})
    return {"runs": ordered}


def variant_rows(record: dict) -> tuple[list[str], list[dict], dict[str, dict[int, list[dict]]]]:
    """The table's variant rows, the CSV's rows and each row's held-out results per milestone, from the record."""
    lines, csv_rows, summary = [], [], {}
    for name, (algo, steps, _settings) in VARIANTS.items():
        runs = record["runs"].get(name)
        if not runs:
            continue
        cells = {m: [] for m in MILESTONES}
        for seed, run in runs.items():
            for m in MILESTONES:
                if str(m) in run["milestones"]:
                    r = run["milestones"][str(m)]
                    cells[m].append({**r, "seed": int(seed)})
                    csv_rows.append({"variant": name, "algo": algo, "seed": int(seed), "milestone": m, **r})
        summary[name] = cells
        where = [f"seed {s} {'training' if training_now(name, int(s)) else 'stopped'} at {run['steps'] // 1000}k"
                 for s, run in runs.items() if run["steps"] < steps]
        state = f" ({', '.join(where)})" if where else ""
        done = [run["minutes"] for run in runs.values() if run["minutes"] is not None]
        label = f"{name} **(defaults)**" if name in CHECKED_ROWS else name
        lines.append(f"| {label} | {next(iter(runs.values()))['changed']} | {' '.join(runs)}{state} | "
                     f"{fmt(cells[300_000], 'success', 3)} | {fmt(cells[1_005_000], 'success', 3)} | "
                     f"{fmt(cells[300_000], 'return', 0)} | {fmt(cells[1_005_000], 'return', 0)} | "
                     f"{fmt(cells[1_005_000], 'tracked_targets', 2)} | "
                     + (f"{np.mean(done):.1f} |" if done else " |"))
    return lines, csv_rows, summary


def table() -> None:
    from swarmtrack.env import make_config
    from swarmtrack.eval import EVAL_SEED, run_episodes
    from swarmtrack.policies import make_policy

    check_defaults()
    cfg = make_config(SCENARIO)
    record = updated_record()
    rows, csv_rows, summary = variant_rows(record)
    carried = sorted({n for n, runs in record["runs"].items() for run in runs.values() if run.get("carried")})
    lines = ["# Learning ablation, 3v3", "",
             "Made by `python scripts/learning_ablation.py table` from the run folders of "
             "`python scripts/learning_ablation.py train`, kept in `results/learning_ablation.json` so that "
             "the table outlives the folders. Success rate and mean return on the same 100 held-out "
             f"greedy episodes (seed {EVAL_SEED}), per seed and mean over seeds, and the distinct targets "
             "tracked. The FMASAC rows down to '+ SER relabelled' add one change at a time to the paper's "
             "settings; each row named '+ SER relabelled, ...' adds one more change to that row; the MAPPO rows "
             "likewise. The rows marked (defaults) are today's defaults. A blank cell: that milestone was not "
             "run. Minutes are under load (two to eight runs side by side on 2 cores), not a speed."
             + (f" {len(carried)} rows' folders were gone before the record began: their per-seed numbers come "
                "from the CSV of the table before it, their settings, minutes and state from that table, as "
                "printed." if carried else ""), "",
             "| variant | settings that differ from the paper's | seeds | success at 300k | success at 1M | "
             "return at 300k | return at 1M | targets tracked at 1M (of 3) | train min/run |",
             "|---|---|---|---|---|---|---|---|---|", *rows]
    lines += ["", "The paper's settings at the full budget, from the reproduction grid's runs "
              "(`results/grid/3v3_<algo>_seed<N>/eval.json`: the same 100 held-out episodes; trained before "
              "the defaults changed, so with the paper's settings, now `<algo>-paper`):", "",
              "| run | seeds | success at 1M | return at 1M |", "|---|---|---|---|"]
    for algo, label in GRID_ROWS.items():
        evals = sorted(ROOT.glob(f"results/grid/3v3_{algo}_seed*/eval.json"))
        rs = [json.loads(p.read_text()) for p in evals]
        if rs:
            seeds = " ".join(p.parent.name.rsplit("seed", 1)[1] for p in evals)
            lines.append(f"| {label} | {seeds} | {fmt([{'success': r['success_rate']} for r in rs], 'success', 3)}"
                         f" | {fmt([{'return': r['mean_return']} for r in rs], 'return', 0)} |")
    lines += ["", "References on the same episodes:", "", "| policy | success | return | targets tracked (of 3) |",
              "|---|---|---|---|"]
    references = {}
    for name in REFERENCES:
        m = run_episodes(make_policy(name, cfg, seed=0), cfg, episodes=100, seed=EVAL_SEED)
        lines.append(f"| {name} | {m.success_rate:.3f} | {m.returns.mean():.1f} | {m.tracked_targets.mean():.2f} |")
        references[name] = {"success": m.success_rate, "return": float(m.returns.mean()),
                            "tracked_targets": float(m.tracked_targets.mean())}
        bound = m.reachability_bound
    lines += [f"| reachability bound | {bound:.3f} | | |", ""]
    lines += ["Machine: " + os.uname().nodename.split(".")[0] + f" ({os.cpu_count()} cores), one torch thread per "
              "run, two runs side by side under nice; minutes are training wall time from metrics.csv."]
    import csv
    import io

    from swarmtrack.io import atomic_write_bytes

    out = ROOT / "results"
    atomic_write_bytes(out / "learning_ablation.md", ("\n".join(lines) + "\n").encode())
    buf = io.StringIO()
    w = csv.DictWriter(buf, ["variant", "algo", "seed", "milestone", "checkpoint", "success", "return",
                             "tracked_targets"], extrasaction="ignore")  # the cache also keeps a sha256
    w.writeheader()
    w.writerows(csv_rows)
    atomic_write_bytes(out / "learning_ablation.csv", buf.getvalue().encode())
    write_readme_results(summary, references)
    print("\n".join(lines))


README = ROOT / "README.md"
MAIN_JOB_STEPS = 150_000  # the README's main job: FMASAC at today's defaults, seed 0, this many steps
PAPER_SUCCESS_3V3 = "1.00"  # the paper's Table 5, FMASAC on 3v3


def write_readme_results(summary: dict[str, dict[int, list[dict]]], references: dict[str, dict]) -> None:
    """The README's results table (between its markers) from the same held-out evaluations as the table:
    the default rows at both milestones, MASAC's and MADDPG's at the full budget, the main job (FMASAC seed 0
    at 150k), the references."""
    from swarmtrack.experiments.stats import bootstrap_ci
    from swarmtrack.train.checkpoint import checkpoint_steps

    fm, mappo = DEFAULT_ROWS
    def row(label, rs, note=""):
        if not rs:
            return None
        succ = [r["success"] for r in rs]
        ci = bootstrap_ci(succ) if len(rs) > 2 else None
        interval = f"; 95% interval {ci[0]:.3f}-{ci[1]:.3f}" if ci else ""
        seeds = f" ({' '.join(f'{v:.3f}' for v in succ)}{interval})" if len(rs) > 1 else ""
        return (f"| {label}{note} | {np.mean(succ):.3f}{seeds} | {np.mean([r['tracked_targets'] for r in rs]):.2f} | "
                f"{np.mean([r['return'] for r in rs]):.0f} |")
    def seeds(rs):
        return f"seed{'s' * (len(rs) > 1)} {' '.join(str(r['seed']) for r in rs)}"

    folder = run_dir(fm, 0)
    ckpt = checkpoint_at(folder, MAIN_JOB_STEPS)
    exact = ckpt is not None and checkpoint_steps(ckpt) - MAIN_JOB_STEPS < 1000  # that checkpoint, not a later one
    main_job = [{**heldout(folder, ckpt), "seed": 0}] if exact else []
    rows = [row(f"the main job (FMASAC, {MAIN_JOB_STEPS // 1000}k steps, seed 0)", main_job),
            row(f"FMASAC, 300k steps, {seeds(summary[fm][300_000])}", summary[fm][300_000]),
            row(f"FMASAC, full budget (1,005,000 steps), {seeds(summary[fm][1_005_000])}", summary[fm][1_005_000]),
            row(f"MAPPO, full budget, {seeds(summary[mappo][1_005_000])}", summary[mappo][1_005_000])]
    rows += [row(f"{label}, full budget, {seeds(summary[name][1_005_000])}", summary[name][1_005_000])
             for label, name in zip(("MASAC", "MADDPG"), BASELINE_ROWS_1M, strict=True)
             if summary.get(name, {}).get(1_005_000)]
    rows += [f"| {label} | {references[name]['success']:.3f} | {references[name]['tracked_targets']:.2f} | "
             f"{references[name]['return']:.0f} |" for name, label in (("greedy", "greedy heuristic (no memory)"),
                                                                     ("tracker", "tracker heuristic (memory)"),
                                                                     ("oracle", "oracle (sees every target)"))]
    rows.append(f"| the paper's FMASAC | {PAPER_SUCCESS_3V3} | 3 | |")
    from swarmtrack.io import replace_marked_block

    block = "\n".join(["3v3, the same 100 held-out episodes for every row (made by "
                       "`python scripts/learning_ablation.py table`, which also writes "
                       "[results/learning_ablation.md](results/learning_ablation.md)):", "",
                       "| policy | success | targets tracked (of 3) | mean return |", "|---|---|---|---|",
                       *[r for r in rows if r]])
    if not replace_marked_block(README, "results", block):
        print(f"{README} has no results markers; left as it is")
        return
    print(f"updated the results table in {README}")


# rows whose median seed (by success at the last milestone) goes to pretrained/, under these names
EXPORTS = {"+ individual credit, target memory, sets": "fmasac_3v3_defaults",
           "mappo defaults + target memory, sets": "mappo_3v3_defaults",
           "masac defaults + critic as sets, 1M steps": "masac_3v3_defaults",
           "maddpg defaults + critic on histories, 1M steps": "maddpg_3v3_defaults"}


PICTURES = {"fmasac_3v3_defaults": "fmasac_3v3_defaults"}  # exported policy -> results/<name>.png and .gif


def export(dest: Path) -> None:
    """The median seed of each EXPORTS row, at its last milestone, as a pretrained folder, checked on new
    episodes; pretrained/README.md and checks.json list it beside the grid's."""
    from swarmtrack.eval import EVAL_SEED
    from swarmtrack.eval.evaluate import evaluate
    from swarmtrack.experiments.pretrained import check_policy, export_policy, write_index
    from swarmtrack.train import load_trained_policy
    from swarmtrack.train.checkpoint import checkpoint_steps

    checks = []
    for name, target in EXPORTS.items():
        milestone = VARIANTS[name][1]
        begun = {seed: folder for seed in SEEDS if ((folder := run_dir(name, seed)) / "config.yaml").exists()}
        ranked = [(heldout(folder, ckpt)["success"], seed, folder, ckpt) for seed, folder in begun.items()
                  if (ckpt := checkpoint_at(folder, milestone)) is not None]
        if not ranked:  # the export already in dest, if any, stays as it is
            print(f"{name}: " + (f"no seed has reached {milestone:,} steps yet" if begun else
                                 f"no run folders under {RUNS}; {dest / target} left as it is"))
            continue
        ranked.sort()
        _, seed, folder, ckpt = ranked[(len(ranked) - 1) // 2]  # the lower median for an even count
        spec, policy = load_trained_policy(folder, deterministic=True, checkpoint=ckpt)
        record = evaluate(policy, spec.env_config, scenario=spec.scenario, overrides=spec.env_overrides,
                          policy_name=str(folder), episodes=100, seed=EVAL_SEED)
        out = export_policy(folder, dest / target, ckpt, record)
        checks.append({**check_policy(out), "seeds_in_row": len(ranked), "env_steps": checkpoint_steps(ckpt),
                       "state": "finished", "row": "results/learning_ablation.md"})
        print(f"exported {name} seed {seed} -> {out}")
        if target in PICTURES:  # the README's picture and animation of this policy
            from swarmtrack.cli import main as cli

            for suffix in (".png", ".gif"):
                cli(["render", str(out), "--out", str(ROOT / "results" / f"{PICTURES[target]}{suffix}")])
    write_index(dest, checks)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stage", choices=["train", "table", "export"])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", nargs="*")
    args = ap.parse_args()
    if args.stage == "train":
        train(args.only, args.jobs)
    elif args.stage == "table":
        table()
    else:
        export(ROOT / "pretrained")


if __name__ == "__main__":
    from swarmtrack.errors import exit_status

    sys.exit(exit_status(main, "learning_ablation.py"))
