"""scripts/transfer.py and scripts/robustness.py keep every evaluation in a committed record, so that their
tables outlive the run folders: each committed table is what its record makes, a table made before its
record began is carried into one cell for cell, and a run folder's evaluation replaces a carried one."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"


def load_script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # robustness.py imports transfer by name
    spec.loader.exec_module(module)
    return module


@pytest.fixture()
def scripts(tmp_path, monkeypatch):
    """transfer and robustness writing into tmp_path/results, with no run folder on disk and a fake score."""
    monkeypatch.syspath_prepend(str(ROOT / "scripts"))
    transfer = load_script("transfer")
    robustness = load_script("robustness")
    results = tmp_path / "results"
    results.mkdir()
    scored = []

    def fake_score(make, scenario, overrides):
        scored.append((scenario, overrides))
        return {"success": 0.25, "targets": 1.5, "return": 10.0, "bound": 1.0}

    for module in (transfer, robustness):
        monkeypatch.setattr(module, "RESULTS", results)
    monkeypatch.setattr(transfer, "ROOT", tmp_path)
    monkeypatch.setattr(transfer, "ABLATION", tmp_path / "runs" / "ablation")
    monkeypatch.setattr(transfer, "FINETUNE", tmp_path / "runs" / "finetune")
    monkeypatch.setattr(transfer, "TRANSFER_RECORD", results / "transfer.json")
    monkeypatch.setattr(transfer, "score", fake_score)
    monkeypatch.setattr(robustness, "RECORD", results / "robustness.json")
    monkeypatch.setattr(transfer, "write_figure", lambda *args, **kwargs: None)  # pictures are not compared
    monkeypatch.setattr(robustness, "write_figure", lambda table, scenario: None)
    return transfer, robustness, results, scored


def test_each_committed_table_is_what_its_committed_record_makes(scripts):
    transfer, robustness, results, _ = scripts
    rows, steps = transfer.transfer_rows(json.loads((RESULTS / "transfer.json").read_text()))
    transfer.write_table(rows, steps)
    assert (results / "transfer.md").read_text() == (RESULTS / "transfer.md").read_text()
    entries = json.loads((RESULTS / "robustness.json").read_text())
    robustness.write_table({scenario: robustness.robustness_rows(entries, scenario) for scenario in robustness.FAILED})
    assert (results / "robustness.md").read_text() == (RESULTS / "robustness.md").read_text()
    transfer.write_sizes(json.loads((RESULTS / "transfer_sizes.json").read_text()))
    assert (results / "transfer_sizes.md").read_text() == (RESULTS / "transfer_sizes.md").read_text()


def test_a_table_made_before_its_record_is_carried_cell_for_cell(scripts, monkeypatch):
    """Carried from the committed tables, the learned rows rebuild them exactly (the references are measured
    again, here by the fake score, so their columns differ; the 10v10 rows, which began with the record,
    are left out)."""
    transfer, robustness, results, scored = scripts
    monkeypatch.setattr(robustness, "LEARNED_10V10", {})
    for name in ("transfer.md", "robustness.md"):
        (results / name).write_text((RESULTS / name).read_text())
    assert transfer.zero_shot() == 0
    assert robustness.main() == 0
    assert scored and all(len(results.joinpath(n).read_text()) > 0 for n in ("transfer.json", "robustness.json"))
    carried = json.loads((results / "transfer.json").read_text())
    learned = [e for e in carried.values() if e["label"] not in transfer.REFERENCES]
    assert learned and all("carried" in e for e in learned)
    assert {e["seed"] for e in learned if e["label"] == next(iter(transfer.SET_ROWS.values()))} == {0, 1, 2, 3, 4}

    for label in (*transfer.SET_ROWS.values(), transfer.FINETUNED):
        assert columns(results / "transfer.md", label) == columns(RESULTS / "transfer.md", label)
    for label in robustness.LEARNED:
        assert rows(results / "robustness.md", label) == rows(RESULTS / "robustness.md", label)


def tables(page: Path) -> list[list[list[str]]]:
    """Every markdown table of a page, as rows of cells (header first, the |---| line left out)."""
    blocks = [b for b in page.read_text().split("\n\n") if b.startswith("| ")]
    return [[[c.strip() for c in line.strip("|").split("|")] for line in b.splitlines() if not line.startswith("|---")]
            for b in blocks]


def columns(page: Path, label: str) -> list[list[str]]:
    """The column under a header, in each table of the page that has one."""
    return [[row[t[0].index(label)] for row in t[1:]] for t in tables(page) if label in t[0]]


def rows(page: Path, label: str) -> list[list[str]]:
    return [row for t in tables(page) for row in t[1:] if row[0] == label]


def test_a_run_folder_replaces_its_carried_entry_and_its_numbers_stay_once_the_folder_is_gone(scripts, monkeypatch):
    transfer, _, results, _ = scripts
    (results / "transfer.md").write_text((RESULTS / "transfer.md").read_text())
    label = next(iter(transfer.SET_ROWS.values()))
    folder = transfer.ABLATION / f"{next(iter(transfer.SET_ROWS))}_seed0"
    entry = {"label": label, "run": f"runs/ablation/{folder.name}", "seed": 0, "steps": 1_005_600,
             "budget": 1_005_000, "sha256": "f" * 64}
    monkeypatch.setattr(transfer, "learned_runs", lambda: {label: [folder]})
    monkeypatch.setattr(transfer, "run_entry", lambda f, lab: dict(entry))
    monkeypatch.setattr(transfer, "trained_policy", lambda f: (lambda cfg: None))
    transfer.zero_shot()
    record = json.loads((results / "transfer.json").read_text())
    measured = record[f"runs/ablation/{folder.name} on 3v3"]
    assert "carried" not in measured and measured["success"] == 0.25 and measured["sha256"] == "f" * 64
    assert "carried" in record[f"runs/ablation/{folder.name[:-1]}1 on 3v3"]  # the other seeds stay carried

    monkeypatch.setattr(transfer, "learned_runs", dict)  # the folder is gone
    transfer.zero_shot()
    again = json.loads((results / "transfer.json").read_text())
    assert again[f"runs/ablation/{folder.name} on 3v3"] == measured
    first_row = next(line for line in (results / "transfer.md").read_text().splitlines() if line.startswith("| 3v3 |"))
    assert "(0.250 0.833 0.853 0.850 0.850)" in first_row


def test_a_third_of_the_swarm_fails_in_the_failure_sweep(scripts):
    _, robustness, _, _ = scripts
    assert robustness.overrides("10v10", "failure_step", 25) == {"failure_step": 25, "failed_uavs": 3}
    assert robustness.overrides("10v10", "failure_step", -1) == {"failure_step": -1}  # never: nobody fails
    assert robustness.overrides("3v3", "failure_step", 0) == {"failure_step": 0}  # failed_uavs' default, 1
    assert robustness.overrides("10v10", "message_loss", 0.5) == {"message_loss": 0.5}
    assert robustness.title("failure_step", "10v10") == "UAVs 8-10 fail at step"
    assert robustness.title("failure_step", "3v3") == "UAV 3 fails at step"


def test_a_record_cut_short_is_one_line_and_status_2_and_is_left_as_it_was(scripts, monkeypatch, capsys):
    transfer, robustness, results, scored = scripts
    cut = (RESULTS / "robustness.json").read_text()[:500]
    (results / "robustness.json").write_text(cut)
    monkeypatch.setattr(sys, "argv", ["robustness.py"])
    from swarmtrack.errors import exit_status

    assert exit_status(robustness.main, "robustness.py") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "robustness.json is not valid JSON" in err and "line " in err
    assert (results / "robustness.json").read_text() == cut and not scored


def test_return_terms_add_up_and_the_committed_table_is_what_its_record_makes(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "scripts"))
    behaviour = load_script("tracking_behaviour")
    from swarmtrack.env import make_config
    from swarmtrack.policies import make_policy

    cfg = make_config("3v3")
    terms = behaviour.return_terms(make_policy("tracker", cfg, seed=0), cfg)
    assert terms["tracking"] + terms["collision"] + terms["boundary"] == pytest.approx(terms["return"])
    assert terms["collision"] <= terms["collision_tracking"] <= 0.0 < terms["tracking"]
    monkeypatch.setattr(behaviour, "TERMS_RECORD", tmp_path / "return_terms.json")
    behaviour.write_terms(json.loads((RESULTS / "return_terms.json").read_text()))
    assert (tmp_path / "return_terms.md").read_text() == (RESULTS / "return_terms.md").read_text()


def test_separation_counts_close_teammates_by_hand_and_the_committed_table_is_what_its_record_makes(
        tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "scripts"))
    behaviour = load_script("tracking_behaviour")
    from types import SimpleNamespace

    import numpy as np

    # [T=2, B=2, n=2]: episode 0 has its pair 5 m apart, then 300 m; episode 1 has it 50 m apart, then 1000 m
    nearest = np.array([[[5.0, 5.0], [50.0, 50.0]], [[300.0, 300.0], [1000.0, 1000.0]]])
    metrics = SimpleNamespace(nearest_uav_distance=nearest, success_rate=0.5, tracked_targets=np.array([1.0, 2.0]),
                              returns=np.array([10.0, 30.0]))
    got = behaviour.separation(metrics)
    assert got == {"success": 0.5, "targets": 1.5, "return": 20.0, "within_400": 6 / 8, "within_100": 4 / 8,
                   "within_25": 2 / 8, "closest": (5.0 + 50.0) / 2, "near_miss": 1 / 2}
    monkeypatch.setattr(behaviour, "SEPARATION_RECORD", tmp_path / "separation.json")
    behaviour.write_separation(json.loads((RESULTS / "separation.json").read_text()))
    assert (tmp_path / "separation.md").read_text() == (RESULTS / "separation.md").read_text()


def test_the_median_seed_is_every_seed_tied_at_the_median(scripts):
    transfer = scripts[0]

    def seeds(successes):
        entries = [{"seed": seed, "success": s} for seed, s in enumerate(successes)]
        return [e["seed"] for e in transfer.median_seeds(entries)]

    assert seeds([0.856, 0.898, 0.880, 0.850, 0.880]) == [2, 4]  # 5v5 without the penalty: two seeds at 0.880
    assert seeds([0.801, 0.802, 0.764, 0.758, 0.781]) == [4]
    assert seeds([0.3, 0.1, 0.4, 0.2]) == [3]  # the lower median of an even count
    assert seeds([0.5]) == [0]


def test_a_renamed_row_keeps_its_recorded_entries_under_its_new_name(scripts, tmp_path):
    transfer = scripts[0]
    old, new = next(iter(transfer.RENAMED_ROWS.items()))
    path = tmp_path / "record.json"
    path.write_text(json.dumps({"a on 10v10": {"label": old, "scenario": "10v10", "success": 0.7},
                                "b on 10v10": {"label": "tracker", "scenario": "10v10", "success": 0.5},
                                "c on 10v10": {"scenario": "10v10", "success": 0.1}}))
    entries = transfer.EvaluationRecord(path).entries
    assert [e.get("label") for e in entries.values()] == [new, "tracker", None]
    assert entries["a on 10v10"]["success"] == 0.7
    for record in ("transfer_sizes.json", "tracking_behaviour_sizes.json", "separation.json", "return_terms.json"):
        labels = {e.get("label") for e in json.loads((RESULTS / record).read_text()).values()}
        assert not labels & set(transfer.RENAMED_ROWS), record  # the committed records are saved renamed


def test_fine_tuned_runs_that_share_a_seed_are_told_apart_by_the_seed_they_started_from(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "scripts"))
    behaviour = load_script("tracking_behaviour")
    stats = {"success": 0.5}
    record = {f"runs/finetune/fmasac_5v5_seed{k}_to_10v10_300k_seed0 on 10v10":
              {"label": "tuned", "scenario": "10v10", "seeds": [0], "stats": stats} for k in (3, 1)}
    record["runs/sizes/fmasac_10v10_seed2 on 10v10"] = {"label": "own", "scenario": "10v10", "seeds": [2],
                                                        "stats": stats}
    record["runs/sizes/fmasac_10v10_seed0 on 10v10"] = {"label": "own", "scenario": "10v10", "seeds": [0],
                                                        "stats": stats}
    rows = behaviour.record_rows(record, ["tuned", "own"], "10v10", (("success", "success", 3),))
    assert [(label, seeds) for label, seeds, _ in rows] == [("tuned", "0 (from seed 1), 0 (from seed 3)"),
                                                             ("own", "0 2")]


@pytest.fixture()
def behaviour_table(tmp_path, monkeypatch):
    """tracking_behaviour's `table` writing into tmp_path, with no run folder on disk and every measurement
    counted (and faked)."""
    monkeypatch.syspath_prepend(str(ROOT / "scripts"))
    behaviour = load_script("tracking_behaviour")
    measured = []

    def fake_measure(policy, cfg):
        measured.append(cfg.n_uavs)
        return {k: 0.5 for k, _, _ in behaviour.COLUMNS}

    monkeypatch.setattr(behaviour, "measure", fake_measure)
    monkeypatch.setattr(behaviour, "TABLE_RECORD", tmp_path / "tracking_behaviour.json")
    monkeypatch.setattr(behaviour, "TABLE", tmp_path / "tracking_behaviour.md")
    monkeypatch.setattr(behaviour.ablation, "RUNS", tmp_path / "runs" / "ablation")
    monkeypatch.setattr(behaviour, "LADDER", tmp_path / "runs" / "ladder")
    return behaviour, tmp_path, measured


def test_the_behaviour_table_is_what_its_record_makes_with_no_run_folder_on_disk(behaviour_table):
    behaviour, out, measured = behaviour_table
    (out / "tracking_behaviour.json").write_text((RESULTS / "tracking_behaviour.json").read_text())
    behaviour.table()
    assert (out / "tracking_behaviour.md").read_text() == (RESULTS / "tracking_behaviour.md").read_text()
    assert measured == []  # the references were measured once, when the record began


def test_the_behaviour_table_made_before_its_record_keeps_every_learned_row(behaviour_table):
    """The run folders are gone: the learned rows are carried cell for cell, and only the references, on
    both scenarios, are measured again."""
    behaviour, out, measured = behaviour_table
    (out / "tracking_behaviour.md").write_text((RESULTS / "tracking_behaviour.md").read_text())
    behaviour.table()
    committed = {r[0]: r for t in tables(RESULTS / "tracking_behaviour.md") for r in t[1:]}
    made = {r[0]: r for t in tables(out / "tracking_behaviour.md") for r in t[1:]}
    learned = [label for label, row in committed.items() if row[1]]
    assert len(learned) >= 7 and all(made[label] == committed[label] for label in learned)
    assert sorted(measured) == [1] * len(behaviour.REFERENCES) + [3] * len(behaviour.REFERENCES)


def test_the_sizes_tables_leave_out_a_run_until_its_training_has_finished(scripts):
    """A size-specific run still training (its newest checkpoint short of its budget) is in no sizes table;
    the same folder is, once a checkpoint at its budget is there."""
    from swarmtrack.layout import CHECKPOINT_PREFIX, CHECKPOINTS_DIR, STATE_FILE
    from swarmtrack.train.loop import RunSpec

    transfer, *_ = scripts
    spec = RunSpec.from_settings("maddpg", "10v10", 1, {"batch_size": 10}, total_steps=4_000)
    folder = transfer.ROOT / "runs" / "sizes" / "maddpg_10v10_b10_seed1"
    folder.mkdir(parents=True)
    (folder / "config.yaml").write_text(spec.to_yaml())
    assert RunSpec.load(folder).train.total_steps == 4_000

    def checkpoint(steps: int) -> None:
        saved = folder / CHECKPOINTS_DIR / f"{CHECKPOINT_PREFIX}{steps:09d}"
        saved.mkdir(parents=True)
        (saved / STATE_FILE).write_bytes(b"weights")

    def listed() -> list[tuple[str, str]]:
        return [(label, size) for label, path, size in transfer.size_policies() if path == folder]

    checkpoint(3_200)
    assert listed() == []
    checkpoint(4_000)
    assert listed() == [(transfer.MADDPG_SIZE_SPECIFIC_B10, "10v10")]


def test_a_recorded_run_gains_its_training_time_without_being_scored_again(scripts, tmp_path):
    """The training time is metrics.csv's wall_time at the checkpoint's steps; an entry recorded before the
    field was kept gets it from the folder, and its scores stay as they were."""
    from swarmtrack.layout import CHECKPOINT_PREFIX, CHECKPOINTS_DIR, METRICS_FILE, STATE_FILE
    from swarmtrack.train.loop import RunSpec

    transfer, _, _, scored = scripts
    folder = transfer.ROOT / "runs" / "sizes" / "mappo_5v5_seed3"
    saved = folder / CHECKPOINTS_DIR / f"{CHECKPOINT_PREFIX}{4_000:09d}"
    saved.mkdir(parents=True)
    (saved / STATE_FILE).write_bytes(b"weights")
    (folder / "config.yaml").write_text(RunSpec.from_settings("mappo", "5v5", 3, {}, total_steps=4_000).to_yaml())
    (folder / METRICS_FILE).write_text("env_steps,episodes,wall_time\n2000,20,50.5\n4000,40,5580.0\n")
    entry = transfer.run_entry(folder, "a row")
    assert entry["train_seconds"] == 5580.0 and entry["steps"] == 4_000
    assert transfer.training_seconds(folder, 3_000) is None
    from swarmtrack.errors import SwarmtrackError

    good = (folder / METRICS_FILE).read_text()
    for broken in ("env_steps,episodes\n4000,40\n", "env_steps,wall_time\nabc,1\n"):
        (folder / METRICS_FILE).write_text(broken)
        with pytest.raises(SwarmtrackError, match="metrics.csv: no readable env_steps and wall_time"):
            transfer.training_seconds(folder, 4_000)
    (folder / METRICS_FILE).write_text(good)

    path = tmp_path / "record.json"
    old = {k: v for k, v in entry.items() if k != "train_seconds"}
    path.write_text(json.dumps({"k": {**old, "success": 0.9}}))
    kept = transfer.EvaluationRecord(path).keep("k", entry, lambda: {"success": 0.1})
    assert kept == {**entry, "success": 0.9} and json.loads(path.read_text())["k"] == kept and scored == []
    seconds = [{"train_seconds": s} for s in (5580.0, 5640.0)]
    assert transfer.training_minutes([*seconds, {}]) == "93-94 (2 of 3 seeds)"
    assert transfer.training_minutes(seconds[:1]) == "93" and transfer.training_minutes([{}]) == ""
