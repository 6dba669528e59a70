"""Where learned policies lose against the tracker: finding targets, holding them, or sharing them.

    python scripts/tracking_behaviour.py train     # the ladder's 1v1 runs (resumable, niced)
    python scripts/tracking_behaviour.py table     # results/tracking_behaviour.md
    python scripts/tracking_behaviour.py sizes     # results/tracking_behaviour_sizes.md (5v5 and 10v10)
    python scripts/tracking_behaviour.py sharing   # results/tracker_sharing.md: what the reward pays for sharing
    python scripts/tracking_behaviour.py terms     # results/return_terms.md: where each policy's return comes from
    python scripts/tracking_behaviour.py separation  # results/separation.md: how close the UAVs come to each other

Every number comes from the same held-out episodes (evaluation seed 12345, 100 episodes) as the learning
ablation, with learned policies acting on their most likely action. Per UAV-step, "tracking" means some
target within the 200 m sensing range and "near a teammate" another UAV within the 400 m safe distance.
The 3v3 rows read the final checkpoints of the learning ablation's runs
(``scripts/learning_ablation.py``), the 1v1 rows those of this script's ladder runs; ``table`` keeps
every measurement in ``results/tracking_behaviour.json`` with the SHA-256 of its checkpoint, so that it
can be re-made once those folders are gone. Nothing is typed by hand. ``sizes`` does the same on 5v5 and
10v10 for the policies of ``scripts/transfer.py sizes`` (the 3v3 policy zero-shot, fine-tuned and size-
specific runs, each at its final checkpoint), all on the standard preset, whatever environment settings
a run trained with; it keeps every measurement in ``results/tracking_behaviour_sizes.json`` with the
SHA-256 of its checkpoint, so the table outlives the run folders. ``sharing`` measures one switch of one
hand rule on the three sizes: the tracker with and without ``shadow`` (a UAV with no target of its own
follows the one it saw last, a teammate's included), so that the reward's price for two UAVs on one
target is seen with nothing learned. ``terms`` splits each policy's return into the reward's terms
(tracking, the pair penalty, and how much of that is paid while the UAV tracks, the boundary), for the
references, that tracker switch, the exported 3v3 policy and the size-specific runs on disk, kept in
``results/return_terms.json`` as ``sizes`` keeps its own.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from swarmtrack.tables import fixed

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
import learning_ablation as ablation  # noqa: E402  (the 3v3 run folders and their settings)

LADDER = ROOT.parent / "runs" / "ladder"
ONE_V_ONE = {"n_uavs": 1, "n_targets": 1}  # the 3v3 map and spawn square, one UAV and one target
LADDER_RUNS = {"mappo_1v1": ("mappo", 500_000, ablation.MAPPO_BODY64),
               "fmasac_1v1": ("fmasac", 500_000, ablation.RELABEL)}
REFERENCES = ("random", "greedy", "tracker", "oracle")
# on 5v5 and 10v10 also the planners over every UAV's sightings: one UAV per target, and with sharing
SIZE_REFERENCES = (*REFERENCES, "pooled", "pooled-share")
ABLATION_ROWS = ("+ SER relabelled, 1M steps", "+ SER relabelled, target memory", "+ individual credit",
                 "mappo + body, 64 episodes/rollout", "mappo + body, 64/rollout, target memory",
                 "mappo + body, 64/rollout, individual credit")


def behaviour(metrics, cfg) -> dict[str, float]:
    """Finding, holding and sharing statistics of a batch of held-out episodes."""
    tracking = metrics.nearest_target_distance <= cfg.obs_range  # [T, B, n]
    near = metrics.nearest_uav_distance <= cfg.safe_distance
    steps = tracking.sum(0)  # [B, n]
    sighted = tracking.any(0)
    first = np.where(sighted, tracking.argmax(0), cfg.episode_limit)
    lost = tracking[:-1] & ~tracking[1:]  # tracking at t, not at t + 1
    alone, crowded = tracking[:-1] & ~near[:-1], tracking[:-1] & near[:-1]
    held = steps[sighted] / (cfg.episode_limit - first[sighted])
    return {"success": metrics.success_rate, "targets": float(metrics.tracked_targets.mean()),
            "return": float(metrics.returns.mean()), "first_30": float(np.mean(first < 30)),
            "held": float(held.mean()) if held.size else float("nan"),
            "lose_alone": float(lost[alone].mean()) if alone.any() else float("nan"),
            "lose_near": float(lost[crowded].mean()) if crowded.any() else float("nan"),
            "near_share": float(near[tracking].mean()) if tracking.any() and cfg.n_uavs > 1 else float("nan")}


def measure(policy, cfg) -> dict[str, float]:
    from swarmtrack.eval import EVAL_SEED, run_episodes

    return behaviour(run_episodes(policy, cfg, episodes=100, seed=EVAL_SEED), cfg)


def final_checkpoints(folders: list[Path], steps: int) -> list[tuple[Path, Path]]:
    found = [(f, ablation.checkpoint_at(f, steps)) for f in folders if (f / "config.yaml").exists()]
    return [(f, c) for f, c in found if c is not None]


COLUMNS = (("success", "success", 3), ("targets", "targets tracked", 2), ("return", "return", 0),
           ("first_30", "sighted a target in the first 30 steps", 2),
           ("held", "share of steps tracking after first sight", 2),
           ("lose_alone", "P(lose the target next step), no teammate within 400 m", 3),
           ("lose_near", "the same, a teammate within 400 m", 3),
           ("near_share", "share of tracking steps with a teammate within 400 m", 2))


def markdown(title: str, rows: list[tuple[str, str, dict[str, float]]], columns=COLUMNS) -> list[str]:
    head = "| policy | seeds | " + " | ".join(c[1] for c in columns) + " |"
    lines = [f"## {title}", "", head, "|" + "---|" * (len(columns) + 2)]
    for label, seeds, s in rows:
        cells = " | ".join("" if np.isnan(s[k]) else fixed(s[k], d) for k, _, d in columns)
        lines.append(f"| {label} | {seeds} | {cells} |")
    return lines + [""]


TABLE_RECORD = ROOT.parent / "results" / "tracking_behaviour.json"
TABLE = TABLE_RECORD.with_suffix(".md")
ONE_V_ONE_TITLE = "1v1 (3v3's map, one UAV, one target)"


def table() -> None:
    """Measure what the record lacks (or holds for another checkpoint) of the ablation's and the ladder's runs on
    disk, then write the 3v3 and 1v1 table from the record."""
    import transfer

    from swarmtrack.env import make_config
    from swarmtrack.io import atomic_write_bytes
    from swarmtrack.train import RunSpec, load_trained_policy
    from swarmtrack.train.checkpoint import checkpoint_digest

    def stats(make):
        return lambda: {"stats": measure(*make())}

    def trained(folder: Path, ckpt: Path):  # on the run's own environment, as its learning_ablation row
        spec, policy = load_trained_policy(folder, deterministic=True, checkpoint=ckpt)
        return policy, spec.env_config

    record = transfer.EvaluationRecord(
        TABLE_RECORD, carried=lambda: carried_entries(TABLE.read_text()) if TABLE.exists() else {})
    runs = {"3v3": [(name, folder, ckpt) for name in (*ABLATION_ROWS, *ablation.BASELINE_ROWS)
                    for folder, ckpt in final_checkpoints([ablation.run_dir(name, s) for s in ablation.SEEDS],
                                                          ablation.VARIANTS[name][1])],
            ONE_V_ONE_TITLE: [(name, folder, ckpt) for name in LADDER_RUNS
                              for folder, ckpt in final_checkpoints([LADDER / f"{name}_seed0"], LADDER_RUNS[name][1])]}
    found = {title: [(label, folder, ckpt, RunSpec.load(folder).seed) for label, folder, ckpt in rows]
             for title, rows in runs.items()}
    carried = give_way_on_disk(record, [(label, title, seed) for title, rows in found.items()
                                        for label, _, _, seed in rows])
    for title, cfg in (("3v3", make_config("3v3")), (ONE_V_ONE_TITLE, make_config("3v3", **ONE_V_ONE))):
        for name in REFERENCES:
            record.keep(transfer.record_key(name, title), {"label": name, "scenario": title, "seeds": []},
                        stats(lambda name=name, cfg=cfg: (transfer.reference_policy(name)(cfg), cfg)))
        for label, folder, ckpt, seed in found[title]:
            if (label, title, seed) not in carried:
                record.keep(transfer.record_key(folder, title),
                            {"label": label, "scenario": title, "seeds": [seed], "sha256": checkpoint_digest(ckpt)},
                            stats(lambda folder=folder, ckpt=ckpt: trained(folder, ckpt)))
    record.save()  # the carried rows given way
    labels = [*REFERENCES, *ABLATION_ROWS, *ablation.BASELINE_ROWS, *LADDER_RUNS]
    lines = ["# Finding, holding and sharing targets", "",
             "Made by `python scripts/tracking_behaviour.py table` from `results/tracking_behaviour.json`, its "
             "record of every measurement (with the SHA-256 of the checkpoint). Held-out episodes (seed 12345, 100 "
             "episodes); learned rows are the mean over their seeds' final checkpoints (those of "
             "`learning_ablation.md`), each on its run's own environment. Rows measured before the record began, "
             "whose run folders were gone by then, are carried at the precision this table printed them. "
             "`targets tracked` is the number of distinct targets some UAV kept in range for more than 70 steps; "
             "`success` counts UAVs, so two UAVs on one target both succeed.", ""]
    for title in runs:
        lines += markdown(title, record_rows(record.entries, labels, title, COLUMNS))
    atomic_write_bytes(TABLE, "\n".join(lines).encode())
    print("\n".join(lines))


def give_way_on_disk(record, on_disk: list[tuple[str, str, int]]) -> set[tuple[str, str, int]]:
    """Drop each carried row of the record whose seeds are all on disk now, (label, scenario, seed) each, to be
    measured again from its runs; return the (label, scenario, seed) that the remaining carried rows stand for."""
    present = set(on_disk)
    for key, entry in list(record.entries.items()):
        if entry.get("carried") and {(entry["label"], entry["scenario"], s) for s in entry["seeds"]} <= present:
            del record.entries[key]
    return {(e["label"], e["scenario"], s) for e in record.entries.values() if e.get("carried") for s in e["seeds"]}


SIZES_RECORD = ROOT.parent / "results" / "tracking_behaviour_sizes.json"
SIZES_TABLE = SIZES_RECORD.with_suffix(".md")


def carried_entries(table: str) -> dict[str, dict]:
    """The learned rows of a tracking_behaviour_sizes.md written before its record existed, as entries of
    the record, at the precision printed: their run folders were gone when the record began."""
    keys = [k for k, _, _ in COLUMNS]
    entries, size = {}, None
    for line in table.splitlines():
        if line.startswith("## "):
            size = line[3:].strip()
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if size and len(cells) == len(keys) + 2 and cells[1] and cells[1][0].isdigit():
            label, seeds = cells[0], [int(x) for x in cells[1].split()]
            stats = {k: float(v) if v else float("nan") for k, v in zip(keys, cells[2:], strict=True)}
            entries[f"{label} on {size}, seeds {cells[1]} (carried as printed)"] = {
                "label": label, "scenario": size, "seeds": seeds, "stats": stats, "carried": True}
    return entries


def sizes() -> None:
    """Measure what the record lacks (or holds for another checkpoint), then write the table from it."""
    import transfer

    from swarmtrack.env import make_config
    from swarmtrack.train import RunSpec
    from swarmtrack.train.checkpoint import checkpoint_digest, latest_checkpoint

    def stats(policy_of, cfg):  # the record's scores of one policy: what `measure` returns
        return lambda: {"stats": measure(policy_of(cfg), cfg)}

    record = transfer.EvaluationRecord(
        SIZES_RECORD, carried=lambda: carried_entries(SIZES_TABLE.read_text()) if SIZES_TABLE.exists() else {})
    found = [(label, folder, size, RunSpec.load(folder).seed) for label, folder, size in transfer.size_policies()]
    carried = give_way_on_disk(record, [(label, size, seed) for label, _, size, seed in found])
    for size in ("5v5", "10v10"):
        cfg = make_config(size)
        for name in SIZE_REFERENCES:
            record.keep(transfer.record_key(name, size), {"label": name, "scenario": size, "seeds": []},
                        stats(transfer.reference_policy(name), cfg))
        for label, folder, sz, seed in found:
            ckpt = latest_checkpoint(folder)
            if sz != size or label == transfer.SIZE_SPECIFIC_PAPER or ckpt is None or (label, sz, seed) in carried:
                continue  # the paper's settings track nothing; a carried row already stands for this seed
            record.keep(transfer.record_key(folder, size),
                        {"label": label, "scenario": size, "seeds": [seed], "sha256": checkpoint_digest(ckpt)},
                        stats(transfer.trained_policy(folder), cfg))
    record.save()  # the carried rows given way
    write_sizes(record.entries, [*SIZE_REFERENCES, *transfer.LEARNED_SIZE_LABELS])


def write_sizes(record: dict[str, dict], labels: list[str]) -> None:
    """tracking_behaviour_sizes.md from the record: per size, a row per label, the seed-weighted mean."""
    from swarmtrack.io import atomic_write_bytes

    lines = ["# Finding, holding and sharing targets on 5v5 and 10v10", "",
             "Made by `python scripts/tracking_behaviour.py sizes` from `results/tracking_behaviour_sizes.json`, "
             "its record of every measurement (with the SHA-256 of the checkpoint), with the columns of "
             "`tracking_behaviour.md`, on the standard presets' held-out episodes (seed 12345, 100 episodes). "
             "Learned rows are the mean over their seeds' final checkpoints (the policies and steps of "
             "`transfer_sizes.md`). Rows measured before the record began, whose run folders were gone by then, "
             "are carried at the precision this table printed them.", ""]
    for size in ("5v5", "10v10"):
        lines += markdown(size, record_rows(record, labels, size, COLUMNS))
    lines += sharing_and_success(record)
    atomic_write_bytes(SIZES_TABLE, "\n".join(lines).encode())
    print("\n".join(lines))


def sharing_and_success(record: dict[str, dict]) -> list[str]:
    """Across the seeds trained on the size at the defaults (one record entry a seed): how success goes with
    the share of tracking steps that have a teammate within 400 m, and with the share of UAVs that sight a
    target by step 30; for FMASAC and MAPPO (the learners with five seeds first), then for all four."""
    import transfer

    first = {transfer.SIZE_SPECIFIC, transfer.SIZE_SPECIFIC_B10, transfer.MAPPO_SIZE_SPECIFIC}
    groups = {"FMASAC, MAPPO": first,
              "all four learners": first | {transfer.MASAC_SIZE_SPECIFIC, transfer.MASAC_SIZE_SPECIFIC_B10,
                                            transfer.MADDPG_SIZE_SPECIFIC, transfer.MADDPG_SIZE_SPECIFIC_B10}}
    lines = ["## Sharing and success across seeds at the defaults", "",
             "One point per seed of the rows `<learner> trained on the size (defaults...)` that has an entry of "
             "its own (a carried row of several seeds is left out): Pearson's correlation of success with "
             "`share of tracking steps with a teammate within 400 m` and its least-squares slope (success per "
             "0.1 of that share), and the correlation of success with `sighted a target in the first 30 "
             "steps`.", "",
             "| size | learners | seeds | correlation with sharing | slope per 0.1 | share, lowest to highest | "
             "success, lowest to highest | correlation with sighting by step 30 |",
             "|---|---|---|---|---|---|---|---|"]
    for size in ("5v5", "10v10"):
        for learners, labels in groups.items():
            points = [(e["stats"]["near_share"], e["stats"]["success"], e["stats"]["first_30"])
                      for e in record.values()
                      if e["scenario"] == size and e["label"] in labels and len(e["seeds"]) == 1]
            if len(points) < 3:
                continue
            share, success, sighted = np.array(points).T
            slope = np.polyfit(share, success, 1)[0]
            lines.append(f"| {size} | {learners} | {len(points)} | {np.corrcoef(share, success)[0, 1]:.2f} | "
                         f"{slope / 10:.3f} | {share.min():.2f} to {share.max():.2f} | "
                         f"{success.min():.3f} to {success.max():.3f} | {np.corrcoef(sighted, success)[0, 1]:.2f} |")
    return [*lines, ""]


def record_rows(record: dict[str, dict], labels: list[str], size: str, columns) -> list[tuple[str, str, dict]]:
    """A row per label measured on the size: the seeds, and each column's mean weighted by seeds."""
    rows = []
    for label in labels:
        found = {key: e for key, e in record.items() if e["label"] == label and e["scenario"] == size}
        if not found:
            continue
        entries = list(found.values())
        weights = [max(len(e["seeds"]), 1) for e in entries]
        stats = {k: float(np.average([e["stats"][k] for e in entries], weights=weights)) for k, _, _ in columns}
        seeds = sorted(s for e in entries for s in e["seeds"])
        if len(set(seeds)) < len(seeds):  # runs fine-tuned from different seeds, one seed of their own
            shown = ", ".join(sorted(f"{seed} (from seed {fine_tune_source_seed(key)})" for key, e in found.items()
                                     for seed in e["seeds"]))
        else:
            shown = " ".join(str(s) for s in seeds)
        rows.append((label, shown, stats))
    return rows


