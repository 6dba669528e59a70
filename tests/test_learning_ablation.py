"""scripts/learning_ablation.py keeps every run's held-out numbers, so that its table outlives the run folders."""

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

OLD_MD = """# Learning ablation, 3v3

| variant | settings that differ from the paper's | seeds | success at 300k | success at 1M | \
return at 300k | return at 1M | targets tracked at 1M (of 3) | train min/run |
|---|---|---|---|---|---|---|---|---|
| fmasac paper | none | 0 1 | **0.150** (0.100 0.200) |  | **-4** (-27 19) |  |  | 7.2 |
| + SER relabelled, target memory | actor_lr=0.001, target_memory=True | 0 1 (seed 0 stopped at 400k, seed 1 \
stopped at 100k) | **0.087** (0.087) |  | **122** (122) |  |  | 20.2 |
| mappo defaults + target memory, sets **(defaults)** | obs_frame=body | 0 | **0.500** (0.500) | **0.800** \
(0.800) | **170** (170) | **210** (210) | **1.90** (1.90) | 30.5 |

The paper's settings at the full budget, from the reproduction grid's runs:

| run | seeds | success at 1M | return at 1M |
|---|---|---|---|
| fmasac-paper | 0 | **0.079** (0.079) | **100** (100) |
"""  # a backslash at the end of a line continues it

OLD_CSV = """variant,algo,seed,milestone,checkpoint,success,return,tracked_targets
fmasac paper,fmasac,0,300000,step_000300000,0.1,-27.25,0.25
fmasac paper,fmasac,1,300000,step_000300000,0.2,18.75,0.5
"+ SER relabelled, target memory",fmasac,0,300000,step_000300000,0.0866,122.1,0.3
"mappo defaults + target memory, sets",mappo,0,300000,step_000300800,0.5,170.2,1.2
"mappo defaults + target memory, sets",mappo,0,1005000,step_001011200,0.8,209.9,1.9
"""


def ablation_script(tmp_path, monkeypatch):
    spec = importlib.util.spec_from_file_location("learning_ablation", ROOT / "scripts" / "learning_ablation.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.setattr(module, "ROOT", tmp_path)
    monkeypatch.setattr(module, "RUNS", tmp_path / "runs")
    monkeypatch.setattr(module, "RECORD", tmp_path / "results" / "learning_ablation.json")
    monkeypatch.setattr(module, "training_now", lambda name, seed: False)
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "learning_ablation.md").write_text(OLD_MD)
    (tmp_path / "results" / "learning_ablation.csv").write_text(OLD_CSV)
    return module


def old_rows() -> list[str]:
    return [line for line in OLD_MD.split("\n\nThe paper's")[0].splitlines()
            if line.startswith("| ") and not line.startswith("| variant")]


def test_the_rows_of_a_table_without_run_folders_are_carried_and_rebuild_it_exactly(tmp_path, monkeypatch):
    ablation = ablation_script(tmp_path, monkeypatch)
    record = ablation.updated_record()
    rows, csv_rows, summary = ablation.variant_rows(record)
    assert rows == old_rows()
    assert [(r["variant"], r["seed"], r["milestone"], r["success"]) for r in csv_rows] == [
        ("fmasac paper", 0, 300_000, 0.1), ("fmasac paper", 1, 300_000, 0.2),
        ("+ SER relabelled, target memory", 0, 300_000, 0.0866),
        ("mappo defaults + target memory, sets", 0, 300_000, 0.5),
        ("mappo defaults + target memory, sets", 0, 1_005_000, 0.8)]
    carried = record["runs"]["+ SER relabelled, target memory"]
    assert (carried["0"]["steps"], carried["1"]["steps"], carried["1"]["milestones"]) == (400_000, 100_000, {})
    assert summary["fmasac paper"][300_000][1]["return"] == 18.75  # the CSV's precision, not the table's
    assert json.loads(ablation.RECORD.read_text()) == record


def test_a_run_folder_replaces_its_carried_entry_and_its_numbers_stay_once_the_folder_is_gone(tmp_path, monkeypatch):
    ablation = ablation_script(tmp_path, monkeypatch)
    ablation.updated_record()
    fresh = {"algo": "masac", "changed": "credit=individual", "minutes": 40.0, "steps": 1_005_600,
             "milestones": {"1005000": {"checkpoint": "step_001005600", "success": 0.7, "return": 200.0,
                                        "tracked_targets": 1.8, "sha256": "ab"}}}
    on_disk = {("fmasac paper", 1): {**fresh, "algo": "fmasac", "steps": 300_000, "milestones": {}},
               ("masac defaults", 0): fresh}
    monkeypatch.setattr(ablation, "measured", lambda name, seed: on_disk.get((name, seed)))
    rows, _, _ = ablation.variant_rows(ablation.updated_record())
    assert rows[0] == "| fmasac paper | none | 0 1 | **0.100** (0.100) |  | **-27** (-27) |  |  | 23.6 |"
    assert rows[-1] == ("| masac defaults | credit=individual | 0 |  | **0.700** (0.700) |  | "
                        "**200** (200) | **1.80** (1.80) | 40.0 |")
    on_disk.clear()  # the folders are lost: the record keeps what was measured in them
    assert ablation.variant_rows(ablation.updated_record())[0] == rows
    monkeypatch.delitem(ablation.VARIANTS, "masac defaults")  # a row dropped from the script: not shown, kept
    assert ablation.variant_rows(ablation.updated_record())[0] == rows[:-1]
    assert json.loads(ablation.RECORD.read_text())["runs"]["masac defaults"]["0"] == fresh


def test_export_without_run_folders_says_so_and_leaves_the_exports_alone(tmp_path, monkeypatch, capsys):
    ablation = ablation_script(tmp_path, monkeypatch)
    dest = tmp_path / "pretrained"
    (dest / "fmasac_3v3_defaults").mkdir(parents=True)
    (dest / "fmasac_3v3_defaults" / "config.yaml").write_text("kept: true\n")
    started = ablation.run_dir("mappo defaults + target memory, sets", 0)
    started.mkdir(parents=True)
    (started / "config.yaml").write_text("algo: mappo\n")  # begun, with no checkpoint yet
    ablation.export(dest)
    out = capsys.readouterr().out
    assert f"+ individual credit, target memory, sets: no run folders under {tmp_path / 'runs'}" in out
    assert "mappo defaults + target memory, sets: no seed has reached 1,005,000 steps yet" in out
    assert (dest / "fmasac_3v3_defaults" / "config.yaml").read_text() == "kept: true\n"
    assert sorted(p.name for p in dest.iterdir()) == ["fmasac_3v3_defaults"]  # no index written from nothing
