"""Zero-shot transfer: policies trained on 3v3 with entity-set networks (``encoder=sets``), evaluated
unchanged on other swarm sizes, beside the reference policies on the same episodes.

    python scripts/transfer.py            # evaluates what is missing (cached), writes the table and figure
    python scripts/transfer.py finetune   # first fine-tunes each finished 3v3 FMASAC run on 5v5 and 10v10
    python scripts/transfer.py sizes      # zero-shot, fine-tuned and size-specific policies on 3v3, 5v5, 10v10
    python scripts/transfer.py export     # median seeds without the pair penalty (5v5, 10v10, from 5v5) -> pretrained/

Reads the finished run folders of ``scripts/learning_ablation.py`` whose settings include ``encoder=sets``
(their final checkpoint), evaluates each on every scenario below (100 held-out episodes, seed 12345, the
policy's most likely action), and writes ``results/transfer.md`` and ``results/transfer.png``. Every evaluation
is kept in ``results/transfer.json`` with the SHA-256 of its checkpoint, so the table is re-made from that record
once the run folders are gone, and a folder trained further is evaluated again; nothing in the outputs is typed
by hand. (The rows evaluated before the record began are carried into it from the table, as it printed them.)

``finetune`` starts, or resumes, a run per finished 3v3 FMASAC set run and larger size in
``runs/finetune/`` (``swarmtrack train --init-from``: the 3v3 actor, critics and temperature, a fresh
mixer, FINETUNE_STEPS steps of that size, without the SER bonus); the table shows those that have finished beside the
zero-shot policies.

``sizes`` puts, on each of the paper's three sizes, the exported 3v3 policy (``pretrained/fmasac_3v3_defaults``,
zero-shot), its fine-tuned twins (``runs/finetune/fmasac_3v3_defaults_to_<size>_seed<k>``), the size-specific
runs (``runs/sizes/fmasac_<size>_seed<k>``, today's defaults; ``fmasac_<size>_b10_seed<k>``, the same with 10
episodes per minibatch; ``mappo_<size>_seed<k>``, ``masac_<size>_seed<k>``, ``maddpg_<size>_seed<k>``
and their ``_b10`` twins; ``maddpg_<size>[_b10]_state_seed<k>``, trained with ``critic_input=state``;
``mappo_<size>_nocollision_seed<k>``, trained with ``safe_distance=1``;
``<algo>_<size>_safe<D>_seed<k>``, trained with ``safe_distance=D``; ``fmasac_<size>_safe25x10_seed<k>``, with
``reward_safe_distance=25 reward_pair_weight=10``; each at its final checkpoint, and
a run still training left out until it finishes; every one evaluated on the standard size),
the 5v5 policies trained without the penalty unchanged on 3v3 and 10v10 and fine-tuned from them on 10v10
(``runs/finetune/fmasac_5v5_nocollision_seed<j>_to_10v10_nocollision_300k_seed<k>``, from 5v5 seed j), and
fine-tuned from them on 5v5 and 10v10 with the pair penalty within 25 m at ten times the weight
(``runs/finetune/fmasac_5v5_nocollision_seed<j>_to_<size>_safe25x10_300k_seed<k>``),
the exported runs of the paper's settings (``pretrained/fmasac_5v5``, ``fmasac_10v10``) and the reference
policies, on the same episodes. Every evaluation is kept in ``results/transfer_sizes.json`` with the SHA-256 of
its checkpoint, so ``results/transfer_sizes.md`` and ``.png`` are re-made from that record once the run folders
are gone, and a folder trained further is evaluated again. The page also holds Table 5's 5v5 and 10v10 rows for
the four learners trained on the size (finished runs only), beside the paper's numbers.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ABLATION = ROOT / "runs" / "ablation"
FINETUNE = ROOT / "runs" / "finetune"
FINETUNE_STEPS = 100_500  # a tenth of the paper's 1,005,000
FINETUNE_SCENARIOS = ("5v5", "10v10")
# SER is an exploration bonus for a policy that starts from nothing; a fine-tuned one starts trained, and
# with SER its first 1,000 episodes (all of FINETUNE_STEPS) would again be paid for spreading out
FINETUNE_SETTINGS = ("use_ser=false",)
FINETUNED = f"FMASAC, 3v3 then fine-tuned {FINETUNE_STEPS // 1000}k steps on the row's size"
RESULTS = ROOT / "results"
EPISODES = 100
# label -> (preset, overrides): the paper's three sizes, their uniform-spawn twins, and n != m
SCENARIOS = {
    "3v3": ("3v3", {}), "5v5": ("5v5", {}), "10v10": ("10v10", {}),
    "5 UAVs, 3 targets (3v3 map)": ("3v3", {"n_uavs": 5}), "3 UAVs, 5 targets (3v3 map)": ("3v3", {"n_targets": 5}),
    "3v3-uniform": ("3v3-uniform", {}), "5v5-uniform": ("5v5-uniform", {}), "10v10-uniform": ("10v10-uniform", {}),
}
# pooled and pooled-share plan for the whole swarm from every UAV's sightings: how far a search gets that never
# puts two UAVs on one target (what the standard reward pays for), and what sharing adds
REFERENCES = ("greedy", "tracker", "oracle", "pooled", "pooled-share")
# the rows of learning_ablation.py that train set-encoder policies on 3v3 -> their label here
SET_ROWS = {"individual-credit-target-memory-sets": "FMASAC (sets, memory), trained on 3v3",
            "mappo-defaults--target-memory-sets": "MAPPO (sets, memory), trained on 3v3",
            "masac-defaults--critic-as-sets-1M-steps": "MASAC (sets, memory), trained on 3v3",
            # MADDPG's default (its critic on the UAVs' histories): three seeds at 300k steps, three at the full budget
            "maddpg-defaults--critic-on-histories": "MADDPG (sets, memory), trained on 3v3 for 300k steps",
            "maddpg-defaults--critic-on-histories-1M-steps": "MADDPG (sets, memory), trained on 3v3"}


def finished(folder: Path) -> bool:
    """Whether a run folder's training has finished (its latest checkpoint at its end)."""
    from swarmtrack.train import RunSpec
    from swarmtrack.train.checkpoint import checkpoint_steps, latest_checkpoint

    ckpt = latest_checkpoint(folder) if (folder / "config.yaml").exists() else None
    return ckpt is not None and checkpoint_steps(ckpt) >= RunSpec.load(folder).train.total_steps


def finished_runs(prefix: str) -> list[Path]:
    """The run folders of an ablation row whose training has finished."""
    return [p for p in sorted(ABLATION.glob(f"{prefix}_seed*")) if p.is_dir() and finished(p)]


def finetune_dir(source: Path, scenario: str) -> Path:
    return FINETUNE / f"{source.name}_to_{scenario}"