def fine_tune_source_seed(key: str) -> str:
    """The seed of the run a fine-tuned one started from, from its folder's name (`transfer.finetune_dir`:
    SOURCE_to_SIZE...), or "?" where the name does not say."""
    found = re.search(r"_seed(\d+)_to_", key)
    return found.group(1) if found else "?"


def train() -> None:
    exe = str(Path(sys.executable).with_name("swarmtrack"))
    LADDER.mkdir(parents=True, exist_ok=True)
    for name, (algo, steps, settings) in LADDER_RUNS.items():
        folder = LADDER / f"{name}_seed0"
        if (folder / "config.yaml").exists():
            cmd = [exe, "train", "--resume", str(folder), "--no-progress", "--nice", "19"]
        else:
            sets = {**ablation.BOOKKEEPING, **settings, **ONE_V_ONE}
            cmd = [exe, "train", "--nice", "19", "--algo", algo, "--scenario", ablation.SCENARIO, "--seed", "0",
                   "--steps", str(steps), "--out", str(folder), "--no-progress",
                   *[a for k, v in sets.items() for a in ("--set", f"{k}={'null' if v is None else v}")]]
        with open(folder.with_suffix(".log"), "a") as log:
            subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, check=False)


def sharing() -> None:
    """results/tracker_sharing.md: the tracker with and without shadowing, on 3v3, 5v5 and 10v10."""
    from swarmtrack.env import make_config
    from swarmtrack.io import atomic_write_bytes
    from swarmtrack.policies.tracker import TrackerPolicy

    lines = ["# What the reward pays for two UAVs on one target", "",
             "Made by `python scripts/tracking_behaviour.py sharing`, with the columns of `tracking_behaviour.md`, "
             "on the standard presets' held-out episodes (seed 12345, 100 episodes). One hand rule, one switch: "
             "the tracker as the package ships it (`shadow`: a UAV with no target of its own follows the one it "
             "saw last, a teammate's included), and the same rule without it (such a UAV searches instead). "
             "`return` is the standard reward, whose 400 m pair penalty charges both UAVs of a pair.", ""]
    for size in ("3v3", "5v5", "10v10"):
        cfg = make_config(size)
        rows = [(f"tracker{'' if shadow else ', shadow off'}", "",
                 measure(TrackerPolicy(cfg, seed=0, shadow=shadow), cfg)) for shadow in (True, False)]
        lines += markdown(size, rows)
    out = ROOT.parent / "results" / "tracker_sharing.md"
    atomic_write_bytes(out, "\n".join(lines).encode())
    print("\n".join(lines))


