"""`swarmtrack reproduce`: the statistics by hand and by brute force, the profiles, and the smoke grid end to
end on both backends (skip finished runs, resume interrupted ones, the same numbers either way)."""

from __future__ import annotations

import csv
import itertools
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from helpers import hold_run_lock

from swarmtrack.cli import main
from swarmtrack.env.config import SCENARIOS
from swarmtrack.experiments import PROFILES, get_profile
from swarmtrack.experiments.aggregate import TABLE5_COLUMNS, representative
from swarmtrack.experiments.grid import entry_spec, run_dir, status
from swarmtrack.experiments.profiles import ABLATIONS, LEARNERS, PRESET_SPAWN_FRACTION, SPAWN_SCENARIO, GridEntry
from swarmtrack.experiments.reproduce import reproduce, select
from swarmtrack.experiments.stats import bootstrap_ci, iqm
from swarmtrack.train import TrainConfig

SPEC_COLUMNS = ("scenario", "algo", "seeds", "env_steps", "mean_return", "return_std", "tracked_targets",
                "success_rate", "success_ci95_low", "success_ci95_high", "reachability_bound")


# ---------------------------------------------------------------- statistics
def test_iqm_by_hand():
    assert iqm([4, 1, 3, 2]) == pytest.approx(2.5)  # drop 1 at each end: mean of 2 and 3
    assert iqm([5, 4, 3, 2, 1]) == pytest.approx(3.0)  # floor(5/4) = 1 at each end: mean of 2 3 4
    assert iqm([0.0, 0.0, 0.1, 0.2, 1.0]) == pytest.approx(0.1)  # mean of 0, 0.1, 0.2
    assert iqm([1, 2, 3, 4, 5, 6, 7, 1000]) == pytest.approx(4.5)  # 3 4 5 6: the outlier is ignored
    assert iqm([7.0]) == 7.0 and np.isnan(iqm([]))


def test_bootstrap_interval_against_the_exact_bootstrap_distribution():
    x = np.array([0.0, 1.0, 2.0, 10.0])
    exact = np.sort([np.mean(c) for c in itertools.product(x, repeat=4)])  # all 256 resamples, equally likely
    low, high = bootstrap_ci(x)
    q = lambda p: exact[int(np.floor(p * (len(exact) - 1)))]  # noqa: E731
    assert q(0.015) <= low <= q(0.035)
    assert q(0.965) <= high <= q(0.985)
    assert bootstrap_ci(x) == bootstrap_ci(x)  # seeded


def test_bootstrap_degenerate_cases_and_columns():
    assert all(np.isnan(bootstrap_ci([0.3])))
    assert bootstrap_ci([0.4, 0.4, 0.4]) == pytest.approx((0.4, 0.4))
    cols = np.array([[0.0, 1.0], [1.0, 3.0], [0.5, 2.0]])
    low, high = bootstrap_ci(cols)
    for j in range(2):
        lo_j, hi_j = bootstrap_ci(cols[:, j])
        assert min(cols[:, j]) <= lo_j <= cols[:, j].mean() <= hi_j <= max(cols[:, j])
        assert (low[j], high[j]) == pytest.approx((lo_j, hi_j), abs=0.05)


# ---------------------------------------------------------------- profiles
def test_full_profile_is_the_papers_protocol():
    full = get_profile("full")
    entries = full.entries()
    assert full.total_steps == 1_005_000 and full.seeds == (0, 1, 2, 3, 4) and full.train == {}
    # 3 scenarios x 4 learners x 5 seeds, the 2 ablations on 3v3 x 5 seeds, 2 extra spawn fractions
    assert len(entries) == 3 * 4 * 5 + 2 * 5 + 2
    assert len({e.name for e in entries}) == len(entries)
    assert {e.algo for e in entries if e.scenario != "3v3"} == set(LEARNERS) | {"fmasac"}
    spec = entry_spec(GridEntry("3v3", "fmasac-paper", 0), full)
    # Table 4: buffer 5000, minibatch 64, rewards replayed as collected
    assert spec.train == TrainConfig(total_steps=1_005_000, relabel_ser=False)
    ours = entry_spec(GridEntry("3v3", "fmasac", 0), full).train
    assert (ours.total_steps, ours.batch_size, ours.updates_per_episode) == (1_005_000, 32, 1.0)
    # seed-major: every 3v3 row has seed 0 before any seed 1
    first_seed1 = next(i for i, e in enumerate(entries) if e.seed == 1)
    assert {e.algo for e in entries[:first_seed1]} == set(LEARNERS + ABLATIONS) | {"fmasac"}