def finetune() -> None:
    """Fine-tune every finished 3v3 FMASAC set run on each larger size (resuming unfinished ones)."""
    from swarmtrack.train import RunSpec

    exe = str(Path(sys.executable).with_name("swarmtrack"))
    for source in finished_runs(next(iter(SET_ROWS))):
        for scenario in FINETUNE_SCENARIOS:
            folder = finetune_dir(source, scenario)
            if finished(folder):
                continue
            if (folder / "config.yaml").exists():
                command = [exe, "train", "--resume", str(folder), "--no-progress", "--nice", "19"]
            else:
                command = [exe, "train", "--nice", "19", "--init-from", str(source), "--scenario", scenario, "--seed",
                           str(RunSpec.load(source).seed), "--steps", str(FINETUNE_STEPS), "--out", str(folder),
                           "--no-progress", "--set", *FINETUNE_SETTINGS]
            print(f"fine-tuning {folder.name}", file=sys.stderr)
            subprocess.run(command, check=True)



def learned_runs() -> dict[str, list[Path]]:
    """label -> the finished run folders of each set-encoder row."""
    out: dict[str, list[Path]] = {}
    for prefix, label in SET_ROWS.items():
        if folders := finished_runs(prefix):
            out[label] = folders
    return out


def score(make, scenario: str, overrides: dict) -> dict:
    """{success, targets, return, bound} of the policy ``make(cfg)`` on the held-out episodes of a scenario."""
    from swarmtrack.env import make_config
    from swarmtrack.eval import EVAL_SEED, run_episodes

    cfg = make_config(scenario, **overrides)
    m = run_episodes(make(cfg), cfg, episodes=EPISODES, seed=EVAL_SEED)
    return {"success": float(m.success_rate), "targets": float(m.tracked_targets.mean()),
            "return": float(m.returns.mean()), "bound": float(m.reachability_bound)}


class EvaluationRecord:
    """A committed record of held-out evaluations, key -> entry (what was evaluated, and its scores), so that
    the tables made from it outlive the run folders. An entry is measured again only when the checkpoint it
    names has changed (its SHA-256: a folder trained further); references, which have none, are measured once.
    ``carried`` gives the entries of a record that does not exist yet (rows measured before it began)."""

    def __init__(self, path: Path, carried=None):
        self.path = path
        from swarmtrack.io import read_json

        self.entries: dict[str, dict] = (read_json(path) if path.exists() else dict(carried()) if carried else {})
        for entry in self.entries.values():  # saved under the new names with the next measurement
            if entry.get("label") in RENAMED_ROWS:
                entry["label"] = RENAMED_ROWS[entry["label"]]

    def keep(self, key: str, entry: dict, compute) -> dict:
        """The record's entry for key; if it lacks one for this checkpoint, ``entry`` with the scores that
        ``compute()`` returns, saved at once (a long measurement loses nothing already measured)."""
        old = self.entries.get(key)
        if old is not None and old.get("sha256") == entry.get("sha256"):
            if added := {k: v for k, v in entry.items() if k not in old}:  # a field recorded since: no new scores
                old.update(added)
                self.save()
            return old
        self.entries[key] = new = {**entry, **compute()}
        self.save()
        success = new["success"] if "success" in new else new["stats"]["success"]
        print(f"evaluated {key}: success {success:.3f}", file=sys.stderr)
        return new

    def measure(self, key: str, entry: dict, make, scenario: str, overrides: dict) -> dict:
        """``keep``, scoring ``make(cfg)`` on the scenario with the overrides."""
        return self.keep(key, entry, lambda: score(make, scenario, overrides))

    def save(self) -> None:
        from swarmtrack.io import atomic_write_json

        atomic_write_json(self.path, dict(sorted(self.entries.items())))


def run_entry(folder: Path, label: str) -> dict:
    """What an entry records of a run folder's latest checkpoint: the row, the run, its seed and steps, and
    the checkpoint's SHA-256."""
    from swarmtrack.train import RunSpec
    from swarmtrack.train.checkpoint import checkpoint_digest, checkpoint_steps, latest_checkpoint

    ckpt, spec = latest_checkpoint(folder), RunSpec.load(folder)
    steps = checkpoint_steps(ckpt)
    entry = {"label": label, "run": folder.relative_to(ROOT).as_posix(), "seed": spec.seed, "steps": steps,
             "budget": spec.train.total_steps, "sha256": checkpoint_digest(ckpt)}
    if (seconds := training_seconds(folder, steps)) is not None:
        entry["train_seconds"] = seconds
    return entry


def training_seconds(folder: Path, steps: int) -> float | None:
    """A run's seconds of training up to its checkpoint at ``steps`` (metrics.csv's wall_time, summed over
    resumes), or None where its metrics do not reach that checkpoint."""
    from swarmtrack.errors import SwarmtrackError
    from swarmtrack.eval.figures import read_metrics
    from swarmtrack.layout import METRICS_FILE

    if not (folder / METRICS_FILE).exists():
        return None
    try:
        metrics = read_metrics(folder)
        at = np.flatnonzero(metrics["env_steps"] == steps)
        return float(metrics["wall_time"][at[-1]]) if len(at) else None
    except (KeyError, ValueError) as exc:  # a file edited by hand, or not this project's
        raise SwarmtrackError(f"{folder / METRICS_FILE}: no readable env_steps and wall_time ({exc})") from None


def trained_policy(folder: Path):
    """cfg -> the run folder's policy at its latest checkpoint, acting on cfg's environment."""
    from swarmtrack.train import load_trained_policy
    from swarmtrack.train.checkpoint import latest_checkpoint

    ckpt = latest_checkpoint(folder)
    return lambda cfg: load_trained_policy(folder, deterministic=True, checkpoint=ckpt, env=cfg)[1]


def reference_policy(name: str):
    from swarmtrack.policies import make_policy

    return lambda cfg: make_policy(name, cfg, seed=0)


TRANSFER_RECORD = RESULTS / "transfer.json"
CARRIED = "as printed in results/transfer.md before the record began (success to 3 decimals, targets to 2)"