TERMS_RECORD = ROOT.parent / "results" / "return_terms.json"
TERM_COLUMNS = (("success", "success", 3), ("targets", "targets tracked", 2), ("return", "return", 0),
                ("tracking", "tracking reward", 0), ("collision", "pair penalty", 0),
                ("collision_tracking", "of it, paid while the UAV tracks", 0), ("boundary", "boundary penalty", 0))
SHADOW_OFF = "tracker, shadow off"
TERM_REFERENCES = ("greedy", "tracker", SHADOW_OFF, "oracle")


def return_terms(policy, cfg) -> dict[str, float]:
    """Success, targets, return, and the return's terms (``swarmtrack.eval.RewardTerms``) on the held-out
    episodes."""
    from swarmtrack.eval import EVAL_SEED, RewardTerms, run_episodes

    terms = RewardTerms()
    metrics = run_episodes(policy, cfg, episodes=100, seed=EVAL_SEED, on_step=terms)
    return {"success": metrics.success_rate, "targets": float(metrics.tracked_targets.mean()),
            "return": float(metrics.returns.mean()), **terms.means()}


def measure_on_sizes(record, references: dict, score, policies: list[tuple[str, Path, str]]) -> None:
    """Into the record: ``score(policy, cfg)`` of each reference and each finished learned policy on the standard
    3v3, 5v5 and 10v10, for what the record lacks (or holds for another checkpoint)."""
    import transfer

    from swarmtrack.env import make_config
    from swarmtrack.train import RunSpec
    from swarmtrack.train.checkpoint import checkpoint_digest, latest_checkpoint

    def stats(policy_of, cfg):
        return lambda: {"stats": score(policy_of(cfg), cfg)}

    for size in ("3v3", "5v5", "10v10"):
        cfg = make_config(size)
        for name, make in references.items():
            record.keep(transfer.record_key(name, size), {"label": name, "scenario": size, "seeds": []},
                        stats(make, cfg))
        for label, folder, sz in policies:
            # the paper's settings track nothing; a run still training, or stopped short of its budget, waits
            if sz != size or label == transfer.SIZE_SPECIFIC_PAPER or not transfer.finished(folder):
                continue
            key, digest = transfer.record_key(folder, size), checkpoint_digest(latest_checkpoint(folder))
            if any(k != key and e.get("sha256") == digest and e["scenario"] == size for k, e in record.entries.items()):
                continue  # an export of a run folder the record already holds (or held): the same policy
            record.keep(key, {"label": label, "scenario": size, "seeds": [RunSpec.load(folder).seed],
                              "sha256": digest}, stats(transfer.trained_policy(folder), cfg))


