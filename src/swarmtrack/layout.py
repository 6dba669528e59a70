"""One name for every file and folder of a run, and the seeds of the evaluations (docs/formats.md).

A run folder::

    RUN/config.yaml  metrics.csv  resumes.jsonl  .lock  tb/  eval.json  eval_traces.npz
        checkpoints/latest  checkpoints/step_<env steps, 9 digits>/state.pt [buffer.npz]
"""

from __future__ import annotations

CONFIG_FILE = "config.yaml"  # every setting, the version and commit that started the run
METRICS_FILE = "metrics.csv"  # a row per validation during training
RESUMES_FILE = "resumes.jsonl"  # a line per resume
LOCK_FILE = ".lock"  # held by the process training the run; the OS drops it when that process dies
TB_DIR = "tb"  # TensorBoard events
EVAL_FILE = "eval.json"  # the held-out evaluation
TRACES_FILE = "eval_traces.npz"  # per-step distances of those episodes (the grid's figures 8 and 9)
CHECKPOINTS_DIR = "checkpoints"
LATEST_FILE = "latest"  # in CHECKPOINTS_DIR: the name of the newest complete checkpoint
CHECKPOINT_PREFIX = "step_"
CHECKPOINT_GLOB = CHECKPOINT_PREFIX + "*"
STATE_FILE = "state.pt"  # in a checkpoint: networks, optimisers, counters, random states
BUFFER_FILE = "buffer.npz"  # in a checkpoint: the replay buffer

# Evaluation seeds, each in the "eval" seed domain, which no training run draws from
EVAL_SEED = 12345  # held-out evaluations: eval.json, the tables, the README
VALIDATION_SEED = 54321  # the validations during training (metrics.csv)
CHECK_SEED = 777  # the check of an exported policy on episodes its tables never saw


def checkpoint_name(env_steps: int) -> str:
    return f"{CHECKPOINT_PREFIX}{env_steps:09d}"