def carried_transfer(table: Path) -> dict[str, dict]:
    """The learned cells of a transfer.md made before the record began, as entries: each seed's success and
    targets as printed, the seeds numbered in their folders' order (0 up: learning_ablation.json has the
    same 3v3 numbers under those seeds) and their steps from the page's list. The one fine-tuned cell came
    from seed 0, the first that ``finetune`` runs. References are not carried: they are measured again."""
    if not table.exists():
        return {}
    text = table.read_text()
    steps = {label: [int(x.replace(",", "")) for x in line.split(" at ", 1)[1].removesuffix(" steps.").split(", ")]
             for line in text.splitlines() for label in SET_ROWS.values() if line.startswith(f"- {label}: ")}
    folders = {label: prefix for prefix, label in SET_ROWS.items()}
    tables = [block for block in text.split("\n\n") if block.startswith("| scenario |")]
    values: dict[tuple[str, str], dict[str, list[float]]] = {}
    means: dict[tuple[str, str], dict[str, float]] = {}  # each cell's printed mean, of the unrounded seeds
    for block, key in zip(tables, ("success", "targets"), strict=True):
        header, _, *body = block.splitlines()
        labels = [c.strip() for c in header.strip("|").split("|")]
        for line in body:
            cells = dict(zip(labels, (c.strip() for c in line.strip("|").split("|")), strict=True))
            for label in (*folders, FINETUNED):
                if cells.get(label, "–") != "–":
                    mean, _, seeds = cells[label].partition(" (")
                    values.setdefault((label, cells["scenario"]), {})[key] = [
                        float(v) for v in (seeds.rstrip(")").split() if seeds else [mean])]
                    means.setdefault((label, cells["scenario"]), {})[key] = float(mean)
    entries = {}
    for (label, scenario), cell_values in values.items():
        for seed, (success, targets) in enumerate(zip(cell_values["success"], cell_values["targets"], strict=True)):
            if label == FINETUNED:
                run = f"runs/finetune/{next(iter(SET_ROWS))}_seed{seed}_to_{scenario}"
                entry = {"label": label, "run": run, "seed": seed}
            else:
                run = f"runs/ablation/{folders[label]}_seed{seed}"
                entry = {"label": label, "run": run, "seed": seed, "steps": steps[label][seed]}
            entries[record_key(run, scenario)] = {**entry, "scenario": scenario, "success": success,
                                               "targets": targets, "carried": CARRIED,
                                               "cell_mean": means[(label, scenario)]}
    return entries


def zero_shot() -> int:
    """Evaluate what the record lacks, then write results/transfer.md and .png from the record."""
    record = EvaluationRecord(TRANSFER_RECORD, carried=lambda: carried_transfer(RESULTS / "transfer.md"))
    fmasac_sets = next(iter(SET_ROWS.values()))
    for label, folders in learned_runs().items():
        for folder in folders:
            entry = run_entry(folder, label)
            for scen_label, (scenario, overrides) in SCENARIOS.items():
                record.measure(record_key(folder, scen_label), {**entry, "scenario": scen_label},
                               trained_policy(folder), scenario, overrides)
            for scenario in FINETUNE_SCENARIOS:  # the fine-tuned twin on its own size, once finished
                tuned = finetune_dir(folder, scenario)
                if label == fmasac_sets and finished(tuned):
                    tuned_entry = run_entry(tuned, FINETUNED)
                    record.measure(record_key(tuned, scenario), {**tuned_entry, "scenario": scenario},
                                   trained_policy(tuned), scenario, {})
    for ref in REFERENCES:
        for scen_label, (scenario, overrides) in SCENARIOS.items():
            record.measure(record_key(ref, scen_label), {"label": ref, "scenario": scen_label}, reference_policy(ref),
                           scenario, overrides)
    rows, steps = transfer_rows(record.entries)
    write_table(rows, steps)
    write_figure(rows)
    return 0


def transfer_rows(entries: dict[str, dict]) -> tuple[dict[str, dict[str, list[dict]]], dict[str, list[int]]]:
    """(label -> scenario -> its seeds' entries, in seed order; label -> each seed's steps) from the record,
    the columns in the table's order: FMASAC, its fine-tuned twins, MAPPO, MADDPG, then the references."""
    labels = [*list(SET_ROWS.values())[:1], FINETUNED, *list(SET_ROWS.values())[1:], *REFERENCES]
    rows = {label: {scen: sorted((e for e in entries.values() if e["label"] == label and e["scenario"] == scen),
                                 key=lambda e: e.get("seed", 0)) for scen in SCENARIOS} for label in labels}
    rows = {label: {scen: found for scen, found in by.items() if found} for label, by in rows.items()}
    rows = {label: by for label, by in rows.items() if by}
    steps = {label: [e["steps"] for e in by[next(iter(SCENARIOS))]] for label, by in rows.items()
             if label in SET_ROWS.values() and next(iter(SCENARIOS)) in by}
    return rows, steps


def main() -> int:
    import torch

    if sys.argv[1:] in (["sizes"], ["export"]):
        torch.set_num_threads(1)
        return sizes() if sys.argv[1] == "sizes" else export()
    if sys.argv[1:] == ["finetune"]:
        finetune()
    elif sys.argv[1:]:
        print("usage: python scripts/transfer.py [finetune | sizes | export]", file=sys.stderr)
        return 2
    torch.set_num_threads(1)
    return zero_shot()


SIZES = ("3v3", "5v5", "10v10")
SIZES_RECORD = RESULTS / "transfer_sizes.json"
PRETRAINED = ROOT / "pretrained"
ZERO_SHOT = "FMASAC trained on 3v3 (seed 3), zero-shot"
FINE_TUNED = f"FMASAC trained on 3v3 (seed 3), then {FINETUNE_STEPS // 1000}k steps on the size"
FINE_TUNED_NO_COLLISION = f"{FINE_TUNED} without the collision penalty"
# the 5v5 policies trained without the collision penalty (runs/sizes/), as a start for 10v10: unchanged, and
# fine-tuned for 300k steps (three in ten of a run) with the same flag, 10 episodes per minibatch and no SER.
# A fine-tune's folder names the 5v5 seed it started from: fine-tune seeds 0-2 from 5v5 seed 2, 3 and 4 from 3 and 4
FROM_5V5 = "fmasac_5v5_nocollision_seed*"
ZERO_SHOT_5V5 = "FMASAC trained on 5v5 without the collision penalty, zero-shot"
FINE_TUNED_5V5 = ("FMASAC trained on 5v5 without the collision penalty, then 300k steps on the size without it "
                  "(batch_size=10)")
# rows renamed after their entries were recorded: the name in a record -> the row's name now
RENAMED_ROWS = {
    "FMASAC trained on 5v5 without the collision penalty (seed 2), zero-shot": ZERO_SHOT_5V5,
    "FMASAC trained on 5v5 without the collision penalty (seed 2), then 300k steps on the size without it "
    "(batch_size=10)": FINE_TUNED_5V5}
# the same start with the pair penalty within 100 m (each 5v5 seed fine-tuned once, with the penalty's reach in
# the training reward only: reward_safe_distance=100)
FROM_5V5_SAFE100 = "fmasac_5v5_safe100_seed*"
FINE_TUNED_5V5_SAFE100 = ("FMASAC trained on 5v5 with the pair penalty within 100 m, then 300k steps on the size "
                          "with it (batch_size=10)")