def term_references() -> dict:
    """The hand rules beside the learned rows of ``terms`` and ``separation``: name -> cfg -> policy."""
    import transfer

    from swarmtrack.policies.tracker import TrackerPolicy

    return {name: (lambda cfg: TrackerPolicy(cfg, seed=0, shadow=False)) if name == SHADOW_OFF
            else transfer.reference_policy(name) for name in TERM_REFERENCES}


def terms() -> None:
    """results/return_terms.md: measure what the record lacks (or holds for another checkpoint), then write it."""
    import transfer

    record = transfer.EvaluationRecord(TERMS_RECORD)
    measure_on_sizes(record, term_references(), return_terms, transfer.size_policies())
    write_terms(record.entries)


def write_three_sizes(stage: str, source: Path, title: str, about: str, record: dict[str, dict], columns) -> None:
    """``source`` as markdown (.md beside it): a page of one table per size (3v3, 5v5, 10v10) from that record of
    ``measure_on_sizes``, made by the stage, the hand rules' rows, then the learned ones, each the mean over its
    seeds. The page opens with the title, then which stage made it from which record, on which episodes, then
    ``about``."""
    import transfer

    from swarmtrack.io import atomic_write_bytes

    made_by = (f"Made by `python scripts/tracking_behaviour.py {stage}` from `results/{source.name}`, its record "
               "of every measurement (with the SHA-256 of the checkpoint), on the standard presets' held-out "
               "episodes (seed 12345, 100 episodes), learned policies on their most likely action at their final "
               "checkpoint. ")
    labels, lines = [*TERM_REFERENCES, *transfer.LEARNED_SIZE_LABELS], [f"# {title}", "", made_by + about, ""]
    for size in ("3v3", "5v5", "10v10"):
        lines += markdown(size, record_rows(record, labels, size, columns), columns)
    atomic_write_bytes(source.with_suffix(".md"), "\n".join(lines).encode())
    print("\n".join(lines))


