"""Writes replace only files of ours: no device, FIFO, directory or symlink; no pointer leaves a run."""

from __future__ import annotations

import os
import stat

import pytest

from swarmtrack.cli import main
from swarmtrack.io import atomic_write_bytes, replace_marked_block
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


@pytest.mark.parametrize("setting", ["num_envs=100000000000", "episode_limit=10000000000", "hidden_dim=1000000000",
                                     "n_uavs=1000000", "buffer_size=100000000"])
def test_settings_that_cannot_fit_are_refused_before_anything_is_written(tmp_path, capsys, setting):
    out = tmp_path / "big"
    assert main(["train", "--algo", "fmasac", "--steps", "800", "--out", str(out), "--set", setting]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "GiB" in err and "this machine has" in err
    assert not out.exists()


def test_a_failed_start_leaves_no_run_to_block_its_retry(tmp_path, capsys, monkeypatch):
    from swarmtrack.train import loop

    out = tmp_path / "retry"
    real_init = loop.Run.__init__

    def fail(self, *args, **kwargs):
        raise MemoryError("simulated")

    monkeypatch.setattr(loop.Run, "__init__", fail)
    assert main(["train", "--algo", "fmasac", "--steps", "800", "--out", str(out), "--no-progress"]) == 2
    assert "cannot start a run" in capsys.readouterr().err and not (out / "config.yaml").exists()
    monkeypatch.setattr(loop.Run, "__init__", real_init)
    assert main(["train", "--algo", "fmasac", "--steps", "800", "--out", str(out), "--no-progress",
                 "--set", "hidden_dim=8"]) == 0


def test_seeds_beyond_64_bits_are_refused(capsys):
    assert main(["train", "--algo", "fmasac", "--seed", str(2**64), "--steps", "800", "--out", "/nonexistent/x"]) == 2
    assert "seed must be an integer in [0, 2**63)" in capsys.readouterr().err


def test_a_runs_own_evaluation_is_kept_unless_told(run, capsys):
    assert main(["evaluate", str(run), "--episodes", "4"]) == 0
    first = (run / "eval.json").read_text()
    assert main(["evaluate", str(run), "--episodes", "2"]) == 2
    assert "holds another evaluation (4 episodes" in capsys.readouterr().err
    assert (run / "eval.json").read_text() == first
    assert main(["evaluate", str(run), "--episodes", "4"]) == 0  # the same evaluation again: replaced
    assert main(["evaluate", str(run), "--episodes", "2", "--force"]) == 0
    import json

    assert json.loads((run / "eval.json").read_text())["episodes"] == 2


def test_stale_files_and_a_headerless_metrics_file_are_refused(tmp_path, run, capsys):
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    (fresh / "metrics.csv").write_text("800,8\n")
    assert main(["train", "--algo", "fmasac", "--steps", "800", "--out", str(fresh)]) == 2
    assert "of some other run" in capsys.readouterr().err
    rows = (run / "metrics.csv").read_text().splitlines()[1:]
    (run / "metrics.csv").write_text("\n".join(rows) + "\n")
    assert main(["train", "--resume", str(run), "--steps", "60", "--no-progress"]) == 2
    assert "does not start with the metrics header" in capsys.readouterr().err


def test_resuming_without_the_replay_buffer_is_refused_unless_allowed_and_then_recorded(run, capsys):
    import json

    buffer = latest_checkpoint(run) / "buffer.npz"
    assert buffer.exists()
    buffer.unlink()
    metrics = (run / "metrics.csv").read_bytes()
    assert main(["train", "--resume", str(run), "--steps", "60", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "lost its replay buffer" in err and "--allow-inexact" in err
    assert (run / "metrics.csv").read_bytes() == metrics and not (run / "resumes.jsonl").exists()
    assert main(["train", "--resume", str(run), "--steps", "60", "--no-progress", "--allow-inexact"]) == 0
    assert "continues with an empty replay buffer" in capsys.readouterr().err
    line = json.loads((run / "resumes.jsonl").read_text().splitlines()[-1])
    assert line["inexact"].startswith("empty replay buffer") and line["env_steps"] == 40
    assert main(["train", "--algo", "fmasac", "--allow-inexact", "--out", str(run / "x")]) == 2


def test_a_full_disk_during_a_checkpoint_keeps_the_last_complete_one(run, monkeypatch, capsys):
    import torch

    from swarmtrack.train import Run

    before = latest_checkpoint(run)
    resumed = Run.resume(run, total_steps=60)

    def full(*args, **kwargs):
        raise RuntimeError("[enforce fail at inline_container.cc:664] . unexpected pos 1408 vs 1302")

    monkeypatch.setattr(torch, "save", full)
    with pytest.raises(OSError, match="cannot write checkpoint .*step_000000060 .*state.pt: .*unexpected pos"):
        resumed.train(progress=False)
    resumed.close()
    assert latest_checkpoint(run) == before and not list((run / "checkpoints").glob(".*tmp"))
    monkeypatch.undo()
    assert main(["train", "--resume", str(run), "--no-progress"]) == 0  # resumes from the kept one
    assert latest_checkpoint(run).name == "step_000000060"


def test_empty_names_and_file_options_ending_in_a_slash_are_refused(tmp_path, capsys):
    for argv, why in ((["train", "--algo", "fmasac", "--out", ""], "--out is empty"),
                      (["evaluate", "--policy", "greedy", "--scenario", ""], "--scenario is empty"),
                      (["evaluate", ""], "RUN_DIR is empty"),
                      (["evaluate", "--policy", "greedy", "--out", f"{tmp_path}/new/"], "names a folder"),
                      (["render", "--policy", "greedy", "--out", f"{tmp_path}/x.png/"], "names a folder")):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and why in err, (argv, err)
    assert not list(tmp_path.iterdir())


def test_metrics_csv_has_one_line_ending(run):
    data = (run / "metrics.csv").read_bytes()
    assert b"\r" not in data and data.count(b"\n") == 3  # the header and the rows at 20 and 40 steps


def test_evaluate_loads_the_newest_checkpoint_when_the_one_found_was_pruned(run, monkeypatch):
    import shutil

    from swarmtrack.train import checkpoint as checkpoint_module
    from swarmtrack.train import load_trained_policy

    real = checkpoint_module.latest_checkpoint
    found = iter([run / "checkpoints" / "step_000000020"])
    gone = run / "checkpoints" / "step_000000020"
    shutil.rmtree(gone, ignore_errors=True)  # pruned by the training process after it was found
    monkeypatch.setattr(checkpoint_module, "latest_checkpoint", lambda d: next(found, None) or real(d))
    spec, policy = load_trained_policy(run)
    assert spec.algo == "fmasac" and policy is not None


def test_corrupted_run_folders_are_one_line_and_exit_2(run, capsys):
    import torch
    import yaml

    ckpt = latest_checkpoint(run)
    config = (run / "config.yaml").read_text()
    record = yaml.safe_load(config)
    record["algo_config"]["hidden_dim"] = 16  # edited by hand: the weights no longer fit
    (run / "config.yaml").write_text(yaml.safe_dump(record))
    for argv in (["evaluate", str(run), "--episodes", "2", "--out", str(run / "x.json")],
                 ["train", "--resume", str(run), "--steps", "60", "--no-progress"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "does not fit" in err, err
    (run / "config.yaml").write_text(config)
    buffer = ckpt / "buffer.npz"
    buffer.write_bytes(buffer.read_bytes()[:100])  # truncated
    assert main(["train", "--resume", str(run), "--steps", "60", "--no-progress"]) == 2
    assert "cannot load the replay buffer" in capsys.readouterr().err
    state = torch.load(ckpt / "state.pt", weights_only=True)
    next(iter(state["learner"]["actor"].values())).fill_(float("nan"))
    torch.save(state, ckpt / "state.pt")
    assert main(["evaluate", str(run), "--episodes", "2", "--out", str(run / "y.json")]) == 2
    assert "non-finite weights in actor" in capsys.readouterr().err
    torch.save([1, 2], ckpt / "state.pt")
    assert main(["evaluate", str(run), "--episodes", "2", "--out", str(run / "z.json")]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_a_full_disk_names_the_file_and_keeps_the_old_one(tmp_path, monkeypatch):
    import errno

    target = tmp_path / "eval.json"
    target.write_text("the old evaluation")

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError, match=f"cannot write {target}: No space left on device") as info:
        atomic_write_bytes(target, b"new")
    assert info.value.errno == errno.ENOSPC
    assert target.read_text() == "the old evaluation" and [p.name for p in tmp_path.iterdir()] == ["eval.json"]


def test_a_marked_block_is_replaced_whole_and_a_file_without_markers_is_left_alone(tmp_path):
    page = tmp_path / "README.md"
    page.write_text("# t\n\n<!-- table:start -->\n\nold\nrows\n\n<!-- table:end -->\n\nafter\n")
    assert replace_marked_block(page, "table", "| a |\n| b |\n")
    assert page.read_text() == "# t\n\n<!-- table:start -->\n\n| a |\n| b |\n\n<!-- table:end -->\n\nafter\n"
    assert replace_marked_block(page, "table", "| a |\n| b |")  # the same again: unchanged
    assert page.read_text().count("| a |") == 1
    for text in ("no markers\n", "<!-- table:end -->\n<!-- table:start -->\n",
                 "<!-- other:start --><!-- other:end -->"):
        page.write_text(text)
        assert not replace_marked_block(page, "table", "new")
        assert page.read_text() == text