# the 5v5 policies trained without the penalty, then 300k steps (no SER) with the pair penalty within 25 m at ten
# times the weight (reward_safe_distance=25 reward_pair_weight=10): can a policy that already finds and shares
# targets learn to keep clear of its teammates, where one trained so from scratch found fewer targets?
FINE_TUNED_5V5_SAFE25_X10 = ("FMASAC trained on 5v5 without the collision penalty, then 300k steps on the size with "
                             "the pair penalty within 25 m, ten times as large")
SIZE_SPECIFIC = "FMASAC trained on the size (defaults)"
SIZE_SPECIFIC_PAPER = "FMASAC trained on the size (paper's settings)"
# 10 episodes of 10v10 are about the 96 UAV-episodes of a 3v3 minibatch of 32, at a third of the update's cost
SIZE_SPECIFIC_B10 = "FMASAC trained on the size (defaults, batch_size=10)"
MAPPO_SIZE_SPECIFIC = "MAPPO trained on the size (defaults)"
# trained with the pair penalty confined to 1 m (safe_distance=1), evaluated on the standard size like every row
MAPPO_NO_COLLISION = "MAPPO trained on the size without the collision penalty"
FMASAC_NO_COLLISION = "FMASAC trained on the size without the collision penalty"
FMASAC_NO_COLLISION_B10 = f"{FMASAC_NO_COLLISION} (batch_size=10)"
# the same with one update every other episode: half the updates, the biggest part of a 10v10 run's time
FMASAC_NO_COLLISION_B10_HALF = f"{FMASAC_NO_COLLISION} (batch_size=10, updates_per_episode=0.5)"
# trained with the pair penalty acting within 200 m (d_o) or 100 m instead of 400 m: pairs may share a target if
# they keep that far apart
FMASAC_SAFE200 = "FMASAC trained on the size with the pair penalty within 200 m"
FMASAC_SAFE100 = "FMASAC trained on the size with the pair penalty within 100 m"
# within 25 m: a reach for keeping clear of each other only, not for spreading out
FMASAC_SAFE25 = "FMASAC trained on the size with the pair penalty within 25 m"
# the same reach with the penalty ten times as large (reward_pair_weight=10): is 25 m ignored for being cheap?
FMASAC_SAFE25_X10 = "FMASAC trained on the size with the pair penalty within 25 m, ten times as large"
MAPPO_SAFE200 = "MAPPO trained on the size with the pair penalty within 200 m"
MAPPO_SAFE100 = "MAPPO trained on the size with the pair penalty within 100 m"
MASAC_SIZE_SPECIFIC = "MASAC trained on the size (defaults)"
MASAC_SIZE_SPECIFIC_B10 = "MASAC trained on the size (defaults, batch_size=10)"
MADDPG_SIZE_SPECIFIC = "MADDPG trained on the size (defaults)"
MADDPG_SIZE_SPECIFIC_B10 = "MADDPG trained on the size (defaults, batch_size=10)"
# MADDPG's defaults before its critic read the UAVs' histories (--set critic_input=state). Its seed-0 runs were
# trained as maddpg_<size>[_b10]_seed0, then the defaults; the records hold them under the _state_ names.
MADDPG_STATE_CRITIC = "MADDPG trained on the size (critic on the state)"
MADDPG_STATE_CRITIC_B10 = "MADDPG trained on the size (critic on the state, batch_size=10)"
# label -> the run folders' name pattern under runs/sizes/ (SIZE: the size)
SIZE_RUNS = {SIZE_SPECIFIC: "fmasac_SIZE_seed*", SIZE_SPECIFIC_B10: "fmasac_SIZE_b10_seed*",
             FMASAC_NO_COLLISION: "fmasac_SIZE_nocollision_seed*",
             FMASAC_NO_COLLISION_B10: "fmasac_SIZE_b10_nocollision_seed*",
             FMASAC_NO_COLLISION_B10_HALF: "fmasac_SIZE_b10_half_nocollision_seed*",
             FMASAC_SAFE200: "fmasac_SIZE_safe200_seed*", FMASAC_SAFE100: "fmasac_SIZE_safe100_seed*",
             FMASAC_SAFE25: "fmasac_SIZE_safe25_seed*", FMASAC_SAFE25_X10: "fmasac_SIZE_safe25x10_seed*",
             MAPPO_SIZE_SPECIFIC: "mappo_SIZE_seed*", MAPPO_NO_COLLISION: "mappo_SIZE_nocollision_seed*",
             MAPPO_SAFE200: "mappo_SIZE_safe200_seed*", MAPPO_SAFE100: "mappo_SIZE_safe100_seed*",
             MASAC_SIZE_SPECIFIC: "masac_SIZE_seed*", MASAC_SIZE_SPECIFIC_B10: "masac_SIZE_b10_seed*",
             MADDPG_SIZE_SPECIFIC: "maddpg_SIZE_seed*", MADDPG_SIZE_SPECIFIC_B10: "maddpg_SIZE_b10_seed*",
             MADDPG_STATE_CRITIC: "maddpg_SIZE_state_seed*", MADDPG_STATE_CRITIC_B10: "maddpg_SIZE_b10_state_seed*"}

# label -> the fine-tuned run folders' name pattern under runs/finetune/ (SIZE: the size fine-tuned on)
FINETUNE_RUNS = {FINE_TUNED: "fmasac_3v3_defaults_to_SIZE_seed*",
                 FINE_TUNED_NO_COLLISION: "fmasac_3v3_defaults_to_SIZE_nocollision_seed*",
                 FINE_TUNED_5V5: f"{FROM_5V5}_to_SIZE_nocollision_300k_seed*",
                 FINE_TUNED_5V5_SAFE100: f"{FROM_5V5_SAFE100}_to_SIZE_safe100_300k_seed*",
                 FINE_TUNED_5V5_SAFE25_X10: f"{FROM_5V5}_to_SIZE_safe25x10_300k_seed*"}


# the learned rows of the sizes tables, in the order shown (transfer_sizes.md, tracking_behaviour_sizes.md)
LEARNED_SIZE_LABELS = (ZERO_SHOT, FINE_TUNED, FINE_TUNED_NO_COLLISION, *SIZE_RUNS, ZERO_SHOT_5V5, FINE_TUNED_5V5,
                       FINE_TUNED_5V5_SAFE100, FINE_TUNED_5V5_SAFE25_X10)


def record_key(policy: Path | str, size: str) -> str:
    """A record's key for one policy on one size: its run folder (relative to the project) or its name."""
    name = policy.relative_to(ROOT).as_posix() if isinstance(policy, Path) else policy
    return f"{name} on {size}"