def write_terms(record: dict[str, dict]) -> None:
    write_three_sizes("terms", TERMS_RECORD, "Where the return comes from",
                      "Each term is summed over the steps and UAVs of an episode and averaged over the episodes; with "
                      "no SER bonus in evaluation, tracking + pair penalty + boundary penalty is the return. The pair "
                      "penalty is the standard 400 m one, whatever reach a run trained with; `of it, paid while the "
                      "UAV tracks` is the part charged to UAVs with a target in range at that step. Learned rows are "
                      "the mean over the seeds on disk when the record was made; `transfer_sizes.md` has every seed.",
                      record, TERM_COLUMNS)


SEPARATION_RECORD = ROOT.parent / "results" / "separation.json"
# a teammate within the safe distance, within 100 m, within 25 m: the pair penalty's reach, its shortest reach
# trained with (`reward_safe_distance=100`), and a few wingspans of a small fixed-wing UAV
SEPARATION_COLUMNS = (("success", "success", 3), ("targets", "targets tracked", 2), ("return", "return", 0),
                      ("within_400", "UAV-steps with a teammate within 400 m", 2),
                      ("within_100", "within 100 m", 2), ("within_25", "within 25 m", 3),
                      ("closest", "closest approach in an episode, median (m)", 0),
                      ("near_miss", "episodes with two UAVs within 10 m", 2))


