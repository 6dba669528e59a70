"""metrics.csv (one row per evaluation) and TensorBoard events for a run."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from ..io import atomic_write_bytes

COLUMNS = ("env_steps", "episodes", "wall_time", "mean_return", "success_rate", "tracked_targets",
           "mean_uav_target_distance", "mean_uav_uav_distance", "train_return", "train_success_rate", "alpha",
           "entropy", "losses/critic", "losses/actor", "losses/alpha")


class RunLogger:
    def __init__(self, run_dir: Path, resume_steps: int | None = None):
        self.path = Path(run_dir) / "metrics.csv"
        if resume_steps is not None:
            self._truncate(resume_steps)
        elif not self.path.exists():
            atomic_write_bytes(self.path, (",".join(COLUMNS) + "\n").encode())
        try:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(Path(run_dir) / "tb"), purge_step=resume_steps)
        except ImportError:  # tensorboard not installed: csv only
            self.tb = None

    def _truncate(self, env_steps: int) -> None:
        """Drop rows written after the checkpoint we resume from: the csv stays monotone, no duplicates."""
        rows = []
        if self.path.exists():
            with open(self.path, newline="") as f:
                rows = [r for r in csv.DictReader(f) if r.get("env_steps") and int(r["env_steps"]) <= env_steps]
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=COLUMNS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_bytes(self.path, buf.getvalue().encode())

    def row(self, values: dict[str, Any]) -> None:
        with open(self.path, "a", newline="") as f:
            csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore").writerow(
                {k: ("" if v is None or (isinstance(v, float) and math.isnan(v)) else v) for k, v in values.items()})
            f.flush()
        self.scalars(values, int(values["env_steps"]))

    def scalars(self, values: dict[str, Any], step: int) -> None:
        if self.tb is None:
            return
        for key, value in values.items():
            if key != "env_steps" and isinstance(value, (int, float)) and not isinstance(value, bool):
                self.tb.add_scalar(key, value, step)

    def close(self) -> None:
        if self.tb is not None:
            self.tb.flush()
            self.tb.close()
            self.tb = None  # closing twice is harmless