def size_policies() -> list[tuple[str, Path, str]]:
    """(label, run folder, scenario) of every learned policy the sizes table evaluates, found on disk."""
    found = [(ZERO_SHOT, PRETRAINED / "fmasac_3v3_defaults", size) for size in SIZES]
    for size in SIZES:
        if size != "5v5":  # on 5v5 these are the size-specific row itself
            found += [(ZERO_SHOT_5V5, p, size) for p in sorted((ROOT / "runs" / "sizes").glob(FROM_5V5))]
        for label, pattern in FINETUNE_RUNS.items():
            found += [(label, p, size) for p in sorted(FINETUNE.glob(pattern.replace("SIZE", size)))]
        for label, pattern in SIZE_RUNS.items():
            found += [(label, p, size) for p in sorted((ROOT / "runs" / "sizes").glob(pattern.replace("SIZE", size)))]
        if size != "3v3":
            found.append((SIZE_SPECIFIC_PAPER, PRETRAINED / f"fmasac_{size}", size))
    # a run still training is left out until it finishes, as Table 5 leaves it out: its latest checkpoint is not
    # its result, and a table made while it trains would carry a passing number (an export is final as it is)
    return [(label, folder, size) for label, folder, size in found
            if (folder / "config.yaml").exists() and (folder.is_relative_to(PRETRAINED) or finished(folder))]


def sizes() -> int:
    """Evaluate what the record lacks (or holds for another checkpoint), then write the sizes table."""
    from swarmtrack.train.checkpoint import latest_checkpoint

    record = EvaluationRecord(SIZES_RECORD)
    for label, folder, size in size_policies():
        if latest_checkpoint(folder) is not None:
            record.measure(record_key(folder, size), {**run_entry(folder, label), "scenario": size},
                           trained_policy(folder), size, {})
    for ref in REFERENCES:
        for size in SIZES:
            record.measure(record_key(ref, size), {"label": ref, "scenario": size}, reference_policy(ref), size, {})
    write_sizes(record.entries)
    return 0


# the size-specific rows whose median seed goes to pretrained/, under these names: the best 10v10 and 5v5
# policies here, both trained without the collision penalty
EXPORTS = ((FMASAC_NO_COLLISION_B10, "10v10", "fmasac_10v10_nocollision"),
           (FMASAC_NO_COLLISION, "5v5", "fmasac_5v5_nocollision"),
           # the best 10v10 row: 5v5 without the penalty, then 300k steps of 10v10 without it
           (FINE_TUNED_5V5, "10v10", "fmasac_10v10_from_5v5_nocollision"))


def export() -> int:
    """``export_row`` for each of EXPORTS; 2 if any could not be exported (the others still are)."""
    return max(export_row(*row) for row in EXPORTS)