def separation(metrics) -> dict[str, float]:
    """How close the UAVs of a batch of episodes come to each other, at the steps (``nearest_uav_distance``,
    [T, B, n]): shares of UAV-steps with a teammate within 400, 100 and 25 m, the median over episodes of the
    episode's closest approach, and the share of episodes whose closest approach is 10 m or less."""
    nearest = metrics.nearest_uav_distance
    closest = nearest.min(axis=(0, 2))  # [B]
    return {"success": metrics.success_rate, "targets": float(metrics.tracked_targets.mean()),
            "return": float(metrics.returns.mean()), "within_400": float(np.mean(nearest <= 400.0)),
            "within_100": float(np.mean(nearest <= 100.0)), "within_25": float(np.mean(nearest <= 25.0)),
            "closest": float(np.median(closest)), "near_miss": float(np.mean(closest <= 10.0))}


def separation_stats(policy, cfg) -> dict[str, float]:
    from swarmtrack.eval import EVAL_SEED, run_episodes

    return separation(run_episodes(policy, cfg, episodes=100, seed=EVAL_SEED))


def separation_policies() -> list[tuple[str, Path, str]]:
    """The sizes tables' learned policies on disk, and the policies exported from their rows trained without the
    penalty (``transfer.EXPORTS``; ``measure_on_sizes`` passes over an export whose run folder it has measured)."""
    import transfer

    exports = [(label, transfer.PRETRAINED / name, size) for label, size, name in transfer.EXPORTS]
    return [*transfer.size_policies(), *((label, folder, size) for label, folder, size in exports
                                         if (folder / "config.yaml").exists())]


