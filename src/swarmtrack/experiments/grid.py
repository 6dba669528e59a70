"""Train and evaluate one grid entry in its own run folder: skip it if finished, resume it if interrupted.

This is the unit of work both backends send to a worker: a plain function of picklable arguments that
reads and writes only ``OUT/runs/<entry>/``. Everything it needs to resume is in that folder, so a
grid killed at any moment continues where it stood on the next ``reproduce``.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..errors import SwarmtrackError
from ..eval import EVAL_SEED
from ..eval.evaluate import evaluate_metrics
from ..io import atomic_write_bytes, atomic_write_json, provenance
from ..layout import (
    CHECKPOINT_GLOB,
    CHECKPOINTS_DIR,
    CONFIG_FILE,
    EVAL_FILE,
    METRICS_FILE,
    TRACES_FILE,
)
from .profiles import GridEntry, Profile

EVAL_EPISODES = 100  # held-out greedy episodes per finished run (the paper's generalisation test)


def run_dir(out: str | os.PathLike, entry: GridEntry) -> Path:
    return Path(out) / "runs" / entry.name


def entry_spec(entry: GridEntry, profile: Profile):
    from ..algos import algo_entry  # these load torch: see execute
    from ..train import RunSpec
    from ..train.loop import OFF_POLICY_SETTINGS

    replay = algo_entry(entry.algo).learner.off_policy  # an on-policy learner refuses replay settings
    settings = {**{f"train.{k}": v for k, v in profile.train.items() if replay or k not in OFF_POLICY_SETTINGS},
                **{f"env.{k}": v for k, v in entry.env_overrides}}
    return RunSpec.from_settings(entry.algo, entry.scenario, entry.seed, settings, profile.total_steps)


def _without_provenance(text: str) -> dict[str, Any]:
    record = yaml.safe_load(text)
    record.pop("provenance", None)
    return record


def status(out: str | os.PathLike, entry: GridEntry, profile: Profile) -> str:
    """'new', 'partial' (a checkpoint or config, not finished) or 'done' (trained and evaluated).

    A folder holding a different run (another profile's budget, other settings) raises ValueError
    rather than being mixed into this grid or overwritten."""
    folder = run_dir(out, entry)
    config = folder / CONFIG_FILE
    if not config.exists():
        return "new"
    if _without_provenance(config.read_text()) != _without_provenance(entry_spec(entry, profile).to_yaml()):
        raise SwarmtrackError(f"{folder} holds a run with other settings than profile {profile.name!r}; "
                              f"move it away or use another --out")
    return "done" if (folder / EVAL_FILE).exists() else "partial"


def steps_done(out: str | os.PathLike, entry: GridEntry) -> int:
    """Environment steps of the newest metrics.csv row (0 before the first evaluation)."""
    path = run_dir(out, entry) / METRICS_FILE
    try:
        lines = path.read_text().strip().splitlines()
    except OSError:
        return 0
    if len(lines) < 2:
        return 0
    try:
        return int(float(lines[-1].split(",")[0]))
    except ValueError:
        return 0


def execute(entry: GridEntry, profile: Profile, out: str, threads: int = 1) -> dict[str, Any]:
    """Train (or resume) and evaluate one entry; returns a short summary. Runs in a worker process."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(var, str(threads))
    # torch and everything that loads it are imported here, after the thread settings, in the worker
    import torch

    torch.set_num_threads(threads)
    from ..train import Run
    from ..train.loop import RunBusyError

    folder = run_dir(out, entry)
    state = status(out, entry, profile)
    start = time.perf_counter()
    if state != "done":
        try:
            run = Run.create(folder, entry_spec(entry, profile)) if state == "new" else Run.resume(folder)
        except RunBusyError as busy:  # another invocation (or machine) has it: leave it to that one
            return {"name": entry.name, "status": "busy", "reason": str(busy)}
        if run.env_steps < run.spec.train.total_steps:
            run.train(progress=False)
        evaluate_run(folder, seed=EVAL_SEED)  # still holding the folder: nobody resumes it meanwhile
        run.close()
    prune(folder)
    result = json.loads((folder / EVAL_FILE).read_text())
    return {"name": entry.name, "status": state, "seconds": time.perf_counter() - start,
            "success_rate": result["success_rate"], "mean_return": result["mean_return"]}


def prune(folder: Path) -> None:
    """A finished, evaluated run keeps its final checkpoint's state.pt and drops the rest: older
    checkpoints and replay buffers (250 MB each on 3v3) are needed only to resume, which a finished
    run never does."""
    from ..train.checkpoint import BUFFER_FILE, latest_checkpoint  # loads torch: see execute

    final = latest_checkpoint(folder)
    if final is None or not (folder / EVAL_FILE).exists():
        return
    for ckpt in (folder / CHECKPOINTS_DIR).glob(CHECKPOINT_GLOB):
        if ckpt != final:
            shutil.rmtree(ckpt, ignore_errors=True)
    (final / BUFFER_FILE).unlink(missing_ok=True)


def heldout_evaluation(folder: Path, seed: int, episodes: int = EVAL_EPISODES, checkpoint: Path | None = None):
    """(eval.json's record, the episode metrics) of a run's greedy policy at its latest checkpoint (or at
    ``checkpoint``); writes nothing."""
    from ..train import load_trained_policy  # loads torch: see execute

    spec, policy = load_trained_policy(folder, deterministic=True, seed=0, checkpoint=checkpoint)
    result, metrics = evaluate_metrics(policy, spec.env_config, scenario=spec.scenario,
                                       overrides=spec.env_overrides, policy_name=str(folder),
                                       episodes=episodes, seed=seed)
    result["provenance"] = provenance()
    return result, metrics


def evaluate_run(folder: Path, seed: int, episodes: int = EVAL_EPISODES) -> dict[str, Any]:
    """The held-out evaluation of a finished run: eval.json and the distance traces, both atomic."""
    result, metrics = heldout_evaluation(folder, seed, episodes)
    buf = io.BytesIO()
    np.savez_compressed(buf, **metrics.traces())
    atomic_write_bytes(folder / TRACES_FILE, buf.getvalue())
    atomic_write_json(folder / EVAL_FILE, result)  # last: its presence marks the run done
    return result