def median_seeds(entries: list[dict]) -> list[dict]:
    """The entries (one a seed) whose success is the seeds' median, the lower one for an even count, in seed
    order: when seeds tie there, each of them is the median seed."""
    ranked = sorted(entries, key=lambda r: (r["success"], r["seed"]))
    median = ranked[(len(ranked) - 1) // 2]["success"]
    return [r for r in ranked if r["success"] == median]


def export_row(label: str, size: str, name: str) -> int:
    """The median seed (by held-out success in the record, over the row's finished seeds) at its final
    checkpoint, as a pretrained folder, checked on new episodes and listed in pretrained/README.md. Its run
    folder must still be on disk, holding the checkpoint the record scored."""
    from swarmtrack.eval import EVAL_SEED
    from swarmtrack.eval.evaluate import evaluate
    from swarmtrack.experiments.pretrained import check_policy, export_policy, write_index
    from swarmtrack.io import read_json
    from swarmtrack.train import RunSpec, load_trained_policy
    from swarmtrack.train.checkpoint import checkpoint_digest, checkpoint_steps, latest_checkpoint

    record = read_json(SIZES_RECORD) if SIZES_RECORD.exists() else {}
    ranked = [r for r in record.values()
              if r["label"] == label and r["scenario"] == size and r["steps"] >= r["budget"]]
    if not ranked:
        print(f"no finished run of {label!r} on {size} is in the record: run `sizes` first", file=sys.stderr)
        return 2
    tied = median_seeds(ranked)
    median = tied[0]["success"]
    exported = latest_checkpoint(PRETRAINED / name)
    if exported is not None and checkpoint_digest(exported) in {r["sha256"] for r in tied}:
        print(f"pretrained/{name} already holds the median seed (success {median:.3f}, of {len(ranked)} seeds)")
        return 0

    def scored_checkpoint(entry: dict) -> Path | None:  # the checkpoint the record scored, if still on disk
        folder = ROOT / entry["run"]
        ckpt = latest_checkpoint(folder) if (folder / "config.yaml").exists() else None
        return ckpt if ckpt is not None and checkpoint_digest(ckpt) == entry["sha256"] else None

    chosen, ckpt = next(((r, c) for r in tied if (c := scored_checkpoint(r)) is not None), (None, None))
    if chosen is None:
        print(f"the median seed of {label!r} on {size} (seed {' or '.join(str(r['seed']) for r in tied)}, success "
              f"{median:.3f}, of {len(ranked)} seeds) is no longer on disk as the record scored it: nothing exported",
              file=sys.stderr)
        return 2
    seed, folder = chosen["seed"], ROOT / chosen["run"]
    spec, policy = load_trained_policy(folder, deterministic=True, checkpoint=ckpt)
    # on the run's own environment, as every pretrained folder: `--scenario 10v10` gives the standard reward's return
    held_out = evaluate(policy, spec.env_config, scenario=spec.scenario, overrides=spec.env_overrides,
                        policy_name=str(folder), episodes=EPISODES, seed=EVAL_SEED)
    out = export_policy(folder, PRETRAINED / name, ckpt, held_out)
    changed = {**spec.differences(RunSpec.from_settings(spec.algo, spec.scenario, spec.seed, {})), **spec.env_overrides}
    settings = "defaults, " + " ".join(f"{k}={v}" for k, v in sorted(changed.items()))
    write_index(PRETRAINED, [{**check_policy(out), "settings": settings, "seeds_in_row": len(ranked),
                              "env_steps": checkpoint_steps(ckpt), "state": "finished",
                              "row": "results/transfer_sizes.md"}])
    print(f"exported {folder.name} (seed {seed}, the median of {len(ranked)} seeds) -> {out}")
    return 0


def write_sizes(record: dict[str, dict]) -> None:
    """results/transfer_sizes.md and .png from the record: one column per size, one row per kind of policy."""
    from swarmtrack.io import atomic_write_bytes

    labels = [*LEARNED_SIZE_LABELS, SIZE_SPECIFIC_PAPER, *REFERENCES]
    rows = {label: {size: [r for r in record.values() if r["label"] == label and r["scenario"] == size]
                    for size in SIZES} for label in labels}
    rows = {label: by_size for label, by_size in rows.items() if any(by_size.values())}

    def steps(results: list[dict]) -> str:
        if not results or "steps" not in results[0]:
            return ""
        return "; ".join(f"seed {r['seed']}: {r['steps']:,}" + ("" if r["steps"] >= r["budget"] else
                                                                 f" of {r['budget']:,}") for r in results)

    lines = ["# Zero-shot, fine-tuned and size-specific policies on 3v3, 5v5 and 10v10", "",
             "Made by `python scripts/transfer.py sizes` from `results/transfer_sizes.json`, its record of every "
             "evaluation (with the SHA-256 of the checkpoint). Success rate, distinct targets tracked and mean return "
             "on the same 100 held-out episodes per size (seed 12345), the policy's most likely action; a learned "
             "cell is the mean over seeds, then each seed. The zero-shot policy is the exported 3v3 policy "
             "(`pretrained/fmasac_3v3_defaults`, today's defaults, 1,005,600 steps); the fine-tuned ones start from "
             f"it and train {FINETUNE_STEPS:,} steps on the size without the SER bonus (`swarmtrack train "
             "--init-from`); the size-specific ones train from scratch on the size, at their final checkpoint "
             "(steps below; a run still training is left out until it finishes); `batch_size=10` trains on "
             "10 episodes per minibatch instead of 32; \"without the collision penalty\" trains with `safe_distance=1` "
             "(the pair penalty only within 1 m; SER's reference distance moves with it), \"with the pair penalty "
             "within D m\" with `safe_distance=D` or `reward_safe_distance=D` (the same training, the reach in the "
             "training reward only), and each is evaluated, like every row, on the standard size, whose "
             "reward keeps the 400 m penalty (`collision_penalty.png` plots success against targets, and against "
             "return, as the reach shrinks). The 5v5 policies trained without the penalty are also shown "
             "unchanged on the other sizes, and fine-tuned from them for 300,000 steps of 10v10 (`--init-from`, with "
             "`batch_size=10 safe_distance=1 use_ser=false`; fine-tune seeds 0-2 from 5v5 seed 2, seeds 3 and 4 "
             "from 5v5 seeds 3 and 4), and likewise from the 5v5 policies trained with the "
             "penalty within 100 m (with `batch_size=10 reward_safe_distance=100 use_ser=false`: the reach in the "
             "training reward only). "
             "`results/transfer.md` has five 3v3 seeds of the zero-shot policies on more scenarios.", ""]
    bounds = {s: rows["oracle"][s][0]["bound"] for s in SIZES} if "oracle" in rows else {}
    for title, key, digits in (("Success rate", "success", 3), ("Distinct targets tracked (of m)", "targets", 2),
                               ("Mean return (what training maximises)", "return", 1)):
        lines += [f"{title}:", "", "| policy | " + " | ".join(SIZES) + " |", "|---|" + "---|" * len(SIZES)]
        lines += [f"| {label} | " + " | ".join(cell(by_size[s], key, digits) for s in SIZES) + " |"
                  for label, by_size in rows.items()]
        if key == "success":
            lines.append("| reachability bound | " + " | ".join(f"{bounds[s]:.2f}" if s in bounds else "–"
                                                              for s in SIZES) + " |")
        lines.append("")
    lines += table5_at_size(record, bounds)
    lines += ["Checkpoints evaluated (env steps):", ""]
    for label, by_size in rows.items():
        for size in SIZES:
            if shown := steps(by_size[size]):
                lines.append(f"- {label}, {size}: {shown}")
    lines.append("")
    atomic_write_bytes(RESULTS / "transfer_sizes.md", "\n".join(lines).encode())
    print(f"wrote {RESULTS / 'transfer_sizes.md'}")
    from_smaller = [ZERO_SHOT, FINE_TUNED, FINE_TUNED_NO_COLLISION, ZERO_SHOT_5V5, FINE_TUNED_5V5,
                    FINE_TUNED_5V5_SAFE100, FINE_TUNED_5V5_SAFE25_X10]
    write_figure({label: {s: v for s, v in by_size.items() if v} for label, by_size in rows.items()},
                 RESULTS / "transfer_sizes.png",
                 {"From a smaller swarm (zero-shot, fine-tuned), beside training on the size at the defaults":
                  [*from_smaller, SIZE_SPECIFIC, SIZE_SPECIFIC_B10],
                  "Trained on the size: each learner, and the pair penalty's reach in training":
                  [*SIZE_RUNS, SIZE_SPECIFIC_PAPER]})
    write_penalty_figure(record)


# Table 5's learners -> the size-specific rows that train them, in the order they are shown (each is one
# setting of today's defaults, or that with one flag); a learner with none is shown as not run
TABLE5_LEARNERS = {"fmasac": (SIZE_SPECIFIC, SIZE_SPECIFIC_B10, FMASAC_SAFE200, FMASAC_SAFE100, FMASAC_SAFE25,
                              FMASAC_SAFE25_X10, FMASAC_NO_COLLISION, FMASAC_NO_COLLISION_B10),
                   "mappo": (MAPPO_SIZE_SPECIFIC, MAPPO_SAFE200, MAPPO_SAFE100, MAPPO_NO_COLLISION),
                   "masac": (MASAC_SIZE_SPECIFIC, MASAC_SIZE_SPECIFIC_B10),
                   "maddpg": (MADDPG_SIZE_SPECIFIC, MADDPG_SIZE_SPECIFIC_B10, MADDPG_STATE_CRITIC,
                              MADDPG_STATE_CRITIC_B10)}
TABLE5_SEEDS = 5  # the paper's protocol


def table5_at_size(record: dict[str, dict], bounds: dict[str, float]) -> list[str]:
    """Table 5's 5v5 and 10v10 rows for the learners trained on the size: finished seeds only, the mean
    with its percentile-bootstrap interval, beside the paper's numbers and the bound."""
    from swarmtrack.experiments.results import PAPER_TABLE5
    from swarmtrack.experiments.stats import bootstrap_ci

    lines = ["Table 5 on 5v5 and 10v10, each learner trained on the size (finished runs only; the paper's "
             f"protocol is {TABLE5_SEEDS} seeds of 1,005,000 steps; the interval is the percentile bootstrap over "
             "seeds, too narrow with 2 or 3 of them). Rows that are short of seeds, or empty, are so for compute, "
             "and runs are ranked FMASAC and MAPPO first, then the rest. The training time is each seed's "
             "wall_time at its final checkpoint (its metrics.csv), on one core of a 2-core machine with one or two "
             "other runs beside it, where the record has it; `docs/speed.md` gives the times of the runs measured "
             "before the record kept them. `results/REPORT.md` has the same table for the paper's settings. Our "
             "targets tracked are distinct targets, each counted once however many UAVs hold it; the paper's equal "
             "its success rate times n in every row of its Table 5, a count of successful UAVs, so "
             "they say nothing of how many distinct targets its UAVs held. Its FMASAC returns are about half our "
             "oracle's on each size (" + ", ".join(
                 f"{PAPER_TABLE5[size]['fmasac'][0] / record[record_key('oracle', size)]['return']:.2f} on {size}"
                 for size in SIZES) + "), near what a reward of half our scale would give a policy that tracks "
             "nearly every target, so read returns against the other rows here rather than against the paper's.",
             "",
             "| scenario | learner | setting | seeds | training, minutes | success [95% CI] | paper | targets "
             "tracked | paper | return | paper | bound |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for size in SIZES[1:]:
        shown_bound = f"{bounds[size]:.2f}" if size in bounds else "–"
        for learner, labels in TABLE5_LEARNERS.items():
            paper_return, paper_std, paper_targets, paper_success = PAPER_TABLE5[size][learner]
            paper = (f"{paper_success:.3f}", f"{paper_targets}", f"{paper_return} ± {paper_std}")
            done = {label: sorted((r for r in record.values() if r["label"] == label and r["scenario"] == size
                                   and r["steps"] >= r["budget"]), key=lambda r: r["seed"]) for label in labels}
            done = {label: results for label, results in done.items() if results}
            if not done:
                lines.append(f"| {size} | {learner} | – | 0 of {TABLE5_SEEDS} | | not run | {paper[0]} | | "
                             f"{paper[1]} | | {paper[2]} | {shown_bound} |")
            for label, results in done.items():
                success = [r["success"] for r in results]
                low, high = bootstrap_ci(success)
                interval = "" if len(success) < 2 else f" [{low:.3f}, {high:.3f}]"
                setting = label.split(" trained on the size", 1)[1].strip()
                setting = setting[1:-1] if setting.startswith("(") else setting  # "(defaults)" -> "defaults"
                seeds = " ".join(str(r["seed"]) for r in results)
                lines.append(f"| {size} | {learner} | {setting} | {len(results)} of {TABLE5_SEEDS} ({seeds}) | "
                             f"{training_minutes(results)} | {np.mean(success):.3f}{interval} | {paper[0]} | "
                             f"{np.mean([r['targets'] for r in results]):.2f} | {paper[1]} | "
                             f"{np.mean([r['return'] for r in results]):.1f} | {paper[2]} | {shown_bound} |")
    return [*lines, ""]


def training_minutes(results: list[dict]) -> str:
    """The range of the seeds' recorded training times in minutes, and how many seeds have one ("" if none)."""
    minutes = [r["train_seconds"] / 60 for r in results if "train_seconds" in r]
    if not minutes:
        return ""
    shown = f"{min(minutes):.0f}" if round(min(minutes)) == round(max(minutes)) else \
        f"{min(minutes):.0f}-{max(minutes):.0f}"
    return shown if len(minutes) == 1 == len(results) else f"{shown} ({len(minutes)} of {len(results)} seeds)"


def cell(results: list[dict] | None, key: str, digits: int) -> str:
    if not results:
        return "–"
    values = [r[key] for r in results]
    # a cell carried whole keeps its printed mean: the mean of the rounded seeds can differ in the last digit
    printed = {r.get("cell_mean", {}).get(key) for r in results}
    mean = f"{printed.pop() if len(printed) == 1 and None not in printed else np.mean(values):.{digits}f}"
    return mean if len(values) == 1 else f"{mean} ({' '.join(f'{v:.{digits}f}' for v in values)})"


def write_table(rows: dict[str, dict[str, list[dict]]], steps: dict[str, list[int]]) -> None:
    from swarmtrack.io import atomic_write_bytes

    bounds = {s: rows["oracle"][s][0]["bound"] for s in SCENARIOS}
    lines = ["# Zero-shot transfer across swarm sizes", "",
             "Made by `python scripts/transfer.py`. Success rate (and distinct targets tracked) on the same 100 "
             "held-out episodes per scenario (seed 12345), the policy's most likely action. The zero-shot policies "
             "were trained on 3v3 only, with entity-set networks (`--set encoder=sets target_memory=true`), and "
             "act unchanged on every row: one set of weights for any number of UAVs and targets. The fine-tuned "
             f"column starts from such a policy and trains {FINETUNE_STEPS:,} steps on the row's own size "
             "(`train --init-from`, without the SER bonus; `python scripts/transfer.py finetune`). Each learned "
             "cell is the mean over seeds, then each seed.", ""]
    for label, s in steps.items():
        lines.append(f"- {label}: seeds' checkpoints at {', '.join(f'{x:,}' for x in s)} steps.")
    if FINETUNED in rows:
        from swarmtrack.tables import counted

        tuned = ", ".join(f"{scen} ({counted(len(r), 'seed')})" for scen, r in rows[FINETUNED].items())
        lines.append(f"- {FINETUNED}: {tuned}, each from the 3v3 seed of the same number at its last checkpoint.")
    header = ["scenario", "bound", *rows.keys()]
    lines += ["", "Success rate:", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for scen in SCENARIOS:
        cells = " | ".join(cell(rows[p].get(scen), "success", 3) for p in rows)
        lines.append(f"| {scen} | {bounds[scen]:.2f} | {cells} |")
    lines += ["", "Distinct targets tracked (of m):", "", "| " + " | ".join(h for h in header if h != "bound") + " |",
              "|" + "---|" * (len(header) - 1)]
    for scen in SCENARIOS:
        lines.append(f"| {scen} | " + " | ".join(cell(rows[p].get(scen), "targets", 2) for p in rows) + " |")
    if FINETUNED not in rows:
        lines += ["", f"No fine-tuned run has finished yet (`python scripts/transfer.py finetune`: "
                  f"{FINETUNE_STEPS:,} steps on each of {', '.join(FINETUNE_SCENARIOS)} from each 3v3 FMASAC run)."]
    lines += ["", "Size-specific and fine-tuned policies on 5v5 and 10v10, beside the exported 3v3 policy: "
              "`results/transfer_sizes.md` (`python scripts/transfer.py sizes`).", ""]
    atomic_write_bytes(RESULTS / "transfer.md", "\n".join(lines).encode())
    print(f"wrote {RESULTS / 'transfer.md'}")


# marker per learner, so that rows of one learner read as a family whatever their colour
MARKERS = {"FMASAC": "o", "MAPPO": "^", "MASAC": "v", "MADDPG": "D"}
REFERENCE_COLOURS = {"greedy": "0.65", "tracker": "0.35", "oracle": "black"}


def plot_sizes(ax, by_size: dict[str, list[dict]], name: str, style: str, colour) -> None:
    """One row's mean success on each size it has, as a line, with each seed as a dot."""
    shown = [k for k, s in enumerate(SIZES) if by_size.get(s)]
    ax.plot(shown, [np.mean([r["success"] for r in by_size[SIZES[k]]]) for k in shown], style, label=name,
            color=colour)
    for k, s in enumerate(SIZES):
        if len(by_size.get(s, [])) > 1:
            ax.plot([k] * len(by_size[s]), [r["success"] for r in by_size[s]], ".", color=colour, alpha=0.5)


def write_figure(rows: dict[str, dict[str, list[dict]]], dest: Path = RESULTS / "transfer.png",
                 panels: dict[str, list[str]] | None = None) -> None:
    """Success against swarm size, one line per row (its mean over seeds, each seed a dot); ``panels`` maps each
    panel's title to the rows it shows, the reference policies on every panel."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    panels = panels or {"Trained on 3v3, evaluated on larger swarms": [name for name in rows if name not in REFERENCES]}
    fig = Figure(figsize=(12.0, 0.4 + 4.4 * len(panels)), dpi=120)
    # tab20's pairs, dark ones first, less its greys (the reference policies' colours): 18 distinct colours
    palette = [colormaps["tab20"].colors[k] for k in (*range(0, 20, 2), *range(1, 20, 2)) if k not in (14, 15)]
    for ax, (title, names) in zip(fig.subplots(len(panels), 1, squeeze=False)[:, 0], panels.items(), strict=True):
        for i, name in enumerate(name for name in names if name in rows):
            plot_sizes(ax, rows[name], name, "-" + MARKERS.get(name.split()[0], "o"), palette[i % len(palette)])
        for name, colour in REFERENCE_COLOURS.items():
            if name in rows:
                plot_sizes(ax, rows[name], name, "--s", colour)
        ax.set_xticks(range(len(SIZES)), [f"{s}\n(n = m = {s.split('v')[0]})" for s in SIZES])
        ax.set_ylim(-0.03, 1.03)  # a policy at 0 stays visible above the axis
        ax.set_ylabel("held-out success rate")
        ax.set_title(textwrap.fill(title, 70), fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))  # beside the axes, hiding no line
    # a fixed frame, not tight_layout: the legends' width would squeeze the axes to nothing; the saved picture is
    # then cropped to what is drawn, so a narrow legend leaves no blank margin
    fig.subplots_adjust(left=0.07, right=0.45, top=1 - 0.5 / fig.get_figheight(),
                        bottom=0.55 / fig.get_figheight(), hspace=0.4)
    fig.savefig(dest, bbox_inches="tight", pad_inches=0.15)
    print(f"wrote {dest}")


# the pair penalty's reach in training (safe_distance, metres; 400 is the environment's) -> each learner's rows
# trained with it, per size; all are evaluated on the standard size, whose reward keeps the 400 m penalty
PENALTY_REACH = {"FMASAC": {400: (SIZE_SPECIFIC, SIZE_SPECIFIC_B10), 200: (FMASAC_SAFE200,), 100: (FMASAC_SAFE100,),
                            25: (FMASAC_SAFE25,), 1: (FMASAC_NO_COLLISION, FMASAC_NO_COLLISION_B10)},
                 "MAPPO": {400: (MAPPO_SIZE_SPECIFIC,), 200: (MAPPO_SAFE200,), 100: (MAPPO_SAFE100,),
                           1: (MAPPO_NO_COLLISION,)}}


def penalty_points(record: dict[str, dict], learner: str, size: str) -> list[tuple[int, list[dict]]]:
    """(reach, the finished seeds' entries) for each reach of PENALTY_REACH that has one on the size, widest
    first."""
    points = []
    for reach, labels in sorted(PENALTY_REACH[learner].items(), reverse=True):
        done = [r for r in record.values() if r["label"] in labels and r["scenario"] == size
                and r["steps"] >= r["budget"]]
        if done:
            points.append((reach, done))
    return points


def write_penalty_figure(record: dict[str, dict], dest: Path | None = None) -> None:
    """Success against distinct targets (top) and against the standard return (bottom) on 5v5 and 10v10 as the
    pair penalty's reach shrinks in training: each learner a line from 400 m (the defaults) to 1 m (none), each
    seed a dot, the tracker, the oracle and the pooled planners beside them."""
    from matplotlib.figure import Figure

    dest = RESULTS / "collision_penalty.png" if dest is None else dest
    fig = Figure(figsize=(10.0, 8.4), dpi=120)
    axes = fig.subplots(2, 2)
    for row, (key, what) in enumerate((("targets", "distinct targets tracked"),
                                       ("return", "return under the standard reward"))):
        for ax, size in zip(axes[row], SIZES[1:], strict=True):
            for learner, colour, offset, align in (("FMASAC", "tab:blue", (8, -4), "left"),
                                                   ("MAPPO", "tab:orange", (-8, -4), "right")):
                points = penalty_points(record, learner, size)
                xs = [np.mean([r[key] for r in done]) for _, done in points]
                ys = [np.mean([r["success"] for r in done]) for _, done in points]
                ax.plot(xs, ys, "-o", color=colour, label=f"{learner} (mean over seeds)")
                for i, ((reach, done), x, y) in enumerate(zip(points, xs, ys, strict=True)):
                    ax.plot([r[key] for r in done], [r["success"] for r in done], ".", color=colour, alpha=0.4)
                    # every other label a line higher: neighbouring reaches can share a success rate
                    ax.annotate(f"{reach} m" if reach > 1 else "none", (x, y), textcoords="offset points",
                                xytext=(offset[0], offset[1] + 10 * (i % 2)), ha=align, fontsize=8, color=colour)
            for ref, marker in (("tracker", "s"), ("oracle", "*"), ("pooled", "P"), ("pooled-share", "X")):
                entry = record.get(record_key(ref, size))
                if entry:
                    ax.plot(entry[key], entry["success"], marker, color="grey", ms=9, label=ref)
            m = int(size.split("v")[1])
            if key == "targets":
                # n = m: a swarm that never puts two UAVs on one target has success at most targets / m
                ax.plot([0, m], [0, 1], ":", color="grey", lw=1, label="one UAV per target")
                ax.set_xlim(0, m)
            else:
                ax.set_xlim(left=0)
            ax.set_ylim(0.4, 1.02)
            ax.set_xlabel(f"{what} (of {m})" if key == "targets" else what)
            ax.set_title(f"{size}: the pair penalty's reach in training")
            ax.grid(alpha=0.3)
        axes[row][0].set_ylabel("held-out success rate")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8)  # the top panels have every entry
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(dest)
    print(f"wrote {dest}")


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "src"))
    from swarmtrack.errors import exit_status

    sys.exit(exit_status(main, "transfer.py"))
