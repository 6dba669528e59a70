"""Writes replace only files of ours: no device, FIFO, directory or symlink; no pointer leaves a run."""

from __future__ import annotations

import os
import stat

import pytest

from swarmtrack.cli import main
from swarmtrack.io import atomic_write_bytes
from swarmtrack.train.checkpoint import latest_checkpoint


def test_special_files_links_and_folders_are_never_replaced(tmp_path, capsys):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    link = tmp_path / "link.json"
    link.symlink_to(victim)
    for out, why in ((fifo, "not a regular file"), (link, "symbolic link"), (tmp_path, "is a directory")):
        assert main(["evaluate", "--policy", "greedy", "--episodes", "2", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and why in err, err
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and link.is_symlink() and victim.read_text() == "keep me"
    with pytest.raises(ValueError, match="not a file name"):
        atomic_write_bytes("", b"x")


@pytest.fixture
def run(tmp_path):
    out = tmp_path / "run"
    tiny = ["n_uavs=1", "n_targets=1", "episode_limit=10", "num_envs=2", "batch_size=4", "buffer_size=50",
            "hidden_dim=8", "eval_interval=20", "eval_episodes=2", "checkpoint_interval=20"]
    assert main(["train", "--algo", "fmasac", "--steps", "40", "--out", str(out), "--no-progress", "--set", *tiny]) == 0
    return out


@pytest.mark.parametrize("name", ["metrics.csv", "resumes.jsonl", ".lock", "tb"])
def test_a_link_inside_a_run_folder_redirects_no_write(run, tmp_path, capsys, name):
    victim = tmp_path / "victim"
    victim.write_text("keep me")
    target = run / name
    if target.is_dir():
        import shutil

        shutil.rmtree(target)
    elif target.exists():
        target.unlink()
    target.symlink_to(victim)
    code = main(["train", "--resume", str(run), "--steps", "60", "--no-progress"])
    capsys.readouterr()
    assert code == 2 and victim.read_text() == "keep me"


def test_a_checkpoint_pointer_cannot_leave_the_run(run, tmp_path):
    own = latest_checkpoint(run)
    other = tmp_path / "other" / "checkpoints" / "step_000000999"
    other.mkdir(parents=True)
    (other / "state.pt").write_bytes((own / "state.pt").read_bytes())
    for pointer in ("../../other/checkpoints/step_000000999", str(other), "garbled\x00"):
        (run / "checkpoints" / "latest").write_text(pointer)
        assert latest_checkpoint(run) == own  # the newest complete checkpoint of this run