def test_spawn_fraction_entries():
    entries = get_profile("quick").entries()
    spawn = [e for e in entries if e.env_overrides or e.scenario.endswith("-uniform")]
    assert {e.name for e in spawn} == {"3v3-spawnfraction0.5_fmasac_seed0", "3v3-uniform_fmasac_seed0"}
    assert entry_spec(spawn[0], get_profile("quick")).env_config.spawn_fraction == 0.5
    assert [e.spawn_fraction for e in spawn] == [0.5, 1.0] and all(e.is_spawn_variant for e in spawn)
    assert SCENARIOS[SPAWN_SCENARIO].spawn_fraction == PRESET_SPAWN_FRACTION  # the preset's runs are that point
    assert not GridEntry("3v3", "fmasac", 0).is_spawn_variant
    assert GridEntry("3v3-uniform", "fmasac", 0).base_scenario == "3v3"


def test_select_filters_and_rejects_what_the_grid_lacks():
    entries = get_profile("smoke").entries()
    picked = select(entries, scenarios=["3v3"], algos=["fmasac"], seeds=[0])
    assert {e.name for e in picked} == {"3v3_fmasac_seed0", "3v3-spawnfraction0.5_fmasac_seed0",
                                        "3v3-uniform_fmasac_seed0"}
    with pytest.raises(ValueError, match="--seeds: 7"):
        select(entries, seeds=[7])
    with pytest.raises(ValueError, match="--algos"):
        select(entries, algos=["qmix"])


# ---------------------------------------------------------------- the smoke grid
@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke")
    assert reproduce("smoke", str(out), backend="local", workers=2, progress=False) == 0
    return out


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_smoke_grid_writes_table5_from_the_runs(smoke):
    rows = _rows(smoke / "results" / "table5.csv")
    assert tuple(rows[0])[: len(SPEC_COLUMNS)] == SPEC_COLUMNS and tuple(rows[0]) == TABLE5_COLUMNS
    assert {(r["scenario"], r["algo"]) for r in rows} == (
        {("3v3", a) for a in LEARNERS + ABLATIONS} | {("5v5", a) for a in LEARNERS})
    for r in rows:
        evals = [json.loads((smoke / "runs" / f"{r['scenario']}_{r['algo']}_seed{s}" / "eval.json").read_text())
                 for s in (0, 1)]
        assert r["seeds"] == "2" and r["seed_list"] == "0 1" and r["profile"] == "smoke"
        assert int(r["env_steps"]) >= 1600
        assert float(r["success_rate"]) == pytest.approx(np.mean([e["success_rate"] for e in evals]), abs=1e-4)
        assert float(r["mean_return"]) == pytest.approx(np.mean([e["mean_return"] for e in evals]), abs=0.01)
        assert float(r["return_std"]) == pytest.approx(np.std([e["mean_return"] for e in evals], ddof=1), abs=0.01)
        assert float(r["success_ci95_low"]) <= float(r["success_rate"]) <= float(r["success_ci95_high"])
        assert all(e["episodes"] == 100 and e["seed"] == 12345 and e["deterministic"] for e in evals)