def separation_table() -> None:
    """results/separation.md: what the pair penalty buys in distance between UAVs."""
    import transfer

    record = transfer.EvaluationRecord(SEPARATION_RECORD)
    measure_on_sizes(record, term_references(), separation_stats, separation_policies())
    write_separation(record.entries)


def write_separation(record: dict[str, dict]) -> None:
    write_three_sizes("separation", SEPARATION_RECORD, "How close the UAVs come to each other",
                      "Distances are between UAV positions at the steps (1 s apart, at 60 m/s), so a pair may pass "
                      "closer between two steps than the table shows. `UAV-steps with a teammate within D` is the "
                      "share of UAV-steps whose nearest teammate is D or nearer; `closest approach in an episode` is "
                      "the least such distance of the episode, over all UAVs and steps. The environment has no "
                      "collisions of its own: the standard reward's pair penalty, charged within 400 m, is its only "
                      "term for keeping apart. Learned rows are the mean over the seeds on disk when the record was "
                      "made, with the exported policies of the rows trained without the penalty "
                      "(`pretrained/fmasac_<size>_nocollision`, a seed of each row); `transfer_sizes.md` has every "
                      "seed.", record, SEPARATION_COLUMNS)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    stages = {"train": train, "table": table, "sizes": sizes, "sharing": sharing, "terms": terms,
              "separation": separation_table}
    ap.add_argument("stage", choices=list(stages))
    stages[ap.parse_args().stage]()


if __name__ == "__main__":
    from swarmtrack.errors import exit_status

    sys.exit(exit_status(main, "tracking_behaviour.py"))
