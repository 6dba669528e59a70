"""Atomic checkpoints: a kill at any moment leaves the last complete one loadable.

Each checkpoint is a folder ``checkpoints/step_<env_steps>/`` holding ``state.pt`` (tensors and plain
Python values only, loaded with ``torch.load(weights_only=True)``, which executes no code) and,
optionally, ``buffer.npz`` (loaded with ``allow_pickle=False``). It is written under a temporary name
and renamed into place in one step, then ``checkpoints/latest`` is replaced atomically. Loading
trusts only complete folders, so a half-written one is never read.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path
from typing import Any

import torch

from ..errors import SwarmtrackError
from ..io import atomic_write_bytes
from ..layout import BUFFER_FILE, CHECKPOINT_GLOB, CHECKPOINT_PREFIX, CHECKPOINTS_DIR, LATEST_FILE, STATE_FILE


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)




def checkpoint_steps(checkpoint: Path) -> int:
    """The environment steps a checkpoint folder was saved at, from its name."""
    return int(Path(checkpoint).name.removeprefix(CHECKPOINT_PREFIX))


def save_checkpoint(run_dir: Path, env_steps: int, state: dict[str, Any], buffer=None, keep: int = 2) -> Path:
    root = Path(run_dir) / CHECKPOINTS_DIR
    root.mkdir(parents=True, exist_ok=True)
    final = root / f"{CHECKPOINT_PREFIX}{env_steps:09d}"
    tmp = root / f".{final.name}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    target = tmp / STATE_FILE
    try:
        with open(target, "wb") as f:
            torch.save(state, f)
            f.flush()
            os.fsync(f.fileno())
        if buffer is not None:
            target = tmp / BUFFER_FILE
            buffer.save(target)
        _fsync_dir(tmp)
    except (OSError, RuntimeError) as exc:  # a full disk shows as either (torch: "unexpected pos")
        shutil.rmtree(tmp, ignore_errors=True)  # the last complete checkpoint stays the latest
        reason = getattr(exc, "strerror", None) or str(exc).splitlines()[0]
        raise OSError(f"cannot write checkpoint {final} ({target.name}: {reason}); the last complete "
                      "checkpoint is kept, resume from it once there is room") from None
    if final.exists():  # the same step saved again (e.g. at the end): replace it whole
        shutil.rmtree(final)
    os.replace(tmp, final)
    _fsync_dir(root)
    atomic_write_bytes(root / LATEST_FILE, (final.name + "\n").encode())
    older = sorted(p for p in root.glob(CHECKPOINT_GLOB) if p != final)
    for old in older[: max(len(older) - (keep - 1), 0)]:  # keep the newest `keep`, this one included
        shutil.rmtree(old, ignore_errors=True)
    return final


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The newest complete checkpoint folder, or None."""
    root = Path(run_dir) / CHECKPOINTS_DIR
    pointer = root / LATEST_FILE
    if pointer.exists():
        name = pointer.read_text().strip()
        candidate = root / name
        # only a checkpoint folder of this run: a name, not a path that leaves it (a garbled or hostile
        # pointer falls back to the newest complete checkpoint)
        if Path(name).name == name and name.startswith(CHECKPOINT_PREFIX) and (candidate / STATE_FILE).exists():
            return candidate
    complete = sorted(p for p in root.glob(CHECKPOINT_GLOB) if (p / STATE_FILE).exists())
    return complete[-1] if complete else None


def checkpoint_digest(checkpoint: Path) -> str:
    """SHA-256 of a checkpoint's state.pt: what a record made from it (a fine-tune's ``init_from``, a
    cached evaluation) checks to tell that the checkpoint is still the one it was made from."""
    return hashlib.sha256((checkpoint / STATE_FILE).read_bytes()).hexdigest()


def load_state(checkpoint: Path) -> dict[str, Any]:
    try:
        return torch.load(checkpoint / STATE_FILE, map_location="cpu", weights_only=True)
    except Exception as exc:  # a corrupt or foreign file: say so in one line
        raise SwarmtrackError(f"cannot load checkpoint {checkpoint / STATE_FILE}: {exc}") from None