def test_smoke_grid_figures_report_and_references(smoke):
    results = smoke / "results"
    figures = ["figure5_learners", "figure6_ablations", "figure7_training", "figure8_episode_3v3",
               "figure9_test_episodes_3v3", "figure8_episode_5v5", "figure10_by_scenario", "figure_spawn_fraction"]
    report = (results / "REPORT.md").read_text()
    for name in figures:
        assert (results / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"({name}.png)" in report
    assert "22 of the grid's 22 runs have finished" in report and "172.63" in report  # the paper's number beside
    assert "Invocations that trained this grid" in report and "reproduce() from Python" in report
    for name in ("config.yaml", "metrics.csv", "eval.json"):
        copy = results / "grid" / "3v3_fmasac_seed0" / name
        assert copy.read_bytes() == (smoke / "runs" / "3v3_fmasac_seed0" / name).read_bytes()
    refs = _rows(results / "reference_policies.csv")
    oracle = {(r["scenario"], r["spawn_fraction"]): float(r["success_rate"]) for r in refs if r["policy"] == "oracle"}
    assert set(oracle) == {("3v3", "0.25"), ("3v3", "0.5"), ("3v3", "1.0"), ("5v5", "0.25")}
    assert all(float(r["success_rate"]) <= float(r["reachability_bound"]) for r in refs)
    spawn = _rows(results / "spawn_fraction.csv")
    expected = [("0.25", "0"), ("0.25", "1"), ("0.5", "0"), ("1.0", "0")]  # the preset's own runs count at 0.25
    assert [(r["spawn_fraction"], r["seed"]) for r in spawn] == expected


def test_smoke_grid_pretrained_policies_load_with_evaluate(smoke, tmp_path, capsys):
    pretrained = smoke / "pretrained"
    checks = json.loads((pretrained / "checks.json").read_text())
    assert {c["policy"] for c in checks} == {"fmasac_3v3", "fmasac_5v5", "mappo_3v3", "mappo_5v5"}
    folder = pretrained / "fmasac_3v3"
    assert not list(folder.rglob("buffer.npz")) and sum(p.stat().st_size for p in folder.rglob("*")) < 3e6
    out = tmp_path / "e.json"
    assert main(["evaluate", str(folder), "--out", str(out), "--violins", str(tmp_path / "v.png")]) == 0
    assert json.loads(out.read_text())["success_rate"] == json.loads((folder / "eval.json").read_text())["success_rate"]
    assert (tmp_path / "v.png").exists()
    check = next(c for c in checks if c["policy"] == "fmasac_3v3")
    assert check["new_seed"] != 12345 and check["new_episodes"] == 100


def test_a_partial_grid_labels_every_row_and_still_shows_what_can_be_won(smoke, tmp_path):
    """Some seeds of some rows: each measured row says how many of its planned seeds are behind it, the rows
    with none are listed with the paper's numbers only, and the references cover scenarios no learner ran."""
    from swarmtrack.experiments.aggregate import aggregate

    for name in ("3v3_fmasac_seed0", "3v3_fmasac_seed1", "3v3_mappo_seed0"):
        shutil.copytree(smoke / "runs" / name, tmp_path / "runs" / name)
    aggregate(get_profile("smoke"), str(tmp_path), str(tmp_path / "results"))
    rows = _rows(tmp_path / "results" / "table5.csv")
    assert [(r["scenario"], r["algo"], r["seeds"], r["state"]) for r in rows] == [
        ("3v3", "fmasac", "2", "finished"), ("3v3", "mappo", "1", "finished")]
    report = (tmp_path / "results" / "REPORT.md").read_text()
    assert "| 3v3 | fmasac | 2 of 2 (0 1) |" in report and "| 3v3 | mappo | 1 of 2 (0) |" in report
    assert "| 5v5 | fmasac | 0 of 2 | - | not run yet | | 97.5% |" in report and "| 315.23 ± 1.32 | 100.0% |" in report
    assert "| 3v3 | fmasac-no-ser | 0 of 2 | - | not run yet | | - |" in report
    assert "3 of the grid's 22 runs have finished" in report
    refs = _rows(tmp_path / "results" / "reference_policies.csv")
    assert {(r["scenario"], r["policy"]) for r in refs} >= {("5v5", "oracle"), ("5v5", "greedy")}


def _train_to_first_checkpoint(out: Path, entry: GridEntry) -> Path:
    """A grid run stopped (as if killed) just after its first checkpoint; returns that checkpoint."""
    from swarmtrack.train import Run

    profile = get_profile("smoke")
    run = Run.create(run_dir(out, entry), entry_spec(entry, profile))
    while run.env_steps < profile.train["checkpoint_interval"]:
        run._iteration()
    run.evaluate_and_log()
    checkpoint = run.checkpoint()
    run.close()  # as the end of a killed process would: the folder is free to resume
    return checkpoint


def test_a_row_with_no_finished_seed_shows_its_running_seeds_at_their_checkpoint(smoke, tmp_path, capsys):
    from swarmtrack.experiments.aggregate import CHECKPOINT_EVALS, aggregate

    shutil.copytree(smoke / "runs" / "3v3_mappo_seed0", tmp_path / "runs" / "3v3_mappo_seed0")
    _train_to_first_checkpoint(tmp_path, GridEntry("3v3", "mappo", 1))  # its row has a finished seed: not counted
    running = GridEntry("5v5", "mappo", 0)
    checkpoint = _train_to_first_checkpoint(tmp_path, running)
    steps = int(checkpoint.name.removeprefix("step_"))
    aggregate(get_profile("smoke"), str(tmp_path), str(tmp_path / "results"), pretrained=str(tmp_path / "pre"))
    rows = {(r["scenario"], r["algo"]): r for r in _rows(tmp_path / "results" / "table5.csv")}
    assert rows["3v3", "mappo"]["seed_list"] == "0" and rows["3v3", "mappo"]["state"] == "finished"
    row = rows["5v5", "mappo"]
    assert (row["seeds"], row["seed_list"], row["state"], int(row["env_steps"])) == ("1", "0", "in progress", steps)
    # the same numbers as `swarmtrack evaluate` of the run folder, which loads its latest checkpoint
    assert main(["evaluate", str(run_dir(tmp_path, running)), "--out", str(tmp_path / "e.json")]) == 0
    direct = json.loads((tmp_path / "e.json").read_text())
    assert float(row["success_rate"]) == pytest.approx(direct["success_rate"], abs=1e-4)
    assert float(row["mean_return"]) == pytest.approx(direct["mean_return"], abs=0.01)
    report = (tmp_path / "results" / "REPORT.md").read_text()
    assert f"| 5v5 | mappo | 1 of 2 (0), in progress | {steps:,} of 1,600 |" in report
    assert "## Runs in progress" in report and "`5v5_mappo_seed0`" in report
    # its policy is exported too, labelled, and evaluates to the row's numbers
    check = {c["policy"]: c for c in json.loads((tmp_path / "pre" / "checks.json").read_text())}["mappo_5v5"]
    assert (check["state"], check["env_steps"], check["table_success"]) == ("in progress", steps,
                                                                           direct["success_rate"])
    assert f"| {steps:,} (in progress) |" in (tmp_path / "pre" / "README.md").read_text()
    assert main(["evaluate", str(tmp_path / "pre" / "mappo_5v5"), "--out", str(tmp_path / "p.json")]) == 0
    assert json.loads((tmp_path / "p.json").read_text())["per_episode"] == direct["per_episode"]
    archived = tmp_path / "results" / "grid" / "5v5_mappo_seed0"
    assert sorted(p.name for p in archived.iterdir()) == ["checkpoint_eval.json", "config.yaml", "metrics.csv"]
    assert json.loads((archived / "checkpoint_eval.json").read_text())["per_episode"] == direct["per_episode"]
    # the run folder is left to its training (no eval.json: still resumable), the evaluation is cached
    assert status(tmp_path, running, get_profile("smoke")) == "partial"
    cache = tmp_path / CHECKPOINT_EVALS / f"5v5_mappo_seed0_{checkpoint.name}.json"
    before = cache.stat().st_mtime_ns
    aggregate(get_profile("smoke"), str(tmp_path), str(tmp_path / "results"))
    assert cache.stat().st_mtime_ns == before
    # --stage status reads where each run stands and writes nothing
    files = sorted(tmp_path.rglob("*"))
    capsys.readouterr()
    assert main(["reproduce", "--profile", "smoke", "--out", str(tmp_path), "--stage", "status"]) == 0
    shown = capsys.readouterr().out.splitlines()
    assert shown[0].endswith("22 runs in " + str(tmp_path / "runs") + ": 1 finished, 2 in progress, 19 not started")
    by_run = {line.split()[0]: line.split(None, 1)[1] for line in shown[1:]}
    assert by_run["5v5_mappo_seed0"] == f"in progress  {steps:,} of 1,600 steps ({100 * steps / 1600:.0f}%)"
    mappo = json.loads((tmp_path / "runs" / "3v3_mappo_seed0" / "eval.json").read_text())
    assert by_run["3v3_mappo_seed0"] == (f"finished     held-out success {mappo['success_rate']:.3f}, "
                                         f"mean return {mappo['mean_return']:.1f}")
    assert by_run["5v5_fmasac_seed1"] == "not started" and sorted(tmp_path.rglob("*")) == files
    # once it finishes, the row is the finished run's, everywhere
    assert reproduce("smoke", str(tmp_path), stage="train", algos=["mappo"], scenarios=["5v5"], seeds=[0],
                     workers=1, progress=False) == 0
    aggregate(get_profile("smoke"), str(tmp_path), str(tmp_path / "results"), pretrained=str(tmp_path / "pre"))
    row = {(r["scenario"], r["algo"]): r for r in _rows(tmp_path / "results" / "table5.csv")}["5v5", "mappo"]
    assert row["state"] == "finished" and int(row["env_steps"]) >= 1600
    assert sorted(p.name for p in archived.iterdir()) == ["config.yaml", "eval.json", "metrics.csv"]
    check = {c["policy"]: c for c in json.loads((tmp_path / "pre" / "checks.json").read_text())}["mappo_5v5"]
    assert check["state"] == "finished" and "(in progress)" not in (tmp_path / "pre" / "README.md").read_text()


def test_a_run_another_process_is_training_is_skipped_and_left_alone(tmp_path, capsys):
    """Two invocations on one grid (or two machines on shared storage) never train the same folder."""
    entry = GridEntry("3v3", "mappo", 0)
    folder = run_dir(tmp_path, entry)
    folder.mkdir(parents=True)
    holder = hold_run_lock(folder)
    try:
        assert reproduce("smoke", str(tmp_path), stage="train", algos=["mappo"], scenarios=["3v3"], seeds=[0],
                         workers=1, progress=False) == 0
    finally:
        holder.kill()
        holder.wait()
    assert f"skipped {entry.name}: {folder} is being trained by another process (pid {holder.pid})" in (
        capsys.readouterr().err)
    assert sorted(p.name for p in folder.iterdir()) == [".lock"]
    assert status(tmp_path, entry, get_profile("smoke")) == "new"


def test_finished_runs_are_skipped_and_pruned(smoke, capsys):
    folder = smoke / "runs" / "3v3_fmasac_seed0"
    assert [p.name for p in (folder / "checkpoints").glob("step_*")] == ["step_000001600"]
    assert not list(folder.rglob("buffer.npz"))
    before = (folder / "eval.json").stat().st_mtime_ns
    assert reproduce("smoke", str(smoke), stage="train", progress=False) == 0
    assert "22 runs, 22 finished, 0 to resume, 0 to start" in capsys.readouterr().err
    assert (folder / "eval.json").stat().st_mtime_ns == before


def test_interrupted_run_resumes_to_the_same_result(smoke, tmp_path):
    """A run killed after its first checkpoint continues from it and ends where the uninterrupted run did."""
    profile, entry = get_profile("smoke"), GridEntry("3v3", "fmasac", 1)
    out = tmp_path / "grid"
    _train_to_first_checkpoint(out, entry)
    assert status(out, entry, profile) == "partial"
    assert reproduce("smoke", str(out), stage="train", algos=["fmasac"], seeds=[1], scenarios=["3v3"],
                     progress=False) == 0
    resumed = json.loads((run_dir(out, entry) / "eval.json").read_text())
    whole = json.loads((run_dir(smoke, entry) / "eval.json").read_text())
    assert resumed["per_episode"] == whole["per_episode"]


def test_a_failing_run_is_reported_and_the_others_finish(tmp_path, capsys):
    profile, bad = get_profile("smoke"), GridEntry("3v3", "mappo", 0)
    folder = run_dir(tmp_path, bad)
    folder.mkdir(parents=True)
    (folder / "config.yaml").write_text(entry_spec(bad, profile).to_yaml())
    (folder / "checkpoints" / "step_000000800").mkdir(parents=True)
    (folder / "checkpoints" / "step_000000800" / "state.pt").write_bytes(b"not a checkpoint")
    code = reproduce("smoke", str(tmp_path), stage="train", algos=["mappo"], scenarios=["3v3"], progress=False)
    assert code == 1
    err = capsys.readouterr().err
    assert "FAILED 3v3_mappo_seed0" in err and "cannot load checkpoint" in err
    assert (run_dir(tmp_path, GridEntry("3v3", "mappo", 1)) / "eval.json").exists()


def test_a_folder_with_other_settings_is_refused_not_overwritten(smoke, tmp_path, capsys):
    src = run_dir(smoke, GridEntry("3v3", "fmasac", 0))
    dst = run_dir(tmp_path, GridEntry("3v3", "fmasac", 0))
    shutil.copytree(src, dst)
    before = (dst / "config.yaml").read_bytes()
    assert main(["reproduce", "--profile", "quick", "--out", str(tmp_path), "--scenarios", "3v3",
                 "--algos", "fmasac", "--seeds", "0", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "other settings than profile 'quick'" in err
    assert (dst / "config.yaml").read_bytes() == before


@pytest.mark.parametrize("argv, message", [
    (["--profile", "huge"], "invalid choice"),
    (["--profile", "smoke", "--address", "auto"], "--address applies to the ray backend"),
    (["--profile", "smoke", "--seeds", "9"], "--seeds: 9"),
    (["--profile", "smoke", "--workers", "0"], "--workers must be a positive integer"),
])
def test_reproduce_bad_input_is_one_line_exit_2(argv, message, tmp_path, capsys):
    assert main(["reproduce", *argv, "--out", str(tmp_path / "g")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err
    assert not (tmp_path / "g").exists()


def test_ray_backend_gives_the_local_backends_numbers(smoke, tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    assert reproduce("smoke", str(out), backend="ray", workers=2, progress=False) == 0
    for entry in get_profile("smoke").entries():
        local = json.loads((run_dir(smoke, entry) / "eval.json").read_text())
        remote = json.loads((run_dir(out, entry) / "eval.json").read_text())
        assert remote["per_episode"] == local["per_episode"], entry.name
    timing = ("train_minutes_per_run",)
    strip = lambda rows: [{k: v for k, v in r.items() if k not in timing} for r in rows]  # noqa: E731
    assert strip(_rows(out / "results" / "table5.csv")) == strip(_rows(smoke / "results" / "table5.csv"))


def test_representative_is_the_median_seed():
    class R:
        def __init__(self, seed, s):
            self.entry, self.eval = GridEntry("3v3", "fmasac", seed), {"success_rate": s, "mean_return": 0.0}

    runs = [R(0, 0.3), R(1, 0.1), R(2, 0.9), R(3, 0.2), R(4, 0.5)]
    assert representative(runs).entry.seed == 0
    assert representative(runs[:4]).entry.seed == 3  # even count: the lower middle


def test_profiles_registry():
    assert set(PROFILES) == {"smoke", "quick", "full"}
    with pytest.raises(ValueError, match="unknown profile"):
        get_profile("medium")


def test_evaluate_violins_needs_a_png(tmp_path, capsys):
    assert main(["evaluate", "--policy", "greedy", "--episodes", "2", "--out", str(tmp_path / "e.json"),
                 "--violins", str(tmp_path / "v.pdf")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--violins must end in .png" in err
    assert not (tmp_path / "e.json").exists()


def test_sigterm_stops_the_workers_and_leaves_a_resumable_grid(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "grid"
    cmd = [sys.executable, "-m", "swarmtrack.cli", "reproduce", "--profile", "quick", "--scenarios", "3v3",
           "--algos", "mappo", "--seeds", "0", "--workers", "1", "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    config = out / "runs" / "3v3_mappo_seed0" / "config.yaml"
    deadline = time.time() + 120
    while not config.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert config.exists(), proc.communicate()[1].decode()[-2000:]
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()[-2000:]
    deadline = time.time() + 20

    def group_alive() -> bool:
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            return False
        return True

    while group_alive() and time.time() < deadline:
        time.sleep(0.2)
    assert not group_alive()  # no worker (nor multiprocessing's helper) outlives the command
    assert status(out, GridEntry("3v3", "mappo", 0), get_profile("quick")) == "partial"
