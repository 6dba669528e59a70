"""metrics.csv (one row per evaluation) and TensorBoard events for a run."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from ..errors import SwarmtrackError
from ..io import atomic_write_bytes, check_writable, open_append
from ..layout import METRICS_FILE, TB_DIR

COLUMNS = ("env_steps", "episodes", "wall_time", "mean_return", "success_rate", "tracked_targets",
           "mean_uav_target_distance", "mean_uav_uav_distance", "train_return", "train_success_rate", "alpha",
           "entropy", "losses/critic", "losses/actor", "losses/alpha")


# metrics.csv column -> TensorBoard tag: held-out evaluation, training episodes, losses, each a group
TAGS = {"mean_return": "eval/mean_return", "success_rate": "eval/success_rate",
        "tracked_targets": "eval/tracked_targets", "mean_uav_target_distance": "eval/mean_uav_target_distance",
        "mean_uav_uav_distance": "eval/mean_uav_uav_distance", "train_return": "train/mean_return",
        "train_success_rate": "train/success_rate", "episodes": "train/episodes", "wall_time": "train/wall_time_s",
        "alpha": "train/alpha", "entropy": "train/policy_entropy", "losses/critic": "loss/critic",
        "losses/actor": "loss/actor", "losses/alpha": "loss/alpha"}


class RunLogger:
    """Appends evaluation rows to metrics.csv and the same values to TensorBoard (``tensorboard --logdir
    RUN_DIR/tb``, or a folder of runs).

    On resume from a checkpoint at step S, rows after S are dropped from metrics.csv, and the event
    writer asks TensorBoard to purge the events after S (``purge_step`` S + 1: the row at S itself was
    written before the checkpoint and is not logged again). The writer opens at the first row, so a
    resume with nothing left to train adds no event file."""

    def __init__(self, run_dir: Path, resume_steps: int | None = None):
        self.path = Path(run_dir) / METRICS_FILE
        self.tb_dir = Path(run_dir) / TB_DIR
        self.purge_step = None if resume_steps is None else resume_steps + 1
        check_writable(self.path)  # before anything is written: no link or special file in the run
        if self.tb_dir.is_symlink() or (self.tb_dir.exists() and not self.tb_dir.is_dir()):
            raise SwarmtrackError(f"{self.tb_dir} is a link or not a folder; event files go into a folder of the run")
        if resume_steps is not None:
            self._truncate(resume_steps)
        elif not self.path.exists():
            atomic_write_bytes(self.path, (",".join(COLUMNS) + "\n").encode())
        self.tb: Any = None
        self.tb_closed = False

    def _writer(self) -> Any:
        if self.tb is None and not self.tb_closed:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError:  # tensorboard not installed: csv only
                self.tb_closed = True
                return None
            self.tb = SummaryWriter(str(self.tb_dir), purge_step=self.purge_step)
        return self.tb

    def _truncate(self, env_steps: int) -> None:
        """Drop rows written after the checkpoint we resume from: the csv stays monotone, no duplicates."""
        rows = []
        if self.path.exists():
            with open(self.path, newline="") as f:
                reader = csv.DictReader(f)
                if reader.fieldnames is not None and tuple(reader.fieldnames) != COLUMNS:
                    raise SwarmtrackError(f"{self.path} does not start with the metrics header ({COLUMNS[0]},...); "
                                          "move it aside to resume")
                try:
                    rows = [r for r in reader if r.get("env_steps") and int(r["env_steps"]) <= env_steps]
                except ValueError:
                    raise SwarmtrackError(f"{self.path} has a row whose env_steps is not a number; move it aside "
                                          "to resume") from None
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=COLUMNS, extrasaction="ignore", lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_bytes(self.path, buf.getvalue().encode())

    def row(self, values: dict[str, Any]) -> None:
        with open_append(self.path, newline="") as f:
            csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore", lineterminator="\n").writerow(
                {k: ("" if v is None or (isinstance(v, float) and math.isnan(v)) else v) for k, v in values.items()})
            f.flush()
        self.scalars(values, int(values["env_steps"]))

    def scalars(self, values: dict[str, Any], step: int) -> None:
        tb = self._writer()
        if tb is None:
            return
        for key, value in values.items():
            if key != "env_steps" and isinstance(value, (int, float)) and not isinstance(value, bool):
                tb.add_scalar(TAGS.get(key, key), value, step)
        tb.flush()

    def close(self) -> None:
        if self.tb is not None:
            self.tb.flush()
            self.tb.close()
        self.tb, self.tb_closed = None, True  # closing twice is harmless
